//! `max`: out = max(a_i, b_i), element-wise (NaN if either is NaN).

use super::no_params::NoParams;
use crate::registry::BlockType;
use crate::std_blocks::util::Binary;

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "max",
        "Element-wise maximum: out = max(a, b) (NaN if either is NaN), direct feedthrough.",
        |_: NoParams| {
            Ok(Binary::new(
                |a: f64, b: f64| {
                    if a.is_nan() || b.is_nan() {
                        f64::NAN
                    } else {
                        a.max(b)
                    }
                },
                "max(a_i, b_i)",
            ))
        },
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
