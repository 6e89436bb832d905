//! The options of `arm_plant` that set its kinematics, its initial joints and the target, changed
//! one by one and checked against closed forms written here (docs/testing.md, "Options
//! coverage"): the standard DH product of arm.md §2, `fMc(0) = fMo·cMo(0)⁻¹` (§2), the camera
//! twist transform, the target displacement `v t + a⊙(sin(ωt + φ) − sin φ)` (interface.md).
//!
//! Tolerances: 1e-12 m / rad where the block and the reference do the same products in another
//! order; 1e-9 after the IK (an analytic solution, re-composed through the FK); 1e-8 for central
//! finite differences of step 1e-5 (truncation ~1e-10, round-off ~1e-11).

mod common;

use std::f64::consts::PI;

use common::{assert_pose, close, fk, planar, planar_params, pose7, tu, Drive};
use nalgebra::{Isometry3, Matrix3, Matrix6, Vector3};
use servoflow_arm_plant::arm_plant::{ArmPlant, Params};

const DT: f64 = 0.01;

/// The Viper 850 of arm.md §2: DH rows [a, d, α, θ_offset] and the flange row.
fn viper_rows() -> Vec<Vec<f64>> {
    let h = PI / 2.0;
    vec![
        vec![0.075, 0.335, -h, 0.0],
        vec![0.365, 0.0, 0.0, 0.0],
        vec![0.090, 0.0, -h, -PI],
        vec![0.0, 0.405, h, 0.0],
        vec![0.0, 0.0, -h, 0.0],
        vec![0.0, 0.0, 0.0, -PI],
        vec![0.0, 0.1816, 0.0, 0.0],
    ]
}

/// The camera mount eMc of arm.md §2 (translation, theta-u).
const VIPER_EMC: [f64; 6] = [
    -0.04558630174,
    -0.00134326752,
    0.001000828017,
    -0.015679929886789228,
    0.019642289769141633,
    -1.5839186263845593,
];

/// ViSP's initial joints of the arm tutorial (arm.md §2), degrees.
const TUTORIAL_DEG: [f64; 6] = [
    41.068877, -83.908197, 135.719845, -9.508247, 138.560274, -15.022597,
];

fn tutorial_q() -> Vec<f64> {
    TUTORIAL_DEG.iter().map(|d| d.to_radians()).collect()
}

fn at(p: Params) -> Drive {
    let mut d = Drive::new(p, DT);
    d.output();
    d
}

/// The camera twist (m/s, rad/s, camera frame) of q̇ = e_j, by central differences of `f`.
fn fd_jacobian(f: &dyn Fn(&[f64]) -> Isometry3<f64>, q: &[f64]) -> Matrix6<f64> {
    let eps = 1e-5;
    let m0 = f(q);
    let mut jac = Matrix6::zeros();
    for j in 0..6 {
        let moved = |s: f64| {
            let mut x = q.to_vec();
            x[j] += s * eps;
            m0.inverse() * f(&x)
        };
        let (a, b) = (moved(1.0), moved(-1.0));
        let v = (a.translation.vector - b.translation.vector) / (2.0 * eps);
        let w = (a.rotation.scaled_axis() - b.rotation.scaled_axis()) / (2.0 * eps);
        for r in 0..3 {
            jac[(r, j)] = v[r];
            jac[(r + 3, j)] = w[r];
        }
    }
    jac
}

fn jacobian(d: &Drive) -> Matrix6<f64> {
    Matrix6::from_row_slice(&d.out("jacobian"))
}

#[test]
fn dh_table_and_camera_mount_set_the_camera_pose_and_its_jacobian() {
    // An arm that is not the Viper: every a, d, α and offset non-zero, a flange row.
    let rows = vec![
        vec![0.05, 0.30, -1.2, 0.1],
        vec![0.40, 0.02, 0.3, -0.2],
        vec![0.10, -0.05, -1.5, 0.4],
        vec![0.02, 0.35, 1.4, 0.0],
        vec![0.01, 0.03, -1.6, 0.3],
        vec![0.0, 0.08, 0.2, -0.5],
        vec![0.01, 0.12, 0.1, 0.2],
    ];
    let mount = [0.03, -0.02, 0.05, 0.2, -0.1, 1.2];
    let q = [0.3, -0.8, 1.1, -0.4, 0.9, 0.6];
    let d = at(Params {
        dh: rows.clone(),
        camera_mount: Some(mount),
        initial_joints: q.to_vec(),
        base_to_target: [0.4, 0.1, 0.2, 0.0, 0.0, 0.0],
        ..Default::default()
    });
    let want = fk(&rows, &q, &tu(mount));
    assert_pose(&d.out("camera_pose"), &want, 1e-12, "fMc");
    let pc = want.inverse() * nalgebra::Point3::new(0.4, 0.1, 0.2);
    close(&d.out("target_camera"), pc.coords.as_slice(), 1e-12, "cP");
    close(&d.out("depth"), &[pc.z], 1e-12, "depth");
    let fd = fd_jacobian(&|x| fk(&rows, x, &tu(mount)), &q);
    let jac = jacobian(&d);
    assert!((jac - fd).amax() < 1e-8, "cVe·eJe {jac} vs {fd}");
    // The same table without its flange row: the flange transform is gone from fMc.
    let d = at(Params {
        dh: rows[..6].to_vec(),
        camera_mount: Some(mount),
        initial_joints: q.to_vec(),
        ..Default::default()
    });
    assert_pose(
        &d.out("camera_pose"),
        &fk(&rows[..6], &q, &tu(mount)),
        1e-12,
        "no flange",
    );
    // A table of the wrong shape is refused with the parameter's name.
    for bad in [rows[..5].to_vec(), vec![vec![0.1, 0.0, 0.0]; 6]] {
        let e = ArmPlant::new(Params {
            dh: bad,
            ..Default::default()
        })
        .err()
        .expect("refused");
        assert!(e.to_string().contains("dh"), "{e}");
    }
}

/// The twist transform cVe of cMe = (R, t): [[R, [t]×R], [0, R]].
fn twist_transform(c_m_e: &Isometry3<f64>) -> Matrix6<f64> {
    let r: Matrix3<f64> = c_m_e.rotation.to_rotation_matrix().into_inner();
    let t = c_m_e.translation.vector;
    let tx = Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0);
    let mut v = Matrix6::zeros();
    v.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    v.fixed_view_mut::<3, 3>(0, 3).copy_from(&(tx * r));
    v.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
    v
}

#[test]
fn camera_mount_is_the_camera_pose_on_the_flange() {
    let q = [0.2, -0.3, 0.5, 0.1, 0.4, -0.2];
    let mount = [0.05, 0.01, 0.08, 0.3, 0.2, -0.4];
    let flange = at(Params {
        initial_joints: q.to_vec(),
        ..planar_params()
    });
    let cam = at(Params {
        camera_mount: Some(mount),
        initial_joints: q.to_vec(),
        ..planar_params()
    });
    let f_m_e = fk(&planar(), &q, &Isometry3::identity());
    assert_pose(&flange.out("camera_pose"), &f_m_e, 1e-12, "identity mount");
    assert_pose(
        &cam.out("camera_pose"),
        &(f_m_e * tu(mount)),
        1e-12,
        "fMe·eMc",
    );
    // The Jacobian is carried to the camera by cVe, the twist transform of cMe = eMc⁻¹.
    let want = twist_transform(&tu(mount).inverse()) * jacobian(&flange);
    assert!((jacobian(&cam) - want).amax() < 1e-12, "cVe·eJe");
    // The applied camera twist is that Jacobian times the applied rates.
    let mut cam = cam;
    let qd = [0.1, -0.2, 0.3, 0.0, 0.05, 0.1];
    cam.rates(qd);
    cam.output();
    let nu = want * nalgebra::Vector6::from_column_slice(&qd);
    close(
        &cam.out("camera_twist"),
        nu.as_slice(),
        1e-12,
        "camera twist",
    );
    // The Viper's own mount when none is given (arm.md §2).
    let q = tutorial_q();
    let d = at(Params {
        initial_joints: q.clone(),
        ..Default::default()
    });
    assert_pose(
        &d.out("camera_pose"),
        &fk(&viper_rows(), &q, &tu(VIPER_EMC)),
        1e-12,
        "robot's mount",
    );
}

#[test]
fn robot_by_name_by_toml_by_urdf_and_by_dh_give_the_same_camera() {
    // arm.md §3: the same fMc and eJe from either description of the Viper 850.
    let q = tutorial_q();
    let want = fk(&viper_rows(), &q, &tu(VIPER_EMC));
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/");
    let mut jacs = Vec::new();
    for (what, p) in [
        ("name", Params::default()),
        (
            "toml",
            Params {
                robot: format!("{dir}viper850.toml"),
                ..Default::default()
            },
        ),
        (
            "urdf",
            Params {
                robot: format!("{dir}viper850.urdf"),
                ..Default::default()
            },
        ),
        (
            "dh",
            Params {
                dh: viper_rows(),
                camera_mount: Some(VIPER_EMC),
                ..Default::default()
            },
        ),
    ] {
        let d = at(Params {
            initial_joints: q.clone(),
            ..p
        });
        assert_pose(&d.out("camera_pose"), &want, 1e-12, what);
        jacs.push((what, jacobian(&d)));
    }
    let fd = fd_jacobian(&|x| fk(&viper_rows(), x, &tu(VIPER_EMC)), &q);
    for (what, j) in &jacs {
        assert!((j - fd).amax() < 1e-8, "{what}: {j} vs {fd}");
    }
    // An unknown robot is refused with the parameter's name.
    let e = ArmPlant::new(Params {
        robot: "no_such_robot".into(),
        ..Default::default()
    })
    .err()
    .expect("refused");
    assert!(e.to_string().contains("robot"), "{e}");
}

#[test]
fn initial_pose_and_base_to_target_set_the_initial_joints_by_ik() {
    for (b, c) in [
        (
            [0.40, 0.0, -0.15, 2.221441469079183, -2.221441469079183, 0.0],
            [
                0.15,
                -0.1,
                1.0,
                0.17453292519943295,
                -0.17453292519943295,
                0.8726646259971648,
            ],
        ),
        (
            [0.45, 0.05, -0.10, 2.2, -2.1, 0.1],
            [0.05, 0.08, 0.8, -0.1, 0.2, -0.3],
        ),
    ] {
        let d = at(Params {
            base_to_target: b,
            initial_pose: c,
            ..Default::default()
        });
        let want = tu(b) * tu(c).inverse();
        assert_pose(&d.out("camera_pose"), &want, 1e-9, "fMo·cMo⁻¹");
        assert_pose(&d.out("target_pose"), &tu(b), 1e-15, "fMo");
        close(&d.out("target_camera"), &c[..3], 1e-9, "cMo's translation");
        close(&d.out("depth"), &[c[2]], 1e-9, "depth");
        // The joints shown are a solution: the DH product of arm.md gives the same camera.
        let q = d.out("q");
        assert_pose(
            &d.out("camera_pose"),
            &fk(&viper_rows(), &q, &tu(VIPER_EMC)),
            1e-12,
            "FK of q",
        );
    }
    // The tutorial's pose gives ViSP's joints (arm.md §2, printed to 1e-6°).
    let d = at(Params::default());
    for (q, w) in d.out("q").iter().zip(TUTORIAL_DEG) {
        assert!((q.to_degrees() - w).abs() < 1e-6, "{q} rad vs {w}°");
    }
    // A camera pose out of reach is refused, naming `initial_pose`.
    let e = ArmPlant::new(Params {
        initial_pose: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0],
        ..Default::default()
    })
    .err()
    .expect("refused");
    assert!(e.to_string().contains("initial_pose"), "{e}");
}

#[test]
fn initial_joints_replace_the_ik() {
    let q = [0.5, -1.2, 2.0, 0.3, 1.0, -0.4];
    let d = at(Params {
        initial_joints: q.to_vec(),
        ..Default::default()
    });
    assert_eq!(d.out("q"), q.to_vec());
    assert_pose(
        &d.out("camera_pose"),
        &fk(&viper_rows(), &q, &tu(VIPER_EMC)),
        1e-12,
        "FK",
    );
    // Outside the Viper's joint limits (q2 ≤ 0), or not 6 numbers: refused.
    for bad in [vec![0.0, 0.5, 2.0, 0.0, 1.0, 0.0], vec![0.0; 5]] {
        let e = ArmPlant::new(Params {
            initial_joints: bad,
            ..Default::default()
        })
        .err()
        .expect("refused");
        assert!(e.to_string().contains("initial_joints"), "{e}");
    }
}

#[test]
fn ik_rest_chooses_among_the_solutions() {
    // The Viper's wrist flip (q4 + π, −q5, q6 + π) reaches the same flange pose; it is within the
    // tutorial limits for the tutorial's solution. With the rest configuration on it, the IK
    // keeps it instead of ViSP's nearest.
    let q = Drive::new(Params::default(), DT).out_now("q");
    let flip = [q[0], q[1], q[2], q[3] + PI, -q[4], q[5] + PI];
    let cam = fk(&viper_rows(), &q, &tu(VIPER_EMC));
    assert_pose(
        &pose7(&cam),
        &fk(&viper_rows(), &flip, &tu(VIPER_EMC)),
        1e-12,
        "premise: the flip is a solution",
    );
    let d = at(Params {
        ik_rest: flip.to_vec(),
        ..Default::default()
    });
    close(&d.out("q"), &flip, 1e-9, "q with ik_rest on the flip");
    assert_pose(&d.out("camera_pose"), &cam, 1e-9, "same camera");
}

#[test]
fn target_velocity_amplitude_omega_and_phase_move_the_target_in_the_base_frame() {
    // The planar arm held at q (zero rates): fMc is the DH product, fixed.
    let q = [0.3, -0.1, 0.2, 0.0, 0.1, 0.25];
    let (b, v, a, w, ph) = (
        [0.2, -0.1, 0.5],
        [0.03, -0.02, 0.01],
        [0.05, 0.08, -0.04],
        [1.5, 2.5, 0.7],
        [0.4, -1.0, 2.0],
    );
    let mut d = Drive::new(
        Params {
            initial_joints: q.to_vec(),
            base_to_target: [b[0], b[1], b[2], 0.1, -0.2, 0.3],
            target_velocity: v,
            target_amplitude: a,
            target_omega: w,
            target_phase: ph,
            ..planar_params()
        },
        DT,
    );
    let f_m_c = fk(&planar(), &q, &Isometry3::identity());
    for k in 0..=60u64 {
        d.output();
        if k % 20 == 0 {
            let t = k as f64 * DT;
            let p = Vector3::from_fn(|i, _| {
                b[i] + v[i] * t + a[i] * ((w[i] * t + ph[i]).sin() - ph[i].sin())
            });
            let pdot = Vector3::from_fn(|i, _| v[i] + a[i] * w[i] * (w[i] * t + ph[i]).cos());
            let mut want = tu([b[0], b[1], b[2], 0.1, -0.2, 0.3]);
            want.translation.vector = p;
            assert_pose(&d.out("target_pose"), &want, 1e-15, &format!("fMo({t})"));
            let pc = f_m_c.inverse() * nalgebra::Point3::from(p);
            let vc = f_m_c.rotation.inverse() * pdot;
            close(&d.out("target_camera"), pc.coords.as_slice(), 1e-12, "cP");
            close(&d.out("target_velocity"), vc.as_slice(), 1e-12, "v_P");
        }
        d.update();
    }
}

#[test]
fn manipulability_min_is_the_threshold_of_singularity_near() {
    let q = tutorial_q();
    let d = at(Params {
        initial_joints: q.clone(),
        ..Default::default()
    });
    // The manipulability output is |det(cVe eJe)| (det cVe = 1).
    let m = d.out("manipulability")[0];
    assert!((m - jacobian(&d).determinant().abs()).abs() < 1e-12 * m.max(1.0));
    assert!(m > 0.0);
    // Strictly below: a threshold equal to w does not raise it.
    for (min, raised) in [
        (1.01 * m, true),
        (m, false),
        (0.99 * m, false),
        (0.0, false),
    ] {
        let mut d = Drive::new(
            Params {
                initial_joints: q.clone(),
                manipulability_min: min,
                ..Default::default()
            },
            DT,
        );
        assert_eq!(
            d.output().contains(&"singularity_near"),
            raised,
            "min {min} vs w {m}"
        );
    }
}

#[test]
fn standoff_is_added_to_the_reach() {
    // The planar arm's reach from its shoulder (the base origin) is 0.6 m; a camera 5 cm out on
    // the flange adds 5 cm. A target exactly at the reach is within it.
    for (dist, standoff, mount, out) in [
        (0.65, 0.0, 0.0, true),
        (0.65, 0.04, 0.0, true),
        (0.65, 0.06, 0.0, false),
        (0.55, 0.0, 0.0, false),
        (0.6, 0.0, 0.0, false),
        (0.68, 0.02, 0.05, true),
        (0.68, 0.04, 0.05, false),
    ] {
        let mut d = Drive::new(
            Params {
                base_to_target: [0.0, dist, 0.0, 0.0, 0.0, 0.0],
                camera_mount: Some([0.0, 0.0, mount, 0.0, 0.0, 0.0]),
                standoff,
                ..planar_params()
            },
            DT,
        );
        assert_eq!(
            d.output().contains(&"target_out_of_reach"),
            out,
            "target {dist} m, standoff {standoff} m, camera {mount} m out"
        );
    }
    // The reach is measured from the shoulder: joint 1's origin, 0.3 m up in this URDF.
    let urdf = shoulder_urdf();
    for (y, out) in [(0.55, false), (0.65, true)] {
        let mut d = Drive::new(
            Params {
                robot: urdf.display().to_string(),
                initial_joints: vec![0.0; 6],
                base_to_target: [0.0, y, 0.3, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            DT,
        );
        assert_eq!(
            d.output().contains(&"target_out_of_reach"),
            out,
            "{y} m from the shoulder"
        );
    }
    std::fs::remove_file(&urdf).ok();
}

#[test]
fn joint_rates_move_the_camera_by_the_fk_of_the_new_joints() {
    // Euler in joint space (arm.md §1): q_{k+1} = q_k + dt q̇; the camera pose, the Jacobian and
    // the manipulability shown are those of the new joints.
    let q0 = tutorial_q();
    let qd = [0.1, -0.05, 0.08, 0.2, -0.1, 0.15];
    let mut d = Drive::new(
        Params {
            initial_joints: q0.clone(),
            ..Default::default()
        },
        DT,
    );
    d.rates(qd);
    for _ in 0..5 {
        d.step();
    }
    let q: Vec<f64> = q0.iter().zip(qd).map(|(a, b)| a + 5.0 * DT * b).collect();
    d.output();
    close(&d.out("q"), &q, 1e-15, "q");
    assert_pose(
        &d.out("camera_pose"),
        &fk(&viper_rows(), &q, &tu(VIPER_EMC)),
        1e-12,
        "fMc(q5)",
    );
    let fd = fd_jacobian(&|x| fk(&viper_rows(), x, &tu(VIPER_EMC)), &q);
    assert!((jacobian(&d) - fd).amax() < 1e-8, "cVe·eJe(q5)");
    let m = d.out("manipulability")[0];
    assert!(
        (m - jacobian(&d).determinant().abs()).abs() < 1e-12 * m,
        "w(q5)"
    );
}

/// A planar arm as a URDF: joint 1 at (0, 0, 0.3) m (the shoulder), five 0.1 m links along x,
/// a 0.1 m flange, no camera link (eMc = identity): its reach from the shoulder is 0.6 m.
fn shoulder_urdf() -> std::path::PathBuf {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<robot name=\"shoulder\">\n<link name=\"base_link\"/>\n",
    );
    let mut parent = "base_link".to_string();
    for i in 1..=6 {
        let xyz = if i == 1 { "0 0 0.3" } else { "0.1 0 0" };
        s += &format!(
            "<link name=\"link{i}\"/>\n<joint name=\"joint{i}\" type=\"revolute\"><parent link=\"{parent}\"/>\
             <child link=\"link{i}\"/><origin xyz=\"{xyz}\" rpy=\"0 0 0\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-3\" upper=\"3\" effort=\"0\" velocity=\"1\"/></joint>\n"
        );
        parent = format!("link{i}");
    }
    s += "<link name=\"flange\"/>\n<joint name=\"flange_joint\" type=\"fixed\"><parent link=\"link6\"/>\
          <child link=\"flange\"/><origin xyz=\"0.1 0 0\" rpy=\"0 0 0\"/></joint>\n</robot>\n";
    let path = std::env::temp_dir().join(format!("servoflow-shoulder-{}.urdf", std::process::id()));
    std::fs::write(&path, s).unwrap();
    path
}
