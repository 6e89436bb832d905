//! The focus of expansion (eq. 11, `equations.md` §6) and its estimators on sets of points p_i
//! (centred px) and their translational flows d_i (px per frame). Every estimator is O(N) or
//! O(N × candidates), works on caller-owned slices and allocates nothing.
//!
//! f_FOE = λ (v_Rx/v_Rz, v_Ry/v_Rz); homogeneous form q = v_R/‖v_R‖ ∝ (f_FOE, λ); the FOE at
//! infinity is q_z = 0.

use nalgebra::{Matrix3, Vector2, Vector3};

servoflow_core::choice! {
    /// Which FOE estimator to run.
    pub enum FoeMethod {
        /// Homogeneous least squares on the flow lines (§6b): q = smallest right singular vector of M.
        HomogeneousLs = "homogeneous_ls",
        /// Line-constrained least squares (§6c): the closed form of the paper's line search, gives μ.
        LineLs = "line_ls",
        /// Matched filter, two-level 2-D grid search over the window (§6a).
        MatchedFilter2d = "matched_filter_2d",
        /// Matched filter, two-level line search along the target's flow (§6a).
        MatchedFilterLine = "matched_filter_line",
        /// Divergence (affine) fit d_i = a + b (p_i − f_P) (§6d), gives v̂_Rz = −Ẑ b/dt.
        Divergence = "divergence",
    }
}

/// Row m_i = [−d_v, d_u, (d_v p_u − d_u p_v)/λ] of the homogeneous flow-line system, m_i·v_R = 0 (§6b).
pub fn flow_line_row(p: &[f64; 2], d: &[f64; 2], lambda: f64) -> Vector3<f64> {
    Vector3::new(-d[1], d[0], (d[1] * p[0] - d[0] * p[1]) / lambda)
}

/// Homogeneous LS (§6b): returns q (unit, sign arbitrary) and s3/s2, the ratio of the two smallest
/// singular values of M (a guard: large means ambiguous). `None` with fewer than 2 points, and
/// when M has rank < 2 (s2 ≤ 1e-9·s1: every flow line is the same line, so q is undetermined and
/// s3/s2 would compare two round-off values).
pub fn homogeneous_ls(
    points: &[[f64; 2]],
    flows: &[[f64; 2]],
    lambda: f64,
) -> Option<(Vector3<f64>, f64)> {
    if points.len() < 2 {
        return None;
    }
    // Mᵀ M = Σ m mᵀ, symmetric: its six distinct entries (m_i·m_j = m_j·m_i exactly in f64).
    let [mut xx, mut xy, mut xz, mut yy, mut yz, mut zz] = [0.0f64; 6];
    for (p, d) in points.iter().zip(flows) {
        let m = flow_line_row(p, d, lambda);
        xx += m.x * m.x;
        xy += m.x * m.y;
        xz += m.x * m.z;
        yy += m.y * m.y;
        yz += m.y * m.z;
        zz += m.z * m.z;
    }
    if ![xx, xy, xz, yy, yz, zz].iter().all(|x| x.is_finite()) {
        return None;
    }
    smallest_eigenvector(&Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz))
}

/// The unit eigenvector of the smallest eigenvalue of a symmetric positive semi-definite 3×3
/// matrix, and s3/s2 = √(λ3/λ2). Closed form, no iteration count to tune: the adjugate
/// adj(A) = Σ_i (Π_{j≠i} λ_j) v_i v_iᵀ is dominated by λ1λ2·v3v3ᵀ, so repeated products with it
/// converge to v3 at the rate λ3/λ2 (tiny on clean flow; ≤ 0.09 when the s3/s2 ≤ 0.3 guard
/// passes). The eigenvalues come from the characteristic polynomial with λ3 as a Rayleigh quotient.
/// `None` when A has rank < 2 (s2 ≤ 1e-9·s1).
pub fn smallest_eigenvector(a: &Matrix3<f64>) -> Option<(Vector3<f64>, f64)> {
    let adj = Matrix3::new(
        a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(2, 1)],
        a[(0, 2)] * a[(2, 1)] - a[(0, 1)] * a[(2, 2)],
        a[(0, 1)] * a[(1, 2)] - a[(0, 2)] * a[(1, 1)],
        a[(1, 2)] * a[(2, 0)] - a[(1, 0)] * a[(2, 2)],
        a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(2, 0)],
        a[(0, 2)] * a[(1, 0)] - a[(0, 0)] * a[(1, 2)],
        a[(1, 0)] * a[(2, 1)] - a[(1, 1)] * a[(2, 0)],
        a[(0, 1)] * a[(2, 0)] - a[(0, 0)] * a[(2, 1)],
        a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)],
    );
    // Start from adj's largest column, then iterate x ← adj·x / ‖·‖.
    let mut best = 0;
    for j in 1..3 {
        if adj.column(j).norm_squared() > adj.column(best).norm_squared() {
            best = j;
        }
    }
    let mut q: Vector3<f64> = adj.column(best).into_owned();
    let n0 = q.norm();
    if !(n0 > 0.0) || !n0.is_finite() {
        return None;
    }
    q /= n0;
    for _ in 0..40 {
        let next = adj * q;
        let n = next.norm();
        if !(n > 0.0) {
            return None;
        }
        let next = next / n;
        let done = (next - q).norm() < 1e-15;
        q = next;
        if done {
            break;
        }
    }
    let l3 = (q.transpose() * a * q)[0].max(0.0);
    let c1 = a.trace();
    let c2 = adj.trace();
    // λ1 + λ2 = c1 − λ3, λ1λ2 = c2 − λ3 (λ1 + λ2).
    let s = c1 - l3;
    let p = (c2 - l3 * s).max(0.0);
    let disc = (s * s - 4.0 * p).max(0.0).sqrt();
    let l1 = 0.5 * (s + disc);
    let l2 = if l1 > 0.0 { p / l1 } else { 0.0 };
    if !(l2 > 1e-18 * l1) {
        return None;
    }
    let ratio = (l3 / l2).sqrt();
    Some((q, ratio))
}

/// Line-constrained LS (§6c): with v̂_R = a + μ n, the μ that best satisfies m_i·v̂_R = 0:
/// μ = −Σ(m_i·n)(m_i·a) / Σ(m_i·n)². `None` when Σ(m_i·n)² is 0 (flows along the ray direction).
pub fn line_ls(
    points: &[[f64; 2]],
    flows: &[[f64; 2]],
    lambda: f64,
    a: &Vector3<f64>,
    n: &Vector3<f64>,
) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for (p, d) in points.iter().zip(flows) {
        let m = flow_line_row(p, d, lambda);
        let mn = m.dot(n);
        num += mn * m.dot(a);
        den += mn * mn;
    }
    (den > 0.0 && num.is_finite()).then(|| -num / den)
}

/// The matched-filter cost C(q) = Σ_i w_i (1 − ⟨d̂_i, r̂_i(q)⟩²) = Σ w_i sin²θ_i, w_i = 1 (§6a).
pub fn matched_filter_cost(points: &[[f64; 2]], dirs: &[[f64; 2]], q: &[f64; 2]) -> f64 {
    let mut c = 0.0;
    for (p, d) in points.iter().zip(dirs) {
        let (rx, ry) = (p[0] - q[0], p[1] - q[1]);
        let rn = (rx * rx + ry * ry).sqrt();
        if rn > 0.0 {
            let cos = (d[0] * rx + d[1] * ry) / rn;
            c += 1.0 - cos * cos;
        }
    }
    c
}

/// Normalises flows to unit directions in `dirs` (zero flows stay zero). Returns how many are non-zero.
pub fn unit_directions(flows: &[[f64; 2]], dirs: &mut [[f64; 2]]) -> usize {
    let mut n = 0;
    for (d, o) in flows.iter().zip(dirs.iter_mut()) {
        let l = (d[0] * d[0] + d[1] * d[1]).sqrt();
        *o = if l > 0.0 {
            n += 1;
            [d[0] / l, d[1] / l]
        } else {
            [0.0, 0.0]
        };
    }
    n
}

/// Result of a grid search: the best candidate and whether it lies on the search border.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchResult {
    /// Best FOE candidate (px).
    pub foe: [f64; 2],
    /// The minimum is on the window border: the FOE is outside the window.
    pub on_border: bool,
}

/// Matched filter, 2-D two-level search (§6a): a coarse grid (step `s1`) over the window
/// [−half_w, half_w] × [−half_h, half_h], then a fine grid (step `s2`) over ±2·s1 around the coarse minimum.
pub fn matched_filter_2d(
    points: &[[f64; 2]],
    dirs: &[[f64; 2]],
    half_w: f64,
    half_h: f64,
    s1: f64,
    s2: f64,
) -> SearchResult {
    // The first node of least cost, in row-major order of (x, y).
    let grid = |x0: f64, x1: f64, y0: f64, y1: f64, s: f64| -> [f64; 2] {
        let nx = ((x1 - x0) / s).floor() as i64;
        let ny = ((y1 - y0) / s).floor() as i64;
        let mut best = (f64::INFINITY, [x0, y0]);
        for i in 0..=nx {
            for j in 0..=ny {
                let q = [x0 + i as f64 * s, y0 + j as f64 * s];
                let c = matched_filter_cost(points, dirs, &q);
                if c < best.0 {
                    best = (c, q);
                }
            }
        }
        best.1
    };
    let c = grid(-half_w, half_w, -half_h, half_h, s1);
    let (x0, x1) = (
        (c[0] - 2.0 * s1).max(-half_w),
        (c[0] + 2.0 * s1).min(half_w),
    );
    let (y0, y1) = (
        (c[1] - 2.0 * s1).max(-half_h),
        (c[1] + 2.0 * s1).min(half_h),
    );
    let f = grid(x0, x1, y0, y1, s2);
    let eps = 0.5 * s2;
    let on_border = f[0] <= -half_w + eps
        || f[0] >= half_w - eps
        || f[1] <= -half_h + eps
        || f[1] >= half_h - eps;
    SearchResult { foe: f, on_border }
}

/// Matched filter, line search (§6a, §6 "the FOE lies on the line through f_P along d_P"):
/// q(t) = f_P + t·d̂_P, t ∈ [−t_max, t_max], coarse step s1 then fine step s2 over ±2·s1.
pub fn matched_filter_line(
    points: &[[f64; 2]],
    dirs: &[[f64; 2]],
    fp: &[f64; 2],
    dp: &[f64; 2],
    t_max: f64,
    s1: f64,
    s2: f64,
) -> SearchResult {
    let at = |t: f64| [fp[0] + t * dp[0], fp[1] + t * dp[1]];
    let scan = |t0: f64, t1: f64, s: f64| -> f64 {
        let n = ((t1 - t0) / s).floor() as i64;
        let mut best = (f64::INFINITY, t0);
        for i in 0..=n {
            let t = t0 + i as f64 * s;
            let c = matched_filter_cost(points, dirs, &at(t));
            if c < best.0 {
                best = (c, t);
            }
        }
        best.1
    };
    let tc = scan(-t_max, t_max, s1);
    let tf = scan((tc - 2.0 * s1).max(-t_max), (tc + 2.0 * s1).min(t_max), s2);
    SearchResult {
        foe: at(tf),
        on_border: tf.abs() >= t_max - 0.5 * s2,
    }
}

/// Divergence fit (§6d): least squares of d_i = a + b (p_i − f_P) with a ∈ ℝ², b scalar. Returns b
/// (per frame); v̂_Rz = −Ẑ b / dt. `None` when the points do not spread.
pub fn divergence_fit(points: &[[f64; 2]], flows: &[[f64; 2]], fp: &[f64; 2]) -> Option<f64> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let (mut mp, mut md) = (Vector2::zeros(), Vector2::zeros());
    for (p, d) in points.iter().zip(flows) {
        mp += Vector2::new(p[0] - fp[0], p[1] - fp[1]);
        md += Vector2::new(d[0], d[1]);
    }
    mp /= n as f64;
    md /= n as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for (p, d) in points.iter().zip(flows) {
        let dp = Vector2::new(p[0] - fp[0], p[1] - fp[1]) - mp;
        let dd = Vector2::new(d[0], d[1]) - md;
        num += dp.dot(&dd);
        den += dp.norm_squared();
    }
    (den > 0.0 && num.is_finite()).then(|| num / den)
}

/// μ from a FOE direction q (§7): v̂_R = a + μ n ∥ q gives μ = −(a × q)·(n × q)/‖n × q‖².
/// Returns `None` when ‖n × q‖ < `min_sin` (FOE at the target point: μ unobservable).
pub fn mu_from_direction(
    a: &Vector3<f64>,
    n: &Vector3<f64>,
    q: &Vector3<f64>,
    min_sin: f64,
) -> Option<f64> {
    let nq = n.cross(q);
    let s = nq.norm();
    if !(s >= min_sin * q.norm()) {
        return None;
    }
    Some(-a.cross(q).dot(&nq) / (s * s))
}

/// The homogeneous direction of a pixel FOE: q = (f_FOE, λ)/‖·‖.
pub fn direction_of_pixel(foe: &[f64; 2], lambda: f64) -> Vector3<f64> {
    Vector3::new(foe[0], foe[1], lambda).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: f64 = 800.0;

    /// Exact translational flows of a fronto-parallel patch at depth z for relative velocity v_R
    /// (d = −dt·J_v(p, Z) v_R).
    fn flows(v_r: &Vector3<f64>, z: f64, dt: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        flows_spaced(v_r, z, dt, 8.0)
    }

    fn flows_spaced(
        v_r: &Vector3<f64>,
        z: f64,
        dt: f64,
        spacing: f64,
    ) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
        let mut ps = vec![];
        let mut ds = vec![];
        for i in -2..=2 {
            for j in -2..=2 {
                let p = [30.0 + spacing * i as f64, -12.0 + spacing * j as f64];
                let jv =
                    crate::interaction::translational_jacobian(&Vector2::new(p[0], p[1]), z, L);
                let d = -(jv * v_r) * dt;
                ps.push(p);
                ds.push([d.x, d.y]);
            }
        }
        (ps, ds)
    }

    #[test]
    fn homogeneous_ls_is_exact_on_noise_free_flow() {
        let v_r = Vector3::new(0.05, -0.02, 0.03);
        let (p, d) = flows(&v_r, 1.2, 0.01);
        let (q, ratio) = homogeneous_ls(&p, &d, L).unwrap();
        let want = v_r.normalize();
        assert!(
            (q - want).norm() < 1e-9 || (q + want).norm() < 1e-9,
            "{q} vs {want}"
        );
        assert!(ratio < 1e-6);
    }

    #[test]
    fn homogeneous_ls_is_finite_with_the_foe_at_infinity() {
        let v_r = Vector3::new(0.05, -0.02, 0.0);
        let (p, d) = flows(&v_r, 1.2, 0.01);
        let (q, _) = homogeneous_ls(&p, &d, L).unwrap();
        assert!(q.iter().all(|x| x.is_finite()));
        assert!(q.z.abs() < 1e-9);
        let n = crate::interaction::ray(&Vector2::new(30.0, -12.0), L);
        // μ for a = v_R − (n·v_R) n must give back the along-ray part.
        let a = v_r - n * n.dot(&v_r);
        let mu = mu_from_direction(&a, &n, &q, 0.035).unwrap();
        assert!((a + mu * n - v_r).norm() < 1e-9);
    }

    #[test]
    fn smallest_eigenvector_matches_nalgebra() {
        let m = nalgebra::Matrix3x4::new(
            1.0, 0.3, -0.2, 0.05, 0.4, 2.0, 0.1, -0.3, 0.01, -0.02, 0.03, 0.004,
        );
        let a = m * m.transpose();
        let (q, ratio) = smallest_eigenvector(&a).unwrap();
        let eig = nalgebra::SymmetricEigen::new(a);
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|x, y| eig.eigenvalues[*x].total_cmp(&eig.eigenvalues[*y]));
        let v = eig.eigenvectors.column(idx[0]).into_owned();
        assert!(
            (q - v).norm() < 1e-10 || (q + v).norm() < 1e-10,
            "{q} vs {v}"
        );
        let want = (eig.eigenvalues[idx[0]] / eig.eigenvalues[idx[1]]).sqrt();
        assert!(
            (ratio - want).abs() < 1e-9 * want.max(1e-3),
            "{ratio} vs {want}"
        );
    }

    #[test]
    fn homogeneous_ls_rejects_identical_flow_lines() {
        // Regression: a zero-size patch gives 25 copies of one flow line; M has rank 1, both small
        // singular values are round-off, and s3/s2 alone let a random q through.
        let p = vec![[10.0, 5.0]; 25];
        let d = vec![[0.3, -0.1]; 25];
        assert!(homogeneous_ls(&p, &d, L).is_none());
    }

    #[test]
    fn line_ls_recovers_mu_exactly() {
        let v_r = Vector3::new(0.05, -0.02, 0.03);
        let (p, d) = flows(&v_r, 1.2, 0.01);
        let n = crate::interaction::ray(&Vector2::new(30.0, -12.0), L);
        let a = v_r - n * n.dot(&v_r);
        let mu = line_ls(&p, &d, L, &a, &n).unwrap();
        assert!((mu - n.dot(&v_r)).abs() < 1e-9);
    }

    #[test]
    fn matched_filter_2d_finds_an_interior_foe() {
        // FOE at λ v_x/v_z = (133.3, −53.3) px: inside a 640×480 window; flow spread over the
        // image, the matched filter's use case (§6 "when to prefer which").
        let v_r = Vector3::new(0.05, -0.02, 0.3);
        let (p, d) = flows_spaced(&v_r, 1.2, 0.01, 60.0);
        let mut dirs = vec![[0.0; 2]; d.len()];
        unit_directions(&d, &mut dirs);
        let r = matched_filter_2d(&p, &dirs, 320.0, 240.0, 16.0, 1.0);
        let want = [L * v_r.x / v_r.z, L * v_r.y / v_r.z];
        assert!(!r.on_border);
        assert!(
            (r.foe[0] - want[0]).abs() <= 1.6 && (r.foe[1] - want[1]).abs() <= 1.6,
            "{:?} vs {want:?}",
            r.foe
        );
    }

    #[test]
    fn matched_filter_line_finds_the_foe_on_the_line() {
        let v_r = Vector3::new(0.05, -0.02, 0.03);
        let (p, d) = flows(&v_r, 1.2, 0.01);
        let mut dirs = vec![[0.0; 2]; d.len()];
        unit_directions(&d, &mut dirs);
        let fp = [30.0, -12.0];
        let dp = dirs[12];
        let r = matched_filter_line(&p, &dirs, &fp, &dp, 4000.0, 16.0, 1.0);
        let want = [L * v_r.x / v_r.z, L * v_r.y / v_r.z];
        let dist = ((r.foe[0] - want[0]).powi(2) + (r.foe[1] - want[1]).powi(2)).sqrt();
        assert!(dist <= 0.5 + 1e-9, "{:?} vs {want:?}", r.foe);
    }

    #[test]
    fn divergence_fit_recovers_v_rz() {
        let v_r = Vector3::new(0.05, -0.02, 0.03);
        let z = 1.2;
        let dt = 0.01;
        // A small patch near the centre: the affine model is exact to first order.
        let mut ps = vec![];
        let mut ds = vec![];
        for i in -2..=2 {
            for j in -2..=2 {
                let pc = Vector3::new(0.0125 * i as f64, 0.0125 * j as f64, z);
                let p = [L * pc.x / pc.z, L * pc.y / pc.z];
                let jv =
                    crate::interaction::translational_jacobian(&Vector2::new(p[0], p[1]), z, L);
                let d = -(jv * v_r) * dt;
                ps.push(p);
                ds.push([d.x, d.y]);
            }
        }
        let b = divergence_fit(&ps, &ds, &[0.0, 0.0]).unwrap();
        let vz = -z * b / dt;
        assert!((vz - v_r.z).abs() < 1e-9, "{vz}");
    }

    #[test]
    fn foe_at_the_target_point_is_rejected() {
        let n = Vector3::new(0.0, 0.0, 1.0);
        let q = Vector3::new(0.01, 0.0, 1.0).normalize();
        assert!(mu_from_direction(
            &Vector3::new(0.1, 0.0, 0.0),
            &n,
            &q,
            (2.0f64).to_radians().sin()
        )
        .is_none());
    }
}
