//! `constant`: out = value.

use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Constant`].
    pub struct ConstantParams {
        /// the value (a number or an array of numbers)
        value: FloatOrArray = FloatOrArray(vec![0.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// Outputs a fixed vector (a number is a length-1 vector).
pub struct Constant {
    value: Vec<f64>,
    ports: Ports,
    y: Out,
}

impl Constant {
    /// A constant source of `value`.
    pub fn new(value: Vec<f64>) -> Self {
        let mut ports = Ports::new();
        let y = ports.output(Port::vector("out", value.len(), "the constant value"), &[]);
        Constant { value, ports, y }
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "constant",
        "Constant source: out = value.",
        |p: ConstantParams| Ok(Constant::new(p.value.0)),
    )
}

impl Block for Constant {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        out.set(self.y, &self.value);
    }
}
