//! # servoflow-ibvs
//!
//! The estimators and the controller of "Robotic Visual Servoing of Moving Targets" (Shahriari,
//! Fantasia, Flacco, Oriolo) as servoflow blocks, following the corrected equations of
//! `equations.md`. This crate knows nothing of rapier or images: it sees features, depths,
//! twists and flow sets.
//!
//! | block type | what | paper / spec |
//! |---|---|---|
//! | `ibvs_law` | ν = J_f†(f, Ẑ) K e + (v̂_P, 0) | eq. 5, §2 |
//! | `depth_observer` | nonlinear depth observer for a moving target | eqs. 6–8, §3 |
//! | `constant_depth` | Z̄ | §2 |
//! | `disturbance_observer` | v̂_⊥ = −J_v† h r | eqs. 9–10, §4 |
//! | `velocity_fusion` | v̂_P = v̂_⊥ + μ n from the FOE of de-rotated flows | eq. 11, §5–§7 |
#![warn(missing_docs)]
#![forbid(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it is also true for NaN, which must be
// rejected as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod constant_depth;
pub mod depth_observer;
pub mod disturbance_observer;
pub mod foe;
pub mod ibvs_law;
pub mod interaction;
pub mod metrics;
pub mod velocity_fusion;

pub use depth_observer::DepthObserver;
pub use disturbance_observer::DisturbanceObserver;
pub use foe::FoeMethod;
pub use ibvs_law::IbvsLaw;
pub use velocity_fusion::VelocityFusion;

use servoflow_core::Registry;

/// Registers this crate's block types and its metric preset (the `[metrics]` keys `error`,
/// `true_depth`, `depth_estimate`, `true_target_velocity`, `target_velocity_estimate`).
pub fn register(reg: &mut Registry) {
    reg.register_metric_preset(metrics::preset());
    reg.register(ibvs_law::block_type());
    reg.register(depth_observer::block_type());
    reg.register(constant_depth::block_type());
    reg.register(disturbance_observer::block_type());
    reg.register(velocity_fusion::block_type());
}
