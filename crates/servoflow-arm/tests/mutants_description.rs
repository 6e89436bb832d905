//! Tests written for the survivors of a cargo-mutants pass over servoflow-arm's
//! `description.rs` (docs/mutation-testing.md): the inclusive joint-limit test, every
//! check of an assembled arm (limits, speed limits, IK weights) with the joint it names, the
//! defaults of a DH description without `[joints]`, `[camera_mount]`, the robot's name, and the
//! rest configuration of ranges that hold 0 or are unbounded.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use servoflow_arm::{Arm, ArmError, DhRow, JointLimits, Joints};

const VIPER: &str = include_str!("../../../robots/viper850.toml");

/// The Viper's DH rows, flange and mount, without its `[joints]` table.
fn viper_without_joints() -> String {
    VIPER[..VIPER.find("[joints]").expect("a [joints] table")].to_string()
}

/// The Viper with `[joints]` replaced by `joints` (TOML lines).
fn viper_with_joints(joints: &str) -> String {
    format!("{}[joints]\n{joints}\n", viper_without_joints())
}

fn load(text: &str) -> Result<Arm, ArmError> {
    Arm::from_toml_str(text, "robots/test_arm.toml", None)
}

fn err(text: &str) -> String {
    load(text).expect_err("an invalid description").to_string()
}

#[test]
fn joint_limits_contain_their_bounds_and_nothing_beyond_either() {
    let lim = JointLimits {
        min: Joints::repeat(-1.0),
        max: Joints::repeat(2.0),
    };
    assert!(lim.contains(&Joints::zeros()));
    assert!(lim.contains(&Joints::repeat(-1.0)), "min is inside");
    assert!(lim.contains(&Joints::repeat(2.0)), "max is inside");
    for i in 0..6 {
        let mut q = Joints::zeros();
        q[i] = -1.0 - 1e-12;
        assert!(!lim.contains(&q), "joint {i} below its min");
        q[i] = 2.0 + 1e-12;
        assert!(!lim.contains(&q), "joint {i} above its max");
    }
}

#[test]
fn a_dh_description_without_joints_is_unbounded_and_rests_at_zero() {
    let arm = load(&viper_without_joints()).expect("loads");
    assert_eq!(arm.name, "viper850");
    assert_eq!(arm.limits.min, Joints::repeat(f64::NEG_INFINITY));
    assert_eq!(arm.limits.max, Joints::repeat(f64::INFINITY));
    assert_eq!(arm.qdot_max, Joints::repeat(f64::INFINITY));
    assert_eq!(arm.rest, Joints::zeros());
    assert_eq!(arm.ik_weights, Joints::repeat(1.0));
    let viper = Arm::viper850().expect("the built-in Viper");
    assert_eq!(
        viper.qdot_max,
        Joints::repeat(0.7),
        "one number for every joint"
    );
    assert_eq!(viper.ik_weights, Joints::new(8.0, 4.0, 4.0, 1.0, 1.0, 1.0));
    let d = PI / 180.0;
    assert!((viper.limits.min[2] - -40.0 * d).abs() < 1e-15);
    assert!((viper.limits.max[2] - 270.0 * d).abs() < 1e-15);
    assert!((viper.rest[2] - PI).abs() < 1e-15);
}

#[test]
fn the_camera_mount_is_its_translation_and_theta_u() {
    let text = viper_without_joints().replace(
        "[camera_mount]\ntranslation = [-0.04558630174, -0.00134326752, 0.001000828017]\ntheta_u = [-0.015679929886789228, 0.019642289769141633, -1.5839186263845593]",
        "[camera_mount]\ntranslation = [0.1, -0.2, 0.3]\ntheta_u = [0.4, 0.0, 0.0]",
    );
    assert!(text.contains("[0.4, 0.0, 0.0]"));
    let arm = load(&text).expect("loads");
    let want = Isometry3::from_parts(
        Translation3::new(0.1, -0.2, 0.3),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.4),
    );
    assert!((arm.e_m_c.to_homogeneous() - want.to_homogeneous()).amax() < 1e-15);
    let q = Joints::new(0.3, -1.0, 2.0, 0.2, 1.0, -0.4);
    let fmc = arm.fmc(&q).to_homogeneous();
    assert!((fmc - (arm.fme(&q) * want).to_homogeneous()).amax() < 1e-15);
    let (fmc2, cje) = arm.fmc_cje(&q);
    assert!((fmc2.to_homogeneous() - fmc).amax() < 1e-15);
    assert!((cje - arm.c_v_e * arm.eje(&q)).amax() < 1e-15);
    // Without a mount the camera is the flange.
    let bare = viper_without_joints();
    let bare = &bare[..bare.find("# eMc").expect("the mount's comment")];
    assert_eq!(load(bare).expect("loads").e_m_c, Isometry3::identity());
}

#[test]
fn every_check_of_an_assembled_arm_names_its_joint() {
    let six = |v: [&str; 6]| format!("[{}]", v.join(", "));
    let mut max = ["180", "0", "270", "190", "180", "184"];
    let min = "min_deg = [-180, -135, -40, -190, -180, -184]";
    max[2] = "-40";
    let e = err(&viper_with_joints(&format!(
        "{min}\nmax_deg = {}",
        six(max)
    )));
    assert!(e.contains("joint 3 has min"), "equal limits: {e}");
    max[2] = "nan";
    let e = err(&viper_with_joints(&format!(
        "{min}\nmax_deg = {}",
        six(max)
    )));
    assert!(e.contains("joint 3 has min"), "a NaN max: {e}");
    let e = err(&viper_with_joints(
        "min_deg = [-180, -135, -40, -190, nan, -184]",
    ));
    assert!(e.contains("joint 5 has min"), "a NaN min: {e}");
    for (v, shown) in [("0", "0"), ("-1", "-1"), ("nan", "NaN")] {
        let e = err(&viper_with_joints(&format!(
            "qdot_max = [1, 1, 1, {v}, 1, 1]"
        )));
        assert!(e.contains(&format!("joint 4 has q̇_max {shown}")), "{e}");
    }
    for w in ["-1", "nan"] {
        let e = err(&viper_with_joints(&format!(
            "ik_weights = [1, 1, {w}, 1, 1, 1]"
        )));
        assert!(e.contains("`ik_weights` must be ≥ 0"), "{e}");
    }
    let arm = load(&viper_with_joints("ik_weights = [1, 1, 0, 1, 1, 1]")).expect("a zero weight");
    assert_eq!(arm.ik_weights[2], 0.0);
    let arm = load(&viper_with_joints("qdot_max = [1, 2, 3, 4, 5, 6]")).expect("six rates");
    assert_eq!(arm.qdot_max, Joints::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0));
}

#[test]
fn the_kinematics_must_be_six_dh_rows_or_one_urdf() {
    let e = err(&format!("urdf = \"viper850.urdf\"\n{VIPER}"));
    assert!(e.contains("either `dh` or `urdf`, not both"), "{e}");
    let e = err("name = \"empty\"\n");
    assert!(e.contains("missing the kinematics"), "{e}");
    let first = VIPER.find("[[dh]]").expect("a first row");
    let second = first + 6 + VIPER[first + 6..].find("[[dh]]").expect("a second row");
    let five = format!("{}{}", &VIPER[..first], &VIPER[second..]);
    let e = err(&five);
    assert!(
        e.contains("`dh` has 5 rows; a 6R arm needs exactly 6"),
        "{e}"
    );
}

#[test]
fn the_name_defaults_to_the_file_stem() {
    let text = viper_without_joints().replace("name = \"viper850\"\n", "");
    assert!(!text.contains("name = "));
    assert_eq!(load(&text).expect("loads").name, "test_arm");
    let arm = Arm::from_toml_str(&text, "", None).expect("loads");
    assert_eq!(arm.name, "arm", "no file stem to take it from");
}

#[test]
fn a_flange_row_defaults_to_none() {
    let with = load(&viper_without_joints()).expect("loads");
    let text = viper_without_joints().replace("[flange]", "[unused_flange]");
    let cut = &text[..text.find("[unused_flange]").expect("the renamed table")];
    let without = load(cut).expect("loads without a flange");
    // The flange row is Tz(0.1816) after joint 6.
    let q = Joints::new(0.3, -1.0, 2.0, 0.2, 1.0, -0.4);
    let want = without.fme(&q) * Translation3::new(0.0, 0.0, 0.1816);
    assert!((with.fme(&q).to_homogeneous() - want.to_homogeneous()).amax() < 1e-15);
}

#[test]
fn the_default_rest_is_zero_for_ranges_holding_it_or_unbounded() {
    let rows = [DhRow {
        a: 0.1,
        d: 0.2,
        alpha: 0.3,
        theta_offset: 0.0,
    }; 6];
    let limits = JointLimits {
        min: Joints::new(0.0, 0.5, -2.0, f64::NEG_INFINITY, 0.5, -3.0),
        max: Joints::new(1.0, f64::INFINITY, 0.0, -0.5, 1.5, -1.0),
    };
    let arm = Arm::from_dh(
        "rest",
        &rows,
        rows[0],
        Isometry3::identity(),
        limits,
        Joints::repeat(1.0),
    )
    .expect("valid");
    assert_eq!(arm.rest, Joints::new(0.0, 0.0, 0.0, 0.0, 1.0, -2.0));
}
