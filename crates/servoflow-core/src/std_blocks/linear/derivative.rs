//! `derivative`: filtered backward-difference derivative, the discretisation of s/(τs + 1).

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Derivative`].
    pub struct DerivativeParams {
        /// time constant τ of the first-order filter on the derivative (0: none)
        tau: f64 = 0.0, unit = "s", min = 0.0;
    }
}

/// Filtered derivative, element-wise: the backward-Euler discretisation of s/(τs + 1),
///
/// y_k = (τ·y_{k−1} + x_k − x_{k−1}) / (τ + dt),
///
/// with y_{−1} = 0 and x_{−1} = x_0 (so y_0 = 0: no kick from the initial value). τ = 0 is the
/// plain backward difference (x_k − x_{k−1})/dt. Direct feedthrough in → out.
pub struct Derivative {
    tau: f64,
    prev_x: Vec<f64>,
    prev_y: Vec<f64>,
    first: bool,
    ports: Ports,
    x: In,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "derivative",
        "Filtered derivative s/(τs + 1), backward Euler: y_k = (τ·y_{k−1} + x_k − x_{k−1})/(τ + dt), y_0 = 0.",
        |p: DerivativeParams| {
            let mut ports = Ports::new();
            let x = ports.input(Port::inferred("in", 1, "signal x"));
            let y = ports.output(Port::inferred("out", 1, "filtered dx/dt (unit/s)"), &[&x]);
            Ok(Derivative {
                tau: p.tau,
                prev_x: Vec::new(),
                prev_y: Vec::new(),
                first: true,
                ports,
                x,
                y,
            })
        },
    )
}

impl Derivative {
    fn value(&self, i: usize, x: f64, dt: f64) -> f64 {
        let px = if self.first { x } else { self.prev_x[i] };
        (self.tau * self.prev_y[i] + x - px) / (self.tau + dt)
    }
}

impl Block for Derivative {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.input_len(self.x).max(1);
        self.prev_x = vec![0.0; n];
        self.prev_y = vec![0.0; n];
        self.first = true;
        Ok(())
    }
    fn output(&mut self, t: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let x = inp.vector(self.x);
        for (i, o) in out.vector(self.y).iter_mut().enumerate() {
            *o = self.value(i, x[i], t.dt);
        }
    }
    fn update(&mut self, t: &Tick, inp: &Inputs, _: &mut Events) {
        let x = inp.vector(self.x);
        for (i, &xi) in x.iter().enumerate() {
            self.prev_y[i] = self.value(i, xi, t.dt);
        }
        self.prev_x.copy_from_slice(x);
        self.first = false;
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn unfiltered_is_the_backward_difference() {
        let mut h = harness(&super::block_type(), "", 0.5, 1);
        assert_eq!(
            run_scalar(&mut h, &[3.0, 4.0, 6.0, 6.0]),
            [0.0, 2.0, 4.0, 0.0]
        );
    }

    #[test]
    fn filtered_slope_of_a_ramp_tends_to_the_slope() {
        let mut h = harness(&super::block_type(), "tau = 0.1", 0.01, 1);
        let x: Vec<f64> = (0..200).map(|k| 2.0 * k as f64 * 0.01).collect();
        let y = run_scalar(&mut h, &x);
        // y_k = 2·(1 − (τ/(τ+dt))^k) for a ramp of slope 2.
        let r: f64 = 0.1 / 0.11;
        for k in [1usize, 10, 199] {
            assert!(
                (y[k] - 2.0 * (1.0 - r.powi(k as i32))).abs() < 1e-12,
                "k = {k}"
            );
        }
    }
}
