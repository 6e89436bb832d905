//! `sum`: out = s₀·a + s₁·b.

use serde::Deserialize;

use crate::block::{Block, Events, Inputs, Outputs, PortSpec, Tick};
use crate::params::ParamSpec;
use crate::registry::BlockType;

/// Signed sum of two equal-length inputs (direct feedthrough a, b → out).
pub struct Sum {
    signs: [f64; 2],
    ports: [Vec<PortSpec>; 2],
}

impl Sum {
    /// A sum with the given signs.
    pub fn new(signs: [f64; 2]) -> Self {
        Sum {
            signs,
            ports: [
                vec![
                    PortSpec::inferred("a", 1, "first operand"),
                    PortSpec::inferred("b", 1, "second operand (same length as a)"),
                ],
                vec![PortSpec::inferred("out", 1, "signs[0]·a + signs[1]·b")],
            ],
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    signs: [f64; 2],
}

pub(crate) fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "sum",
        "Signed sum: out = signs[0]·a + signs[1]·b, direct feedthrough.",
        vec![ParamSpec::array(
            "signs",
            Some(2),
            &[1.0, 1.0],
            "-",
            "the sign (or weight) of a and b",
        )],
        |p| Ok(Sum::new(p.signs)),
    )
}

impl Block for Sum {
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
        let [sa, sb] = self.signs;
        let (a, b) = (inp.vector(0), inp.vector(1));
        for ((o, x), y) in out.vector(0).iter_mut().zip(a).zip(b) {
            *o = sa * x + sb * y;
        }
    }
}
