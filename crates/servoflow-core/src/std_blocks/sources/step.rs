//! `step`: out(t) = before for t < time, after for t ≥ time.

use super::reached;
use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::sine::broadcast;

crate::params! {
    /// Parameters of [`Step`]; arrays give a vector output, numbers are broadcast.
    pub struct StepParams {
        /// switching time
        time: f64 = 1.0, unit = "s";
        /// value before `time` (number or array)
        before: FloatOrArray = FloatOrArray(vec![0.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
        /// value from `time` on (number or array)
        after: FloatOrArray = FloatOrArray(vec![1.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// A step source: out(t_k) = before if t_k < time, else after (t_k within 1e-9·dt of `time` counts
/// as reached).
pub struct Step {
    time: f64,
    before: Vec<f64>,
    after: Vec<f64>,
    ports: Ports,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "step",
        "Step source: out = before for t < time, after for t ≥ time.",
        |p: StepParams| {
            let (n, [before, after]) = broadcast([("before", p.before.0), ("after", p.after.0)])?;
            let mut ports = Ports::new();
            let y = ports.output(Port::vector("out", n, "before, then after"), &[]);
            Ok(Step {
                time: p.time,
                before,
                after,
                ports,
                y,
            })
        },
    )
}

impl Block for Step {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, t: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        let v = if reached(t.t, self.time, t.dt) {
            &self.after
        } else {
            &self.before
        };
        out.set(self.y, v);
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    #[test]
    fn switches_at_the_tick_of_its_time() {
        let bt = super::block_type();
        let mut h = harness(&bt, "time = 0.05\nbefore = [1, 2]\nafter = -3", 0.01, 1);
        let ys = run(&mut h, &vec![vec![]; 8]);
        assert_eq!(ys[4], [1.0, 2.0]);
        assert_eq!(ys[5], [-3.0, -3.0]);
        assert_eq!(ys[7], [-3.0, -3.0]);
    }

    #[test]
    fn mismatched_lengths_are_an_error_at_the_param() {
        let e = crate::std_blocks::util::test_util::build(
            &super::block_type(),
            "before = [1, 2]\nafter = [1, 2, 3]",
        )
        .err()
        .unwrap();
        assert_eq!(e.param.as_deref(), Some("before"));
    }
}
