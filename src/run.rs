//! Running one pipeline to an output folder: `signals.csv`, `summary.json`, `pipeline.toml` and
//! the run's figures (see [`crate::plot`]).

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::Value;
use servoflow_core::limits::MAX_RECORDED_VALUES;
use servoflow_core::output::{resolved_pipeline_toml, signals_csv, summary_json, write_atomic};
use servoflow_core::{Diagnostics, Model, Shape, Simulation};

/// What a finished (or stopped) run produced.
pub struct RunOutcome {
    /// The summary written to `summary.json`.
    pub summary: Value,
    /// The simulation after the run (recording, events, metrics).
    pub sim: Simulation,
    /// The run error, if it stopped early.
    pub error: Option<String>,
    /// Why the figures could not be drawn, if they could not (the data files are written anyway).
    pub plot_error: Option<String>,
    /// The resolved pipeline that ran, as written to `pipeline.toml`.
    pub resolved: String,
    /// The variant that ran (empty for the base pipeline): the figures' label.
    pub label: String,
}

/// What [`run_model_with`] writes into the output folder.
#[derive(Clone, Copy, Debug)]
pub struct WriteOptions {
    /// Write `signals.csv` (every recorded sample).
    pub signals: bool,
    /// Draw the run's PNG figures (needs the recording; see [`crate::plot::plot_run`]).
    pub plots: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions {
            signals: true,
            plots: true,
        }
    }
}

/// The default output folder: `runs/<file stem>-<variant>/` (`base` without a variant).
pub fn default_out_dir(file: &Path, variant: Option<&str>) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "pipeline".into());
    PathBuf::from("runs").join(format!("{stem}-{}", variant.unwrap_or("base")))
}

/// Refuses up front a run whose recording (ticks × recorded columns: `t`, every element of the
/// recorded ports, one per loop) would exceed [`MAX_RECORDED_VALUES`], at the `[run]` table.
pub fn check_recording(model: &Model) -> Result<(), Diagnostics> {
    let ports: u64 = model
        .record
        .iter()
        .map(|p| match model.instances[p.block].output_shapes[p.port] {
            Shape::Vector(n) => n.unwrap_or(1).max(1) as u64,
            _ => 1,
        })
        .sum();
    let columns = 1 + ports + model.plan.loops.len() as u64;
    let ticks = model.def.run.ticks;
    if ticks.saturating_mul(columns) <= MAX_RECORDED_VALUES {
        return Ok(());
    }
    let src = &model.def.source;
    let at = src.text.find("[run]").unwrap_or(0);
    Err(src
        .diag(
            at,
            format!(
                "the run would record {ticks} ticks × {columns} columns, more than the {MAX_RECORDED_VALUES} values \
                 a run may record: record fewer signals ([record] signals = [...]), use a larger dt or a shorter duration"
            ),
        )
        .into())
}

/// The progress bar of every long command (`run`: ticks, `ablate`: runs, `merge`: runs
/// copied): hidden unless `show`; `unit` names what is counted.
pub fn progress_bar(show: bool, len: u64, unit: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    let template = format!(
        "{{spinner}} {{bar:40}} {{pos}}/{{len}} {unit} ({{elapsed}} elapsed, {{eta}} left)"
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(&template) {
        bar.set_style(style);
    }
    bar
}

/// Runs a built model. With `out`, writes the output files and figures there (each atomically).
/// `progress` is called about every 1 % of the run.
pub fn run_model(
    model: Model,
    out: Option<&Path>,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<RunOutcome, String> {
    run_model_with(model, out, progress, WriteOptions::default())
}

/// [`run_model`] choosing what is written. A figure that cannot be drawn is reported in
/// [`RunOutcome::plot_error`]; it never leaves a half-written PNG. A run that stopped early is
/// written too, with `"completed": false` and its error in `summary.json`.
pub fn run_model_with(
    model: Model,
    out: Option<&Path>,
    progress: &mut dyn FnMut(u64, u64),
    write: WriteOptions,
) -> Result<RunOutcome, String> {
    let mut outcome = execute(model, progress)?;
    if let Some(dir) = out {
        write_outcome(&mut outcome, dir, write)?;
    }
    Ok(outcome)
}

/// Runs a built model and writes nothing: the outcome holds the summary and the recording, and
/// [`write_outcome`] writes them when wanted (the Python front end writes only complete runs).
pub fn execute(model: Model, progress: &mut dyn FnMut(u64, u64)) -> Result<RunOutcome, String> {
    let resolved = resolved_pipeline_toml(&model);
    let def = model.def.clone();
    let mut sim = Simulation::new(model)?;
    let start = Instant::now();
    let result = sim.run(progress);
    let wall = start.elapsed().as_secs_f64();
    let error = result.err().map(|e| e.to_string());
    let mut summary = summary_json(&sim, &def, wall, error.is_none());
    if let (Some(e), Some(obj)) = (&error, summary.as_object_mut()) {
        obj.insert("error".into(), Value::String(e.clone()));
    }
    Ok(RunOutcome {
        summary,
        sim,
        error,
        plot_error: None,
        resolved,
        label: def.variant.clone().unwrap_or_default(),
    })
}

/// Writes a run's outputs into `dir` (created if missing): `pipeline.toml`, `signals.csv` (when
/// `write.signals`), then `summary.json` last, each atomically, then the figures (when
/// `write.plots`; a figure that cannot be drawn sets [`RunOutcome::plot_error`]).
pub fn write_outcome(
    outcome: &mut RunOutcome,
    dir: &Path,
    write: WriteOptions,
) -> Result<(), String> {
    std::fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create the output folder {}: {e}", dir.display()))?;
    let w = |name: &str, bytes: &[u8]| {
        write_atomic(&dir.join(name), bytes)
            .map_err(|e| format!("cannot write {}: {e}", dir.join(name).display()))
    };
    w("pipeline.toml", outcome.resolved.as_bytes())?;
    if write.signals {
        w("signals.csv", signals_csv(&outcome.sim).as_bytes())?;
    }
    // The summary goes last: its presence (with "completed": true) marks a complete run.
    w(
        "summary.json",
        (serde_json::to_string_pretty(&outcome.summary).unwrap_or_default() + "\n").as_bytes(),
    )?;
    if write.plots {
        let table = crate::plot::SignalTable {
            columns: outcome.sim.columns(),
            data: outcome.sim.data(),
        };
        let metrics = crate::plot::metrics_of(&outcome.resolved);
        let drawn = crate::plot::plot_run(dir, &outcome.label, &table, &metrics)
            .and_then(|_| {
                crate::plot::metric_figures(dir, &outcome.label, &table, &outcome.resolved)
            })
            .and_then(|_| crate::plot::joint_figure(dir, &outcome.label, &table, &outcome.resolved))
            .and_then(|_| {
                crate::plot::feature_figure(dir, &outcome.label, &table, &outcome.resolved)
            });
        if let Err(e) = drawn {
            outcome.plot_error = Some(e);
        }
    }
    Ok(())
}

/// A short human-readable summary for the terminal.
pub fn summary_text(s: &Value) -> String {
    let mut out = String::new();
    let f = |v: &Value| {
        v.as_f64()
            .map(|x| format!("{x:.4}"))
            .unwrap_or_else(|| v.to_string())
    };
    out.push_str(&format!("samples: {}\n", s["samples"]));
    if let Some(e) = s.get("error_norm_px") {
        out.push_str(&format!(
            "visual error ‖e‖ [px]: max {}  mean {}  rms {}\n",
            f(&e["max"]),
            f(&e["mean"]),
            f(&e["rms"])
        ));
    }
    if let Some(z) = s.get("true_depth_m") {
        out.push_str(&format!(
            "true depth Z [m]: min {}  max {}\n",
            f(&z["min"]),
            f(&z["max"])
        ));
    }
    if let Some(z) = s.get("depth_estimate_m") {
        out.push_str(&format!(
            "depth estimate Ẑ [m]: min {}  max {}  final {}\n",
            f(&z["min"]),
            f(&z["max"]),
            f(&z["final"])
        ));
    }
    if let Some(z) = s.get("depth_error_m") {
        out.push_str(&format!(
            "depth error |Ẑ−Z| [m]: rms {}  max {}\n",
            f(&z["rms"]),
            f(&z["max"])
        ));
    }
    if let Some(v) = s.get("target_velocity_error_mps") {
        let r = &v["rms"];
        out.push_str(&format!(
            "target velocity error RMS [m/s]: x {}  y {}  z {}\n",
            f(&r[0]),
            f(&r[1]),
            f(&r[2])
        ));
    }
    if let Some(m) = s.get("metrics").and_then(|e| e.as_object()) {
        for (name, v) in m {
            let parts: Vec<String> = v
                .as_object()
                .map(|o| {
                    o.iter()
                        .map(|(r, x)| match x.as_array() {
                            Some(a) => {
                                format!("{r} [{}]", a.iter().map(f).collect::<Vec<_>>().join(", "))
                            }
                            None => format!("{r} {}", f(x)),
                        })
                        .collect()
                })
                .unwrap_or_default();
            out.push_str(&format!("{name}: {}\n", parts.join("  ")));
        }
    }
    if let Some(ev) = s.get("events").and_then(|e| e.as_object()) {
        let nz: Vec<String> = ev
            .iter()
            .filter(|(_, c)| c.as_u64().unwrap_or(0) > 0)
            .map(|(k, c)| format!("{k} {c}"))
            .collect();
        if !nz.is_empty() {
            out.push_str(&format!("events (ticks): {}\n", nz.join(", ")));
        }
    }
    if let Some(l) = s.get("loops").and_then(|e| e.as_object()) {
        for (k, v) in l {
            out.push_str(&format!(
                "loop {k}: {} iterations/tick on average, max {}, non-converged ticks {}\n",
                f(&v["iterations_mean"]),
                v["iterations_max"],
                v["nonconverged_ticks"]
            ));
        }
    }
    out.push_str(&format!("wall time: {} s\n", f(&s["wall_time_s"])));
    out
}

/// Re-draws a run folder's figures from its `signals.csv` and `pipeline.toml`; returns the files.
pub fn plot_run_dir(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let (columns, data) = crate::plot::read_signals_csv(&dir.join("signals.csv"))?;
    let resolved = std::fs::read_to_string(dir.join("pipeline.toml"))
        .map_err(|e| format!("{}: {e}", dir.join("pipeline.toml").display()))?;
    let label = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<Value>(&s).ok())
        .and_then(|v| v.get("variant").and_then(Value::as_str).map(str::to_string))
        .unwrap_or_default();
    let table = crate::plot::SignalTable {
        columns: &columns,
        data: &data,
    };
    let mut written =
        crate::plot::plot_run(dir, &label, &table, &crate::plot::metrics_of(&resolved))?;
    written.extend(crate::plot::metric_figures(dir, &label, &table, &resolved)?);
    written.extend(crate::plot::joint_figure(dir, &label, &table, &resolved)?);
    written.extend(crate::plot::feature_figure(dir, &label, &table, &resolved)?);
    Ok(written)
}
