//! The execution order: a block-level graph with each fixed-point loop collapsed into one node,
//! its block-level cycles (which are not port-level loops) condensed into exact multi-pass
//! steps, and the condensation ordered by Kahn's algorithm with ties broken by file order.

use std::collections::{BTreeSet, HashMap, HashSet};

use petgraph::graph::{DiGraph, NodeIndex};

use super::scc::tarjan_scc;
use super::topology::{BlockTopology, Wire};
use super::{Plan, Step};

/// Step 3: the execution order over a block-level graph, fixed-point loops collapsed.
pub(super) fn order_blocks(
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
