//! The grid of an ablation: the [`Plan`] (variants × sweep points × seeds), `--sweep` and
//! `--shard` parsing, run names, and the checks made before anything runs.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use servoflow_core::diag::{hint, Source};
use servoflow_core::metrics::Column;
use servoflow_core::pipeline::{load_with_distributions, variant_names};
use servoflow_core::{doc, model, LoadOptions, Registry};

use servoflow_core::limits::{MAX_GRID_RUNS, MAX_SEEDS, MAX_SWEEP_POINTS};

use super::{AblateArgs, Failure};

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
    pub(super) fn n_seeds(&self) -> usize {
        self.seeds.unwrap_or(1) as usize
    }
    pub(super) fn n_points(&self) -> usize {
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
    pub(super) fn cell(&self, j: usize) -> (usize, usize, usize) {
        let s = self.n_seeds();
        let p = self.n_points();
        (j / (p * s), (j / s) % p, j % s)
    }
    pub(super) fn seed_of(&self, si: usize) -> u64 {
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
    pub(super) fn load_options(&self, j: usize) -> LoadOptions {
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

pub(super) fn fnv(text: &str) -> String {
    fnv_bytes(text.as_bytes())
}

/// FNV-1a (64 bits) of `bytes`, as 16 hex digits.
pub(super) fn fnv_bytes(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf29ce484222325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// The grid indices `0..len` that shard `i/n` runs (every index with j mod n = i − 1; all of
/// them without a shard).
pub(crate) fn shard_indices(len: usize, shard: Option<(u64, u64)>) -> Vec<usize> {
    (0..len)
        .filter(|j| shard.is_none_or(|(i, n)| (*j as u64) % n == i - 1))
        .collect()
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

pub(super) fn split_top_level(s: &str) -> Vec<String> {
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
            .filter(|&n| (1..=MAX_SWEEP_POINTS).contains(&n))
            .ok_or_else(|| {
                format!(
                    "--sweep {s}: the count `{}` must be an integer from 1 to {MAX_SWEEP_POINTS}",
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
    if values.len() > MAX_SWEEP_POINTS {
        return Err(format!(
            "--sweep {s}: {} values, more than the {MAX_SWEEP_POINTS} a sweep may have",
            values.len()
        ));
    }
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

pub(super) fn param_names(src: &Source) -> Vec<String> {
    doc::parse(src)
        .ok()
        .and_then(|r| r.get("params").and_then(|p| p.as_table()).cloned())
        .map(|t| t.into_iter().map(|(k, _)| k.name).collect())
        .unwrap_or_default()
}

pub(super) fn file_seed(src: &Source) -> u64 {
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

/// The variants to run: `--variants` (each declared, none twice), else every variant of the
/// file, else the single `base`.
fn select_variants(
    args: &AblateArgs,
    src: &Source,
    file_variants: &[String],
) -> Result<Vec<String>, Failure> {
    let has_variants = !file_variants.is_empty();
    Ok(match &args.variants {
        None if has_variants => file_variants.to_vec(),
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
    })
}

/// Builds the plan from the arguments, checking everything that can be checked before running
/// (so bad input writes nothing).
pub(super) fn plan_of(
    args: &AblateArgs,
    src: &Source,
    dsrc: Option<&Source>,
    reg: &Registry,
) -> Result<Plan, Failure> {
    let file_variants = variant_names(src);
    let has_variants = !file_variants.is_empty();
    let variants = select_variants(args, src, &file_variants)?;
    let baseline = baseline_of(args, src, &variants, has_variants)?;
    let sweep = args
        .sweep
        .as_deref()
        .map(|s| sweep_of(s, src))
        .transpose()?;
    let seed = seed_of(args, src)?;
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
    if plan.len() as u64 > MAX_GRID_RUNS {
        return Err(Failure(format!(
            "the grid has {} runs, more than the {MAX_GRID_RUNS} an ablation may have: fewer --seeds, sweep points or variants",
            plan.len()
        )));
    }
    check_cells(&mut plan, src, dsrc, reg)?;
    Ok(plan)
}

/// The variant the change columns compare against: `--baseline` (one of the variants run), else
/// the file's `[ablate] baseline` when it runs, else the first variant (none without variants).
fn baseline_of(
    args: &AblateArgs,
    src: &Source,
    variants: &[String],
    has_variants: bool,
) -> Result<Option<String>, Failure> {
    Ok(match &args.baseline {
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
    })
}

/// `--sweep S` parsed, its param a usable name that the file's `[params]` has.
fn sweep_of(s: &str, src: &Source) -> Result<Sweep, Failure> {
    let sw = parse_sweep(s)?;
    if let Some(p) = servoflow_core::pipeline::name_problem(&sw.param) {
        return Err(Failure(format!(
            "--sweep {}: the param name {p}, and it becomes part of the run folder names",
            sw.param
        )));
    }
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
    Ok(sw)
}

/// The first seed (`--seed`, else the file's), with `--seeds` checked: at least 1, at most
/// [`MAX_SEEDS`], the last seed within 64 bits.
fn seed_of(args: &AblateArgs, src: &Source) -> Result<u64, Failure> {
    if args.seeds == Some(0) {
        return Err(Failure("--seeds must be at least 1".into()));
    }
    if let Some(n) = args.seeds.filter(|&n| n > MAX_SEEDS) {
        return Err(Failure(format!(
            "--seeds {n}: more than the {MAX_SEEDS} seeds an ablation may run"
        )));
    }
    let seed = args.seed.unwrap_or_else(|| file_seed(src));
    if seed.checked_add(args.seeds.unwrap_or(1) - 1).is_none() {
        return Err(Failure(format!(
            "--seed {seed} --seeds {}: the last seed would overflow a 64-bit integer",
            args.seeds.unwrap_or(1)
        )));
    }
    Ok(seed)
}

/// Every (variant, sweep point) must load and build: errors now, before anything is written.
/// Collects the plan's metric columns from the models built.
fn check_cells(
    plan: &mut Plan,
    src: &Source,
    dsrc: Option<&Source>,
    reg: &Registry,
) -> Result<(), Failure> {
    let mut errors: Vec<String> = vec![];
    let s = plan.n_seeds();
    for vp in 0..plan.variants.len() * plan.n_points() {
        let opts = plan.load_options(vp * s);
        let r = load_with_distributions(src, &opts, dsrc)
            .and_then(|d| model::build(d, reg))
            .and_then(|m| crate::run::check_recording(&m).map(|()| m));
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
    Ok(())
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
}
