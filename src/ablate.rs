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
use servoflow_core::metrics::{Column, MetricResult, Reduction, TableRole};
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
    /// `--baseline V` (default: the file's `[ablate] baseline` when it runs, else the first
    /// variant).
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
    /// The table's metric columns: every variant's `ablate` columns, in order of first
    /// appearance over the grid (a variant without a metric leaves its cells empty).
    pub columns: Vec<Column>,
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
    /// One value per column of [`Plan::columns`] (`None`: the run has no such metric).
    pub metrics: Vec<Option<f64>>,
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
    fn to_json(&self, name: &str, columns: &[Column]) -> Value {
        let mut m = serde_json::Map::new();
        for (c, v) in columns.iter().zip(&self.metrics) {
            m.insert(c.name.clone(), enc(*v));
        }
        json!({
            "index": self.index,
            "name": name,
            "completed": self.completed,
            "samples": self.samples,
            "metrics": m,
            "message": self.message,
        })
    }
    fn from_json(v: &Value, columns: &[Column]) -> Option<RunResult> {
        Some(RunResult {
            index: v.get("index")?.as_u64()? as usize,
            completed: v.get("completed")?.as_bool()?,
            samples: v.get("samples")?.as_u64()?,
            metrics: columns
                .iter()
                .map(|c| dec(&v["metrics"][&c.name]))
                .collect(),
            message: v.get("message").and_then(Value::as_str).map(str::to_string),
        })
    }
    /// The run's values of the plan's columns, from its metric results.
    fn from_metrics(
        index: usize,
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
            completed: s["completed"].as_bool().unwrap_or(false) && message.is_none(),
            samples: s["samples"].as_u64().unwrap_or(0),
            metrics: columns.iter().map(value).collect(),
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
        None => servoflow_core::pipeline::load(src, &LoadOptions::default())
            .ok()
            .and_then(|d| d.ablate_baseline.map(|(b, _)| b))
            .filter(|b| variants.contains(b))
            .or_else(|| has_variants.then(|| variants[0].clone())),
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
    let mut plan = Plan {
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
        columns: vec![],
    };
    // Every (variant, sweep point) must load and build: errors now, before anything is written.
    let mut errors: Vec<String> = vec![];
    let s = plan.n_seeds();
    for vp in 0..plan.variants.len() * plan.n_points() {
        let opts = plan.load_options(vp * s);
        let r = load_with_distributions(src, &opts, dsrc).and_then(|d| model::build(d, reg));
        if let Ok(m) = &r {
            for metric in &m.metrics {
                for c in metric.spec.table_columns(&metric.components) {
                    if !plan.columns.iter().any(|x| x.name == c.name) {
                        plan.columns.push(c);
                    }
                }
            }
        }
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
            "runs": results.iter().map(|r| r.to_json(&plan.run_name(r.index), &plan.columns)).collect::<Vec<_>>(),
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
        metrics: vec![None; plan.columns.len()],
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
        Ok(o) => RunResult::from_metrics(
            j,
            &o.summary,
            &o.sim.metrics().results(),
            &plan.columns,
            o.error.clone(),
        ),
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
    /// Per column of `Plan::columns`: the statistics over seeds (`None`: no run has a value).
    values: Vec<Option<Stats>>,
    /// Per column: the paired change against the baseline (compared columns, with a baseline).
    change: Vec<Option<Stats>>,
    failed: usize,
    /// Per column: the per-seed values (NaN where a run has none), for the box plot.
    per_seed: Vec<Vec<f64>>,
}

fn rows(plan: &Plan, results: &[RunResult]) -> Vec<Row> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let cell = |vi: usize, pi: usize| &results[(vi * p + pi) * s..(vi * p + pi + 1) * s];
    let bi = plan
        .baseline
        .as_ref()
        .and_then(|b| plan.variants.iter().position(|v| v == b));
    let value = |r: &RunResult, c: usize| r.metrics.get(c).copied().flatten();
    let mut out = vec![];
    for vi in 0..plan.variants.len() {
        for pi in 0..p {
            let runs = cell(vi, pi);
            let per_seed: Vec<Vec<f64>> = (0..plan.columns.len())
                .map(|c| {
                    runs.iter()
                        .map(|r| value(r, c).unwrap_or(f64::NAN))
                        .collect()
                })
                .collect();
            let values = (0..plan.columns.len())
                .map(|c| {
                    runs.iter()
                        .any(|r| value(r, c).is_some())
                        .then(|| stats(&per_seed[c]))
                })
                .collect();
            let change = (0..plan.columns.len())
                .map(|c| {
                    let bi = bi.filter(|_| plan.columns[c].table == TableRole::Compare)?;
                    let base = cell(bi, pi);
                    let ch: Vec<f64> = runs
                        .iter()
                        .zip(base)
                        .map(|(r, b)| {
                            let (x, y) = (
                                value(r, c).unwrap_or(f64::NAN),
                                value(b, c).unwrap_or(f64::NAN),
                            );
                            100.0 * (x - y) / y
                        })
                        .collect();
                    Some(stats(&ch))
                })
                .collect();
            out.push(Row {
                variant: plan.variants[vi].clone(),
                point: plan.sweep.as_ref().map(|sw| sw.values[pi].clone()),
                samples: runs.iter().map(|r| r.samples as f64).sum::<f64>() / s as f64,
                values,
                change,
                failed: runs.iter().filter(|r| !r.completed).count(),
                per_seed,
            });
        }
    }
    out
}

const PX: usize = 6;
const PCT: usize = 4;

/// Indices of the plan's columns with table role `role`.
fn of_role(plan: &Plan, role: TableRole) -> Vec<usize> {
    (0..plan.columns.len())
        .filter(|&c| plan.columns[c].table == role)
        .collect()
}

/// The change column's name: `NAME_REDUCTION_change_pct` (`[i]` for a component).
fn change_name(c: &Column) -> String {
    let comp = c.name.rfind('[').map(|i| &c.name[i..]).unwrap_or("");
    format!("{}_{}_change_pct{comp}", c.metric, c.reduction.name())
}

/// `ablation.csv` (or `sweep.csv`): per `docs/pipeline-format.md`, the compared metrics' means,
/// `_std`, intervals and changes, then the brief metrics' means and `_std`, then `failed_runs`.
fn table_csv(plan: &Plan, rows: &[Row]) -> String {
    let seeded = plan.seeds.is_some();
    let cmp = of_role(plan, TableRole::Compare);
    let brief = of_role(plan, TableRole::Brief);
    let name = |c: usize| plan.columns[c].name.clone();
    let mut h: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        h.push(sw.param.clone());
    }
    h.push("samples".into());
    h.extend(cmp.iter().map(|&c| name(c)));
    if seeded {
        h.extend(cmp.iter().map(|&c| format!("{}_std", name(c))));
        for &c in &cmp {
            h.push(format!("{}_ci95_lo", name(c)));
            h.push(format!("{}_ci95_hi", name(c)));
        }
    }
    if plan.baseline.is_some() {
        h.extend(cmp.iter().map(|&c| change_name(&plan.columns[c])));
        if seeded {
            for &c in &cmp {
                let n = change_name(&plan.columns[c]);
                h.push(format!("{n}_std"));
                h.push(format!("{n}_ci95_lo"));
                h.push(format!("{n}_ci95_hi"));
            }
        }
    }
    h.extend(brief.iter().map(|&c| name(c)));
    if seeded {
        h.extend(brief.iter().map(|&c| format!("{}_std", name(c))));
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
        let o = |s: &Option<Stats>, f: &dyn Fn(&Stats) -> f64, d: usize| {
            s.as_ref().map(|s| num(f(s), d)).unwrap_or_default()
        };
        c.extend(cmp.iter().map(|&i| o(&r.values[i], &|s| s.mean, PX)));
        if seeded {
            c.extend(cmp.iter().map(|&i| o(&r.values[i], &|s| s.std, PX)));
            for &i in &cmp {
                c.push(o(&r.values[i], &|s| s.lo, PX));
                c.push(o(&r.values[i], &|s| s.hi, PX));
            }
        }
        if plan.baseline.is_some() {
            c.extend(cmp.iter().map(|&i| o(&r.change[i], &|s| s.mean, PCT)));
            if seeded {
                for &i in &cmp {
                    c.push(o(&r.change[i], &|s| s.std, PCT));
                    c.push(o(&r.change[i], &|s| s.lo, PCT));
                    c.push(o(&r.change[i], &|s| s.hi, PCT));
                }
            }
        }
        c.extend(brief.iter().map(|&i| o(&r.values[i], &|s| s.mean, PX)));
        if seeded {
            c.extend(brief.iter().map(|&i| o(&r.values[i], &|s| s.std, PX)));
        }
        c.push(r.failed.to_string());
        out.push_str(&c.join(","));
        out.push('\n');
    }
    out
}

/// A title without its trailing ` [unit]`.
fn without_unit(t: &str) -> &str {
    match t.rfind(" [") {
        Some(i) if t.ends_with(']') => &t[..i],
        _ => t,
    }
}

/// The columns `ablation.md` summarises per compared metric: its interval column (the mean,
/// else its first column) and its change columns (the mean, then the max, else the first).
fn headline(plan: &Plan, cmp: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let mut ci = vec![];
    let mut change = vec![];
    let mut metrics: Vec<&str> = vec![];
    for &c in cmp {
        let m = plan.columns[c].metric.as_str();
        if !metrics.contains(&m) {
            metrics.push(m);
        }
    }
    for m in metrics {
        let cols: Vec<usize> = cmp
            .iter()
            .copied()
            .filter(|&c| plan.columns[c].metric == m)
            .collect();
        let find = |r: Reduction| {
            cols.iter()
                .copied()
                .find(|&c| plan.columns[c].reduction == r && plan.columns[c].component.is_none())
        };
        let (mean, max) = (find(Reduction::Mean), find(Reduction::Max));
        ci.push(mean.unwrap_or(cols[0]));
        match (mean, max) {
            (None, None) => change.push(cols[0]),
            _ => change.extend(mean.into_iter().chain(max)),
        }
    }
    (ci, change)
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
    let cmp = of_role(plan, TableRole::Compare);
    let brief = of_role(plan, TableRole::Brief);
    let (ci, change) = headline(plan, &cmp);
    let title = |c: usize| plan.columns[c].title.clone();
    let mut head: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        head.push(sw.param.clone());
    }
    head.extend(cmp.iter().map(|&c| title(c)));
    if seeded {
        head.extend(ci.iter().map(|&c| format!("95 % CI of {}", title(c))));
    }
    if let Some(b) = &plan.baseline {
        head.extend(
            change
                .iter()
                .map(|&c| format!("{} vs {b}", without_unit(&title(c)))),
        );
    }
    head.extend(brief.iter().map(|&c| title(c)));
    let mut body: Vec<Vec<String>> = vec![];
    for r in rows {
        let mut c = vec![r.variant.clone()];
        if let Some(p) = &r.point {
            c.push(p.clone());
        }
        let o = |i: usize| {
            r.values[i]
                .as_ref()
                .map(|s| pm(s, plan.columns[i].digits))
                .unwrap_or("–".into())
        };
        c.extend(cmp.iter().map(|&i| o(i)));
        if seeded {
            for &i in &ci {
                let d = plan.columns[i].digits;
                c.push(match &r.values[i] {
                    Some(s) => format!("[{}, {}]", num(s.lo, d), num(s.hi, d)),
                    None => "–".into(),
                });
            }
        }
        if plan.baseline.is_some() {
            for &i in &change {
                let Some(s) = &r.change[i] else {
                    c.push("–".into());
                    continue;
                };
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
        c.extend(brief.iter().map(|&i| o(i)));
        if r.failed > 0 {
            c[0] = format!("{} ({} failed)", c[0], r.failed);
        }
        body.push(c);
    }
    pad_table(&head, &body)
}

/// `head` and `body` as a Markdown table, every column padded to its widest cell (the first
/// left-aligned, the others right-aligned).
fn pad_table(head: &[String], body: &[Vec<String>]) -> String {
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
    let mut out = line(head);
    out.push('|');
    for (i, w) in widths.iter().enumerate() {
        if i == 0 {
            let _ = write!(out, ":{}|", "-".repeat(w + 1));
        } else {
            let _ = write!(out, "{}:|", "-".repeat(w + 1));
        }
    }
    out.push('\n');
    for r in body {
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
        "runs": results.iter().map(|r| r.to_json(&plan.run_name(r.index), &plan.columns)).collect::<Vec<_>>(),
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
        .map(|r| {
            RunResult::from_json(r, &plan.columns).ok_or_else(|| format!("unreadable run {r}"))
        })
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
    let cmp = of_role(plan, TableRole::Compare);
    let (_, headline) = headline(plan, &cmp);
    if plan.seeds.is_some_and(|n| n > 1) && plan.sweep.is_none() && !headline.is_empty() {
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
                "Per-seed metrics, {} ({} seeds from {}; box: quartiles, line: median, dot: mean, whiskers: min–max)",
                plan.pipeline,
                s,
                plan.seed
            ),
            &names,
            &headline
                .iter()
                .map(|&c| {
                    (
                        plan.columns[c].title.clone(),
                        rows.iter().map(|r| r.per_seed[c].clone()).collect(),
                    )
                })
                .collect::<Vec<_>>(),
        )?;
        written.push(path);
    }
    if let Some(sw) = &plan.sweep {
        let xs: Option<Vec<f64>> = sw.values.iter().map(|v| v.parse::<f64>().ok()).collect();
        if let (Some(xs), false) = (xs, cmp.is_empty()) {
            let mut panels = vec![];
            for &m in &cmp {
                panels.push(Panel {
                    title: String::new(),
                    y_desc: plan.columns[m].title.clone(),
                    series: (0..plan.variants.len())
                        .map(|vi| Series {
                            label: plan.variants[vi].clone(),
                            points: (0..p)
                                .map(|pi| {
                                    let v = rows[vi * p + pi].values[m].as_ref();
                                    (xs[pi], v.map(|s| s.mean).unwrap_or(f64::NAN))
                                })
                                .collect(),
                            color: vi,
                            dashed: false,
                        })
                        .collect(),
                });
            }
            if let (Some(b), Some(&h)) = (&plan.baseline, headline.first()) {
                panels.push(Panel {
                    title: String::new(),
                    y_desc: format!("{} vs {b} [%]", without_unit(&plan.columns[h].title)),
                    series: (0..plan.variants.len())
                        .filter(|&vi| &plan.variants[vi] != b)
                        .map(|vi| Series {
                            label: plan.variants[vi].clone(),
                            points: (0..p)
                                .filter_map(|pi| {
                                    rows[vi * p + pi].change[h]
                                        .as_ref()
                                        .map(|c| (xs[pi], c.mean))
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
                    "Metrics against {}, {}{}",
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
    if a.columns != b.columns {
        d.push("the metric columns differ".into());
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
