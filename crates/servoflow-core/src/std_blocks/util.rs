//! Helpers shared by the standard blocks: ports whose length a parameter fixes, broadcasting of
//! per-element parameters, and the generic element-wise unary and binary blocks.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick, Vector};

/// A vector port of length `n` when a parameter fixes it (n > 1), else inferred in group 1.
pub(crate) fn sized_port(name: &str, n: usize, doc: &str) -> Port<Vector> {
    if n > 1 {
        Port::vector(name, n, doc)
    } else {
        Port::inferred(name, 1, doc)
    }
}

/// `v` broadcast to length `n` (a length-1 `v` is repeated; a length-n `v` is copied).
pub(crate) fn fit(v: &[f64], n: usize) -> Vec<f64> {
    if v.len() == n {
        v.to_vec()
    } else {
        vec![v.first().copied().unwrap_or(0.0); n]
    }
}

/// An element-wise function of one inferred-length input: out_i = f(in_i), direct feedthrough,
/// no state.
pub(crate) struct Unary<F> {
    f: F,
    ports: Ports,
    x: In,
    y: Out,
}

impl<F: Fn(f64) -> f64 + Send> Unary<F> {
    /// The block out_i = f(in_i); `out_doc` says what the output is.
    pub(crate) fn new(f: F, out_doc: &str) -> Self {
        let mut ports = Ports::new();
        let x = ports.input(Port::inferred("in", 1, "input x (any length)"));
        let y = ports.output(Port::inferred("out", 1, out_doc), &[&x]);
        Unary { f, ports, x, y }
    }
}

impl<F: Fn(f64) -> f64 + Send> Block for Unary<F> {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        for (o, x) in out.vector(self.y).iter_mut().zip(inp.vector(self.x)) {
            *o = (self.f)(*x);
        }
    }
}

/// An element-wise function of two equal-length inputs `a`, `b`: out_i = f(a_i, b_i), direct
/// feedthrough from both, no state.
pub(crate) struct Binary<F> {
    f: F,
    ports: Ports,
    a: In,
    b: In,
    y: Out,
}

impl<F: Fn(f64, f64) -> f64 + Send> Binary<F> {
    /// The block out_i = f(a_i, b_i); `out_doc` says what the output is.
    pub(crate) fn new(f: F, out_doc: &str) -> Self {
        let mut ports = Ports::new();
        let a = ports.input(Port::inferred("a", 1, "first operand a (any length)"));
        let b = ports.input(Port::inferred(
            "b",
            1,
            "second operand b (same length as a)",
        ));
        let y = ports.output(Port::inferred("out", 1, out_doc), &[&a, &b]);
        Binary { f, ports, a, b, y }
    }
}

impl<F: Fn(f64, f64) -> f64 + Send> Block for Binary<F> {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let (a, b) = (inp.vector(self.a), inp.vector(self.b));
        for ((o, x), y) in out.vector(self.y).iter_mut().zip(a).zip(b) {
            *o = (self.f)(*x, *y);
        }
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    //! Drives a registered standard block through the test kit's harness.

    use crate::params::ParamValues;
    use crate::registry::{BlockType, BuildError};
    use crate::signal::Signal;
    use crate::testkit::Harness;

    /// Builds `bt` with `params` (TOML `key = value` lines over the defaults).
    pub(crate) fn build(
        bt: &BlockType,
        params: &str,
    ) -> Result<Box<dyn crate::block::Block>, BuildError> {
        let table: toml::Table = params.parse().expect("test params are TOML");
        let given: Vec<(String, toml::Value)> = table.into_iter().collect();
        for (k, v) in &given {
            let spec = bt.params.iter().find(|s| s.name == k).expect("known param");
            if let Err(e) = spec.check(&crate::doc::Node::from_toml(v)) {
                return Err(BuildError::param(spec.name, e));
            }
        }
        (bt.build)(&ParamValues::from_checked(&bt.params, &given))
    }

    /// A harness around `bt` built with `params`; inferred ports have length `len`, tick `dt`.
    pub(crate) fn harness(bt: &BlockType, params: &str, dt: f64, len: usize) -> Harness {
        let block = build(bt, params).unwrap_or_else(|e| panic!("{}: {e}", bt.name));
        Harness::with_len(block, dt, 7, len).expect("allocates")
    }

    /// Runs the harness over `inputs[k]` (one vector per input port per tick) and returns the
    /// first output's vector at every tick.
    pub(crate) fn run(h: &mut Harness, inputs: &[Vec<Vec<f64>>]) -> Vec<Vec<f64>> {
        let mut ys = Vec::new();
        for step in inputs {
            for (s, v) in h.inputs.iter_mut().zip(step) {
                *s = Signal::Vector(v.clone());
            }
            h.output();
            ys.push(h.outputs[0].as_vector().to_vec());
            h.update();
        }
        ys
    }

    /// Scalar run: one scalar input, the first output's first element per tick.
    pub(crate) fn run_scalar(h: &mut Harness, xs: &[f64]) -> Vec<f64> {
        let steps: Vec<Vec<Vec<f64>>> = xs.iter().map(|x| vec![vec![*x]]).collect();
        run(h, &steps).into_iter().map(|y| y[0]).collect()
    }
}
