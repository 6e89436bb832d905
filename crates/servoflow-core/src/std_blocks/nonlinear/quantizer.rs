//! `quantizer`: out = q·round(in/q).

use crate::registry::BlockType;
use crate::std_blocks::util::Unary;

crate::params! {
    /// Parameters of `quantizer`.
    pub struct QuantizerParams {
        /// quantization interval q
        interval: f64 = 1.0, unit = "as in", gt = 0.0;
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "quantizer",
        "Quantizer: out = interval·round(in/interval) element-wise (halves away from zero), direct feedthrough.",
        |p: QuantizerParams| {
            let q = p.interval;
            Ok(Unary::new(
                move |x: f64| q * (x / q).round(),
                "x rounded to a multiple of interval",
            ))
        },
    )
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn rounds_to_the_nearest_multiple() {
        let mut h = harness(&super::block_type(), "interval = 0.5", 0.01, 1);
        assert_eq!(
            run_scalar(&mut h, &[0.2, 0.3, -0.74, 1.26]),
            [0.0, 0.5, -0.5, 1.5]
        );
    }
}
