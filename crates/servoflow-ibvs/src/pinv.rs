//! The SVD pseudo-inverse of a stacked interaction matrix (`multipoint.md` §2), allocation-free.
//!
//! x = A⁺ b with A (m × n, row-major) and ViSP's rule: singular values below [`RCOND`] × the
//! largest are dropped. Two exact routes to the same x:
//! - fast path (m ≥ n): Householder QR, A = Q R; when the certified bound
//!   σ_min/σ_max ≥ (1/‖R⁻¹‖_F)/‖R‖_F exceeds [`RCOND`], no singular value is dropped and
//!   A⁺ b = R⁻¹ Qᵀ b (full-column-rank least squares);
//! - otherwise a one-sided Jacobi SVD (Hestenes): A V = U Σ, x = Σ_{σ_j > RCOND·σ_max} (u_jᵀ b/σ_j) v_j.

/// ViSP's default relative singular-value threshold (`vpMatrix::pseudoInverse`, 1e-6).
pub const RCOND: f64 = 1e-6;

/// Work buffers for x = A⁺ b, sized once for at most `max_rows` rows and `cols` columns.
#[derive(Clone, Debug)]
pub struct Pinv {
    cols: usize,
    max_rows: usize,
    a: Vec<f64>,
    v: Vec<f64>,
    rinv: Vec<f64>,
    qtb: Vec<f64>,
    /// Whether the last [`solve`](Pinv::solve) took the Jacobi SVD route (diagnostics, tests).
    pub used_svd: bool,
}

impl Pinv {
    /// Buffers for matrices of up to `max_rows` × `cols`.
    pub fn new(max_rows: usize, cols: usize) -> Self {
        let m = max_rows.max(cols);
        Pinv {
            cols,
            max_rows: m,
            a: vec![0.0; m * cols],
            v: vec![0.0; cols * cols],
            rinv: vec![0.0; cols * cols],
            qtb: vec![0.0; m],
            used_svd: false,
        }
    }

    /// x = A⁺ b for A = `a` (`rows` × cols, row-major), b = `b` (rows), x = `x` (cols).
    /// Non-finite input gives a non-finite x (the callers check).
    pub fn solve(&mut self, a: &[f64], rows: usize, b: &[f64], x: &mut [f64]) {
        let n = self.cols;
        assert!(rows <= self.max_rows && a.len() >= rows * n && b.len() >= rows);
        self.a[..rows * n].copy_from_slice(&a[..rows * n]);
        self.used_svd = !(rows >= n && self.qr_solve(rows, b, x));
        if self.used_svd {
            self.a[..rows * n].copy_from_slice(&a[..rows * n]);
            self.svd_solve(rows, b, x);
        }
    }

    /// Householder QR least squares; false when the rank certificate fails (then nothing is valid).
    fn qr_solve(&mut self, m: usize, b: &[f64], x: &mut [f64]) -> bool {
        let n = self.cols;
        let a = &mut self.a;
        let qtb = &mut self.qtb;
        qtb[..m].copy_from_slice(&b[..m]);
        let mut rnorm2 = 0.0;
        for k in 0..n {
            // Householder vector for column k, rows k..m (stored in place below the diagonal).
            let mut s = 0.0;
            for i in k..m {
                s += a[i * n + k] * a[i * n + k];
            }
            let norm = s.sqrt();
            if norm == 0.0 || !norm.is_finite() {
                return false;
            }
            let akk = a[k * n + k];
            let alpha = if akk > 0.0 { -norm } else { norm };
            let v0 = akk - alpha;
            // v = (v0, a[k+1..m, k]); vᵀv = s − akk² + v0².
            let vtv = s - akk * akk + v0 * v0;
            a[k * n + k] = v0;
            if vtv > 0.0 {
                for j in (k + 1)..n {
                    let mut d = 0.0;
                    for i in k..m {
                        d += a[i * n + k] * a[i * n + j];
                    }
                    let f = 2.0 * d / vtv;
                    for i in k..m {
                        a[i * n + j] -= f * a[i * n + k];
                    }
                }
                let mut d = 0.0;
                for i in k..m {
                    d += a[i * n + k] * qtb[i];
                }
                let f = 2.0 * d / vtv;
                for i in k..m {
                    qtb[i] -= f * a[i * n + k];
                }
            }
            a[k * n + k] = alpha;
            for j in k..n {
                rnorm2 += a[k * n + j] * a[k * n + j];
            }
        }
        // R⁻¹ (upper triangular), column by column.
        let rinv = &mut self.rinv;
        rinv.iter_mut().for_each(|z| *z = 0.0);
        let mut inv2 = 0.0;
        for j in 0..n {
            for i in (0..=j).rev() {
                let mut s = if i == j { 1.0 } else { 0.0 };
                for l in (i + 1)..=j {
                    s -= a[i * n + l] * rinv[l * n + j];
                }
                let z = s / a[i * n + i];
                rinv[i * n + j] = z;
                inv2 += z * z;
            }
        }
        if !(inv2.is_finite() && rnorm2.is_finite()) || (inv2 * rnorm2).sqrt() * RCOND >= 1.0 {
            return false;
        }
        for (i, xi) in x.iter_mut().enumerate().take(n) {
            let mut s = 0.0;
            for j in i..n {
                s += rinv[i * n + j] * qtb[j];
            }
            *xi = s;
        }
        true
    }

    /// One-sided Jacobi SVD of A (in `self.a`), then the thresholded pseudo-inverse applied to b.
    fn svd_solve(&mut self, m: usize, b: &[f64], x: &mut [f64]) {
        let n = self.cols;
        let (a, v) = (&mut self.a, &mut self.v);
        v.iter_mut().enumerate().for_each(|(i, z)| {
            *z = if i / n == i % n { 1.0 } else { 0.0 };
        });
        for _sweep in 0..60 {
            let mut rotated = false;
            for p in 0..n {
                for q in (p + 1)..n {
                    let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                    for i in 0..m {
                        let (ap, aq) = (a[i * n + p], a[i * n + q]);
                        alpha += ap * ap;
                        beta += aq * aq;
                        gamma += ap * aq;
                    }
                    if gamma == 0.0 || gamma.abs() <= 1e-15 * (alpha * beta).sqrt() {
                        continue;
                    }
                    rotated = true;
                    let zeta = (beta - alpha) / (2.0 * gamma);
                    let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                    let t = if zeta == 0.0 { 1.0 } else { t };
                    let c = 1.0 / (1.0 + t * t).sqrt();
                    let s = c * t;
                    for i in 0..m {
                        let (ap, aq) = (a[i * n + p], a[i * n + q]);
                        a[i * n + p] = c * ap - s * aq;
                        a[i * n + q] = s * ap + c * aq;
                    }
                    for i in 0..n {
                        let (vp, vq) = (v[i * n + p], v[i * n + q]);
                        v[i * n + p] = c * vp - s * vq;
                        v[i * n + q] = s * vp + c * vq;
                    }
                }
            }
            if !rotated {
                break;
            }
        }
        // σ_j = ‖(AV)_j‖; x = Σ (a_jᵀ b / σ_j²) v_j over the kept singular values.
        let mut smax2: f64 = 0.0;
        for j in 0..n {
            let s2: f64 = (0..m).map(|i| a[i * n + j] * a[i * n + j]).sum();
            smax2 = smax2.max(s2);
        }
        x[..n].iter_mut().for_each(|z| *z = 0.0);
        for j in 0..n {
            let s2: f64 = (0..m).map(|i| a[i * n + j] * a[i * n + j]).sum();
            if s2.is_nan() || smax2.is_nan() {
                x[..n].iter_mut().for_each(|z| *z = f64::NAN);
                return;
            }
            if s2 <= 0.0 || s2.sqrt() <= RCOND * smax2.sqrt() {
                continue;
            }
            let d: f64 = (0..m).map(|i| a[i * n + j] * b[i]).sum::<f64>() / s2;
            for (i, xi) in x.iter_mut().enumerate().take(n) {
                *xi += d * v[i * n + j];
            }
        }
    }

    /// The whole pseudo-inverse A⁺ (cols × rows, row-major) into `out` (column by column from
    /// x = A⁺ e_i). For set-up work (the `desired` law's constant matrix).
    pub fn matrix(&mut self, a: &[f64], rows: usize, out: &mut [f64]) {
        let n = self.cols;
        let mut e = vec![0.0; rows];
        let mut x = vec![0.0; n];
        for i in 0..rows {
            e.iter_mut().for_each(|z| *z = 0.0);
            e[i] = 1.0;
            self.solve(a, rows, &e, &mut x);
            for r in 0..n {
                out[r * rows + i] = x[r];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    /// Checks the four Penrose conditions (which define A⁺ uniquely) on the whole matrix, and the
    /// route taken.
    fn check(rows: usize, cols: usize, a: Vec<f64>, want_svd: bool) {
        let m = DMatrix::from_row_slice(rows, cols, &a);
        let mut p = Pinv::new(rows, cols);
        let mut out = vec![0.0; rows * cols];
        p.matrix(&a, rows, &mut out);
        assert_eq!(p.used_svd, want_svd);
        let pm = DMatrix::from_row_slice(cols, rows, &out);
        let tol = 1e-12 * m.norm() * pm.norm();
        assert!((&m * &pm * &m - &m).norm() < tol * m.norm());
        assert!((&pm * &m * &pm - &pm).norm() < tol * pm.norm());
        let (ap, pa) = (&m * &pm, &pm * &m);
        assert!((&ap - ap.transpose()).norm() < tol && (&pa - pa.transpose()).norm() < tol);
    }

    #[test]
    fn full_rank_tall_matrix_takes_the_qr_path() {
        let a: Vec<f64> = (0..48)
            .map(|i| ((i * 7 % 13) as f64 - 6.0) * 0.37 + (i as f64).cos())
            .collect();
        check(8, 6, a, false);
    }

    #[test]
    fn rank_deficient_and_wide_matrices_take_the_svd_path() {
        // sin(1.3 i) rows: rank 2 of 6 columns (8 rows); the other singular values (~1e-15) drop.
        let a: Vec<f64> = (0..48).map(|i| ((i % 24) as f64 * 1.3).sin()).collect();
        check(8, 6, a, true);
        // Wide (4 × 6), full row rank.
        let w: Vec<f64> = (0..24)
            .map(|i| (i as f64 * 0.9).cos() + 0.1 * i as f64)
            .collect();
        check(4, 6, w, true);
        // A singular value just below the threshold is dropped, one just above is kept.
        for (s5, kept) in [(0.5e-6, false), (2e-6, true)] {
            let mut d = vec![0.0; 36];
            for i in 0..6 {
                d[i * 6 + i] = if i == 5 { s5 } else { 1.0 - 0.1 * i as f64 };
            }
            let mut p = Pinv::new(6, 6);
            let mut x = [0.0; 6];
            p.solve(&d, 6, &[1.0; 6], &mut x);
            assert_eq!(x[5] != 0.0, kept, "σ = {s5}");
        }
    }
}
