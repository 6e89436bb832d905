//! `servoflow study FILE`: a trade-off study in one command. A study file names a pipeline, the
//! variants to compare, each variant's own sweep of its gain(s), the noise levels (params such as
//! `pixel_noise`), the seeds and the metric pairs to plot; the study runs the whole grid in
//! parallel and writes `study.csv`, `study.md`, `study.json` (every run's metrics, what `plot`
//! and `merge` read) and one Pareto figure per noise level and metric pair.
//!
//! The grid is ordered variant (the study file's order), sweep point (first param outermost),
//! noise level, seed; `--shard i/n` runs the runs `j` with `j mod n = i − 1` and `merge` combines
//! the shards into exactly the files one run writes. Everything is checked before anything runs:
//! the study file's keys and values, the pipeline's variants and params, every row's pipeline
//! (loaded and built) and every metric column (from a two-tick run of each variant), each error
//! at its `FILE:LINE:COL`. See `docs/tradeoffs.md`.

pub mod exec;
pub mod figures;
pub mod grid;
pub mod output;
pub mod schema;
pub mod table;

use std::path::{Path, PathBuf};

use servoflow_core::diag::{hint, Diagnostic, Source};
use servoflow_core::pipeline::{load, read_source, variant_names};
use servoflow_core::{doc, model, Diagnostics, LoadOptions, Registry};

pub use grid::StudyPlan;
pub use output::{is_study_dir, is_study_shard, merge, plot_dir};
pub use schema::{read_study, StudyDef};

use crate::ablate::Failure;

/// What `study` was asked to do (the command line, parsed).
#[derive(Clone, Debug, Default)]
pub struct StudyArgs {
    /// The study file.
    pub file: PathBuf,
    /// `--out DIR` (default `runs/<study stem>-study/`, a shard: its `shard-I-of-N/`).
    pub out: Option<PathBuf>,
    /// `--jobs J` (default: all cores).
    pub jobs: Option<usize>,
    /// `--shard i/n`.
    pub shard: Option<String>,
    /// Show the progress bar.
    pub progress: bool,
}

/// What one `study` produced (for the CLI to print).
pub struct StudyReport {
    /// The Markdown table, or the shard note.
    pub text: String,
    /// The output folder.
    pub dir: PathBuf,
    /// Runs that failed (their messages).
    pub failures: Vec<String>,
}

fn diags(d: Diagnostics) -> Failure {
    Failure(d.to_string())
}

/// The default output folder: `runs/<study stem>-study/` (a shard: `shard-I-of-N/` in it).
pub fn default_out_dir(file: &Path, shard: Option<(u64, u64)>) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "study".into());
    let d = PathBuf::from("runs").join(format!("{stem}-study"));
    match shard {
        Some((i, n)) => d.join(format!("shard-{i}-of-{n}")),
        None => d,
    }
}

/// The pipeline's `[params]` names and `[run] seed`.
fn pipeline_facts(src: &Source) -> (Vec<String>, u64) {
    let names = doc::parse(src)
        .ok()
        .and_then(|r| r.get("params").and_then(|p| p.as_table()).cloned())
        .map(|t| t.into_iter().map(|(k, _)| k.name).collect())
        .unwrap_or_default();
    let seed = load(src, &LoadOptions::default())
        .map(|d| d.run.seed)
        .unwrap_or(0);
    (names, seed)
}

/// Checks the study's names against the pipeline: variants, and every param it sets or sweeps.
fn check_names(def: &StudyDef, psrc: &Source) -> Vec<Diagnostic> {
    let src = &def.source;
    let mut errors = vec![];
    let file_variants = variant_names(psrc);
    for v in &def.variants {
        if let Some(pv) = &v.pipeline_variant {
            if !file_variants.contains(pv) {
                let what = if file_variants.is_empty() {
                    format!(
                        "{} declares no [variants.*] (use `variant = \"base\"`)",
                        psrc.name
                    )
                } else {
                    format!(
                        "{} has no variant `{pv}`{}",
                        psrc.name,
                        hint(pv, file_variants.iter().map(String::as_str))
                    )
                };
                errors.push(src.diag(v.span.start, format!("[variants.{}]: {what}", v.name)));
            }
        }
    }
    let (params, _) = pipeline_facts(psrc);
    let check = |name: &str, span: &std::ops::Range<usize>, errors: &mut Vec<Diagnostic>| {
        if !params.iter().any(|p| p == name) {
            errors.push(src.diag(
                span.start,
                format!(
                    "{}'s [params] has no `{name}`{}",
                    psrc.name,
                    hint(name, params.iter().map(String::as_str))
                ),
            ));
        }
    };
    for (k, _, span) in &def.sets {
        check(k, span, &mut errors);
    }
    for n in &def.noise {
        check(&n.param, &n.span, &mut errors);
    }
    for v in &def.variants {
        for l in &v.sweep {
            check(&l.param, &l.span, &mut errors);
        }
        for (k, _) in &v.sets {
            check(k, &v.span, &mut errors);
        }
    }
    errors
}

/// Every row must load and build, and every metric column must be declared by at least one
/// variant (a variant may lack one: classical has no estimate, so no estimate noise).
fn check_rows(def: &StudyDef, plan: &StudyPlan, psrc: &Source, reg: &Registry) -> Vec<String> {
    let mut errors: Vec<String> = vec![];
    let mut produced = vec![false; def.metrics.len()];
    let mut available: Vec<String> = vec![];
    for r in 0..plan.rows.len() {
        let opts = plan.load_options(r * plan.seeds as usize);
        let vname = &plan.variants[plan.rows[r].variant].name;
        let built = load(psrc, &opts).and_then(|d| model::build(d, reg));
        let m = match built {
            Ok(m) => m,
            Err(d) => {
                let sets: Vec<String> = plan
                    .sets_of(r)
                    .iter()
                    .map(|(k, v)| format!("{k}={v}"))
                    .collect();
                for e in d.0 {
                    let line = format!("{e} [study variant {vname}, {}]", sets.join(" "));
                    if !errors.contains(&line) {
                        errors.push(line);
                    }
                }
                continue;
            }
        };
        let have = exec::model_columns(&m);
        for (mi, c) in def.metrics.iter().enumerate() {
            produced[mi] |= have.contains(c);
        }
        for k in have {
            if !available.contains(&k) {
                available.push(k);
            }
        }
    }
    if !errors.is_empty() {
        return errors;
    }
    // A variant may lack a metric (classical has no estimate: its estimate noise is empty), but
    // a column that no variant produces is a typo or an undeclared metric.
    for (mi, m) in def.metrics.iter().enumerate() {
        if !produced[mi] {
            errors.push(
                def.source
                    .diag(
                        metric_span(def, mi),
                        format!(
                            "no variant of {} produces the metric column `{m}`{} (declare it as a [metrics.NAME] table in the pipeline)",
                            psrc.name,
                            hint(m, available.iter().map(String::as_str))
                        ),
                    )
                    .to_string(),
            );
        }
    }
    errors
}

/// The byte offset of the `mi`-th entry of `metrics = [...]`.
fn metric_span(def: &StudyDef, mi: usize) -> usize {
    doc::parse(&def.source)
        .ok()
        .and_then(|r| {
            r.get("metrics")
                .and_then(|m| m.as_array())
                .and_then(|a| a.get(mi).map(|n| n.span.start))
        })
        .unwrap_or(0)
}

/// Reads the study file and its pipeline and builds the checked plan.
pub fn plan_of(file: &Path, reg: &Registry) -> Result<(StudyPlan, Source), Failure> {
    let def = read_study(file).map_err(diags)?;
    let psrc = read_source(&def.pipeline).map_err(|d| {
        Failure(
            def.source
                .diag(
                    def.pipeline_span.start,
                    format!(
                        "cannot read the pipeline: {}",
                        d.0.iter()
                            .map(|e| e.message.clone())
                            .collect::<Vec<_>>()
                            .join("; ")
                    ),
                )
                .to_string(),
        )
    })?;
    let errors = check_names(&def, &psrc);
    if !errors.is_empty() {
        return Err(diags(Diagnostics(errors)));
    }
    let (_, file_seed) = pipeline_facts(&psrc);
    let plan = StudyPlan::new(&def, &psrc.text, def.first_seed.unwrap_or(file_seed));
    let errors = check_rows(&def, &plan, &psrc, reg);
    if !errors.is_empty() {
        return Err(Failure(errors.join("\n")));
    }
    Ok((plan, psrc))
}

/// Runs `servoflow study`.
pub fn study(args: &StudyArgs, reg: &Registry) -> Result<StudyReport, Failure> {
    let shard = args
        .shard
        .as_deref()
        .map(crate::ablate::parse_shard)
        .transpose()?;
    let (plan, psrc) = plan_of(&args.file, reg)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&args.file, shard));
    let indices = crate::ablate::shard_indices(plan.len(), shard);
    std::fs::create_dir_all(&dir)
        .map_err(|e| format!("cannot create the output folder {}: {e}", dir.display()))?;
    let runs = crate::ablate::par_grid(&indices, args.jobs, args.progress, "study", |j| {
        exec::run_one(&plan, j, &psrc, reg)
    })?;
    let failures = output::failures(&plan, &runs);
    let text = match shard {
        Some((i, n)) => output::write_shard(&dir, &plan, (i, n), &runs)?,
        None => output::write_study(&dir, &plan, &runs)?,
    };
    Ok(StudyReport {
        text,
        dir,
        failures,
    })
}
