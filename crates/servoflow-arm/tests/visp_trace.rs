//! ViSP parity: the tutorial on the Viper 850 (arm.md §2), joint-space IBVS
//! `q̇ = −λ (L cVe eJe)⁺ (s − s*)` with an independent stacked interaction matrix, Euler joint
//! steps with q̇_max = 0.7 rad/s and the `stop` limit policy, against
//! `tests/data/visp/arm_tut_current.csv` sample by sample.

mod common;

use common::{c_m_o0, cd_m_o, f_m_o, features, interaction};
use nalgebra::DVector;
use servoflow_arm::{
    resolved_rate, Arm, DampingPolicy, JointIbvs, JointStepper, Joints, LimitPolicy,
};

struct Row {
    q: Joints,
    qdot: Joints,
    err_norm_px: f64,
    limit_state: f64,
}

fn trace() -> Vec<Row> {
    let text = include_str!("../../../tests/data/visp/arm_tut_current.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (q1, qd1, en, ls) = (
        col("q1"),
        col("qdot1"),
        col("err_norm_px"),
        col("limit_state"),
    );
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Row {
                q: Joints::from_fn(|i, _| v[q1 + i]),
                qdot: Joints::from_fn(|i, _| v[qd1 + i]),
                err_norm_px: v[en],
                limit_state: v[ls],
            }
        })
        .collect()
}

/// Independent reference pseudo-inverse: nalgebra's SVD, singular values below 1e-6 × max dropped.
fn pinv(m: &nalgebra::DMatrix<f64>) -> nalgebra::DMatrix<f64> {
    let svd = m.clone().svd(true, true);
    let cut = 1e-6 * svd.singular_values.max();
    svd.pseudo_inverse(cut).unwrap()
}

#[test]
fn tutorial_joint_trajectory_matches_visp_to_1e6_rad() {
    let rows = trace();
    assert_eq!(rows.len(), 150);
    let arm = Arm::viper850().unwrap();
    let lambda = 0.5;
    let dt = 0.04;
    let (s_star, _) = features(&cd_m_o());
    let mut q = arm
        .ik_camera(&(f_m_o() * c_m_o0().inverse()))
        .unwrap()
        .best();
    let mut stepper = JointStepper::new(arm.limits, arm.qdot_max, LimitPolicy::StopAtLimit);
    let mut ibvs = JointIbvs::new(8);
    let mut worst_q: f64 = 0.0;
    let mut worst_qdot: f64 = 0.0;
    for (k, row) in rows.iter().enumerate() {
        let dq = (q - row.q).amax();
        worst_q = worst_q.max(dq);
        assert!(dq < 1e-6, "row {k}: q differs by {dq:e} rad");
        let (f_m_c, c_j_e) = arm.fmc_cje(&q);
        let c_m_o = f_m_c.inverse() * f_m_o();
        let (s, z) = features(&c_m_o);
        let e = &s - &s_star;
        let err_px = 800.0 * e.norm();
        assert!(
            (err_px - row.err_norm_px).abs() < 1e-4,
            "row {k}: ‖e‖ {err_px} vs {}",
            row.err_norm_px
        );
        let l = interaction(&s, &z);
        let ke: DVector<f64> = -lambda * &e;
        let (qdot, rank) = ibvs.rate(&l, &c_j_e, &ke);
        assert_eq!(rank, 6);
        // The crate's Gram-matrix pseudo-inverse against the test's own SVD one.
        let j_q = &l * nalgebra::DMatrix::from_column_slice(6, 6, c_j_e.as_slice());
        let reference = pinv(&j_q) * &ke;
        let dref = (qdot - Joints::from_column_slice(reference.as_slice())).amax();
        assert!(dref < 1e-10, "row {k}: Gram pinv vs SVD pinv {dref:e}");
        let dqd = (qdot - row.qdot).amax();
        worst_qdot = worst_qdot.max(dqd);
        assert!(dqd < 1e-6, "row {k}: q̇ differs by {dqd:e} rad/s");
        assert_eq!(row.limit_state, 0.0);
        let rep = stepper.step(&mut q, &qdot, dt);
        assert!(rep.event.is_none());
        if k == 149 {
            assert!(
                (err_px - 18.49).abs() < 0.005,
                "‖e‖ at row 149 = {err_px:.4} px"
            );
        }
    }
    eprintln!("worst |Δq| = {worst_q:e} rad, worst |Δq̇| = {worst_qdot:e} rad/s");
}

#[test]
fn resolved_rate_equals_the_composed_law_when_invertible() {
    // Far from singularities, (L cVe eJe)⁺ = (cVe eJe)⁻¹ L⁺ for full-column-rank L (arm.md §1).
    let arm = Arm::viper850().unwrap();
    let q = arm
        .ik_camera(&(f_m_o() * c_m_o0().inverse()))
        .unwrap()
        .best();
    let (f_m_c, c_j_e) = arm.fmc_cje(&q);
    let (s, z) = features(&(f_m_c.inverse() * f_m_o()));
    let (s_star, _) = features(&cd_m_o());
    let l = interaction(&s, &z);
    let ke: DVector<f64> = -0.5 * (&s - &s_star);
    let nu = pinv(&l) * &ke;
    let nu = nalgebra::Vector6::from_column_slice(nu.as_slice());
    let (q_rr, rep) = resolved_rate(&c_j_e, &nu, &DampingPolicy::default());
    assert_eq!(rep.damping, 0.0);
    let (q_ibvs, _) = JointIbvs::new(8).rate(&l, &c_j_e, &ke);
    assert!((q_rr - q_ibvs).amax() < 1e-10, "{q_rr:?} vs {q_ibvs:?}");
    assert!((c_j_e * q_rr - nu).amax() < 1e-12);
}
