//! Running the study's grid: every run built from the plan alone, in parallel on a rayon pool,
//! results collected in grid order (so nothing depends on `--jobs` or on thread scheduling).

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde_json::{json, Value};
use servoflow_core::diag::Source;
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
                .map(|k| vals.get(k).and_then(|x| x.as_str()).and_then(|s| s.parse().ok()))
                .collect(),
            message: v.get("message").and_then(Value::as_str).map(str::to_string),
        })
    }
}

/// Every table column a run's summary provides, by its `ablation.csv` name
/// (`NAME_REDUCTION_UNIT`): the entries of `"metrics": {NAME: {REDUCTION: value}}`, with the unit
/// the pipeline's `[metrics.NAME]` declares, and the first contract's summary keys
/// (`error_norm_px` → `error_max_px`, …).
pub fn summary_columns(summary: &Value, units: &BTreeMap<String, String>) -> BTreeMap<String, f64> {
    let mut out = BTreeMap::new();
    let num = |v: &Value| match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.parse().ok(),
        _ => None,
    };
    if let Some(ms) = summary.get("metrics").and_then(Value::as_object) {
        for (name, reds) in ms {
            let unit = units.get(name).map(|u| format!("_{u}")).unwrap_or_default();
            for (red, v) in reds.as_object().into_iter().flatten() {
                if let Some(x) = num(v) {
                    out.insert(format!("{name}_{red}{unit}"), x);
                }
            }
        }
    }
    // The first contract's keys (interface.md "Output files").
    let legacy = [
        ("error_norm_px", "max", "error_max_px"),
        ("error_norm_px", "mean", "error_mean_px"),
        ("error_norm_px", "rms", "error_rms_px"),
        ("depth_error_m", "rms", "depth_error_rms_m"),
        ("target_velocity_error_mps", "norm_rms", "target_velocity_error_rms_mps"),
    ];
    for (key, red, col) in legacy {
        if let Some(x) = summary.get(key).and_then(|o| o.get(red)).and_then(num) {
            out.entry(col.to_string()).or_insert(x);
        }
    }
    out
}

/// The units the resolved pipeline declares for its `[metrics.NAME]` tables.
pub fn metric_units(resolved_toml: &str) -> BTreeMap<String, String> {
    let Ok(t) = resolved_toml.parse::<toml::Table>() else {
        return BTreeMap::new();
    };
    t.get("metrics")
        .and_then(|m| m.as_table())
        .into_iter()
        .flatten()
        .filter_map(|(k, v)| Some((k.clone(), v.get("unit")?.as_str()?.to_string())))
        .collect()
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
    let units = metric_units(&servoflow_core::output::resolved_pipeline_toml(&model));
    let write = WriteOptions {
        signals: false,
        plots: false,
    };
    match run_model_with(model, None, &mut |_, _| {}, write) {
        Ok(o) => {
            let cols = summary_columns(&o.summary, &units);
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
