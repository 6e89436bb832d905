//! Plane-to-image geometry of the target card: the homography between the card's own x-y plane
//! (metres, origin at the target point P) and centred pixels (px), from the plant's poses.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

/// Reads a pose `[x, y, z (m), qw, qx, qy, qz]` (the quaternion is normalised).
pub fn pose(a: &[f64]) -> (UnitQuaternion<f64>, Vector3<f64>) {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(a[3], a[4], a[5], a[6]));
    (q, Vector3::new(a[0], a[1], a[2]))
}

/// The homography `H` (3×3) with `(f_u, f_v, 1) ∝ H (a, b, 1)`: card point `(a, b)` (m, in the
/// target body's x-y plane, origin at P) to centred pixels (px), for camera and target poses in the
/// world (`[x, y, z, qw, qx, qy, qz]`) and the focal length λ (px). Row 2 of `H (a, b, 1)` is the
/// point's depth Z in the camera frame (m).
pub fn card_homography(camera_pose: &[f64], target_pose: &[f64], focal_px: f64) -> Matrix3<f64> {
    let (rc, pc) = pose(camera_pose);
    let (rt, pt) = pose(target_pose);
    let ex = rc.inverse_transform_vector(&(rt * Vector3::x()));
    let ey = rc.inverse_transform_vector(&(rt * Vector3::y()));
    let o = rc.inverse_transform_vector(&(pt - pc));
    let m = Matrix3::from_columns(&[ex, ey, o]);
    Matrix3::from_diagonal(&Vector3::new(focal_px, focal_px, 1.0)) * m
}

/// Projects card point `(a, b)` (m) with `h` to centred pixels (px), or `None` behind the camera.
pub fn project(h: &Matrix3<f64>, a: f64, b: f64) -> Option<[f64; 2]> {
    let p = h * Vector3::new(a, b, 1.0);
    (p.z > 1e-9).then(|| [p.x / p.z, p.y / p.z])
}

/// The card point (m) seen at centred pixel `f` (px) through `h`, or `None` if `h` is singular or
/// the ray misses the card's front.
pub fn unproject(h: &Matrix3<f64>, f: [f64; 2]) -> Option<[f64; 2]> {
    let hi = h.try_inverse()?;
    let q = hi * Vector3::new(f[0], f[1], 1.0);
    (q.z.abs() > 1e-15).then(|| [q.x / q.z, q.y / q.z])
}

/// The exact image motion of the card point seen at `f_prev` (centred px) under homography
/// `h_prev`, to where it is seen under `h_cur`: the ground truth for a Lucas–Kanade track.
pub fn exact_flow(
    h_prev: &Matrix3<f64>,
    h_cur: &Matrix3<f64>,
    f_prev: [f64; 2],
) -> Option<[f64; 2]> {
    let c = unproject(h_prev, f_prev)?;
    project(h_cur, c[0], c[1])
}
