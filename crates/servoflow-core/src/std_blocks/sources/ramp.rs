//! `ramp`: out(t) = initial + slope·max(0, t − start).

use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::sine::broadcast;

crate::params! {
    /// Parameters of [`Ramp`]; arrays give a vector output, numbers are broadcast.
    pub struct RampParams {
        /// slope after `start` (number or array)
        slope: FloatOrArray = FloatOrArray(vec![1.0]), unit = "any/s", max_len = crate::limits::MAX_VECTOR_LEN;
        /// time the ramp starts
        start: f64 = 0.0, unit = "s";
        /// output before `start` (number or array)
        initial: FloatOrArray = FloatOrArray(vec![0.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// A ramp source: out(t_k) = initial + slope·max(0, t_k − start).
pub struct Ramp {
    slope: Vec<f64>,
    start: f64,
    initial: Vec<f64>,
    ports: Ports,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "ramp",
        "Ramp source: out = initial + slope·max(0, t − start).",
        |p: RampParams| {
            let (n, [slope, initial]) =
                broadcast([("slope", p.slope.0), ("initial", p.initial.0)])?;
            let mut ports = Ports::new();
            let y = ports.output(
                Port::vector("out", n, "initial + slope·max(0, t − start)"),
                &[],
            );
            Ok(Ramp {
                slope,
                start: p.start,
                initial,
                ports,
                y,
            })
        },
    )
}

impl Block for Ramp {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, t: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        let s = (t.t - self.start).max(0.0);
        for ((o, a), b) in out
            .vector(self.y)
            .iter_mut()
            .zip(&self.initial)
            .zip(&self.slope)
        {
            *o = a + b * s;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    #[test]
    fn holds_then_rises_with_its_slope() {
        let bt = super::block_type();
        let mut h = harness(&bt, "slope = [2, -1]\nstart = 0.5\ninitial = 1", 0.1, 1);
        let ys = run(&mut h, &vec![vec![]; 11]);
        assert_eq!(ys[3], [1.0, 1.0]);
        assert!((ys[10][0] - 2.0).abs() < 1e-12 && (ys[10][1] - 0.5).abs() < 1e-12);
    }
}
