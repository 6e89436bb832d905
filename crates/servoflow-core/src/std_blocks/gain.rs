//! `gain`: out = k · in.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Gain`].
    pub struct GainParams {
        /// the gain
        k: f64 = 1.0, unit = "out/in";
    }
}

/// Scales its input by a constant factor (direct feedthrough in → out).
pub struct Gain {
    k: f64,
    ports: Ports,
    x: In,
    y: Out,
}

impl Gain {
    /// A gain of `k`; the vector length is inferred from the wiring.
    pub fn new(k: f64) -> Self {
        let mut ports = Ports::new();
        let x = ports.input(Port::inferred("in", 1, "input x"));
        let y = ports.output(Port::inferred("out", 1, "k·x"), &[&x]);
        Gain { k, ports, x, y }
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "gain",
        "Static gain: out = k·in (element-wise), direct feedthrough.",
        |p: GainParams| Ok(Gain::new(p.k)),
    )
}

impl Block for Gain {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let k = self.k;
        for (o, x) in out.vector(self.y).iter_mut().zip(inp.vector(self.x)) {
            *o = k * x;
        }
    }
}
