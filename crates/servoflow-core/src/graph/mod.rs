//! The scheduler's analysis: the port-level dependency graph built from the feedthrough
//! declarations, algebraic loops as its strongly connected components, their `[[loop]]` policies,
//! and the execution order.
//!
//! It plans a plain [`Topology`] (block ports and feedthrough pairs, wires, loop specs with
//! their source positions) and knows nothing of the pipeline format or the model.
//!
//! Nodes are ports. A wire with delay 0 is an edge from an output to an input; a block that
//! declares feedthrough from input i to output o adds the edge i → o. A cycle in this graph is an
//! algebraic loop: it runs only under a declared policy (`delay` turns one of its wires into a unit
//! delay; `fixed_point` iterates its blocks within the tick).

use std::collections::BTreeSet;

use crate::diag::{Diagnostic, Diagnostics};

mod messages;
mod order;
mod ports;
mod scc;
#[cfg(test)]
mod tests;
mod topology;
use ports::{PortGraph, PortLoop};
pub use topology::{BlockTopology, DelayWire, LoopPolicy, LoopSpec, Topology, Wire, WireSite};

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

/// Analyses loops and orders the blocks. A `delay` policy adds one tick of delay to its wire in
/// `wires`. Every problem is reported with the source position of the wire or loop declaration.
pub fn plan(top: &Topology<'_>, wires: &mut [Wire]) -> Result<Plan, Diagnostics> {
    let mut errors: Vec<Diagnostic> = Vec::new();
    let mut plan = Plan::default();
    // Loop specs dealt with (applied, matched or reported); duplicates are reported first.
    let mut used = check_duplicates(top, &mut errors);
    let rejected = apply_delay_policies(top, wires, &mut plan, &mut used, &mut errors);
    let graph = PortGraph::new(top.blocks, wires);
    let loops_now = graph.loops();
    let mut fixed: Vec<(BTreeSet<usize>, usize)> = Vec::new();
    for (set, comp) in &loops_now {
        if rejected.contains(set) {
            continue; // its delay declaration is reported already
        }
        match fixed_point_spec(top, &used, set) {
            Some(li) => {
                used[li] = true;
                plan.loops.push(fixed_point_loop(&top.loops[li], set));
                fixed.push((set.clone(), plan.loops.len() - 1));
            }
            None => {
                let delayed = plan.delay_loops.iter().any(|(_, wi)| {
                    set.contains(&wires[*wi].from_block) && set.contains(&wires[*wi].to_block)
                });
                errors.push(messages::undeclared_loop(
                    top, wires, &graph, set, comp, delayed,
                ));
            }
        }
    }
    for (li, l) in top.loops.iter().enumerate() {
        if !used[li] {
            errors.push(messages::not_a_loop(top, l, &loops_now));
        }
    }
    if !errors.is_empty() {
        return Err(Diagnostics(errors));
    }
    order::order_blocks(top.blocks, wires, &fixed, &mut plan);
    Ok(plan)
}

/// The block indices a loop spec names, `None` when one of them is no block.
fn block_set(top: &Topology<'_>, names: &[String]) -> Option<BTreeSet<usize>> {
    names.iter().map(|n| top.block(n)).collect()
}

/// Step 0: a spec naming the same blocks as an earlier one is an error (one policy per loop).
/// Returns the specs dealt with: the duplicates.
fn check_duplicates(top: &Topology<'_>, errors: &mut Vec<Diagnostic>) -> Vec<bool> {
    fn key(l: &LoopSpec) -> BTreeSet<&String> {
        l.blocks.iter().collect()
    }
    let mut seen: Vec<(BTreeSet<&String>, usize)> = Vec::new();
    let mut duplicate = vec![false; top.loops.len()];
    for (li, l) in top.loops.iter().enumerate() {
        let k = key(l);
        match seen.iter().find(|(s, _)| *s == k) {
            Some((_, first)) => {
                errors.push(messages::duplicate_loop(top, &top.loops[*first], l));
                duplicate[li] = true;
            }
            None => seen.push((k, li)),
        }
    }
    duplicate
}

/// Step 1: each `delay` policy adds a tick of delay to its wire, which must lie on the loop its
/// blocks form (marks the specs it handled in `used`). Returns the block sets of the loops whose
/// delay declaration was rejected (reported here, not again as undeclared loops).
fn apply_delay_policies(
    top: &Topology<'_>,
    wires: &mut [Wire],
    plan: &mut Plan,
    used: &mut [bool],
    errors: &mut Vec<Diagnostic>,
) -> Vec<BTreeSet<usize>> {
    let graph = PortGraph::new(top.blocks, wires);
    let initial = graph.loops();
    let mut rejected = Vec::new();
    for (li, l) in top.loops.iter().enumerate() {
        let LoopPolicy::Delay { wire } = &l.policy else {
            continue;
        };
        if used[li] {
            continue;
        }
        used[li] = true;
        let found: Option<&PortLoop> =
            block_set(top, &l.blocks).and_then(|set| initial.iter().find(|(s, _)| *s == set));
        let Some(wi) = wire.index else {
            let comp = found.map(|(_, c)| c.as_slice());
            errors.push(messages::no_wire_to_delay(top, wires, &graph, l, comp));
            rejected.extend(found.map(|(s, _)| s.clone()));
            continue;
        };
        let Some((set, comp)) = found else {
            errors.push(messages::not_a_loop(top, l, &initial));
            continue;
        };
        if !graph.wires_within(comp).contains(&wi) {
            errors.push(messages::wire_not_on_loop(top, wires, &graph, l, wi, comp));
            rejected.push(set.clone());
        } else {
            wires[wi].delay += 1;
            plan.delay_loops.push((l.name.clone(), wi));
        }
    }
    rejected
}

/// Step 2: the `fixed_point` spec (not yet used) naming exactly the blocks of a remaining loop.
fn fixed_point_spec(top: &Topology<'_>, used: &[bool], set: &BTreeSet<usize>) -> Option<usize> {
    (0..top.loops.len()).find(|&li| {
        let l = &top.loops[li];
        !used[li]
            && matches!(l.policy, LoopPolicy::FixedPoint { .. })
            && block_set(top, &l.blocks).as_ref() == Some(set)
    })
}

/// The plan entry of a matched `fixed_point` spec.
fn fixed_point_loop(l: &LoopSpec, set: &BTreeSet<usize>) -> FixedPointLoop {
    let LoopPolicy::FixedPoint {
        tolerance,
        max_iterations,
        record,
    } = l.policy
    else {
        unreachable!("matched as a fixed_point spec")
    };
    FixedPointLoop {
        name: l.name.clone(),
        blocks: set.iter().copied().collect(),
        tolerance,
        max_iterations,
        record,
    }
}
