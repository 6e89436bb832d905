//! Running a model: signal storage allocated once, then ticks that allocate nothing.
//!
//! One tick, top to bottom ([`Simulation::step`]):
//! 1. **output phase**: for each [`Step`](crate::graph::Step) of the plan, compute the block's
//!    outputs from its state and its feedthrough inputs (a `fixed_point` loop iterates its blocks
//!    until no output moves by more than its tolerance); blocks with a sample period of m ticks run
//!    only when k mod m = 0 and hold their outputs in between;
//! 2. **update phase**: every active block advances its state from this tick's inputs;
//! 3. delayed wires latch this tick's values; events are counted; the recorder and metrics read the
//!    signals; k ← k + 1.
//!
//! Where things live: [`build`] turns a [`Model`](crate::Model) into the run's storage
//! ([`Simulation::new`]); `tick` holds that storage and the per-block calls of the hot loop.
//!
//! Storage: one `Vec<Signal>` holds every block output (block after block), then the zero
//! signals of unwired inputs, the latched values of same-block wires and the slots of the delay
//! rings. Each block input is one index into it, resolved at set-up (a delayed wire's index is
//! moved to the ring slot of the tick at the start of each tick), so reading an input is one
//! lookup, whatever feeds it.

mod build;
mod tick;

#[cfg(test)]
mod tests;

use std::cell::{Cell, RefCell};

use crate::graph::{Plan, Step};
use crate::metrics::{MetricsAcc, SummaryFn};
use crate::signal::{Shape, Signal};

use tick::State;

/// Re-exported from [`crate::seed`], where it lives (below the pipeline loader, which also uses it).
pub use crate::seed::mix_seed;

thread_local! {
    static STOP_REQUEST: RefCell<Option<String>> = const { RefCell::new(None) };
    /// Whether `STOP_REQUEST` holds a message (read once per tick, cheaper than the `RefCell`).
    static STOP_PENDING: Cell<bool> = const { Cell::new(false) };
}

/// Asks the simulation running on this thread to stop with a [`RunError`] carrying `message`,
/// at the end of the current tick's update phase (the tick is not recorded). For blocks whose
/// `output`/`update` cannot compute, e.g. a block written in Python whose code raised: the
/// [`Block`](crate::Block) methods return nothing, and the block must still leave its outputs in a
/// defined state. The first request of a tick wins; later ones are dropped.
pub fn request_stop(message: String) {
    STOP_REQUEST.with(|s| {
        let mut s = s.borrow_mut();
        if s.is_none() {
            *s = Some(message);
            STOP_PENDING.with(|p| p.set(true));
        }
    });
}

/// Takes the pending stop request of this thread, if any (see [`request_stop`]).
fn take_stop_request() -> Option<String> {
    if !STOP_PENDING.with(Cell::get) {
        return None;
    }
    STOP_PENDING.with(|p| p.set(false));
    STOP_REQUEST.with(|s| s.borrow_mut().take())
}

/// Per-loop iteration statistics of a fixed-point loop.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoopStats {
    /// Loop name.
    pub name: String,
    /// Sum of iterations over all ticks.
    pub total_iterations: u64,
    /// Largest iteration count in one tick.
    pub max_iterations: u32,
    /// Ticks in which it did not converge.
    pub nonconverged_ticks: u64,
    /// Iterations of the latest tick.
    pub last_iterations: u32,
}

/// A run error (the run stops).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("tick {tick} (t = {t} s): {message}")]
pub struct RunError {
    /// Tick index where it happened.
    pub tick: u64,
    /// Simulated time, s.
    pub t: f64,
    /// What happened.
    pub message: String,
}

/// A model allocated and ready to run.
pub struct Simulation {
    plan: Plan,
    /// The plan as a plain block order, when every step is one block (no loops, no passes).
    order: Option<Vec<usize>>,
    state: State,
    ticks: u64,
    names: Vec<String>,
    event_names: Vec<String>,
    loop_stats: Vec<LoopStats>,
    columns: Vec<String>,
    /// Signal index of each recorded port (all its elements are columns).
    record: Vec<usize>,
    data: Vec<f64>,
    metrics: MetricsAcc,
    metric_summaries: Vec<SummaryFn>,
}

impl Simulation {
    /// Number of ticks the run has (N = round(duration/dt)).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Index of the next tick.
    pub fn k(&self) -> u64 {
        self.state.k
    }

    /// Runs one tick (see the module doc for its phases).
    pub fn step(&mut self) -> Result<(), RunError> {
        let st = &mut self.state;
        st.begin_tick();
        // 1. Output phase: a plain block order without profiling takes the short path.
        match &self.order {
            Some(order) if st.profile.is_none() => {
                for &b in order {
                    st.output_unprofiled(b);
                }
            }
            _ => self.output_phase()?,
        }
        self.finish_tick()
    }

    /// The output phase of any plan (loops, passes, profiling).
    fn output_phase(&mut self) -> Result<(), RunError> {
        let st = &mut self.state;
        for step in &self.plan.steps {
            match step {
                Step::Block(b) => st.output_if_active(*b),
                Step::Passes { blocks, passes } => {
                    for _ in 0..*passes {
                        for &b in blocks {
                            st.output_if_active(b);
                        }
                    }
                }
                Step::FixedPoint(li) => {
                    let lp = &self.plan.loops[*li];
                    st.fixed_point(*li, lp, &mut self.loop_stats[*li])?;
                }
            }
        }
        Ok(())
    }

    /// Phases 2 and 3 of a tick: updates, the stop check, delays, events, recording, metrics.
    #[inline(always)]
    fn finish_tick(&mut self) -> Result<(), RunError> {
        let st = &mut self.state;
        // 2. Update phase (blocks whose `update` does something).
        st.update_phase();
        // A block that could not compute this tick (e.g. a Python block that raised) stops the
        // run here, before the tick is recorded.
        if let Some(message) = take_stop_request() {
            return Err(RunError {
                tick: st.k,
                t: st.t,
                message,
            });
        }
        // 3. Delays, events, recording, metrics.
        st.end_tick();
        if (self.data.len() + self.columns.len()) <= self.data.capacity() {
            self.data.push(st.t);
            let signals = &st.signals;
            for &g in &self.record {
                crate::signal::extend_short(&mut self.data, signals[g].as_vector());
            }
            self.data
                .extend(self.loop_stats.iter().map(|s| s.last_iterations as f64));
        }
        if !self.metrics.is_empty() {
            self.metrics.accumulate(st.k, &st.signals);
        }
        st.k += 1;
        Ok(())
    }

    /// Runs all remaining ticks, calling `progress(k, N)` about every 1 % of the run.
    pub fn run(&mut self, progress: &mut dyn FnMut(u64, u64)) -> Result<(), RunError> {
        let every = (self.ticks / 100).max(1);
        while self.state.k < self.ticks {
            self.step()?;
            if self.state.k.is_multiple_of(every) {
                progress(self.state.k, self.ticks);
            }
        }
        Ok(())
    }

    /// Turns on per-block timing of `output` + `update` (wall time, ns, one sample per active
    /// tick, buffers preallocated for the whole run). It costs two clock reads per block call, so
    /// leave it off for end-to-end timings.
    pub fn enable_profiling(&mut self) {
        self.state.enable_profiling(self.ticks);
    }

    /// Per-block timing samples (ns per active tick), by block name, if profiling was enabled.
    pub fn profile(&self) -> Option<Vec<(&str, &[u32])>> {
        let p = self.state.profile.as_ref()?;
        Some(
            self.names
                .iter()
                .map(String::as_str)
                .zip(p.samples.iter().map(Vec::as_slice))
                .collect(),
        )
    }

    /// Column names of the recording (`t`, then `block.port` or `block.port[i]`).
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// The recording, row-major (one row per tick run so far).
    pub fn data(&self) -> &[f64] {
        &self.data
    }

    /// Moves the recording out (row-major, as [`data`](Simulation::data)), leaving it empty: for
    /// handing it to another owner (a NumPy array) without a copy.
    pub fn take_data(&mut self) -> Vec<f64> {
        std::mem::take(&mut self.data)
    }

    /// Event names (`block.event`) and counts (ticks in which each happened).
    pub fn events(&self) -> impl Iterator<Item = (&str, u64)> {
        self.event_names
            .iter()
            .map(String::as_str)
            .zip(self.state.event_counts.iter().copied())
    }

    /// Fixed-point loop statistics.
    pub fn loop_stats(&self) -> &[LoopStats] {
        &self.loop_stats
    }

    /// The metrics accumulated so far.
    pub fn metrics(&self) -> &MetricsAcc {
        &self.metrics
    }

    /// The `summary.json` writers of the metric presets the pipeline uses.
    pub fn metric_summaries(&self) -> &[SummaryFn] {
        &self.metric_summaries
    }

    /// Block instance names, in file order.
    pub fn block_names(&self) -> &[String] {
        &self.names
    }

    /// The current value of output `port` of block `block` (by name), if it exists.
    pub fn output(&self, block: &str, port: &str) -> Option<&Signal> {
        let b = self.names.iter().position(|n| n == block)?;
        let p = self.state.slots[b]
            .block
            .outputs()
            .iter()
            .position(|o| o.name == port)?;
        self.state.signals.get(self.state.offsets[b] + p)
    }

    /// Shape of every output (for tools that inspect a built simulation).
    pub fn output_shape(&self, block: &str, port: &str) -> Option<Shape> {
        let s = self.output(block, port)?;
        Some(match s {
            Signal::Vector(v) => Shape::Vector(Some(v.len())),
            Signal::Image(i) => Shape::Image {
                width: i.width,
                height: i.height,
            },
            Signal::Flow(f) => Shape::Flow {
                capacity: f.capacity(),
            },
        })
    }
}
