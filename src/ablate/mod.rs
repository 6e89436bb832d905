//! `servoflow ablate` and `servoflow merge`: every variant of a pipeline (× Monte Carlo seeds ×
//! sweep points) run in parallel, tabulated and plotted; `--shard i/n` runs a deterministic slice
//! of that grid and `merge` combines slices into exactly the files one `ablate` writes.
//!
//! The grid is ordered variant (the file's order or `--variants`), then sweep point, then seed;
//! run `j` (0-based) belongs to shard `j mod n + 1`. Every table is computed from the per-run
//! metrics in grid order, and numbers are printed with a fixed number of decimals, so
//! `ablation.csv`, `sweep.csv` and `ablation.md` are byte-identical whatever `--jobs` or sharding.
//! See `docs/experiments.md`.
//!
//! The stages live in their own modules: `grid` (the plan and its checks), `exec` (running the
//! grid, [`RunResult`]), `stats`, `table` (CSV and Markdown), `figures` and `merge`.

use std::path::PathBuf;

use serde_json::json;
use servoflow_core::output::{write_atomic, Staged};
use servoflow_core::pipeline::read_source;
use servoflow_core::{Diagnostics, Registry};

mod exec;
mod figures;
mod grid;
mod merge;
mod stats;
mod table;

pub use exec::RunResult;
pub(crate) use exec::{load_and_run, par_grid};
pub use figures::plot_ablation_dir;
pub use grid::{default_out_dir, parse_sweep, Plan, Sweep};
pub(crate) use grid::{parse_shard, shard_indices};
pub use merge::{merge, MergeReport};
pub(crate) use stats::{num, stats};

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

/// Moves a staged output folder into place.
fn commit(staged: Staged, dir: &std::path::Path) -> Result<(), Failure> {
    staged.commit().map_err(|e| {
        Failure(format!(
            "cannot write the output folder {}: {e}",
            dir.display()
        ))
    })
}

/// Every diagnostic, one a line.
fn diags(d: Diagnostics) -> Failure {
    Failure(
        d.0.iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("\n"),
    )
}

/// What one `ablate` produced (for the CLI to print).
pub struct AblateReport {
    /// The comparison table (plain text) or the shard note.
    pub text: String,
    /// The output folder.
    pub dir: PathBuf,
    /// Runs that failed (their messages).
    pub failures: Vec<String>,
    /// The text of `ablation.csv` (or `sweep.csv`) as written; `None` for a shard.
    pub csv: Option<String>,
}

/// Runs `servoflow ablate`.
pub fn ablate(args: &AblateArgs, reg: &Registry) -> Result<AblateReport, Failure> {
    let shard = args.shard.as_deref().map(grid::parse_shard).transpose()?;
    let src = read_source(&args.file).map_err(diags)?;
    let dsrc = match &args.distributions {
        Some(p) => Some(read_source(p).map_err(diags)?),
        None => None,
    };
    let plan = grid::plan_of(args, &src, dsrc.as_ref(), reg)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&args.file, shard));
    let indices = grid::shard_indices(plan.len(), shard);
    let staged = Staged::new(&dir)
        .map_err(|e| format!("cannot create the output folder {}: {e}", dir.display()))?;
    let stage = staged.path().to_path_buf();
    std::fs::create_dir_all(stage.join("runs"))
        .map_err(|e| format!("cannot create the output folder {}: {e}", dir.display()))?;

    let results = exec::run_grid(&plan, &indices, &src, dsrc.as_ref(), reg, &stage, args)?;
    let failures = exec::failures(&plan, &results);
    if let Some((i, n)) = shard {
        let doc = json!({
            "servoflow_shard": 1,
            "fingerprint": plan.fingerprint(),
            "shard": [i, n],
            "plan": plan,
            "runs": exec::runs_json(&results),
            "checksums": merge::run_checksums(&stage, &results)?,
        });
        let mut doc = doc;
        doc["checksum"] = json!(merge::shard_checksum(&doc));
        write_atomic(
            &stage.join("shard.json"),
            (serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n").as_bytes(),
        )
        .map_err(|e| format!("cannot write {}: {e}", dir.join("shard.json").display()))?;
        commit(staged, &dir)?;
        return Ok(AblateReport {
            text: format!(
                "shard {i}/{n}: {} of the {} runs; merge the {n} shard folders with `servoflow merge DIR... --out DIR`\n",
                results.len(),
                plan.len()
            ),
            dir,
            failures,
            csv: None,
        });
    }
    let (text, csv) = table::write_outputs(&plan, &results, &stage)?;
    commit(staged, &dir)?;
    Ok(AblateReport {
        text,
        dir,
        failures,
        csv: Some(csv),
    })
}
