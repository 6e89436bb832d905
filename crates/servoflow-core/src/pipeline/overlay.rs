//! Variant overlays (`[variants.V]`): selecting the variant, then applying it to the base
//! pipeline's blocks, wires, loops and metrics (see the module documentation of
//! [`super`] for what an overlay may contain).

use crate::diag::hint;
use crate::doc::{Key, Node};

use super::schema;
use super::syntax::{
    array_of_tables, loop_block_set, normalise_label, string_list, wire_label, Ctx,
};

/// The parts of a pipeline that a variant overlays, as raw (unsubstituted) nodes.
#[derive(Default)]
pub(super) struct Parts {
    /// `[blocks.*]`, in file order.
    pub(super) blocks: Vec<(Key, Node)>,
    /// `[[wire]]` tables.
    pub(super) wires: Vec<Node>,
    /// `[[loop]]` tables.
    pub(super) loops: Vec<Node>,
    /// `[metrics]` entries.
    pub(super) metrics: Vec<(Key, Node)>,
    /// Blocks the variant removed.
    pub(super) removed: Vec<String>,
}

/// The variant `name` of the file (`Ok(None)` without `--variant`). An unknown name is an error
/// (`Err(())` after reporting it); the variant's keys are checked against the schema.
pub(super) fn select<'r>(
    cx: &mut Ctx,
    root: &'r Node,
    name: Option<&str>,
) -> Result<Option<&'r Node>, ()> {
    let Some(vname) = name else {
        return Ok(None);
    };
    let variants = root.get("variants").and_then(|v| v.as_table());
    let found = variants.and_then(|t| t.iter().find(|(k, _)| k.name == vname));
    let Some((_, v)) = found else {
        let at = root
            .get_entry("variants")
            .map(|(k, _)| k.span.clone())
            .unwrap_or(0..0);
        let names: Vec<&str> = variants
            .into_iter()
            .flatten()
            .map(|(k, _)| k.name.as_str())
            .collect();
        let msg = if names.is_empty() {
            format!("unknown variant `{vname}`: this file declares no [variants.*]")
        } else {
            format!("unknown variant `{vname}`{}", hint(vname, names))
        };
        cx.err(&at, msg);
        return Err(());
    };
    if v.as_table().is_some() {
        schema::VARIANT.check_table(cx, v);
    } else {
        cx.err(&v.span, "a variant must be a table");
    }
    Ok(Some(v))
}

/// The base pipeline's blocks, wires, loops and metrics.
pub(super) fn base_parts(cx: &mut Ctx, root: &Node) -> Parts {
    let blocks = match root.get("blocks") {
        Some(b) => match b.as_table() {
            Some(t) => t.clone(),
            None => {
                cx.err(
                    &b.span,
                    "`blocks` must be tables: write [blocks.NAME] with type = \"...\"",
                );
                vec![]
            }
        },
        None => vec![],
    };
    let wires = array_of_tables(cx, root.get("wire"), "wire");
    let loops = array_of_tables(cx, root.get("loop"), "loop");
    let metrics = root
        .get("metrics")
        .and_then(|m| m.as_table())
        .cloned()
        .unwrap_or_default();
    if let Some(m) = root.get("metrics") {
        if m.as_table().is_none() {
            cx.err(&m.span, "[metrics] must be a table");
        }
    }
    Parts {
        blocks,
        wires,
        loops,
        metrics,
        removed: vec![],
    }
}

/// Applies the variant `v` to `parts`.
pub(super) fn apply(cx: &mut Ctx, parts: &mut Parts, v: &Node) {
    if let Some(rb) = v.get("remove_blocks") {
        remove_blocks(cx, parts, rb);
    }
    if let Some(vb) = v.get("blocks").and_then(|b| b.as_table()) {
        patch_blocks(cx, parts, vb);
    }
    drop_removed(parts);
    if let Some(rw) = v.get("remove_wires") {
        for (label, span) in string_list(cx, rw, "remove_wires") {
            let before = parts.wires.len();
            parts
                .wires
                .retain(|w| wire_label(w).as_deref() != Some(normalise_label(&label).as_str()));
            if parts.wires.len() == before {
                cx.err(&span, format!("remove_wires: no wire `{label}` in the base pipeline (write it as \"a.out -> b.in\")"));
            }
        }
    }
    for w in array_of_tables(cx, v.get("wire"), "wire") {
        let to = w.get("to").and_then(Node::as_str).map(str::to_string);
        if let Some(to) = to {
            parts
                .wires
                .retain(|x| x.get("to").and_then(Node::as_str) != Some(to.as_str()));
        }
        parts.wires.push(w);
    }
    for l in array_of_tables(cx, v.get("loop"), "loop") {
        // A variant's loop policy replaces the base policy for the same set of blocks (as a
        // variant wire replaces the wire into the same input).
        let set = loop_block_set(&l);
        if set.is_some() {
            parts.loops.retain(|x| loop_block_set(x) != set);
        }
        parts.loops.push(l);
    }
    if let Some(vm) = v.get("metrics").and_then(|m| m.as_table()) {
        for (k, val) in vm {
            match parts.metrics.iter_mut().find(|(x, _)| x.name == k.name) {
                Some(e) => *e = (k.clone(), val.clone()),
                None => parts.metrics.push((k.clone(), val.clone())),
            }
        }
    }
}

/// The blocks `[record]` may name that the pipeline being loaded does not record: those its
/// variant removed, and those only other variants of the file add (`[variants.V.blocks.NAME]`
/// with NAME not in `parts`) — a record entry for a block a variant adds is checked when that
/// variant is loaded and skipped for the others.
pub(super) fn unrecorded_blocks(root: &Node, parts: &Parts) -> Vec<String> {
    let mut out = parts.removed.clone();
    let variants = root.get("variants").and_then(Node::as_table);
    for (_, v) in variants.into_iter().flatten() {
        let added = v.get("blocks").and_then(Node::as_table);
        for (k, _) in added.into_iter().flatten() {
            if !parts.blocks.iter().any(|(b, _)| b.name == k.name) && !out.contains(&k.name) {
                out.push(k.name.clone());
            }
        }
    }
    out
}

/// `remove_blocks = [...]`: drops the named blocks (each must exist).
fn remove_blocks(cx: &mut Ctx, parts: &mut Parts, rb: &Node) {
    for (name, span) in string_list(cx, rb, "remove_blocks") {
        if let Some(pos) = parts.blocks.iter().position(|(k, _)| k.name == name) {
            parts.blocks.remove(pos);
            parts.removed.push(name);
        } else {
            let names: Vec<&str> = parts.blocks.iter().map(|(k, _)| k.name.as_str()).collect();
            cx.err(
                &span,
                format!(
                    "remove_blocks: no block `{name}`{}",
                    hint(&name, names.iter().copied())
                ),
            );
        }
    }
}

/// `blocks.NAME`: with `type` it replaces (or adds) the block, without it patches its keys.
fn patch_blocks(cx: &mut Ctx, parts: &mut Parts, vb: &[(Key, Node)]) {
    for (k, node) in vb {
        let slot = parts.blocks.iter_mut().find(|(bk, _)| bk.name == k.name);
        if node.get("type").is_some() {
            match slot {
                Some(slot) => slot.1 = node.clone(),
                None => parts.blocks.push((k.clone(), node.clone())),
            }
            continue;
        }
        match slot {
            Some((_, base)) => {
                if let (Some(bt), Some(patch)) = (base.as_table_mut(), node.as_table()) {
                    for (pk, pv) in patch {
                        match bt.iter_mut().find(|(x, _)| x.name == pk.name) {
                            Some(e) => *e = (pk.clone(), pv.clone()),
                            None => bt.push((pk.clone(), pv.clone())),
                        }
                    }
                }
            }
            None => cx.err(
                &k.span,
                format!(
                    "variant block `{}` has no `type` and the base pipeline has no such block to patch",
                    k.name
                ),
            ),
        }
    }
}

/// Drops every wire, loop and metric that touches a removed block.
fn drop_removed(parts: &mut Parts) {
    let removed = &parts.removed;
    let touches = |s: Option<&str>| {
        s.map(|s| {
            removed
                .iter()
                .any(|r| s.split('.').next() == Some(r.as_str()))
        })
        .unwrap_or(false)
    };
    parts.wires.retain(|w| {
        !touches(w.get("from").and_then(Node::as_str))
            && !touches(w.get("to").and_then(Node::as_str))
    });
    parts.loops.retain(|l| {
        !l.get("blocks")
            .and_then(Node::as_array)
            .map(|a| {
                a.iter().any(|b| {
                    b.as_str()
                        .map(|s| removed.iter().any(|r| r == s))
                        .unwrap_or(false)
                })
            })
            .unwrap_or(false)
    });
    parts.metrics.retain(|(_, m)| {
        !touches(m.as_str())
            && !touches(m.get("signal").and_then(Node::as_str))
            && !touches(m.get("reference").and_then(Node::as_str))
    });
}
