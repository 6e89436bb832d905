//! `max`: out = max(a_i, b_i), element-wise (NaN if either is NaN).

use crate::registry::BlockType;

pub(crate) fn block_type() -> BlockType {
    super::extremum(
        "max",
        "Element-wise maximum: out = max(a, b) (NaN if either is NaN), direct feedthrough.",
        f64::max,
        "max(a_i, b_i)",
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn is_element_wise_and_keeps_nan() {
        let bt = super::block_type();
        let y = super::super::tests::binary(&bt, &[2.0, -3.0, 1.0], &[4.0, -5.0, 1.0]);
        assert_eq!(y, [4.0, -3.0, 1.0]);
        assert!(super::super::tests::binary(&bt, &[f64::NAN], &[1.0])[0].is_nan());
    }
}
