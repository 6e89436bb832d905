//! `transport_delay`: out(t) = in(t − delay), a delay in seconds that must be a whole number of
//! ticks.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, PeriodMismatch, Ports, Setup, Tick};
use crate::limits::MAX_HISTORY;
use crate::params::FloatOrArray;
use crate::registry::BlockType;
use crate::std_blocks::util::{fit, sized_port};

crate::params! {
    /// Parameters of [`TransportDelay`].
    pub struct TransportDelayParams {
        /// delay; a whole number of the block's ticks (within 1e-9 relative)
        delay: f64 = 0.0, unit = "s", min = 0.0;
        /// output before the first delayed sample arrives (a number is broadcast)
        initial: FloatOrArray = FloatOrArray(vec![0.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// Transport delay: out_k = in_{k−n} for k ≥ n, initial before, with n = delay/dt ticks of the
/// block's sample period. A delay that is not a whole number of ticks is **refused** (not
/// rounded) when the pipeline is loaded; a ratio within 1e-9 relative of a whole number counts as
/// that number (0.05 s at dt = 0.01 s is 5 ticks although 0.05/0.01 ≠ 5 in f64). n ≥ 1 has no
/// feedthrough (it breaks loops); delay = 0 is a pass-through with feedthrough.
pub struct TransportDelay {
    delay: f64,
    initial: Vec<f64>,
    /// Ring of n samples of the input, element-major per slot.
    ring: Vec<f64>,
    n: usize,
    head: usize,
    len: usize,
    ports: Ports,
    x: In,
    y: Out,
}

/// The delay in whole ticks of `dt`, or why it is not one.
pub fn ticks(delay: f64, dt: f64) -> Result<u64, String> {
    let r = delay / dt;
    let m = r.round();
    if (r - m).abs() > 1e-9 * m.max(1.0) || (delay > 0.0 && m < 1.0) {
        let lo = (r.floor() * dt).max(0.0);
        let hi = r.ceil().max(1.0) * dt;
        return Err(format!(
            "a delay of {delay} s is {r} ticks of dt = {dt} s, not a whole number of ticks: \
             use a multiple of dt such as {lo} or {hi} (it is refused, not rounded)"
        ));
    }
    if m > MAX_HISTORY as f64 {
        return Err(format!(
            "a delay of {delay} s is {m} ticks, more than the {MAX_HISTORY} a block may hold"
        ));
    }
    Ok(m as u64)
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "transport_delay",
        "Transport delay in seconds: out_k = in_{k−n}, n = delay/dt (a whole number of ticks, else refused), initial before; no feedthrough when delay > 0.",
        |p: TransportDelayParams| {
            let len = p.initial.0.len();
            let mut ports = Ports::new();
            let x = ports.input(sized_port("in", len, "signal x"));
            let out = sized_port("out", len, "x delayed by `delay` s");
            let y = if p.delay > 0.0 {
                ports.output(out, &[])
            } else {
                ports.output(out, &[&x])
            };
            Ok(TransportDelay {
                delay: p.delay,
                initial: p.initial.0,
                ring: Vec::new(),
                n: 0,
                head: 0,
                len: 0,
                ports,
                x,
                y,
            })
        },
    )
}

impl Block for TransportDelay {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn check_period(&self, dt: f64) -> Result<(), PeriodMismatch> {
        ticks(self.delay, dt)
            .map(|_| ())
            .map_err(|message| PeriodMismatch {
                param: "delay",
                message,
            })
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.n = ticks(self.delay, setup.dt)? as usize;
        self.len = setup.output_len(self.y).max(1);
        if self.n.saturating_mul(self.len) > 4 * MAX_HISTORY as usize {
            return Err(format!(
                "parameter `delay`: {} ticks of a {}-element signal is more than the {} samples a delay may hold",
                self.n,
                self.len,
                4 * MAX_HISTORY
            ));
        }
        let init = fit(&self.initial, self.len);
        self.ring = init.repeat(self.n);
        self.head = 0;
        Ok(())
    }
    fn has_update(&self) -> bool {
        self.delay > 0.0
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        if self.n == 0 {
            out.set(self.y, inp.vector(self.x));
        } else {
            let s = self.head * self.len;
            out.set(self.y, &self.ring[s..s + self.len]);
        }
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        if self.n == 0 {
            return;
        }
        // The oldest slot (read this tick) takes this tick's input, read again n ticks later.
        let s = self.head * self.len;
        self.ring[s..s + self.len].copy_from_slice(inp.vector(self.x));
        self.head = (self.head + 1) % self.n;
    }
}

#[cfg(test)]
mod tests {
    use super::ticks;
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn whole_ticks_within_1e9_relative_count_as_that_number() {
        assert_eq!(ticks(0.05, 0.01), Ok(5));
        assert_eq!(ticks(0.3, 0.1), Ok(3));
        assert_eq!(ticks(0.0, 0.01), Ok(0));
        assert_eq!(ticks(5.0 * (1.0 + 5e-10), 1.0), Ok(5));
        assert!(ticks(5.0 * (1.0 + 5e-9), 1.0).is_err());
        let e = ticks(0.015, 0.01).unwrap_err();
        assert!(
            e.contains("not a whole number of ticks") && e.contains("refused"),
            "{e}"
        );
        assert!(ticks(0.004, 0.01).is_err());
    }

    #[test]
    fn delays_by_n_ticks_with_the_initial_value_first() {
        let mut h = harness(&super::block_type(), "delay = 0.03\ninitial = -1", 0.01, 1);
        let x: Vec<f64> = (1..=6).map(f64::from).collect();
        assert_eq!(run_scalar(&mut h, &x), [-1.0, -1.0, -1.0, 1.0, 2.0, 3.0]);
        assert!(!h.block.feedthrough(0, 0));
    }

    #[test]
    fn zero_delay_passes_through() {
        let mut h = harness(&super::block_type(), "", 0.01, 1);
        assert_eq!(run_scalar(&mut h, &[4.0, 5.0]), [4.0, 5.0]);
        assert!(h.block.feedthrough(0, 0));
    }
}
