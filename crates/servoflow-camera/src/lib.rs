//! # servoflow-camera
//!
//! The image chain of the paper's experiment: render the target card, track the dot, compute
//! the optical flow of the target's neighbourhood.
#![warn(missing_docs)]

use servoflow_core::Registry;

/// Registers this crate's block types.
pub fn register(reg: &mut Registry) {
    let _ = reg;
}
