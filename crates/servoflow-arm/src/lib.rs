//! Serial-arm kinematics for servoflow: the robot part of an eye-in-hand arm plant (issue 14,
//! `arm.md`).
//!
//! Pure math on nalgebra, no rapier and no block: a plant block wraps it. Build an [`Arm`] once
//! (from a standard DH table or a URDF file, see [`Arm::load`]), then every tick call the
//! allocation-free methods: [`Arm::fmc`], [`Arm::eje`], [`resolved_rate`],
//! [`JointIbvs::rate`] and [`JointStepper::step`].
//!
//! Frames (arm.md §1): `f` the robot base (the world frame of arm pipelines), `e` the end-effector
//! flange, `c` the camera; `fMc(q) = fMe(q) · eMc`. Lengths in metres, angles in radians, joint
//! rates in rad/s, twists `(v, ω)` in m/s and rad/s.

mod chain;
mod description;
mod error;
mod ik;
mod rate;
mod step;
mod urdf;

pub use chain::{twist_transform, DhRow, RevoluteJoint, SerialChain, DOF};
pub use description::{Arm, JointLimits};
pub use error::ArmError;
pub use ik::{IkMethod, IkSolutions};
pub use rate::{resolved_rate, DampingPolicy, JointIbvs, RateReport};
pub use step::{JointStepper, LimitPolicy, StepEvent, StepReport};
pub use urdf::UrdfOptions;

/// Joint vector `q` (rad) or joint rates `q̇` (rad/s) of a 6-joint arm.
pub type Joints = nalgebra::Vector6<f64>;
