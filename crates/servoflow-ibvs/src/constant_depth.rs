//! `constant_depth`: a constant depth guess Z̄ (classical IBVS, paper's experiment 1; `equations.md` §2).

use servoflow_core::{Block, BlockType, Events, Inputs, Out, Outputs, Port, Ports, Tick};

servoflow_core::params! {
    /// Parameters of [`ConstantDepth`].
    pub struct Params {
        /// the constant depth Z̄
        depth: f64 = 1.0, unit = "m", gt = 0.0;
        /// target points [x, y, z] (only their number N is used: the output repeats Z̄ N times)
        points: Vec<Vec<f64>> = vec![vec![0.0, 0.0, 0.0]], unit = "m", max_len = crate::ibvs_law::MAX_POINTS;
    }
}

/// Outputs a fixed depth Z̄ (m).
pub struct ConstantDepth {
    depth: Vec<f64>,
    ports: Ports,
    out: Out,
}

impl ConstantDepth {
    /// A constant depth of `depth` m for each of `n` points.
    pub fn new(depth: f64, n: usize) -> Self {
        let mut ports = Ports::new();
        let out = ports.output(Port::vector("depth", n, "Z̄ for every point (m)"), &[]);
        ConstantDepth {
            depth: vec![depth; n],
            ports,
            out,
        }
    }
}

/// The block type `constant_depth`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "constant_depth",
        "Constant depth guess Z̄ (classical IBVS uses J_f(f, Z̄), §2).",
        |p: Params| {
            let n = crate::target_geometry::read_points("points", &p.points)?.len();
            Ok(ConstantDepth::new(p.depth, n))
        },
    )
}

impl Block for ConstantDepth {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        out.set(self.out, &self.depth);
    }
}
