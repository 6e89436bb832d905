//! Running a model: signal storage allocated once, then ticks that allocate nothing.
//!
//! One tick, top to bottom ([`Simulation::step`]):
//! 1. **output phase**: for each [`Step`] of the plan, compute the block's outputs from its state and
//!    its feedthrough inputs (a `fixed_point` loop iterates its blocks until no output moves by more
//!    than its tolerance); blocks with a sample period of m ticks run only when k mod m = 0 and hold
//!    their outputs in between;
//! 2. **update phase**: every active block advances its state from this tick's inputs;
//! 3. delayed wires latch this tick's values; events are counted; the recorder and metrics read the
//!    signals; k ← k + 1.

use crate::block::{Block, Events, Inputs, Outputs, Setup, Tick};
use crate::graph::{Plan, Step};
use crate::metrics::{MetricsAcc, SummaryFn};
use crate::model::{Model, PortId};
use crate::signal::{Shape, Signal};

/// Re-exported from [`crate::seed`], where it lives (below the pipeline loader, which also uses it).
pub use crate::seed::mix_seed;

#[derive(Clone, Copy, Debug)]
/// Where a block input reads its value from each tick.
enum InputSource {
    Direct(usize),
    Delay(usize),
    Unwired(usize),
    Latch(usize),
}

struct DelayLine {
    src: usize,
    ring: Vec<Signal>,
}

struct Latch {
    src: usize,
    value: Signal,
}

thread_local! {
    static STOP_REQUEST: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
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
        }
    });
}

/// Takes the pending stop request of this thread, if any (see [`request_stop`]).
fn take_stop_request() -> Option<String> {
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

struct View<'a> {
    lo: &'a [Signal],
    hi: &'a [Signal],
    start: usize,
    end: usize,
    srcs: &'a [InputSource],
    delays: &'a [DelayLine],
    zeros: &'a [Signal],
    latches: &'a [Latch],
    k: u64,
}

impl Inputs for View<'_> {
    fn signal_at(&self, i: usize) -> &Signal {
        match self.srcs[i] {
            InputSource::Direct(g) => {
                if g < self.start {
                    &self.lo[g]
                } else {
                    &self.hi[g - self.end]
                }
            }
            InputSource::Delay(d) => {
                let line = &self.delays[d];
                &line.ring[(self.k % line.ring.len() as u64) as usize]
            }
            InputSource::Unwired(z) => &self.zeros[z],
            InputSource::Latch(l) => &self.latches[l].value,
        }
    }
    fn connected_at(&self, i: usize) -> bool {
        !matches!(self.srcs[i], InputSource::Unwired(_))
    }
}

/// What the hot loop needs of one block, in one place (one bounds check, one cache line).
#[derive(Clone, Copy, Debug)]
struct Slot {
    /// Its outputs are `signals[start..end]`.
    start: usize,
    end: usize,
    /// Its event flags are `event_flags[e0..e1]` (the last one is the framework's non-finite event).
    e0: usize,
    e1: usize,
    /// Its input sources are `flat_sources[s0..s1]`.
    s0: usize,
    s1: usize,
    /// The latches its outputs feed are `flat_latches[l0..l1]`.
    l0: usize,
    l1: usize,
    /// Sample period in base ticks, and in seconds.
    period: u64,
    dt: f64,
}

/// Everything that changes during a run (kept apart from the plan so the tick can borrow both).
struct State {
    blocks: Vec<Box<dyn Block>>,
    slots: Vec<Slot>,
    flat_sources: Vec<InputSource>,
    flat_latches: Vec<usize>,
    periods: Vec<u64>,
    /// Time of the current tick, t_k = k·dt (s).
    t: f64,
    /// Blocks with a non-trivial `update`, in file order.
    updating: Vec<usize>,
    dt: f64,
    signals: Vec<Signal>,
    offsets: Vec<usize>,
    delays: Vec<DelayLine>,
    zeros: Vec<Signal>,
    latches: Vec<Latch>,
    event_flags: Vec<bool>,
    event_counts: Vec<u64>,
    loop_scratch: Vec<Vec<Signal>>,
    k: u64,
    /// Optional per-block timing (see [`Simulation::enable_profiling`]).
    profile: Option<Profile>,
}

/// Per-block wall time of `output` + `update`, per active tick (ns), preallocated for the run.
struct Profile {
    this_tick: Vec<u64>,
    samples: Vec<Vec<u32>>,
}

impl State {
    fn active(&self, b: usize) -> bool {
        // Most blocks run every tick: skip the 64-bit division (it dominated the tick's overhead).
        let p = self.slots[b].period;
        p == 1 || self.k.is_multiple_of(p)
    }

    fn output(&mut self, b: usize) {
        if self.profile.is_none() {
            return self.output_inner(b);
        }
        let t0 = std::time::Instant::now();
        self.output_inner(b);
        if let Some(p) = self.profile.as_mut() {
            p.this_tick[b] += t0.elapsed().as_nanos() as u64;
        }
    }

    fn output_inner(&mut self, b: usize) {
        let slot = self.slots[b];
        let tick = Tick {
            k: self.k,
            t: self.t,
            dt: slot.dt,
        };
        let (lo, rest) = self.signals.split_at_mut(slot.start);
        let (mine, hi) = rest.split_at_mut(slot.end - slot.start);
        let view = View {
            lo,
            hi,
            start: slot.start,
            end: slot.end,
            srcs: &self.flat_sources[slot.s0..slot.s1],
            delays: &self.delays,
            zeros: &self.zeros,
            latches: &self.latches,
            k: self.k,
        };
        let flags = &mut self.event_flags[slot.e0..slot.e1];
        self.blocks[b].output(
            &tick,
            &view,
            &mut Outputs::new(mine),
            &mut Events::new(flags),
        );
        // The framework's own event, last in the block's list: a non-finite number on an output
        // (accumulated without a branch per element).
        let mut finite = true;
        for sig in mine.iter() {
            if let Signal::Vector(v) = sig {
                for x in v {
                    finite &= x.is_finite();
                }
            }
        }
        if !finite {
            flags[flags.len() - 1] = true;
        }
        for &l in &self.flat_latches[slot.l0..slot.l1] {
            let src = self.latches[l].src - slot.start;
            self.latches[l].value.copy_from(&mine[src]);
        }
    }

    fn update(&mut self, b: usize) {
        if self.profile.is_none() {
            return self.update_inner(b);
        }
        let t0 = std::time::Instant::now();
        self.update_inner(b);
        if let Some(p) = self.profile.as_mut() {
            p.this_tick[b] += t0.elapsed().as_nanos() as u64;
        }
    }

    fn update_inner(&mut self, b: usize) {
        let slot = self.slots[b];
        let tick = Tick {
            k: self.k,
            t: self.t,
            dt: slot.dt,
        };
        let (lo, rest) = self.signals.split_at(slot.start);
        let hi = &rest[slot.end - slot.start..];
        let view = View {
            lo,
            hi,
            start: slot.start,
            end: slot.end,
            srcs: &self.flat_sources[slot.s0..slot.s1],
            delays: &self.delays,
            zeros: &self.zeros,
            latches: &self.latches,
            k: self.k,
        };
        self.blocks[b].update(
            &tick,
            &view,
            &mut Events::new(&mut self.event_flags[slot.e0..slot.e1]),
        );
    }
}

/// A model allocated and ready to run.
pub struct Simulation {
    plan: Plan,
    state: State,
    ticks: u64,
    names: Vec<String>,
    event_names: Vec<String>,
    loop_stats: Vec<LoopStats>,
    columns: Vec<String>,
    record: Vec<(usize, usize)>,
    data: Vec<f64>,
    metrics: MetricsAcc,
    metric_summaries: Vec<SummaryFn>,
}

impl Simulation {
    /// Allocates every signal and calls each block's `allocate`. After this, ticks allocate nothing.
    pub fn new(model: Model) -> Result<Self, String> {
        // A stale request (from a run on this thread that stopped elsewhere) must not stop this one.
        take_stop_request();
        let Model {
            def,
            instances,
            wires,
            plan,
            metrics,
            metric_summaries,
            record,
        } = model;
        let dt = def.run.dt;
        let seed = def.run.seed;
        let mut offsets = vec![0];
        let mut signals = Vec::new();
        for inst in &instances {
            for s in &inst.output_shapes {
                signals.push(s.allocate());
            }
            offsets.push(signals.len());
        }
        let mut sources: Vec<Vec<InputSource>> = instances
            .iter()
            .map(|i| vec![InputSource::Unwired(0); i.input_shapes.len()])
            .collect();
        let mut zeros = Vec::new();
        let mut delays = Vec::new();
        let mut latches = Vec::new();
        let mut latch_of_block = vec![Vec::new(); instances.len()];
        let mut connected: Vec<Vec<bool>> = instances
            .iter()
            .map(|i| vec![false; i.input_shapes.len()])
            .collect();
        for w in &wires {
            let g = offsets[w.from_block] + w.from_port;
            connected[w.to_block][w.to_port] = true;
            sources[w.to_block][w.to_port] = if w.delay > 0 {
                let shape = instances[w.from_block].output_shapes[w.from_port];
                delays.push(DelayLine {
                    src: g,
                    ring: (0..w.delay).map(|_| shape.allocate()).collect(),
                });
                InputSource::Delay(delays.len() - 1)
            } else if w.from_block == w.to_block {
                latches.push(Latch {
                    src: g,
                    value: signals[g].clone(),
                });
                latch_of_block[w.from_block].push(latches.len() - 1);
                InputSource::Latch(latches.len() - 1)
            } else {
                InputSource::Direct(g)
            };
        }
        for (b, inst) in instances.iter().enumerate() {
            for (i, s) in inst.input_shapes.iter().enumerate() {
                if !connected[b][i] {
                    zeros.push(s.allocate());
                    sources[b][i] = InputSource::Unwired(zeros.len() - 1);
                }
            }
        }
        let mut event_offsets = vec![0];
        let mut event_names = Vec::new();
        for inst in &instances {
            for e in inst.block.events() {
                event_names.push(format!("{}.{}", inst.name, e));
            }
            event_names.push(format!("{}.nonfinite_output", inst.name));
            event_offsets.push(event_names.len());
        }
        let names: Vec<String> = instances.iter().map(|i| i.name.clone()).collect();
        let periods: Vec<u64> = instances.iter().map(|i| i.period).collect();
        let mut blocks = Vec::new();
        for (b, inst) in instances.into_iter().enumerate() {
            let mut block = inst.block;
            let setup = Setup {
                dt: dt * inst.period as f64,
                seed: mix_seed(seed, &inst.name),
                input_shapes: inst.input_shapes.clone(),
                output_shapes: inst.output_shapes.clone(),
                connected: connected[b].clone(),
                name: inst.name.clone(),
            };
            block
                .allocate(&setup)
                .map_err(|e| format!("block `{}` ({}): {e}", inst.name, inst.type_name))?;
            blocks.push(block);
        }
        let loop_scratch = plan
            .loops
            .iter()
            .map(|l| {
                l.blocks
                    .iter()
                    .flat_map(|b| (offsets[*b]..offsets[b + 1]).map(|g| signals[g].clone()))
                    .collect()
            })
            .collect();
        let loop_stats = plan
            .loops
            .iter()
            .map(|l| LoopStats {
                name: l.name.clone(),
                ..Default::default()
            })
            .collect();

        let mut columns = vec!["t".to_string()];
        let mut rec = Vec::new();
        for PortId { block, port } in &record {
            let g = offsets[*block] + port;
            let pname = format!("{}.{}", names[*block], blocks[*block].outputs()[*port].name);
            let n = signals[g].as_vector().len();
            if n == 1 {
                columns.push(pname);
                rec.push((g, 0));
            } else {
                for i in 0..n {
                    columns.push(format!("{pname}[{i}]"));
                    rec.push((g, i));
                }
            }
        }
        for l in &plan.loops {
            columns.push(format!("loop.{}.iterations", l.name));
        }
        let ticks = def.run.ticks;
        // The recording is allocated up front (ticks never allocate); say so when it cannot be.
        let values = usize::try_from(ticks)
            .ok()
            .and_then(|t| t.checked_mul(columns.len()));
        let mut data = Vec::new();
        if values.is_none_or(|n| n as u64 > crate::limits::MAX_RECORDED_VALUES) {
            return Err(format!(
                "the recording of {ticks} ticks × {} columns is more than the {} values a run may record \
                 (limits::MAX_RECORDED_VALUES): record fewer signals ([record] signals = [...]), use a larger dt \
                 or a shorter duration",
                columns.len(),
                crate::limits::MAX_RECORDED_VALUES
            ));
        }
        if values.is_none_or(|n| data.try_reserve_exact(n).is_err()) {
            return Err(format!(
                "cannot allocate the recording of {ticks} ticks × {} columns ({:.1} GB): record fewer signals \
                 ([record] signals = [...]) or shorten the run",
                columns.len(),
                ticks as f64 * columns.len() as f64 * 8e-9
            ));
        }
        let metrics = MetricsAcc::new(&metrics, |b, p| offsets[b] + p, dt);
        let updating = (0..blocks.len())
            .filter(|&b| blocks[b].has_update())
            .collect();
        let block_dt: Vec<f64> = periods.iter().map(|p| dt * *p as f64).collect();
        let mut flat_sources = Vec::new();
        let mut flat_latches = Vec::new();
        let slots = (0..blocks.len())
            .map(|b| {
                let (s0, l0) = (flat_sources.len(), flat_latches.len());
                flat_sources.extend_from_slice(&sources[b]);
                flat_latches.extend_from_slice(&latch_of_block[b]);
                Slot {
                    start: offsets[b],
                    end: offsets[b + 1],
                    e0: event_offsets[b],
                    e1: event_offsets[b + 1],
                    s0,
                    s1: flat_sources.len(),
                    l0,
                    l1: flat_latches.len(),
                    period: periods[b],
                    dt: block_dt[b],
                }
            })
            .collect();
        let state = State {
            blocks,
            slots,
            flat_sources,
            flat_latches,
            updating,
            t: 0.0,
            periods,
            dt,
            signals,
            offsets,
            delays,
            zeros,
            latches,
            event_flags: vec![false; event_names.len()],
            event_counts: vec![0; event_names.len()],
            loop_scratch,
            k: 0,
            profile: None,
        };
        Ok(Simulation {
            plan,
            state,
            ticks,
            names,
            event_names,
            loop_stats,
            columns,
            record: rec,
            data,
            metrics,
            metric_summaries,
        })
    }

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
        st.t = st.k as f64 * st.dt;
        // 1. Output phase.
        for step in &self.plan.steps {
            match step {
                Step::Block(b) => {
                    if st.active(*b) {
                        st.output(*b)
                    }
                }
                Step::Passes { blocks, passes } => {
                    for _ in 0..*passes {
                        for &b in blocks {
                            if st.active(b) {
                                st.output(b)
                            }
                        }
                    }
                }
                Step::FixedPoint(li) => {
                    let lp = &self.plan.loops[*li];
                    let mut converged = false;
                    let mut iterations = 0;
                    while iterations < lp.max_iterations {
                        iterations += 1;
                        let mut j = 0;
                        for &b in &lp.blocks {
                            for g in st.offsets[b]..st.offsets[b + 1] {
                                st.loop_scratch[*li][j].copy_from(&st.signals[g]);
                                j += 1;
                            }
                        }
                        for &b in &lp.blocks {
                            if st.active(b) {
                                st.output(b);
                            }
                        }
                        let mut change = 0.0f64;
                        let mut j = 0;
                        for &b in &lp.blocks {
                            for g in st.offsets[b]..st.offsets[b + 1] {
                                change = change
                                    .max(st.loop_scratch[*li][j].max_abs_diff(&st.signals[g]));
                                j += 1;
                            }
                        }
                        if change <= lp.tolerance {
                            converged = true;
                            break;
                        }
                    }
                    let stats = &mut self.loop_stats[*li];
                    stats.total_iterations += iterations as u64;
                    stats.max_iterations = stats.max_iterations.max(iterations);
                    stats.last_iterations = iterations;
                    if !converged {
                        stats.nonconverged_ticks += 1;
                        if !lp.record {
                            return Err(RunError {
                                tick: st.k,
                                t: st.k as f64 * st.dt,
                                message: format!(
                                    "loop `{}` did not converge: its outputs still moved by more than the tolerance {:e} after {} iterations \
                                     (the loop gain may be ≥ 1); raise max_iterations, change the gains, or set on_nonconvergence = \"record\"",
                                    lp.name, lp.tolerance, lp.max_iterations
                                ),
                            });
                        }
                    }
                }
            }
        }
        // 2. Update phase (blocks whose `update` does something).
        for i in 0..st.updating.len() {
            let b = st.updating[i];
            if st.active(b) {
                st.update(b);
            }
        }
        // A block that could not compute this tick (e.g. a Python block that raised) stops the
        // run here, before the tick is recorded.
        if let Some(message) = take_stop_request() {
            return Err(RunError {
                tick: st.k,
                t: st.k as f64 * st.dt,
                message,
            });
        }
        // 3. Delays, events, recording, metrics.
        for d in st.delays.iter_mut() {
            let slot = (st.k % d.ring.len() as u64) as usize;
            d.ring[slot].copy_from(&st.signals[d.src]);
        }
        if let Some(p) = st.profile.as_mut() {
            for b in 0..p.this_tick.len() {
                if st.k.is_multiple_of(st.periods[b])
                    && p.samples[b].len() < p.samples[b].capacity()
                {
                    p.samples[b].push(p.this_tick[b].min(u32::MAX as u64) as u32);
                }
                p.this_tick[b] = 0;
            }
        }
        for (f, c) in st.event_flags.iter_mut().zip(st.event_counts.iter_mut()) {
            if *f {
                *c += 1;
                *f = false;
            }
        }
        if (self.data.len() + self.columns.len()) <= self.data.capacity() {
            self.data.push(st.k as f64 * st.dt);
            for &(g, i) in &self.record {
                self.data.push(st.signals[g].as_vector()[i]);
            }
            for s in &self.loop_stats {
                self.data.push(s.last_iterations as f64);
            }
        }
        self.metrics.accumulate(st.k, &st.signals);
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
        let n = self.state.blocks.len();
        let ticks = self.ticks as usize;
        let periods = self.state.periods.clone();
        self.state.profile = Some(Profile {
            this_tick: vec![0; n],
            samples: (0..n)
                .map(|b| Vec::with_capacity(ticks / periods[b] as usize + 1))
                .collect(),
        });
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
        let p = self.state.blocks[b]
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

#[cfg(test)]
mod tests {
    use crate::diag::Source;
    use crate::{load_model_from_source, LoadOptions, Registry, Simulation};

    fn sim(text: &str) -> Simulation {
        let mut reg = Registry::new();
        crate::std_blocks::register(&mut reg);
        let model =
            load_model_from_source(&Source::new("t.toml", text), &LoadOptions::default(), &reg)
                .unwrap_or_else(|d| panic!("{d}"));
        Simulation::new(model).unwrap()
    }

    /// A source that asks the engine to stop at tick `at` (as a Python block that raised does).
    struct Stopper {
        at: u64,
        ports: crate::block::Ports,
        out: crate::block::Out,
    }
    impl crate::Block for Stopper {
        fn ports(&self) -> &crate::block::Ports {
            &self.ports
        }
        fn output(
            &mut self,
            t: &crate::Tick,
            _: &dyn crate::Inputs,
            out: &mut crate::Outputs,
            _: &mut crate::Events,
        ) {
            out.set_scalar(self.out, t.k as f64);
            if t.k == self.at {
                super::request_stop(format!("stopper gave up at {}", t.k));
                super::request_stop("a second request is dropped".into());
            }
        }
        fn has_update(&self) -> bool {
            false
        }
    }

    #[test]
    fn a_stop_request_ends_the_run_before_the_tick_is_recorded() {
        let mut reg = Registry::new();
        reg.register(crate::BlockType::with_schema(
            "stopper",
            "test",
            vec![],
            |_| {
                let mut ports = crate::block::Ports::new();
                let out = ports.output(crate::block::Port::scalar("out", "k"), &[]);
                Ok(Box::new(Stopper { at: 3, ports, out }) as Box<dyn crate::Block>)
            },
        ));
        let text = "[run]\ndt = 0.1\nduration = 1.0\n[blocks.s]\ntype = \"stopper\"\n";
        let load = || {
            let src = Source::new("t.toml", text);
            Simulation::new(load_model_from_source(&src, &LoadOptions::default(), &reg).unwrap())
                .unwrap()
        };
        let mut s = load();
        let e = s.run(&mut |_, _| {}).unwrap_err();
        assert_eq!((e.tick, e.message.as_str()), (3, "stopper gave up at 3"));
        assert_eq!(
            s.data().len(),
            3 * s.columns().len(),
            "ticks 0..2 recorded, not 3"
        );
        // A pending request never leaks into the next simulation on this thread.
        super::request_stop("stale".into());
        let mut s = load();
        assert_eq!(s.run(&mut |_, _| {}).unwrap_err().tick, 3);
        assert_eq!(s.take_data().len(), 3 * s.columns().len());
        assert!(s.data().is_empty());
    }

    #[test]
    fn a_slower_block_runs_every_m_ticks_and_holds_its_output() {
        // A 25 Hz sine in a 100 Hz loop: its output changes only on ticks 0, 4, 8, ... and is held
        // in between; the gain after it runs every tick on the held value.
        let mut s = sim(
            "[run]\ndt = 0.01\nduration = 0.2\n[blocks.s]\ntype = \"sine\"\nomega = 10.0\nsample_period = 0.04\n\
             [blocks.g]\ntype = \"gain\"\nk = 2.0\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n",
        );
        s.run(&mut |_, _| {}).unwrap();
        let cols = s.columns().len();
        let rows: Vec<&[f64]> = s.data().chunks(cols).collect();
        for (k, r) in rows.iter().enumerate() {
            let held_k = (k / 4) * 4;
            let want = (10.0 * held_k as f64 * 0.01).sin();
            assert!((r[1] - want).abs() < 1e-12, "tick {k}: {} vs {want}", r[1]);
            assert!((r[2] - 2.0 * want).abs() < 1e-12);
        }
    }

    #[test]
    fn a_stateful_block_at_a_slower_period_updates_on_its_own_ticks_only() {
        // A unit delay at 25 Hz in a 100 Hz loop samples a 100 Hz ramp: it is active on ticks
        // 0, 4, 8, … only. At its active tick m it outputs what it stored at its previous active
        // tick, ramp(m − 4) (0 at m = 0), and holds that output until tick m + 3. Checks values, not
        // determinism: a scheduler that never updated slower blocks would output zeros throughout.
        let mut s = sim("[run]\ndt = 0.01\nduration = 0.2\n\
             [blocks.c]\ntype = \"constant\"\nvalue = 1.0\n\
             [blocks.acc]\ntype = \"unit_delay\"\n\
             [blocks.sum]\ntype = \"sum\"\n\
             [blocks.slow]\ntype = \"unit_delay\"\nsample_period = 0.04\n\
             [[wire]]\nfrom = \"c.out\"\nto = \"sum.a\"\n\
             [[wire]]\nfrom = \"acc.out\"\nto = \"sum.b\"\n\
             [[wire]]\nfrom = \"sum.out\"\nto = \"acc.in\"\n\
             [[wire]]\nfrom = \"acc.out\"\nto = \"slow.in\"\n");
        s.run(&mut |_, _| {}).unwrap();
        let cols = s.columns();
        let col = |name: &str| cols.iter().position(|c| c == name).unwrap();
        let (ramp, slow) = (col("acc.out"), col("slow.out"));
        let rows: Vec<&[f64]> = s.data().chunks(cols.len()).collect();
        for (k, r) in rows.iter().enumerate() {
            assert_eq!(r[ramp], k as f64, "ramp at tick {k}");
            let m = (k / 4) * 4; // its last active tick
            let want = if m < 4 { 0.0 } else { (m - 4) as f64 };
            assert_eq!(r[slow], want, "slow delay at tick {k}");
        }
    }

    #[test]
    fn a_sample_period_that_is_not_a_multiple_of_dt_is_an_error() {
        let mut reg = Registry::new();
        crate::std_blocks::register(&mut reg);
        let text = "[run]\ndt = 0.01\nduration = 0.2\n[blocks.s]\ntype = \"sine\"\nsample_period = 0.015\n";
        let err =
            load_model_from_source(&Source::new("t.toml", text), &LoadOptions::default(), &reg)
                .err()
                .expect("rejected");
        assert_eq!(err.0[0].line, 6, "{err}");
        assert!(
            err.0[0].message.contains("not an integer multiple"),
            "{err}"
        );
    }

    #[test]
    fn a_wire_delay_shifts_the_signal_by_its_ticks() {
        let mut s = sim(
            "[run]\ndt = 1.0\nduration = 6.0\n[blocks.s]\ntype = \"sine\"\nomega = 0.3\n[blocks.g]\ntype = \"gain\"\n\
             [[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\ndelay = 2\n",
        );
        s.run(&mut |_, _| {}).unwrap();
        let rows: Vec<&[f64]> = s.data().chunks(s.columns().len()).collect();
        assert_eq!(rows.len(), 6);
        for (k, row) in rows.iter().enumerate() {
            let want = if k < 2 {
                0.0
            } else {
                (0.3 * (k - 2) as f64).sin()
            };
            assert!((row[2] - want).abs() < 1e-15, "tick {k}");
        }
    }
}
