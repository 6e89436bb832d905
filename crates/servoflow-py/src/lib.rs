//! # servoflow-py
//!
//! The `servoflow._native` extension module: a thin pyo3 layer over the root package's library
//! API ([`servoflow::run`], [`servoflow::ablate`], [`servoflow::cli::validate_file`],
//! [`servoflow::describe`]), the same code paths as the command line. The Python package
//! (`python/servoflow/__init__.py`) wraps these functions into the public API of
//! `docs/python.md`; blocks written in Python are adapted in [`pyblock`].
//!
//! Every call releases the GIL while Rust runs ([`Python::detach`]); a Python block takes it back
//! for each of its calls.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;
use servoflow_core::{load_model, Diagnostics, LoadOptions};

mod pyblock;

create_exception!(
    servoflow,
    PipelineError,
    PyException,
    "A pipeline file (or a `set`/`variant`/`seed` argument) is wrong; the message holds one \
     `FILE:LINE:COL: message` line per error."
);
create_exception!(
    servoflow,
    RunError,
    PyException,
    "A run stopped early (a loop that did not converge, a Python block that raised: then the \
     message carries its traceback and `__cause__` is the original exception)."
);

/// One `FILE:LINE:COL: message` line per diagnostic.
fn pipeline_error(d: &Diagnostics) -> PyErr {
    let text: Vec<String> = d.0.iter().map(|e| e.to_string()).collect();
    PipelineError::new_err(text.join("\n"))
}

/// Runs one pipeline. Returns `(columns, data, summary_json)`: the recording as a NumPy array of
/// shape (ticks, columns) that owns the engine's buffer (no copy), and `summary.json`'s text.
/// With `out`, writes the run folder as `servoflow run --out` does, but only when the run
/// completed: a run that stopped raises `RunError` and writes nothing.
#[pyfunction]
#[pyo3(signature = (path, variant=None, sets=Vec::new(), seed=None, out=None))]
fn run<'py>(
    py: Python<'py>,
    path: PathBuf,
    variant: Option<String>,
    sets: Vec<(String, String)>,
    seed: Option<u64>,
    out: Option<PathBuf>,
) -> PyResult<(Vec<String>, Bound<'py, PyAny>, String)> {
    let reg = pyblock::registry(py);
    let opts = LoadOptions {
        variant,
        sets,
        seed,
    };
    let result = py.detach(move || -> Result<_, Result<Diagnostics, String>> {
        let model = load_model(&path, &opts, &reg).map_err(Ok)?;
        let mut outcome = servoflow::run::execute(model, &mut |_, _| {}).map_err(Err)?;
        if let Some(e) = &outcome.error {
            return Err(Err(format!("{}: run stopped at {e}", path.display())));
        }
        if let Some(dir) = &out {
            servoflow::run::write_outcome(&mut outcome, dir, Default::default()).map_err(Err)?;
        }
        Ok(outcome)
    });
    let mut outcome = match result {
        Ok(o) => o,
        Err(Ok(d)) => return Err(pipeline_error(&d)),
        Err(Err(msg)) => {
            let err = RunError::new_err(msg);
            err.set_cause(py, pyblock::take_last_error());
            return Err(err);
        }
    };
    pyblock::take_last_error();
    let columns = outcome.sim.columns().to_vec();
    let summary = serde_json::to_string(&outcome.summary).unwrap_or_default();
    let data = outcome.sim.take_data();
    let rows = data.len() / columns.len().max(1);
    let array = PyArray1::from_vec(py, data).reshape([rows, columns.len()])?;
    Ok((columns, array.into_any(), summary))
}

/// Runs `servoflow ablate` and returns the text of its `ablation.csv` (`sweep.csv`); the output
/// folder `out` is written as by the command line.
#[pyfunction]
#[pyo3(signature = (path, out, variants=None, seeds=None, sets=Vec::new(), jobs=None, baseline=None))]
#[allow(clippy::too_many_arguments)]
fn ablate(
    py: Python<'_>,
    path: PathBuf,
    out: PathBuf,
    variants: Option<Vec<String>>,
    seeds: Option<u64>,
    sets: Vec<(String, String)>,
    jobs: Option<usize>,
    baseline: Option<String>,
) -> PyResult<String> {
    let reg = pyblock::registry(py);
    let args = servoflow::ablate::AblateArgs {
        file: path,
        variants,
        sets,
        seeds,
        jobs,
        baseline,
        out: Some(out),
        ..Default::default()
    };
    let report = py
        .detach(move || servoflow::ablate::ablate(&args, &reg))
        .map_err(|f| PipelineError::new_err(f.0))?;
    if !report.failures.is_empty() {
        return Err(RunError::new_err(format!(
            "{} run(s) failed:\n{}",
            report.failures.len(),
            report.failures.join("\n")
        )));
    }
    Ok(report.csv.unwrap_or_default())
}

/// Checks a file's base pipeline and every variant; returns the number of variants.
#[pyfunction]
fn validate(py: Python<'_>, path: PathBuf) -> PyResult<usize> {
    let reg = pyblock::registry(py);
    py.detach(move || servoflow::cli::validate_file(&path, &reg))
        .map_err(|d| pipeline_error(&d))
}

/// Every block type (Rust and Python) as the JSON of `servoflow blocks --json`.
#[pyfunction]
fn blocks(py: Python<'_>) -> String {
    let reg = pyblock::registry(py);
    let all: Vec<serde_json::Value> = reg
        .names()
        .filter_map(|n| servoflow::describe::block_type_json(&reg, n))
        .collect();
    serde_json::Value::Array(all).to_string()
}

/// The extension module `servoflow._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("PipelineError", py.get_type::<PipelineError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(ablate, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(blocks, m)?)?;
    m.add_function(wrap_pyfunction!(pyblock::register_block, m)?)?;
    Ok(())
}
