//! Sources: signals that are a function of time t = k·dt alone (`step`, `ramp`, `pulse`,
//! `clock`) or of a seeded generator (`white_noise`).

pub mod clock;
pub mod pulse;
pub mod ramp;
pub mod step;
pub mod white_noise;

/// Half a nanotick: a time compared with a switching instant counts as reached when it is within
/// 1e-9·dt of it, so `time = 0.05` switches at k = 5 when dt = 0.01 although 5·0.01 ≠ 0.05 in f64.
pub(crate) fn reached(t: f64, at: f64, dt: f64) -> bool {
    t + 1e-9 * dt >= at
}
