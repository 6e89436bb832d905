//! Step 6a: the metrics resolved against the built blocks — the preset keys of `[metrics]`
//! (checked against the registry's presets, with their lengths) expanded into their metrics,
//! then every `[metrics.NAME]` table: ports found, shapes checked (vector, equal lengths with the
//! reference, components in range), the time window turned into ticks.

use std::collections::HashMap;
use std::ops::Range;

use super::{find_output, Instance, PortId};
use crate::diag::{hint, Diagnostic};
use crate::metrics::{MetricDef, ResolvedMetric, SummaryFn};
use crate::pipeline::{split_port, PipelineDef};
use crate::registry::Registry;
use crate::signal::Shape;

/// What resolving a metric reads of the built model.
struct Cx<'a> {
    def: &'a PipelineDef,
    instances: &'a [Instance],
    index: &'a HashMap<&'a str, usize>,
}

impl Cx<'_> {
    /// The length of a numeric output port (`None`: not a vector).
    fn width(&self, id: PortId) -> Option<usize> {
        match self.instances[id.block].output_shapes[id.port] {
            Shape::Vector(Some(n)) => Some(n),
            _ => None,
        }
    }
}

/// The metrics of `def` in table order (the presets' first, in registration order, then the
/// `[metrics.NAME]` tables in file order) and the summary writers of the presets used.
pub(super) fn resolve_metrics(
    def: &PipelineDef,
    instances: &[Instance],
    index: &HashMap<&str, usize>,
    registry: &Registry,
    errors: &mut Vec<Diagnostic>,
) -> (Vec<ResolvedMetric>, Vec<SummaryFn>) {
    let cx = Cx {
        def,
        instances,
        index,
    };
    let (keyed, used) = preset_keys(&cx, registry, errors);
    let (mut metrics, summaries) = preset_metrics(&cx, registry, &keyed, &used);
    for m in &def.metric_defs {
        let name = &m.spec.name;
        if metrics
            .iter()
            .any(|x: &ResolvedMetric| &x.spec.name == name)
        {
            errors.push(def.source.diag(
                m.span.start,
                format!("[metrics.{name}]: a metric `{name}` is already defined by the [metrics] keys of a preset; choose another name"),
            ));
            continue;
        }
        metrics.extend(table_metric(&cx, m, errors));
    }
    (metrics, summaries)
}

/// The `[metrics]` preset keys: each key's port, and which presets are used.
fn preset_keys<'r>(
    cx: &Cx<'_>,
    registry: &'r Registry,
    errors: &mut Vec<Diagnostic>,
) -> (HashMap<&'r str, PortId>, Vec<bool>) {
    let (def, src) = (cx.def, &cx.def.source);
    let mut keyed: HashMap<&str, PortId> = HashMap::new();
    let mut used = vec![false; registry.metric_presets().len()];
    for (k, p, span) in &def.metrics {
        let Some((pi, key)) = registry.metric_key(k) else {
            let known: Vec<&str> = registry
                .metric_presets()
                .iter()
                .flat_map(|p| p.keys.iter().map(|k| k.name))
                .collect();
            errors.push(src.diag(
                span.start,
                format!(
                    "unknown metric key `{k}`{}; declare a metric of your own as a table: \
                     [metrics.{k}] with signal = \"block.port\"",
                    hint(k, known.iter().copied())
                ),
            ));
            continue;
        };
        let Some(id) = find_output(src, cx.index, cx.instances, p, span, errors) else {
            continue;
        };
        match (cx.instances[id.block].output_shapes[id.port], key.len) {
            (Shape::Vector(Some(n)), Some(w)) if n != w => errors.push(src.diag(
                span.start,
                format!("metric `{k}` needs a vector[{w}] port, `{p}` is vector[{n}]"),
            )),
            (Shape::Vector(_), _) => {
                used[pi] = true;
                keyed.insert(key.name, id);
            }
            (shape, _) => errors.push(src.diag(
                span.start,
                format!("metric `{k}` needs a numeric port, `{p}` is {shape}"),
            )),
        }
    }
    (keyed, used)
}

/// The metrics of the presets used, with the ports their keys named (a metric whose signal or
/// reference key is missing has none: it is reported as absent).
fn preset_metrics(
    cx: &Cx<'_>,
    registry: &Registry,
    keyed: &HashMap<&str, PortId>,
    used: &[bool],
) -> (Vec<ResolvedMetric>, Vec<SummaryFn>) {
    let mut metrics = vec![];
    let mut summaries = vec![];
    for (pi, preset) in registry.metric_presets().iter().enumerate() {
        if !used[pi] {
            continue;
        }
        summaries.push(preset.summary);
        for pm in &preset.metrics {
            let signal = keyed.get(pm.signal).copied();
            let reference = pm.reference.map(|r| keyed.get(r).copied());
            let present = signal.is_some() && reference.is_none_or(|r| r.is_some());
            let n = signal.and_then(|id| cx.width(id)).unwrap_or(0);
            metrics.push(ResolvedMetric {
                spec: pm.spec.clone(),
                signal: signal.filter(|_| present).map(|id| (id.block, id.port)),
                reference: reference
                    .flatten()
                    .filter(|_| present)
                    .map(|id| (id.block, id.port)),
                components: if present { (0..n).collect() } else { vec![] },
                k_from: 0,
                k_to: u64::MAX,
            });
        }
    }
    (metrics, summaries)
}

/// One `[metrics.NAME]` table resolved: its ports, components and tick window (`None` after
/// reporting what is wrong).
fn table_metric(
    cx: &Cx<'_>,
    m: &MetricDef,
    errors: &mut Vec<Diagnostic>,
) -> Option<ResolvedMetric> {
    let (sid, n, reference) = table_ports(cx, m, errors)?;
    let components = table_components(cx, m, n, errors)?;
    let (k_from, k_to) = table_window(cx, m, errors)?;
    Some(ResolvedMetric {
        spec: m.spec.clone(),
        signal: Some((sid.block, sid.port)),
        reference: reference.map(|r| (r.block, r.port)),
        components,
        k_from,
        k_to,
    })
}

/// A table's signal port, its length, and its reference port (of the same length).
fn table_ports(
    cx: &Cx<'_>,
    m: &MetricDef,
    errors: &mut Vec<Diagnostic>,
) -> Option<(PortId, usize, Option<PortId>)> {
    let (src, name) = (&cx.def.source, &m.spec.name);
    let port = |(text, span): &(String, Range<usize>), errors: &mut Vec<Diagnostic>| {
        let r = split_port(text)?;
        let id = find_output(src, cx.index, cx.instances, &r, span, errors)?;
        match cx.width(id) {
            Some(n) => Some((id, n)),
            None => {
                errors.push(src.diag(
                    span.start,
                    format!(
                        "[metrics.{name}]: `{text}` is {}, a metric needs a numeric (vector) port",
                        cx.instances[id.block].output_shapes[id.port]
                    ),
                ));
                None
            }
        }
    };
    let signal = port(&m.signal, errors);
    let reference = m.reference.as_ref().map(|r| (port(r, errors), &r.1));
    let (sid, n) = signal?;
    let reference = match reference {
        None => None,
        Some((None, _)) => return None,
        Some((Some((_, rn)), span)) if rn != n => {
            errors.push(src.diag(
                span.start,
                format!(
                    "[metrics.{name}]: the reference `{}` is vector[{rn}] but the signal `{}` is vector[{n}]; they must have equal lengths",
                    m.reference.as_ref().map(|r| r.0.as_str()).unwrap_or(""),
                    m.signal.0
                ),
            ));
            return None;
        }
        Some((Some((rid, _)), _)) => Some(rid),
    };
    Some((sid, n, reference))
}

/// A table's components (default: all `n`), each in range, not none.
fn table_components(
    cx: &Cx<'_>,
    m: &MetricDef,
    n: usize,
    errors: &mut Vec<Diagnostic>,
) -> Option<Vec<usize>> {
    let (src, name) = (&cx.def.source, &m.spec.name);
    let components = match &m.spec.components {
        None => (0..n).collect(),
        Some(c) => {
            if let Some(bad) = c.iter().find(|&&i| i >= n) {
                let span = m.components_span.as_ref().unwrap_or(&m.span);
                errors.push(src.diag(
                    span.start,
                    format!(
                        "[metrics.{name}] components: index {bad} is out of range: `{}` has {n} component{} (0 … {})",
                        m.signal.0,
                        if n == 1 { "" } else { "s" },
                        n.saturating_sub(1)
                    ),
                ));
                return None;
            }
            c.clone()
        }
    };
    if components.is_empty() {
        errors.push(src.diag(
            m.signal.1.start,
            format!(
                "[metrics.{name}]: `{}` has length 0, there is nothing to measure",
                m.signal.0
            ),
        ));
        return None;
    }
    Some(components)
}

/// A table's window `from`/`to` as ticks (first, last), which must hold a tick of the run.
fn table_window(cx: &Cx<'_>, m: &MetricDef, errors: &mut Vec<Diagnostic>) -> Option<(u64, u64)> {
    let (def, name) = (cx.def, &m.spec.name);
    let dt = def.run.dt;
    let k_from = m
        .spec
        .from
        .map(|f| (f / dt - 1e-9).ceil().max(0.0) as u64)
        .unwrap_or(0);
    let k_to = m
        .spec
        .to
        .map(|t| (t / dt + 1e-9).floor() as u64)
        .unwrap_or(u64::MAX);
    let last = def.run.ticks.saturating_sub(1);
    let first_sample = k_from + u64::from(m.spec.rate.is_some() && k_from == 0);
    if first_sample > last.min(k_to) {
        let span = m.from_span.as_ref().unwrap_or(&m.span);
        errors.push(def.source.diag(
            span.start,
            format!(
                "[metrics.{name}]: its window holds no tick of the run (ticks 0 … {last}, t ≤ {} s); move `from`/`to` inside the run",
                last as f64 * dt
            ),
        ));
        return None;
    }
    Some((k_from, k_to))
}
