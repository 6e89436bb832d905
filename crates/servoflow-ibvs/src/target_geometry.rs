//! Target geometry as data (`multipoint.md` §1–2): N points in the target frame, poses as
//! translation + theta-u, and the desired features of a desired pose.

use nalgebra::{UnitQuaternion, Vector3};
use servoflow_core::BuildError;

/// Reads `points` (N rows of [x, y, z], m, target frame), checking N ≥ 1 and 3 finite numbers a row.
pub fn read_points(param: &str, rows: &[Vec<f64>]) -> Result<Vec<Vector3<f64>>, BuildError> {
    if rows.is_empty() {
        return Err(BuildError::param(
            param,
            "needs at least one point [x, y, z]",
        ));
    }
    rows.iter()
        .enumerate()
        .map(|(i, r)| match r.as_slice() {
            [x, y, z] => Ok(Vector3::new(*x, *y, *z)),
            _ => Err(BuildError::param(
                param,
                format!("point {i} must be [x, y, z] (m), got {} numbers", r.len()),
            )),
        })
        .collect()
}

/// A pose [tx, ty, tz, θux, θuy, θuz] (m, rad; theta-u as ViSP's 6-number `vpHomogeneousMatrix`)
/// as (rotation, translation).
pub fn read_pose(
    param: &str,
    a: &[f64],
) -> Result<(UnitQuaternion<f64>, Vector3<f64>), BuildError> {
    if a.len() != 6 {
        return Err(BuildError::param(
            param,
            format!(
                "must be [tx, ty, tz, θux, θuy, θuz] (m, rad), got {} numbers",
                a.len()
            ),
        ));
    }
    Ok((
        UnitQuaternion::from_scaled_axis(Vector3::new(a[3], a[4], a[5])),
        Vector3::new(a[0], a[1], a[2]),
    ))
}

/// Desired features and depths of `points` seen from the desired pose cdMo (§2):
/// f_d,i = λ (X_i/Z_i, Y_i/Z_i), Z_d,i = Z_i with cdP_i = cdRo oP_i + cdto. Error if a point is
/// not in front of the camera.
pub fn desired_from_pose(
    pose: &(UnitQuaternion<f64>, Vector3<f64>),
    points: &[Vector3<f64>],
    lambda: f64,
) -> Result<(Vec<f64>, Vec<f64>), BuildError> {
    let r = pose.0.to_rotation_matrix().into_inner();
    let mut f = Vec::with_capacity(2 * points.len());
    let mut z = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        let c = r * p + pose.1;
        if !(c.z > 0.0) {
            return Err(BuildError::param(
                "desired_pose",
                format!(
                    "point {i} is not in front of the camera at the desired pose (Z = {})",
                    c.z
                ),
            ));
        }
        f.push(lambda * c.x / c.z);
        f.push(lambda * c.y / c.z);
        z.push(c.z);
    }
    Ok((f, z))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tutorial_desired_pose_gives_the_centred_square() {
        let pts = read_points(
            "points",
            &[
                vec![-0.1, -0.1, 0.0],
                vec![0.1, -0.1, 0.0],
                vec![0.1, 0.1, 0.0],
                vec![-0.1, 0.1, 0.0],
            ],
        )
        .unwrap();
        let pose = read_pose("desired_pose", &[0.0, 0.0, 0.75, 0.0, 0.0, 0.0]).unwrap();
        let (f, z) = desired_from_pose(&pose, &pts, 800.0).unwrap();
        let s = 800.0 * 0.1 / 0.75;
        assert_eq!(z, vec![0.75; 4]);
        let want = [-s, -s, s, -s, s, s, -s, s];
        assert!(f.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-12));
        assert!(read_points("points", &[vec![0.0, 1.0]]).is_err());
        assert!(read_pose("p", &[0.0; 5]).is_err());
    }
}
