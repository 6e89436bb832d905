//! `saturation`: out = clamp(in, lower, upper), element-wise.

use super::Limited;
use crate::params::FloatOrArray;
use crate::registry::BlockType;

crate::params! {
    /// Parameters of the `saturation` block; numbers are broadcast, arrays fix the length.
    pub struct SaturationParams {
        /// lower limit (number or array)
        lower: FloatOrArray = FloatOrArray(vec![-1.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
        /// upper limit (number or array, ≥ lower)
        upper: FloatOrArray = FloatOrArray(vec![1.0]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// Saturation: out_i = min(max(in_i, lower_i), upper_i) (NaN stays NaN). Direct feedthrough; the
/// event `saturated` is raised on ticks where an element was limited.
pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "saturation",
        "Saturation: out = clamp(in, lower, upper) element-wise (numbers broadcast), direct feedthrough.",
        |p: SaturationParams| {
            Limited::new(
                p.lower.0,
                p.upper.0,
                "x clamped to [lower, upper]",
                Some("saturated"),
                f64::clamp,
            )
        },
    )
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run};

    #[test]
    fn clamps_each_element_to_its_limits() {
        let mut h = harness(&super::block_type(), "lower = [-1, 0]\nupper = 2", 0.01, 1);
        let ys = run(&mut h, &[vec![vec![-3.0, -3.0]], vec![vec![1.5, 5.0]]]);
        assert_eq!(ys, [vec![-1.0, 0.0], vec![1.5, 2.0]]);
    }

    #[test]
    fn lower_above_upper_names_the_element() {
        let e = build(&super::block_type(), "lower = [0, 3]\nupper = [1, 2]")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("upper"));
        assert!(
            e.message.contains("lower[1] = 3 > upper[1] = 2"),
            "{}",
            e.message
        );
    }
}
