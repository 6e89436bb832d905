//! Shared test helpers: the ViSP arm tutorial set-up (arm.md §2, multipoint.md §3).
#![allow(dead_code)]

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{DMatrix, DVector, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use servoflow_arm::Joints;

/// ViSP's 6-number pose: translation (m) + theta-u (rad).
pub fn pose_tu(t: [f64; 3], tu: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(tu)),
    )
}

/// fMo of arm.md §2: translation (0.40, 0, −0.15), rotation Rx(−π)·Ry(0)·Rz(π/2).
pub fn f_m_o() -> Isometry3<f64> {
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -PI)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.0)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2);
    Isometry3::from_parts(Translation3::new(0.40, 0.0, -0.15), r)
}

/// Initial cMo of multipoint.md §3.
pub fn c_m_o0() -> Isometry3<f64> {
    let d = PI / 180.0;
    pose_tu([0.15, -0.1, 1.0], [10.0 * d, -10.0 * d, 50.0 * d])
}

/// Desired cdMo: translation (0, 0, 0.75), no rotation.
pub fn cd_m_o() -> Isometry3<f64> {
    pose_tu([0.0, 0.0, 0.75], [0.0; 3])
}

/// The four target points (target frame, m), in ViSP's order.
pub fn points() -> [Point3<f64>; 4] {
    [
        Point3::new(-0.1, -0.1, 0.0),
        Point3::new(0.1, -0.1, 0.0),
        Point3::new(0.1, 0.1, 0.0),
        Point3::new(-0.1, 0.1, 0.0),
    ]
}

/// Normalized features s (8) and depths Z (4) of the points seen from `c_m_o`.
pub fn features(c_m_o: &Isometry3<f64>) -> (DVector<f64>, [f64; 4]) {
    let mut s = DVector::zeros(8);
    let mut z = [0.0; 4];
    for (i, p) in points().iter().enumerate() {
        let c = c_m_o * p;
        s[2 * i] = c.x / c.z;
        s[2 * i + 1] = c.y / c.z;
        z[i] = c.z;
    }
    (s, z)
}

/// The stacked point interaction matrix (multipoint.md §2) in normalized coordinates, ViSP's sign
/// convention (ṡ = L ν): rows (−1/Z, 0, x/Z, xy, −(1+x²), y) and (0, −1/Z, y/Z, 1+y², −xy, −x).
pub fn interaction(s: &DVector<f64>, z: &[f64; 4]) -> DMatrix<f64> {
    let mut l = DMatrix::zeros(8, 6);
    for i in 0..4 {
        let (x, y, zi) = (s[2 * i], s[2 * i + 1], z[i]);
        let rx = [-1.0 / zi, 0.0, x / zi, x * y, -(1.0 + x * x), y];
        let ry = [0.0, -1.0 / zi, y / zi, 1.0 + y * y, -x * y, -x];
        for k in 0..6 {
            l[(2 * i, k)] = rx[k];
            l[(2 * i + 1, k)] = ry[k];
        }
    }
    l
}

/// Degrees → radians for a joint vector.
pub fn deg(v: [f64; 6]) -> Joints {
    Joints::from_fn(|i, _| v[i].to_radians())
}

/// Deterministic pseudo-random joints within ±`span` rad (xorshift).
pub fn random_joints(state: &mut u64, span: f64) -> Joints {
    Joints::from_fn(|_, _| {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        let u = (*state >> 11) as f64 / (1u64 << 53) as f64;
        span * (2.0 * u - 1.0)
    })
}
