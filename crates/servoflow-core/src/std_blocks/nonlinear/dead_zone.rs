//! `dead_zone`: zero inside [lower, upper], shifted identity outside.

use super::bounds;
use crate::block::{Block, Events, In, Inputs, Out, Outputs, Ports, Setup, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::util::{fit, sized_port};

crate::params! {
    /// Parameters of [`DeadZone`]; numbers are broadcast, arrays fix the length.
    pub struct DeadZoneParams {
        /// start of the dead zone (number or array)
        lower: FloatOrArray = FloatOrArray(vec![-0.5]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
        /// end of the dead zone (number or array, ≥ lower)
        upper: FloatOrArray = FloatOrArray(vec![0.5]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// Dead zone, element-wise: out = x − upper for x > upper, x − lower for x < lower, 0 inside
/// (as Simulink's Dead Zone: continuous, slope 1 outside). Direct feedthrough.
pub struct DeadZone {
    lower: Vec<f64>,
    upper: Vec<f64>,
    ports: Ports,
    x: In,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "dead_zone",
        "Dead zone: out = 0 for lower ≤ in ≤ upper, in − upper above, in − lower below; direct feedthrough.",
        |p: DeadZoneParams| {
            let (lower, upper) = bounds(p.lower.0, p.upper.0)?;
            let n = lower.len();
            let mut ports = Ports::new();
            let x = ports.input(sized_port("in", n, "signal x"));
            let y = ports.output(sized_port("out", n, "x outside the dead zone"), &[&x]);
            Ok(DeadZone {
                lower,
                upper,
                ports,
                x,
                y,
            })
        },
    )
}

impl Block for DeadZone {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.output_len(self.y).max(1);
        self.lower = fit(&self.lower, n);
        self.upper = fit(&self.upper, n);
        Ok(())
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        for (i, (o, &x)) in out
            .vector(self.y)
            .iter_mut()
            .zip(inp.vector(self.x))
            .enumerate()
        {
            *o = if x > self.upper[i] {
                x - self.upper[i]
            } else if x < self.lower[i] {
                x - self.lower[i]
            } else if x.is_nan() {
                x
            } else {
                0.0
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn zero_inside_shifted_outside() {
        let mut h = harness(&super::block_type(), "lower = -1\nupper = 2", 0.01, 1);
        let y = run_scalar(&mut h, &[-3.0, -1.0, 0.5, 2.0, 5.0]);
        assert_eq!(y, [-2.0, 0.0, 0.0, 0.0, 3.0]);
    }
}
