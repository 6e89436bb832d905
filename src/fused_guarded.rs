//! The second reference loop of `servoflow bench`: the R1 `proposed` pipeline's own blocks called
//! directly in one hand-ordered loop, without the scheduler.
//!
//! [`crate::fused`] is the bare baseline: the paper's arithmetic alone, with none of the blocks'
//! guard work. This loop does exactly the work the blocks do — it runs the very same block
//! objects, so their validity masks, non-finite input checks, latency rings, per-track state and
//! events are all there — and records the same columns as `signals.csv`, but it has no
//! scheduler: inputs are fixed references resolved once, every block runs every tick in the
//! plan's order, and there is no framework-level non-finite scan, period check, loop handling or
//! metric accumulation. `framework_overhead_ratio_guarded` = engine tick / this tick therefore
//! isolates what the framework itself costs.

use servoflow_core::graph::Step;
use servoflow_core::{Block, Events, Inputs, Model, Outputs, Signal, Tick};

/// One block's inputs, resolved once: per input, the index into the loop's signal storage it reads
/// (another block's output, or a zero signal when unwired) and whether it is wired.
struct Wiring {
    srcs: Vec<usize>,
    connected: Vec<bool>,
}

/// The R1 `proposed` blocks, wired by hand from a built model (no delays, no loops, one rate).
pub struct GuardedLoop {
    blocks: Vec<Box<dyn Block>>,
    wiring: Vec<Wiring>,
    flags: Vec<Vec<bool>>,
    /// Every block's outputs (block after block, from `offsets[b]` to `offsets[b + 1]`), then the
    /// zero signals of unwired inputs.
    signals: Vec<Signal>,
    offsets: Vec<usize>,
    order: Vec<usize>,
    /// Recorded columns: (signal index, element).
    record: Vec<(usize, usize)>,
    dt: f64,
    ticks: u64,
    /// Recorded samples, row-major as the engine's (`t` then each column).
    pub data: Vec<f64>,
    /// Event counts per block and event.
    pub counts: Vec<Vec<u64>>,
}

impl GuardedLoop {
    /// Takes the blocks of a built model (single rate, no delayed wires, no loops) and allocates
    /// them as the engine would.
    pub fn new(model: Model) -> Result<Self, String> {
        let Model {
            def,
            instances,
            wires,
            plan,
            record,
            ..
        } = model;
        if wires.iter().any(|w| w.delay > 0) || !plan.loops.is_empty() {
            return Err("the guarded loop takes no delayed wires and no loops".into());
        }
        let mut order = Vec::new();
        for s in &plan.steps {
            match s {
                Step::Block(b) => order.push(*b),
                _ => return Err("the guarded loop takes a plain block order".into()),
            }
        }
        let dt = def.run.dt;
        let (mut blocks, mut wiring, mut flags) = (Vec::new(), Vec::new(), Vec::new());
        let mut offsets = vec![0];
        for inst in &instances {
            offsets.push(offsets[offsets.len() - 1] + inst.output_shapes.len());
        }
        let mut signals: Vec<Signal> = instances
            .iter()
            .flat_map(|inst| inst.output_shapes.iter().map(|s| s.allocate()))
            .collect();
        for (b, inst) in instances.into_iter().enumerate() {
            if inst.period != 1 {
                return Err("the guarded loop runs every block every tick".into());
            }
            let mut srcs = vec![usize::MAX; inst.input_shapes.len()];
            for w in wires.iter().filter(|w| w.to_block == b) {
                srcs[w.to_port] = offsets[w.from_block] + w.from_port;
            }
            let connected: Vec<bool> = srcs.iter().map(|&g| g != usize::MAX).collect();
            for (i, g) in srcs.iter_mut().enumerate() {
                if *g == usize::MAX {
                    *g = signals.len();
                    signals.push(inst.input_shapes[i].allocate());
                }
            }
            let setup = servoflow_core::Setup {
                name: inst.name.clone(),
                dt,
                seed: servoflow_core::seed::mix_seed(def.run.seed, &inst.name),
                input_shapes: inst.input_shapes.clone(),
                output_shapes: inst.output_shapes.clone(),
                connected: connected.clone(),
            };
            let mut block = inst.block;
            block.allocate(&setup)?;
            flags.push(vec![false; block.events().len()]);
            blocks.push(block);
            wiring.push(Wiring { srcs, connected });
        }
        let mut cols = Vec::new();
        for p in &record {
            let g = offsets[p.block] + p.port;
            for i in 0..signals[g].as_vector().len() {
                cols.push((g, i));
            }
        }
        let ticks = def.run.ticks;
        let counts = flags.iter().map(|f: &Vec<bool>| vec![0; f.len()]).collect();
        let data = Vec::with_capacity(ticks as usize * (cols.len() + 1));
        Ok(GuardedLoop {
            blocks,
            wiring,
            flags,
            signals,
            offsets,
            order,
            record: cols,
            dt,
            ticks,
            data,
            counts,
        })
    }

    /// Number of ticks of the run.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Runs every tick: outputs in order, updates, event counts, recording.
    pub fn run(&mut self) {
        for k in 0..self.ticks {
            let tick = Tick {
                k,
                t: k as f64 * self.dt,
                dt: self.dt,
            };
            for &b in &self.order {
                let (start, end) = (self.offsets[b], self.offsets[b + 1]);
                let (lo, rest) = self.signals.split_at_mut(start);
                let (mine, hi) = rest.split_at_mut(end - start);
                let w = &self.wiring[b];
                self.blocks[b].output(
                    &tick,
                    &Inputs::around(lo, hi, end, &w.srcs, &w.connected),
                    &mut Outputs::new(mine),
                    &mut Events::new(&mut self.flags[b]),
                );
            }
            for b in 0..self.blocks.len() {
                if self.blocks[b].has_update() {
                    let (start, end) = (self.offsets[b], self.offsets[b + 1]);
                    let (lo, rest) = self.signals.split_at(start);
                    let w = &self.wiring[b];
                    let inputs =
                        Inputs::around(lo, &rest[end - start..], end, &w.srcs, &w.connected);
                    self.blocks[b].update(&tick, &inputs, &mut Events::new(&mut self.flags[b]));
                }
                for (f, c) in self.flags[b].iter_mut().zip(self.counts[b].iter_mut()) {
                    if *f {
                        *c += 1;
                        *f = false;
                    }
                }
            }
            self.data.push(tick.t);
            for &(g, i) in &self.record {
                self.data.push(self.signals[g].as_vector()[i]);
            }
        }
    }
}
