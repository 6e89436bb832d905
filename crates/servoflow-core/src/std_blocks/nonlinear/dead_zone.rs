//! `dead_zone`: zero inside [lower, upper], shifted identity outside.

use super::Limited;
use crate::params::FloatOrArray;
use crate::registry::BlockType;

crate::params! {
    /// Parameters of the `dead_zone` block; numbers are broadcast, arrays fix the length.
    pub struct DeadZoneParams {
        /// start of the dead zone (number or array)
        lower: FloatOrArray = FloatOrArray(vec![-0.5]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
        /// end of the dead zone (number or array, ≥ lower)
        upper: FloatOrArray = FloatOrArray(vec![0.5]), unit = "as in", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// Dead zone, element-wise: out = x − upper for x > upper, x − lower for x < lower, 0 inside
/// (as Simulink's Dead Zone: continuous, slope 1 outside). Direct feedthrough.
pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "dead_zone",
        "Dead zone: out = 0 for lower ≤ in ≤ upper, in − upper above, in − lower below; direct feedthrough.",
        |p: DeadZoneParams| {
            Limited::new(
                p.lower.0,
                p.upper.0,
                "x outside the dead zone",
                None,
                dead_zone,
            )
        },
    )
}

/// x − upper above the zone, x − lower below it, 0 inside (NaN stays NaN).
fn dead_zone(x: f64, lower: f64, upper: f64) -> f64 {
    if x > upper {
        x - upper
    } else if x < lower {
        x - lower
    } else if x.is_nan() {
        x
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run_scalar};

    #[test]
    fn zero_inside_shifted_outside() {
        let mut h = harness(&super::block_type(), "lower = -1\nupper = 2", 0.01, 1);
        let y = run_scalar(&mut h, &[-3.0, -1.0, 0.5, 2.0, 5.0]);
        assert_eq!(y, [-2.0, 0.0, 0.0, 0.0, 3.0]);
    }

    #[test]
    fn an_unbounded_zone_holds_the_infinities_at_zero() {
        // ±inf on a bound of the zone lies inside it: 0, not inf − inf.
        let mut h = harness(&super::block_type(), "lower = -inf\nupper = inf", 0.01, 1);
        let y = run_scalar(&mut h, &[f64::NEG_INFINITY, -1e308, 1e308, f64::INFINITY]);
        assert_eq!(y, [0.0; 4]);
    }
}
