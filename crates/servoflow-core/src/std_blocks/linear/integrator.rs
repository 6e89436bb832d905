//! `integrator`: discrete integration of its input, forward Euler or trapezoidal, with optional
//! limits that also stop the state (anti-windup).

use super::limits;
use crate::block::{Block, Event, Events, In, Inputs, Out, Outputs, Ports, Setup, Tick};
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::util::{fit, sized_port};

crate::choice! {
    /// The integration rule of [`Integrator`].
    pub enum IntegratorMethod {
        /// forward Euler: out_k = x_k, x_{k+1} = x_k + dt·in_k (no feedthrough)
        Euler = "euler",
        /// trapezoidal: out_k = out_{k−1} + dt/2·(in_k + in_{k−1}) (feedthrough)
        Trapezoidal = "trapezoidal",
    }
}

crate::params! {
    /// Parameters of [`Integrator`].
    pub struct IntegratorParams {
        /// output at k = 0 (a number is broadcast)
        initial: FloatOrArray = FloatOrArray(vec![0.0]), unit = "in·s", max_len = crate::limits::MAX_VECTOR_LEN;
        /// integration rule: "euler" (no feedthrough) or "trapezoidal" (feedthrough)
        method: IntegratorMethod = IntegratorMethod::Euler;
        /// lower limit of the output and the state (absent: none)
        lower: Option<f64> = None, unit = "in·s";
        /// upper limit of the output and the state (absent: none)
        upper: Option<f64> = None, unit = "in·s";
    }
}

/// Discrete integrator, element-wise on any length.
///
/// - `euler`: out_k = x_k, x_0 = initial, x_{k+1} = sat(x_k + dt·in_k). The output is the state:
///   no feedthrough, so a loop closed through it needs no `[[loop]]`.
/// - `trapezoidal`: out_0 = sat(initial), out_k = sat(out_{k−1} + dt/2·(in_k + in_{k−1})):
///   direct feedthrough.
///
/// sat clamps to [lower, upper]. Since the clamped value is the state, it never winds up beyond
/// the limits (anti-windup by clamping): integration leaves a limit as soon as the input changes
/// sign. The event `limited` is raised on ticks where the limit clamped the integration.
pub struct Integrator {
    method: IntegratorMethod,
    initial: Vec<f64>,
    lower: f64,
    upper: f64,
    /// Euler: x_k. Trapezoidal: out_{k−1} (initial before the first tick).
    state: Vec<f64>,
    /// Trapezoidal: in_{k−1}.
    prev_in: Vec<f64>,
    first: bool,
    ports: Ports,
    x: In,
    y: Out,
    limited: Event,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "integrator",
        "Discrete integrator: euler out_k = x_k, x_{k+1} = x_k + dt·in_k (no feedthrough); trapezoidal out_k = out_{k−1} + dt/2·(in_k + in_{k−1}) (feedthrough); optional lower/upper limits clamp the state (anti-windup).",
        |p: IntegratorParams| {
            let (lower, upper) = limits(p.lower, p.upper)?;
            let n = p.initial.0.len();
            let mut ports = Ports::new();
            let x = ports.input(sized_port("in", n, "rate to integrate (unit/s)"));
            let out = sized_port("out", n, "integral (unit·s)");
            let y = match p.method {
                IntegratorMethod::Euler => ports.output(out, &[]),
                IntegratorMethod::Trapezoidal => ports.output(out, &[&x]),
            };
            let limited = ports.event("limited");
            Ok(Integrator {
                method: p.method,
                initial: p.initial.0,
                lower,
                upper,
                state: Vec::new(),
                prev_in: Vec::new(),
                first: true,
                ports,
                x,
                y,
                limited,
            })
        },
    )
}

impl Integrator {
    /// The unclamped next value of element i: Euler x_i + dt·u, trapezoidal out_{k−1} + dt/2·(u + u_{k−1}).
    fn advance(&self, i: usize, u: f64, dt: f64) -> f64 {
        match self.method {
            IntegratorMethod::Euler => self.state[i] + dt * u,
            IntegratorMethod::Trapezoidal if self.first => self.state[i],
            IntegratorMethod::Trapezoidal => self.state[i] + 0.5 * dt * (u + self.prev_in[i]),
        }
    }
}

impl Block for Integrator {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.output_len(self.y).max(1);
        self.state = fit(&self.initial, n);
        if self.method == IntegratorMethod::Euler {
            for s in &mut self.state {
                *s = s.clamp(self.lower, self.upper);
            }
        }
        self.prev_in = vec![0.0; n];
        self.first = true;
        Ok(())
    }
    fn output(&mut self, t: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        match self.method {
            IntegratorMethod::Euler => out.set(self.y, &self.state),
            IntegratorMethod::Trapezoidal => {
                let u = inp.vector(self.x);
                for (i, o) in out.vector(self.y).iter_mut().enumerate() {
                    *o = self.advance(i, u[i], t.dt).clamp(self.lower, self.upper);
                }
            }
        }
    }
    fn update(&mut self, t: &Tick, inp: &Inputs, ev: &mut Events) {
        let u = inp.vector(self.x);
        let mut hit = false;
        for (i, &ui) in u.iter().enumerate().take(self.state.len()) {
            let v = self.advance(i, ui, t.dt);
            let c = v.clamp(self.lower, self.upper);
            hit |= c != v && !v.is_nan();
            self.state[i] = c;
        }
        self.prev_in.copy_from_slice(u);
        self.first = false;
        if hit {
            ev.raise(self.limited);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run_scalar};

    #[test]
    fn euler_integrates_with_one_tick_of_lag() {
        let mut h = harness(&super::block_type(), "initial = 1", 0.5, 1);
        assert_eq!(
            run_scalar(&mut h, &[2.0, 2.0, 4.0, 0.0]),
            [1.0, 2.0, 3.0, 5.0]
        );
        assert!(!h.block.feedthrough(0, 0));
    }

    #[test]
    fn trapezoidal_averages_the_last_two_inputs() {
        let mut h = harness(&super::block_type(), "method = \"trapezoidal\"", 0.5, 1);
        // out_0 = 0, out_1 = 0 + 0.25·(2 + 0), out_2 = 0.5 + 0.25·(4 + 2), out_3 = 2 + 0.25·4.
        assert_eq!(
            run_scalar(&mut h, &[0.0, 2.0, 4.0, 0.0]),
            [0.0, 0.5, 2.0, 3.0]
        );
        assert!(h.block.feedthrough(0, 0));
    }

    #[test]
    fn limits_clamp_the_state_so_it_leaves_the_limit_at_once() {
        let mut h = harness(&super::block_type(), "lower = -1\nupper = 1", 1.0, 1);
        let ys = run_scalar(&mut h, &[1.0, 1.0, 1.0, 1.0, -0.5, -0.5]);
        // Without anti-windup the state would be 4 and the output would stay at 1 for 6 ticks.
        assert_eq!(ys, [0.0, 1.0, 1.0, 1.0, 1.0, 0.5]);
    }

    #[test]
    fn vector_initial_fixes_the_length() {
        let b = build(&super::block_type(), "initial = [1, 2, 3]").unwrap();
        assert_eq!(b.outputs()[0].shape, crate::Shape::Vector(Some(3)));
    }

    #[test]
    fn lower_above_upper_is_an_error_at_upper() {
        let e = build(&super::block_type(), "lower = 2\nupper = 1")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("upper"));
        assert!(e.message.contains("lower = 2 > upper = 1"), "{}", e.message);
    }
}
