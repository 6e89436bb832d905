//! Helpers shared by the mutation-hunting tests (`tests/behaviour/`): build a standard block
//! from TOML parameters through the public registry, drive it with the test kit's harness, or run
//! a small pipeline and read its recording, events and loop statistics.

use servoflow_core::diag::Source;
use servoflow_core::doc::Node;
use servoflow_core::params::ParamValues;
use servoflow_core::testkit::Harness;
use servoflow_core::{
    load_model_from_source, Block, BlockType, Diagnostics, LoadOptions, Model, Registry, Signal,
    Simulation,
};

/// The standard library's registry.
pub fn registry() -> Registry {
    let mut reg = Registry::new();
    servoflow_core::std_blocks::register(&mut reg);
    reg
}

/// Builds block type `ty` from `params` (TOML `key = value` lines over the defaults), checking
/// each value against its schema as the loader does. The error is `"param: message"` (the
/// parameter is `-` when the block names none).
pub fn build(ty: &str, params: &str) -> Result<Box<dyn Block>, String> {
    let reg = registry();
    let bt = reg.get(ty).unwrap_or_else(|| panic!("no block type {ty}"));
    let table: toml::Table = params.parse().expect("test params are TOML");
    let given: Vec<(String, toml::Value)> = table.into_iter().collect();
    for (k, v) in &given {
        let spec = bt
            .params
            .iter()
            .find(|s| s.name == k)
            .unwrap_or_else(|| panic!("{ty} has no param {k}"));
        spec.check(&Node::from_toml(v))
            .map_err(|e| format!("{k}: {e}"))?;
    }
    (bt.build)(&ParamValues::from_checked(&bt.params, &given))
        .map_err(|e| format!("{}: {}", e.param.as_deref().unwrap_or("-"), e.message))
}

/// The build error of `ty` with `params` (panics if it builds).
pub fn build_err(ty: &str, params: &str) -> String {
    match build(ty, params) {
        Ok(_) => panic!("{ty} with `{params}` built, expected an error"),
        Err(e) => e,
    }
}

/// A harness around `ty` built with `params`; inferred ports have length `len`, tick `dt`.
pub fn harness(ty: &str, params: &str, dt: f64, len: usize) -> Harness {
    let b = build(ty, params).unwrap_or_else(|e| panic!("{ty}: {e}"));
    Harness::with_len(b, dt, 7, len).expect("allocates")
}

/// Runs the harness over `steps` (one vector per input port per tick) and returns output
/// `out`'s vector at every tick.
pub fn run_port(h: &mut Harness, steps: &[Vec<Vec<f64>>], out: usize) -> Vec<Vec<f64>> {
    let mut ys = Vec::new();
    for step in steps {
        for (s, v) in h.inputs.iter_mut().zip(step) {
            *s = Signal::Vector(v.clone());
        }
        h.output();
        ys.push(h.outputs[out].as_vector().to_vec());
        h.update();
    }
    ys
}

/// [`run_port`] of the first output.
pub fn run(h: &mut Harness, steps: &[Vec<Vec<f64>>]) -> Vec<Vec<f64>> {
    run_port(h, steps, 0)
}

/// One scalar input per tick, the first output's first element per tick.
pub fn run_scalar(h: &mut Harness, xs: &[f64]) -> Vec<f64> {
    let steps: Vec<Vec<Vec<f64>>> = xs.iter().map(|x| vec![vec![*x]]).collect();
    run(h, &steps).into_iter().map(|y| y[0]).collect()
}

/// `ty` with `params`, one vector input per tick (any length), first output per tick.
pub fn run_vec(ty: &str, params: &str, dt: f64, xs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut h = harness(ty, params, dt, xs[0].len());
    let steps: Vec<Vec<Vec<f64>>> = xs.iter().map(|x| vec![x.clone()]).collect();
    run(&mut h, &steps)
}

/// Loads pipeline `text` (as `t.toml`) with `opts`, the standard blocks and the test's own
/// block types `extra`.
pub fn load_with(
    text: &str,
    opts: &LoadOptions,
    extra: impl IntoIterator<Item = BlockType>,
) -> Result<Model, Diagnostics> {
    let mut reg = registry();
    for t in extra {
        reg.register(t);
    }
    load_model_from_source(&Source::new("t.toml", text), opts, &reg)
}

/// Loads a pipeline from text (panics with the diagnostics if it is rejected).
pub fn model(text: &str) -> Model {
    load_with(text, &LoadOptions::default(), []).unwrap_or_else(|d| panic!("{d}"))
}

/// The diagnostics of a pipeline that must be rejected.
pub fn load_err(text: &str) -> Diagnostics {
    match load_with(text, &LoadOptions::default(), []) {
        Ok(_) => panic!("the pipeline loaded, expected an error:\n{text}"),
        Err(d) => d,
    }
}

/// A simulation of the pipeline text, not yet run.
pub fn sim(text: &str) -> Simulation {
    Simulation::new(model(text)).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs the pipeline to its end.
pub fn ran(text: &str) -> Simulation {
    let mut s = sim(text);
    s.run(&mut |_, _| {}).unwrap_or_else(|e| panic!("{e}"));
    s
}

/// Column `name` of the recording, one value per recorded tick.
pub fn column(s: &Simulation, name: &str) -> Vec<f64> {
    let cols = s.columns();
    let c = cols
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {cols:?}"));
    s.data().chunks(cols.len()).map(|r| r[c]).collect()
}

/// The count of event `name` (`block.event`): ticks in which it happened.
pub fn event(s: &Simulation, name: &str) -> u64 {
    s.events()
        .find(|(n, _)| *n == name)
        .unwrap_or_else(|| panic!("no event {name}"))
        .1
}

/// `[run]` with `dt` and `duration`, then `body`.
pub fn pipeline(dt: f64, duration: f64, body: &str) -> String {
    format!("[run]\ndt = {dt:?}\nduration = {duration:?}\n{body}")
}

/// Asserts |a − b| ≤ tol elementwise, with a message naming the position.
pub fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths {a:?} vs {b:?}");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol, "{what}[{i}]: {x} vs {y} (tol {tol})");
    }
}

/// The diagnostics of a pipeline that must be rejected, each as `LINE: message`.
pub fn messages(text: &str) -> Vec<String> {
    load_err(text)
        .0
        .into_iter()
        .map(|d| format!("{}: {}", d.line, d.message))
        .collect()
}

/// Asserts that one of `errs` contains `want`.
pub fn has(errs: &[String], want: &str) {
    assert!(
        errs.iter().any(|e| e.contains(want)),
        "no `{want}` in {errs:#?}"
    );
}
