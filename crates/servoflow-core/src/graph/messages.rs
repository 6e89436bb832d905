//! The planner's error messages: each says what is wrong, points at the declaration at fault and
//! says what to change.

use std::collections::BTreeSet;

use petgraph::graph::NodeIndex;

use super::ports::{PortGraph, PortLoop};
use super::topology::{LoopPolicy, LoopSpec, Topology, Wire};
use crate::diag::Diagnostic;

/// How many wires a message lists before it says how many more there are.
const LISTED_WIRES: usize = 12;

/// The error of a loop no `[[loop]]` entry resolves: its blocks, its minimal cycle with each
/// wire's line, and the three ways to resolve it. `delayed` tells whether a `delay` policy was
/// applied to (part of) it.
pub(super) fn undeclared_loop(
    top: &Topology<'_>,
    wires: &[Wire],
    graph: &PortGraph,
    set: &BTreeSet<usize>,
    comp: &[NodeIndex],
    delayed: bool,
) -> Diagnostic {
    let src = top.source;
    let site = |w: usize| &top.sites[wires[w].def];
    let cycle = graph.minimal_cycle(comp);
    let first = cycle.first().map(|w| site(*w).pos).unwrap_or(0);
    let block_list: Vec<&str> = set.iter().map(|b| top.blocks[*b].name.as_str()).collect();
    let quoted: Vec<String> = block_list.iter().map(|b| format!("\"{b}\"")).collect();
    let starts: Vec<usize> = cycle.iter().map(|w| site(*w).pos).collect();
    let lines = line_numbers(&src.text, &starts);
    let path: Vec<String> = cycle
        .iter()
        .zip(&lines)
        .map(|(w, l)| format!("{} (line {l})", site(*w).label))
        .collect();
    let delay_wire = cycle
        .last()
        .map(|w| site(*w).label.clone())
        .unwrap_or_default();
    let lead = if delayed {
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

/// A second declaration for the blocks of an earlier one (`first`).
pub(super) fn duplicate_loop(top: &Topology<'_>, first: &LoopSpec, l: &LoopSpec) -> Diagnostic {
    let (line, _) = top.source.line_col(first.pos);
    top.source.diag(
        l.pos,
        format!(
            "a second [[loop]] for the blocks [{}] (the first is at line {line}): keep one policy per loop",
            sorted_blocks(l)
        ),
    )
}

/// A `delay` policy whose wire does not exist (`comp`: the loop its blocks form, if they do).
pub(super) fn no_wire_to_delay(
    top: &Topology<'_>,
    wires: &[Wire],
    graph: &PortGraph,
    l: &LoopSpec,
    comp: Option<&[NodeIndex]>,
) -> Diagnostic {
    let label = match &l.policy {
        LoopPolicy::Delay { wire } => wire.label.as_str(),
        LoopPolicy::FixedPoint { .. } => "",
    };
    let mut msg = format!("loop `{}`: there is no wire `{label}` to delay", l.name);
    if let Some(comp) = comp {
        msg.push_str(&format!(
            "; set wire to one of the loop's wires: {}",
            wire_list(top, wires, &graph.wires_within(comp))
        ));
    }
    top.source.diag(l.pos, msg)
}

/// A `delay` policy whose wire `wi` exists but is not on the loop its blocks form (`comp`):
/// delaying it could not break the loop.
pub(super) fn wire_not_on_loop(
    top: &Topology<'_>,
    wires: &[Wire],
    graph: &PortGraph,
    l: &LoopSpec,
    wi: usize,
    comp: &[NodeIndex],
) -> Diagnostic {
    let site = &top.sites[wires[wi].def];
    let (line, _) = top.source.line_col(site.pos);
    top.source.diag(
        l.pos,
        format!(
            "loop `{}`: the wire `{}` (line {line}) is not on the loop of [{}], so delaying it \
             cannot break the loop; set wire to one of the loop's wires: {}",
            l.name,
            site.label,
            sorted_blocks(l),
            wire_list(top, wires, &graph.wires_within(comp))
        ),
    )
}

/// A spec's blocks, sorted and each once: `a, b`.
fn sorted_blocks(l: &LoopSpec) -> String {
    let mut blocks: Vec<&str> = l.blocks.iter().map(String::as_str).collect();
    blocks.sort_unstable();
    blocks.dedup();
    blocks.join(", ")
}

/// `"a.out -> b.in" (line 12), ...`, the first [`LISTED_WIRES`] of `list`.
fn wire_list(top: &Topology<'_>, wires: &[Wire], list: &[usize]) -> String {
    let shown = &list[..list.len().min(LISTED_WIRES)];
    let starts: Vec<usize> = shown.iter().map(|w| top.sites[wires[*w].def].pos).collect();
    let lines = line_numbers(&top.source.text, &starts);
    let mut out: Vec<String> = shown
        .iter()
        .zip(&lines)
        .map(|(w, line)| format!("\"{}\" (line {line})", top.sites[wires[*w].def].label))
        .collect();
    if list.len() > shown.len() {
        out.push(format!("and {} more", list.len() - shown.len()));
    }
    out.join(", ")
}

/// The 1-based line of each byte offset in `text`, in one pass over the text (a cycle through
/// thousands of wires would otherwise rescan the file once per wire).
pub(super) fn line_numbers(text: &str, offsets: &[usize]) -> Vec<usize> {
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

/// A declaration whose blocks form none of the pipeline's loops (`loops`).
pub(super) fn not_a_loop(top: &Topology<'_>, l: &LoopSpec, loops: &[PortLoop]) -> Diagnostic {
    let mut msg = format!(
        "loop `{}` names blocks [{}], which do not form an algebraic loop",
        l.name,
        l.blocks.join(", ")
    );
    let unknown: Vec<&String> = l.blocks.iter().filter(|b| top.block(b).is_none()).collect();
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
                        .map(|b| format!("\"{}\"", top.blocks[*b].name))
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
    top.source.diag(l.pos, msg)
}
