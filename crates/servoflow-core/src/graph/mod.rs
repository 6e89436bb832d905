//! The scheduler's analysis: the port-level dependency graph built from the feedthrough
//! declarations, algebraic loops as its strongly connected components, their `[[loop]]` policies,
//! and the execution order.
//!
//! Nodes are ports. A wire with delay 0 is an edge from an output to an input; a block that
//! declares feedthrough from input i to output o adds the edge i → o. A cycle in this graph is an
//! algebraic loop: it runs only under a declared policy (`delay` turns one of its wires into a unit
//! delay; `fixed_point` iterates its blocks within the tick).

use std::collections::{BTreeSet, HashMap, HashSet, VecDeque};

use petgraph::graph::{DiGraph, NodeIndex};

use crate::diag::{Diagnostic, Diagnostics};
use crate::pipeline::{LoopPolicy, PipelineDef};

mod scc;
mod topology;
use scc::tarjan_scc;
pub use topology::{BlockTopology, Wire};

/// Edge visits the shortest-cycle search of an unresolved loop may spend on further start nodes
/// once it has found a cycle (see `PortGraph::minimal_cycle`).
const CYCLE_SEARCH_BUDGET: usize = 2_000_000;

/// One step of a tick's output phase.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// Compute one block's outputs.
    Block(usize),
    /// Iterate a loop's blocks to a fixed point (index into [`Plan::loops`]).
    FixedPoint(usize),
    /// Blocks that form a cycle at block level but not at port level: running them in this
    /// order `passes` times computes every output exactly (no tolerance involved).
    Passes {
        /// Blocks in file order.
        blocks: Vec<usize>,
        /// Number of sweeps.
        passes: usize,
    },
}

/// A loop resolved by fixed-point iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedPointLoop {
    /// Loop name (summary, iteration column).
    pub name: String,
    /// Its blocks in evaluation order.
    pub blocks: Vec<usize>,
    /// Convergence tolerance on the largest output change between iterations.
    pub tolerance: f64,
    /// Maximum iterations per tick.
    pub max_iterations: u32,
    /// Carry on when it does not converge (else the run stops).
    pub record: bool,
}

/// The execution plan of a model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Plan {
    /// Output phase, in order.
    pub steps: Vec<Step>,
    /// Fixed-point loops.
    pub loops: Vec<FixedPointLoop>,
    /// Delay-policy loops: (name, wire index in the model).
    pub delay_loops: Vec<(String, usize)>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
enum PortNode {
    In(usize, usize),
    Out(usize, usize),
}

struct PortGraph {
    g: DiGraph<PortNode, Option<usize>>,
}

impl PortGraph {
    fn new(instances: &[BlockTopology], wires: &[Wire]) -> Self {
        let mut g = DiGraph::new();
        let mut idx: HashMap<PortNode, NodeIndex> = HashMap::new();
        for (b, inst) in instances.iter().enumerate() {
            for i in 0..inst.inputs {
                idx.insert(PortNode::In(b, i), g.add_node(PortNode::In(b, i)));
            }
            for o in 0..inst.outputs {
                idx.insert(PortNode::Out(b, o), g.add_node(PortNode::Out(b, o)));
            }
        }
        for (b, inst) in instances.iter().enumerate() {
            for &(i, o) in &inst.feedthrough {
                g.add_edge(idx[&PortNode::In(b, i)], idx[&PortNode::Out(b, o)], None);
            }
        }
        for (wi, w) in wires.iter().enumerate() {
            if w.delay == 0 {
                g.add_edge(
                    idx[&PortNode::Out(w.from_block, w.from_port)],
                    idx[&PortNode::In(w.to_block, w.to_port)],
                    Some(wi),
                );
            }
        }
        PortGraph { g }
    }

    /// Strongly connected components that contain a cycle, each as (sorted block set, nodes).
    fn loops(&self) -> Vec<(BTreeSet<usize>, Vec<NodeIndex>)> {
        let mut out: Vec<(BTreeSet<usize>, Vec<NodeIndex>)> = tarjan_scc(&self.g)
            .into_iter()
            .filter(|c| c.len() > 1)
            .map(|c| {
                let blocks = c.iter().map(|n| block_of(self.g[*n])).collect();
                (blocks, c)
            })
            .collect();
        out.sort_by(|a, b| a.0.cmp(&b.0));
        out
    }

    /// The shortest cycle within a component, as the wires it crosses, in order.
    ///
    /// A breadth-first search from each node of the component (in component order) back to
    /// itself, keeping the first strictly shortest. Each search stops at the depth of the best
    /// cycle so far, a component that is one simple cycle (as many edges as nodes) is walked once,
    /// and once [`CYCLE_SEARCH_BUDGET`] edge visits are spent the remaining start nodes are not
    /// tried (the cycle reported is then a short one rather than the shortest): together this
    /// keeps the report near-linear in the component size.
    fn minimal_cycle(&self, comp: &[NodeIndex]) -> Vec<usize> {
        let set: HashSet<NodeIndex> = comp.iter().copied().collect();
        let edges_inside: usize = comp
            .iter()
            .map(|n| self.g.neighbors(*n).filter(|m| set.contains(m)).count())
            .sum();
        let starts = if edges_inside == comp.len() {
            &comp[..comp.len().min(1)]
        } else {
            comp
        };
        let mut best: Option<Vec<NodeIndex>> = None;
        let mut visits = 0usize;
        for &start in starts {
            if visits > CYCLE_SEARCH_BUDGET && best.is_some() {
                break;
            }
            // Only a cycle of fewer nodes than the best so far can replace it.
            let max_depth = best.as_ref().map(|b| b.len().saturating_sub(2));
            let mut prev: HashMap<NodeIndex, NodeIndex> = HashMap::new();
            let mut q = VecDeque::from([(start, 0usize)]);
            let mut found = None;
            'bfs: while let Some((n, depth)) = q.pop_front() {
                if max_depth.is_some_and(|d| depth > d) {
                    break;
                }
                for m in self.g.neighbors(n) {
                    visits += 1;
                    if !set.contains(&m) {
                        continue;
                    }
                    if m == start {
                        found = Some(n);
                        break 'bfs;
                    }
                    if let std::collections::hash_map::Entry::Vacant(e) = prev.entry(m) {
                        e.insert(n);
                        q.push_back((m, depth + 1));
                    }
                }
            }
            if let Some(last) = found {
                let mut path = vec![last];
                let mut cur = last;
                while cur != start {
                    cur = prev[&cur];
                    path.push(cur);
                }
                path.reverse();
                if best.as_ref().map(|b| path.len() < b.len()).unwrap_or(true) {
                    best = Some(path);
                }
            }
        }
        let path = best.unwrap_or_default();
        // Collect the wire edges along the cycle path (closing back to its start).
        let mut wires = Vec::new();
        for i in 0..path.len() {
            let (a, b) = (path[i], path[(i + 1) % path.len()]);
            if let Some(e) = self.g.find_edge(a, b) {
                if let Some(w) = self.g[e] {
                    wires.push(w);
                }
            }
        }
        // Start the report at the wire leaving the first block in file order.
        if let Some(pos) = (0..wires.len()).min_by_key(|&i| wires[i]) {
            wires.rotate_left(pos);
        }
        wires
    }
}

fn block_of(n: PortNode) -> usize {
    match n {
        PortNode::In(b, _) | PortNode::Out(b, _) => b,
    }
}

/// Analyses loops and orders the blocks. A `delay` policy adds one tick of delay to its wire in
/// `wires`. Every problem is reported with the file position of the wire or `[[loop]]` entry.
pub fn plan(
    def: &PipelineDef,
    instances: &[BlockTopology],
    wires: &mut [Wire],
) -> Result<Plan, Diagnostics> {
    let mut errors: Vec<Diagnostic> = Vec::new();
    let mut plan = Plan::default();
    let mut used = vec![false; def.loops.len()];
    apply_delay_policies(def, instances, wires, &mut plan, &mut used, &mut errors);
    let graph = PortGraph::new(instances, wires);
    let fixed = match_fixed_point_loops(
        def,
        instances,
        wires,
        &graph,
        &mut plan,
        &mut used,
        &mut errors,
    );
    let loops_now = graph.loops();
    for (li, l) in def.loops.iter().enumerate() {
        if !used[li] {
            errors.push(def.source.diag(
                l.span.start,
                not_a_loop_message(&l.name, &l.blocks, &loops_now, instances),
            ));
        }
    }
    if !errors.is_empty() {
        return Err(Diagnostics(errors));
    }
    order_blocks(instances, wires, &fixed, &mut plan);
    Ok(plan)
}

/// Step 1: each `delay` policy adds a tick of delay to its wire, which must lie on the loop its
/// blocks form (marks the `[[loop]]` entries it handled in `used`).
fn apply_delay_policies(
    def: &PipelineDef,
    instances: &[BlockTopology],
    wires: &mut [Wire],
    plan: &mut Plan,
    used: &mut [bool],
    errors: &mut Vec<Diagnostic>,
) {
    let src = &def.source;
    let initial = PortGraph::new(instances, wires).loops();
    for (li, l) in def.loops.iter().enumerate() {
        let LoopPolicy::Delay { wire } = &l.policy else {
            continue;
        };
        let set: BTreeSet<usize> = l
            .blocks
            .iter()
            .filter_map(|n| instances.iter().position(|i| &i.name == n))
            .collect();
        let Some(wi) = wires
            .iter()
            .position(|w| def.wires[w.def].from == wire.0 && def.wires[w.def].to == wire.1)
        else {
            errors.push(src.diag(
                l.span.start,
                format!(
                    "loop `{}`: there is no wire `{} -> {}` to delay",
                    l.name, wire.0, wire.1
                ),
            ));
            used[li] = true;
            continue;
        };
        let in_loop = initial.iter().any(|(s, _)| {
            *s == set && s.contains(&wires[wi].from_block) && s.contains(&wires[wi].to_block)
        });
        if !in_loop || set.len() != l.blocks.len() {
            errors.push(src.diag(
                l.span.start,
                not_a_loop_message(&l.name, &l.blocks, &initial, instances),
            ));
        } else {
            wires[wi].delay += 1;
            plan.delay_loops.push((l.name.clone(), wi));
        }
        used[li] = true;
    }
}

/// Step 2: every remaining loop must match a `fixed_point` entry (exactly its blocks); the
/// matched ones go to `plan.loops`, returned with their block sets; the others are errors.
#[allow(clippy::too_many_arguments)]
fn match_fixed_point_loops(
    def: &PipelineDef,
    instances: &[BlockTopology],
    wires: &[Wire],
    graph: &PortGraph,
    plan: &mut Plan,
    used: &mut [bool],
    errors: &mut Vec<Diagnostic>,
) -> Vec<(BTreeSet<usize>, usize)> {
    let mut fixed: Vec<(BTreeSet<usize>, usize)> = Vec::new();
    for (set, comp) in graph.loops() {
        let matching = def.loops.iter().enumerate().find(|(_, l)| {
            matches!(l.policy, LoopPolicy::FixedPoint { .. }) && {
                let s: BTreeSet<usize> = l
                    .blocks
                    .iter()
                    .filter_map(|n| instances.iter().position(|i| &i.name == n))
                    .collect();
                s == set && s.len() == l.blocks.len()
            }
        });
        match matching {
            Some((li, l)) => {
                used[li] = true;
                if let LoopPolicy::FixedPoint {
                    tolerance,
                    max_iterations,
                    record,
                } = l.policy
                {
                    plan.loops.push(FixedPointLoop {
                        name: l.name.clone(),
                        blocks: set.iter().copied().collect(),
                        tolerance,
                        max_iterations,
                        record,
                    });
                    fixed.push((set.clone(), plan.loops.len() - 1));
                }
            }
            None => {
                errors.push(undeclared_loop(def, instances, wires, graph, &set, &comp));
            }
        }
    }
    fixed
}

/// The error of a loop no `[[loop]]` entry resolves: its blocks, its minimal cycle with each
/// wire's line, and the three ways to resolve it.
fn undeclared_loop(
    def: &PipelineDef,
    instances: &[BlockTopology],
    wires: &[Wire],
    graph: &PortGraph,
    set: &BTreeSet<usize>,
    comp: &[NodeIndex],
) -> Diagnostic {
    let src = &def.source;
    let cycle = graph.minimal_cycle(comp);
    let first = cycle
        .first()
        .map(|w| def.wires[wires[*w].def].span.start)
        .unwrap_or(0);
    let block_list: Vec<String> = set.iter().map(|b| instances[*b].name.clone()).collect();
    let quoted: Vec<String> = block_list.iter().map(|b| format!("\"{b}\"")).collect();
    let starts: Vec<usize> = cycle
        .iter()
        .map(|w| def.wires[wires[*w].def].span.start)
        .collect();
    let lines = line_numbers(&src.text, &starts);
    let path: Vec<String> = cycle
        .iter()
        .zip(&lines)
        .map(|(w, l)| format!("{} (line {l})", def.wires[wires[*w].def].label()))
        .collect();
    let delay_wire = cycle
        .last()
        .map(|w| def.wires[wires[*w].def].label())
        .unwrap_or_default();
    let in_loop: HashSet<&str> = block_list.iter().map(String::as_str).collect();
    let was_delayed = def.loops.iter().any(|l| {
        matches!(l.policy, LoopPolicy::Delay { .. })
            && l.blocks.iter().all(|b| in_loop.contains(b.as_str()))
    });
    let lead = if was_delayed {
        "algebraic loop remains after the delay policy"
    } else {
        "algebraic loop"
    };
    src.diag(
        first,
        format!(
            "{lead} between blocks {}: {} (each block passes its input to its output within the tick). \
             Resolve it with one of: [[loop]] blocks = [{}] policy = \"fixed_point\"; \
             [[loop]] blocks = [{}] policy = \"delay\" wire = \"{delay_wire}\"; or delay = 1 on one of these wires",
            block_list.iter().map(|b| format!("`{b}`")).collect::<Vec<_>>().join(", "),
            path.join(" ; "),
            quoted.join(", "),
            quoted.join(", "),
        ),
    )
}

/// Step 3: the execution order over a block-level graph, fixed-point loops collapsed.
fn order_blocks(
    instances: &[BlockTopology],
    wires: &[Wire],
    fixed: &[(BTreeSet<usize>, usize)],
    plan: &mut Plan,
) {
    let n = instances.len();
    let mut group_of: Vec<Option<usize>> = vec![None; n];
    for (set, li) in fixed {
        for b in set {
            group_of[*b] = Some(*li);
        }
    }
    // Super-nodes: one per free block, one per fixed-point loop.
    let mut g: DiGraph<Vec<usize>, ()> = DiGraph::new();
    let mut node_of = vec![NodeIndex::new(0); n];
    let mut loop_node: HashMap<usize, NodeIndex> = HashMap::new();
    for b in 0..n {
        node_of[b] = match group_of[b] {
            Some(li) => *loop_node
                .entry(li)
                .or_insert_with(|| g.add_node(plan.loops[li].blocks.clone())),
            None => g.add_node(vec![b]),
        };
    }
    let mut block_edges: HashSet<(NodeIndex, NodeIndex)> = HashSet::new();
    for w in wires.iter() {
        if w.delay > 0 {
            continue;
        }
        let ft = instances[w.to_block].feeds_through(w.to_port);
        let (a, b) = (node_of[w.from_block], node_of[w.to_block]);
        if ft && a != b && block_edges.insert((a, b)) {
            g.add_edge(a, b, ());
        }
    }
    // Condense block-level cycles that are not port-level loops into exact multi-pass steps.
    let mut sccs = tarjan_scc(&g);
    sccs.reverse(); // tarjan_scc yields reverse topological order
                    // Kahn's algorithm over the condensation, ties broken by file order, for a readable, stable order.
    let comp_of: HashMap<NodeIndex, usize> = sccs
        .iter()
        .enumerate()
        .flat_map(|(ci, c)| c.iter().map(move |n| (*n, ci)))
        .collect();
    let nc = sccs.len();
    let mut indeg = vec![0usize; nc];
    let mut succ: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); nc];
    for e in g.edge_indices() {
        let (a, b) = g.edge_endpoints(e).expect("edge exists");
        let (ca, cb) = (comp_of[&a], comp_of[&b]);
        if ca != cb && succ[ca].insert(cb) {
            indeg[cb] += 1;
        }
    }
    let key = |ci: usize| -> usize {
        sccs[ci]
            .iter()
            .flat_map(|nd| g[*nd].iter().copied())
            .min()
            .unwrap_or(0)
    };
    let mut ready: BTreeSet<(usize, usize)> = (0..nc)
        .filter(|c| indeg[*c] == 0)
        .map(|c| (key(c), c))
        .collect();
    while let Some(&(k, c)) = ready.iter().next() {
        ready.remove(&(k, c));
        let mut blocks: Vec<usize> = sccs[c]
            .iter()
            .flat_map(|nd| g[*nd].iter().copied())
            .collect();
        blocks.sort();
        if sccs[c].len() == 1 {
            match group_of[blocks[0]] {
                Some(li) => plan.steps.push(Step::FixedPoint(li)),
                None => plan.steps.push(Step::Block(blocks[0])),
            }
        } else {
            let passes = blocks.iter().map(|b| instances[*b].outputs).sum::<usize>() + 1;
            plan.steps.push(Step::Passes { blocks, passes });
        }
        for s in succ[c].clone() {
            indeg[s] -= 1;
            if indeg[s] == 0 {
                ready.insert((key(s), s));
            }
        }
    }
}

/// The 1-based line of each byte offset in `text`, in one pass over the text (a cycle through
/// thousands of wires would otherwise rescan the file once per wire).
fn line_numbers(text: &str, offsets: &[usize]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..offsets.len()).collect();
    order.sort_by_key(|&i| offsets[i]);
    let mut lines = vec![1; offsets.len()];
    let (mut line, mut pos) = (1usize, 0usize);
    let bytes = text.as_bytes();
    for i in order {
        let end = offsets[i].min(bytes.len());
        line += bytes[pos..end].iter().filter(|b| **b == b'\n').count();
        pos = end;
        lines[i] = line;
    }
    lines
}

fn not_a_loop_message(
    name: &str,
    blocks: &[String],
    loops: &[(BTreeSet<usize>, Vec<NodeIndex>)],
    instances: &[BlockTopology],
) -> String {
    let mut msg = format!(
        "loop `{name}` names blocks [{}], which do not form an algebraic loop",
        blocks.join(", ")
    );
    let unknown: Vec<&String> = blocks
        .iter()
        .filter(|b| !instances.iter().any(|i| &i.name == *b))
        .collect();
    if !unknown.is_empty() {
        msg.push_str(&format!(
            " (no block called {})",
            unknown
                .iter()
                .map(|u| format!("`{u}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if loops.is_empty() {
        msg.push_str("; this pipeline has no algebraic loop: remove the [[loop]] entry");
    } else {
        let sets: Vec<String> = loops
            .iter()
            .map(|(s, _)| {
                format!(
                    "[{}]",
                    s.iter()
                        .map(|b| format!("\"{}\"", instances[*b].name))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
            .collect();
        msg.push_str(&format!(
            "; the loops of this pipeline are: {}",
            sets.join(", ")
        ));
    }
    msg
}

#[cfg(test)]
mod tests {
    use super::line_numbers;
    use crate::diag::Source;

    #[test]
    fn line_numbers_agree_with_line_col_in_any_order() {
        let text = "a = 1\n\nbb = 2\nccc = 3\n";
        let src = Source::new("f.toml", text);
        let offsets = [15, 0, 7, 6, 22, 5, 100];
        let want: Vec<usize> = offsets.iter().map(|o| src.line_col(*o).0).collect();
        assert_eq!(line_numbers(text, &offsets), want);
    }
}
