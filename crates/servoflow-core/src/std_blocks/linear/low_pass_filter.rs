//! `low_pass_filter`: first-order low-pass 1/(τs + 1), discretised exactly (zero-order hold) or by
//! backward Euler.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Ports, Setup, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::util::{fit, sized_port};

crate::choice! {
    /// The discretisation of [`LowPassFilter`].
    pub enum LowPassMethod {
        /// exact for a piecewise-constant input: y_{k+1} = a·y_k + (1 − a)·x_k, a = e^(−dt/τ); no feedthrough
        Zoh = "zoh",
        /// backward Euler: y_k = y_{k−1} + dt/(τ + dt)·(x_k − y_{k−1}); feedthrough
        BackwardEuler = "backward_euler",
    }
}

crate::params! {
    /// Parameters of [`LowPassFilter`].
    pub struct LowPassFilterParams {
        /// time constant τ (cut-off 1/(2πτ) Hz)
        time_constant: f64 = 0.1, unit = "s", gt = 0.0;
        /// discretisation: "zoh" (no feedthrough) or "backward_euler" (feedthrough)
        method: LowPassMethod = LowPassMethod::Zoh;
        /// initial output y_0 (zoh) or y_{−1} (backward_euler); a number is broadcast
        initial: FloatOrArray = FloatOrArray(vec![0.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// First-order low-pass 1/(τs + 1), element-wise:
///
/// - `zoh`: out_k = y_k, y_0 = initial, y_{k+1} = a·y_k + (1 − a)·x_k with a = e^(−dt/τ) (exact
///   for an input held over each tick). No feedthrough.
/// - `backward_euler`: out_k = y_k = y_{k−1} + dt/(τ + dt)·(x_k − y_{k−1}), y_{−1} = initial.
///   Direct feedthrough.
pub struct LowPassFilter {
    tau: f64,
    method: LowPassMethod,
    initial: Vec<f64>,
    /// zoh: y_k; backward Euler: y_{k−1}.
    state: Vec<f64>,
    /// Weight of the input: 1 − a (zoh) or dt/(τ + dt) (backward Euler), set in `allocate`.
    w: f64,
    ports: Ports,
    x: In,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "low_pass_filter",
        "First-order low-pass 1/(τs + 1): zoh y_{k+1} = a·y_k + (1 − a)·x_k, a = e^(−dt/τ) (no feedthrough), or backward_euler y_k = y_{k−1} + dt/(τ + dt)·(x_k − y_{k−1}) (feedthrough).",
        |p: LowPassFilterParams| {
            let n = p.initial.0.len();
            let mut ports = Ports::new();
            let x = ports.input(sized_port("in", n, "signal x"));
            let out = sized_port("out", n, "low-passed y (unit of x)");
            let y = match p.method {
                LowPassMethod::Zoh => ports.output(out, &[]),
                LowPassMethod::BackwardEuler => ports.output(out, &[&x]),
            };
            Ok(LowPassFilter {
                tau: p.time_constant,
                method: p.method,
                initial: p.initial.0,
                state: Vec::new(),
                w: 0.0,
                ports,
                x,
                y,
            })
        },
    )
}

impl Block for LowPassFilter {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.state = fit(&self.initial, setup.output_len(self.y).max(1));
        self.w = match self.method {
            LowPassMethod::Zoh => -(-setup.dt / self.tau).exp_m1(),
            LowPassMethod::BackwardEuler => setup.dt / (self.tau + setup.dt),
        };
        Ok(())
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        match self.method {
            LowPassMethod::Zoh => out.set(self.y, &self.state),
            LowPassMethod::BackwardEuler => {
                let x = inp.vector(self.x);
                for ((o, s), x) in out.vector(self.y).iter_mut().zip(&self.state).zip(x) {
                    *o = s + self.w * (x - s);
                }
            }
        }
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        for (s, x) in self.state.iter_mut().zip(inp.vector(self.x)) {
            *s += self.w * (x - *s);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn zoh_step_response_is_the_sampled_exponential() {
        let mut h = harness(&super::block_type(), "time_constant = 0.2", 0.01, 1);
        let y = run_scalar(&mut h, &[1.0; 100]);
        for (k, yk) in y.iter().enumerate() {
            let want = 1.0 - (-(k as f64) * 0.01 / 0.2).exp();
            assert!((yk - want).abs() < 1e-12, "k = {k}: {yk} vs {want}");
        }
        assert!(!h.block.feedthrough(0, 0));
    }

    #[test]
    fn backward_euler_responds_within_the_tick() {
        let p = "time_constant = 0.09\nmethod = \"backward_euler\"\ninitial = 1";
        let mut h = harness(&super::block_type(), p, 0.01, 1);
        let y = run_scalar(&mut h, &[2.0, 2.0]);
        assert!(
            (y[0] - 1.1).abs() < 1e-12 && (y[1] - 1.19).abs() < 1e-12,
            "{y:?}"
        );
        assert!(h.block.feedthrough(0, 0));
    }
}
