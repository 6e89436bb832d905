//! Rigid motions in f64: the pose of a body and the exact SE(3) exponential of a body twist
//! (`equations.md` §1, "Discrete plant": T_{k+1} = T_k · exp(dt [ν]^)).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A pose (rotation, translation) of a body in the world frame: x_world = R x_body + p. Units: m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Orientation.
    pub rotation: UnitQuaternion<f64>,
    /// Position, m.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The identity pose.
    pub fn identity() -> Self {
        Pose {
            rotation: UnitQuaternion::identity(),
            translation: Vector3::zeros(),
        }
    }
    /// Composes self · other.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }
    /// The pose as [x, y, z, qw, qx, qy, qz].
    pub fn to_array(&self) -> [f64; 7] {
        let q = self.rotation.quaternion();
        [
            self.translation.x,
            self.translation.y,
            self.translation.z,
            q.w,
            q.i,
            q.j,
            q.k,
        ]
    }
    /// Reads [x, y, z, qw, qx, qy, qz] (the quaternion is normalised).
    pub fn from_slice(a: &[f64]) -> Pose {
        let q = nalgebra::Quaternion::new(a[3], a[4], a[5], a[6]);
        Pose {
            rotation: UnitQuaternion::from_quaternion(q),
            translation: Vector3::new(a[0], a[1], a[2]),
        }
    }
    /// A world point expressed in this body's frame: Rᵀ (x − p).
    pub fn to_local(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation
            .inverse_transform_vector(&(x - self.translation))
    }

    /// The world-to-body transform as a matrix pair (Rᵀ, p), for mapping many points at the cost
    /// of one quaternion-to-matrix conversion: x_body = Rᵀ (x − p).
    pub fn inverse_matrix(&self) -> (Matrix3<f64>, Vector3<f64>) {
        (
            self.rotation.to_rotation_matrix().into_inner().transpose(),
            self.translation,
        )
    }
}

fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// a(θ) = (1 − cos θ)/θ² = ½ (sin(θ/2)/(θ/2))² (no cancellation; ½ at θ = 0).
fn exp_coefficient_a(th: f64) -> f64 {
    if th > 0.0 {
        let s = (0.5 * th).sin() / (0.5 * th);
        0.5 * s * s
    } else {
        0.5
    }
}

/// b(θ) = (θ − sin θ)/θ³: below θ = 0.5 its series Σ (−θ²)^k/(2k + 3)! to k = 5 (the first term
/// left out, θ¹²/15!, is below 2e-16), above it the direct form (its cancellation costs about
/// 6ε/θ² ≤ 6e-15 relative).
fn exp_coefficient_b(th: f64) -> f64 {
    if th < 0.5 {
        let t2 = th * th;
        1.0 / 6.0
            - t2 * (1.0 / 120.0
                - t2 * (1.0 / 5040.0
                    - t2 * (1.0 / 362_880.0 - t2 * (1.0 / 39_916_800.0 - t2 / 6_227_020_800.0))))
    } else {
        (th - th.sin()) / (th * th * th)
    }
}

/// exp(dt [ν]^) for a body twist ν = (v, ω) (m/s, rad/s): the exact motion over dt of a body
/// moving with constant body-frame twist.
pub fn exp_twist(v: &Vector3<f64>, w: &Vector3<f64>, dt: f64) -> Pose {
    let phi = w * dt;
    let th = phi.norm();
    let rotation = UnitQuaternion::from_scaled_axis(phi);
    let k = skew(&phi);
    // V = I + a K + b K², a = (1 − cos θ)/θ², b = (θ − sin θ)/θ³, both without the cancellation
    // of their direct forms (which costs ~ε/θ² relative: 2e-4 in a at θ = 1e-6).
    let (a, b) = (exp_coefficient_a(th), exp_coefficient_b(th));
    let vmat = Matrix3::identity() + a * k + b * k * k;
    Pose {
        rotation,
        translation: vmat * (v * dt),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_of_pure_translation_is_a_translation() {
        let p = exp_twist(&Vector3::new(1.0, 2.0, 3.0), &Vector3::zeros(), 0.5);
        assert!((p.translation - Vector3::new(0.5, 1.0, 1.5)).norm() < 1e-15);
    }

    #[test]
    fn exponential_composes_over_substeps() {
        // exp(2h ν) = exp(h ν)·exp(h ν) for a constant twist.
        let (v, w) = (Vector3::new(0.1, -0.2, 0.05), Vector3::new(0.3, 0.1, -0.4));
        let one = exp_twist(&v, &w, 0.2);
        let half = exp_twist(&v, &w, 0.1);
        let two = half.compose(&half);
        assert!((one.translation - two.translation).norm() < 1e-14);
        assert!(one.rotation.angle_to(&two.rotation) < 1e-14);
    }

    #[test]
    fn small_angle_series_matches_closed_form() {
        let (v, w) = (
            Vector3::new(0.1, -0.2, 0.05),
            Vector3::new(3e-7, 1e-7, -2e-7),
        );
        let p = exp_twist(&v, &w, 1.0);
        let th = w.norm();
        let k = skew(&w);
        let vm = Matrix3::identity()
            + (1.0 - th.cos()) / (th * th) * k
            + (th - th.sin()) / th.powi(3) * k * k;
        assert!((p.translation - vm * v).norm() < 1e-9);
    }
}
