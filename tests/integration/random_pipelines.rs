//! Property test of random pipelines (issue 10): a seeded generator writes pipeline files from the
//! registry (every block type shipped, its declared params with in-range, boundary, out-of-range
//! and extreme values, wirings with and without loops and `[[loop]]` policies, delays, variants,
//! `[params]` references, records and metrics, hostile names) and asserts, for the base pipeline
//! and every variant:
//!
//! * loading and building never panics (an error is a list of `FILE:LINE:COL` diagnostics);
//! * a pipeline that validates has a resolved `pipeline.toml` that validates again;
//! * it runs (short runs: a few hundred ticks at most) without panicking, a run error is a clean
//!   message, and its `signals.csv` has one header and rows of the header's width.
//!
//! `SERVOFLOW_PROPTEST_CASES=N` runs N cases (default [`DEFAULT_CASES`]), from the seed
//! `SERVOFLOW_PROPTEST_SEED` (default 1). A failure names the case's seed and prints its TOML.

use std::panic::{catch_unwind, AssertUnwindSafe};

use servoflow::core::diag::Source;
use servoflow::core::output::{resolved_pipeline_toml, signals_csv};
use servoflow::core::pipeline::variant_names;
use servoflow::core::{load_model_from_source, LoadOptions, Model, Registry, Shape};

mod generate;
mod values;
use generate::{catalog, generate};

/// Cases run by `cargo test` (about 16 s in the test profile on a busy 2-core machine).
const DEFAULT_CASES: u64 = 1000;

/// Largest run the test executes (ticks); bigger valid pipelines are validated only.
const RUN_TICKS: u64 = 400;
/// Largest total of image pixels of a model the test executes.
const RUN_PIXELS: usize = 400_000;
/// Largest ticks × fixed-point iterations the test executes.
const RUN_ITERATIONS: u64 = 200_000;

/// What the cases did, for the closing line.
#[derive(Default, Debug)]
struct Tally {
    cases: u64,
    loaded: u64,
    refused: u64,
    ran: u64,
    run_errors: u64,
    too_big_to_run: u64,
}

/// Whether the test executes `model` (short, small runs only).
fn runnable(model: &Model) -> bool {
    let ticks = model.def.run.ticks;
    let pixels: usize = model
        .instances
        .iter()
        .flat_map(|i| i.output_shapes.iter())
        .map(|s| match s {
            Shape::Image { width, height } => width * height,
            _ => 0,
        })
        .sum();
    let iterations: u64 = model
        .def
        .loops
        .iter()
        .map(|l| match l.policy {
            servoflow::core::pipeline::LoopPolicy::FixedPoint { max_iterations, .. } => {
                u64::from(max_iterations)
            }
            _ => 1,
        })
        .sum::<u64>()
        .max(1);
    ticks <= RUN_TICKS && pixels <= RUN_PIXELS && ticks.saturating_mul(iterations) <= RUN_ITERATIONS
}

/// Validates and (when small) runs one variant of `src`; panics are the caller's to catch.
fn check_one(src: &Source, opts: &LoadOptions, reg: &Registry, tally: &mut Tally) {
    let model = match load_model_from_source(src, opts, reg) {
        Err(d) => {
            assert!(!d.0.is_empty(), "a refusal without a diagnostic");
            for e in &d.0 {
                assert!(e.line >= 1 && e.col >= 1 && !e.message.is_empty(), "{e}");
            }
            if std::env::var_os("SERVOFLOW_PROPTEST_SHOW").is_some() {
                let first = src.text.lines().next().unwrap_or_default();
                eprintln!("refused: {first}: {}", d.0[0].message);
            }
            tally.refused += 1;
            return;
        }
        Ok(m) => m,
    };
    tally.loaded += 1;
    if servoflow::run::check_recording(&model).is_err() {
        tally.refused += 1;
        return;
    }
    let resolved = Source::new("resolved.toml", resolved_pipeline_toml(&model));
    if let Err(d) = load_model_from_source(&resolved, &LoadOptions::default(), reg) {
        panic!(
            "the resolved pipeline does not load again:\n{d}\n--- resolved\n{}",
            resolved.text
        );
    }
    if !runnable(&model) {
        tally.too_big_to_run += 1;
        return;
    }
    match servoflow::run::execute(model, &mut |_, _| {}) {
        Err(e) => {
            assert!(!e.trim().is_empty(), "an empty setup error");
            tally.run_errors += 1;
        }
        Ok(outcome) => {
            tally.ran += 1;
            if let Some(e) = &outcome.error {
                assert!(!e.trim().is_empty(), "an empty run error");
                tally.run_errors += 1;
            }
            let csv = signals_csv(&outcome.sim);
            let mut lines = csv.lines();
            let width = lines.next().map_or(0, |h| h.split(',').count());
            for l in lines {
                assert_eq!(
                    l.split(',').count(),
                    width,
                    "a signals.csv row of another width"
                );
            }
            serde_json::to_string(&outcome.summary).expect("summary serialises");
        }
    }
}

/// The base pipeline and every variant of one generated file.
fn check_file(text: &str, reg: &Registry, tally: &mut Tally) {
    let src = Source::new("random.toml", text);
    check_one(&src, &LoadOptions::default(), reg, tally);
    for v in variant_names(&src) {
        let opts = LoadOptions {
            variant: Some(v),
            ..Default::default()
        };
        check_one(&src, &opts, reg, tally);
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[test]
fn random_pipelines_validate_and_run_without_panicking() {
    let reg = servoflow::registry();
    let types = catalog(&reg);
    let cases = env_u64("SERVOFLOW_PROPTEST_CASES", DEFAULT_CASES);
    let first = env_u64("SERVOFLOW_PROPTEST_SEED", 1);
    let mut tally = Tally::default();
    let mut failures = vec![];
    let start = std::time::Instant::now();
    for seed in first..first + cases {
        let text = generate(seed, &types);
        tally.cases += 1;
        let r = catch_unwind(AssertUnwindSafe(|| check_file(&text, &reg, &mut tally)));
        if let Err(p) = r {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            failures.push(format!(
                "seed {seed} (SERVOFLOW_PROPTEST_SEED={seed} SERVOFLOW_PROPTEST_CASES=1): {msg}\n--- random.toml\n{text}"
            ));
            if failures.len() >= 5 {
                break;
            }
        }
    }
    eprintln!(
        "random pipelines: {tally:?} in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{} failing case(s):\n{}",
        failures.len(),
        failures.join("\n\n")
    );
    // The generator must exercise runs, not only refusals.
    assert!(tally.ran * 20 >= tally.cases, "too few runs: {tally:?}");
}
