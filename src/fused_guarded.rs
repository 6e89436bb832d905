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

/// One block's input sources, resolved once.
struct Wiring {
    /// For each input: `(source block, source output)`, or `None` when unwired.
    sources: Vec<Option<(usize, usize)>>,
    /// A zero signal per input (what an unwired optional input reads).
    zeros: Vec<Signal>,
}

/// Inputs of one block: references into the other blocks' outputs.
struct Refs<'a> {
    outs: &'a [Vec<Signal>],
    node: &'a Wiring,
}

impl Inputs for Refs<'_> {
    fn signal_at(&self, i: usize) -> &Signal {
        match self.node.sources[i] {
            Some((b, p)) => &self.outs[b][p],
            None => &self.node.zeros[i],
        }
    }
    fn connected_at(&self, i: usize) -> bool {
        self.node.sources[i].is_some()
    }
}

/// The R1 `proposed` blocks, wired by hand from a built model (no delays, no loops, one rate).
pub struct GuardedLoop {
    blocks: Vec<Box<dyn Block>>,
    wiring: Vec<Wiring>,
    flags: Vec<Vec<bool>>,
    outs: Vec<Vec<Signal>>,
    order: Vec<usize>,
    record: Vec<(usize, usize, usize)>,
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
        let mut outs: Vec<Vec<Signal>> = Vec::new();
        for (b, inst) in instances.into_iter().enumerate() {
            if inst.period != 1 {
                return Err("the guarded loop runs every block every tick".into());
            }
            let mut sources = vec![None; inst.input_shapes.len()];
            for w in wires.iter().filter(|w| w.to_block == b) {
                sources[w.to_port] = Some((w.from_block, w.from_port));
            }
            let setup = servoflow_core::Setup {
                name: inst.name.clone(),
                dt,
                seed: servoflow_core::seed::mix_seed(def.run.seed, &inst.name),
                input_shapes: inst.input_shapes.clone(),
                output_shapes: inst.output_shapes.clone(),
                connected: sources.iter().map(Option::is_some).collect(),
            };
            let mut block = inst.block;
            block.allocate(&setup)?;
            flags.push(vec![false; block.events().len()]);
            blocks.push(block);
            wiring.push(Wiring {
                sources,
                zeros: inst.input_shapes.iter().map(|s| s.allocate()).collect(),
            });
            outs.push(inst.output_shapes.iter().map(|s| s.allocate()).collect());
        }
        let mut cols = Vec::new();
        for p in &record {
            let n = outs[p.block][p.port].as_vector().len();
            for i in 0..n {
                cols.push((p.block, p.port, i));
            }
        }
        let ticks = def.run.ticks;
        let counts = flags.iter().map(|f: &Vec<bool>| vec![0; f.len()]).collect();
        let data = Vec::with_capacity(ticks as usize * (cols.len() + 1));
        Ok(GuardedLoop {
            blocks,
            wiring,
            flags,
            outs,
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
                let mut mine = std::mem::take(&mut self.outs[b]);
                let refs = Refs {
                    outs: &self.outs,
                    node: &self.wiring[b],
                };
                self.blocks[b].output(
                    &tick,
                    &refs,
                    &mut Outputs::new(&mut mine),
                    &mut Events::new(&mut self.flags[b]),
                );
                self.outs[b] = mine;
            }
            for b in 0..self.blocks.len() {
                if self.blocks[b].has_update() {
                    let refs = Refs {
                        outs: &self.outs,
                        node: &self.wiring[b],
                    };
                    self.blocks[b].update(&tick, &refs, &mut Events::new(&mut self.flags[b]));
                }
                for (f, c) in self.flags[b].iter_mut().zip(self.counts[b].iter_mut()) {
                    if *f {
                        *c += 1;
                        *f = false;
                    }
                }
            }
            self.data.push(tick.t);
            for &(b, p, i) in &self.record {
                self.data.push(self.outs[b][p].as_vector()[i]);
            }
        }
    }
}
