//! Initial pose, target motion, Euler steps, the Jacobian, speed scaling and the reach events.

use super::*;

#[test]
fn initial_pose_is_the_ik_of_fmo_times_cmo_inverse() {
    let p = Params::default();
    let (b2t, c_m_o) = (p.base_to_target, p.initial_pose);
    let mut d = Drive::new(p);
    assert!(d.output([0.0; 6]).is_empty());
    let want_fmc = theta_u_pose(&b2t) * theta_u_pose(&c_m_o).inverse();
    assert_pose(&pose_of(d.out("camera_pose")), &want_fmc, 1e-9, "fMc(0)");
    assert_pose(
        &pose_of(d.out("target_pose")),
        &theta_u_pose(&b2t),
        1e-15,
        "fMo(0)",
    );
    // The target origin in the camera frame is cMo's translation; its depth is cMo's z.
    assert_close(d.out("target_camera"), &c_m_o[..3], 1e-9, "cPo");
    assert_close(d.out("depth"), &[c_m_o[2]], 1e-9, "Z");
    // q is the block's joints, and the camera pose is the arm's FK of them.
    let q = d.q();
    assert_eq!(d.block.joints(), &q);
    assert_pose(&viper().fmc(&q), &want_fmc, 1e-9, "FK(q0)");
    assert_eq!(d.block.arm().name, viper().name);
    // No motion commanded: nothing moves.
    assert_close(d.out("qdot"), &[0.0; 6], 0.0, "qdot");
    assert_close(d.out("camera_twist"), &[0.0; 6], 0.0, "twist");
    assert_eq!(d.out("speed_scale"), &[1.0]);
    assert!(d.update().is_empty());
    d.output([0.0; 6]);
    assert_eq!(d.q(), q);
}

#[test]
fn target_moves_by_its_velocity_and_sinusoid_in_the_base_frame() {
    let p = Params {
        target_velocity: [0.1, -0.05, 0.02],
        target_amplitude: [0.03, 0.02, -0.01],
        target_omega: [2.0, 3.0, 5.0],
        target_phase: [0.3, -0.5, 1.1],
        ..Params::default()
    };
    let (b2t, c_m_o) = (p.base_to_target, p.initial_pose);
    let (v, a, w, ph) = (
        p.target_velocity,
        p.target_amplitude,
        p.target_omega,
        p.target_phase,
    );
    let f_m_c = theta_u_pose(&b2t) * theta_u_pose(&c_m_o).inverse();
    let mut d = Drive::new(p);
    for k in 0..40 {
        d.output([0.0; 6]);
        let t = k as f64 * DT;
        let pos: Vec<f64> = (0..3)
            .map(|i| b2t[i] + v[i] * t + a[i] * ((w[i] * t + ph[i]).sin() - ph[i].sin()))
            .collect();
        let vel = Vector3::from_fn(|i, _| v[i] + a[i] * w[i] * (w[i] * t + ph[i]).cos());
        let fmo = pose_of(d.out("target_pose"));
        assert_close(
            &d.out("target_pose")[..3],
            &pos,
            1e-14,
            "fMo(t) translation",
        );
        // The target keeps its orientation.
        assert!(fmo.rotation.angle_to(&theta_u_pose(&b2t).rotation) < 1e-15);
        let p_c = f_m_c.inverse() * nalgebra::Point3::new(pos[0], pos[1], pos[2]);
        let v_c = f_m_c.inverse().rotation * vel;
        assert_close(d.out("target_camera"), p_c.coords.as_slice(), 1e-9, "cP(t)");
        assert_close(d.out("depth"), &[p_c.z], 1e-9, "Z(t)");
        assert_close(d.out("target_velocity"), v_c.as_slice(), 1e-9, "cv_P(t)");
        d.update();
    }
}

/// The camera twist of unit joint rates by central differences of fMc(q) (camera frame).
pub(crate) fn jacobian_by_differences(arm: &Arm, q: &Vector6<f64>) -> Matrix6<f64> {
    let h = 1e-6;
    let m0 = arm.fmc(q);
    let mut j = Matrix6::zeros();
    for c in 0..6 {
        let mut qp = *q;
        let mut qm = *q;
        qp[c] += h;
        qm[c] -= h;
        let (mp, mm) = (arm.fmc(&qp), arm.fmc(&qm));
        let v = m0.rotation.inverse() * (mp.translation.vector - mm.translation.vector) / (2.0 * h);
        let w = (mm.rotation.inverse() * mp.rotation).scaled_axis() / (2.0 * h);
        let w = m0.rotation.inverse() * (mm.rotation * w);
        for r in 0..3 {
            j[(r, c)] = v[r];
            j[(r + 3, c)] = w[r];
        }
    }
    j
}

#[test]
fn joints_step_by_euler_and_the_jacobian_maps_them_to_the_camera_twist() {
    let arm = viper();
    let mut d = Drive::new(Params::default());
    for _ in 0..5 {
        let q = d.q_after_output(RATES);
        let jac = Matrix6::from_row_slice(d.out("jacobian"));
        let fd = jacobian_by_differences(&arm, &q);
        assert!(
            (jac - fd).amax() < 1e-7,
            "cJe vs differences: {:e}",
            (jac - fd).amax()
        );
        assert_eq!(jac, arm.fmc_cje(&q).1, "cJe exactly the arm's");
        let w = jac.determinant().abs();
        assert!((d.out("manipulability")[0] - w).abs() <= 1e-15 * w.max(1.0));
        assert!((w - arm.manipulability(&q)).abs() < 1e-12);
        // The stepper reports the applied rates as (q_{k+1} − q_k)/dt: rounding of q ≈ 1 rad over
        // dt = 0.01 s leaves ~1e-14 rad/s.
        assert_close(d.out("qdot"), &RATES, 1e-12, "applied rates");
        let twist = jac * Vector6::from_column_slice(d.out("qdot"));
        assert_close(d.out("camera_twist"), twist.as_slice(), 1e-15, "ν = cJe q̇");
        assert_pose(
            &pose_of(d.out("camera_pose")),
            &arm.fmc(&q),
            1e-12,
            "fMc(q)",
        );
        assert!(d.update().is_empty());
        d.output(RATES);
        let want = q + DT * Vector6::from_column_slice(&RATES);
        assert_close(d.out("q"), want.as_slice(), 1e-15, "q + dt q̇");
    }
}

impl Drive {
    pub(crate) fn q_after_output(&mut self, qdot: [f64; 6]) -> Vector6<f64> {
        self.output(qdot);
        self.q()
    }
}

#[test]
fn whole_vector_speed_scaling_and_its_event() {
    let p = Params {
        joint_velocity_max: Some(FloatOrArray(vec![0.5])),
        ..Params::default()
    };
    let mut d = Drive::new(p);
    let q0 = d.q_after_output([0.0; 6]);
    // Under the limit: scale 1, no event (also at exactly the limit).
    let slow = [0.5, -0.2, 0.1, 0.0, 0.3, -0.4];
    d.output(slow);
    assert_eq!(d.out("speed_scale"), &[1.0]);
    assert!(d.update().is_empty());
    // Over it: the whole vector scaled by min q̇_max/|q̇_i| = 0.5/2 (joint 2), the event raised.
    let fast = [1.0, -2.0, 0.5, 0.0, 0.25, 0.0];
    let q1 = d.q_after_output(fast);
    assert_close(
        &q1.as_slice()[..1],
        &[q0[0] + DT * 0.5],
        1e-15,
        "q after the slow step",
    );
    assert_eq!(d.out("speed_scale"), &[0.25]);
    let scaled: Vec<f64> = fast.iter().map(|x| 0.25 * x).collect();
    assert_close(
        d.out("qdot"),
        &scaled,
        1e-12,
        "scaled rates (as (q_{k+1} − q_k)/dt)",
    );
    assert_eq!(d.update(), ["joint_speed_saturated"]);
    d.output([0.0; 6]);
    let want: Vec<f64> = (0..6).map(|i| q1[i] + DT * scaled[i]).collect();
    assert_close(d.out("q"), &want, 1e-15, "q after the scaled step");
}

#[test]
fn joint_velocity_max_per_joint_and_zero_for_off() {
    // Six limits: joint 3's (0.1) is the tightest relative to its rate.
    let p = Params {
        joint_velocity_max: Some(FloatOrArray(vec![1.0, 1.0, 0.1, 1.0, 1.0, 1.0])),
        ..Params::default()
    };
    let mut d = Drive::new(p);
    d.output([0.5, 0.0, 0.4, 0.0, 0.0, 0.0]);
    assert_eq!(d.out("speed_scale"), &[0.25]);
    // 0 turns the scaling off: any rate passes (the robot's own 0.7 rad/s would scale 10 rad/s).
    let p = Params {
        joint_velocity_max: Some(FloatOrArray(vec![0.0])),
        ..Params::default()
    };
    let mut d = Drive::new(p);
    d.output([10.0, -10.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(d.out("speed_scale"), &[1.0]);
    let mut d = Drive::new(Params::default());
    d.output([7.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!((d.out("speed_scale")[0] - 0.1).abs() < 1e-15);
    for bad in [vec![-0.1], vec![f64::NAN], vec![1.0; 5]] {
        let p = Params {
            joint_velocity_max: Some(FloatOrArray(bad.clone())),
            ..Params::default()
        };
        let e = ArmPlant::new(p)
            .err()
            .unwrap_or_else(|| panic!("{bad:?} accepted"));
        assert!(e.to_string().contains("joint_velocity_max"), "{e}");
    }
}

#[test]
fn non_finite_rates_are_an_event_and_count_as_zero() {
    let mut d = Drive::new(Params::default());
    let q0 = d.q_after_output([f64::NAN, 0.1, 0.0, 0.0, 0.0, 0.0]);
    assert_close(d.out("qdot"), &[0.0; 6], 0.0, "applied");
    assert_eq!(d.update(), ["input_nonfinite"]);
    d.output(RATES);
    assert_eq!(d.q(), q0);
    assert!(d.update().is_empty());
}

#[test]
fn singularity_event_below_manipulability_min_only() {
    let arm = viper();
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let w = arm.fmc_cje(&q0).1.determinant().abs();
    assert!(
        w > 2e-3,
        "the default pose is not near a singularity: w = {w}"
    );
    for (min, raised) in [(w, false), (w * (1.0 + 1e-9), true), (0.0, false)] {
        let mut d = Drive::new(Params {
            manipulability_min: min,
            ..Params::default()
        });
        let ev = d.output([0.0; 6]);
        assert_eq!(
            ev.contains(&"singularity_near"),
            raised,
            "min {min} vs w {w}"
        );
    }
}

/// The distance the block's reach test compares: |fMo(0).t − joint 1's origin| against the sum
/// of the fixed distances between consecutive joint origins, the flange and the camera (m).
fn reach_and_distance(arm: &Arm, b2t: &[f64; 6]) -> (f64, f64) {
    let j = &arm.chain.joints;
    let mut reach: f64 = j[1..]
        .iter()
        .map(|x| x.origin.translation.vector.norm())
        .sum();
    // Summed in this order, the block's threshold and this one are the same f64.
    reach += arm.chain.tool.translation.vector.norm() + arm.e_m_c.translation.vector.norm();
    let shoulder = (arm.chain.base * j[0].origin).translation.vector;
    let dist = (Vector3::new(b2t[0], b2t[1], b2t[2]) - shoulder).norm();
    (reach, dist)
}

#[test]
fn target_out_of_reach_beyond_reach_plus_standoff() {
    // A Viper whose first joint sits 0.2 m above the base, so that the shoulder is not the origin.
    let urdf = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/viper850.urdf"
    ))
    .unwrap();
    let first = r#"<origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>"#;
    assert!(urdf.contains(first));
    let raised_urdf = urdf.replacen(first, r#"<origin xyz="0.0 0.0 0.2" rpy="0.0 0.0 0.0"/>"#, 1);
    let path = std::env::temp_dir().join(format!("mutants_arm_plant_{}.urdf", std::process::id()));
    std::fs::write(&path, raised_urdf).unwrap();
    let robot = path.to_str().unwrap().to_string();
    let arm = Arm::load(&robot).unwrap();
    assert!(
        (arm.chain.base * arm.chain.joints[0].origin)
            .translation
            .vector
            .z
            == 0.2
    );
    let b2t = [1.5, -0.4, 0.9, 0.0, 0.0, 0.0];
    let (reach, dist) = reach_and_distance(&arm, &b2t);
    assert!(
        reach > 1.0 && dist > reach,
        "reach {reach}, distance {dist}"
    );
    let q0 = [0.1, -0.6, 1.2, 0.0, 0.5, 0.2];
    let mk = |standoff: f64| Params {
        robot: robot.clone(),
        initial_joints: q0.to_vec(),
        base_to_target: b2t,
        standoff,
        ..Params::default()
    };
    let margin = dist - reach;
    // A standoff that puts the threshold exactly on the distance: not out of reach (`>`).
    let mut exact = margin;
    for _ in 0..64 {
        if reach + exact == dist {
            break;
        }
        exact = if reach + exact < dist {
            f64::from_bits(exact.to_bits() + 1)
        } else {
            f64::from_bits(exact.to_bits() - 1)
        };
    }
    assert_eq!(reach + exact, dist);
    for (standoff, raised) in [
        (0.0, true),
        (margin - 1e-9, true),
        (exact, false),
        (margin + 1e-9, false),
    ] {
        let mut d = Drive::new(mk(standoff));
        let ev = d.output([0.0; 6]);
        assert_eq!(
            ev.contains(&"target_out_of_reach"),
            raised,
            "standoff {standoff}, margin {margin}"
        );
        assert_close(d.out("q"), &q0, 0.0, "initial_joints");
    }
    let _ = std::fs::remove_file(&path);
    // The default scene is within reach.
    let mut d = Drive::new(Params::default());
    assert!(d.output([0.0; 6]).is_empty());
}
