//! Running the grid: one [`RunResult`] per run, in parallel, and its JSON form in `runs.json`
//! and `shard.json`.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;
use servoflow_core::diag::Source;
use servoflow_core::metrics::{Column, MetricResult};
use servoflow_core::pipeline::load_with_distributions;
use servoflow_core::{model, LoadOptions, Registry};

use rayon::prelude::*;

use super::grid::Plan;
use super::{AblateArgs, Failure};
use crate::run::{progress_bar, run_model_with, RunOutcome, WriteOptions};

/// The metrics of one run of the grid, as `runs.json` and `shard.json` hold them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunResult {
    /// Grid index.
    pub index: usize,
    /// The run's folder name under `runs/` ([`Plan::run_name`]).
    pub name: String,
    /// Whether the run completed.
    pub completed: bool,
    /// Samples run.
    pub samples: u64,
    /// The run's value of each of the plan's metric columns ([`Plan::columns`]), by column name
    /// (`null`: the run has no such metric).
    #[serde(default)]
    pub metrics: BTreeMap<String, MetricValue>,
    /// Why it failed, if it did.
    #[serde(default)]
    pub message: Option<String>,
}

/// One metric value, written as text in the shortest round-trip form (see [`shortest`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct MetricValue(#[serde(with = "shortest")] pub Option<f64>);

/// A metric as text in Rust's shortest round-trip form (`null` when absent): JSON number parsing
/// is not guaranteed to round-trip the last bit, and a merged table must equal the single run's
/// byte for byte. Reading also takes a plain JSON number.
mod shortest {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Text(String),
        Number(f64),
    }

    pub fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match x {
            None => s.serialize_none(),
            Some(x) => s.serialize_str(&format!("{x:?}")),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        match Option::<Repr>::deserialize(d)? {
            None => Ok(None),
            Some(Repr::Number(x)) => Ok(Some(x)),
            Some(Repr::Text(t)) => t
                .parse()
                .map(Some)
                .map_err(|_| serde::de::Error::custom(format!("`{t}` is not a number"))),
        }
    }
}

impl RunResult {
    /// The run's value of `column`, if it has one.
    pub fn value(&self, column: &Column) -> Option<f64> {
        self.metrics.get(&column.name).and_then(|v| v.0)
    }

    /// A run that could not be built or run.
    fn failed(index: usize, name: String, message: String) -> RunResult {
        RunResult {
            index,
            name,
            completed: false,
            samples: 0,
            metrics: BTreeMap::new(),
            message: Some(message),
        }
    }

    /// The result of run `index` from its summary and metric values, for the plan's columns.
    fn from_metrics(
        index: usize,
        name: String,
        s: &Value,
        results: &[MetricResult],
        columns: &[Column],
        message: Option<String>,
    ) -> RunResult {
        let value = |c: &Column| {
            results
                .iter()
                .find(|r| r.spec.name == c.metric)?
                .get(c.reduction, c.component)
        };
        RunResult {
            index,
            name,
            completed: s["completed"].as_bool().unwrap_or(false) && message.is_none(),
            samples: s["samples"].as_u64().unwrap_or(0),
            metrics: columns
                .iter()
                .map(|c| (c.name.clone(), MetricValue(value(c))))
                .collect(),
            message,
        }
    }
}

/// Builds and runs grid run `j`, writing its folder under `dir/runs/`.
pub(super) fn run_one(
    plan: &Plan,
    j: usize,
    src: &Source,
    dsrc: Option<&Source>,
    reg: &Registry,
    dir: &Path,
    all_signals: bool,
) -> RunResult {
    let (_, _, si) = plan.cell(j);
    let write = WriteOptions {
        signals: all_signals || si == 0,
        plots: false,
    };
    let run_dir = dir.join("runs").join(plan.run_name(j));
    match load_and_run(src, dsrc, &plan.load_options(j), reg, Some(&run_dir), write) {
        Ok(o) => RunResult::from_metrics(
            j,
            plan.run_name(j),
            &o.summary,
            &o.sim.metrics().results(),
            &plan.columns,
            o.error.clone(),
        ),
        Err(m) => RunResult::failed(j, plan.run_name(j), m),
    }
}

/// `RUN_NAME: message` of every run that failed, in result order.
pub(super) fn failures(plan: &Plan, results: &[RunResult]) -> Vec<String> {
    results
        .iter()
        .filter_map(|r| {
            r.message
                .as_ref()
                .map(|m| format!("{}: {m}", plan.run_name(r.index)))
        })
        .collect()
}

/// Loads one run of a pipeline (`opts`; `dsrc`: a `--distributions` file), builds it and runs
/// it, writing its folder to `dir` if given: the outcome, or why it could not be built or run.
pub(crate) fn load_and_run(
    src: &Source,
    dsrc: Option<&Source>,
    opts: &LoadOptions,
    reg: &Registry,
    dir: Option<&Path>,
    write: WriteOptions,
) -> Result<RunOutcome, String> {
    let model = load_with_distributions(src, opts, dsrc)
        .and_then(|d| model::build(d, reg))
        .map_err(|d| d.to_string())?;
    run_model_with(model, dir, &mut |_, _| {}, write)
}

/// The `runs` array of `runs.json` and `shard.json` (each run's keys sorted, as serde_json's
/// map writes them).
pub(super) fn runs_json(results: &[RunResult]) -> Vec<Value> {
    results
        .iter()
        .map(|r| serde_json::to_value(r).unwrap_or_default())
        .collect()
}

/// Reads a `runs.json` (`kind` = `servoflow_ablation`) or `shard.json` (`servoflow_shard`).
pub(super) fn read_results(text: &str, kind: &str) -> Result<(Plan, Vec<RunResult>), String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not valid JSON: {e}"))?;
    if v.get(kind).is_none() {
        return Err(format!(
            "not a servoflow {} file",
            kind.trim_start_matches("servoflow_")
        ));
    }
    let plan: Plan =
        serde_json::from_value(v["plan"].clone()).map_err(|e| format!("unreadable plan: {e}"))?;
    let runs = v["runs"]
        .as_array()
        .ok_or("no runs")?
        .iter()
        .map(|r| {
            serde_json::from_value::<RunResult>(r.clone())
                .map_err(|e| format!("unreadable run {r}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((plan, runs))
}

/// Runs the grid runs `indices` on `args.jobs` threads (default: every core), with a progress bar
/// when `args.progress`; results in the order of `indices`.
pub(super) fn run_grid(
    plan: &Plan,
    indices: &[usize],
    src: &Source,
    dsrc: Option<&Source>,
    reg: &Registry,
    dir: &Path,
    args: &AblateArgs,
) -> Result<Vec<RunResult>, Failure> {
    let results = par_grid(indices, args.jobs, args.progress, "ablate", |j| {
        run_one(plan, j, src, dsrc, reg, dir, args.all_signals)
    })?;
    Ok(results)
}

/// `run(j)` for each grid run `j` of `indices`, on `jobs` worker threads (default: every core)
/// named `servoflow-WHAT-i`, with a progress bar when `progress`. The results are in the order
/// of `indices`, whatever the thread scheduling (so no output depends on `--jobs`).
pub(crate) fn par_grid<T: Send>(
    indices: &[usize],
    jobs: Option<usize>,
    progress: bool,
    what: &'static str,
    run: impl Fn(usize) -> T + Sync + Send,
) -> Result<Vec<T>, String> {
    let bar = progress_bar(progress, indices.len() as u64, "runs");
    let jobs = jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .thread_name(move |i| format!("servoflow-{what}-{i}"))
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    let results: Vec<T> = pool.install(|| {
        indices
            .par_iter()
            .map(|&j| {
                let r = run(j);
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    Ok(results)
}
