//! # servoflow-plant
//!
//! The plant of the block diagram: a rapier3d kinematic world with an eye-in-hand camera and a
//! moving target ([`kinematic_plant`]), target trajectories ([`trajectory`]), the exact SE(3)
//! exponential ([`se3`]) and the ideal pinhole camera of the geometric mode ([`ideal_camera`]).
//! It knows nothing of estimators: it takes a twist and gives poses, ground truth and projections.
#![warn(missing_docs)]
#![forbid(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it is also true for NaN, which must be
// rejected as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod ideal_camera;
pub mod kinematic_plant;
pub mod se3;
pub mod trajectory;
pub mod twist_saturation;

use servoflow_core::Registry;

/// Registers this crate's block types.
pub fn register(reg: &mut Registry) {
    reg.register(kinematic_plant::block_type());
    reg.register(ideal_camera::block_type());
    reg.register(twist_saturation::block_type());
}
