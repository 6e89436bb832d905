//! Criterion benches of the R1 pipelines (issue "paper blocks" and "performance"): µs per tick of
//! the `classical` and `proposed` variants with the plant, the plant alone in both physics modes,
//! and the hand-fused loop. `servoflow bench` prints the same figures in one run.
//!
//! Run: `cargo bench --bench pipelines -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{BatchSize, Criterion};
use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};
use servoflow::fused::{self, FusedConfig, FusedTrace};

fn sim(text: &str, variant: Option<&str>) -> Simulation {
    let opts = LoadOptions {
        variant: variant.map(str::to_string),
        ..Default::default()
    };
    let model = load_model_from_source(
        &Source::new("bench.toml", text),
        &opts,
        &servoflow::registry(),
    )
    .expect("pipeline builds");
    Simulation::new(model).expect("allocates")
}

fn r1() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/pipelines/r1.toml"))
        .expect("r1.toml")
}

fn bench(c: &mut Criterion) {
    let r1 = r1();
    let stepped =
        format!("{r1}\n[variants.stepped]\n[variants.stepped.blocks.plant]\nphysics = \"step\"\n");
    let mut g = c.benchmark_group("r1_run_3000_ticks");
    g.sample_size(20);
    for (name, text, variant) in [
        ("classical", &r1, "classical"),
        ("proposed", &r1, "proposed"),
        ("proposed_rapier_step", &stepped, "stepped"),
    ] {
        g.bench_function(name, |b| {
            b.iter_batched(
                || sim(text, Some(variant)),
                |mut s| black_box(s.run(&mut |_, _| {}).is_ok()),
                BatchSize::LargeInput,
            )
        });
    }
    let cfg = FusedConfig::r1();
    let mut tr = FusedTrace::default();
    g.bench_function("fused_proposed", |b| {
        b.iter(|| fused::run(black_box(&cfg), &mut tr))
    });
    g.finish();
}

criterion::criterion_group!(benches, bench);
criterion::criterion_main!(benches);
