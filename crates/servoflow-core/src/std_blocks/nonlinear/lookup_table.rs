//! `lookup_table`: 1-D table y(x), linear interpolation between breakpoints.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::{BlockType, BuildError};

/// Most breakpoints a table may have.
pub const MAX_BREAKPOINTS: usize = 65_536;

crate::choice! {
    /// What [`LookupTable`] does outside its breakpoints.
    pub enum Extrapolation {
        /// hold the first or last value
        Clamp = "clamp",
        /// extend the first or last segment
        Linear = "linear",
    }
}

crate::params! {
    /// Parameters of [`LookupTable`].
    pub struct LookupTableParams {
        /// breakpoints, strictly increasing (at least 2)
        x: Vec<f64> = vec![0.0, 1.0], unit = "as in", max_len = MAX_BREAKPOINTS;
        /// table values at the breakpoints (as many as x)
        y: Vec<f64> = vec![0.0, 1.0], unit = "any", max_len = MAX_BREAKPOINTS;
        /// outside [x_0, x_last]: "clamp" or "linear"
        extrapolation: Extrapolation = Extrapolation::Clamp;
    }
}

/// 1-D lookup table, element-wise: for x_j ≤ u ≤ x_{j+1},
/// out = y_j + (y_{j+1} − y_j)·(u − x_j)/(x_{j+1} − x_j); outside the breakpoints the end value
/// is held (`clamp`) or the end segment extended (`linear`). Direct feedthrough.
pub struct LookupTable {
    x: Vec<f64>,
    y: Vec<f64>,
    linear: bool,
    ports: Ports,
    u: In,
    out: Out,
}

impl LookupTable {
    fn eval(&self, u: f64) -> f64 {
        let n = self.x.len();
        if !self.linear {
            if u <= self.x[0] {
                return self.y[0];
            }
            if u >= self.x[n - 1] {
                return self.y[n - 1];
            }
        }
        // Segment j with x_j ≤ u < x_{j+1}, ends extended (NaN lands on some segment, gives NaN).
        let j = self.x.partition_point(|&b| b <= u).clamp(1, n - 1) - 1;
        let (x0, x1, y0, y1) = (self.x[j], self.x[j + 1], self.y[j], self.y[j + 1]);
        y0 + (y1 - y0) * (u - x0) / (x1 - x0)
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "lookup_table",
        "1-D lookup table: linear interpolation of y over breakpoints x, clamped or linearly extrapolated outside; direct feedthrough.",
        |p: LookupTableParams| {
            if p.x.len() < 2 {
                return Err(BuildError::param("x", "needs at least 2 breakpoints"));
            }
            if let Some(i) = (1..p.x.len()).find(|&i| !(p.x[i] > p.x[i - 1])) {
                return Err(BuildError::param(
                    "x",
                    format!(
                        "breakpoints must be strictly increasing: x[{i}] = {} ≤ x[{}] = {}",
                        p.x[i],
                        i - 1,
                        p.x[i - 1]
                    ),
                ));
            }
            if p.y.len() != p.x.len() {
                return Err(BuildError::param(
                    "y",
                    format!("has {} values but x has {} breakpoints", p.y.len(), p.x.len()),
                ));
            }
            let mut ports = Ports::new();
            let u = ports.input(Port::inferred("in", 1, "lookup argument u"));
            let out = ports.output(Port::inferred("out", 1, "table value y(u)"), &[&u]);
            Ok(LookupTable {
                x: p.x,
                y: p.y,
                linear: p.extrapolation == Extrapolation::Linear,
                ports,
                u,
                out,
            })
        },
    )
}

impl Block for LookupTable {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let u = inp.vector(self.u);
        for (o, &ui) in out.vector(self.out).iter_mut().zip(u) {
            *o = self.eval(ui);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run_scalar};

    #[test]
    fn interpolates_and_extrapolates() {
        let p = "x = [0, 1, 3]\ny = [0, 2, 0]";
        let mut h = harness(&super::block_type(), p, 0.01, 1);
        assert_eq!(
            run_scalar(&mut h, &[-1.0, 0.5, 1.0, 2.0, 4.0]),
            [0.0, 1.0, 2.0, 1.0, 0.0]
        );
        let mut h = harness(
            &super::block_type(),
            &format!("{p}\nextrapolation = \"linear\""),
            0.01,
            1,
        );
        assert_eq!(run_scalar(&mut h, &[-1.0, 4.0]), [-2.0, -1.0]);
    }

    #[test]
    fn bad_tables_are_errors_at_their_param() {
        let e = build(&super::block_type(), "x = [0, 1, 1]\ny = [0, 1, 2]")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("x"));
        assert!(e.message.contains("strictly increasing"), "{}", e.message);
        let e = build(&super::block_type(), "y = [0, 1, 2]").err().unwrap();
        assert_eq!(e.param.as_deref(), Some("y"));
    }
}
