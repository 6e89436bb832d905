//! The port-level dependency graph: one node per port, an edge per zero-delay wire and per
//! declared feedthrough pair; its cycles are the algebraic loops.

use std::collections::{BTreeSet, HashMap, HashSet, VecDeque};

use petgraph::graph::{DiGraph, NodeIndex};

use super::scc::tarjan_scc;
use super::topology::{BlockTopology, Wire};

/// Edge visits the shortest-cycle search of an unresolved loop may spend on further start nodes
/// once it has found a cycle (see `PortGraph::minimal_cycle`).
const CYCLE_SEARCH_BUDGET: usize = 2_000_000;

/// A loop of the port graph: its blocks (sorted) and its port nodes.
pub(super) type PortLoop = (BTreeSet<usize>, Vec<NodeIndex>);

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum PortNode {
    In(usize, usize),
    Out(usize, usize),
}

pub(super) struct PortGraph {
    g: DiGraph<PortNode, Option<usize>>,
}

impl PortGraph {
    pub(super) fn new(instances: &[BlockTopology], wires: &[Wire]) -> Self {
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
    pub(super) fn loops(&self) -> Vec<PortLoop> {
        let mut out: Vec<PortLoop> = tarjan_scc(&self.g)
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
    pub(super) fn minimal_cycle(&self, comp: &[NodeIndex]) -> Vec<usize> {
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

    /// The wires of a component (both ends inside it), in wire order: the wires a `delay`
    /// policy may name to break it.
    pub(super) fn wires_within(&self, comp: &[NodeIndex]) -> Vec<usize> {
        let set: HashSet<NodeIndex> = comp.iter().copied().collect();
        let mut wires: Vec<usize> = self
            .g
            .edge_indices()
            .filter_map(|e| {
                let (a, b) = self.g.edge_endpoints(e)?;
                let w = self.g[e]?;
                (set.contains(&a) && set.contains(&b)).then_some(w)
            })
            .collect();
        wires.sort_unstable();
        wires
    }
}

fn block_of(n: PortNode) -> usize {
    match n {
        PortNode::In(b, _) | PortNode::Out(b, _) => b,
    }
}
