//! `switch`: out = a when control ≥ threshold, else b.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Switch`].
    pub struct SwitchParams {
        /// `a` passes when control ≥ threshold
        threshold: f64 = 0.5, unit = "as control";
    }
}

/// Switch: out = a if control ≥ threshold, else b (as Simulink's Switch with "u2 ≥ Threshold").
/// `a`, `b` and `out` share one length; `control` is a scalar. Direct feedthrough from all three.
pub struct Switch {
    threshold: f64,
    ports: Ports,
    a: In,
    control: In,
    b: In,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "switch",
        "Switch: out = a if control ≥ threshold, else b; direct feedthrough.",
        |p: SwitchParams| {
            let mut ports = Ports::new();
            let a = ports.input(Port::inferred("a", 1, "passed when control ≥ threshold"));
            let control = ports.input(Port::scalar("control", "selects a or b"));
            let b = ports.input(Port::inferred("b", 1, "passed when control < threshold"));
            let y = ports.output(Port::inferred("out", 1, "a or b"), &[&a, &control, &b]);
            Ok(Switch {
                threshold: p.threshold,
                ports,
                a,
                control,
                b,
                y,
            })
        },
    )
}

impl Block for Switch {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let src = if inp.scalar(self.control) >= self.threshold {
            self.a
        } else {
            self.b
        };
        out.set(self.y, inp.vector(src));
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    #[test]
    fn selects_by_the_control() {
        let mut h = harness(&super::block_type(), "threshold = 0", 0.01, 2);
        let a = vec![1.0, 2.0];
        let b = vec![3.0, 4.0];
        let ys = run(
            &mut h,
            &[
                vec![a.clone(), vec![0.0], b.clone()],
                vec![a.clone(), vec![-1.0], b.clone()],
            ],
        );
        assert_eq!(ys, [a, b]);
    }
}
