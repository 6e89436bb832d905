//! Tests written for a cargo-mutants pass over servoflow-arm's `urdf.rs` (docs/mutation-testing.md):
//! a small URDF written here with fixed joints before, inside and after the
//! movable ones, a continuous joint, axes off z, a zero velocity limit, a camera two fixed joints
//! below the flange; and every error of the chain extraction with its message.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use servoflow_arm::{Arm, Joints, UrdfOptions};

/// One URDF joint: name, type, parent, child, origin xyz and rpy, axis, and `<limit>` (lower,
/// upper, velocity).
struct J {
    name: &'static str,
    kind: &'static str,
    parent: &'static str,
    child: &'static str,
    xyz: [f64; 3],
    rpy: [f64; 3],
    axis: [f64; 3],
    limit: [f64; 3],
}

fn v3(v: [f64; 3]) -> String {
    format!("{} {} {}", v[0], v[1], v[2])
}

/// The URDF text of `links` and `joints`.
fn urdf(links: &[&str], joints: &[J]) -> String {
    let mut s = String::from("<?xml version=\"1.0\"?>\n<robot name=\"small\">\n");
    for l in links {
        s += &format!("  <link name=\"{l}\"/>\n");
    }
    for j in joints {
        s += &format!(
            "  <joint name=\"{}\" type=\"{}\">\n    <parent link=\"{}\"/>\n    <child link=\"{}\"/>\n    <origin xyz=\"{}\" rpy=\"{}\"/>\n    <axis xyz=\"{}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"1\" velocity=\"{}\"/>\n  </joint>\n",
            j.name, j.kind, j.parent, j.child, v3(j.xyz), v3(j.rpy), v3(j.axis), j.limit[0], j.limit[1], j.limit[2]
        );
    }
    s + "</robot>\n"
}

const LINKS: [&str; 11] = [
    "world", "base", "l1", "l2", "l3", "l3b", "l4", "l5", "l6", "flange", "camera",
];

fn joint(name: &'static str, kind: &'static str, parent: &'static str, child: &'static str) -> J {
    J {
        name,
        kind,
        parent,
        child,
        xyz: [0.0; 3],
        rpy: [0.0; 3],
        axis: [0.0, 0.0, 1.0],
        limit: [-1.0, 1.0, 1.0],
    }
}

/// world → (fixed) base → 6 movable joints, one fixed joint between joints 3 and 4 → flange
/// (fixed) → camera (fixed, via `cam_mid`).
fn small_joints() -> Vec<J> {
    let mut js = vec![
        J {
            xyz: [0.0, 0.0, 0.1],
            rpy: [0.0, 0.0, 0.3],
            ..joint("mount", "fixed", "world", "base")
        },
        J {
            xyz: [0.0, 0.0, 0.2],
            limit: [-2.0, 2.5, 1.5],
            ..joint("j1", "revolute", "base", "l1")
        },
        J {
            xyz: [0.1, 0.0, 0.0],
            rpy: [-std::f64::consts::FRAC_PI_2, 0.0, 0.0],
            axis: [0.0, 1.0, 0.0],
            limit: [-1.0, 1.0, 0.0],
            ..joint("j2", "revolute", "l1", "l2")
        },
        J {
            xyz: [0.3, 0.0, 0.0],
            ..joint("j3", "continuous", "l2", "l3")
        },
        J {
            xyz: [0.0, 0.05, 0.0],
            rpy: [0.2, 0.1, 0.0],
            ..joint("between", "fixed", "l3", "l3b")
        },
        J {
            xyz: [0.0, 0.0, 0.25],
            axis: [1.0, 0.0, 0.0],
            ..joint("j4", "revolute", "l3b", "l4")
        },
        J {
            rpy: [0.0, 0.4, 0.0],
            axis: [0.0, 0.6, 0.8],
            ..joint("j5", "revolute", "l4", "l5")
        },
        J {
            xyz: [0.0, 0.0, 0.08],
            ..joint("j6", "revolute", "l5", "l6")
        },
        J {
            xyz: [0.0, 0.0, 0.05],
            rpy: [0.0, 0.0, 0.7],
            ..joint("tool", "fixed", "l6", "flange")
        },
    ];
    js.push(J {
        xyz: [0.01, 0.02, 0.03],
        rpy: [0.1, 0.0, 0.0],
        ..joint("cam_a", "fixed", "flange", "cam_mid")
    });
    js.push(J {
        xyz: [0.0, -0.04, 0.0],
        rpy: [0.0, 0.0, -0.5],
        ..joint("cam_b", "fixed", "cam_mid", "camera")
    });
    js
}

fn links_with_cam_mid() -> Vec<&'static str> {
    let mut l = LINKS.to_vec();
    l.push("cam_mid");
    l
}

fn origin(j: &J) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(j.xyz[0], j.xyz[1], j.xyz[2]),
        UnitQuaternion::from_euler_angles(j.rpy[0], j.rpy[1], j.rpy[2]),
    )
}

fn load(text: &str) -> Result<Arm, String> {
    Arm::from_urdf_str(text, "small.urdf", &UrdfOptions::default()).map_err(|e| e.to_string())
}

#[test]
fn a_urdf_chain_folds_its_fixed_joints_and_reads_its_limits() {
    let js = small_joints();
    let arm = load(&urdf(&links_with_cam_mid(), &js)).expect("loads");
    assert_eq!(arm.name, "small");
    let q = Joints::new(0.3, -0.7, 1.1, 0.4, -0.2, 0.9);
    // fMe: every joint's origin, the movable ones followed by their rotation, in order.
    let mut want = Isometry3::identity();
    let mut k = 0;
    for j in &js[..9] {
        want *= origin(j);
        if j.kind != "fixed" {
            let axis = Unit::new_normalize(Vector3::from(j.axis));
            want *= UnitQuaternion::from_axis_angle(&axis, q[k]);
            k += 1;
        }
    }
    let got = arm.fme(&q);
    assert!(
        (got.to_homogeneous() - want.to_homogeneous()).amax() < 1e-14,
        "{got} vs {want}"
    );
    let e_m_c = origin(&js[9]) * origin(&js[10]);
    assert!((arm.e_m_c.to_homogeneous() - e_m_c.to_homogeneous()).amax() < 1e-15);
    let inf = f64::INFINITY;
    assert_eq!(
        arm.limits.min,
        Joints::new(-2.0, -1.0, -inf, -1.0, -1.0, -1.0)
    );
    assert_eq!(arm.limits.max, Joints::new(2.5, 1.0, inf, 1.0, 1.0, 1.0));
    assert_eq!(
        arm.qdot_max,
        Joints::new(1.5, inf, 1.0, 1.0, 1.0, 1.0),
        "a zero velocity limit is no limit"
    );
    // Without a camera link the camera is the flange.
    let mut no_cam = small_joints();
    no_cam.truncate(9);
    let arm = load(&urdf(&LINKS[..10], &no_cam)).expect("loads");
    assert_eq!(arm.e_m_c, Isometry3::identity());
}

#[test]
fn the_end_links_come_from_the_options_or_the_defaults() {
    let js = small_joints();
    let links = links_with_cam_mid();
    let text = urdf(&links, &js);
    let q = Joints::new(0.3, -0.7, 1.1, 0.4, -0.2, 0.9);
    let full = load(&text).expect("loads");
    // From `base` instead of the root `world`: without the mount's fixed transform.
    let opts = UrdfOptions {
        base_link: Some("base".into()),
        ..Default::default()
    };
    let from_base = Arm::from_urdf_str(&text, "small.urdf", &opts).expect("loads");
    let want = origin(&js[0]).inverse() * full.fme(&q);
    assert!((from_base.fme(&q).to_homogeneous() - want.to_homogeneous()).amax() < 1e-14);
    // The camera link as the end effector: e = c, so eMc = I; `cam_mid` as the camera.
    let opts = UrdfOptions {
        end_effector_link: Some("l6".into()),
        camera_link: Some("cam_mid".into()),
        ..Default::default()
    };
    let arm = Arm::from_urdf_str(&text, "small.urdf", &opts).expect("loads");
    let want = origin(&js[8]) * origin(&js[9]);
    assert!((arm.e_m_c.to_homogeneous() - want.to_homogeneous()).amax() < 1e-15);
    // No `flange` or `tool0`: the only leaf link is the end effector.
    let renamed = text.replace("\"flange\"", "\"wrist_plate\"");
    let arm = load(&renamed).expect("one leaf: camera");
    let want = full.fmc(&q);
    assert!((arm.fme(&q).to_homogeneous() - want.to_homogeneous()).amax() < 1e-14);
}

#[test]
fn every_error_of_the_chain_extraction_names_its_cause() {
    let links = links_with_cam_mid();
    let with = |edit: &dyn Fn(&mut Vec<J>)| {
        let mut js = small_joints();
        edit(&mut js);
        load(&urdf(&links, &js)).expect_err("an invalid URDF")
    };
    let e = with(&|js| js[3].axis = [0.0; 3]);
    assert!(
        e.contains("small.urdf") && e.contains("joint `j3` has a zero axis"),
        "{e}"
    );
    let e = with(&|js| js[2].kind = "prismatic");
    assert!(e.contains("joint `j2` is Prismatic; only revolute"), "{e}");
    let e = with(&|js| js[7].kind = "fixed");
    assert!(
        e.contains("5 movable joints from `world` to `flange`"),
        "{e}"
    );
    let e = with(&|js| js[10].kind = "revolute");
    assert!(
        e.contains("joint `cam_b` to the camera must be fixed"),
        "{e}"
    );
    let e = with(&|js| js[10].parent = "l6");
    assert!(
        e.contains("camera link `camera` is not below `flange`"),
        "{e}"
    );
    // A second root link.
    let mut two_roots = links.clone();
    two_roots.push("stray");
    let e = load(&urdf(&two_roots, &small_joints())).expect_err("two roots");
    assert!(e.contains("2 root links; set `base_link`"), "{e}");
    // Two leaves and no flange or tool0.
    let text = urdf(&two_roots, &small_joints()).replace("\"flange\"", "\"plate\"");
    let opts = UrdfOptions {
        base_link: Some("world".into()),
        ..Default::default()
    };
    let e = Arm::from_urdf_str(&text, "small.urdf", &opts)
        .expect_err("two leaves")
        .to_string();
    assert!(
        e.contains("several leaf links; set `end_effector_link`"),
        "{e}"
    );
    let opts = UrdfOptions {
        end_effector_link: Some("nowhere".into()),
        ..Default::default()
    };
    let text = urdf(&links, &small_joints());
    let e = Arm::from_urdf_str(&text, "small.urdf", &opts)
        .expect_err("no such link")
        .to_string();
    assert!(e.contains("no link named `nowhere`"), "{e}");
    let opts = UrdfOptions {
        base_link: Some("l2".into()),
        end_effector_link: Some("l1".into()),
        ..Default::default()
    };
    let e = Arm::from_urdf_str(&text, "small.urdf", &opts)
        .expect_err("above the base")
        .to_string();
    assert!(e.contains("link `l1` is not below link `l2`"), "{e}");
    let e = load("<robot name=\"x\"><link name=\"a\"/>").expect_err("not XML");
    assert!(e.contains("small.urdf"), "{e}");
}
