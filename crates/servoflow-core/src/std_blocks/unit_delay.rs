//! `unit_delay`: out_k = in_{k−1}, out_0 = initial.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`UnitDelay`].
    pub struct UnitDelayParams {
        /// output at k = 0 (a number is broadcast)
        initial: FloatOrArray = FloatOrArray(vec![0.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// One-sample delay (z⁻¹). No feedthrough, so it breaks any loop it sits in.
pub struct UnitDelay {
    initial: Vec<f64>,
    state: Vec<f64>,
    ports: Ports,
    x: In,
    y: Out,
}

impl UnitDelay {
    /// A delay starting at `initial` (length 1 is broadcast to the wired length).
    pub fn new(initial: Vec<f64>) -> Self {
        let mut ports = Ports::new();
        let (pi, po) = if initial.len() > 1 {
            (
                Port::vector("in", initial.len(), "x_k"),
                Port::vector("out", initial.len(), "x_{k-1}"),
            )
        } else {
            (
                Port::inferred("in", 1, "x_k"),
                Port::inferred("out", 1, "x_{k-1}"),
            )
        };
        let x = ports.input(pi);
        let y = ports.output(po, &[]);
        UnitDelay {
            initial,
            state: Vec::new(),
            ports,
            x,
            y,
        }
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "unit_delay",
        "Unit delay z⁻¹: out_k = in_{k-1}, out_0 = initial. No feedthrough.",
        |p: UnitDelayParams| Ok(UnitDelay::new(p.initial.0)),
    )
}

impl Block for UnitDelay {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.output_len(self.y).max(1);
        self.state = if self.initial.len() == n {
            self.initial.clone()
        } else {
            vec![self.initial[0]; n]
        };
        Ok(())
    }
    fn output(&mut self, _: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        out.set(self.y, &self.state);
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        self.state.copy_from_slice(inp.vector(self.x));
    }
}
