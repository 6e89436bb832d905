//! Element-wise arithmetic and reductions: `product`, `divide`, `min`, `max`, `abs`, `sign`,
//! `norm`.

pub mod abs;
pub mod divide;
pub mod max;
pub mod min;
pub mod norm;
pub mod product;
pub mod sign;

use crate::registry::BlockType;
use crate::std_blocks::util::Binary;
use no_params::NoParams;

/// The element-wise `min` or `max` block: out_i = pick(a_i, b_i), NaN if either is NaN (where
/// `f64::min` and `f64::max` would return the other operand). `out_doc` says what the output is.
fn extremum(
    name: &'static str,
    doc: &'static str,
    pick: impl Fn(f64, f64) -> f64 + Copy + Send + Sync + 'static,
    out_doc: &'static str,
) -> BlockType {
    BlockType::of(name, doc, move |_: NoParams| {
        Ok(Binary::new(
            move |a: f64, b: f64| {
                if a.is_nan() || b.is_nan() {
                    f64::NAN
                } else {
                    pick(a, b)
                }
            },
            out_doc,
        ))
    })
}

/// The parameter struct of blocks without parameters.
pub(crate) mod no_params {
    use crate::params::{ParamSpec, ParamValues, Params};

    /// No parameters (the block's table holds only `type`).
    #[derive(Clone, Copy, Debug, Default)]
    pub(crate) struct NoParams;

    impl Params for NoParams {
        fn schema() -> Vec<ParamSpec> {
            Vec::new()
        }
        fn from_values(_: &ParamValues) -> Result<Self, String> {
            Ok(NoParams)
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    /// The output of a two-input block on `a` and `b` (one tick).
    pub(crate) fn binary(bt: &crate::registry::BlockType, a: &[f64], b: &[f64]) -> Vec<f64> {
        let mut h = harness(bt, "", 0.01, a.len());
        run(&mut h, &[vec![a.to_vec(), b.to_vec()]]).remove(0)
    }
}
