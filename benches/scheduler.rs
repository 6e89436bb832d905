//! Scheduling overhead of the block-diagram engine: a 10-block chain of standard blocks on
//! 3-vectors, stepped tick by tick with `Simulation::step`, against the same arithmetic written by
//! hand in one loop.
//!
//! Run: `cargo bench --bench scheduler` (add `-- --warm-up-time 1 --measurement-time 3` for a
//! quick run). After criterion's report it prints the overhead per block per tick,
//! (t_engine − t_hand) / 10, and the ratio t_engine / t_hand, from a separate best-of-5 timing.
//!
//! The pipelines record only `t` (`[record] signals = []`) so the figure is the scheduler's own
//! cost, not CSV recording. The recording buffer is preallocated for the run's N ticks, so the
//! benchmark steps a simulation only within its run and builds a fresh one (outside the timed
//! region) when a run is used up.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput};
use servoflow_core::diag::Source;
use servoflow_core::{load_model_from_source, LoadOptions, Simulation};

/// Blocks in each pipeline.
const BLOCKS: usize = 10;
/// Ticks per simulation (a fresh one is built when they are used up).
const TICKS: u64 = 1_000_000;
/// The gains of the chain.
const GAINS: [f64; 9] = [1.01, 0.99, 1.02, 0.98, 1.03, 0.97, 1.01, 0.99, 1.0];

/// constant [1, 2, 3] → g1 → g2 → … → g9.
fn gain_chain() -> String {
    let mut s = format!(
        "[run]\ndt = 1.0\nduration = {TICKS}.0\n\n[record]\nsignals = []\n\n\
         [blocks.c]\ntype = \"constant\"\nvalue = [1.0, 2.0, 3.0]\n"
    );
    let mut prev = "c".to_string();
    for (i, k) in GAINS.iter().enumerate() {
        let name = format!("g{}", i + 1);
        s += &format!("\n[blocks.{name}]\ntype = \"gain\"\nk = {k:?}\n");
        s += &format!("\n[[wire]]\nfrom = \"{prev}.out\"\nto = \"{name}.in\"\n");
        prev = name;
    }
    s
}

/// constant [1, 2, 3] → g1 → s1 (+ c) → g2 → s2 (+ c) → … → s4 → g5: 1 constant, 5 gains, 4 sums.
fn mixed_chain() -> String {
    let mut s = format!(
        "[run]\ndt = 1.0\nduration = {TICKS}.0\n\n[record]\nsignals = []\n\n\
         [blocks.c]\ntype = \"constant\"\nvalue = [1.0, 2.0, 3.0]\n"
    );
    let mut prev = "c".to_string();
    for i in 1..=5 {
        s += &format!("\n[blocks.g{i}]\ntype = \"gain\"\nk = {:?}\n", GAINS[i - 1]);
        s += &format!("\n[[wire]]\nfrom = \"{prev}.out\"\nto = \"g{i}.in\"\n");
        prev = format!("g{i}");
        if i < 5 {
            s += &format!("\n[blocks.s{i}]\ntype = \"sum\"\nsigns = [1.0, -0.5]\n");
            s += &format!("\n[[wire]]\nfrom = \"{prev}.out\"\nto = \"s{i}.a\"\n");
            s += &format!("\n[[wire]]\nfrom = \"c.out\"\nto = \"s{i}.b\"\n");
            prev = format!("s{i}");
        }
    }
    s
}

fn build(text: &str) -> Simulation {
    let model = load_model_from_source(
        &Source::new("bench.toml", text),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("the bench pipeline loads:\n{d}"));
    assert_eq!(model.instances.len(), BLOCKS);
    Simulation::new(model).expect("the simulation allocates")
}

/// Times `iters` calls of `sim.step()`, rebuilding the simulation (untimed) when its run is over.
fn time_steps(sim: &mut Simulation, text: &str, iters: u64) -> Duration {
    let mut total = Duration::ZERO;
    let mut left = iters;
    while left > 0 {
        if sim.k() >= sim.ticks() {
            *sim = build(text);
        }
        let n = left.min(sim.ticks() - sim.k());
        let start = Instant::now();
        for _ in 0..n {
            if black_box(sim.step()).is_err() {
                panic!("a bench tick failed");
            }
        }
        total += start.elapsed();
        left -= n;
    }
    total
}

/// The gain chain's arithmetic written by hand: one tick = 9 element-wise scalings of a 3-vector.
fn hand_gain_chain(iters: u64) -> Duration {
    let start = Instant::now();
    for _ in 0..iters {
        let mut v = black_box([1.0f64, 2.0, 3.0]);
        for k in black_box(&GAINS) {
            for x in v.iter_mut() {
                *x *= k;
            }
        }
        black_box(v);
    }
    start.elapsed()
}

/// The mixed chain's arithmetic written by hand.
fn hand_mixed_chain(iters: u64) -> Duration {
    let start = Instant::now();
    for _ in 0..iters {
        let c = black_box([1.0f64, 2.0, 3.0]);
        let gains = black_box(&GAINS);
        let mut v = c;
        for (i, k) in gains.iter().take(5).enumerate() {
            for x in v.iter_mut() {
                *x *= k;
            }
            if i < 4 {
                for (x, ci) in v.iter_mut().zip(&c) {
                    *x -= 0.5 * ci;
                }
            }
        }
        black_box(v);
    }
    start.elapsed()
}

fn benches(c: &mut Criterion) {
    for (name, text, hand) in [
        (
            "gain_chain",
            gain_chain(),
            hand_gain_chain as fn(u64) -> Duration,
        ),
        ("mixed_chain", mixed_chain(), hand_mixed_chain),
    ] {
        let mut g = c.benchmark_group(format!("scheduler/{name}"));
        g.throughput(Throughput::Elements(1));
        let mut sim = build(&text);
        g.bench_function("engine_step", |b| {
            b.iter_custom(|iters| time_steps(&mut sim, &text, iters))
        });
        g.bench_function("hand_written", |b| b.iter_custom(hand));
        g.finish();
    }
}

/// Best of `rounds` timings of `iters` iterations, in ns per iteration.
fn best_ns(rounds: usize, iters: u64, mut f: impl FnMut(u64) -> Duration) -> f64 {
    (0..rounds)
        .map(|_| f(iters).as_secs_f64() * 1e9 / iters as f64)
        .fold(f64::INFINITY, f64::min)
}

fn overhead_summary() {
    println!(
        "\nscheduling overhead ({BLOCKS}-block chains on 3-vectors, best of 5 × 500 000 ticks):"
    );
    for (name, text, hand) in [
        (
            "gain_chain",
            gain_chain(),
            hand_gain_chain as fn(u64) -> Duration,
        ),
        ("mixed_chain", mixed_chain(), hand_mixed_chain),
    ] {
        let mut sim = build(&text);
        let engine = best_ns(5, 500_000, |n| time_steps(&mut sim, &text, n));
        let manual = best_ns(5, 500_000, hand);
        println!(
            "  {name:<12} engine {engine:7.1} ns/tick, hand-written {manual:6.1} ns/tick, \
             overhead {:5.2} ns per block per tick (target ≤ 10), ratio {:5.1}×",
            (engine - manual) / BLOCKS as f64,
            engine / manual
        );
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    // Only under `cargo bench` (criterion runs benches once as tests under `cargo test --benches`).
    if std::env::args().any(|a| a == "--bench") {
        overhead_summary();
    }
    c.final_summary();
}
