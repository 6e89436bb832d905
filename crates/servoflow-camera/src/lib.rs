//! # servoflow-camera
//!
//! The image chain of the paper's experiment: render the target card ([`software_camera`]), track
//! the dot ([`dot_tracker`]), compute the optical flow of the target's neighbourhood
//! ([`optical_flow`], OpenCV pyramidal Lucas–Kanade).
//!
//! ## Pixel convention (all three blocks)
//! Image pixel `(column c, row r)` has its **centre** at the integer coordinates `(c, r)` (OpenCV's
//! convention). Centred pixel coordinates, the ones every port carries, are
//! `f = (c − c_x, r − c_y)` with the principal point `c_x = W/2`, `c_y = H/2` (for 640×480: the
//! centre of pixel (320, 240)). So a point at `f = λ (X/Z, Y/Z)` is drawn centred on the
//! fractional pixel position `(f_u + W/2, f_v + H/2)`; the visible range is `f_u ∈ [−W/2, W/2 − 1]`.
#![warn(missing_docs)]

pub mod dot_tracker;
pub mod geometry;
pub mod optical_flow;
mod rng;
pub mod software_camera;
#[cfg(test)]
mod tests;

use servoflow_core::Registry;

/// Registers this crate's block types.
pub fn register(reg: &mut Registry) {
    reg.register(software_camera::block_type());
    reg.register(dot_tracker::block_type());
    reg.register(optical_flow::block_type());
}
