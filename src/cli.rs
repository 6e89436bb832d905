//! The command line. [`main_with`] runs it over any registry, so a downstream crate can ship the
//! full CLI with its own blocks added:
//!
//! ```no_run
//! let mut reg = servoflow::registry();
//! // my_crate::register(&mut reg);
//! std::process::ExitCode::from(servoflow::cli::main_with(reg));
//! ```

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};
use servoflow_core::pipeline::{load_with_distributions, read_source, variant_names};
use servoflow_core::{load_model, load_model_from_source, Diagnostics, LoadOptions, Registry};

use crate::ablate::{self, AblateArgs};
use crate::describe;

/// `print!` that does not panic when stdout is closed (`servoflow blocks | head`): the output is
/// simply dropped, as the reader asked for no more.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($arg)*);
    }};
}

/// `println!` that does not panic when stdout is closed (see `out!`).
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}
use crate::run::{default_out_dir, run_model, summary_text};

/// servoflow: image-based visual servoing of moving targets, as TOML block diagrams.
#[derive(Parser, Debug)]
#[command(name = "servoflow", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one pipeline; print the summary; write signals.csv, summary.json, pipeline.toml.
    Run(RunCmd),
    /// Run every variant (× seeds × sweep points) in parallel; print and write the comparison table.
    ///
    /// Writes DIR/ablation.csv (DIR/sweep.csv with --sweep), DIR/ablation.md, DIR/runs.json, the
    /// figures error_norms.png, boxplot.png (--seeds) and sweep.png (--sweep), and one folder per
    /// run in DIR/runs/. With --shard i/n, runs only every n-th run of the grid (from the i-th) and
    /// writes DIR/shard.json for `servoflow merge`.
    Ablate(AblateCmd),
    /// Run a trade-off study: every variant over its own gain sweep × noise levels × seeds.
    ///
    /// Writes DIR/study.csv, DIR/study.md, DIR/study.json and one Pareto figure per noise level
    /// and metric pair (see docs/tradeoffs.md). With --shard i/n, runs every n-th run of the grid
    /// and writes DIR/study-shard.json for `servoflow merge`.
    Study(StudyCmd),
    /// Combine the folders of `ablate --shard i/n` runs into the files one `ablate` would write.
    Merge(MergeCmd),
    /// Re-draw the figures of a run folder (from signals.csv), an ablation folder (runs.json) or a
    /// study folder (study.json).
    Plot(PlotCmd),
    /// The built-in benchmark suite.
    Bench(BenchCmd),
    /// Check pipeline files and all their variants without running them.
    Validate(ValidateCmd),
    /// Print the wired block diagram (loops and their policies marked).
    Graph(GraphCmd),
    /// List the registered block types: ports, params (type, default, unit, doc), feedthrough.
    Blocks(BlocksCmd),
}

// The arguments of `run` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct RunCmd {
    /// Pipeline file (TOML).
    file: PathBuf,
    /// Variant to apply ([variants.NAME] of the file).
    #[arg(long)]
    variant: Option<String>,
    /// Override a [params] value: NAME=VALUE (VALUE is parsed as TOML, else taken as text). Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Seed of every random part (overrides [run] seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Output folder (default runs/<file>-<variant>/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Sample the params of this file's [distributions] table with the seed (see docs/experiments.md).
    #[arg(long, value_name = "FILE")]
    distributions: Option<PathBuf>,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
}

// The arguments of `ablate` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct AblateCmd {
    /// Pipeline file (TOML).
    file: PathBuf,
    /// Variants to run, in table order (default: every variant, in the file's order).
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    variants: Option<Vec<String>>,
    /// Override a [params] value in every run: NAME=VALUE. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// First seed (default: the file's [run] seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Monte Carlo: run seeds SEED … SEED+N−1 and tabulate mean, std and 95 % intervals.
    #[arg(long, value_name = "N")]
    seeds: Option<u64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "J", value_parser = clap::value_parser!(u64).range(1..=4096))]
    jobs: Option<u64>,
    /// Variant the change columns compare against (default: classical, when it runs).
    #[arg(long, value_name = "V")]
    baseline: Option<String>,
    /// Sweep one param: NAME=v1,v2,... or NAME=start:stop:count.
    #[arg(long, value_name = "NAME=VALUES")]
    sweep: Option<String>,
    /// Run only slice i of n of the grid (1 ≤ i ≤ n); combine with `servoflow merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Output folder (default runs/<file>-ablation/; a shard: its shard-I-of-N/ subfolder).
    #[arg(long)]
    out: Option<PathBuf>,
    /// A file with a [distributions] table: params sampled per seed (see docs/experiments.md).
    #[arg(long, value_name = "FILE")]
    distributions: Option<PathBuf>,
    /// Keep signals.csv of every run (default: only of each cell's first seed).
    #[arg(long)]
    all_signals: bool,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
}

// The arguments of `study` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct StudyCmd {
    /// Study file (TOML).
    file: PathBuf,
    /// Output folder (default runs/<study>-study/; a shard: its shard-I-of-N/ subfolder).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "J", value_parser = clap::value_parser!(u64).range(1..=4096))]
    jobs: Option<u64>,
    /// Run only slice i of n of the grid (1 ≤ i ≤ n); combine with `servoflow merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
}

// The arguments of `merge` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct MergeCmd {
    /// The shard folders (all n of them, any order).
    #[arg(required = true, value_name = "DIR")]
    dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(long, required = true)]
    out: PathBuf,
}

// The arguments of `plot` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct PlotCmd {
    /// A `run --out` or `ablate --out` folder.
    #[arg(value_name = "RUN_DIR")]
    dir: PathBuf,
}

// The arguments of `bench` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct BenchCmd {
    /// Emit one JSON object.
    #[arg(long)]
    json: bool,
}

// The arguments of `validate` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct ValidateCmd {
    /// Pipeline files.
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

// The arguments of `graph` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct GraphCmd {
    /// Pipeline file.
    file: PathBuf,
    /// Variant to apply.
    #[arg(long)]
    variant: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = GraphFormat::Dot)]
    format: GraphFormat,
}

// The arguments of `blocks` (documented on its `Command` variant, which is the help text).
#[derive(Args, Debug)]
struct BlocksCmd {
    /// Only this type.
    #[arg(value_name = "TYPE")]
    block_type: Option<String>,
    /// Emit JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum GraphFormat {
    Dot,
    Mermaid,
}

fn parse_sets(sets: &[String]) -> Result<Vec<(String, String)>, String> {
    sets.iter()
        .map(|s| match s.split_once('=') {
            Some((k, v)) if !k.trim().is_empty() => Ok((k.trim().to_string(), v.to_string())),
            _ => Err(format!("--set {s}: expected NAME=VALUE")),
        })
        .collect()
}

fn print_diags(d: &Diagnostics) {
    for e in &d.0 {
        eprintln!("{e}");
    }
}

/// Runs the CLI with the given registry and returns the process exit code (0 ok, 1 pipeline or
/// run error, 2 usage error).
pub fn main_with(registry: Registry) -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    match execute(cli, &registry) {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => ExitCode::from(code),
    }
}

fn execute(cli: Cli, reg: &Registry) -> Result<(), u8> {
    match cli.command {
        Command::Run(c) => run(c, reg),
        Command::Ablate(c) => ablate_cmd(c, reg),
        Command::Study(c) => study(c, reg),
        Command::Merge(c) => merge(c),
        Command::Plot(c) => plot(c),
        Command::Bench(c) => crate::bench::main(c.json).map_err(|e| {
            eprintln!("error: {e}");
            1u8
        }),
        Command::Validate(c) => validate(c, reg),
        Command::Graph(c) => graph(c, reg),
        Command::Blocks(c) => blocks(c, reg),
    }
}

/// `--set` pairs, or the usage error (exit code 2).
fn usage_sets(sets: &[String]) -> Result<Vec<(String, String)>, u8> {
    parse_sets(sets).map_err(|e| {
        eprintln!("error: {e}");
        2u8
    })
}

/// Whether to draw a progress bar: asked for and stderr is a terminal.
fn progress(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// Prints the diagnostics; the exit code of a pipeline error.
fn diags_code(d: Diagnostics) -> u8 {
    print_diags(&d);
    1
}

/// Prints a failure of `ablate`, `study` or `merge`; the exit code of a run error.
fn failure_code(ablate::Failure(m): ablate::Failure) -> u8 {
    eprintln!("{m}");
    1
}

/// `servoflow run`.
fn run(c: RunCmd, reg: &Registry) -> Result<(), u8> {
    let opts = LoadOptions {
        variant: c.variant.clone(),
        sets: usage_sets(&c.sets)?,
        seed: c.seed,
    };
    let file = &c.file;
    let model = match &c.distributions {
        None => load_model(file, &opts, reg),
        Some(d) => read_source(file).and_then(|src| {
            let dsrc = read_source(d)?;
            let def = load_with_distributions(&src, &opts, Some(&dsrc))?;
            servoflow_core::model::build(def, reg)
        }),
    }
    .map_err(diags_code)?;
    crate::run::check_recording(&model).map_err(diags_code)?;
    let dir = c
        .out
        .unwrap_or_else(|| default_out_dir(file, c.variant.as_deref()));
    let bar = crate::run::progress_bar(progress(c.quiet), model.def.run.ticks, "ticks");
    let staged = servoflow_core::output::Staged::new(&dir).map_err(|e| {
        eprintln!("cannot create the output folder {}: {e}", dir.display());
        1u8
    })?;
    let outcome =
        run_model(model, Some(staged.path()), &mut |k, _| bar.set_position(k)).map_err(|e| {
            eprintln!("{}: {e}", file.display());
            1u8
        })?;
    bar.finish_and_clear();
    staged.commit().map_err(|e| {
        eprintln!("cannot write the output folder {}: {e}", dir.display());
        1u8
    })?;
    out!("{}", summary_text(&outcome.summary));
    outln!("outputs: {}", dir.display());
    if let Some(e) = &outcome.plot_error {
        eprintln!("{}: the figures could not be drawn: {e}", file.display());
    }
    if let Some(e) = outcome.error {
        eprintln!("{}: run stopped at {e}", file.display());
        return Err(1);
    }
    if outcome.plot_error.is_some() {
        return Err(1);
    }
    Ok(())
}

/// `servoflow ablate`.
fn ablate_cmd(c: AblateCmd, reg: &Registry) -> Result<(), u8> {
    let args = AblateArgs {
        sets: usage_sets(&c.sets)?,
        file: c.file,
        variants: c
            .variants
            .map(|v| v.into_iter().map(|s| s.trim().to_string()).collect()),
        seed: c.seed,
        seeds: c.seeds,
        jobs: c.jobs.map(|j| j as usize),
        baseline: c.baseline,
        sweep: c.sweep,
        shard: c.shard,
        out: c.out,
        distributions: c.distributions,
        all_signals: c.all_signals,
        progress: progress(c.quiet),
    };
    let report = ablate::ablate(&args, reg).map_err(failure_code)?;
    out!("{}", report.text);
    outln!("outputs: {}", report.dir.display());
    report_failures(&report.failures)
}

/// `servoflow study`.
fn study(c: StudyCmd, reg: &Registry) -> Result<(), u8> {
    let args = crate::study::StudyArgs {
        file: c.file,
        out: c.out,
        jobs: c.jobs.map(|j| j as usize),
        shard: c.shard,
        progress: progress(c.quiet),
    };
    let report = crate::study::study(&args, reg).map_err(failure_code)?;
    out!("{}", report.text);
    outln!("outputs: {}", report.dir.display());
    report_failures(&report.failures)
}

/// `servoflow merge`: study shards or ablation shards.
fn merge(c: MergeCmd) -> Result<(), u8> {
    let (dirs, out) = (&c.dirs, &c.out);
    let (text, failures) = if dirs.iter().any(|d| crate::study::is_study_shard(d)) {
        crate::study::merge(dirs, out).map_err(failure_code)?
    } else {
        let report = ablate::merge(dirs, out).map_err(failure_code)?;
        (report.text, report.failures)
    };
    out!("{text}");
    outln!("outputs: {}", out.display());
    report_failures(&failures)
}

/// `servoflow plot`: a run, study or ablation folder.
fn plot(c: PlotCmd) -> Result<(), u8> {
    let dir = &c.dir;
    let r = if dir.join("signals.csv").is_file() {
        crate::run::plot_run_dir(dir)
    } else if crate::study::is_study_dir(dir) {
        crate::study::plot_dir(dir)
    } else if dir.join("runs.json").is_file() {
        ablate::plot_ablation_dir(dir)
    } else {
        Err(format!(
            "{}: neither a run folder (signals.csv) nor an ablation folder (runs.json)",
            dir.display()
        ))
    };
    match r {
        Ok(files) => {
            for f in files {
                outln!("{}", f.display());
            }
            Ok(())
        }
        Err(e) => {
            eprintln!("error: {e}");
            Err(1)
        }
    }
}

/// `servoflow validate`.
fn validate(c: ValidateCmd, reg: &Registry) -> Result<(), u8> {
    let mut failed = false;
    for f in &c.files {
        match validate_file(f, reg) {
            Ok(n) => outln!(
                "{}: ok (base pipeline and {n} variant{})",
                f.display(),
                if n == 1 { "" } else { "s" }
            ),
            Err(d) => {
                print_diags(&d);
                failed = true;
            }
        }
    }
    if failed {
        Err(1)
    } else {
        Ok(())
    }
}

/// `servoflow graph`.
fn graph(c: GraphCmd, reg: &Registry) -> Result<(), u8> {
    let opts = LoadOptions {
        variant: c.variant,
        ..Default::default()
    };
    let model = load_model(&c.file, &opts, reg).map_err(diags_code)?;
    out!(
        "{}",
        describe::graph_text(&model, matches!(c.format, GraphFormat::Mermaid))
    );
    Ok(())
}

/// `servoflow blocks`.
fn blocks(c: BlocksCmd, reg: &Registry) -> Result<(), u8> {
    let names: Vec<&str> = match &c.block_type {
        Some(t) => {
            if reg.get(t).is_none() {
                eprintln!(
                    "error: unknown block type `{t}`{}",
                    servoflow_core::diag::hint(t, reg.names())
                );
                return Err(1);
            }
            vec![t.as_str()]
        }
        None => reg.names().collect(),
    };
    if c.json {
        let all: Vec<serde_json::Value> = names
            .iter()
            .filter_map(|n| describe::block_type_json(reg, n))
            .collect();
        let v = if c.block_type.is_some() {
            all.into_iter().next().unwrap_or_default()
        } else {
            serde_json::Value::Array(all)
        };
        outln!("{}", serde_json::to_string_pretty(&v).unwrap_or_default());
    } else {
        for n in names {
            if let Some(t) = describe::block_type_text(reg, n) {
                outln!("{t}");
            }
        }
    }
    Ok(())
}

/// Checks a file's base pipeline and every variant; returns the number of variants.
pub fn validate_file(file: &Path, reg: &Registry) -> Result<usize, Diagnostics> {
    let src = read_source(file)?;
    let mut errors = Vec::new();
    match load_model_from_source(&src, &LoadOptions::default(), reg) {
        Err(d) => errors.extend(d.0),
        Ok(m) => errors.extend(
            crate::run::check_recording(&m)
                .err()
                .into_iter()
                .flat_map(|d| d.0),
        ),
    }
    let variants = variant_names(&src);
    for v in &variants {
        let opts = LoadOptions {
            variant: Some(v.clone()),
            ..Default::default()
        };
        let r =
            load_model_from_source(&src, &opts, reg).and_then(|m| crate::run::check_recording(&m));
        if let Err(d) = r {
            for mut e in d.0 {
                if !errors.contains(&e) {
                    e.message = format!("[variant {v}] {}", e.message);
                    errors.push(e);
                }
            }
        }
    }
    if errors.is_empty() {
        Ok(variants.len())
    } else {
        Err(Diagnostics(errors))
    }
}

fn report_failures(failures: &[String]) -> Result<(), u8> {
    if failures.is_empty() {
        return Ok(());
    }
    eprintln!(
        "{} run{} failed:",
        failures.len(),
        if failures.len() == 1 { "" } else { "s" }
    );
    for f in failures {
        eprintln!("  {f}");
    }
    Err(1)
}

/// The examples of `docs/architecture.md`, compiled and run as doctests so that the page stays
/// true to the code.
#[cfg(doctest)]
#[doc = include_str!("../docs/architecture.md")]
pub struct ArchitectureDoc;
