//! A test kit for block authors: drive one block outside any pipeline and check the contract of
//! [`Block`]: declared feedthrough matches behaviour, the block is deterministic, it survives NaN and
//! infinite inputs without panicking, it allocates nothing per tick (given an allocation counter),
//! and its type rejects unknown parameter keys.
//!
//! ```
//! use servoflow_core::{testkit, Registry};
//! let mut reg = Registry::new();
//! servoflow_core::std_blocks::register(&mut reg);
//! let report = testkit::check_type(&reg, "gain", "k = 2.0", None).unwrap();
//! assert!(report.problems.is_empty(), "{:?}", report.problems);
//! ```

use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::block::{Block, Events, Inputs, Outputs, Setup, Tick};
use crate::diag::Source;
use crate::params::ParamValues;
use crate::registry::{BlockType, Registry};
use crate::signal::{Shape, Signal};

/// What the kit found. `problems` empty means the block passed every check that ran.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// Contract violations, each a sentence naming the port or check.
    pub problems: Vec<String>,
    /// Pairs declared as feedthrough whose output did not react to the input (allowed: declaring
    /// more feedthrough than needed is conservative, but it can create false loops).
    pub conservative_feedthrough: Vec<(String, String)>,
    /// Allocations counted per tick in the steady state, when a counter was given.
    pub allocations_per_tick: Option<f64>,
}

/// A block driven by hand: its inputs are plain signals the test sets.
pub struct Harness {
    /// The block under test.
    pub block: Box<dyn Block>,
    /// Input signals (set them between ticks).
    pub inputs: Vec<Signal>,
    /// Output signals after the last `output`.
    pub outputs: Vec<Signal>,
    /// Which inputs count as wired.
    pub connected: Vec<bool>,
    flags: Vec<bool>,
    /// Per declared event, in how many ticks it was raised (counted at each `update`, as the
    /// engine counts them at the end of a tick).
    counts: Vec<u64>,
    dt: f64,
    k: u64,
}

/// Resolves a port shape for the harness: inferred vectors get `inferred_len`.
fn resolve(s: &Shape, inferred_len: usize) -> Shape {
    match s {
        Shape::Vector(None) => Shape::Vector(Some(inferred_len)),
        other => *other,
    }
}

impl Harness {
    /// Wraps a built block: every input wired (optional ones too), inferred lengths 3, dt as given.
    pub fn new(block: Box<dyn Block>, dt: f64, seed: u64) -> Result<Self, String> {
        Self::with_len(block, dt, seed, 3)
    }

    /// As [`Harness::new`], with inferred vector ports of length `inferred_len`.
    pub fn with_len(
        mut block: Box<dyn Block>,
        dt: f64,
        seed: u64,
        inferred_len: usize,
    ) -> Result<Self, String> {
        let ins: Vec<Shape> = block
            .inputs()
            .iter()
            .map(|p| resolve(&p.shape, inferred_len))
            .collect();
        let outs: Vec<Shape> = block
            .outputs()
            .iter()
            .map(|p| resolve(&p.shape, inferred_len))
            .collect();
        let connected = vec![true; ins.len()];
        let setup = Setup {
            dt,
            seed,
            input_shapes: ins.clone(),
            output_shapes: outs.clone(),
            connected: connected.clone(),
            name: "block".into(),
        };
        block.allocate(&setup)?;
        let flags = vec![false; block.events().len()];
        let counts = vec![0; flags.len()];
        Ok(Harness {
            block,
            inputs: ins.iter().map(Shape::allocate).collect(),
            outputs: outs.iter().map(Shape::allocate).collect(),
            connected,
            flags,
            counts,
            dt,
            k: 0,
        })
    }

    fn tick(&self) -> Tick {
        Tick {
            k: self.k,
            t: self.k as f64 * self.dt,
            dt: self.dt,
        }
    }

    /// Calls `output` for the current tick.
    pub fn output(&mut self) {
        let t = self.tick();
        let inp = Inputs::new(&self.inputs, &self.connected);
        self.block.output(
            &t,
            &inp,
            &mut Outputs::new(&mut self.outputs),
            &mut Events::new(&mut self.flags),
        );
    }

    /// Calls `update` and advances to the next tick.
    pub fn update(&mut self) {
        let t = self.tick();
        let inp = Inputs::new(&self.inputs, &self.connected);
        self.block
            .update(&t, &inp, &mut Events::new(&mut self.flags));
        for (c, f) in self.counts.iter_mut().zip(self.flags.iter_mut()) {
            *c += *f as u64;
            *f = false;
        }
        self.k += 1;
    }

    /// In how many ticks so far the block raised its event `name` (`None` if it declares none
    /// of that name).
    pub fn event_count(&self, name: &str) -> Option<u64> {
        let i = self.block.events().iter().position(|e| *e == name)?;
        Some(self.counts[i])
    }

    /// One full tick: output then update.
    pub fn step(&mut self) {
        self.output();
        self.update();
    }

    /// Fills every input with a deterministic pseudo-random pattern for tick `k`. With u(k, i, j)
    /// ∈ [−1, 1) the top 53 bits of SplitMix64's finaliser of k·0x9e3779b97f4a7c15 ⊕
    /// i·0xbf58476d1ce4e5b9 ⊕ j·0x94d049bb133111eb (input i, element j): vector element j is
    /// `base + 0.1·u(k, i, j)`; pixel j is `⌊(u(k, i, j) + 1)·127⌋` (the frame number is k); flow
    /// pair j is the point of an 8-px grid of 7 columns, (8·(j mod 7) − 24 + base, 8·⌊j/7⌋ − 24),
    /// moved by 0.5·(u(k, i, 2j), u(k, i, 2j + 1)) px, valid, id j, every pair in use, 0.01 s apart.
    pub fn fill_inputs(&mut self, k: u64, base: f64) {
        for (i, s) in self.inputs.iter_mut().enumerate() {
            fill(s, k, i as u64, base);
        }
    }
}

fn pseudo(k: u64, i: u64, j: u64) -> f64 {
    let mut z = k.wrapping_mul(0x9e3779b97f4a7c15)
        ^ i.wrapping_mul(0xbf58476d1ce4e5b9)
        ^ j.wrapping_mul(0x94d049bb133111eb);
    z = (z ^ (z >> 31)).wrapping_mul(0xbf58476d1ce4e5b9);
    z ^= z >> 29;
    (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
}

fn fill(s: &mut Signal, k: u64, i: u64, base: f64) {
    match s {
        Signal::Vector(v) => {
            for (j, x) in v.iter_mut().enumerate() {
                *x = base + 0.1 * pseudo(k, i, j as u64);
            }
        }
        Signal::Image(img) => {
            for (j, p) in img.data.iter_mut().enumerate() {
                *p = ((pseudo(k, i, j as u64) + 1.0) * 127.0) as u8;
            }
            img.frame = k;
        }
        Signal::Flow(f) => {
            let n = f.capacity();
            f.len = n;
            f.interval = 0.01;
            for j in 0..n {
                let g = [
                    8.0 * (j % 7) as f64 - 24.0 + base,
                    8.0 * (j / 7) as f64 - 24.0,
                ];
                f.prev[j] = g;
                f.cur[j] = [
                    g[0] + 0.5 * pseudo(k, i, 2 * j as u64),
                    g[1] + 0.5 * pseudo(k, i, 2 * j as u64 + 1),
                ];
                f.valid[j] = true;
                f.ids[j] = j as u64;
            }
        }
    }
}

fn poison(s: &mut Signal, value: f64) {
    match s {
        Signal::Vector(v) => v.iter_mut().for_each(|x| *x = value),
        Signal::Flow(f) => {
            for j in 0..f.len {
                f.cur[j] = [value, value];
            }
        }
        Signal::Image(_) => {}
    }
}

/// Runs every check on a block type with the given params (TOML key = value lines).
/// `alloc_count` returns a running count of heap allocations (e.g. from a counting global
/// allocator in the test binary); without it the allocation check is skipped.
pub fn check_type(
    registry: &Registry,
    type_name: &str,
    params_toml: &str,
    alloc_count: Option<&dyn Fn() -> u64>,
) -> Result<Report, String> {
    let bt = registry
        .get(type_name)
        .ok_or_else(|| format!("unknown block type `{type_name}`"))?;
    let values = param_values(bt, params_toml)?;
    let mut report = Report::default();
    check_feedthrough(bt, &values, &mut report)?;
    check_determinism(bt, &values, &mut report)?;
    check_has_update(bt, &values, &mut report)?;
    check_nonfinite(bt, &values, &mut report)?;
    if let Some(count) = alloc_count {
        report.allocations_per_tick = Some(count_allocations(bt, &values, count)?);
        if report.allocations_per_tick != Some(0.0) {
            report.problems.push(format!(
                "allocates {:?} times per tick in the steady state (size buffers in `allocate`)",
                report.allocations_per_tick.unwrap_or(0.0)
            ));
        }
    }
    check_unknown_key(registry, type_name, &mut report);
    Ok(report)
}

fn param_values(bt: &BlockType, params_toml: &str) -> Result<ParamValues, String> {
    let table: toml::Table = params_toml.parse().map_err(|e| format!("params: {e}"))?;
    let mut given = Vec::new();
    for (k, v) in table {
        let spec = bt
            .params
            .iter()
            .find(|s| s.name == k)
            .ok_or_else(|| format!("`{}` has no parameter `{k}`", bt.name))?;
        spec.kind
            .check(&crate::doc::Node::from_toml(&v))
            .map_err(|e| format!("{k}: {e}"))?;
        given.push((k, v));
    }
    Ok(ParamValues::from_checked(&bt.params, &given))
}

fn build(bt: &BlockType, values: &ParamValues) -> Result<Harness, String> {
    Harness::new((bt.build)(values).map_err(|e| e.to_string())?, 0.01, 7)
}

/// For each pair declared without feedthrough, perturbing the input must leave the output unchanged
/// within the tick (same state).
fn check_feedthrough(
    bt: &BlockType,
    values: &ParamValues,
    report: &mut Report,
) -> Result<(), String> {
    let mut h = build(bt, values)?;
    // Warm up a few ticks so stateful blocks are initialised.
    for k in 0..5 {
        h.fill_inputs(k, 1.0);
        h.step();
    }
    h.fill_inputs(5, 1.0);
    h.output();
    let reference = h.outputs.clone();
    let no = h.outputs.len();
    let in_names: Vec<String> = h.block.inputs().iter().map(|p| p.name.clone()).collect();
    let out_names: Vec<String> = h.block.outputs().iter().map(|p| p.name.clone()).collect();
    for (i, in_name) in in_names.iter().enumerate() {
        let saved = h.inputs[i].clone();
        fill(&mut h.inputs[i], 99, i as u64 + 1000, 1.7);
        h.output();
        for o in 0..no {
            let changed = h.outputs[o].max_abs_diff(&reference[o]) > 0.0
                || (h.outputs[o] != reference[o] && !matches!(h.outputs[o], Signal::Vector(_)));
            let declared = h.block.feedthrough(i, o);
            if changed && !declared {
                report.problems.push(format!("output `{}` changes with input `{in_name}` within the tick, but feedthrough({in_name}, {}) is declared false", out_names[o], out_names[o]));
            } else if declared && !changed {
                report
                    .conservative_feedthrough
                    .push((in_name.clone(), out_names[o].clone()));
            }
        }
        h.inputs[i] = saved;
        h.output();
    }
    Ok(())
}

fn check_determinism(
    bt: &BlockType,
    values: &ParamValues,
    report: &mut Report,
) -> Result<(), String> {
    let mut a = build(bt, values)?;
    let mut b = build(bt, values)?;
    for k in 0..50 {
        a.fill_inputs(k, 1.0);
        b.fill_inputs(k, 1.0);
        a.step();
        b.step();
        if a.outputs != b.outputs {
            report.problems.push(format!("not deterministic: two instances with the same params and inputs differ at tick {k}"));
            break;
        }
    }
    Ok(())
}

/// A block that says its `update` does nothing must behave the same when it is never called.
fn check_has_update(
    bt: &BlockType,
    values: &ParamValues,
    report: &mut Report,
) -> Result<(), String> {
    let mut a = build(bt, values)?;
    if a.block.has_update() {
        return Ok(());
    }
    let mut b = build(bt, values)?;
    for k in 0..30 {
        a.fill_inputs(k, 1.0);
        b.fill_inputs(k, 1.0);
        a.step();
        b.output();
        b.k += 1;
        if a.outputs != b.outputs {
            report.problems.push(format!(
                "has_update() is false but skipping update changes the outputs at tick {k}"
            ));
            break;
        }
    }
    Ok(())
}

fn check_nonfinite(
    bt: &BlockType,
    values: &ParamValues,
    report: &mut Report,
) -> Result<(), String> {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut h = build(bt, values)?;
        let result = catch_unwind(AssertUnwindSafe(|| {
            for k in 0..20 {
                h.fill_inputs(k, 1.0);
                if (5..10).contains(&k) {
                    for s in h.inputs.iter_mut() {
                        poison(s, bad);
                    }
                }
                h.step();
            }
        }));
        if result.is_err() {
            report
                .problems
                .push(format!("panics when its inputs are {bad}"));
        }
    }
    Ok(())
}

fn count_allocations(
    bt: &BlockType,
    values: &ParamValues,
    count: &dyn Fn() -> u64,
) -> Result<f64, String> {
    let mut h = build(bt, values)?;
    for k in 0..20 {
        h.fill_inputs(k, 1.0);
        h.step();
    }
    let ticks = 200u64;
    let before = count();
    for k in 20..20 + ticks {
        h.fill_inputs(k, 1.0);
        h.step();
    }
    Ok((count() - before) as f64 / ticks as f64)
}

fn check_unknown_key(registry: &Registry, type_name: &str, report: &mut Report) {
    let text = format!("[run]\ndt = 0.01\nduration = 0.1\n[blocks.b]\ntype = \"{type_name}\"\nsurely_not_a_param = 1\n");
    match crate::load_model_from_source(
        &Source::new("kit.toml", text),
        &crate::LoadOptions::default(),
        registry,
    ) {
        Err(d)
            if d.0
                .iter()
                .any(|e| e.message.contains("surely_not_a_param") && e.line == 6) => {}
        Err(d) => report.problems.push(format!(
            "an unknown parameter key is not reported at its line: {d}"
        )),
        Ok(_) => report
            .problems
            .push("an unknown parameter key is accepted".into()),
    }
}
