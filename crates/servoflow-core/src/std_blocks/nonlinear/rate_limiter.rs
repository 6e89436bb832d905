//! `rate_limiter`: limits the rate of change of its input to [falling, rising] per second.

use crate::block::{Block, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`RateLimiter`].
    pub struct RateLimiterParams {
        /// largest rate of increase (> 0)
        rising: f64 = 1.0, unit = "in/s", gt = 0.0;
        /// largest rate of decrease, as a negative rate (< 0)
        falling: f64 = -1.0, unit = "in/s", lt = 0.0;
        /// output before the first tick, y_{−1} (absent: the first input, so y_0 = in_0)
        initial: Option<f64> = None, unit = "as in";
    }
}

/// Rate limiter, element-wise: y_k = y_{k−1} + clamp(x_k − y_{k−1}, falling·dt, rising·dt), with
/// y_{−1} = initial (absent: y_0 = x_0). Direct feedthrough in → out; the event `limited` is raised
/// on ticks where the rate was limited.
pub struct RateLimiter {
    rising: f64,
    falling: f64,
    initial: Option<f64>,
    prev: Vec<f64>,
    first: bool,
    ports: Ports,
    x: In,
    y: Out,
    limited: Event,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "rate_limiter",
        "Rate limiter: y_k = y_{k−1} + clamp(in_k − y_{k−1}, falling·dt, rising·dt); direct feedthrough.",
        |p: RateLimiterParams| {
            let mut ports = Ports::new();
            let x = ports.input(Port::inferred("in", 1, "signal x"));
            let y = ports.output(Port::inferred("out", 1, "x with its rate limited"), &[&x]);
            let limited = ports.event("limited");
            Ok(RateLimiter {
                rising: p.rising,
                falling: p.falling,
                initial: p.initial,
                prev: Vec::new(),
                first: true,
                ports,
                x,
                y,
                limited,
            })
        },
    )
}

impl RateLimiter {
    /// (y_k, whether the rate was limited) for element i.
    fn value(&self, i: usize, x: f64, dt: f64) -> (f64, bool) {
        let prev = match (self.first, self.initial) {
            (true, None) => return (x, false),
            (true, Some(y0)) => y0,
            (false, _) => self.prev[i],
        };
        let d = x - prev;
        let c = d.clamp(self.falling * dt, self.rising * dt);
        (prev + c, c != d && !d.is_nan())
    }
}

impl Block for RateLimiter {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.prev = vec![0.0; setup.input_len(self.x).max(1)];
        self.first = true;
        Ok(())
    }
    fn output(&mut self, t: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let x = inp.vector(self.x);
        for (i, o) in out.vector(self.y).iter_mut().enumerate() {
            *o = self.value(i, x[i], t.dt).0;
        }
    }
    fn update(&mut self, t: &Tick, inp: &Inputs, ev: &mut Events) {
        let mut hit = false;
        for (i, &x) in inp.vector(self.x).iter().enumerate() {
            let (y, l) = self.value(i, x, t.dt);
            // A non-finite sample is not kept, so the limiter recovers when the input does.
            if y.is_finite() {
                self.prev[i] = y;
            }
            hit |= l;
        }
        self.first = false;
        if hit {
            ev.raise(self.limited);
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn follows_slow_changes_and_limits_fast_ones() {
        let mut h = harness(&super::block_type(), "rising = 2\nfalling = -1", 0.5, 1);
        // Limits per tick: +1 up, −0.5 down.
        let y = run_scalar(&mut h, &[0.0, 0.5, 5.0, 5.0, 5.0, 5.0, 0.0, 0.0]);
        assert_eq!(y, [0.0, 0.5, 1.5, 2.5, 3.5, 4.5, 4.0, 3.5]);
    }

    #[test]
    fn starts_from_initial_when_given() {
        let mut h = harness(&super::block_type(), "initial = 3", 0.5, 1);
        assert_eq!(run_scalar(&mut h, &[0.0, 0.0]), [2.5, 2.0]);
    }
}
