//! Running the study's grid: every run built from the plan alone, in parallel on a rayon pool,
//! results collected in grid order (so nothing depends on `--jobs` or on thread scheduling).

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde_json::{json, Value};
use servoflow_core::diag::Source;
use servoflow_core::metrics::{Column, MetricResult, MetricSpec, TableRole};
use servoflow_core::pipeline::load;
use servoflow_core::{model, Registry};

use super::grid::StudyPlan;
use crate::run::{run_model_with, WriteOptions};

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

/// Runs run `j` of the plan.
pub fn run_one(plan: &StudyPlan, j: usize, src: &Source, reg: &Registry) -> StudyRun {
    let fail = |m: String| StudyRun {
        index: j,
        completed: false,
        values: vec![None; plan.metrics.len()],
        message: Some(m),
    };
    let model = match load(src, &plan.load_options(j)).and_then(|d| model::build(d, reg)) {
        Ok(m) => m,
        Err(d) => return fail(d.to_string()),
    };
    let write = WriteOptions {
        signals: false,
        plots: false,
    };
    match run_model_with(model, None, &mut |_, _| {}, write) {
        Ok(o) => {
            let cols = result_columns(&o.sim.metrics().results());
            StudyRun {
                index: j,
                completed: o.error.is_none(),
                values: plan.metrics.iter().map(|m| cols.get(m).copied()).collect(),
                message: o.error,
            }
        }
        Err(e) => fail(e),
    }
}

/// Runs the grid indices `indices` on `jobs` threads; results in the order of `indices`.
pub fn run_all(
    plan: &StudyPlan,
    indices: &[usize],
    src: &Source,
    reg: &Registry,
    jobs: usize,
    bar: &indicatif::ProgressBar,
) -> Result<Vec<StudyRun>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .thread_name(|i| format!("servoflow-study-{i}"))
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    Ok(pool.install(|| {
        indices
            .par_iter()
            .map(|&j| {
                let r = run_one(plan, j, src, reg);
                bar.inc(1);
                r
            })
            .collect()
    }))
}
