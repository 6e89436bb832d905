//! A steady-state tick allocates nothing: signal storage, delay lines, loop scratch space and the
//! recording buffer are all sized when the simulation is built.
//!
//! The test binary's global allocator (`servoflow_core::alloc_count::CountingAllocator`, installed
//! in `main.rs`) counts per thread, so tests running in parallel on other threads do not disturb
//! the count.

use servoflow_core::alloc_count::thread_allocations;
use servoflow_core::diag::Source;
use servoflow_core::{load_model_from_source, LoadOptions, Simulation};

/// Counts the allocations `f` makes on this thread.
fn count_allocations(f: impl FnOnce()) -> u64 {
    let before = thread_allocations();
    f();
    thread_allocations() - before
}

/// Every standard block: sine → gain → sum ← constant, a sum + unit_delay accumulator, a
/// fixed-point loop (sum ⇄ gain), a wire with a delay of 3 ticks, a block at a slower sample
/// period; 20 000 ticks so 10 100 steps stay inside the run (and its preallocated recording).
const PIPELINE: &str = r#"
[params]
dt = 0.001
duration = 20.0

[run]
dt = "$dt"
duration = "$duration"

[blocks.wave]
type = "sine"
amplitude = [1.0, 2.0, 3.0]
omega = 5.0

[blocks.scale]
type = "gain"
k = 0.5

[blocks.bias]
type = "constant"
value = [1.0, 2.0, 3.0]

[blocks.add]
type = "sum"
signs = [1, -1]

[blocks.acc]
type = "sum"

[blocks.memory]
type = "unit_delay"
initial = [0.0, 0.0, 0.0]

[blocks.slow]
type = "gain"
k = 2.0
sample_period = 0.01

[blocks.loop_sum]
type = "sum"

[blocks.loop_gain]
type = "gain"
k = 0.5

[[wire]]
from = "wave.out"
to = "scale.in"

[[wire]]
from = "scale.out"
to = "add.a"

[[wire]]
from = "bias.out"
to = "add.b"

[[wire]]
from = "add.out"
to = "acc.a"

[[wire]]
from = "memory.out"
to = "acc.b"

[[wire]]
from = "acc.out"
to = "memory.in"

[[wire]]
from = "acc.out"
to = "slow.in"
delay = 3

[[wire]]
from = "slow.out"
to = "loop_sum.a"

[[wire]]
from = "loop_sum.out"
to = "loop_gain.in"

[[wire]]
from = "loop_gain.out"
to = "loop_sum.b"

[[loop]]
blocks = ["loop_sum", "loop_gain"]
policy = "fixed_point"
tolerance = 1e-9

# Metrics of every form stream without allocating: a preset key, a reference, a component
# slice with a rate and a window, per-component reductions.
[metrics]
error = "add.out"

[metrics.offset]
signal = "acc.out"
reference = "bias.out"
reduce = ["min", "max", "mean", "rms", "final", "std", "integral"]

[metrics.roughness]
signal = "wave.out"
components = [0, 2]
rate = "per_second"
reduce = ["rms", "max"]
from = 1.0

[metrics.parts]
signal = "memory.out"
per_component = true
reduce = ["max", "final"]
"#;

/// One test function only: the counter is global, so a second test running on another thread
/// while this one measures would add its own (counted) allocations to it.
#[test]
fn a_steady_state_tick_allocates_nothing() {
    // First, a sanity check of the instrument itself: a Vec allocation is seen.
    let n = count_allocations(|| {
        let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
        drop(v);
    });
    assert!(n >= 1, "the counting allocator saw {n} allocations");

    let model = load_model_from_source(
        &Source::new("alloc.toml", PIPELINE),
        &LoadOptions::default(),
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("the test pipeline loads:\n{d}"));
    let mut sim = Simulation::new(model).expect("the simulation allocates");
    assert_eq!(sim.ticks(), 20_000);

    for _ in 0..100 {
        sim.step().expect("warm-up tick");
    }
    let mut result = Ok(());
    let n = count_allocations(|| {
        for _ in 0..10_000 {
            if let Err(e) = sim.step() {
                result = Err(e);
                break;
            }
        }
    });
    result.expect("every tick runs");
    assert_eq!(sim.k(), 10_100);
    assert_eq!(n, 0, "{n} allocations in 10 000 ticks");

    // The run did real work: the loop converged every tick and the recording holds every tick.
    let stats = &sim.loop_stats()[0];
    assert_eq!(stats.nonconverged_ticks, 0);
    assert!(stats.total_iterations >= 10_100);
    assert_eq!(sim.data().len(), sim.columns().len() * 10_100);
    // And every metric took its samples: all 10 100 ticks, the rate one from t = 1 s on.
    let results = sim.metrics().results();
    let count = |name: &str| results.iter().find(|r| r.spec.name == name).unwrap().count;
    assert_eq!(count("error"), 10_100);
    assert_eq!(count("offset"), 10_100);
    assert_eq!(count("roughness"), 10_100 - 1_000);
    assert_eq!(count("parts"), 10_100);
}
