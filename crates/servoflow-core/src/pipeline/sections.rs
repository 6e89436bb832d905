//! The sections of a resolved pipeline, each parsed from its (substituted) tables: `[run]`,
//! `[blocks.*]`, `[[wire]]`, `[metrics]` and `[record]`.

use std::ops::Range;

use crate::doc::{Key, Node, Value};

use super::params::substitute;
use super::schema;
use super::syntax::{check_name, port_ref, split_port, string_list, Ctx};
use super::{BlockDef, PortRef, RecordDef, RunDef, WireDef, MAX_TICKS, MAX_WIRE_DELAY};
/// Parses `[run]` (already substituted): `dt`, `duration` and `seed`, and the tick count.
pub(super) fn parse_run(cx: &mut Ctx, r: &Node, seed_override: Option<u64>) -> Option<RunDef> {
    r.as_table()?;
    schema::RUN.check_table(cx, r);
    let pos = |cx: &mut Ctx, key: &str| -> Option<f64> {
        match r.get(key) {
            None => {
                cx.err(&r.span, format!("[run] needs `{key}` (seconds, > 0)"));
                None
            }
            Some(v) => match v.as_f64() {
                Some(x) if x > 0.0 && x.is_finite() => Some(x),
                Some(x) => {
                    cx.err(&v.span, format!("[run] {key} must be > 0 s, got {x}"));
                    None
                }
                None => {
                    cx.err(
                        &v.span,
                        format!(
                            "[run] {key} must be a number of seconds, found {}",
                            v.a_type_name()
                        ),
                    );
                    None
                }
            },
        }
    };
    let dt = pos(cx, "dt");
    let duration = pos(cx, "duration");
    let seed = match r.get("seed") {
        None => 0,
        Some(v) => match v.value {
            Value::Int(i) if i >= 0 => i as u64,
            _ => {
                cx.err(&v.span, "[run] seed must be a non-negative integer");
                0
            }
        },
    };
    let (dt, duration) = (dt?, duration?);
    let ticks = (duration / dt).round();
    if ticks < 1.0 {
        cx.err(
            &r.span,
            format!("[run] duration {duration} s is shorter than one tick of dt {dt} s"),
        );
        return None;
    }
    if ticks.is_nan() || ticks > MAX_TICKS as f64 {
        cx.err(
            &r.span,
            format!(
                "[run] duration / dt gives {ticks:e} ticks, more than the {MAX_TICKS:e} a run may have: \
                 use a larger dt or a shorter duration"
            ),
        );
        return None;
    }
    Some(RunDef {
        dt,
        duration,
        ticks: ticks as u64,
        seed: seed_override.unwrap_or(seed),
    })
}

/// Parses every block (substituting `$name` references): its type, `sample_period` and params.
pub(super) fn parse_blocks(
    cx: &mut Ctx,
    blocks: &[(Key, Node)],
    lookup: &[(Key, Node)],
    run: Option<&RunDef>,
) -> Vec<BlockDef> {
    let mut out = Vec::new();
    for (k, node) in blocks {
        let mut node = node.clone();
        substitute(cx, &mut node, lookup);
        let Some(t) = node.as_table() else {
            cx.err(
                &k.span,
                format!("block `{}` must be a table with type = \"...\"", k.name),
            );
            continue;
        };
        if k.name.contains('.') || k.name.is_empty() {
            cx.err(
                &k.span,
                format!(
                    "block name `{}` must be non-empty and contain no `.`",
                    k.name
                ),
            );
        } else {
            check_name(cx, "block", &k.name, &k.span);
        }
        let Some(tv) = node.get("type") else {
            cx.err(&node.span, format!("block `{}` has no `type`: add type = \"<block type>\" (see `servoflow blocks`)", k.name));
            continue;
        };
        let Some(type_name) = tv.as_str() else {
            cx.err(
                &tv.span,
                format!("`type` must be a string, found {}", tv.a_type_name()),
            );
            continue;
        };
        let period = node
            .get("sample_period")
            .map_or(1, |sp| sample_period(cx, sp, run));
        let params: Vec<(Key, Node)> = t
            .iter()
            .filter(|(pk, _)| pk.name != "type" && pk.name != "sample_period")
            .cloned()
            .collect();
        out.push(BlockDef {
            name: k.clone(),
            type_name: type_name.to_string(),
            type_span: tv.span.clone(),
            params,
            period,
        });
    }
    out
}

/// A block's `sample_period` in base ticks (1 after reporting an error, or without `[run]`).
fn sample_period(cx: &mut Ctx, sp: &Node, run: Option<&RunDef>) -> u64 {
    match sp.as_f64() {
        Some(p) if p > 0.0 => {
            if let Some(run) = run {
                let m = (p / run.dt).round();
                if m < 1.0 || ((m * run.dt - p).abs() > 1e-9 * p.max(run.dt)) {
                    cx.err(
                        &sp.span,
                        format!(
                            "sample_period = {p} s is not an integer multiple of dt = {} s",
                            run.dt
                        ),
                    );
                } else {
                    return m as u64;
                }
            }
            1
        }
        _ => {
            cx.err(
                &sp.span,
                "sample_period must be a positive number of seconds (a multiple of [run] dt)",
            );
            1
        }
    }
}

/// Parses every `[[wire]]`: `from`, `to` and `delay`.
pub(super) fn parse_wires(cx: &mut Ctx, wires_nodes: &[Node]) -> Vec<WireDef> {
    let mut wires = Vec::new();
    for w in wires_nodes {
        schema::WIRE.check_table(cx, w);
        let from = port_ref(cx, w, "from");
        let to = port_ref(cx, w, "to");
        let delay = match w.get("delay") {
            None => 0,
            Some(d) => match d.value {
                Value::Int(i) if (0..=MAX_WIRE_DELAY as i64).contains(&i) => i as u64,
                Value::Int(i) if i > 0 => {
                    cx.err(
                        &d.span,
                        format!("delay = {i} ticks is more than the {MAX_WIRE_DELAY} a wire may have (each tick of delay stores one sample)"),
                    );
                    0
                }
                _ => {
                    cx.err(
                        &d.span,
                        "delay must be a non-negative integer number of ticks",
                    );
                    0
                }
            },
        };
        if let (Some((from, fs)), Some((to, ts))) = (from, to) {
            wires.push(WireDef {
                from,
                to,
                delay,
                span: w.span.clone(),
                from_span: fs,
                to_span: ts,
                delay_span: w.get_entry("delay").map(|(k, _)| k.span.clone()),
            });
        }
    }
    wires
}

/// Parses `[metrics]`: `key = "block.port"` entries (a preset's keys, checked against the
/// registry when the model is built) and `[metrics.NAME]` tables (`$name` references substituted
/// from `lookup`).
#[allow(clippy::type_complexity)]
pub(super) fn parse_metrics(
    cx: &mut Ctx,
    metrics_nodes: &[(Key, Node)],
    lookup: &[(Key, Node)],
) -> (
    Vec<(String, PortRef, Range<usize>)>,
    Vec<crate::metrics::MetricDef>,
) {
    let mut metrics = Vec::new();
    let mut defs = Vec::new();
    for (k, v) in metrics_nodes {
        if v.as_table().is_some() {
            let mut v = v.clone();
            super::params::substitute(cx, &mut v, lookup);
            let mut errs = vec![];
            if let Some(d) =
                crate::metrics::parse_metric_table(k, &v, &mut |s, m| errs.push((s.clone(), m)))
            {
                defs.push(d);
            }
            for (s, m) in errs {
                cx.err(&s, m);
            }
            continue;
        }
        match v.as_str().and_then(split_port) {
            Some(p) => metrics.push((k.name.clone(), p, v.span.clone())),
            None => cx.err(
                &v.span,
                format!(
                    "metric `{}` must name a port as \"block.port\" (a preset key) or be a table [metrics.{}] with signal = \"block.port\"",
                    k.name, k.name
                ),
            ),
        }
    }
    (metrics, defs)
}

/// `[ablate]`: `baseline = "VARIANT"`, which must be a variant of the file.
pub(super) fn parse_ablate(
    cx: &mut Ctx,
    node: Option<&Node>,
    variants: &[String],
) -> Option<(String, Range<usize>)> {
    let node = node?;
    if node.as_table().is_none() {
        cx.err(&node.span, "[ablate] must be a table");
        return None;
    }
    schema::ABLATE.check_table(cx, node);
    let b = node.get("baseline")?;
    match b.as_str() {
        Some(s) if variants.iter().any(|v| v == s) => Some((s.to_string(), b.span.clone())),
        Some(s) => {
            cx.err(
                &b.span,
                format!(
                    "[ablate] baseline: no variant `{s}`{}",
                    crate::diag::hint(s, variants.iter().map(String::as_str))
                ),
            );
            None
        }
        None => {
            cx.err(&b.span, "[ablate] baseline must name a variant as a string");
            None
        }
    }
}

/// Parses `[record]` (`signals = "all"` or a list of ports); ports of `skipped` blocks (removed
/// by the variant, or added only by other variants) are dropped.
pub(super) fn parse_record(cx: &mut Ctx, record: Option<&Node>, skipped: &[String]) -> RecordDef {
    let Some(r) = record else {
        return RecordDef::All;
    };
    schema::RECORD.check_table(cx, r);
    match r.get("signals") {
        None => {
            cx.err(
                &r.span,
                "[record] needs signals = \"all\" or a list of \"block.port\"",
            );
            RecordDef::All
        }
        Some(s) if s.as_str() == Some("all") => RecordDef::All,
        Some(s) => {
            let mut out = vec![];
            for (text, span) in string_list(cx, s, "signals") {
                match split_port(&text) {
                    Some(p) if skipped.contains(&p.block) => {}
                    Some(p) => out.push((p, span)),
                    None => cx.err(
                        &span,
                        format!("`{text}` is not a port: write \"block.port\""),
                    ),
                }
            }
            RecordDef::Signals(out)
        }
    }
}
