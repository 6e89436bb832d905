//! # servoflow-arm-plant
//!
//! The arm as a plant of the block diagram (issue 14, `arm.md`): [`arm_plant`] wraps the
//! kinematics of `servoflow-arm` (FK, eJe, IK for the initial joints, joint stepping with speed
//! scaling and limit policies) around a rapier3d world whose links are kinematic colliders, and
//! [`resolved_rate`] turns a camera twist into joint rates, `q̇ = (cVe eJe)⁺ ν`, damped near
//! singularities. Like `servoflow-plant`, it knows nothing of estimators.
#![warn(missing_docs)]
#![forbid(unsafe_code)]
// `!(x < y)` is deliberate: unlike `x >= y` it is also true for NaN, which must be rejected too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod arm_plant;
mod links;
pub mod resolved_rate;
mod robot;

pub use robot::build_arm;

use servoflow_core::Registry;

/// Registers this crate's block types (`arm_plant`, `resolved_rate`).
pub fn register(reg: &mut Registry) {
    reg.register(arm_plant::block_type());
    reg.register(resolved_rate::block_type());
}
