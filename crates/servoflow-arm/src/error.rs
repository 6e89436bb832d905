//! Errors of robot descriptions and kinematic requests.

use std::path::PathBuf;

/// What went wrong while loading a robot description or solving a kinematic request.
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    /// A description file could not be read.
    #[error("{path}: cannot read the robot description: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A TOML robot description is malformed (message names the key to fix).
    #[error("{path}: {message}")]
    Toml {
        /// The file (or `<builtin NAME>`).
        path: String,
        /// What to change.
        message: String,
    },
    /// A URDF file could not be parsed or does not describe a supported chain.
    #[error("URDF {path}: {message}")]
    Urdf {
        /// The file (or `<string>`).
        path: String,
        /// What to change.
        message: String,
    },
    /// A robot name resolved to no file.
    #[error("unknown robot `{name}`: not a file, and no {name}.toml or {name}.urdf in {searched}; built-in robots: viper850")]
    NotFound {
        /// The requested name.
        name: String,
        /// The directories searched, comma separated.
        searched: String,
    },
    /// A description is well-formed but inconsistent (limits, joint count, ...).
    #[error("robot `{robot}`: {message}")]
    Invalid {
        /// The robot's name.
        robot: String,
        /// What to change.
        message: String,
    },
    /// Inverse kinematics found no solution within the joint limits.
    #[error("robot `{robot}`: the requested camera pose is out of reach ({message})")]
    Unreachable {
        /// The robot's name.
        robot: String,
        /// Why (no solution at all, or none within the joint limits).
        message: String,
    },
}
