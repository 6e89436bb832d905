//! Metric presets: a crate registers named `[metrics]` keys (`key = "block.port"`, each with an
//! optional required vector length) that expand into ordinary metric declarations, and a function
//! that writes its own `summary.json` keys from their values. The framework itself registers
//! none, so it names no metric.

use serde_json::{Map, Value};

use super::{MetricResult, MetricSpec};

/// Writes a preset's `summary.json` entries from the run's metric values (all of them, in
/// declaration order; find the preset's own by name).
pub type SummaryFn = fn(&[MetricResult], &mut Map<String, Value>);

/// One `[metrics]` key a preset accepts.
#[derive(Clone, Debug, PartialEq)]
pub struct PresetKey {
    /// The key as written in `[metrics]`.
    pub name: &'static str,
    /// What the port carries, with its unit (for error messages and docs).
    pub doc: &'static str,
    /// The vector length the port must have, if fixed.
    pub len: Option<usize>,
}

/// A metric a preset declares, reading its keys' ports.
#[derive(Clone, Debug, PartialEq)]
pub struct PresetMetric {
    /// The declaration.
    pub spec: MetricSpec,
    /// The key whose port is the signal.
    pub signal: &'static str,
    /// The key whose port is the reference, if any.
    pub reference: Option<&'static str>,
}

/// A set of `[metrics]` keys and the metrics they stand for. A pipeline that writes any of the
/// keys gets every metric of the preset: those whose keys it does not name have no value (their
/// table cells stay empty), so every variant of an ablation has the same columns.
#[derive(Clone, Debug)]
pub struct MetricPreset {
    /// The preset's name (for messages).
    pub name: &'static str,
    /// The keys it accepts.
    pub keys: Vec<PresetKey>,
    /// The metrics, in table order.
    pub metrics: Vec<PresetMetric>,
    /// Its `summary.json` entries.
    pub summary: SummaryFn,
}
