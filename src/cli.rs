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

use clap::{Parser, Subcommand, ValueEnum};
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
    Run {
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
    },
    /// Run every variant (× seeds × sweep points) in parallel; print and write the comparison table.
    ///
    /// Writes DIR/ablation.csv (DIR/sweep.csv with --sweep), DIR/ablation.md, DIR/runs.json, the
    /// figures error_norms.png, boxplot.png (--seeds) and sweep.png (--sweep), and one folder per
    /// run in DIR/runs/. With --shard i/n, runs only every n-th run of the grid (from the i-th) and
    /// writes DIR/shard.json for `servoflow merge`.
    Ablate {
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
    },
    /// Combine the folders of `ablate --shard i/n` runs into the files one `ablate` would write.
    Merge {
        /// The shard folders (all n of them, any order).
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, required = true)]
        out: PathBuf,
    },
    /// Re-draw the figures of a run folder (from signals.csv) or of an ablation folder (runs.json).
    Plot {
        /// A `run --out` or `ablate --out` folder.
        #[arg(value_name = "RUN_DIR")]
        dir: PathBuf,
    },
    /// The built-in benchmark suite.
    Bench {
        /// Emit one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Check pipeline files and all their variants without running them.
    Validate {
        /// Pipeline files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Print the wired block diagram (loops and their policies marked).
    Graph {
        /// Pipeline file.
        file: PathBuf,
        /// Variant to apply.
        #[arg(long)]
        variant: Option<String>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = GraphFormat::Dot)]
        format: GraphFormat,
    },
    /// List the registered block types: ports, params (type, default, unit, doc), feedthrough.
    Blocks {
        /// Only this type.
        #[arg(value_name = "TYPE")]
        block_type: Option<String>,
        /// Emit JSON.
        #[arg(long)]
        json: bool,
    },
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
        Command::Run {
            file,
            variant,
            sets,
            seed,
            out,
            distributions,
            quiet,
        } => {
            let sets = parse_sets(&sets).map_err(|e| {
                eprintln!("error: {e}");
                2u8
            })?;
            let opts = LoadOptions {
                variant: variant.clone(),
                sets,
                seed,
            };
            let model = match &distributions {
                None => load_model(&file, &opts, reg),
                Some(d) => read_source(&file).and_then(|src| {
                    let dsrc = read_source(d)?;
                    let def = load_with_distributions(&src, &opts, Some(&dsrc))?;
                    servoflow_core::model::build(def, reg)
                }),
            }
            .map_err(|d| {
                print_diags(&d);
                1u8
            })?;
            crate::run::check_recording(&model).map_err(|d| {
                print_diags(&d);
                1u8
            })?;
            let dir = out.unwrap_or_else(|| default_out_dir(&file, variant.as_deref()));
            let show = !quiet && std::io::stderr().is_terminal();
            let bar = crate::run::progress_bar(show, model.def.run.ticks, "ticks");
            let staged = servoflow_core::output::Staged::new(&dir).map_err(|e| {
                eprintln!("cannot create the output folder {}: {e}", dir.display());
                1u8
            })?;
            let outcome = run_model(model, Some(staged.path()), &mut |k, _| bar.set_position(k))
                .map_err(|e| {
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
        Command::Ablate {
            file,
            variants,
            sets,
            seed,
            seeds,
            jobs,
            baseline,
            sweep,
            shard,
            out,
            distributions,
            all_signals,
            quiet,
        } => {
            let sets = parse_sets(&sets).map_err(|e| {
                eprintln!("error: {e}");
                2u8
            })?;
            let args = AblateArgs {
                file,
                variants: variants.map(|v| v.into_iter().map(|s| s.trim().to_string()).collect()),
                sets,
                seed,
                seeds,
                jobs: jobs.map(|j| j as usize),
                baseline,
                sweep,
                shard,
                out,
                distributions,
                all_signals,
                progress: !quiet && std::io::stderr().is_terminal(),
            };
            let report = ablate::ablate(&args, reg).map_err(|ablate::Failure(m)| {
                eprintln!("{m}");
                1u8
            })?;
            out!("{}", report.text);
            outln!("outputs: {}", report.dir.display());
            report_failures(&report.failures)
        }
        Command::Merge { dirs, out } => {
            let report = ablate::merge(&dirs, &out).map_err(|ablate::Failure(m)| {
                eprintln!("{m}");
                1u8
            })?;
            out!("{}", report.text);
            outln!("outputs: {}", out.display());
            report_failures(&report.failures)
        }
        Command::Plot { dir } => {
            let r = if dir.join("signals.csv").is_file() {
                crate::run::plot_run_dir(&dir)
            } else if dir.join("runs.json").is_file() {
                ablate::plot_ablation_dir(&dir)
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
        Command::Bench { json } => crate::bench::main(json).map_err(|e| {
            eprintln!("error: {e}");
            1u8
        }),
        Command::Validate { files } => {
            let mut failed = false;
            for f in &files {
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
        Command::Graph {
            file,
            variant,
            format,
        } => {
            let opts = LoadOptions {
                variant,
                ..Default::default()
            };
            let model = load_model(&file, &opts, reg).map_err(|d| {
                print_diags(&d);
                1u8
            })?;
            out!(
                "{}",
                describe::graph_text(&model, matches!(format, GraphFormat::Mermaid))
            );
            Ok(())
        }
        Command::Blocks { block_type, json } => {
            let names: Vec<&str> = match &block_type {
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
            if json {
                let all: Vec<serde_json::Value> = names
                    .iter()
                    .filter_map(|n| describe::block_type_json(reg, n))
                    .collect();
                let v = if block_type.is_some() {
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
    }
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
