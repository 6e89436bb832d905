//! `[params]`: the named values, a variant's new values, `--set name=VALUE` overrides, and the
//! substitution of `"$name"` references.

use std::ops::Range;

use crate::diag::hint;
use crate::doc::{self, Key, Node, Value};

use super::syntax::Ctx;

/// The `[params]` table (empty if there is none; an error if it is not a table) and the span of
/// its header (where `--set` errors point).
pub(super) fn read_params(cx: &mut Ctx, root: &Node) -> (Vec<(Key, Node)>, Range<usize>) {
    let span = root
        .get_entry("params")
        .map(|(k, _)| k.span.clone())
        .unwrap_or(0..0);
    let params = match root.get("params") {
        Some(n) => match n.as_table() {
            Some(t) => {
                for (k, v) in t {
                    if let Some(s) = v.as_str().filter(|s| s.starts_with('$')) {
                        cx.err(
                            &v.span,
                            format!(
                                "`{} = \"{s}\"`: [params] values are literal, a `$name` reference works only outside [params] (in [run], blocks and loops); write the value itself",
                                k.name
                            ),
                        );
                    }
                }
                t.clone()
            }
            None => {
                cx.err(&n.span, "[params] must be a table of named values");
                vec![]
            }
        },
        None => vec![],
    };
    (params, span)
}

/// A variant's `params = { ... }`: each name must exist in `[params]`.
pub(super) fn apply_variant_params(cx: &mut Ctx, params: &mut [(Key, Node)], variant: &Node) {
    if let Some(vp) = variant.get("params") {
        match vp.as_table() {
            Some(t) => {
                for (k, val) in t {
                    set_param(cx, params, k, val.clone());
                }
            }
            None => cx.err(&vp.span, "a variant's `params` must be a table"),
        }
    }
}

/// Applies `--set name=VALUE` overrides in order; errors point at `[params]` (`params_span`).
pub(super) fn apply_sets(
    cx: &mut Ctx,
    params: &mut [(Key, Node)],
    sets: &[(String, String)],
    params_span: &Range<usize>,
) {
    for (name, text) in sets {
        let value = doc::parse_cli_value(text);
        let mut non_finite = None;
        Node::synthetic(value.clone()).visit_floats(&mut |x, _| {
            if !x.is_finite() {
                non_finite.get_or_insert(x);
            }
        });
        // A number TOML cannot hold (`1e400`) arrives as text: it is a number all the same.
        if let (Value::Str(_), Ok(x)) = (&value, text.trim().parse::<f64>()) {
            if !x.is_finite() {
                non_finite = Some(x);
            }
        }
        match params.iter_mut().find(|(k, _)| &k.name == name) {
            Some((k, _)) if non_finite.is_some() => cx.err(
                &k.span,
                format!(
                    "--set {name}={text}: the number {} is not finite: every number in a pipeline must be finite",
                    non_finite.unwrap_or_default()
                ),
            ),
            Some((_, slot)) => slot.value = value,
            None => {
                let names: Vec<&str> = params.iter().map(|(k, _)| k.name.as_str()).collect();
                cx.err(
                    params_span,
                    format!(
                        "--set {name}={text}: [params] has no `{name}`{}; add it to [params] first",
                        hint(name, names.iter().copied())
                    ),
                );
            }
        }
    }
}

fn set_param(cx: &mut Ctx, params: &mut [(Key, Node)], k: &Key, val: Node) {
    match params.iter_mut().find(|(pk, _)| pk.name == k.name) {
        Some((_, slot)) => *slot = val,
        None => {
            let names: Vec<&str> = params.iter().map(|(pk, _)| pk.name.as_str()).collect();
            cx.err(
                &k.span,
                format!(
                    "variant sets `{}`, which [params] does not have{}",
                    k.name,
                    hint(&k.name, names.iter().copied())
                ),
            );
        }
    }
}

/// Replaces every string `"$name"` in the tree by the param's value (keeping the position of the reference).
pub(super) fn substitute(cx: &mut Ctx, node: &mut Node, params: &[(Key, Node)]) {
    match &mut node.value {
        Value::Str(s) if s.starts_with('$') => {
            let name = &s[1..];
            match params.iter().find(|(k, _)| k.name == name) {
                Some((_, v)) => {
                    let span = node.span.clone();
                    *node = v.clone();
                    node.span = span;
                }
                None => {
                    let names: Vec<&str> = params.iter().map(|(k, _)| k.name.as_str()).collect();
                    let msg = format!(
                        "unknown parameter `${name}`: [params] has no `{name}`{}",
                        hint(name, names.iter().copied())
                    );
                    cx.err(&node.span, msg);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|n| substitute(cx, n, params)),
        Value::Table(t) => t.iter_mut().for_each(|(_, n)| substitute(cx, n, params)),
        _ => {}
    }
}

/// The run seed before `[run]` is parsed: `--seed`, else `[run] seed` (a literal or a `$param`,
/// whose last `--set` wins as it does for the run itself).
pub(super) fn run_seed(
    root: &Node,
    params: &[(Key, Node)],
    sets: &[(String, String)],
    over: Option<u64>,
) -> u64 {
    if let Some(s) = over {
        return s;
    }
    let node = root.get("run").and_then(|r| r.get("seed"));
    let value = match node.map(|n| &n.value) {
        Some(Value::Str(s)) if s.starts_with('$') => {
            let name = &s[1..];
            match sets.iter().rev().find(|(n, _)| n == name) {
                Some((_, text)) => Some(doc::parse_cli_value(text)),
                None => params
                    .iter()
                    .find(|(k, _)| k.name == name)
                    .map(|(_, v)| v.value.clone()),
            }
        }
        other => other.cloned(),
    };
    match value {
        Some(Value::Int(i)) if i >= 0 => i as u64,
        _ => 0,
    }
}
