//! The point-feature interaction matrix (eq. 2, `equations.md` §1) and its pseudo-inverses.
//!
//! Centred pixel coordinates f = (f_u, f_v) = λ (X/Z, Y/Z); λ in px, Z in m; the camera twist
//! ν = (v, ω) in m/s and rad/s, expressed in the camera frame.

use nalgebra::{Matrix2, Matrix2x3, Matrix2x6, Matrix3x2, Matrix6x2, Vector2, Vector3, Vector6};

/// The interaction matrix J_f(f, Z) of a point feature (eq. 2): ḟ = J_f ν for a static point.
/// Units: rows in px/s per (m/s) for the first three columns, px/s per rad/s for the last three.
pub fn interaction_matrix(f: &Vector2<f64>, z: f64, lambda: f64) -> Matrix2x6<f64> {
    let (u, v) = (f.x, f.y);
    Matrix2x6::new(
        -lambda / z,
        0.0,
        u / z,
        u * v / lambda,
        -(lambda + u * u / lambda),
        v,
        0.0,
        -lambda / z,
        v / z,
        lambda + v * v / lambda,
        -u * v / lambda,
        -u,
    )
}

/// A(f) = [[−λ, 0, f_u], [0, −λ, f_v]], so that J_v(f, Z) = A(f)/Z (§1).
pub fn a_matrix(f: &Vector2<f64>, lambda: f64) -> Matrix2x3<f64> {
    Matrix2x3::new(-lambda, 0.0, f.x, 0.0, -lambda, f.y)
}

/// The translational block J_v(f, Z) = A(f)/Z (first three columns of J_f).
pub fn translational_jacobian(f: &Vector2<f64>, z: f64, lambda: f64) -> Matrix2x3<f64> {
    a_matrix(f, lambda) / z
}

/// The rotational block J_ω(f) (last three columns of J_f; independent of Z).
pub fn rotational_jacobian(f: &Vector2<f64>, lambda: f64) -> Matrix2x3<f64> {
    let (u, v) = (f.x, f.y);
    Matrix2x3::new(
        u * v / lambda,
        -(lambda + u * u / lambda),
        v,
        lambda + v * v / lambda,
        -u * v / lambda,
        -u,
    )
}

/// Unit vector along the projection ray of f, n = (f_u, f_v, λ)/‖·‖: the null space of J_v.
pub fn ray(f: &Vector2<f64>, lambda: f64) -> Vector3<f64> {
    Vector3::new(f.x, f.y, lambda).normalize()
}

/// Closed-form inverse of a 2×2 matrix; `None` when singular or not finite.
pub fn inverse_2x2(m: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    Some(Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det)
}

/// Pseudo-inverse J† = Jᵀ(JJᵀ)⁻¹ of a single point's 2×6 interaction matrix, closed form (§1).
/// J has full row rank for every finite f and Z in (0, ∞); `None` only for non-finite input.
pub fn pinv_point(j: &Matrix2x6<f64>) -> Option<Matrix6x2<f64>> {
    let jjt = j * j.transpose();
    Some(j.transpose() * inverse_2x2(&jjt)?)
}

/// Minimum-norm solution of J_v(f, Z) v = b: v = J_v† b = Z Aᵀ(AAᵀ)⁻¹ b (orthogonal to the ray).
pub fn translational_pinv(f: &Vector2<f64>, z: f64, lambda: f64) -> Option<Matrix3x2<f64>> {
    let a = a_matrix(f, lambda);
    Some(a.transpose() * inverse_2x2(&(a * a.transpose()))? * z)
}

/// Damped pseudo-inverse Jᵀ(JJᵀ + ε²I)⁻¹ for a stacked n-point interaction matrix (2n × 6), for
/// multi-point extensions where J may lose rank (§10). Allocates: use it at set-up or off the hot loop.
pub fn damped_pinv(j: &nalgebra::DMatrix<f64>, eps: f64) -> Option<nalgebra::DMatrix<f64>> {
    let n = j.nrows();
    let m = j * j.transpose() + nalgebra::DMatrix::<f64>::identity(n, n) * (eps * eps);
    Some(j.transpose() * m.try_inverse()?)
}

/// The IBVS command of eq. 5: ν = J_f†(f, Ẑ) K e + (v̂_P, 0). `gain` is K = diag(k_u, k_v) in 1/s.
pub fn ibvs_command(
    f: &Vector2<f64>,
    e: &Vector2<f64>,
    z: f64,
    lambda: f64,
    gain: &Vector2<f64>,
    comp: &Vector3<f64>,
) -> Option<Vector6<f64>> {
    let j = interaction_matrix(f, z, lambda);
    let ke = Vector2::new(gain.x * e.x, gain.y * e.y);
    let mut nu = pinv_point(&j)? * ke;
    nu[0] += comp.x;
    nu[1] += comp.y;
    nu[2] += comp.z;
    Some(nu)
}

/// The stacked interaction matrix J(f, Z) of N points (`multipoint.md` §2), 2N × 6, row-major into
/// `out` (length ≥ 12N): rows 2i, 2i+1 are J_f(f_i, Z_i) of eq. 2. `f` = (f_u,1, f_v,1, …) in px,
/// `z` = (Z_1 … Z_N) in m.
pub fn stacked_interaction(f: &[f64], z: &[f64], lambda: f64, out: &mut [f64]) {
    for (i, zi) in z.iter().enumerate() {
        let j = interaction_matrix(&Vector2::new(f[2 * i], f[2 * i + 1]), *zi, lambda);
        for r in 0..2 {
            for c in 0..6 {
                out[(2 * i + r) * 6 + c] = j[(r, c)];
            }
        }
    }
}

/// The stacked translational block J_v(f, Z) (2N × 3, row-major into `out`, length ≥ 6N).
pub fn stacked_translational(f: &[f64], z: &[f64], lambda: f64, out: &mut [f64]) {
    for (i, zi) in z.iter().enumerate() {
        let (u, v) = (f[2 * i], f[2 * i + 1]);
        let row = &mut out[6 * i..6 * i + 6];
        row.copy_from_slice(&[-lambda / zi, 0.0, u / zi, 0.0, -lambda / zi, v / zi]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: f64 = 800.0;

    #[test]
    fn translational_jacobian_annihilates_the_ray() {
        // J_v n = 0 (§1): the along-ray velocity is invisible to one point.
        for f in [
            Vector2::new(0.0, 0.0),
            Vector2::new(120.0, -75.0),
            Vector2::new(-300.0, 230.0),
        ] {
            let jv = translational_jacobian(&f, 1.3, L);
            assert!((jv * ray(&f, L)).norm() < 1e-12);
        }
    }

    #[test]
    fn a_aat_determinant_matches_closed_form() {
        let f = Vector2::new(37.0, -91.0);
        let a = a_matrix(&f, L);
        let det = (a * a.transpose()).determinant();
        let want = L * L * (L * L + f.norm_squared());
        assert!((det - want).abs() / want < 1e-12);
    }

    #[test]
    fn pinv_is_a_right_inverse() {
        let f = Vector2::new(150.0, 40.0);
        let j = interaction_matrix(&f, 0.9, L);
        let p = pinv_point(&j).unwrap();
        assert!((j * p - Matrix2::identity()).norm() < 1e-12);
    }

    #[test]
    fn damped_pinv_tends_to_the_pinv() {
        let f = Vector2::new(150.0, 40.0);
        let j = interaction_matrix(&f, 0.9, L);
        let jd = nalgebra::DMatrix::from_fn(2, 6, |r, c| j[(r, c)]);
        let p = damped_pinv(&jd, 1e-9).unwrap();
        let exact = pinv_point(&j).unwrap();
        for r in 0..6 {
            for c in 0..2 {
                assert!((p[(r, c)] - exact[(r, c)]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn translational_pinv_is_orthogonal_to_the_ray() {
        let f = Vector2::new(-60.0, 210.0);
        let p = translational_pinv(&f, 1.2, L).unwrap();
        let v = p * Vector2::new(3.0, -2.0);
        assert!(v.dot(&ray(&f, L)).abs() < 1e-12);
        let jv = translational_jacobian(&f, 1.2, L);
        assert!((jv * v - Vector2::new(3.0, -2.0)).norm() < 1e-10);
    }
}
