//! `sign`: out = sgn(in) ∈ {−1, 0, 1}, element-wise.

use super::no_params::NoParams;
use crate::registry::BlockType;
use crate::std_blocks::util::Unary;

/// sgn(x): −1, 0 or 1 (NaN stays NaN; unlike `f64::signum`, sgn(0) = 0).
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x * 0.0
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "sign",
        "Sign: out = −1, 0 or 1 as in < 0, = 0, > 0 (element-wise), direct feedthrough.",
        |_: NoParams| Ok(Unary::new(sgn, "sgn(x)")),
    )
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn is_minus_one_zero_or_one() {
        let mut h = harness(&super::block_type(), "", 0.01, 1);
        assert_eq!(run_scalar(&mut h, &[-2.5, 0.0, 3.0]), [-1.0, 0.0, 1.0]);
    }
}
