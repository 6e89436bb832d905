//! Inverse kinematics: the ViSP tutorial start (arm.md §2), every solution checked by FK, the
//! numeric fallback against the analytic one.

mod common;

use common::{c_m_o0, f_m_o, random_joints};
use servoflow_arm::{Arm, IkMethod, Joints};

const VISP_Q0_DEG: [f64; 6] = [
    41.068877, -83.908197, 135.719845, -9.508247, 138.560274, -15.022597,
];

#[test]
fn tutorial_start_gives_visp_initial_joints() {
    let arm = Arm::viper850().unwrap();
    let f_m_c0 = f_m_o() * c_m_o0().inverse();
    let sol = arm.ik_camera(&f_m_c0).unwrap();
    assert_eq!(sol.method, IkMethod::Analytic);
    // The flipped shoulder leaves the wrist centre out of reach here: 4 of the 8 branches exist,
    // and all 4 are within the tutorial's limits (ViSP: 4 valid solutions).
    assert_eq!(sol.all.len(), 4, "{:?}", sol.all);
    assert_eq!(sol.valid.len(), 4, "valid solutions: {:?}", sol.valid);
    let q = sol.best();
    for i in 0..6 {
        let d = q[i].to_degrees();
        assert!(
            (d - VISP_Q0_DEG[i]).abs() < 5e-7,
            "joint {}: {d:.9}° vs ViSP {}°",
            i + 1,
            VISP_Q0_DEG[i]
        );
    }
    for s in &sol.all {
        let err = (arm.fmc(s).to_homogeneous() - f_m_c0.to_homogeneous()).amax();
        assert!(err < 1e-12, "solution {s:?} misses the pose by {err:e}");
    }
}

#[test]
fn analytic_ik_recovers_random_configurations() {
    let arm = Arm::viper850().unwrap();
    let mut s = 3u64;
    for _ in 0..200 {
        let q = random_joints(&mut s, 3.0);
        if q[4].abs() < 0.05 {
            continue; // wrist singular: q4, q6 not unique
        }
        let target = arm.fme(&q);
        let (all, method) = arm.ik_flange_all(&target);
        assert_eq!(method, IkMethod::Analytic);
        assert!(!all.is_empty() && all.len() <= 8);
        let wrapped = |a: f64| {
            (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
        };
        let found = all.iter().any(|c| (c - q).map(wrapped).amax() < 1e-8);
        assert!(found, "q = {q:?} not among {all:?}");
        for c in &all {
            assert!((arm.fme(c).to_homogeneous() - target.to_homogeneous()).amax() < 1e-11);
        }
    }
}

#[test]
fn numeric_ik_on_the_urdf_finds_the_same_nearest_solution() {
    let urdf = Arm::viper850_urdf().unwrap();
    let dh = Arm::viper850().unwrap();
    // The URDF alone has no rest/weights: take the DH description's (ViSP's).
    let urdf = Arm {
        rest: dh.rest,
        ik_weights: dh.ik_weights,
        ..urdf
    };
    let f_m_c0 = f_m_o() * c_m_o0().inverse();
    let num = urdf.ik_camera(&f_m_c0).unwrap();
    assert_eq!(num.method, IkMethod::Numeric);
    let ana = dh.ik_camera(&f_m_c0).unwrap();
    assert!(
        (num.best() - ana.best()).amax() < 1e-9,
        "{:?} vs {:?}",
        num.best(),
        ana.best()
    );
    assert_eq!(num.valid.len(), ana.valid.len());
}

#[test]
fn unreachable_pose_is_an_error_not_a_panic() {
    let arm = Arm::viper850().unwrap();
    let far = nalgebra::Isometry3::translation(3.0, 0.0, 0.0);
    let e = arm.ik_flange(&far).unwrap_err().to_string();
    assert!(e.contains("out of reach"), "{e}");
    let _ = Joints::zeros();
}
