//! `pulse`: out(t) = amplitude while frac((t − delay)/period) < width and t ≥ delay, else 0.

use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Pulse`].
    pub struct PulseParams {
        /// value during the pulse (number or array)
        amplitude: FloatOrArray = FloatOrArray(vec![1.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
        /// period of the pulse train
        period: f64 = 1.0, unit = "s", gt = 0.0;
        /// fraction of the period the pulse is on
        width: f64 = 0.5, unit = "", gt = 0.0, max = 1.0;
        /// time of the first rising edge (output 0 before it)
        delay: f64 = 0.0, unit = "s", min = 0.0;
    }
}

/// A pulse train: with φ = (t_k − delay)/period, out = amplitude when t_k ≥ delay and
/// φ − ⌊φ⌋ < width, else 0 (φ is nudged by 1e-9 so an edge that falls on a tick is not lost to
/// rounding).
pub struct Pulse {
    amplitude: Vec<f64>,
    period: f64,
    width: f64,
    delay: f64,
    ports: Ports,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "pulse",
        "Pulse train: out = amplitude for a fraction `width` of each `period` from `delay` on, else 0.",
        |p: PulseParams| {
            let mut ports = Ports::new();
            let y = ports.output(
                Port::vector("out", p.amplitude.0.len(), "amplitude during a pulse, else 0"),
                &[],
            );
            Ok(Pulse {
                amplitude: p.amplitude.0,
                period: p.period,
                width: p.width,
                delay: p.delay,
                ports,
                y,
            })
        },
    )
}

impl Block for Pulse {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, t: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        let phi = (t.t - self.delay) / self.period + 1e-9;
        let on = phi >= 0.0 && phi - phi.floor() < self.width;
        let o = out.vector(self.y);
        if on {
            o.copy_from_slice(&self.amplitude);
        } else {
            o.fill(0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    #[test]
    fn is_on_for_its_width_of_each_period() {
        let bt = super::block_type();
        let mut h = harness(
            &bt,
            "amplitude = 2\nperiod = 0.4\nwidth = 0.25\ndelay = 0.2",
            0.1,
            1,
        );
        let ys: Vec<f64> = run(&mut h, &vec![vec![]; 12]).concat();
        assert_eq!(
            ys,
            [0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0, 0.0]
        );
    }
}
