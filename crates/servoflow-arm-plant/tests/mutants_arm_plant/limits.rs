//! Joint limits, robot overrides, DH tables, contacts and registration.

use super::motion::jacobian_by_differences;
use super::*;

#[test]
fn joint_limit_reached_then_frozen() {
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let mut max: Vec<f64> = q0.iter().map(|x| x + 1.0).collect();
    max[0] = q0[0] + 0.015;
    let min: Vec<f64> = q0.iter().map(|x| x - 1.0).collect();
    let mut d = Drive::new(Params {
        joint_min: min,
        joint_max: max.clone(),
        ..Params::default()
    });
    let mut seen = Vec::new();
    for _ in 0..6 {
        d.output([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        seen.push(d.update());
    }
    d.output([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let flat: Vec<&str> = seen.iter().flatten().copied().collect();
    let first_limit = flat.iter().position(|e| *e == "joint_limit_reached");
    let first_frozen = flat.iter().position(|e| *e == "joint_limit_frozen");
    assert!(
        matches!((first_limit, first_frozen), (Some(a), Some(b)) if a < b),
        "events per tick: {seen:?}"
    );
    // Frozen on the limit.
    assert!(
        (d.q()[0] - max[0]).abs() < 1e-12,
        "q0 = {} vs max {}",
        d.q()[0],
        max[0]
    );
}

#[test]
fn limits_and_rest_override_the_robot() {
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    // initial_joints outside joint_min/joint_max is rejected; inside it is used.
    let tight: Vec<f64> = q0.iter().map(|x| x + 0.5).collect();
    let e = ArmPlant::new(Params {
        joint_min: tight.clone(),
        initial_joints: q0.as_slice().to_vec(),
        ..Params::default()
    })
    .err()
    .expect("q0 below joint_min");
    assert!(e.to_string().contains("initial_joints"), "{e}");
    let e = ArmPlant::new(Params {
        joint_max: q0.iter().map(|x| x - 0.5).collect(),
        initial_joints: q0.as_slice().to_vec(),
        ..Params::default()
    })
    .err()
    .expect("q0 above joint_max");
    assert!(e.to_string().contains("initial_joints"), "{e}");
    // min = max for a joint is rejected.
    let e = ArmPlant::new(Params {
        joint_min: q0.as_slice().to_vec(),
        joint_max: q0.as_slice().to_vec(),
        initial_joints: q0.as_slice().to_vec(),
        ..Params::default()
    })
    .err()
    .expect("min = max");
    assert!(e.to_string().contains("joint 1 has min"), "{e}");
    for (name, p) in [
        (
            "joint_min",
            Params {
                joint_min: vec![-1.0; 5],
                ..Params::default()
            },
        ),
        (
            "joint_max",
            Params {
                joint_max: vec![1.0; 5],
                ..Params::default()
            },
        ),
        (
            "ik_rest",
            Params {
                ik_rest: vec![0.0; 5],
                ..Params::default()
            },
        ),
        (
            "initial_joints",
            Params {
                initial_joints: vec![0.0; 5],
                ..Params::default()
            },
        ),
    ] {
        let e = ArmPlant::new(p).err().expect(name);
        assert!(e.to_string().contains(name), "{name}: {e}");
    }
    // ik_rest picks the IK solution nearest it: rest at another solution selects that one.
    let p = Params::default();
    let arm = viper();
    let f_m_c = theta_u_pose(&p.base_to_target) * theta_u_pose(&p.initial_pose).inverse();
    let sols = arm.ik_camera(&f_m_c).unwrap();
    let other = sols
        .valid
        .iter()
        .find(|s| (*s - q0).amax() > 0.5)
        .copied()
        .expect("a second IK solution");
    let mut d = Drive::new(Params {
        ik_rest: other.as_slice().to_vec(),
        ..Params::default()
    });
    let q = d.q_after_output([0.0; 6]);
    assert!((q - other).amax() < 1e-9, "{q:?} vs {other:?}");
    assert_pose(
        &pose_of(d.out("camera_pose")),
        &f_m_c,
        1e-9,
        "fMc at the other solution",
    );
}

/// Standard DH: T_i = Rz(q_i + θ_i) Tz(d_i) Tx(a_i) Rx(α_i), written out as matrices.
fn dh(a: f64, d: f64, alpha: f64, theta: f64) -> nalgebra::Matrix4<f64> {
    let (ct, st, ca, sa) = (theta.cos(), theta.sin(), alpha.cos(), alpha.sin());
    nalgebra::Matrix4::new(
        ct,
        -st * ca,
        st * sa,
        a * ct,
        st,
        ct * ca,
        -ct * sa,
        a * st,
        0.0,
        sa,
        ca,
        d,
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

#[test]
fn a_dh_table_replaces_the_robot_with_its_flange_row() {
    let rows = vec![
        vec![0.1, 0.3, -1.2, 0.0],
        vec![0.4, 0.0, 0.0, -0.3],
        vec![0.05, 0.02, 1.0, 0.2],
        vec![0.0, 0.35, -1.4, 0.0],
        vec![0.0, 0.0, 1.3, 0.1],
        vec![0.0, 0.12, 0.0, 0.0],
        vec![0.01, 0.05, 0.2, 0.4],
    ];
    let q = [0.2, -0.4, 0.7, 0.1, -0.5, 0.3];
    for n in [6, 7] {
        let mut d = Drive::new(Params {
            dh: rows[..n].to_vec(),
            initial_joints: q.to_vec(),
            camera_mount: Some([0.0; 6]),
            ..Params::default()
        });
        d.output([0.0; 6]);
        let mut m = nalgebra::Matrix4::<f64>::identity();
        for (i, r) in rows[..n].iter().enumerate() {
            let qi = if i < 6 { q[i] } else { 0.0 };
            m *= dh(r[0], r[1], r[2], qi + r[3]);
        }
        let got = pose_of(d.out("camera_pose")).to_homogeneous();
        assert!((got - m).amax() < 1e-12, "{n} rows: {got} vs {m}");
    }
    // A camera mount moves the camera by eMc.
    let mount = [0.01, -0.02, 0.05, 0.0, 0.0, 0.3];
    let mut d = Drive::new(Params {
        dh: rows[..6].to_vec(),
        initial_joints: q.to_vec(),
        camera_mount: Some(mount),
        ..Params::default()
    });
    d.output([0.0; 6]);
    let mut m = nalgebra::Matrix4::<f64>::identity();
    for (i, r) in rows[..6].iter().enumerate() {
        m *= dh(r[0], r[1], r[2], q[i] + r[3]);
    }
    let want: nalgebra::Matrix4<f64> = m * theta_u_pose(&mount).to_homogeneous();
    let got = pose_of(d.out("camera_pose")).to_homogeneous();
    assert!((got - want).amax() < 1e-12, "with eMc: {got} vs {want}");
    // The camera twist of the mounted camera is cVe eJe q̇: check against differences.
    let jac = Matrix6::from_row_slice(d.out("jacobian"));
    let arm = d.block.arm().clone();
    let fd = jacobian_by_differences(&arm, &Vector6::from_column_slice(&q));
    assert!((jac - fd).amax() < 1e-7);
    // Wrong sizes are errors naming the table.
    for bad in [rows[..5].to_vec(), {
        let mut r = rows[..6].to_vec();
        r[2] = vec![0.1, 0.2, 0.3];
        r
    }] {
        let e = ArmPlant::new(Params {
            dh: bad,
            initial_joints: q.to_vec(),
            ..Params::default()
        })
        .err()
        .expect("bad table");
        assert!(e.to_string().contains("dh"), "{e}");
    }
    let e = ArmPlant::new(Params {
        dh: {
            let mut r = rows.clone();
            r[6] = vec![0.1, 0.2];
            r
        },
        initial_joints: q.to_vec(),
        ..Params::default()
    })
    .err()
    .expect("bad flange row");
    assert!(e.to_string().contains("row 7"), "{e}");
}

#[test]
fn contacts_only_with_physics_step() {
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let arm = viper();
    let cam = arm.fmc(&q0).translation.vector;
    // The target card on the camera: a contact when stepping, none when only posing the bodies.
    let on_camera = [cam.x, cam.y, cam.z, 0.0, 0.0, 0.0];
    for (physics, want) in [(Physics::Step, true), (Physics::PoseUpdate, false)] {
        let mut d = Drive::new(Params {
            initial_joints: q0.as_slice().to_vec(),
            base_to_target: on_camera,
            physics,
            ..Params::default()
        });
        let mut any = false;
        for _ in 0..3 {
            d.output([0.0; 6]);
            any |= d.update().contains(&"link_target_contact");
        }
        assert_eq!(any, want, "{physics:?}");
    }
    // A floor above the arm touches its links; one far below does not; neither touches the target.
    for (floor, want) in [(5.0, true), (-5.0, false)] {
        let mut d = Drive::new(Params {
            physics: Physics::Step,
            floor_z: Some(floor),
            ..Params::default()
        });
        for k in 0..3 {
            d.output([0.0; 6]);
            let ev = d.update();
            assert_eq!(
                ev.contains(&"link_scene_contact"),
                want,
                "floor {floor}, tick {k}"
            );
            assert!(
                !ev.contains(&"link_target_contact"),
                "floor {floor}, tick {k}: {ev:?}"
            );
        }
    }
}

#[test]
fn registered_under_its_names() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_arm_plant::register(&mut reg);
    for name in ["arm_plant", "resolved_rate"] {
        assert!(reg.get(name).is_some(), "{name} not registered");
    }
}

#[test]
fn contacts_are_those_of_the_poses_the_tick_outputs() {
    // The target card crosses the camera along the optical axis at 10 m/s: at t = 0.03 s (tick 3)
    // its origin is on the camera centre; 0.1 m (one sample) before or after, the ball (0.03 m)
    // and the card (0.004 m thick) are apart. `update` of tick k moves the bodies towards their
    // poses at t_{k+1} with a rapier step, whose contact detection runs on the poses it starts
    // from: those of t_k (placed by the previous update, or by `allocate` for tick 0), the poses
    // the block outputs at tick k. So the first contact is the event of tick 3 (later ones are
    // the card behind the camera, among the links).
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let f_m_c = viper().fmc(&q0);
    let z_c = f_m_c.rotation * Vector3::z();
    let start = f_m_c.translation.vector + 0.3 * z_c;
    // The card faces the camera: its normal (target z) along the optical axis.
    let r = f_m_c.rotation.scaled_axis();
    let mut d = Drive::new(Params {
        initial_joints: q0.as_slice().to_vec(),
        base_to_target: [start.x, start.y, start.z, r.x, r.y, r.z],
        target_velocity: [-10.0 * z_c.x, -10.0 * z_c.y, -10.0 * z_c.z],
        target_half_size: 0.05,
        physics: Physics::Step,
        ..Params::default()
    });
    let mut contact = Vec::new();
    for _ in 0..8 {
        d.output([0.0; 6]);
        contact.push(d.update().contains(&"link_target_contact"));
    }
    assert_eq!(
        contact[..4],
        [false, false, false, true],
        "contact per tick"
    );
}

#[test]
fn the_last_link_is_a_capsule_to_the_flange() {
    // A 1 cm card halfway between joint 6's origin (the wrist centre) and the flange, 90 mm from
    // each: only the last link's capsule (radius 40 mm, wrist centre to flange) touches it; the
    // camera ball (30 mm, 46 mm off the flange axis) and the forearm (beyond the wrist centre)
    // do not.
    let q0 = Drive::new(Params::default()).q_after_output([0.0; 6]);
    let arm = viper();
    let flange = arm.fme(&q0).translation.vector;
    let mut m = arm.chain.base;
    for (j, qi) in arm.chain.joints.iter().zip(q0.iter()) {
        m = m * j.origin * UnitQuaternion::from_axis_angle(&j.axis, *qi);
    }
    let wrist = m.translation.vector;
    let mid = 0.5 * (wrist + flange);
    assert!(
        (flange - wrist).norm() > 0.15,
        "last link {} m",
        (flange - wrist).norm()
    );
    let cam = arm.fmc(&q0).translation.vector;
    assert!(
        (cam - mid).norm() > 0.03 + 0.02,
        "camera {} m away",
        (cam - mid).norm()
    );
    for (at, want) in [(mid, true), (mid + Vector3::new(0.0, 0.0, 0.5), false)] {
        let mut d = Drive::new(Params {
            initial_joints: q0.as_slice().to_vec(),
            base_to_target: [at.x, at.y, at.z, 0.0, 0.0, 0.0],
            target_half_size: 0.005,
            physics: Physics::Step,
            ..Params::default()
        });
        let mut seen = Vec::new();
        for _ in 0..3 {
            d.output([0.0; 6]);
            seen.push(d.update().contains(&"link_target_contact"));
        }
        assert_eq!(seen, [want; 3], "card at {at:?} (want {want})");
    }
}
