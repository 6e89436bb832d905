//! Signal routing: `mux` (concatenate vectors) and `demux` (split a vector).

pub mod demux;
pub mod mux;

use crate::registry::BuildError;

/// Most parts a `mux` or `demux` may have.
pub const MAX_PARTS: usize = 256;

/// `sizes` as whole part lengths ≥ 1 whose sum is within the vector limit.
pub(crate) fn part_sizes(sizes: &[f64]) -> Result<Vec<usize>, BuildError> {
    if sizes.is_empty() {
        return Err(BuildError::param("sizes", "needs at least one part"));
    }
    if let Some((i, s)) = sizes.iter().enumerate().find(|(_, s)| s.fract() != 0.0) {
        return Err(BuildError::param(
            "sizes",
            format!("element {i} must be a whole number, got {s}"),
        ));
    }
    let total: f64 = sizes.iter().sum();
    if total > crate::limits::MAX_VECTOR_LEN as f64 {
        return Err(BuildError::param(
            "sizes",
            format!(
                "the parts add up to {total} elements, more than the vector limit of {}",
                crate::limits::MAX_VECTOR_LEN
            ),
        ));
    }
    Ok(sizes.iter().map(|s| *s as usize).collect())
}
