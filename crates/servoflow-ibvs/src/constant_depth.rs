//! `constant_depth`: a constant depth guess Z̄ (classical IBVS, paper's experiment 1; `equations.md` §2).

use serde::Deserialize;
use servoflow_core::{Block, BlockType, Events, Inputs, Outputs, ParamSpec, PortSpec, Tick};

/// Outputs a fixed depth Z̄ (m).
pub struct ConstantDepth {
    depth: f64,
    outputs: Vec<PortSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    depth: f64,
}

/// The block type `constant_depth`.
pub fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "constant_depth",
        "Constant depth guess Z̄ (classical IBVS uses J_f(f, Z̄), §2).",
        vec![ParamSpec::float(
            "depth",
            1.0,
            "m",
            "the constant depth Z̄ (> 0)",
        )],
        |p: Params| {
            if !(p.depth > 0.0) {
                return Err(format!("depth must be > 0 m, got {}", p.depth));
            }
            Ok(ConstantDepth {
                depth: p.depth,
                outputs: vec![PortSpec::vector("depth", 1, "Z̄ (m)")],
            })
        },
    )
}

impl Block for ConstantDepth {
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
        out.set_scalar(0, self.depth);
    }
}
