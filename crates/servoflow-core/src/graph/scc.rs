//! Strongly connected components without recursion.
//!
//! petgraph's `tarjan_scc` recurses once per node on a path, so a chain of some 60 000 ports
//! overflows the stack. This is the same algorithm (Pearce's space-efficient variant of
//! Tarjan's, "A Space-Efficient Algorithm for Finding Strongly Connected Components", 2005,
//! Algorithm 3) with an explicit stack of neighbour iterators: it visits nodes and neighbours in
//! exactly the order petgraph does and yields the same components in the same order (reverse
//! topological), each with its nodes in the same order. O(V + E) time, O(V) memory.

use petgraph::graph::{DiGraph, NodeIndex};

/// The strongly connected components of `g`, in reverse topological order (as
/// `petgraph::algo::tarjan_scc`).
pub fn tarjan_scc<N, E>(g: &DiGraph<N, E>) -> Vec<Vec<NodeIndex>> {
    let n = g.node_count();
    // 0 = unvisited; visit indices start at 1; finished nodes get component numbers counted
    // down from usize::MAX, so they compare greater than every open index.
    let mut root = vec![0usize; n];
    let mut index = 1usize;
    let mut component = usize::MAX;
    let mut stack: Vec<NodeIndex> = Vec::new();
    let mut sccs = Vec::new();
    // Call stack: (node, is it still its own local root, its remaining neighbours).
    let mut calls: Vec<(NodeIndex, bool, petgraph::graph::Neighbors<'_, E>)> = Vec::new();
    for start in g.node_indices() {
        if root[start.index()] != 0 {
            continue;
        }
        root[start.index()] = index;
        index += 1;
        calls.push((start, true, g.neighbors(start)));
        while let Some(top) = calls.last_mut() {
            let v = top.0;
            if let Some(w) = top.2.next() {
                if root[w.index()] == 0 {
                    root[w.index()] = index;
                    index += 1;
                    calls.push((w, true, g.neighbors(w)));
                    continue;
                }
                if root[w.index()] < root[v.index()] {
                    root[v.index()] = root[w.index()];
                    top.1 = false;
                }
                continue;
            }
            // All neighbours done: finish v, then let its caller see the child's root.
            let (v, is_root, _) = calls.pop().expect("non-empty");
            if is_root {
                let mut adjustment = 1;
                let rv = root[v.index()];
                let mut start_pos = stack.len();
                while start_pos > 0 && root[stack[start_pos - 1].index()] >= rv {
                    start_pos -= 1;
                    root[stack[start_pos].index()] = component;
                    adjustment += 1;
                }
                root[v.index()] = component;
                stack.push(v);
                sccs.push(stack[start_pos..].to_vec());
                stack.truncate(start_pos);
                index -= adjustment;
                component -= 1;
            } else {
                stack.push(v);
            }
            if let Some(parent) = calls.last_mut() {
                let p = parent.0;
                if root[v.index()] < root[p.index()] {
                    root[p.index()] = root[v.index()];
                    parent.1 = false;
                }
            }
        }
    }
    sccs
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random graph (xorshift), dense enough to hold several cycles.
    fn random_graph(nodes: usize, edges: usize, seed: u64) -> DiGraph<(), ()> {
        let mut g = DiGraph::new();
        let ids: Vec<NodeIndex> = (0..nodes).map(|_| g.add_node(())).collect();
        let mut x = seed | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..edges {
            let a = (next() % nodes as u64) as usize;
            let b = (next() % nodes as u64) as usize;
            g.add_edge(ids[a], ids[b], ());
        }
        g
    }

    #[test]
    fn same_components_and_order_as_petgraph() {
        for seed in 1..60u64 {
            let nodes = 1 + (seed as usize * 7) % 40;
            let g = random_graph(nodes, (seed as usize * 13) % 90, seed);
            assert_eq!(
                tarjan_scc(&g),
                petgraph::algo::tarjan_scc(&g),
                "seed {seed}"
            );
        }
    }

    #[test]
    fn a_long_chain_does_not_overflow_the_stack() {
        let mut g: DiGraph<(), ()> = DiGraph::new();
        let ids: Vec<NodeIndex> = (0..300_000).map(|_| g.add_node(())).collect();
        for w in ids.windows(2) {
            g.add_edge(w[0], w[1], ());
        }
        g.add_edge(ids[ids.len() - 1], ids[0], ());
        let sccs = tarjan_scc(&g);
        assert_eq!(sccs.len(), 1);
        assert_eq!(sccs[0].len(), 300_000);
    }
}
