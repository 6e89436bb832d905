//! `saturation`: out = clamp(in, lower, upper), element-wise.

use super::bounds;
use crate::block::{Block, Event, Events, In, Inputs, Out, Outputs, Ports, Setup, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::util::{fit, sized_port};

crate::params! {
    /// Parameters of [`Saturation`]; numbers are broadcast, arrays fix the length.
    pub struct SaturationParams {
        /// lower limit (number or array)
        lower: FloatOrArray = FloatOrArray(vec![-1.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
        /// upper limit (number or array, ≥ lower)
        upper: FloatOrArray = FloatOrArray(vec![1.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// Saturation: out_i = min(max(in_i, lower_i), upper_i) (NaN stays NaN). Direct feedthrough; the
/// event `saturated` is raised on ticks where an element was limited.
pub struct Saturation {
    lower: Vec<f64>,
    upper: Vec<f64>,
    ports: Ports,
    x: In,
    y: Out,
    saturated: Event,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "saturation",
        "Saturation: out = clamp(in, lower, upper) element-wise (numbers broadcast), direct feedthrough.",
        |p: SaturationParams| {
            let (lower, upper) = bounds(p.lower.0, p.upper.0)?;
            let n = lower.len();
            let mut ports = Ports::new();
            let x = ports.input(sized_port("in", n, "signal x"));
            let y = ports.output(sized_port("out", n, "x clamped to [lower, upper]"), &[&x]);
            let saturated = ports.event("saturated");
            Ok(Saturation {
                lower,
                upper,
                ports,
                x,
                y,
                saturated,
            })
        },
    )
}

impl Block for Saturation {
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
    fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, ev: &mut Events) {
        let mut hit = false;
        for (i, (o, x)) in out
            .vector(self.y)
            .iter_mut()
            .zip(inp.vector(self.x))
            .enumerate()
        {
            *o = x.clamp(self.lower[i], self.upper[i]);
            hit |= *o != *x && !x.is_nan();
        }
        if hit {
            ev.raise(self.saturated);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run};

    #[test]
    fn clamps_each_element_to_its_limits() {
        let mut h = harness(&super::block_type(), "lower = [-1, 0]\nupper = 2", 0.01, 1);
        let ys = run(&mut h, &[vec![vec![-3.0, -3.0]], vec![vec![1.5, 5.0]]]);
        assert_eq!(ys, [vec![-1.0, 0.0], vec![1.5, 2.0]]);
    }

    #[test]
    fn lower_above_upper_names_the_element() {
        let e = build(&super::block_type(), "lower = [0, 3]\nupper = [1, 2]")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("upper"));
        assert!(
            e.message.contains("lower[1] = 3 > upper[1] = 2"),
            "{}",
            e.message
        );
    }
}
