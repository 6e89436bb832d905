//! A steady-state tick allocates nothing: signal storage, delay lines, loop scratch space and the
//! recording buffer are all sized when the simulation is built.
//!
//! This is its own integration-test binary because it installs a `#[global_allocator]`, which
//! replaces the allocator of the whole binary: in a shared test binary it would count the
//! allocations of every other test running on other threads too. Even here the test harness runs
//! tests on threads, so the counter only counts allocations made on the measuring thread.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use servoflow_core::diag::Source;
use servoflow_core::{load_model_from_source, LoadOptions, Simulation};

/// The system allocator, counting the allocations (and reallocations) made while a thread has
/// counting switched on.
struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // `const` initialisation: reading it never allocates (so it is safe to use inside `alloc`).
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note_allocation() {
    // `try_with`: during thread teardown the thread-local may be gone; then nothing is counted.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// `GlobalAlloc` contract (returned blocks are valid for the requested layout or null, and
// `dealloc`/`realloc` receive only pointers that this same allocator, i.e. `System`, handed out,
// with the layout they were allocated with). The only extra work is a relaxed atomic increment and
// a read of a `const`-initialised thread-local `Cell<bool>`, neither of which allocates, panics or
// re-enters the allocator, so no allocation can recurse and no invariant of `System` is touched.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded unchanged; the caller upholds `alloc`'s contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        // SAFETY: `ptr` came from `System` (every block of this allocator does), with `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System` with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Counts the allocations `f` makes on this thread.
fn count_allocations(f: impl FnOnce()) -> u64 {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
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
}
