//! Building a [`Simulation`] from a [`Model`]: every signal, input index, delay ring, event flag
//! and the recording are allocated here, once, so that ticks allocate nothing.

use crate::block::Setup;
use crate::graph::Plan;
use crate::metrics::MetricsAcc;
use crate::model::{Instance, Model, PortId, Wire};
use crate::signal::Signal;

use super::tick::{DelayLine, Latch, Slot, State};
use super::{mix_seed, take_stop_request, LoopStats, Simulation};

/// Where every block input reads from: the signal storage (outputs, then zeros, latched values
/// and delay rings) and, per block, one storage index and a wired flag per input.
struct Wiring {
    signals: Vec<Signal>,
    /// `offsets[b]..offsets[b + 1]` are block b's outputs in `signals`.
    offsets: Vec<usize>,
    sources: Vec<Vec<usize>>,
    connected: Vec<Vec<bool>>,
    delays: Vec<DelayLine>,
    /// Same-block wires, per block.
    latches: Vec<Vec<Latch>>,
}

/// Allocates the outputs and resolves every input to one index into the signal storage.
fn wire_inputs(instances: &[Instance], wires: &[Wire]) -> Wiring {
    let mut offsets = vec![0];
    let mut signals = Vec::new();
    for inst in instances {
        signals.extend(inst.output_shapes.iter().map(|s| s.allocate()));
        offsets.push(signals.len());
    }
    let mut w = Wiring {
        sources: instances
            .iter()
            .map(|i| vec![usize::MAX; i.input_shapes.len()])
            .collect(),
        connected: instances
            .iter()
            .map(|i| vec![false; i.input_shapes.len()])
            .collect(),
        delays: Vec::new(),
        latches: vec![Vec::new(); instances.len()],
        signals,
        offsets,
    };
    for wire in wires {
        let g = w.offsets[wire.from_block] + wire.from_port;
        w.connected[wire.to_block][wire.to_port] = true;
        w.sources[wire.to_block][wire.to_port] = if wire.delay > 0 {
            let shape = instances[wire.from_block].output_shapes[wire.from_port];
            let base = w.signals.len();
            w.signals.extend((0..wire.delay).map(|_| shape.allocate()));
            w.delays.push(DelayLine {
                src: g,
                base,
                len: wire.delay,
                reader: (wire.to_block, wire.to_port),
            });
            base
        } else if wire.from_block == wire.to_block {
            let dst = w.signals.len();
            w.signals.push(w.signals[g].clone());
            w.latches[wire.from_block].push(Latch { src: g, dst });
            dst
        } else {
            g
        };
    }
    for (b, inst) in instances.iter().enumerate() {
        for (i, s) in inst.input_shapes.iter().enumerate() {
            if !w.connected[b][i] {
                w.sources[b][i] = w.signals.len();
                w.signals.push(s.allocate());
            }
        }
    }
    w
}

/// Event names (`block.event`, each block's list ending with its `nonfinite_output`) and the
/// offsets of each block's flags.
fn event_table(instances: &[Instance]) -> (Vec<String>, Vec<usize>) {
    let mut offsets = vec![0];
    let mut names = Vec::new();
    for inst in instances {
        for e in inst.block.events() {
            names.push(format!("{}.{}", inst.name, e));
        }
        names.push(format!("{}.nonfinite_output", inst.name));
        offsets.push(names.len());
    }
    (names, offsets)
}

/// Calls each block's `allocate` with its set-up information.
fn allocate_blocks(
    instances: Vec<Instance>,
    connected: &[Vec<bool>],
    dt: f64,
    seed: u64,
) -> Result<Vec<Box<dyn crate::Block>>, String> {
    let mut blocks = Vec::with_capacity(instances.len());
    for (b, inst) in instances.into_iter().enumerate() {
        let mut block = inst.block;
        let setup = Setup {
            dt: dt * inst.period as f64,
            seed: mix_seed(seed, &inst.name),
            input_shapes: inst.input_shapes,
            output_shapes: inst.output_shapes,
            connected: connected[b].clone(),
            name: inst.name.clone(),
        };
        block
            .allocate(&setup)
            .map_err(|e| format!("block `{}` ({}): {e}", inst.name, inst.type_name))?;
        blocks.push(block);
    }
    Ok(blocks)
}

/// The recording's column names and the signal index of each recorded port (every element of a
/// port is a column, in order).
fn recording_columns(
    record: &[PortId],
    plan: &Plan,
    names: &[String],
    blocks: &[Box<dyn crate::Block>],
    w: &Wiring,
) -> (Vec<String>, Vec<usize>) {
    let mut columns = vec!["t".to_string()];
    let mut rec = Vec::new();
    for PortId { block, port } in record {
        let g = w.offsets[*block] + port;
        let pname = format!("{}.{}", names[*block], blocks[*block].outputs()[*port].name);
        let n = w.signals[g].as_vector().len();
        rec.push(g);
        if n == 1 {
            columns.push(pname);
        } else {
            for i in 0..n {
                columns.push(format!("{pname}[{i}]"));
            }
        }
    }
    for l in &plan.loops {
        columns.push(format!("loop.{}.iterations", l.name));
    }
    (columns, rec)
}

/// The recording of `ticks` rows of `columns` values, allocated up front (ticks never
/// allocate); an error that says so when it cannot be.
fn allocate_recording(ticks: u64, columns: usize) -> Result<Vec<f64>, String> {
    let values = usize::try_from(ticks)
        .ok()
        .and_then(|t| t.checked_mul(columns));
    let mut data = Vec::new();
    if values.is_none_or(|n| n as u64 > crate::limits::MAX_RECORDED_VALUES) {
        return Err(format!(
            "the recording of {ticks} ticks × {columns} columns is more than the {} values a run may record \
             (limits::MAX_RECORDED_VALUES): record fewer signals ([record] signals = [...]), use a larger dt \
             or a shorter duration",
            crate::limits::MAX_RECORDED_VALUES
        ));
    }
    if values.is_none_or(|n| data.try_reserve_exact(n).is_err()) {
        return Err(format!(
            "cannot allocate the recording of {ticks} ticks × {columns} columns ({:.1} GB): record fewer signals \
             ([record] signals = [...]) or shorten the run",
            ticks as f64 * columns as f64 * 8e-9
        ));
    }
    Ok(data)
}

/// The run state: the per-block slots of the hot loop.
fn state(
    w: Wiring,
    blocks: Vec<Box<dyn crate::Block>>,
    periods: Vec<u64>,
    event_offsets: &[usize],
    dt: f64,
    plan: &Plan,
) -> State {
    let updating = (0..blocks.len())
        .filter(|&b| blocks[b].has_update())
        .collect();
    let mut slots = Vec::with_capacity(blocks.len());
    for (b, block) in blocks.into_iter().enumerate() {
        slots.push(Slot {
            block,
            srcs: w.sources[b].clone().into_boxed_slice(),
            connected: w.connected[b].clone().into_boxed_slice(),
            latches: w.latches[b].clone().into_boxed_slice(),
            start: w.offsets[b],
            end: w.offsets[b + 1],
            e0: event_offsets[b],
            e1: event_offsets[b + 1],
            period: periods[b],
            dt: dt * periods[b] as f64,
        });
    }
    let loop_scratch = plan
        .loops
        .iter()
        .map(|l| {
            l.blocks
                .iter()
                .flat_map(|b| (w.offsets[*b]..w.offsets[b + 1]).map(|g| w.signals[g].clone()))
                .collect()
        })
        .collect();
    let n_events = event_offsets.last().copied().unwrap_or(0);
    State {
        updating,
        slots,
        t: 0.0,
        tick: crate::block::Tick { k: 0, t: 0.0, dt },
        periods,
        dt,
        signals: w.signals,
        offsets: w.offsets,
        delays: w.delays,
        event_flags: vec![false; n_events],
        event_counts: vec![0; n_events],
        loop_scratch,
        k: 0,
        profile: None,
    }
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
        let wiring = wire_inputs(&instances, &wires);
        let (event_names, event_offsets) = event_table(&instances);
        let names: Vec<String> = instances.iter().map(|i| i.name.clone()).collect();
        let periods: Vec<u64> = instances.iter().map(|i| i.period).collect();
        let blocks = allocate_blocks(instances, &wiring.connected, dt, def.run.seed)?;
        let loop_stats = plan
            .loops
            .iter()
            .map(|l| LoopStats {
                name: l.name.clone(),
                ..Default::default()
            })
            .collect();
        let (columns, record) = recording_columns(&record, &plan, &names, &blocks, &wiring);
        let ticks = def.run.ticks;
        let data = allocate_recording(ticks, columns.len())?;
        let metrics = MetricsAcc::new(&metrics, |b, p| wiring.offsets[b] + p, dt);
        let state = state(wiring, blocks, periods, &event_offsets, dt, &plan);
        let order = plan
            .steps
            .iter()
            .map(|s| match s {
                crate::graph::Step::Block(b) => Some(*b),
                _ => None,
            })
            .collect();
        Ok(Simulation {
            plan,
            order,
            state,
            ticks,
            names,
            event_names,
            loop_stats,
            columns,
            record,
            data,
            metrics,
            metric_summaries,
        })
    }
}
