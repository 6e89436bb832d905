//! The standard library blocks every block-diagram tool has: `constant`, `gain`, `sum`,
//! `unit_delay`, `sine`.

mod constant;
mod gain;
mod sine;
mod sum;
mod unit_delay;

pub use constant::Constant;
pub use gain::Gain;
pub use sine::Sine;
pub use sum::Sum;
pub use unit_delay::UnitDelay;

use crate::registry::Registry;

/// Registers the standard blocks.
pub fn register(reg: &mut Registry) {
    reg.register(constant::block_type());
    reg.register(gain::block_type());
    reg.register(sum::block_type());
    reg.register(unit_delay::block_type());
    reg.register(sine::block_type());
}
