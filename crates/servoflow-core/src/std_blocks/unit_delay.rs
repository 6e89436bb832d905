//! `unit_delay`: out_k = in_{k−1}, out_0 = initial.

use serde::Deserialize;

use crate::block::{Block, Events, Inputs, Outputs, PortSpec, Setup, Tick};
use crate::params::{float_or_array, ParamSpec};
use crate::registry::BlockType;

/// One-sample delay (z⁻¹). No feedthrough, so it breaks any loop it sits in.
pub struct UnitDelay {
    initial: Vec<f64>,
    state: Vec<f64>,
    ports: [Vec<PortSpec>; 2],
}

impl UnitDelay {
    /// A delay starting at `initial` (length 1 is broadcast to the wired length).
    pub fn new(initial: Vec<f64>) -> Self {
        let (pi, po) = if initial.len() > 1 {
            (
                PortSpec::vector("in", initial.len(), "x_k"),
                PortSpec::vector("out", initial.len(), "x_{k-1}"),
            )
        } else {
            (
                PortSpec::inferred("in", 1, "x_k"),
                PortSpec::inferred("out", 1, "x_{k-1}"),
            )
        };
        UnitDelay {
            initial,
            state: Vec::new(),
            ports: [vec![pi], vec![po]],
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    initial: toml::Value,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "unit_delay",
        "Unit delay z⁻¹: out_k = in_{k-1}, out_0 = initial. No feedthrough.",
        vec![ParamSpec::float_or_array(
            "initial",
            0.0,
            "as in",
            "output at k = 0 (a number is broadcast)",
        )],
        |p| Ok(UnitDelay::new(float_or_array(&p.initial))),
    )
}

impl Block for UnitDelay {
    fn inputs(&self) -> &[PortSpec] {
        &self.ports[0]
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.ports[1]
    }
    fn feedthrough(&self, _: usize, _: usize) -> bool {
        false
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = match setup.output_shapes[0] {
            crate::signal::Shape::Vector(Some(n)) => n,
            _ => 1,
        };
        self.state = if self.initial.len() == n {
            self.initial.clone()
        } else {
            vec![self.initial[0]; n]
        };
        Ok(())
    }
    fn output(&mut self, _: &Tick, _: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        out.set(0, &self.state);
    }
    fn update(&mut self, _: &Tick, inp: &dyn Inputs, _: &mut Events) {
        self.state.copy_from_slice(inp.vector(0));
    }
}
