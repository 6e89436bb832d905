//! Joint-space control: resolved rate `q̇ = (cVe eJe)⁺ ν` with damped least squares near
//! singularities, and ViSP's joint-space IBVS `q̇ = (L cVe eJe)⁺ K e` (`EYEINHAND_L_cVe_eJe`,
//! arm.md §1).

use nalgebra::{DMatrix, DVector, Dyn, Matrix6, OMatrix, SymmetricEigen, Vector6, U6};

use crate::Joints;

/// When and how much damped least squares damps the resolved rate.
///
/// The switch is on the manipulability `w = |det(cVe eJe)| = |det eJe| = Π σ_i` (`|det cVe| = 1`),
/// which an LU factorisation gives for free: for `w ≥ w_switch` the law is the plain inverse
/// `(cVe eJe)⁻¹ ν` (ViSP's, exact); below it the damping grows continuously from 0,
/// `λ² = lambda_max² (1 − w / w_switch)²`, and `q̇ = Σ_i v_i σ_i / (σ_i² + λ²) u_iᵀ ν` (SVD,
/// Nakamura–Hanafusa damped least squares).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingPolicy {
    /// Manipulability below which damping switches on (units of `det eJe`: m³).
    pub w_switch: f64,
    /// The damping factor λ reached at w = 0.
    pub lambda_max: f64,
}

impl Default for DampingPolicy {
    /// `w_switch = 2e-3` m³, `lambda_max = 0.05`. On the Viper 850, w = 0.0207 m³ at the tutorial
    /// start; at q = (20, −70, 140, 10, q5, 5)° w = 0.0506 |sin q5| m³, so damping acts within
    /// ~2.3° of the wrist singularity q5 = 0 there.
    fn default() -> Self {
        DampingPolicy {
            w_switch: 2e-3,
            lambda_max: 0.05,
        }
    }
}

/// What a resolved-rate solve saw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateReport {
    /// Manipulability `w = |det(cVe eJe)|` (m³).
    pub manipulability: f64,
    /// The damping factor λ used (0 = plain inverse); > 0 means "singularity neared".
    pub damping: f64,
}

/// Resolved rate `q̇ = (cVe eJe)⁺ ν` (rad/s) for a camera twist `ν = (v, ω)` (m/s, rad/s) in the
/// camera frame; `c_j_e` is `cVe · eJe(q)`. Damped per `policy`. Allocation-free.
pub fn resolved_rate(
    c_j_e: &Matrix6<f64>,
    nu: &Vector6<f64>,
    policy: &DampingPolicy,
) -> (Joints, RateReport) {
    let lu = c_j_e.lu();
    let w = lu.determinant().abs();
    if w >= policy.w_switch {
        if let Some(qdot) = lu.solve(nu) {
            return (
                qdot,
                RateReport {
                    manipulability: w,
                    damping: 0.0,
                },
            );
        }
    }
    let lambda2 = policy.lambda_max.powi(2) * (1.0 - (w / policy.w_switch).min(1.0)).powi(2);
    let svd = c_j_e.svd(true, true);
    let mut qdot = Joints::zeros();
    if let (Some(u), Some(vt)) = (svd.u, svd.v_t) {
        let s = svd.singular_values;
        for i in 0..6 {
            let d = s[i] * s[i] + lambda2;
            if d > 0.0 {
                qdot += vt.row(i).transpose() * (s[i] / d * u.column(i).dot(nu));
            }
        }
    }
    (
        qdot,
        RateReport {
            manipulability: w,
            damping: lambda2.sqrt(),
        },
    )
}

/// Joint-space IBVS `q̇ = (L · cVe · eJe)⁺ K e` (arm.md §1, ViSP's `EYEINHAND_L_cVe_eJe`) with a
/// buffer sized once for N points.
///
/// The pseudo-inverse drops singular values below `1e-6 ×` the largest (ViSP's default,
/// multipoint.md §2). It is computed from the 6×6 Gram matrix `JᵀJ = V Σ² Vᵀ` (`J⁺ = V Σ⁻² Vᵀ Jᵀ`,
/// the same matrix as the SVD's `V Σ⁻¹ Uᵀ`), so the call does not allocate.
#[derive(Debug, Clone)]
pub struct JointIbvs {
    j_q: OMatrix<f64, Dyn, U6>,
    /// Relative singular-value threshold of the pseudo-inverse (default 1e-6).
    pub rel_threshold: f64,
}

impl JointIbvs {
    /// A solver for `rows = 2N` feature rows.
    pub fn new(rows: usize) -> Self {
        JointIbvs {
            j_q: OMatrix::<f64, Dyn, U6>::zeros(rows),
            rel_threshold: 1e-6,
        }
    }

    /// `q̇ = (L · c_j_e)⁺ · ke` (rad/s), with `L` the 2N×6 interaction matrix (1/s per camera
    /// twist unit; px or normalized, matching `ke`), `c_j_e = cVe · eJe(q)` and `ke = K e` (2N).
    /// Returns q̇ and the rank kept.
    ///
    /// # Panics
    /// If `L` is not `rows × 6` or `ke` not `rows` long (a wiring error of the caller).
    pub fn rate(
        &mut self,
        l: &DMatrix<f64>,
        c_j_e: &Matrix6<f64>,
        ke: &DVector<f64>,
    ) -> (Joints, usize) {
        assert!(
            l.nrows() == self.j_q.nrows() && l.ncols() == 6 && ke.len() == l.nrows(),
            "JointIbvs: L must be {}×6 and K e {} long",
            self.j_q.nrows(),
            self.j_q.nrows()
        );
        // Plain loops: nalgebra's mixed dynamic/static products allocate a temporary.
        let mut gram = Matrix6::<f64>::zeros();
        let mut b = Vector6::<f64>::zeros();
        for r in 0..l.nrows() {
            let mut row = [0.0; 6];
            for (c, x) in row.iter_mut().enumerate() {
                *x = (0..6).map(|k| l[(r, k)] * c_j_e[(k, c)]).sum();
                self.j_q[(r, c)] = *x;
            }
            for i in 0..6 {
                b[i] += row[i] * ke[r];
                for j in 0..6 {
                    gram[(i, j)] += row[i] * row[j];
                }
            }
        }
        let eig = SymmetricEigen::new(gram);
        let mu_max = eig.eigenvalues.max();
        let cut = mu_max * self.rel_threshold * self.rel_threshold;
        let mut qdot = Joints::zeros();
        let mut rank = 0;
        for i in 0..6 {
            let mu = eig.eigenvalues[i];
            if mu > cut && mu > 0.0 {
                let v = eig.eigenvectors.column(i);
                qdot += v * (v.dot(&b) / mu);
                rank += 1;
            }
        }
        (qdot, rank)
    }
}
