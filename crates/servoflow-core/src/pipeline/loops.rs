//! `[[loop]]`: the policy that resolves an algebraic loop (`fixed_point` or `delay`).

use crate::diag::hint;
use crate::doc::{Node, Value};

use super::schema;
use super::syntax::{check_name, split_port, string_list, Ctx};
use super::{LoopDef, LoopPolicy};

/// Parses one `[[loop]]` table (already substituted); `None` after reporting an error.
pub(super) fn parse_loop(cx: &mut Ctx, l: &Node) -> Option<LoopDef> {
    l.as_table()?;
    schema::LOOP.check_table(cx, l);
    let mut blocks: Vec<String> = match l.get("blocks") {
        Some(b) => string_list(cx, b, "blocks")
            .into_iter()
            .map(|(s, _)| s)
            .collect(),
        None => {
            cx.err(
                &l.span,
                "[[loop]] needs blocks = [\"a\", \"b\", ...]: exactly the blocks of the loop",
            );
            return None;
        }
    };
    blocks.sort();
    blocks.dedup();
    let name = match l.get("name") {
        Some(n) => match n.as_str() {
            Some(s) => {
                check_name(cx, "loop", s, &n.span);
                s.to_string()
            }
            None => {
                cx.err(&n.span, "a loop's `name` must be a string");
                blocks.join("+")
            }
        },
        None => blocks.join("+"),
    };
    let policy = match l.get("policy").map(|p| (p.as_str(), p.span.clone())) {
        Some((Some("fixed_point"), _)) => fixed_point(cx, l),
        Some((Some("delay"), _)) => delay(cx, l)?,
        Some((other, span)) => {
            let o = other.unwrap_or("");
            cx.err(
                &span,
                format!(
                    "unknown loop policy `{o}`{}",
                    hint(o, ["fixed_point", "delay"])
                ),
            );
            return None;
        }
        None => {
            cx.err(
                &l.span,
                "[[loop]] needs policy = \"fixed_point\" or \"delay\"",
            );
            return None;
        }
    };
    Some(LoopDef {
        name,
        blocks,
        policy,
        span: l.span.clone(),
    })
}

/// `policy = "fixed_point"` with its `tolerance`, `max_iterations` and `on_nonconvergence`.
fn fixed_point(cx: &mut Ctx, l: &Node) -> LoopPolicy {
    let tolerance = match l.get("tolerance") {
        None => 1e-12,
        Some(t) => match t.as_f64() {
            Some(x) if x > 0.0 => x,
            _ => {
                cx.err(&t.span, "tolerance must be a positive number");
                1e-12
            }
        },
    };
    let max_iterations = match l.get("max_iterations") {
        None => 50,
        Some(m) => match m.value {
            Value::Int(i) if (1..=1_000_000).contains(&i) => i as u32,
            _ => {
                cx.err(&m.span, "max_iterations must be an integer ≥ 1");
                50
            }
        },
    };
    let record = match l.get("on_nonconvergence") {
        None => false,
        Some(o) => match o.as_str() {
            Some("error") => false,
            Some("record") => true,
            _ => {
                cx.err(&o.span, "on_nonconvergence must be \"error\" or \"record\"");
                false
            }
        },
    };
    LoopPolicy::FixedPoint {
        tolerance,
        max_iterations,
        record,
    }
}

/// `policy = "delay"` with its `wire = "a.out -> b.in"`.
fn delay(cx: &mut Ctx, l: &Node) -> Option<LoopPolicy> {
    let Some(w) = l.get("wire") else {
        cx.err(
            &l.span,
            "policy = \"delay\" needs wire = \"a.out -> b.in\" (the wire that gets a unit delay)",
        );
        return None;
    };
    let parsed = w.as_str().and_then(|s| {
        let (a, b) = s.split_once("->")?;
        Some((split_port(a)?, split_port(b)?))
    });
    match parsed {
        Some(p) => Some(LoopPolicy::Delay { wire: p }),
        None => {
            cx.err(&w.span, "wire must read \"a.out -> b.in\"");
            None
        }
    }
}
