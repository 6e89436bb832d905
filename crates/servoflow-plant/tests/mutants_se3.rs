//! se3.rs and twist_saturation.rs against closed forms written here: a screw motion about the
//! z axis (ω = (0, 0, w), v = (v_x, 0, v_z): the body runs on a circle of radius v_x/w while
//! rising at v_z), hand-composed poses, and the saturation factor by hand.

use nalgebra::{UnitQuaternion, Vector3};
use servoflow_core::testkit::Harness;
use servoflow_core::{Block, Events, Inputs, Outputs, Tick};
use servoflow_plant::se3::{exp_twist, Pose};
use servoflow_plant::twist_saturation::{saturation_scale, Params, TwistSaturation};

fn near(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
    (a - b).norm() <= tol * b.norm().max(1e-300)
}

/// exp(dt [ν]^) for ν = (v_x, 0, v_z, 0, 0, w): translation (v_x sin θ / w, v_x (1 − cos θ)/w,
/// v_z dt), θ = w dt, rotation θ about z. (1 − cos θ) is written 2 sin²(θ/2), exact for small θ.
#[test]
fn exp_twist_is_the_screw_motion_about_z() {
    for (w, dt) in [
        (0.8, 0.5),
        (-2.0, 1.3),
        (5e-7, 1.0),
        (3e-5, 0.02),
        (4.0, 1.0),
    ] {
        let (vx, vz) = (0.3, -0.1);
        let p = exp_twist(&Vector3::new(vx, 0.0, vz), &Vector3::new(0.0, 0.0, w), dt);
        let th: f64 = w * dt;
        let want = Vector3::new(
            vx * th.sin() / w,
            vx * 2.0 * (0.5 * th).sin().powi(2) / w,
            vz * dt,
        );
        assert!(
            near(&p.translation, &want, 1e-13),
            "w {w}: {} vs {want}",
            p.translation
        );
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), th);
        assert!(p.rotation.angle_to(&r) < 1e-15, "w {w}");
    }
    // About x: ν = (0, v_y, 0, w, 0, 0): y' = v_y sin θ / w, z' = v_y (1 − cos θ)/w.
    let (vy, w, dt) = (0.2, 1.5, 0.7);
    let p = exp_twist(&Vector3::new(0.0, vy, 0.0), &Vector3::new(w, 0.0, 0.0), dt);
    let th: f64 = w * dt;
    let want = Vector3::new(0.0, vy * th.sin() / w, vy * (1.0 - th.cos()) / w);
    assert!(
        near(&p.translation, &want, 1e-13),
        "{} vs {want}",
        p.translation
    );
    // About y: ν = (0, 0, v_z, 0, w, 0): z' = v_z sin θ / w, x' = v_z (1 − cos θ)/w.
    let p = exp_twist(&Vector3::new(0.0, 0.0, vy), &Vector3::new(0.0, w, 0.0), dt);
    let want = Vector3::new(vy * (1.0 - th.cos()) / w, 0.0, vy * th.sin() / w);
    assert!(
        near(&p.translation, &want, 1e-13),
        "{} vs {want}",
        p.translation
    );
}

/// Σ_k (−θ²)^k / (2k + m)! to 30 terms: a(θ) for m = 2, b(θ) for m = 3 (an independent
/// evaluation of the coefficients, accurate to a few ulp for θ ≤ 3).
fn series(th: f64, m: u32) -> f64 {
    let (mut term, mut sum) = (1.0, 0.0);
    for j in 1..=m {
        term /= j as f64;
    }
    for k in 0..30u32 {
        sum += term;
        let (n1, n2) = ((2 * k + m + 1) as f64, (2 * k + m + 2) as f64);
        term *= -th * th / (n1 * n2);
    }
    sum
}

/// The translation's components that only the a and the b term feed, to a few ulp, on both sides
/// of each branch of the coefficients: v = (v_x, 0, 0), φ = ω dt = (p, 0, q) give
/// t = v_x dt (1 + b(p² − θ²), a q, b p q). The direct forms lose ~ε/θ² relative here (2e-4 in a
/// at θ = 1e-6), which the screw-motion test's 1e-13 of ‖t‖ cannot see.
#[test]
fn exp_twist_components_hold_the_coefficients_to_a_few_ulp() {
    for th in [
        1e-9, 1e-7, 2e-6, 3e-5, 5e-4, 9.9e-3, 0.05, 0.3, 0.499, 0.5, 0.501, 0.9, 2.5,
    ] {
        let (dir_x, dir_z) = (0.6, 0.8);
        let dt = 0.01;
        let w = Vector3::new(dir_x * th / dt, 0.0, dir_z * th / dt);
        let vx = 0.7;
        let t = exp_twist(&Vector3::new(vx, 0.0, 0.0), &w, dt).translation;
        let (p, q) = (w.x * dt, w.z * dt);
        let (a, b) = (series(th, 2), series(th, 3));
        let s = vx * dt;
        let rel = |got: f64, want: f64| ((got - want) / want).abs();
        assert!(
            rel(t.y, s * a * q) <= 4e-15,
            "θ {th}: t_y {} vs {}",
            t.y,
            s * a * q
        );
        assert!(
            rel(t.z, s * b * p * q) <= 1.2e-14,
            "θ {th}: t_z {} vs {}",
            t.z,
            s * b * p * q
        );
    }
    // θ = 0: a = ½, b = ⅙ (the limits), the translation v dt.
    let t = exp_twist(&Vector3::new(0.7, -0.2, 0.1), &Vector3::zeros(), 0.01).translation;
    assert_eq!([t.x, t.y, t.z], [0.7 * 0.01, -0.2 * 0.01, 0.1 * 0.01]);
}

#[test]
fn pose_algebra_by_hand() {
    let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let a = Pose {
        rotation: rz,
        translation: Vector3::new(1.0, 2.0, 3.0),
    };
    let b = Pose {
        rotation: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3),
        translation: Vector3::new(0.5, 0.0, -1.0),
    };
    // a·b: R_a R_b, p_a + R_a p_b; R_a (0.5, 0, −1) = (0, 0.5, −1).
    let c = a.compose(&b);
    assert!(near(&c.translation, &Vector3::new(1.0, 2.5, 2.0), 1e-15));
    assert!(c.rotation.angle_to(&(rz * b.rotation)) < 1e-15);
    // to_local: R_aᵀ (x − p_a); x − p_a = (0, 1, 0) ↦ (1, 0, 0).
    assert!(near(
        &a.to_local(&Vector3::new(1.0, 3.0, 3.0)),
        &Vector3::new(1.0, 0.0, 0.0),
        1e-15
    ));
    let (rt, p) = a.inverse_matrix();
    assert_eq!(p, a.translation);
    let x = Vector3::new(-0.4, 0.7, 2.2);
    assert!(near(&(rt * (x - p)), &a.to_local(&x), 1e-15));
    assert!((rt * Vector3::new(0.0, 1.0, 0.0) - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-15);
    // Arrays: [x, y, z, qw, qx, qy, qz]; from_slice normalises.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let arr = a.to_array();
    let want = [1.0, 2.0, 3.0, s, 0.0, 0.0, s];
    assert!(
        arr.iter().zip(want).all(|(x, y)| (x - y).abs() < 1e-15),
        "{arr:?}"
    );
    let back = Pose::from_slice(&[1.0, 2.0, 3.0, 3.0 * s, 0.0, 0.0, 3.0 * s]);
    assert!(back.rotation.angle_to(&rz) < 1e-15);
    assert_eq!(back.translation, Vector3::new(1.0, 2.0, 3.0));
    let id = Pose::identity();
    assert_eq!(id.to_array(), [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn saturation_scale_by_hand() {
    // No component past its limit: 1; exactly at the limit: 1.
    assert_eq!(
        saturation_scale(&[1.0, -1.0, 0.5, 2.0, -2.0, 0.0], 1.0, 2.0),
        1.0
    );
    // The linear limit applies to x, y, z only, the angular one to the last three.
    assert_eq!(
        saturation_scale(&[0.0, 0.0, 0.0, 1.5, 0.0, 0.0], 1.0, 3.0),
        1.0
    );
    assert_eq!(
        saturation_scale(&[0.0, 0.0, 1.5, 0.0, 0.0, 0.0], 3.0, 1.0),
        1.0
    );
    assert_eq!(
        saturation_scale(&[0.0, 0.0, -4.0, 0.0, 0.0, 0.0], 2.0, 10.0),
        0.5
    );
    assert_eq!(
        saturation_scale(&[0.0, 0.0, 0.0, -8.0, 0.0, 0.0], 10.0, 2.0),
        0.25
    );
    // The smallest factor wins, whichever component comes first.
    assert_eq!(
        saturation_scale(&[4.0, 0.0, 0.0, 0.0, 0.0, 5.0], 2.0, 1.0),
        0.2
    );
    assert_eq!(
        saturation_scale(&[5.0, 0.0, 0.0, 0.0, 0.0, 4.0], 1.0, 2.0),
        0.2
    );
}

fn run(hs: &mut Harness, nu: [f64; 6]) -> bool {
    hs.inputs[0].as_vector_mut().copy_from_slice(&nu);
    let mut flags = vec![false; 1];
    let t = Tick {
        k: 0,
        t: 0.0,
        dt: 0.01,
    };
    hs.block.output(
        &t,
        &Inputs::new(&hs.inputs, &hs.connected),
        &mut Outputs::new(&mut hs.outputs),
        &mut Events::new(&mut flags),
    );
    flags[0]
}

#[test]
fn the_block_scales_the_whole_twist_and_raises_saturated() {
    let b = TwistSaturation::new(Params {
        max_linear_speed: 0.5,
        max_angular_speed: 1.0,
        ..Default::default()
    });
    assert!(!b.has_update());
    assert_eq!(b.ports().events(), &["saturated"]);
    let mut hs = Harness::new(Box::new(b), 0.01, 1).unwrap();
    let nu = [0.2, -1.0, 0.1, 0.4, 0.0, -0.6];
    assert!(run(&mut hs, nu));
    let want: Vec<f64> = nu.iter().map(|x| 0.5 * x).collect();
    assert_eq!(hs.outputs[0].as_vector(), &want[..]);
    assert_eq!(hs.outputs[1].as_vector(), &[0.5]);
    let nu = [0.2, -0.3, 0.1, 0.4, 0.0, -0.6];
    assert!(!run(&mut hs, nu));
    assert_eq!(hs.outputs[0].as_vector(), &nu);
    assert_eq!(hs.outputs[1].as_vector(), &[1.0]);
    // Disabled: passes unchanged, s = 1, no event.
    let b = TwistSaturation::new(Params {
        enabled: false,
        max_linear_speed: 0.5,
        ..Default::default()
    });
    let mut hs = Harness::new(Box::new(b), 0.01, 1).unwrap();
    let nu = [3.0, 0.0, 0.0, 0.0, 0.0, 9.0];
    assert!(!run(&mut hs, nu));
    assert_eq!(hs.outputs[0].as_vector(), &nu);
    assert_eq!(hs.outputs[1].as_vector(), &[1.0]);
}

#[test]
fn every_block_type_is_registered_and_passes_the_contract_checks() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_plant::register(&mut reg);
    let r = servoflow_core::testkit::check_type(
        &reg,
        "twist_saturation",
        "max_linear_speed = 0.5",
        None,
    )
    .unwrap();
    assert!(r.problems.is_empty(), "{:?}", r.problems);
    for name in ["twist_saturation", "kinematic_plant", "ideal_camera"] {
        assert!(reg.get(name).is_some(), "{name}");
    }
}
