//! Nonlinear elements: `saturation`, `dead_zone`, `rate_limiter`, `quantizer`, `relay`,
//! `switch`, `lookup_table`.

pub mod dead_zone;
pub mod lookup_table;
pub mod quantizer;
pub mod rate_limiter;
pub mod relay;
pub mod saturation;
pub mod switch;

use crate::registry::BuildError;
use crate::std_blocks::sine::broadcast;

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
