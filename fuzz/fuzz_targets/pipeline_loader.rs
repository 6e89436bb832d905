//! Fuzzes the pipeline loader: any UTF-8 text, with and without each variant it declares and with
//! a `--set` override, must load or fail with diagnostics, never panic. Inputs that load are also
//! built into a simulation and stepped a few ticks (bounded), and their resolved pipeline.toml
//! must load again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use servoflow_core::diag::Source;
use servoflow_core::output::resolved_pipeline_toml;
use servoflow_core::pipeline::variant_names;
use servoflow_core::{load_model_from_source, LoadOptions, Registry, Simulation};

/// Upper bound on the ticks run per input (and on the recording buffer they need).
const MAX_TICKS: u64 = 64;

fn check(src: &Source, opts: &LoadOptions, reg: &Registry) {
    let Ok(model) = load_model_from_source(src, opts, reg) else {
        return;
    };
    // The resolved pipeline is what `run` writes as pipeline.toml: it must load again.
    let resolved = Source::new("resolved.toml", resolved_pipeline_toml(&model));
    if let Err(d) = load_model_from_source(&resolved, &LoadOptions::default(), reg) {
        panic!(
            "the resolved pipeline does not load again:\n{d}\n--- resolved\n{}",
            resolved.text
        );
    }
    // Bounded: a fuzzed pipeline may ask for any number of ticks and large vectors.
    let ticks = model.def.run.ticks;
    let width: usize = model
        .instances
        .iter()
        .flat_map(|i| i.output_shapes.iter())
        .map(|s| match s {
            servoflow_core::Shape::Vector(Some(n)) => *n,
            _ => 1,
        })
        .sum();
    if ticks > 100_000 || width > 10_000 {
        return;
    }
    if let Ok(mut sim) = Simulation::new(model) {
        for _ in 0..ticks.min(MAX_TICKS) {
            if sim.step().is_err() {
                break;
            }
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let reg = servoflow::registry();
    let src = Source::new("fuzz.toml", text);
    check(&src, &LoadOptions::default(), &reg);
    for v in variant_names(&src) {
        let opts = LoadOptions {
            variant: Some(v),
            ..Default::default()
        };
        check(&src, &opts, &reg);
    }
    // `--set` overrides and an unknown variant, as the command line would pass them.
    for (name, value) in [("k", "2"), ("dt", "[1, nan]"), ("duration", "text")] {
        let opts = LoadOptions {
            sets: vec![(name.into(), value.into())],
            seed: Some(1),
            ..Default::default()
        };
        check(&src, &opts, &reg);
    }
    let opts = LoadOptions {
        variant: Some("no_such_variant".into()),
        ..Default::default()
    };
    check(&src, &opts, &reg);
});
