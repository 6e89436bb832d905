//! `gain`: out = k · in.

use serde::Deserialize;

use crate::block::{Block, Events, Inputs, Outputs, PortSpec, Tick};
use crate::params::ParamSpec;
use crate::registry::BlockType;

/// Scales its input by a constant factor (direct feedthrough in → out).
pub struct Gain {
    k: f64,
    ports: [Vec<PortSpec>; 2],
}

impl Gain {
    /// A gain of `k`; the vector length is inferred from the wiring.
    pub fn new(k: f64) -> Self {
        Gain {
            k,
            ports: [
                vec![PortSpec::inferred("in", 1, "input x")],
                vec![PortSpec::inferred("out", 1, "k·x")],
            ],
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    k: f64,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "gain",
        "Static gain: out = k·in (element-wise), direct feedthrough.",
        vec![ParamSpec::float("k", 1.0, "out/in", "the gain")],
        |p| Ok(Gain::new(p.k)),
    )
}

impl Block for Gain {
    fn inputs(&self) -> &[PortSpec] {
        &self.ports[0]
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.ports[1]
    }
    fn has_update(&self) -> bool {
        false
    }
    fn feedthrough(&self, _: usize, _: usize) -> bool {
        true
    }
    fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        let k = self.k;
        for (o, x) in out.vector(0).iter_mut().zip(inp.vector(0)) {
            *o = k * x;
        }
    }
}
