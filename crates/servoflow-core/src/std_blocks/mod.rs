//! The standard block library, by family (docs/standard-library.md has one example per family):
//!
//! - basic: `constant`, `gain`, `sum`, `unit_delay`, `sine`;
//! - sources ([`sources`]): `step`, `ramp`, `pulse`, `clock`, `white_noise`;
//! - linear dynamics ([`linear`]): `integrator`, `derivative`, `transfer_function`,
//!   `state_space`, `low_pass_filter`, `transport_delay`, `pid`;
//! - nonlinear elements ([`nonlinear`]): `saturation`, `dead_zone`, `rate_limiter`, `quantizer`,
//!   `relay`, `switch`, `lookup_table`;
//! - math ([`math`]): `product`, `divide`, `min`, `max`, `abs`, `sign`, `norm`;
//! - routing ([`routing`]): `mux`, `demux`.
//!
//! Every block works element-wise on vectors of any length unless its doc says otherwise, and
//! declares its feedthrough exactly, so a loop closed through a block without feedthrough
//! (`integrator` with `euler`, `transfer_function` with `num[0] = 0`, `low_pass_filter` with
//! `zoh`, `transport_delay` with a delay > 0, `unit_delay`, `state_space` with D = 0) needs no
//! `[[loop]]` entry.

mod constant;
mod gain;
pub mod linear;
pub mod math;
pub mod nonlinear;
pub mod routing;
mod sine;
pub mod sources;
mod sum;
mod unit_delay;
pub(crate) mod util;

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
    for t in [
        sources::step::block_type(),
        sources::ramp::block_type(),
        sources::pulse::block_type(),
        sources::clock::block_type(),
        sources::white_noise::block_type(),
        linear::integrator::block_type(),
        linear::derivative::block_type(),
        linear::transfer_function::block_type(),
        linear::state_space::block_type(),
        linear::low_pass_filter::block_type(),
        linear::transport_delay::block_type(),
        linear::pid::block_type(),
        nonlinear::saturation::block_type(),
        nonlinear::dead_zone::block_type(),
        nonlinear::rate_limiter::block_type(),
        nonlinear::quantizer::block_type(),
        nonlinear::relay::block_type(),
        nonlinear::switch::block_type(),
        nonlinear::lookup_table::block_type(),
        math::product::block_type(),
        math::divide::block_type(),
        math::min::block_type(),
        math::max::block_type(),
        math::abs::block_type(),
        math::sign::block_type(),
        math::norm::block_type(),
        routing::mux::block_type(),
        routing::demux::block_type(),
    ] {
        reg.register(t);
    }
}
