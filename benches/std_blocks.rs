//! Per-block cost of every standard block type in the scheduler, against `gain`.
//!
//! For each type T, a pipeline holds the sources T's inputs need and `INSTANCES` instances of T,
//! each fed straight from the sources; the engine's cost per instance and tick is
//! e(T) = (t(sources + instances) − t(sources)) / INSTANCES. The same block driven by hand
//! through the test kit's `Harness` (its `output` and `update` calls alone) costs d(T): its
//! arithmetic. The scheduler's overhead on T is o(T) = e(T) − d(T), and the target is
//! o(T) ≤ 1.5·o(gain): each block costs at most 1.5× the per-block scheduler overhead of `gain`
//! plus its own arithmetic.
//!
//! Run: `cargo bench --bench std_blocks` (criterion's engine timings per type, then the table from
//! a separate best-of-5 timing); `cargo bench --bench std_blocks -- --warm-up-time 0.5
//! --measurement-time 1` for a quick run; `STD_BLOCKS_TABLE=TYPE` limits the table.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use servoflow_core::diag::Source;
use servoflow_core::params::ParamValues;
use servoflow_core::testkit::Harness;
use servoflow_core::{load_model_from_source, LoadOptions, Shape, Simulation};

/// Instances of the block type in each pipeline.
const INSTANCES: usize = 10;
/// Ticks per timing.
const TICKS: u64 = 100_000;

/// Each standard type with representative params.
const TYPES: &[(&str, &str)] = &[
    ("gain", "k = 1.5"),
    ("sum", ""),
    ("unit_delay", ""),
    ("sine", "amplitude = [1.0, 2.0, 3.0]"),
    ("step", "time = 0.5\nafter = [1.0, 2.0, 3.0]"),
    ("ramp", "slope = [1.0, 2.0, 3.0]"),
    ("pulse", "amplitude = [1.0, 2.0, 3.0]\nperiod = 0.1"),
    ("clock", ""),
    ("white_noise", "size = 3"),
    ("integrator", "lower = -1e6\nupper = 1e6"),
    ("derivative", "tau = 0.05"),
    ("transfer_function", "num = [0.2, 0.3]\nden = [1.0, -0.5]"),
    (
        "state_space",
        "a = [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.0, 0.0, 0.7]]\nb = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]\nc = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
    ),
    ("low_pass_filter", ""),
    ("transport_delay", "delay = 0.05"),
    ("pid", "kp = 2.0\nki = 1.0\nkd = 0.1\ntau = 0.05\nlower = -10.0\nupper = 10.0"),
    ("saturation", "lower = 1.0\nupper = 2.0"),
    ("dead_zone", ""),
    ("rate_limiter", ""),
    ("quantizer", "interval = 0.1"),
    ("relay", ""),
    ("switch", ""),
    ("lookup_table", "x = [0.0, 1.0, 2.0, 3.0]\ny = [0.0, 2.0, -1.0, 1.0]"),
    ("product", ""),
    ("divide", ""),
    ("min", ""),
    ("max", ""),
    ("abs", ""),
    ("sign", ""),
    ("norm", ""),
    ("mux", "sizes = [3, 3]"),
    ("demux", "sizes = [1, 2]"),
];

fn values(bt: &servoflow_core::BlockType, params: &str) -> ParamValues {
    let table: toml::Table = params.parse().expect("bench params are TOML");
    ParamValues::from_checked(&bt.params, &table.into_iter().collect::<Vec<_>>())
}

/// The lengths of the inputs of `ty` (inferred ones: 3).
fn input_lens(ty: &str, params: &str) -> Vec<usize> {
    let reg = servoflow::registry();
    let bt = reg.get(ty).expect("registered");
    let b = (bt.build)(&values(bt, params)).expect("builds");
    b.inputs()
        .iter()
        .map(|p| match p.shape {
            Shape::Vector(Some(n)) => n,
            _ => 3,
        })
        .collect()
}

/// Sources for the inputs of `ty`, then `n` instances of it.
fn pipeline(ty: &str, params: &str, n: usize) -> String {
    let lens = input_lens(ty, params);
    let mut s = "[run]\ndt = 0.01\nduration = 20000.0\n\n[record]\nsignals = []\n".to_string();
    for (i, len) in lens.iter().enumerate() {
        let v: Vec<String> = (0..*len)
            .map(|j| format!("{:?}", 1.0 + 0.1 * j as f64))
            .collect();
        s += &format!(
            "\n[blocks.src{i}]\ntype = \"constant\"\nvalue = [{}]\n",
            v.join(", ")
        );
    }
    let reg = servoflow::registry();
    let bt = reg.get(ty).expect("registered");
    let b = (bt.build)(&values(bt, params)).expect("builds");
    let names: Vec<String> = b.inputs().iter().map(|p| p.name.clone()).collect();
    for k in 0..n {
        s += &format!("\n[blocks.b{k}]\ntype = \"{ty}\"\n{params}\n");
        for (i, name) in names.iter().enumerate() {
            s += &format!("\n[[wire]]\nfrom = \"src{i}.out\"\nto = \"b{k}.{name}\"\n");
        }
    }
    s
}

fn simulation(text: &str) -> Simulation {
    let model = load_model_from_source(
        &Source::new("bench.toml", text),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("the bench pipeline loads:\n{d}"));
    Simulation::new(model).expect("allocates")
}

/// Ticks in one simulation of a bench pipeline (duration 20 000 s at dt = 0.01 s).
const RUN_TICKS: u64 = 2_000_000;

/// Time of `ticks` engine steps of `text` (a fresh simulation, built untimed, when one is used up).
fn engine(text: &str, ticks: u64) -> Duration {
    let mut total = Duration::ZERO;
    let mut left = ticks;
    while left > 0 {
        let mut sim = simulation(text);
        let n = left.min(RUN_TICKS);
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

/// Time of `ticks` hand-driven ticks of one instance (inputs as the sources give them).
fn direct(ty: &str, params: &str, ticks: u64) -> Duration {
    let reg = servoflow::registry();
    let bt = reg.get(ty).expect("registered");
    let b = (bt.build)(&values(bt, params)).expect("builds");
    let mut h = Harness::new(b, 0.01, 1).expect("allocates");
    for s in h.inputs.iter_mut() {
        for (j, x) in s.as_vector_mut().iter_mut().enumerate() {
            *x = 1.0 + 0.1 * j as f64;
        }
    }
    let has_update = h.block.has_update();
    let start = Instant::now();
    for _ in 0..ticks {
        if has_update {
            h.step();
        } else {
            h.output();
        }
        black_box(&h.outputs);
    }
    start.elapsed()
}

fn best_of_5(f: impl Fn() -> Duration) -> f64 {
    (0..5)
        .map(|_| f().as_secs_f64())
        .fold(f64::INFINITY, f64::min)
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("std_blocks");
    for (ty, params) in TYPES {
        let text = pipeline(ty, params, INSTANCES);
        g.bench_function(*ty, |b| b.iter_custom(|iters| engine(&text, iters)));
    }
    g.finish();
}

/// Per-instance engine cost, direct cost and overhead (ns) of one type.
fn figures(ty: &str, params: &str) -> (f64, f64, f64) {
    let full = pipeline(ty, params, INSTANCES);
    let base = pipeline(ty, params, 0);
    let t_full = best_of_5(|| engine(&full, TICKS));
    let t_base = best_of_5(|| engine(&base, TICKS));
    let e = (t_full - t_base) / (INSTANCES as f64 * TICKS as f64) * 1e9;
    let d = best_of_5(|| direct(ty, params, TICKS)) / TICKS as f64 * 1e9;
    (e, d, e - d)
}

fn main() {
    // `STD_BLOCKS_TABLE=TYPE` limits the table to the types whose name contains TYPE.
    let filter = std::env::var("STD_BLOCKS_TABLE").ok();
    let mut c = Criterion::default().configure_from_args();
    benches(&mut c);
    c.final_summary();

    let (_, _, o_gain) = figures("gain", "k = 1.5");
    println!(
        "\nper block and tick (ns), best of 5 × {TICKS} ticks, {INSTANCES} instances; target o(T) ≤ 1.5·o(gain) = {:.1} ns",
        1.5 * o_gain
    );
    println!("| type | engine e | direct d | overhead o = e − d | o / o(gain) | ≤ 1.5 |");
    println!("|---|---|---|---|---|---|");
    let mut worst = 0.0f64;
    for (ty, params) in TYPES {
        if filter.as_deref().is_some_and(|f| !ty.contains(f)) {
            continue;
        }
        let (e, d, o) = figures(ty, params);
        let r = o / o_gain;
        worst = worst.max(r);
        println!(
            "| {ty} | {e:.1} | {d:.1} | {o:.1} | {r:.2} | {} |",
            if r <= 1.5 { "yes" } else { "NO" }
        );
    }
    println!("largest ratio: {worst:.2}");
}
