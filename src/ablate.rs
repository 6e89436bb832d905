//! `servoflow ablate` and `servoflow merge`: every variant of a pipeline (× Monte Carlo seeds ×
//! sweep points) run in parallel, tabulated and plotted; `--shard i/n` runs a deterministic slice
//! of that grid and `merge` combines slices into exactly the files one `ablate` writes.
//!
//! The grid is ordered variant (the file's order or `--variants`), then sweep point, then seed;
//! run `j` (0-based) belongs to shard `j mod n + 1`. Every table is computed from the per-run
//! metrics in grid order, and numbers are printed with a fixed number of decimals, so
//! `ablation.csv`, `sweep.csv` and `ablation.md` are byte-identical whatever `--jobs` or sharding.
//! See `docs/experiments.md`.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use servoflow_core::diag::{hint, Source};
use servoflow_core::output::write_atomic;
use servoflow_core::pipeline::{load_with_distributions, read_source, variant_names};
use servoflow_core::{doc, model, Diagnostics, LoadOptions, Registry};

use crate::plot::{self, Panel, Series};
use crate::run::{run_model_with, WriteOptions};

/// What `ablate` was asked to do (the command line, parsed).
#[derive(Clone, Debug, Default)]
pub struct AblateArgs {
    /// The pipeline file.
    pub file: PathBuf,
    /// `--variants a,b` (default: every variant of the file, in its order).
    pub variants: Option<Vec<String>>,
    /// `--set` overrides.
    pub sets: Vec<(String, String)>,
    /// `--seed` (default: the file's `[run] seed`).
    pub seed: Option<u64>,
    /// `--seeds N`.
    pub seeds: Option<u64>,
    /// `--jobs J` (default: all cores).
    pub jobs: Option<usize>,
    /// `--baseline V` (default: `classical` when it runs).
    pub baseline: Option<String>,
    /// `--sweep k=v1,v2,...` or `k=start:stop:count`.
    pub sweep: Option<String>,
    /// `--shard i/n`.
    pub shard: Option<String>,
    /// `--out DIR`.
    pub out: Option<PathBuf>,
    /// `--distributions FILE`: a `[distributions]` table sampled per seed.
    pub distributions: Option<PathBuf>,
    /// Write `signals.csv` for every run, not only for the first seed of each cell.
    pub all_signals: bool,
    /// Show the progress bar.
    pub progress: bool,
}

/// A failure: the message to print (already formatted) — the exit code is 1.
#[derive(Debug)]
pub struct Failure(pub String);

impl From<String> for Failure {
    fn from(s: String) -> Self {
        Failure(s)
    }
}

fn diags(d: Diagnostics) -> Failure {
    Failure(
        d.0.iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n"),
    )
}

/// A sweep: one param and its values (as TOML text, as given or generated from a range).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The `[params]` name.
    pub param: String,
    /// Its values, TOML text.
    pub values: Vec<String>,
}

/// Everything that determines an ablation's results: shards must agree on all of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// File stem of the pipeline (titles only).
    pub pipeline: String,
    /// FNV-1a hash of the pipeline text.
    pub pipeline_hash: String,
    /// FNV-1a hash of the `--distributions` file text, if one was given.
    pub distributions_hash: Option<String>,
    /// The variants, in table order (`base` for a file without variants).
    pub variants: Vec<String>,
    /// Whether the file declares variants (else the single row `base` is the base pipeline).
    pub has_variants: bool,
    /// `--set` overrides, in order.
    pub sets: Vec<(String, String)>,
    /// First seed.
    pub seed: u64,
    /// `--seeds N`.
    pub seeds: Option<u64>,
    /// The baseline variant of the change columns.
    pub baseline: Option<String>,
    /// The sweep.
    pub sweep: Option<Sweep>,
}

impl Plan {
    fn n_seeds(&self) -> usize {
        self.seeds.unwrap_or(1) as usize
    }
    fn n_points(&self) -> usize {
        self.sweep.as_ref().map(|s| s.values.len()).unwrap_or(1)
    }
    /// Runs in the grid.
    pub fn len(&self) -> usize {
        self.variants.len() * self.n_points() * self.n_seeds()
    }
    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// (variant, sweep point, seed) indices of run `j`.
    fn cell(&self, j: usize) -> (usize, usize, usize) {
        let s = self.n_seeds();
        let p = self.n_points();
        (j / (p * s), (j / s) % p, j % s)
    }
    fn seed_of(&self, si: usize) -> u64 {
        self.seed + si as u64
    }
    /// The folder name of run `j`: `<variant>[-seed<N>][-<k>=<v>]`.
    pub fn run_name(&self, j: usize) -> String {
        let (vi, pi, si) = self.cell(j);
        let mut n = self.variants[vi].clone();
        if self.seeds.is_some() {
            let _ = write!(n, "-seed{}", self.seed_of(si));
        }
        if let Some(sw) = &self.sweep {
            let v: String = sw.values[pi]
                .chars()
                .map(|c| {
                    if c.is_ascii_alphanumeric() || "._-+".contains(c) {
                        c
                    } else {
                        '_'
                    }
                })
                .collect();
            let _ = write!(n, "-{}={v}", sw.param);
        }
        n
    }
    fn load_options(&self, j: usize) -> LoadOptions {
        let (vi, pi, si) = self.cell(j);
        let mut sets = self.sets.clone();
        if let Some(sw) = &self.sweep {
            sets.push((sw.param.clone(), sw.values[pi].clone()));
        }
        LoadOptions {
            variant: self.has_variants.then(|| self.variants[vi].clone()),
            sets,
            seed: Some(self.seed_of(si)),
        }
    }
    /// The fingerprint shards are checked against (hash of the plan as JSON).
    pub fn fingerprint(&self) -> String {
        fnv(&serde_json::to_string(self).unwrap_or_default())
    }
}

fn fnv(text: &str) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// The metrics of one run of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct RunResult {
    /// Grid index.
    pub index: usize,
    /// Whether the run completed.
    pub completed: bool,
    /// Samples run.
    pub samples: u64,
    /// max, mean, RMS of ‖e‖ (px).
    pub error: [Option<f64>; 3],
    /// RMS depth error (m).
    pub depth_error_rms: Option<f64>,
    /// RMS of the target-velocity error norm (m/s).
    pub velocity_error_rms: Option<f64>,
    /// Why it failed, if it did.
    pub message: Option<String>,
}

/// A metric as text in Rust's shortest round-trip form: JSON number parsing is not guaranteed
/// to round-trip the last bit, and a merged table must equal the single run's byte for byte.
fn enc(x: Option<f64>) -> Value {
    match x {
        None => Value::Null,
        Some(x) => json!(format!("{x:?}")),
    }
}

fn dec(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.parse().ok(),
        _ => None,
    }
}

impl RunResult {
    fn to_json(&self, name: &str) -> Value {
        json!({
            "index": self.index,
            "name": name,
            "completed": self.completed,
            "samples": self.samples,
            "error_max_px": enc(self.error[0]),
            "error_mean_px": enc(self.error[1]),
            "error_rms_px": enc(self.error[2]),
            "depth_error_rms_m": enc(self.depth_error_rms),
            "target_velocity_error_rms_mps": enc(self.velocity_error_rms),
            "message": self.message,
        })
    }
    fn from_json(v: &Value) -> Option<RunResult> {
        Some(RunResult {
            index: v.get("index")?.as_u64()? as usize,
            completed: v.get("completed")?.as_bool()?,
            samples: v.get("samples")?.as_u64()?,
            error: [
                dec(&v["error_max_px"]),
                dec(&v["error_mean_px"]),
                dec(&v["error_rms_px"]),
            ],
            depth_error_rms: dec(&v["depth_error_rms_m"]),
            velocity_error_rms: dec(&v["target_velocity_error_rms_mps"]),
            message: v.get("message").and_then(Value::as_str).map(str::to_string),
        })
    }
    fn from_summary(index: usize, s: &Value, message: Option<String>) -> RunResult {
        let e = &s["error_norm_px"];
        RunResult {
            index,
            completed: s["completed"].as_bool().unwrap_or(false) && message.is_none(),
            samples: s["samples"].as_u64().unwrap_or(0),
            error: [dec(&e["max"]), dec(&e["mean"]), dec(&e["rms"])],
            depth_error_rms: dec(&s["depth_error_m"]["rms"]),
            velocity_error_rms: dec(&s["target_velocity_error_mps"]["norm_rms"]),
            message,
        }
    }
}

pub(crate) fn parse_shard(s: &str) -> Result<(u64, u64), String> {
    let bad =
        || format!("--shard {s}: expected i/n with 1 ≤ i ≤ n (e.g. --shard 1/4 … --shard 4/4)");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (u64, u64) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

fn split_top_level(s: &str) -> Vec<String> {
    let (mut out, mut cur, mut depth) = (vec![], String::new(), 0i32);
    for c in s.chars() {
        match c {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(cur.trim().to_string());
                cur.clear();
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    out.push(cur.trim().to_string());
    out
}

/// Parses `k=v1,v2,...` or `k=start:stop:count` (count evenly spaced values, ends included).
pub fn parse_sweep(s: &str) -> Result<Sweep, String> {
    let (k, rhs) = s
        .split_once('=')
        .filter(|(k, _)| !k.trim().is_empty())
        .ok_or_else(|| format!("--sweep {s}: expected NAME=v1,v2,... or NAME=start:stop:count"))?;
    let rhs = rhs.trim();
    let parts: Vec<&str> = rhs.split(':').collect();
    let values = if parts.len() == 3 && !rhs.contains(',') {
        let a: f64 = parts[0]
            .trim()
            .parse()
            .map_err(|_| format!("--sweep {s}: `{}` is not a number", parts[0]))?;
        let b: f64 = parts[1]
            .trim()
            .parse()
            .map_err(|_| format!("--sweep {s}: `{}` is not a number", parts[1]))?;
        let n: usize = parts[2]
            .trim()
            .parse()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| {
                format!(
                    "--sweep {s}: the count `{}` must be an integer ≥ 1",
                    parts[2]
                )
            })?;
        if !a.is_finite() || !b.is_finite() {
            return Err(format!("--sweep {s}: the range ends must be finite"));
        }
        (0..n)
            .map(|i| {
                let x = if n == 1 {
                    a
                } else {
                    a + (b - a) * i as f64 / (n - 1) as f64
                };
                format!("{x:?}")
            })
            .collect()
    } else {
        split_top_level(rhs)
    };
    if values.iter().any(String::is_empty) {
        return Err(format!("--sweep {s}: empty value in the list"));
    }
    let mut seen = BTreeSet::new();
    for v in &values {
        if !seen.insert(v) {
            return Err(format!("--sweep {s}: the value {v} is listed twice"));
        }
    }
    Ok(Sweep {
        param: k.trim().to_string(),
        values,
    })
}

fn param_names(src: &Source) -> Vec<String> {
    doc::parse(src)
        .ok()
        .and_then(|r| r.get("params").and_then(|p| p.as_table()).cloned())
        .map(|t| t.into_iter().map(|(k, _)| k.name).collect())
        .unwrap_or_default()
}

fn file_seed(src: &Source) -> u64 {
    servoflow_core::pipeline::load(src, &LoadOptions::default())
        .map(|d| d.run.seed)
        .unwrap_or(0)
}

/// The default output folder: `runs/<file stem>-ablation/` (a shard: its `shard-I-of-N/` in it).
pub fn default_out_dir(file: &Path, shard: Option<(u64, u64)>) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "pipeline".into());
    let d = PathBuf::from("runs").join(format!("{stem}-ablation"));
    match shard {
        Some((i, n)) => d.join(format!("shard-{i}-of-{n}")),
        None => d,
    }
}

/// What one `ablate` produced (for the CLI to print).
pub struct AblateReport {
    /// The comparison table (plain text) or the shard note.
    pub text: String,
    /// The output folder.
    pub dir: PathBuf,
    /// Runs that failed (their messages).
    pub failures: Vec<String>,
}

/// Builds the plan from the arguments, checking everything that can be checked before running
/// (so bad input writes nothing).
fn plan_of(
    args: &AblateArgs,
    src: &Source,
    dsrc: Option<&Source>,
    reg: &Registry,
) -> Result<Plan, Failure> {
    let file_variants = variant_names(src);
    let has_variants = !file_variants.is_empty();
    let variants = match &args.variants {
        None if has_variants => file_variants.clone(),
        None => vec!["base".to_string()],
        Some(list) => {
            let mut seen = BTreeSet::new();
            for v in list {
                if !has_variants {
                    return Err(Failure(format!(
                        "{}: --variants {v}: this file declares no [variants.*]",
                        src.name
                    )));
                }
                if !file_variants.contains(v) {
                    return Err(Failure(format!(
                        "{}: --variants: unknown variant `{v}`{}",
                        src.name,
                        hint(v, file_variants.iter().map(String::as_str))
                    )));
                }
                if !seen.insert(v.clone()) {
                    return Err(Failure(format!("--variants: `{v}` is listed twice")));
                }
            }
            if list.is_empty() {
                return Err(Failure("--variants: the list is empty".into()));
            }
            list.clone()
        }
    };
    let baseline = match &args.baseline {
        Some(b) if !variants.contains(b) => {
            return Err(Failure(format!(
                "--baseline {b}: not among the variants run ({}){}",
                variants.join(", "),
                hint(b, variants.iter().map(String::as_str))
            )))
        }
        Some(b) => Some(b.clone()),
        None => variants.iter().find(|v| *v == "classical").cloned(),
    };
    let sweep = match &args.sweep {
        None => None,
        Some(s) => {
            let sw = parse_sweep(s)?;
            let names = param_names(src);
            if !names.contains(&sw.param) {
                return Err(Failure(format!(
                    "{}: --sweep {}: [params] has no `{}`{}",
                    src.name,
                    sw.param,
                    sw.param,
                    hint(&sw.param, names.iter().map(String::as_str))
                )));
            }
            Some(sw)
        }
    };
    if args.seeds == Some(0) {
        return Err(Failure("--seeds must be at least 1".into()));
    }
    let seed = args.seed.unwrap_or_else(|| file_seed(src));
    if seed.checked_add(args.seeds.unwrap_or(1) - 1).is_none() {
        return Err(Failure(format!(
            "--seed {seed} --seeds {}: the last seed would overflow a 64-bit integer",
            args.seeds.unwrap_or(1)
        )));
    }
    let plan = Plan {
        pipeline: args
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default(),
        pipeline_hash: fnv(&src.text),
        distributions_hash: dsrc.map(|d| fnv(&d.text)),
        variants,
        has_variants,
        sets: args.sets.clone(),
        seed,
        seeds: args.seeds,
        baseline,
        sweep,
    };
    // Every (variant, sweep point) must load and build: errors now, before anything is written.
    let mut errors: Vec<String> = vec![];
    let s = plan.n_seeds();
    for vp in 0..plan.variants.len() * plan.n_points() {
        let opts = plan.load_options(vp * s);
        let r = load_with_distributions(src, &opts, dsrc).and_then(|d| model::build(d, reg));
        if let Err(d) = r {
            for e in d.0 {
                let mut line = e.to_string();
                if plan.has_variants {
                    line = format!("{line} [variant {}]", plan.variants[vp / plan.n_points()]);
                }
                if !errors.contains(&line) {
                    errors.push(line);
                }
            }
        }
    }
    if !errors.is_empty() {
        return Err(Failure(errors.join("\n")));
    }
    Ok(plan)
}

/// Runs `servoflow ablate`.
pub fn ablate(args: &AblateArgs, reg: &Registry) -> Result<AblateReport, Failure> {
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    let src = read_source(&args.file).map_err(diags)?;
    let dsrc = match &args.distributions {
        Some(p) => Some(read_source(p).map_err(diags)?),
        None => None,
    };
    let plan = plan_of(args, &src, dsrc.as_ref(), reg)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&args.file, shard));
    let indices: Vec<usize> = (0..plan.len())
        .filter(|j| shard.is_none_or(|(i, n)| (*j as u64) % n == i - 1))
        .collect();
    std::fs::create_dir_all(dir.join("runs"))
        .map_err(|e| format!("cannot create the output folder {}: {e}", dir.display()))?;

    let bar = if args.progress {
        let b = indicatif::ProgressBar::new(indices.len() as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} {bar:40} {pos}/{len} runs ({elapsed} elapsed, {eta} left)",
        ) {
            b.set_style(style);
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .thread_name(|i| format!("servoflow-ablate-{i}"))
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    let results: Vec<RunResult> = pool.install(|| {
        indices
            .par_iter()
            .map(|&j| {
                let r = run_one(&plan, j, &src, dsrc.as_ref(), reg, &dir, args.all_signals);
                bar.inc(1);
                r
            })
            .collect()
    });
    bar.finish_and_clear();
    let failures: Vec<String> = results
        .iter()
        .filter_map(|r| {
            r.message
                .as_ref()
                .map(|m| format!("{}: {m}", plan.run_name(r.index)))
        })
        .collect();
    if let Some((i, n)) = shard {
        let doc = json!({
            "servoflow_shard": 1,
            "fingerprint": plan.fingerprint(),
            "shard": [i, n],
            "plan": plan,
            "runs": results.iter().map(|r| r.to_json(&plan.run_name(r.index))).collect::<Vec<_>>(),
        });
        write_atomic(
            &dir.join("shard.json"),
            (serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n").as_bytes(),
        )
        .map_err(|e| format!("cannot write {}: {e}", dir.join("shard.json").display()))?;
        return Ok(AblateReport {
            text: format!(
                "shard {i}/{n}: {} of the {} runs; merge the {n} shard folders with `servoflow merge DIR... --out DIR`\n",
                results.len(),
                plan.len()
            ),
            dir,
            failures,
        });
    }
    let text = write_outputs(&plan, &results, &dir)?;
    Ok(AblateReport {
        text,
        dir,
        failures,
    })
}

fn run_one(
    plan: &Plan,
    j: usize,
    src: &Source,
    dsrc: Option<&Source>,
    reg: &Registry,
    dir: &Path,
    all_signals: bool,
) -> RunResult {
    let fail = |m: String| RunResult {
        index: j,
        completed: false,
        samples: 0,
        error: [None; 3],
        depth_error_rms: None,
        velocity_error_rms: None,
        message: Some(m),
    };
    let opts = plan.load_options(j);
    let model = match load_with_distributions(src, &opts, dsrc).and_then(|d| model::build(d, reg)) {
        Ok(m) => m,
        Err(d) => return fail(d.to_string()),
    };
    let (_, _, si) = plan.cell(j);
    let write = WriteOptions {
        signals: all_signals || si == 0,
        plots: false,
    };
    let run_dir = dir.join("runs").join(plan.run_name(j));
    match run_model_with(model, Some(&run_dir), &mut |_, _| {}, write) {
        Ok(o) => RunResult::from_summary(j, &o.summary, o.error.clone()),
        Err(e) => fail(e),
    }
}

/// Per-seed values of one metric over the cells of a row, and their statistics.
pub(crate) struct Stats {
    pub(crate) mean: f64,
    pub(crate) std: f64,
    pub(crate) lo: f64,
    pub(crate) hi: f64,
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        return f64::NAN;
    }
    if df <= 30 {
        return T[df - 1];
    }
    let z: f64 = 1.959964;
    let d = df as f64;
    z + (z.powi(3) + z) / (4.0 * d)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
}

/// Mean, sample standard deviation and the 95 % confidence interval of the mean (Student t).
pub(crate) fn stats(v: &[f64]) -> Stats {
    let n = v.len();
    if n == 0 {
        return Stats {
            mean: f64::NAN,
            std: f64::NAN,
            lo: f64::NAN,
            hi: f64::NAN,
        };
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Stats {
            mean,
            std: 0.0,
            lo: mean,
            hi: mean,
        };
    }
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64;
    let std = var.sqrt();
    let half = t975(n - 1) * std / (n as f64).sqrt();
    Stats {
        mean,
        std,
        lo: mean - half,
        hi: mean + half,
    }
}

/// A number with `d` decimals; never `-0.000`; NaN and infinities spelled out.
pub(crate) fn num(x: f64, d: usize) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{x:.d$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// One row of the tables: a (variant, sweep point) cell aggregated over seeds.
struct Row {
    variant: String,
    point: Option<String>,
    samples: f64,
    error: [Stats; 3],
    change: Option<[Stats; 3]>,
    depth: Option<Stats>,
    velocity: Option<Stats>,
    failed: usize,
    /// Per-seed values (max, mean) for the box plot.
    per_seed: [Vec<f64>; 2],
}

fn rows(plan: &Plan, results: &[RunResult]) -> Vec<Row> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let cell = |vi: usize, pi: usize| &results[(vi * p + pi) * s..(vi * p + pi + 1) * s];
    let bi = plan
        .baseline
        .as_ref()
        .and_then(|b| plan.variants.iter().position(|v| v == b));
    let mut out = vec![];
    for vi in 0..plan.variants.len() {
        for pi in 0..p {
            let runs = cell(vi, pi);
            let metric = |m: usize| -> Vec<f64> {
                runs.iter()
                    .map(|r| r.error[m].unwrap_or(f64::NAN))
                    .collect()
            };
            let error = [stats(&metric(0)), stats(&metric(1)), stats(&metric(2))];
            let change = bi.map(|bi| {
                let base = cell(bi, pi);
                let ch = |m: usize| -> Vec<f64> {
                    runs.iter()
                        .zip(base)
                        .map(|(r, b)| {
                            let (x, y) = (
                                r.error[m].unwrap_or(f64::NAN),
                                b.error[m].unwrap_or(f64::NAN),
                            );
                            100.0 * (x - y) / y
                        })
                        .collect()
                };
                [stats(&ch(0)), stats(&ch(1)), stats(&ch(2))]
            });
            let opt = |f: &dyn Fn(&RunResult) -> Option<f64>| -> Option<Stats> {
                if runs.iter().all(|r| f(r).is_none()) {
                    None
                } else {
                    Some(stats(
                        &runs
                            .iter()
                            .map(|r| f(r).unwrap_or(f64::NAN))
                            .collect::<Vec<_>>(),
                    ))
                }
            };
            out.push(Row {
                variant: plan.variants[vi].clone(),
                point: plan.sweep.as_ref().map(|sw| sw.values[pi].clone()),
                samples: runs.iter().map(|r| r.samples as f64).sum::<f64>() / s as f64,
                error,
                change,
                depth: opt(&|r| r.depth_error_rms),
                velocity: opt(&|r| r.velocity_error_rms),
                failed: runs.iter().filter(|r| !r.completed).count(),
                per_seed: [metric(0), metric(1)],
            });
        }
    }
    out
}

const PX: usize = 6;
const PCT: usize = 4;

/// `ablation.csv` (or `sweep.csv`): the contract columns first, then the extras.
fn table_csv(plan: &Plan, rows: &[Row]) -> String {
    let seeded = plan.seeds.is_some();
    let names = ["error_max_px", "error_mean_px", "error_rms_px"];
    let mut h: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        h.push(sw.param.clone());
    }
    h.push("samples".into());
    h.extend(names.iter().map(|n| n.to_string()));
    if seeded {
        h.extend(names.iter().map(|n| format!("{n}_std")));
        for n in names {
            h.push(format!("{n}_ci95_lo"));
            h.push(format!("{n}_ci95_hi"));
        }
    }
    let cnames = [
        "error_max_change_pct",
        "error_mean_change_pct",
        "error_rms_change_pct",
    ];
    if plan.baseline.is_some() {
        h.extend(cnames.iter().map(|n| n.to_string()));
        if seeded {
            for n in cnames {
                h.push(format!("{n}_std"));
                h.push(format!("{n}_ci95_lo"));
                h.push(format!("{n}_ci95_hi"));
            }
        }
    }
    h.push("depth_error_rms_m".into());
    h.push("target_velocity_error_rms_mps".into());
    if seeded {
        h.push("depth_error_rms_m_std".into());
        h.push("target_velocity_error_rms_mps_std".into());
    }
    h.push("failed_runs".into());
    let mut out = h.join(",") + "\n";
    for r in rows {
        let mut c: Vec<String> = vec![r.variant.clone()];
        if let Some(p) = &r.point {
            c.push(if p.contains(',') {
                format!("\"{}\"", p.replace('"', "\"\""))
            } else {
                p.clone()
            });
        }
        c.push(num(r.samples, if r.samples.fract() == 0.0 { 0 } else { 2 }));
        c.extend(r.error.iter().map(|s| num(s.mean, PX)));
        if seeded {
            c.extend(r.error.iter().map(|s| num(s.std, PX)));
            for s in &r.error {
                c.push(num(s.lo, PX));
                c.push(num(s.hi, PX));
            }
        }
        if let Some(ch) = &r.change {
            c.extend(ch.iter().map(|s| num(s.mean, PCT)));
            if seeded {
                for s in ch {
                    c.push(num(s.std, PCT));
                    c.push(num(s.lo, PCT));
                    c.push(num(s.hi, PCT));
                }
            }
        }
        let o = |s: &Option<Stats>, f: &dyn Fn(&Stats) -> f64| {
            s.as_ref().map(|s| num(f(s), PX)).unwrap_or_default()
        };
        c.push(o(&r.depth, &|s| s.mean));
        c.push(o(&r.velocity, &|s| s.mean));
        if seeded {
            c.push(o(&r.depth, &|s| s.std));
            c.push(o(&r.velocity, &|s| s.std));
        }
        c.push(r.failed.to_string());
        out.push_str(&c.join(","));
        out.push('\n');
    }
    out
}

/// The comparison table as padded Markdown (also what `ablate` prints).
fn table_md(plan: &Plan, rows: &[Row]) -> String {
    let seeded = plan.seeds.is_some();
    let pm = |s: &Stats, d: usize| {
        if seeded {
            format!("{} ± {}", num(s.mean, d), num(s.std, d))
        } else {
            num(s.mean, d)
        }
    };
    let mut head: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        head.push(sw.param.clone());
    }
    head.extend(
        ["max ‖e‖ [px]", "mean ‖e‖ [px]", "RMS ‖e‖ [px]"]
            .iter()
            .map(|s| s.to_string()),
    );
    if seeded {
        head.push("95 % CI of mean ‖e‖ [px]".into());
    }
    if let Some(b) = &plan.baseline {
        head.push(format!("mean ‖e‖ vs {b}"));
        head.push(format!("max ‖e‖ vs {b}"));
    }
    head.push("depth error RMS [m]".into());
    head.push("v̂_P error RMS [m/s]".into());
    let mut body: Vec<Vec<String>> = vec![];
    for r in rows {
        let mut c = vec![r.variant.clone()];
        if let Some(p) = &r.point {
            c.push(p.clone());
        }
        c.extend(r.error.iter().map(|s| pm(s, 3)));
        if seeded {
            c.push(format!(
                "[{}, {}]",
                num(r.error[1].lo, 3),
                num(r.error[1].hi, 3)
            ));
        }
        if let Some(ch) = &r.change {
            for s in [&ch[1], &ch[0]] {
                let mut t = if seeded {
                    format!("{} ± {} %", num(s.mean, 1), num(s.std, 1))
                } else {
                    format!("{} %", num(s.mean, 1))
                };
                if !t.starts_with('-') && !t.starts_with("NaN") && !t.starts_with("0.0 ") {
                    t.insert(0, '+');
                }
                c.push(t);
            }
        }
        let o = |s: &Option<Stats>, d: usize| s.as_ref().map(|s| pm(s, d)).unwrap_or("–".into());
        c.push(o(&r.depth, 4));
        c.push(o(&r.velocity, 4));
        if r.failed > 0 {
            c[0] = format!("{} ({} failed)", c[0], r.failed);
        }
        body.push(c);
    }
    let width = |i: usize| {
        body.iter()
            .map(|r| r[i].chars().count())
            .chain([head[i].chars().count()])
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..head.len()).map(width).collect();
    let line = |cells: &[String]| {
        let mut s = String::from("|");
        for (i, c) in cells.iter().enumerate() {
            let pad = widths[i] - c.chars().count();
            if i == 0 {
                let _ = write!(s, " {c}{} |", " ".repeat(pad));
            } else {
                let _ = write!(s, " {}{c} |", " ".repeat(pad));
            }
        }
        s + "\n"
    };
    let mut out = line(&head);
    out.push('|');
    for (i, w) in widths.iter().enumerate() {
        if i == 0 {
            let _ = write!(out, ":{}|", "-".repeat(w + 1));
        } else {
            let _ = write!(out, "{}:|", "-".repeat(w + 1));
        }
    }
    out.push('\n');
    for r in &body {
        out.push_str(&line(r));
    }
    out
}

fn describe_plan(plan: &Plan) -> String {
    let mut s = format!(
        "{} variant{}",
        plan.variants.len(),
        if plan.variants.len() == 1 { "" } else { "s" }
    );
    if let Some(n) = plan.seeds {
        let _ = write!(
            s,
            " × {n} seed{} ({}…{})",
            if n == 1 { "" } else { "s" },
            plan.seed,
            plan.seed + n - 1
        );
    } else {
        let _ = write!(s, ", seed {}", plan.seed);
    }
    if let Some(sw) = &plan.sweep {
        let _ = write!(s, " × {} = {}", sw.param, sw.values.join(", "));
    }
    s
}

fn write_outputs(plan: &Plan, results: &[RunResult], dir: &Path) -> Result<String, Failure> {
    let rows = rows(plan, results);
    let csv = table_csv(plan, &rows);
    let md_table = table_md(plan, &rows);
    let mut md = format!(
        "# {}: {}\n\n{}",
        if plan.sweep.is_some() {
            "Sweep"
        } else {
            "Ablation"
        },
        plan.pipeline,
        describe_plan(plan)
    );
    if !plan.sets.is_empty() {
        let sets: Vec<String> = plan.sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let _ = write!(md, "; --set {}", sets.join(" --set "));
    }
    if plan.distributions_hash.is_some() {
        md.push_str("; params sampled from --distributions");
    }
    md.push_str(".\n\n");
    md.push_str(&md_table);
    md.push('\n');
    if plan.seeds.is_some() {
        md.push_str("Values are the mean ± sample standard deviation over the seeds; the interval is the 95 % confidence interval of the mean (Student t).\n");
    }
    if let Some(b) = &plan.baseline {
        let _ = writeln!(md, "Changes are paired: (variant − {b}) / {b} per seed{}, then averaged; negative is better.", if plan.sweep.is_some() { " and sweep point" } else { "" });
    }
    let w = |name: &str, bytes: &[u8]| {
        write_atomic(&dir.join(name), bytes)
            .map_err(|e| Failure(format!("cannot write {}: {e}", dir.join(name).display())))
    };
    let runs_doc = json!({
        "servoflow_ablation": 1,
        "fingerprint": plan.fingerprint(),
        "plan": plan,
        "runs": results.iter().map(|r| r.to_json(&plan.run_name(r.index))).collect::<Vec<_>>(),
    });
    w(
        "runs.json",
        (serde_json::to_string_pretty(&runs_doc).unwrap_or_default() + "\n").as_bytes(),
    )?;
    w(
        if plan.sweep.is_some() {
            "sweep.csv"
        } else {
            "ablation.csv"
        },
        csv.as_bytes(),
    )?;
    w("ablation.md", md.as_bytes())?;
    plot_ablation(dir, plan, results).map_err(Failure)?;
    Ok(md_table)
}

/// Draws an ablation's figures from its `runs.json` and run folders; returns the files written.
pub fn plot_ablation_dir(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let path = dir.join("runs.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (plan, results) = read_results(&text, "servoflow_ablation")
        .map_err(|e| format!("{}: {e}", path.display()))?;
    plot_ablation(dir, &plan, &results)
}

fn read_results(text: &str, kind: &str) -> Result<(Plan, Vec<RunResult>), String> {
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
        .map(|r| RunResult::from_json(r).ok_or_else(|| format!("unreadable run {r}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((plan, runs))
}

fn plot_ablation(dir: &Path, plan: &Plan, results: &[RunResult]) -> Result<Vec<PathBuf>, String> {
    let mut written = vec![];
    let s = plan.n_seeds();
    let p = plan.n_points();
    let label = |vi: usize, pi: usize| match &plan.sweep {
        Some(sw) => format!("{} ({} = {})", plan.variants[vi], sw.param, sw.values[pi]),
        None => plan.variants[vi].clone(),
    };
    // Overlay of ‖e‖(t): the first seed of every cell.
    let mut series = vec![];
    for vi in 0..plan.variants.len() {
        for pi in 0..p {
            let run = dir.join("runs").join(plan.run_name((vi * p + pi) * s));
            let Ok((cols, data)) = plot::read_signals_csv(&run.join("signals.csv")) else {
                continue;
            };
            let resolved = std::fs::read_to_string(run.join("pipeline.toml")).unwrap_or_default();
            let table = plot::SignalTable {
                columns: &cols,
                data: &data,
            };
            let err = plot::metrics_of(&resolved)
                .into_iter()
                .find(|(k, _)| k == "error")
                .and_then(|(_, port)| table.norm(&port));
            if let (Some(t), Some(e)) = (table.column("t"), err) {
                series.push(Series {
                    label: label(vi, pi),
                    points: t.into_iter().zip(e).collect(),
                    color: vi * p + pi,
                    dashed: false,
                });
            }
        }
    }
    if !series.is_empty() {
        let path = dir.join("error_norms.png");
        plot::line_figure(
            &path,
            &format!(
                "Visual error norm ‖e‖, {}{}",
                plan.pipeline,
                if plan.seeds.is_some() {
                    format!(" (seed {})", plan.seed)
                } else {
                    String::new()
                }
            ),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: "‖e‖ [px]".into(),
                series,
            }],
            true,
        )?;
        written.push(path);
    }
    let rows = rows(plan, results);
    if plan.seeds.is_some_and(|n| n > 1) && plan.sweep.is_none() {
        let names: Vec<String> = (0..plan.variants.len())
            .flat_map(|vi| (0..p).map(move |pi| (vi, pi)))
            .map(|(vi, pi)| match &plan.sweep {
                Some(sw) => format!("{} {}={}", plan.variants[vi], sw.param, sw.values[pi]),
                None => plan.variants[vi].clone(),
            })
            .collect();
        let path = dir.join("boxplot.png");
        plot::box_figure(
            &path,
            &format!(
                "Per-seed visual error, {} ({} seeds from {}; box: quartiles, line: median, dot: mean, whiskers: min–max)",
                plan.pipeline,
                s,
                plan.seed
            ),
            &names,
            &[
                (
                    "mean ‖e‖ [px]".into(),
                    rows.iter().map(|r| r.per_seed[1].clone()).collect(),
                ),
                (
                    "max ‖e‖ [px]".into(),
                    rows.iter().map(|r| r.per_seed[0].clone()).collect(),
                ),
            ],
        )?;
        written.push(path);
    }
    if let Some(sw) = &plan.sweep {
        let xs: Option<Vec<f64>> = sw.values.iter().map(|v| v.parse::<f64>().ok()).collect();
        if let Some(xs) = xs {
            let mut panels = vec![];
            let metric_names = ["max ‖e‖ [px]", "mean ‖e‖ [px]", "RMS ‖e‖ [px]"];
            for (m, name) in metric_names.iter().enumerate() {
                panels.push(Panel {
                    title: String::new(),
                    y_desc: name.to_string(),
                    series: (0..plan.variants.len())
                        .map(|vi| Series {
                            label: plan.variants[vi].clone(),
                            points: (0..p)
                                .map(|pi| (xs[pi], rows[vi * p + pi].error[m].mean))
                                .collect(),
                            color: vi,
                            dashed: false,
                        })
                        .collect(),
                });
            }
            if let Some(b) = &plan.baseline {
                panels.push(Panel {
                    title: String::new(),
                    y_desc: format!("mean ‖e‖ vs {b} [%]"),
                    series: (0..plan.variants.len())
                        .filter(|&vi| &plan.variants[vi] != b)
                        .map(|vi| Series {
                            label: plan.variants[vi].clone(),
                            points: (0..p)
                                .filter_map(|pi| {
                                    rows[vi * p + pi]
                                        .change
                                        .as_ref()
                                        .map(|c| (xs[pi], c[1].mean))
                                })
                                .collect(),
                            color: vi,
                            dashed: false,
                        })
                        .collect(),
                });
            }
            let path = dir.join("sweep.png");
            plot::line_figure(
                &path,
                &format!(
                    "Visual error against {}, {}{}",
                    sw.param,
                    plan.pipeline,
                    if plan.seeds.is_some() {
                        format!(" (mean over {s} seeds)")
                    } else {
                        String::new()
                    }
                ),
                &sw.param,
                &panels,
                true,
            )?;
            written.push(path);
        }
    }
    Ok(written)
}

/// What one `merge` produced.
pub struct MergeReport {
    /// The comparison table.
    pub text: String,
    /// Runs that failed (their messages).
    pub failures: Vec<String>,
}

fn link_or_copy(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        if !e.file_type()?.is_file() {
            continue;
        }
        let name = e.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue;
        }
        let dst = to.join(&name);
        let _ = std::fs::remove_file(&dst);
        if std::fs::hard_link(e.path(), &dst).is_err() {
            let tmp = to.join(format!(
                ".{}.partial-{}",
                name.to_string_lossy(),
                std::process::id()
            ));
            std::fs::copy(e.path(), &tmp)?;
            std::fs::rename(&tmp, &dst)?;
        }
    }
    Ok(())
}

fn plan_difference(a: &Plan, b: &Plan) -> String {
    let mut d = vec![];
    if a.pipeline_hash != b.pipeline_hash {
        d.push(format!(
            "the pipeline text differs ({} `{}` vs {} `{}`)",
            a.pipeline, a.pipeline_hash, b.pipeline, b.pipeline_hash
        ));
    }
    if a.distributions_hash != b.distributions_hash {
        d.push("the --distributions files differ".into());
    }
    if a.variants != b.variants {
        d.push(format!(
            "variants {} vs {}",
            a.variants.join(","),
            b.variants.join(",")
        ));
    }
    if a.seed != b.seed || a.seeds != b.seeds {
        d.push(format!(
            "seeds {}+{} vs {}+{}",
            a.seed,
            a.seeds.unwrap_or(1),
            b.seed,
            b.seeds.unwrap_or(1)
        ));
    }
    if a.sets != b.sets {
        d.push("--set options differ".into());
    }
    if a.baseline != b.baseline {
        d.push("--baseline differs".into());
    }
    if a.sweep != b.sweep {
        d.push("--sweep differs".into());
    }
    if d.is_empty() {
        d.push("the options differ".into());
    }
    d.join("; ")
}

/// Runs `servoflow merge`: checks that the shard folders are the complete set of one ablation
/// and writes that ablation's files into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<MergeReport, Failure> {
    let mut shards: Vec<(PathBuf, Plan, u64, u64, Vec<RunResult>)> = vec![];
    for d in dirs {
        let path = d.join("shard.json");
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Failure(format!(
                "{}: {e} (is {} the --out folder of an `ablate --shard i/n`?)",
                path.display(),
                d.display()
            ))
        })?;
        let v: Value = serde_json::from_str(&text)
            .map_err(|e| Failure(format!("{}: not valid JSON: {e}", path.display())))?;
        let (plan, runs) = read_results(&text, "servoflow_shard")
            .map_err(|e| Failure(format!("{}: {e}", path.display())))?;
        let (i, n) = (
            v["shard"][0].as_u64().unwrap_or(0),
            v["shard"][1].as_u64().unwrap_or(0),
        );
        if v["fingerprint"].as_str() != Some(plan.fingerprint().as_str()) {
            return Err(Failure(format!(
                "{}: the fingerprint does not match its plan (file edited or from another servoflow version)",
                path.display()
            )));
        }
        shards.push((d.clone(), plan, i, n, runs));
    }
    let Some((d0, plan, _, n, _)) = shards.first().cloned() else {
        return Err(Failure("merge: no shard folders given".into()));
    };
    for (d, p, _, ni, _) in &shards[1..] {
        if *p != plan {
            return Err(Failure(format!(
                "cannot merge {} with {}: they are shards of different ablations: {}",
                d.display(),
                d0.display(),
                plan_difference(&plan, p)
            )));
        }
        if *ni != n {
            return Err(Failure(format!(
                "cannot merge {} (one of {ni} shards) with {} (one of {n} shards)",
                d.display(),
                d0.display()
            )));
        }
    }
    let mut seen: Vec<Option<&PathBuf>> = vec![None; n as usize];
    for (d, _, i, _, _) in &shards {
        let slot = &mut seen[(*i - 1) as usize];
        if let Some(other) = slot {
            return Err(Failure(format!(
                "shard {i}/{n} is given twice: {} and {}",
                other.display(),
                d.display()
            )));
        }
        *slot = Some(d);
    }
    let missing: Vec<String> = seen
        .iter()
        .enumerate()
        .filter(|(_, s)| s.is_none())
        .map(|(i, _)| format!("{}/{n}", i + 1))
        .collect();
    if !missing.is_empty() {
        return Err(Failure(format!(
            "missing shard{} {} (run `servoflow ablate ... --shard I/{n}` for each and pass every folder)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", ")
        )));
    }
    let mut results: Vec<Option<RunResult>> = vec![None; plan.len()];
    let mut from: Vec<Option<PathBuf>> = vec![None; plan.len()];
    for (d, _, i, _, runs) in &shards {
        for r in runs {
            if r.index >= plan.len() || (r.index as u64) % n != i - 1 {
                return Err(Failure(format!(
                    "{}: run {} does not belong to shard {i}/{n}",
                    d.display(),
                    r.index
                )));
            }
            from[r.index] = Some(d.clone());
            results[r.index] = Some(r.clone());
        }
    }
    let results: Vec<RunResult> = results
        .into_iter()
        .enumerate()
        .map(|(j, r)| {
            r.ok_or_else(|| {
                Failure(format!(
                    "run {} ({}) is missing from its shard",
                    j,
                    plan.run_name(j)
                ))
            })
        })
        .collect::<Result<_, _>>()?;
    std::fs::create_dir_all(out.join("runs"))
        .map_err(|e| format!("cannot create the output folder {}: {e}", out.display()))?;
    let out_canon = out.canonicalize().ok();
    for (j, d) in from.iter().enumerate() {
        let d = d.as_ref().expect("every run has a shard");
        if d.canonicalize().ok() == out_canon {
            continue;
        }
        let name = plan.run_name(j);
        let src = d.join("runs").join(&name);
        if src.is_dir() {
            link_or_copy(&src, &out.join("runs").join(&name))
                .map_err(|e| format!("cannot copy {}: {e}", src.display()))?;
        }
    }
    let failures = results
        .iter()
        .filter_map(|r| {
            r.message
                .as_ref()
                .map(|m| format!("{}: {m}", plan.run_name(r.index)))
        })
        .collect();
    let text = write_outputs(&plan, &results, out)?;
    Ok(MergeReport { text, failures })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_and_sweeps_parse() {
        assert_eq!(parse_shard("2/4").unwrap(), (2, 4));
        for bad in ["3/2", "0/4", "1/0", "x/2", "1", "-1/2"] {
            assert!(parse_shard(bad).is_err(), "{bad}");
        }
        let s = parse_sweep("dob_bandwidth=0.5,1,2").unwrap();
        assert_eq!(s.values, ["0.5", "1", "2"]);
        let s = parse_sweep("h=0.5:10:3").unwrap();
        assert_eq!(s.values, ["0.5", "5.25", "10.0"]);
        let s = parse_sweep("a=[1, 2],[3, 4]").unwrap();
        assert_eq!(s.values, ["[1, 2]", "[3, 4]"]);
        assert!(parse_sweep("=1,2").is_err());
        assert!(parse_sweep("h=1,1").is_err());
    }

    #[test]
    fn numbers_are_fixed_and_never_negative_zero() {
        assert_eq!(num(-0.0000001, 3), "0.000");
        assert_eq!(num(1.23456789, 6), "1.234568");
        assert_eq!(num(f64::NAN, 3), "NaN");
        let s = stats(&[1.0, 2.0, 3.0]);
        assert!((s.std - 1.0).abs() < 1e-12);
        assert!((s.hi - (2.0 + 4.303 / 3f64.sqrt())).abs() < 1e-9);
    }
}
