//! `abs`: out = |in|, element-wise.

use super::no_params::NoParams;
use crate::registry::BlockType;
use crate::std_blocks::util::Unary;

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "abs",
        "Absolute value: out = |in| element-wise, direct feedthrough.",
        |_: NoParams| Ok(Unary::new(f64::abs, "|x|")),
    )
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn is_the_absolute_value() {
        let mut h = harness(&super::block_type(), "", 0.01, 1);
        assert_eq!(run_scalar(&mut h, &[-2.5, 0.0, 3.0]), [2.5, 0.0, 3.0]);
    }
}
