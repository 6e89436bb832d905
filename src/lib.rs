//! # servoflow
//!
//! Image-based visual servoing of moving targets as TOML block diagrams: the library behind the
//! `servoflow` binary. [`registry`] holds every block type shipped with servoflow; [`cli::main_with`]
//! runs the full command line over any registry, so a downstream crate can add its own blocks and
//! ship its own binary without editing servoflow.
#![warn(missing_docs)]
#![forbid(unsafe_code)]

pub mod ablate;
pub mod bench;
pub mod cli;
pub mod describe;
pub mod fused;
pub mod fused_guarded;
pub mod plot;
pub mod run;
pub mod study;

pub use servoflow_core as core;

use servoflow_core::Registry;

/// A registry with every block type that ships with servoflow.
pub fn registry() -> Registry {
    let mut r = Registry::new();
    servoflow_core::std_blocks::register(&mut r);
    servoflow_ibvs::register(&mut r);
    servoflow_plant::register(&mut r);
    servoflow_camera::register(&mut r);
    servoflow_arm_plant::register(&mut r);
    r
}
