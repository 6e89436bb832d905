//! `constant`: out = value.

use serde::Deserialize;

use crate::block::{Block, Events, Inputs, Outputs, PortSpec, Tick};
use crate::params::{float_or_array, ParamSpec};
use crate::registry::BlockType;

/// Outputs a fixed vector (a number is a length-1 vector).
pub struct Constant {
    value: Vec<f64>,
    outputs: Vec<PortSpec>,
}

impl Constant {
    /// A constant source of `value`.
    pub fn new(value: Vec<f64>) -> Self {
        let outputs = vec![PortSpec::vector("out", value.len(), "the constant value")];
        Constant { value, outputs }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    value: toml::Value,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "constant",
        "Constant source: out = value.",
        vec![ParamSpec::float_or_array(
            "value",
            0.0,
            "any",
            "the value (a number or an array of numbers)",
        )],
        |p| Ok(Constant::new(float_or_array(&p.value))),
    )
}

impl Block for Constant {
    fn inputs(&self) -> &[PortSpec] {
        &[]
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.outputs
    }
    fn has_update(&self) -> bool {
        false
    }
    fn feedthrough(&self, _: usize, _: usize) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, _: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        out.set(0, &self.value);
    }
}
