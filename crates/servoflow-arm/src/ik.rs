//! Inverse kinematics for the initial joints (arm.md §2): every solution within the joint limits
//! and the one nearest the rest configuration with ViSP's weighted rule.
//!
//! Analytic for spherical-wrist 6R arms with the Viper/PUMA DH pattern
//! (α = −π/2, 0, −π/2, π/2, −π/2, any; d2 = d3 = d5 = 0; a4 = a5 = a6 = 0): 2 shoulders × 2 elbows
//! × 2 wrists = up to 8 solutions. Any other chain (e.g. from a URDF) uses damped least squares
//! from several seeds.

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Matrix6, Rotation3, Vector3, Vector6};

use crate::chain::{DhRow, SerialChain, DOF};
use crate::{Arm, ArmError, Joints};

/// How the solutions were found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IkMethod {
    /// Closed form of the spherical-wrist DH pattern (up to 8 solutions).
    Analytic,
    /// Damped least squares from seeds (the rest configuration and a deterministic grid).
    Numeric,
}

/// Inverse-kinematics result for one flange pose.
#[derive(Debug, Clone)]
pub struct IkSolutions {
    /// Every distinct solution found (rad), within limits or not, before the limit check.
    pub all: Vec<Joints>,
    /// The solutions within the joint limits (rad).
    pub valid: Vec<Joints>,
    /// Index into `valid` of the solution nearest the rest configuration:
    /// argmin Σ_i w_i d_i², d_i = rest_i − q_i wrapped into (−π, π] (ViSP's
    /// `initialiseCameraRelativeToObject` / `getInverseKinematics`).
    pub nearest: usize,
    /// How the solutions were found.
    pub method: IkMethod,
}

impl IkSolutions {
    /// The nearest valid solution (rad).
    pub fn best(&self) -> Joints {
        self.valid[self.nearest]
    }
}

fn wrap(a: f64) -> f64 {
    let mut x = a % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI
    } else if x <= -PI {
        x += 2.0 * PI
    }
    x
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

/// Whether a DH table has the spherical-wrist pattern the closed form solves.
fn analytic_pattern(rows: &[DhRow; DOF]) -> bool {
    let al = [-FRAC_PI_2, 0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2];
    (0..5).all(|i| near(rows[i].alpha, al[i]))
        && near(rows[1].d, 0.0)
        && near(rows[2].d, 0.0)
        && near(rows[4].d, 0.0)
        && near(rows[3].a, 0.0)
        && near(rows[4].a, 0.0)
        && near(rows[5].a, 0.0)
        && rows[1].a > 0.0
}

/// Closed form (see the module doc). `f_m_e` is the requested flange pose.
fn analytic(rows: &[DhRow; DOF], flange: DhRow, f_m_e: &Isometry3<f64>) -> Vec<Joints> {
    // Frame 6 (after joint 6's Rz and its tail), then the wrist centre p_w = p_6 − d6 z_6.
    let f_m_6 = f_m_e * flange.transform(0.0).inverse();
    let r06 = f_m_6.rotation.to_rotation_matrix();
    let rx6 = Rotation3::from_axis_angle(&Vector3::x_axis(), rows[5].alpha);
    // z_5 = R06 · Rx(α6)ᵀ · ẑ (joint 6 turns about it; d6 is along it).
    let z5 = (r06 * rx6.inverse()).matrix().column(2).into_owned();
    let pw = f_m_6.translation.vector - rows[5].d * z5;
    let (a1, d1, a2, a3, d4) = (rows[0].a, rows[0].d, rows[1].a, rows[2].a, rows[3].d);
    let l3 = a3.hypot(d4);
    let beta = d4.atan2(a3);
    let mut out = Vec::with_capacity(8);
    let th1a = pw.y.atan2(pw.x);
    for th1 in [th1a, th1a + PI] {
        let wx = th1.cos() * pw.x + th1.sin() * pw.y - a1;
        let wy = -(pw.z - d1);
        let k = (wx * wx + wy * wy - a2 * a2 - l3 * l3) / (2.0 * a2 * l3);
        if !(-1.0 - 1e-12..=1.0 + 1e-12).contains(&k) {
            continue;
        }
        let g = k.clamp(-1.0, 1.0).acos();
        for gamma in [g, -g] {
            let th3 = gamma - beta;
            let th2 = wy.atan2(wx) - (l3 * gamma.sin()).atan2(a2 + l3 * gamma.cos());
            let r03 = (rows[0].transform(th1 - rows[0].theta_offset)
                * rows[1].transform(th2 - rows[1].theta_offset)
                * rows[2].transform(th3 - rows[2].theta_offset))
            .rotation
            .to_rotation_matrix();
            // R36 = Rz(θ4) Ry(−θ5) Rz(θ6): ZYZ angles (θ4, −θ5, θ6).
            let m = (r03.inverse() * r06 * rx6.inverse()).into_inner();
            let sb = m[(0, 2)].hypot(m[(1, 2)]);
            for s in [1.0, -1.0] {
                let b = (s * sb).atan2(m[(2, 2)]);
                let (th4, th6) = if sb > 1e-12 {
                    (
                        (s * m[(1, 2)]).atan2(s * m[(0, 2)]),
                        (s * m[(2, 1)]).atan2(-s * m[(2, 0)]),
                    )
                } else {
                    // Wrist singular (θ5 = 0 or π): only θ4 ± θ6 is defined; keep θ4 = 0.
                    // θ5 = 0: m = Rz(θ4 + θ6); θ5 = π: m = Ry(π) Rz(θ6 − θ4), whose first column
                    // is (−cos, sin, 0) of θ6 − θ4.
                    let c = if m[(2, 2)] > 0.0 {
                        m[(0, 0)]
                    } else {
                        -m[(0, 0)]
                    };
                    (0.0, m[(1, 0)].atan2(c))
                };
                let th = [th1, th2, th3, th4, -b, th6];
                out.push(Joints::from_fn(|i, _| wrap(th[i] - rows[i].theta_offset)));
            }
        }
    }
    out
}

/// Pose error (base frame): translation and rotation-vector of `target · current⁻¹`.
fn pose_error(target: &Isometry3<f64>, current: &Isometry3<f64>) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Damped least squares from one seed; `None` if it does not converge to 1e-12.
fn dls(chain: &SerialChain, target: &Isometry3<f64>, seed: Joints) -> Option<Joints> {
    let mut q = seed;
    for _ in 0..300 {
        let (f_m_e, e_j_e) = chain.fme_eje(&q);
        let err = pose_error(target, &f_m_e);
        if err.norm() < 1e-13 {
            return Some(q.map(wrap));
        }
        // fJe (base frame) = diag(fRe, fRe) eJe; the error is a base-frame twist.
        let r = f_m_e.rotation.to_rotation_matrix().into_inner();
        let mut blk = Matrix6::zeros();
        blk.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        blk.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        let j = blk * e_j_e;
        let lambda2 = 1e-6;
        let dq = j.transpose()
            * (j * j.transpose() + Matrix6::identity() * lambda2).try_inverse()?
            * err;
        let n = dq.norm();
        q += if n > 0.5 { dq * (0.5 / n) } else { dq };
    }
    None
}

impl Arm {
    /// Every IK solution of a flange pose `fMe` (base frame), those within the joint limits
    /// (a joint outside its range is tried shifted by ±2π), and the nearest
    /// to `rest` with `ik_weights`. Errors when no solution lies within the limits.
    pub fn ik_flange(&self, f_m_e: &Isometry3<f64>) -> Result<IkSolutions, ArmError> {
        let (all, method) = self.ik_flange_all(f_m_e);
        let mut valid: Vec<Joints> = Vec::new();
        for q in &all {
            if let Some(cand) = self.within_limits(q) {
                if !valid.iter().any(|v| (v - cand).amax() < 1e-9) {
                    valid.push(cand);
                }
            }
        }
        if valid.is_empty() {
            return Err(ArmError::Unreachable {
                robot: self.name.clone(),
                message: format!("{} solutions, none within the joint limits", all.len()),
            });
        }
        // ViSP's distance: d_j = rest_j − q_j, replaced by d_j ∓ 2π when that is smaller.
        let cost = |q: &Joints| {
            (0..DOF)
                .map(|j| self.ik_weights[j] * wrap(self.rest[j] - q[j]).powi(2))
                .sum::<f64>()
        };
        let nearest = (0..valid.len())
            .min_by(|&a, &b| cost(&valid[a]).total_cmp(&cost(&valid[b])))
            .unwrap_or(0);
        Ok(IkSolutions {
            all,
            valid,
            nearest,
            method,
        })
    }

    /// Every IK solution of a flange pose `fMe`, joint limits ignored, angles in (−π, π], and
    /// the method used. Empty when the pose is out of reach.
    pub fn ik_flange_all(&self, f_m_e: &Isometry3<f64>) -> (Vec<Joints>, IkMethod) {
        match (&self.chain.dh, &self.chain.dh_flange) {
            (Some(rows), Some(fl)) if analytic_pattern(rows) => {
                (analytic(rows, *fl, f_m_e), IkMethod::Analytic)
            }
            _ => (self.numeric_all(f_m_e), IkMethod::Numeric),
        }
    }

    /// IK of a requested camera pose `fMc`: solves `fMe = fMc · eMc⁻¹` (see [`Arm::ik_flange`]).
    pub fn ik_camera(&self, f_m_c: &Isometry3<f64>) -> Result<IkSolutions, ArmError> {
        self.ik_flange(&(f_m_c * self.e_m_c.inverse()))
    }

    /// Numeric IK from the rest configuration and 64 deterministic seeds in the limits.
    fn numeric_all(&self, target: &Isometry3<f64>) -> Vec<Joints> {
        let mut seeds = vec![self.rest];
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..64 {
            seeds.push(Joints::from_fn(|i, _| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (state >> 11) as f64 / (1u64 << 53) as f64;
                let lo = self.limits.min[i].max(-PI);
                let hi = self.limits.max[i].min(PI);
                lo + u * (hi - lo)
            }));
        }
        let mut out: Vec<Joints> = Vec::new();
        for s in seeds {
            if let Some(q) = dls(&self.chain, target, s) {
                if !out.iter().any(|o| (o - q).map(wrap).amax() < 1e-7) {
                    out.push(q);
                }
            }
        }
        out
    }

    /// `q` brought within the limits joint by joint: a joint outside its range is shifted by ±2π
    /// when that lands inside (a range wider than (−π, π], e.g. −40°..270°); `None` if a joint
    /// cannot be. One representative per solution, as ViSP counts them.
    fn within_limits(&self, q: &Joints) -> Option<Joints> {
        let mut out = *q;
        for i in 0..DOF {
            let (lo, hi) = (self.limits.min[i], self.limits.max[i]);
            out[i] = [0.0, -2.0 * PI, 2.0 * PI]
                .iter()
                .map(|s| q[i] + s)
                .find(|x| *x >= lo && *x <= hi)?;
        }
        Some(out)
    }
}
