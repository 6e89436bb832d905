//! FK and Jacobian: eJe against finite differences of fMe, URDF vs DH, the loader, cVe.

mod common;

use common::random_joints;
use nalgebra::{Isometry3, Matrix6, Vector6};
use servoflow_arm::{twist_transform, Arm, ArmError, Joints};

/// Body twist (in the frame of `a`) that takes `a` to `b` in unit time, to first order.
fn body_delta(a: &Isometry3<f64>, b: &Isometry3<f64>) -> Vector6<f64> {
    let d = a.inverse() * b;
    let w = d.rotation.scaled_axis();
    let t = d.translation.vector;
    Vector6::new(t.x, t.y, t.z, w.x, w.y, w.z)
}

#[test]
fn eje_matches_central_differences_of_fme() {
    let arm = Arm::viper850().unwrap();
    let mut s = 7u64;
    let h = 1e-6;
    for _ in 0..20 {
        let q = random_joints(&mut s, 3.0);
        let (f_m_e, e_j_e) = arm.chain.fme_eje(&q);
        let mut num = Matrix6::zeros();
        for i in 0..6 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let col =
                (body_delta(&f_m_e, &arm.fme(&qp)) - body_delta(&f_m_e, &arm.fme(&qm))) / (2.0 * h);
            num.set_column(i, &col);
        }
        let err = (num - e_j_e).amax();
        assert!(
            err < 1e-7,
            "eJe vs finite differences: {err:e} at q = {q:?}"
        );
    }
}

#[test]
fn urdf_and_dh_give_the_same_fmc_and_eje() {
    let dh = Arm::viper850().unwrap();
    let urdf = Arm::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/viper850.urdf"
    ))
    .unwrap();
    assert!(urdf.chain.dh.is_none());
    assert!((dh.limits.min - urdf.limits.min).amax() < 1e-15);
    assert!((dh.limits.max - urdf.limits.max).amax() < 1e-15);
    assert!((dh.qdot_max - urdf.qdot_max).amax() < 1e-15);
    let mut s = 11u64;
    for _ in 0..200 {
        let q = random_joints(&mut s, 6.0);
        let (a, b) = (dh.fmc(&q), urdf.fmc(&q));
        let dm = (a.to_homogeneous() - b.to_homogeneous()).amax();
        let dj = (dh.c_v_e * dh.eje(&q) - urdf.c_v_e * urdf.eje(&q)).amax();
        let de = (dh.eje(&q) - urdf.eje(&q)).amax();
        assert!(
            dm < 1e-12 && dj < 1e-12 && de < 1e-12,
            "fMc {dm:e}, cVe·eJe {dj:e}, eJe {de:e} at {q:?}"
        );
    }
}

#[test]
fn viper_home_pose_matches_the_dh_table_by_hand() {
    // q = 0: θ3 = −π, θ6 = −π. Hand-composed standard DH product, independent of SerialChain.
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    let arm = Arm::viper850().unwrap();
    let rz = |t: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t),
        )
    };
    let rx = |t: f64| {
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), t),
        )
    };
    let tr = |x: f64, z: f64| Isometry3::translation(x, 0.0, z);
    let h = std::f64::consts::FRAC_PI_2;
    let pi = std::f64::consts::PI;
    let q = Joints::new(0.3, -1.2, 2.0, 0.4, 1.1, -0.7);
    let m = rz(q[0])
        * tr(0.075, 0.335)
        * rx(-h)
        * rz(q[1])
        * tr(0.365, 0.0)
        * rz(q[2] - pi)
        * tr(0.090, 0.0)
        * rx(-h)
        * rz(q[3])
        * tr(0.0, 0.405)
        * rx(h)
        * rz(q[4])
        * rx(-h)
        * rz(q[5] - pi)
        * tr(0.0, 0.1816);
    assert!((m.to_homogeneous() - arm.fme(&q).to_homogeneous()).amax() < 1e-14);
}

#[test]
fn cve_is_the_twist_transform_of_cme() {
    let arm = Arm::viper850().unwrap();
    let c_m_e = arm.e_m_c.inverse();
    // A rigid motion seen at e and at c: the velocity of a point fixed in both frames agrees.
    let nu_e = Vector6::new(0.1, -0.2, 0.3, 0.4, -0.5, 0.6);
    let nu_c = twist_transform(&c_m_e) * nu_e;
    let (v_e, w_e) = (
        nu_e.fixed_rows::<3>(0).into_owned(),
        nu_e.fixed_rows::<3>(3).into_owned(),
    );
    let p_c = nalgebra::Point3::new(0.2, 0.1, 0.5); // a point, camera coordinates
    let p_e = arm.e_m_c * p_c;
    let vel_e = v_e + w_e.cross(&p_e.coords); // in e
    let vel_c = nu_c.fixed_rows::<3>(0) + nu_c.fixed_rows::<3>(3).cross(&p_c.coords);
    assert!((c_m_e.rotation * vel_e - vel_c).amax() < 1e-15);
    assert!((arm.c_v_e - twist_transform(&c_m_e)).amax() == 0.0);
}

#[test]
fn loader_resolves_names_and_paths_and_reports_errors() {
    let by_name = Arm::load("viper850").unwrap();
    assert_eq!(by_name.name, "viper850");
    assert!(by_name.chain.dh.is_some());
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots/viper850.toml");
    assert!(Arm::load(path).unwrap().chain.dh.is_some());
    match Arm::load("no_such_robot") {
        Err(ArmError::NotFound { name, .. }) => assert_eq!(name, "no_such_robot"),
        other => panic!("expected NotFound, got {other:?}"),
    }
    let typo =
        include_str!("../../../robots/viper850.toml").replace("alpha_deg = -90", "alfa_deg = -90");
    let e = Arm::from_toml_str(&typo, "typo.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("typo.toml") && e.contains("alfa_deg"), "{e}");
    let five = include_str!("../../../robots/viper850.urdf").replace(
        "type=\"revolute\">\n    <parent link=\"link5\"",
        "type=\"fixed\">\n    <parent link=\"link5\"",
    );
    let e = Arm::from_urdf_str(&five, "five.urdf", &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("5 movable joints"), "{e}");
    let bad_lim = include_str!("../../../robots/viper850.toml")
        .replace("max_deg = [180,", "max_deg = [-190,");
    let e = Arm::from_toml_str(&bad_lim, "lim.toml", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("joint 1 has min"), "{e}");
}

#[test]
fn manipulability_vanishes_at_the_wrist_singularity() {
    let arm = Arm::viper850().unwrap();
    let q = common::deg([10.0, -80.0, 150.0, 20.0, 0.0, 30.0]); // q5 = 0: axes 4 and 6 aligned
    assert!(arm.manipulability(&q) < 1e-12);
    let q = common::deg([10.0, -80.0, 150.0, 20.0, 60.0, 30.0]);
    assert!(arm.manipulability(&q) > 1e-3);
}

#[test]
fn toml_wrapping_a_urdf_takes_its_kinematics_and_overrides_joints() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots"));
    let text = "name = \"viper_from_urdf\"\nurdf = \"viper850.urdf\"\n[joints]\nqdot_max = [1, 1, 1, 2, 2, 2]\nrest_deg = [0, -90, 180, 0, 90, 0]\nik_weights = [8, 4, 4, 1, 1, 1]\n";
    let arm = Arm::from_toml_str(text, "wrap.toml", Some(dir)).unwrap();
    assert_eq!(arm.name, "viper_from_urdf");
    assert_eq!(arm.qdot_max, Joints::new(1.0, 1.0, 1.0, 2.0, 2.0, 2.0));
    let dh = Arm::viper850().unwrap();
    assert!((arm.rest - dh.rest).amax() < 1e-15 && arm.ik_weights == dh.ik_weights);
    let q = Joints::new(0.3, -1.0, 2.0, 0.2, 1.0, -0.4);
    assert!((arm.fmc(&q).to_homogeneous() - dh.fmc(&q).to_homogeneous()).amax() < 1e-12);
    let missing = "urdf = \"nope.urdf\"\n";
    let e = Arm::from_toml_str(missing, "m.toml", Some(dir))
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.urdf"), "{e}");
}
