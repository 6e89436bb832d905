//! `relay`: on/off switching with hysteresis.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::{BlockType, BuildError};

crate::params! {
    /// Parameters of [`Relay`].
    pub struct RelayParams {
        /// the relay switches on when in ≥ this
        on_threshold: f64 = 0.5, unit = "as in";
        /// the relay switches off when in ≤ this (≤ on_threshold)
        off_threshold: f64 = -0.5, unit = "as in";
        /// output while on
        on_value: f64 = 1.0, unit = "any";
        /// output while off
        off_value: f64 = 0.0, unit = "any";
    }
}

/// Relay with hysteresis, element-wise: on_k = true if x_k ≥ on_threshold, false if
/// x_k ≤ off_threshold, else on_{k−1} (on_{−1} = false); out = on_value or off_value. Direct
/// feedthrough.
pub struct Relay {
    p: RelayParams,
    on: Vec<bool>,
    ports: Ports,
    x: In,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "relay",
        "Relay with hysteresis: on when in ≥ on_threshold, off when in ≤ off_threshold, else unchanged; out = on_value | off_value.",
        |p: RelayParams| {
            if p.off_threshold > p.on_threshold {
                return Err(BuildError::param(
                    "off_threshold",
                    format!(
                        "off_threshold = {} > on_threshold = {}: the off threshold must not exceed the on one",
                        p.off_threshold, p.on_threshold
                    ),
                ));
            }
            let mut ports = Ports::new();
            let x = ports.input(Port::inferred("in", 1, "signal x"));
            let y = ports.output(Port::inferred("out", 1, "on_value or off_value"), &[&x]);
            Ok(Relay {
                p,
                on: Vec::new(),
                ports,
                x,
                y,
            })
        },
    )
}

impl Relay {
    fn state(&self, i: usize, x: f64) -> bool {
        if x >= self.p.on_threshold {
            true
        } else if x <= self.p.off_threshold {
            false
        } else {
            self.on[i]
        }
    }
}

impl Block for Relay {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.on = vec![false; setup.input_len(self.x).max(1)];
        Ok(())
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let x = inp.vector(self.x);
        for (i, o) in out.vector(self.y).iter_mut().enumerate() {
            *o = if self.state(i, x[i]) {
                self.p.on_value
            } else {
                self.p.off_value
            };
        }
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        for (i, &x) in inp.vector(self.x).iter().enumerate() {
            self.on[i] = self.state(i, x);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run_scalar};

    #[test]
    fn switches_with_hysteresis() {
        let mut h = harness(&super::block_type(), "", 0.01, 1);
        let y = run_scalar(&mut h, &[0.0, 0.6, 0.0, -0.4, -0.6, 0.4, 0.5]);
        assert_eq!(y, [0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn crossed_thresholds_are_an_error() {
        let e = build(&super::block_type(), "on_threshold = 0\noff_threshold = 1")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("off_threshold"));
    }
}
