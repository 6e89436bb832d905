//! `product`: out = a_i·b_i, element-wise.

use super::no_params::NoParams;
use crate::registry::BlockType;
use crate::std_blocks::util::Binary;

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "product",
        "Element-wise product: out = a·b, direct feedthrough.",
        |_: NoParams| Ok(Binary::new(|a: f64, b: f64| a * b, "a_i·b_i")),
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn is_element_wise() {
        let y =
            super::super::tests::binary(&super::block_type(), &[2.0, -3.0, 0.5], &[4.0, 2.0, 8.0]);
        assert_eq!(y, [8.0, -6.0, 4.0]);
    }
}
