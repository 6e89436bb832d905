//! `constant_depth`: a constant depth guess Z̄ (classical IBVS, paper's experiment 1; `equations.md` §2).

use servoflow_core::{Block, BlockType, Events, Inputs, Out, Outputs, Port, Ports, Tick};

servoflow_core::params! {
    /// Parameters of [`ConstantDepth`].
    pub struct Params {
        /// the constant depth Z̄
        depth: f64 = 1.0, unit = "m", gt = 0.0;
    }
}

/// Outputs a fixed depth Z̄ (m).
pub struct ConstantDepth {
    depth: f64,
    ports: Ports,
    out: Out,
}

impl ConstantDepth {
    /// A constant depth of `depth` m.
    pub fn new(depth: f64) -> Self {
        let mut ports = Ports::new();
        let out = ports.output(Port::scalar("depth", "Z̄ (m)"), &[]);
        ConstantDepth { depth, ports, out }
    }
}

/// The block type `constant_depth`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "constant_depth",
        "Constant depth guess Z̄ (classical IBVS uses J_f(f, Z̄), §2).",
        |p: Params| Ok(ConstantDepth::new(p.depth)),
    )
}

impl Block for ConstantDepth {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, _: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        out.set_scalar(self.out, self.depth);
    }
}
