//! `pid`: discrete PID controller with a filtered derivative, output limits and anti-windup.

use super::limits;
use crate::block::{Block, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::BlockType;

crate::choice! {
    /// How the integral of [`Pid`] is kept from winding up while the output is limited.
    pub enum AntiWindup {
        /// conditional integration: the integral holds while the output is limited and the error drives it further out
        Clamping = "clamping",
        /// back-calculation: the integral is driven by kb·(u − v), the amount the limit cut off
        BackCalculation = "back_calculation",
        /// none: the integral keeps integrating (winds up)
        None = "none",
    }
}

crate::params! {
    /// Parameters of [`Pid`].
    pub struct PidParams {
        /// proportional gain kp
        kp: f64 = 1.0, unit = "out/in";
        /// integral gain ki
        ki: f64 = 0.0, unit = "out/(in·s)";
        /// derivative gain kd
        kd: f64 = 0.0, unit = "out·s/in";
        /// time constant τ of the derivative's first-order filter (0: none)
        tau: f64 = 0.0, unit = "s", min = 0.0;
        /// lower output limit (absent: none)
        lower: Option<f64> = None, unit = "out";
        /// upper output limit (absent: none)
        upper: Option<f64> = None, unit = "out";
        /// anti-windup: "clamping", "back_calculation" or "none"
        anti_windup: AntiWindup = AntiWindup::Clamping;
        /// back-calculation gain kb
        kb: f64 = 1.0, unit = "1/s", min = 0.0;
        /// initial integral I_0
        initial: f64 = 0.0, unit = "out";
    }
}

/// Discrete PID on the error e = in (element-wise, one controller per element):
///
/// - P_k = kp·e_k; D_k = (τ·D_{k−1} + kd·(e_k − e_{k−1}))/(τ + dt), e_{−1} = e_0, D_{−1} = 0;
/// - v_k = P_k + I_k + D_k, out_k = u_k = clamp(v_k, lower, upper);
/// - I_0 = initial, I_{k+1} = I_k + ki·dt·e_k (forward Euler), except with `clamping`, where
///   I_{k+1} = I_k while u_k ≠ v_k and ki·e_k pushes v further beyond the limit, and with
///   `back_calculation`, where I_{k+1} = I_k + dt·(ki·e_k + kb·(u_k − v_k)).
///
/// Direct feedthrough in → out iff kp ≠ 0 or kd ≠ 0 (the integral acts one tick later). The event
/// `saturated` is raised on ticks where the output was limited.
pub struct Pid {
    p: PidParams,
    lo: f64,
    hi: f64,
    integral: Vec<f64>,
    prev_e: Vec<f64>,
    prev_d: Vec<f64>,
    first: bool,
    ports: Ports,
    e: In,
    u: Out,
    saturated: Event,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "pid",
        "Discrete PID: u = clamp(kp·e + I + D, lower, upper), I_{k+1} = I_k + ki·dt·e_k with anti-windup (clamping or back-calculation), D filtered by 1/(τs + 1); feedthrough iff kp or kd ≠ 0.",
        |p: PidParams| {
            let (lo, hi) = limits(p.lower, p.upper)?;
            let mut ports = Ports::new();
            let e = ports.input(Port::inferred("in", 1, "error e = reference − measurement"));
            let out = Port::inferred("out", 1, "command u (limited)");
            let u = if p.kp != 0.0 || p.kd != 0.0 {
                ports.output(out, &[&e])
            } else {
                ports.output(out, &[])
            };
            let saturated = ports.event("saturated");
            Ok(Pid {
                p,
                lo,
                hi,
                integral: Vec::new(),
                prev_e: Vec::new(),
                prev_d: Vec::new(),
                first: true,
                ports,
                e,
                u,
                saturated,
            })
        },
    )
}

impl Pid {
    /// (D_k, v_k, u_k) of element i for error e at sample period dt.
    fn law(&self, i: usize, e: f64, dt: f64) -> (f64, f64, f64) {
        let pe = if self.first { e } else { self.prev_e[i] };
        let d = (self.p.tau * self.prev_d[i] + self.p.kd * (e - pe)) / (self.p.tau + dt);
        let v = self.p.kp * e + self.integral[i] + d;
        (d, v, v.clamp(self.lo, self.hi))
    }
}

impl Block for Pid {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.input_len(self.e).max(1);
        self.integral = vec![self.p.initial; n];
        self.prev_e = vec![0.0; n];
        self.prev_d = vec![0.0; n];
        self.first = true;
        Ok(())
    }
    fn output(&mut self, t: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let e = inp.vector(self.e);
        for (i, o) in out.vector(self.u).iter_mut().enumerate() {
            *o = self.law(i, e[i], t.dt).2;
        }
    }
    fn update(&mut self, t: &Tick, inp: &Inputs, ev: &mut Events) {
        let e = inp.vector(self.e);
        let mut hit = false;
        for (i, &ei) in e.iter().enumerate() {
            let (d, v, u) = self.law(i, ei, t.dt);
            let step = self.p.ki * ei * t.dt;
            let limited = u != v && !v.is_nan();
            hit |= limited;
            self.integral[i] += match self.p.anti_windup {
                AntiWindup::None => step,
                AntiWindup::Clamping if limited && (v - u) * step > 0.0 => 0.0,
                AntiWindup::Clamping => step,
                AntiWindup::BackCalculation => step + self.p.kb * (u - v) * t.dt,
            };
            self.prev_d[i] = d;
        }
        self.prev_e.copy_from_slice(e);
        self.first = false;
        if hit {
            ev.raise(self.saturated);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run_scalar};

    #[test]
    fn pi_on_a_constant_error_ramps_its_integral() {
        let mut h = harness(&super::block_type(), "kp = 2\nki = 1", 0.5, 1);
        // u_k = 2·1 + 0.5·k.
        assert_eq!(run_scalar(&mut h, &[1.0; 4]), [2.0, 2.5, 3.0, 3.5]);
        assert!(h.block.feedthrough(0, 0));
    }

    #[test]
    fn pure_integral_control_has_no_feedthrough() {
        assert!(!build(&super::block_type(), "kp = 0\nki = 1")
            .unwrap()
            .feedthrough(0, 0));
    }

    #[test]
    fn derivative_of_a_ramp_error_is_kd_times_its_slope() {
        let mut h = harness(&super::block_type(), "kp = 0\nkd = 3", 0.1, 1);
        let y = run_scalar(&mut h, &[0.0, 0.1, 0.2, 0.3]);
        assert!(
            y[0] == 0.0 && y[1..].iter().all(|u| (u - 3.0).abs() < 1e-12),
            "{y:?}"
        );
    }

    /// Integral after a long saturated stretch, then how many ticks the output stays limited once
    /// the error reverses.
    fn windup(anti: &str) -> usize {
        let p = format!("kp = 0\nki = 1\nupper = 1\nlower = -1\nanti_windup = \"{anti}\"");
        let mut h = harness(&super::block_type(), &p, 0.1, 1);
        let mut e = vec![1.0; 100];
        e.extend([-1.0; 100]);
        let u = run_scalar(&mut h, &e);
        u[100..].iter().take_while(|u| **u >= 1.0).count()
    }

    #[test]
    fn anti_windup_leaves_the_limit_at_once_without_it_much_later() {
        assert!(windup("clamping") <= 2, "{}", windup("clamping"));
        assert!(
            windup("back_calculation") <= 10,
            "{}",
            windup("back_calculation")
        );
        // Without anti-windup the integral reached 10 and must come down to 1 first: 90 ticks.
        assert!(windup("none") >= 85, "{}", windup("none"));
    }

    #[test]
    fn lower_above_upper_is_an_error() {
        let e = build(&super::block_type(), "lower = 1\nupper = 0")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("upper"));
    }
}
