//! Nonlinear elements: `saturation`, `dead_zone`, `rate_limiter`, `quantizer`, `relay`,
//! `switch`, `lookup_table`.

pub mod dead_zone;
pub mod lookup_table;
pub mod quantizer;
pub mod rate_limiter;
pub mod relay;
pub mod saturation;
pub mod switch;

use crate::block::{Block, Event, Events, In, Inputs, Out, Outputs, Ports, Setup, Tick};
use crate::registry::BuildError;
use crate::std_blocks::sine::broadcast;
use crate::std_blocks::util::{fit, sized_port};

/// An element-wise block between per-element limits (`saturation`, `dead_zone`): out_i =
/// f(in_i, lower_i, upper_i), direct feedthrough, no state; with an event, it is raised on ticks
/// where an output differs from its (non-NaN) input.
pub(crate) struct Limited<F> {
    f: F,
    lower: Vec<f64>,
    upper: Vec<f64>,
    ports: Ports,
    x: In,
    y: Out,
    limited: Option<Event>,
}

impl<F: Fn(f64, f64, f64) -> f64 + Send> Limited<F> {
    /// The block with the limits `lower`, `upper` (checked by [`bounds`]), the output documented
    /// as `out_doc` and the event `event`, if any.
    pub(crate) fn new(
        lower: Vec<f64>,
        upper: Vec<f64>,
        out_doc: &str,
        event: Option<&'static str>,
        f: F,
    ) -> Result<Self, BuildError> {
        let (lower, upper) = bounds(lower, upper)?;
        let n = lower.len();
        let mut ports = Ports::new();
        let x = ports.input(sized_port("in", n, "signal x"));
        let y = ports.output(sized_port("out", n, out_doc), &[&x]);
        let limited = event.map(|e| ports.event(e));
        Ok(Limited {
            f,
            lower,
            upper,
            ports,
            x,
            y,
            limited,
        })
    }
}

impl<F: Fn(f64, f64, f64) -> f64 + Send> Block for Limited<F> {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.output_len(self.y).max(1);
        self.lower = fit(&self.lower, n);
        self.upper = fit(&self.upper, n);
        Ok(())
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let mut hit = false;
        for (i, (o, &x)) in out
            .vector(self.y)
            .iter_mut()
            .zip(inp.vector(self.x))
            .enumerate()
        {
            *o = (self.f)(x, self.lower[i], self.upper[i]);
            hit |= *o != x && !x.is_nan();
        }
        if let (true, Some(e)) = (hit, self.limited) {
            ev.raise(e);
        }
    }
}

/// `lower` and `upper` broadcast to one length, with lower_i ≤ upper_i (the error is reported at
/// `upper`, naming the element).
pub(crate) fn bounds(lower: Vec<f64>, upper: Vec<f64>) -> Result<(Vec<f64>, Vec<f64>), BuildError> {
    let (_, [lo, hi]) = broadcast([("lower", lower), ("upper", upper)])?;
    if let Some(i) = (0..lo.len()).find(|&i| lo[i] > hi[i]) {
        let at = if lo.len() > 1 {
            format!("[{i}]")
        } else {
            String::new()
        };
        return Err(BuildError::param(
            "upper",
            format!(
                "lower{at} = {} > upper{at} = {}: the lower bound must not exceed the upper one",
                lo[i], hi[i]
            ),
        ));
    }
    Ok((lo, hi))
}
