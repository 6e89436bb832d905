//! ViSP parity beyond the tutorial: other step sizes, joint-speed saturation, another pose, and the
//! limit policies hitting a limit (`stop`: the `_visp` traces, ViSP 3.5's code; `stop_at_limit`: the `_spec` traces, arm.md §1 read literally), plus the IK
//! checks, against `tests/data/visp/arm_*.csv` (README there).

mod common;

use std::f64::consts::{FRAC_PI_2, FRAC_PI_3, PI};

use common::{cd_m_o, features, interaction, pose_tu};
use nalgebra::{DVector, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use servoflow_arm::{Arm, JointIbvs, JointStepper, Joints, LimitPolicy};

fn csv(name: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let path = format!(
        "{}/../../tests/data/visp/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn rxyz(t: [f64; 3], a: f64, b: f64, c: f64) -> Isometry3<f64> {
    let r = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), c);
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), r)
}

struct Case {
    file: &'static str,
    f_m_o: Isometry3<f64>,
    c_m_o0: Isometry3<f64>,
    cd_m_o: Isometry3<f64>,
    lambda: f64,
    dt: f64,
    limit: Option<(usize, bool, f64)>, // joint, upper, degrees
    policy: LimitPolicy,
}

fn tutorial(file: &'static str, lambda: f64, dt: f64) -> Case {
    Case {
        file,
        f_m_o: rxyz([0.40, 0.0, -0.15], -PI, 0.0, FRAC_PI_2),
        c_m_o0: common::c_m_o0(),
        cd_m_o: cd_m_o(),
        lambda,
        dt,
        limit: None,
        policy: LimitPolicy::Stop,
    }
}

fn run(case: &Case) -> f64 {
    let (h, rows) = csv(case.file);
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (cq, cqd, cs, cl) = (
        col("q1"),
        col("qdot1"),
        col("sat_scale"),
        col("limit_state"),
    );
    let mut arm = Arm::viper850().unwrap();
    let mut q = arm
        .ik_camera(&(case.f_m_o * case.c_m_o0.inverse()))
        .unwrap()
        .best();
    if let Some((j, upper, d)) = case.limit {
        if upper {
            arm.limits.max[j] = d.to_radians();
        } else {
            arm.limits.min[j] = d.to_radians();
        }
    }
    let mut st = JointStepper::new(arm.limits, arm.qdot_max, case.policy);
    let mut ibvs = JointIbvs::new(8);
    let (s_star, _) = features(&case.cd_m_o);
    let mut worst: f64 = 0.0;
    for (k, r) in rows.iter().enumerate() {
        let dq = (q - Joints::from_fn(|i, _| r[cq + i])).amax();
        worst = worst.max(dq);
        assert!(dq < 1e-6, "{} row {k}: q differs by {dq:e} rad", case.file);
        let state = match st.frozen_on() {
            None => 0.0,
            Some(j) if q[j] >= arm.limits.max[j] => (j + 1) as f64,
            Some(j) => -((j + 1) as f64),
        };
        assert_eq!(state, r[cl], "{} row {k}: limit state", case.file);
        let (f_m_c, cje) = arm.fmc_cje(&q);
        let (s, z) = features(&(f_m_c.inverse() * case.f_m_o));
        let ke: DVector<f64> = -case.lambda * (&s - &s_star);
        let (qdot, _) = ibvs.rate(&interaction(&s, &z), &cje, &ke);
        let dqd = (qdot - Joints::from_fn(|i, _| r[cqd + i])).amax();
        assert!(dqd < 1e-6, "{} row {k}: q̇ differs by {dqd:e}", case.file);
        let rep = st.step(&mut q, &qdot, case.dt);
        assert!(
            (rep.speed_scale - r[cs]).abs() < 1e-9,
            "{} row {k}: scale {} vs {}",
            case.file,
            rep.speed_scale,
            r[cs]
        );
    }
    worst
}

#[test]
fn other_step_sizes_match_visp() {
    for (f, dt) in [
        ("arm_tut_dt002_n300.csv", 0.02),
        ("arm_tut_dt005_n120.csv", 0.05),
    ] {
        let w = run(&tutorial(f, 0.5, dt));
        eprintln!("{f}: worst {w:e} rad");
    }
}

#[test]
fn joint_speed_saturation_matches_visp() {
    let w = run(&tutorial("arm_sat_current.csv", 1.5, 0.04));
    eprintln!("arm_sat_current: worst {w:e} rad");
}

#[test]
fn second_pose_matches_visp() {
    let d = PI / 180.0;
    let case = Case {
        file: "arm_pose2_current.csv",
        f_m_o: rxyz([0.55, 0.20, -0.05], -PI, 0.15, FRAC_PI_3),
        c_m_o0: pose_tu([-0.10, 0.08, 0.9], [-12.0 * d, 8.0 * d, -35.0 * d]),
        cd_m_o: pose_tu([0.02, 0.0, 0.6], [0.0, 0.0, 5.0 * d]),
        lambda: 0.5,
        dt: 0.04,
        limit: None,
        policy: LimitPolicy::Stop,
    };
    let w = run(&case);
    eprintln!("arm_pose2_current: worst {w:e} rad");
}

#[test]
fn stop_at_limit_policy_on_a_limit_matches_the_spec_traces() {
    for (file, limit) in [
        ("arm_limit_q1min_spec.csv", (0, false, 20.0)),
        ("arm_limit_q3max_spec.csv", (2, true, 170.0)),
    ] {
        let case = Case {
            limit: Some(limit),
            policy: LimitPolicy::StopAtLimit,
            ..tutorial(file, 0.5, 0.04)
        };
        let w = run(&case);
        eprintln!("{file}: worst {w:e} rad");
    }
}

#[test]
fn stop_policy_on_a_limit_matches_visp_code_traces() {
    for (file, limit) in [
        ("arm_limit_q1min_visp.csv", (0, false, 20.0)),
        ("arm_limit_q3max_visp.csv", (2, true, 170.0)),
    ] {
        let case = Case {
            limit: Some(limit),
            policy: LimitPolicy::Stop,
            ..tutorial(file, 0.5, 0.04)
        };
        let w = run(&case);
        eprintln!("{file}: worst {w:e} rad");
    }
}

#[test]
fn ik_checks_match_visp_counts_and_nearest_solutions() {
    let (h, rows) = csv("arm_ik_checks.csv");
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (cp, cn, cnear, cm, cq) = (
        col("pose"),
        col("nbsol"),
        col("is_nearest"),
        col("fMc_00"),
        col("q1"),
    );
    let arm = Arm::viper850().unwrap();
    let poses = rows.iter().map(|r| r[cp] as usize).max().unwrap() + 1;
    for p in 0..poses {
        let mine: Vec<&Vec<f64>> = rows.iter().filter(|r| r[cp] as usize == p).collect();
        let r = mine[0];
        let m = |i: usize, j: usize| r[cm + 4 * i + j];
        let rot = Rotation3::from_matrix(&Matrix3::from_fn(m));
        let f_m_c = Isometry3::from_parts(
            Translation3::new(m(0, 3), m(1, 3), m(2, 3)),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        let sol = arm.ik_camera(&f_m_c).unwrap();
        assert_eq!(sol.valid.len(), r[cn] as usize, "pose {p}: valid solutions");
        for row in &mine {
            let q = Joints::from_fn(|i, _| row[cq + i]);
            // Same configuration up to 2π per joint: ViSP may pick the other representative of a
            // joint whose range exceeds 2π (q4: ±190°); the nearest below is compared exactly.
            let wrapped = |a: f64| (a + PI).rem_euclid(2.0 * PI) - PI;
            assert!(
                sol.valid.iter().any(|v| (v - q).map(wrapped).amax() < 1e-7),
                "pose {p}: ViSP's {q:?} not found"
            );
        }
        let near = mine.iter().find(|row| row[cnear] == 1.0).unwrap();
        let qn = Joints::from_fn(|i, _| near[cq + i]);
        assert!(
            (sol.best() - qn).amax() < 1e-7,
            "pose {p}: nearest {:?} vs ViSP {qn:?}",
            sol.best()
        );
    }
}

#[test]
fn fk_and_jacobians_match_visp_get_fme_fmc_eje() {
    let (h, rows) = csv("arm_fk_jacobian.csv");
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let dh = Arm::viper850().unwrap();
    let urdf = Arm::viper850_urdf().unwrap();
    let mut worst: f64 = 0.0;
    for r in &rows {
        let q = Joints::from_fn(|i, _| r[col("q1") + i]);
        for arm in [&dh, &urdf] {
            let (f_m_e, e_j_e) = arm.chain.fme_eje(&q);
            let (me, mc) = (f_m_e.to_homogeneous(), arm.fmc(&q).to_homogeneous());
            for i in 0..3 {
                for j in 0..4 {
                    worst = worst.max((me[(i, j)] - r[col(&format!("fMe_{i}{j}"))]).abs());
                    worst = worst.max((mc[(i, j)] - r[col(&format!("fMc_{i}{j}"))]).abs());
                }
            }
            for i in 0..6 {
                for j in 0..6 {
                    worst = worst.max((e_j_e[(i, j)] - r[col(&format!("eJe_{i}{j}"))]).abs());
                }
            }
        }
    }
    eprintln!("fMe, fMc, eJe vs ViSP: worst {worst:e}");
    assert!(worst < 1e-12, "worst entry difference {worst:e}");
}
