//! `sum`: out = s₀·a + s₁·b.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Sum`].
    pub struct SumParams {
        /// the sign (or weight) of a and b
        signs: [f64; 2] = [1.0, 1.0];
    }
}

/// Signed sum of two equal-length inputs (direct feedthrough a, b → out).
pub struct Sum {
    signs: [f64; 2],
    ports: Ports,
    a: In,
    b: In,
    y: Out,
}

impl Sum {
    /// A sum with the given signs.
    pub fn new(signs: [f64; 2]) -> Self {
        let mut ports = Ports::new();
        let a = ports.input(Port::inferred("a", 1, "first operand"));
        let b = ports.input(Port::inferred("b", 1, "second operand (same length as a)"));
        let y = ports.output(
            Port::inferred("out", 1, "signs[0]·a + signs[1]·b"),
            &[&a, &b],
        );
        Sum {
            signs,
            ports,
            a,
            b,
            y,
        }
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "sum",
        "Signed sum: out = signs[0]·a + signs[1]·b, direct feedthrough.",
        |p: SumParams| Ok(Sum::new(p.signs)),
    )
}

impl Block for Sum {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let [sa, sb] = self.signs;
        let (a, b) = (inp.vector(self.a), inp.vector(self.b));
        for ((o, x), y) in out.vector(self.y).iter_mut().zip(a).zip(b) {
            *o = sa * x + sb * y;
        }
    }
}
