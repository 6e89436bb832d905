//! Metrics as data: what a pipeline's `[metrics.NAME]` tables declare, how a run reduces them
//! tick by tick ([`MetricsAcc`], no allocation per tick), and the presets other crates register
//! for the short `[metrics] key = "block.port"` form.
//!
//! A metric reads one signal `x_k` (a vector port, any length), optionally minus a reference
//! `r_k` of the same length, optionally restricted to some components, optionally differenced
//! tick to tick (`rate`). Each tick in its time window gives one sample: the Euclidean norm of
//! that vector, or (with `per_component`) each selected component on its own, signed. The
//! reductions (`min`, `max`, `mean`, `rms`, `final`, `std`, `integral`) are taken over those
//! samples. The framework knows no metric by name: the names, units and table titles all come
//! from the pipeline file (or from a registered [`MetricPreset`]).

mod acc;
mod parse;
mod preset;

pub use acc::{MetricResult, MetricsAcc, ResolvedMetric};
pub use parse::{parse_metric_table, MetricDef, METRIC_TABLE_KEYS};
pub use preset::{MetricPreset, PresetKey, PresetMetric, SummaryFn};

/// A reduction of a metric's samples over the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reduction {
    /// The smallest sample.
    Min,
    /// The largest sample (NaN if any sample is NaN, so a diverged run cannot look good).
    Max,
    /// The arithmetic mean of the samples.
    Mean,
    /// The root mean square of the samples.
    Rms,
    /// The last sample (for a window reaching the end of the run: row N−1).
    Final,
    /// The population standard deviation of the samples, √(mean(x²) − mean(x)²) computed
    /// stably (Welford).
    Std,
    /// Σ x_k · dt over the samples (units of the metric times seconds; e.g. IAE for ‖e‖).
    Integral,
}

impl Reduction {
    /// Every reduction, in the order `docs/pipeline-format.md` lists them.
    pub const ALL: [Reduction; 7] = [
        Reduction::Min,
        Reduction::Max,
        Reduction::Mean,
        Reduction::Rms,
        Reduction::Final,
        Reduction::Std,
        Reduction::Integral,
    ];

    /// The name as written in `reduce = [...]`, in column names and in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Reduction::Min => "min",
            Reduction::Max => "max",
            Reduction::Mean => "mean",
            Reduction::Rms => "rms",
            Reduction::Final => "final",
            Reduction::Std => "std",
            Reduction::Integral => "integral",
        }
    }

    /// The name in table titles (`RMS` in capitals, the others as written).
    pub fn title(self) -> &'static str {
        match self {
            Reduction::Rms => "RMS",
            r => r.name(),
        }
    }

    /// The reduction called `name`.
    pub fn parse(name: &str) -> Option<Reduction> {
        Reduction::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// What a metric's per-tick vector is taken of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rate {
    /// The tick-to-tick change y_k − y_{k−1} (same unit as the signal), for k ≥ 1.
    PerTick,
    /// The rate (y_k − y_{k−1}) / dt (signal unit per second, dt the base tick), for k ≥ 1.
    PerSecond,
}

impl Rate {
    /// The value as written in `rate = "..."`.
    pub fn name(self) -> &'static str {
        match self {
            Rate::PerTick => "per_tick",
            Rate::PerSecond => "per_second",
        }
    }
}

/// How a metric appears in `ablate`'s tables (`ablation.csv`, `sweep.csv`, `ablation.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableRole {
    /// `table = "compare"` (the default): the mean over seeds, `_std`, the 95 % interval and the
    /// change against the baseline variant.
    Compare,
    /// `table = "brief"`: the mean over seeds and `_std` only, after the compared metrics.
    Brief,
    /// `table = "none"`: in `summary.json` only.
    None,
}

impl TableRole {
    /// The value as written in `table = "..."`.
    pub fn name(self) -> &'static str {
        match self {
            TableRole::Compare => "compare",
            TableRole::Brief => "brief",
            TableRole::None => "none",
        }
    }
}

/// A metric's declaration without its sources: name, reductions, window, components, rate and
/// how tables show it.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricSpec {
    /// The metric's name: the key in `summary.json`'s `"metrics"` and the column prefix.
    pub name: String,
    /// The reductions computed (and written to `summary.json`), in order.
    pub reduce: Vec<Reduction>,
    /// The reductions shown in `ablate`'s tables (a subset of `reduce`; default all of them).
    pub columns: Vec<Reduction>,
    /// The unit appended to column names (`error_max_px`); none: `error_max`.
    pub unit: Option<String>,
    /// Start of the time window (s): only ticks with t_k ≥ `from` give samples.
    pub from: Option<f64>,
    /// End of the time window (s): only ticks with t_k ≤ `to` give samples.
    pub to: Option<f64>,
    /// The components of the vector the metric reads (0-based; default all).
    pub components: Option<Vec<usize>>,
    /// Reduce each selected component's signed value on its own instead of the norm.
    pub per_component: bool,
    /// Take the metric of the tick-to-tick change instead of the value.
    pub rate: Option<Rate>,
    /// How `ablate` tabulates it.
    pub table: TableRole,
    /// Column title in `ablation.md`: `{}` stands for the reduction (default `"{} NAME [UNIT]"`).
    pub title: Option<String>,
    /// Decimals in `ablation.md` (default 3).
    pub digits: usize,
    /// Whether `summary.json`'s `"metrics"` object carries it (a preset writes its own keys).
    pub in_summary: bool,
}

impl MetricSpec {
    /// A metric called `name` with the given reductions and every other setting at its default.
    pub fn new(name: &str, reduce: &[Reduction]) -> Self {
        MetricSpec {
            name: name.to_string(),
            reduce: reduce.to_vec(),
            columns: reduce.to_vec(),
            unit: None,
            from: None,
            to: None,
            components: None,
            per_component: false,
            rate: None,
            table: TableRole::Compare,
            title: None,
            digits: 3,
            in_summary: true,
        }
    }

    /// The `ablate` table columns of this metric for a signal of `width` selected components
    /// (per component: one column per component and reduction, reductions outermost).
    pub fn table_columns(&self, components: &[usize]) -> Vec<Column> {
        if self.table == TableRole::None {
            return vec![];
        }
        let unit = self
            .unit
            .as_deref()
            .map(|u| format!("_{u}"))
            .unwrap_or_default();
        let mut out = vec![];
        for &r in &self.columns {
            let Some(slot) = self.reduce.iter().position(|x| *x == r) else {
                continue;
            };
            let comps: Vec<Option<usize>> = if self.per_component {
                components.iter().map(|&c| Some(c)).collect()
            } else {
                vec![None]
            };
            for (ci, c) in comps.into_iter().enumerate() {
                let suffix = c.map(|c| format!("[{c}]")).unwrap_or_default();
                out.push(Column {
                    name: format!("{}_{}{unit}{suffix}", self.name, r.name()),
                    metric: self.name.clone(),
                    reduction: r,
                    slot,
                    component: c.map(|_| ci),
                    title: self.title_of(r, c),
                    table: self.table,
                    digits: self.digits,
                });
            }
        }
        out
    }

    /// The `ablation.md` title of reduction `r` (of component `c`).
    fn title_of(&self, r: Reduction, c: Option<usize>) -> String {
        let base = match &self.title {
            Some(t) => t.replace("{}", r.title()),
            None => {
                let unit = self
                    .unit
                    .as_deref()
                    .map(|u| format!(" [{u}]"))
                    .unwrap_or_default();
                format!("{} {}{unit}", r.title(), self.name)
            }
        };
        match c {
            Some(c) => format!("{base} ({c})"),
            None => base,
        }
    }
}

/// One column of `ablate`'s tables: a metric's reduction (of one component).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Column {
    /// The CSV column name: `NAME_REDUCTION_UNIT` (`NAME_REDUCTION` without a unit), with `[i]`
    /// for component i of a per-component metric.
    pub name: String,
    /// The metric's name.
    pub metric: String,
    /// The reduction.
    #[serde(with = "reduction_serde")]
    pub reduction: Reduction,
    /// Index of the reduction in the metric's `reduce` list.
    pub slot: usize,
    /// Index among the selected components (per-component metrics only).
    pub component: Option<usize>,
    /// The `ablation.md` title (with its unit in brackets, if any).
    pub title: String,
    /// How the table shows it.
    #[serde(with = "role_serde")]
    pub table: TableRole,
    /// Decimals in `ablation.md`.
    pub digits: usize,
}

mod reduction_serde {
    use super::Reduction;
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(r: &Reduction, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(r.name())
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Reduction, D::Error> {
        let s = String::deserialize(d)?;
        Reduction::parse(&s).ok_or_else(|| serde::de::Error::custom(format!("reduction `{s}`")))
    }
}

mod role_serde {
    use super::TableRole;
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(r: &TableRole, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(r.name())
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TableRole, D::Error> {
        match String::deserialize(d)?.as_str() {
            "compare" => Ok(TableRole::Compare),
            "brief" => Ok(TableRole::Brief),
            "none" => Ok(TableRole::None),
            s => Err(serde::de::Error::custom(format!("table role `{s}`"))),
        }
    }
}

/// A number for JSON: finite numbers as numbers, NaN and ±inf as strings (JSON has neither), so
/// the file stays valid and the problem visible.
pub fn json_num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::json!(x.to_string())
    }
}
