//! Running one run of the study's grid, built from the plan alone (the grid runs in parallel
//! through [`crate::ablate::par_grid`], results in grid order), and the metric columns it yields.

use std::collections::BTreeMap;

use serde_json::{json, Value};
use servoflow_core::diag::Source;
use servoflow_core::metrics::{Column, MetricResult, MetricSpec, TableRole};
use servoflow_core::Registry;

use super::grid::StudyPlan;
use crate::ablate::load_and_run;
use crate::run::WriteOptions;

/// The metrics of one run of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyRun {
    /// Grid index.
    pub index: usize,
    /// Whether the run completed.
    pub completed: bool,
    /// One value per metric column of the plan (`None`: the run does not produce it).
    pub values: Vec<Option<f64>>,
    /// Why it failed, if it did.
    pub message: Option<String>,
}

impl StudyRun {
    /// As JSON; numbers as text in Rust's shortest round-trip form, so a merged table equals
    /// the single run's byte for byte.
    pub fn to_json(&self, plan: &StudyPlan) -> Value {
        let values: serde_json::Map<String, Value> = plan
            .metrics
            .iter()
            .zip(&self.values)
            .map(|(k, v)| {
                (
                    k.clone(),
                    v.map(|x| json!(format!("{x:?}"))).unwrap_or(Value::Null),
                )
            })
            .collect();
        json!({
            "index": self.index,
            "completed": self.completed,
            "values": values,
            "message": self.message,
        })
    }

    /// Reads what [`StudyRun::to_json`] wrote.
    pub fn from_json(v: &Value, plan: &StudyPlan) -> Option<StudyRun> {
        let vals = v.get("values")?.as_object()?;
        Some(StudyRun {
            index: v.get("index")?.as_u64()? as usize,
            completed: v.get("completed")?.as_bool()?,
            values: plan
                .metrics
                .iter()
                .map(|k| {
                    vals.get(k)
                        .and_then(|x| x.as_str())
                        .and_then(|s| s.parse().ok())
                })
                .collect(),
            message: v.get("message").and_then(Value::as_str).map(str::to_string),
        })
    }
}

/// Every column a metric provides, named as in `ablation.csv` (`NAME_REDUCTION_UNIT`, with `[i]`
/// per component), for each of its reductions whatever its `table` role: a study may plot a
/// metric that `ablate` leaves out of its tables.
pub fn all_columns(spec: &MetricSpec, components: &[usize]) -> Vec<Column> {
    let mut spec = spec.clone();
    spec.table = TableRole::Compare;
    spec.columns = spec.reduce.clone();
    spec.table_columns(components)
}

/// The column names a built model declares (every metric, every reduction).
pub fn model_columns(m: &servoflow_core::Model) -> Vec<String> {
    m.metrics
        .iter()
        .flat_map(|r| all_columns(&r.spec, &r.components))
        .map(|c| c.name)
        .collect()
}

/// The values of a finished run's metrics, by column name (a metric without samples: absent).
pub fn result_columns(results: &[MetricResult]) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    for r in results {
        for c in all_columns(&r.spec, &r.components) {
            if let Some(v) = r.get(c.reduction, c.component) {
                out.insert(c.name, v);
            }
        }
    }
    out
}

/// Runs run `j` of the plan (through the ablation's execution path, writing nothing).
pub fn run_one(plan: &StudyPlan, j: usize, src: &Source, reg: &Registry) -> StudyRun {
    let write = WriteOptions {
        signals: false,
        plots: false,
    };
    match load_and_run(src, None, &plan.load_options(j), reg, None, write) {
        Ok(o) => {
            let cols = result_columns(&o.sim.metrics().results());
            StudyRun {
                index: j,
                completed: o.error.is_none(),
                values: plan.metrics.iter().map(|m| cols.get(m).copied()).collect(),
                message: o.error,
            }
        }
        Err(m) => StudyRun {
            index: j,
            completed: false,
            values: vec![None; plan.metrics.len()],
            message: Some(m),
        },
    }
}
