//! Linear dynamics (and the PID, linear up to its output limits): `integrator`, `derivative`,
//! `transfer_function`, `state_space`, `low_pass_filter`, `transport_delay`, `pid`.

pub mod derivative;
pub mod integrator;
pub mod low_pass_filter;
pub mod pid;
pub mod state_space;
pub mod transfer_function;
pub mod transport_delay;

use crate::registry::BuildError;

/// Checks optional limits `lower ≤ upper`; the error is reported at `upper`.
pub(crate) fn limits(lower: Option<f64>, upper: Option<f64>) -> Result<(f64, f64), BuildError> {
    let (lo, hi) = (
        lower.unwrap_or(f64::NEG_INFINITY),
        upper.unwrap_or(f64::INFINITY),
    );
    if lo > hi {
        return Err(BuildError::param(
            "upper",
            format!("lower = {lo} > upper = {hi}: the lower limit must not exceed the upper one"),
        ));
    }
    Ok((lo, hi))
}
