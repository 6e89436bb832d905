//! The options of `arm_plant` that limit the joints and place the collision shapes, changed one
//! by one and checked against hand computations (docs/testing.md, "Options coverage"): the
//! whole-vector speed scaling and the three joint-limit policies of arm.md §1 on a planar arm of
//! six 0.1 m links (joint rates in, joints out, exact to rounding), and the contacts of
//! `physics = "step"` for shapes whose gaps are known to the centimetre.

mod common;

use common::{close, planar_params, Drive};
use servoflow_arm_plant::arm_plant::{Limits, Params, Physics};
use servoflow_core::FloatOrArray;

/// A step of 0.02 s: q̇ = 1 rad/s moves a joint by 0.02 rad.
const DT: f64 = 0.02;

/// Rounding of a few additions of 0.02 (rad).
const EPS: f64 = 1e-15;

#[test]
fn joint_velocity_max_scales_the_whole_vector() {
    let qd = [1.0, -0.25, 0.5, 0.0, 0.0, 0.1];
    for (vmax, scale) in [
        // The DH arm has no speed limit of its own.
        (None, 1.0),
        // One number for every joint: the largest rate (1) is brought to 0.5.
        (Some(vec![0.5]), 0.5),
        // Six numbers: joint 2's 0.25 against 0.1 is the worst ratio (0.4 < 0.5).
        (Some(vec![0.5, 0.1, 2.0, 2.0, 2.0, 2.0]), 0.4),
        // 0 turns the scaling off.
        (Some(vec![0.0]), 1.0),
    ] {
        let mut d = Drive::new(
            Params {
                joint_velocity_max: vmax.clone().map(FloatOrArray),
                ..planar_params()
            },
            DT,
        );
        d.rates(qd);
        let ev = d.step();
        assert_eq!(
            ev.contains(&"joint_speed_saturated"),
            scale < 1.0,
            "{vmax:?}"
        );
        close(&d.out("speed_scale"), &[scale], 0.0, "scale");
        let want: Vec<f64> = qd.iter().map(|x| x * scale).collect();
        close(&d.out("qdot"), &want, EPS, "applied rates");
        d.output();
        let q: Vec<f64> = want.iter().map(|x| x * DT).collect();
        close(&d.out("q"), &q, EPS, "q after one step");
    }
    // The Viper's own limit (0.7 rad/s) applies when the option is not given, and 0 removes it.
    for (vmax, scale) in [(None, 0.7 / 1.4), (Some(vec![0.0]), 1.0)] {
        let mut d = Drive::new(
            Params {
                initial_joints: vec![0.5, -1.2, 2.0, 0.3, 1.0, -0.4],
                joint_velocity_max: vmax.map(FloatOrArray),
                ..Default::default()
            },
            DT,
        );
        d.rates([0.0, 1.4, 0.0, 0.0, 0.0, 0.0]);
        d.output();
        close(&d.out("speed_scale"), &[scale], 1e-15, "Viper");
    }
}

/// The planar arm with joint 1 limited to 0.05 rad, joint 2 to −0.05 rad (from below), the
/// others to ±10 rad, under `policy`.
fn limited(policy: Limits) -> Drive {
    let mut max = vec![10.0; 6];
    let mut min = vec![-10.0; 6];
    max[0] = 0.05;
    min[1] = -0.05;
    Drive::new(
        Params {
            joint_min: min,
            joint_max: max,
            joint_limits: policy,
            ..planar_params()
        },
        DT,
    )
}

/// Runs `rates` for `n` steps; (q of joints 1–3 after each step, the limit events of each step).
fn run(d: &mut Drive, rates: [f64; 6], n: usize) -> Vec<([f64; 3], Vec<&'static str>)> {
    d.rates(rates);
    (0..n)
        .map(|_| {
            let ev: Vec<_> = d
                .step()
                .into_iter()
                .filter(|e| e.starts_with("joint_limit"))
                .collect();
            let q = d.out_now("q");
            ([q[0], q[1], q[2]], ev)
        })
        .collect()
}

fn check(got: &[([f64; 3], Vec<&'static str>)], want: &[([f64; 3], &[&str])], what: &str) {
    assert_eq!(got.len(), want.len());
    for (k, ((q, ev), (wq, wev))) in got.iter().zip(want).enumerate() {
        close(q, wq, EPS, &format!("{what}, step {k}"));
        assert_eq!(ev, wev, "{what}, step {k}");
    }
}

const REACHED: &[&str] = &["joint_limit_reached"];
const FROZEN: &[&str] = &["joint_limit_frozen"];
const NONE: &[&str] = &[];

#[test]
fn joint_max_under_the_three_policies() {
    // q̇ = (1, 0.5, 0.3): joint 1 reaches 0.04 after two steps; the third would take it to 0.06.
    let rates = [1.0, 0.5, 0.3, 0.0, 0.0, 0.0];
    let start = [([0.02, 0.01, 0.006], NONE), ([0.04, 0.02, 0.012], NONE)];
    // stop (ViSP 3.5, the default): the limit test sees the joints before the step, so joint 1
    // overshoots to 0.06; the next step (to 0.08) is taken back along q̇ by 0.03 s, which puts it
    // on 0.05 and joint 2 on 0.04 − 0.015; then frozen while q + dt q̇ stays past.
    let mut d = limited(Limits::Stop);
    let mut want = start.to_vec();
    want.extend([
        ([0.06, 0.03, 0.018], NONE),
        ([0.05, 0.025, 0.015], REACHED),
        ([0.05, 0.025, 0.015], FROZEN),
    ]);
    check(&run(&mut d, rates, 5), &want, "stop");
    // stop_at_limit (arm.md §1 literally): the third step is taken back by 0.01 s, no overshoot.
    let mut d = limited(Limits::StopAtLimit);
    let mut want = start.to_vec();
    want.extend([
        ([0.05, 0.025, 0.015], REACHED),
        ([0.05, 0.025, 0.015], FROZEN),
        ([0.05, 0.025, 0.015], FROZEN),
    ]);
    check(&run(&mut d, rates, 5), &want, "stop_at_limit");
    // Reversing joint 1 frees it: q + dt q̇ = 0.03 is inside.
    check(
        &run(&mut d, [-1.0, 0.5, 0.0, 0.0, 0.0, 0.0], 1),
        &[([0.03, 0.035, 0.015], NONE)],
        "stop_at_limit, reversed",
    );
    // clamp: joint 1 sits on 0.05 (applied rate 0.5 on the crossing step), the others move on.
    let mut d = limited(Limits::Clamp);
    let mut want = start.to_vec();
    want.extend([
        ([0.05, 0.03, 0.018], REACHED),
        ([0.05, 0.04, 0.024], REACHED),
        ([0.05, 0.05, 0.030], REACHED),
    ]);
    let got = run(&mut d, rates, 4);
    check(&got, &want[..4], "clamp");
    d.rates(rates);
    d.output();
    close(
        &d.out("qdot"),
        &[0.0, 0.5, 0.3, 0.0, 0.0, 0.0],
        EPS,
        "clamp: applied rates on the limit",
    );
}

#[test]
fn joint_min_bounds_from_below() {
    // Joint 2 at q̇ = −1 reaches −0.04, then would cross −0.05: clamped there.
    let mut d = limited(Limits::Clamp);
    let rates = [0.0, -1.0, 0.0, 0.0, 0.0, 0.0];
    check(
        &run(&mut d, rates, 3),
        &[
            ([0.0, -0.02, 0.0], NONE),
            ([0.0, -0.04, 0.0], NONE),
            ([0.0, -0.05, 0.0], REACHED),
        ],
        "clamp, lower limit",
    );
    // Limits must bracket the joints: min ≥ max and initial joints outside are refused.
    let e = servoflow_arm_plant::arm_plant::ArmPlant::new(Params {
        joint_min: vec![0.1; 6],
        joint_max: vec![0.1; 6],
        ..planar_params()
    })
    .err()
    .expect("refused");
    assert!(e.to_string().contains("joint_max"), "{e}");
    let e = servoflow_arm_plant::arm_plant::ArmPlant::new(Params {
        joint_min: vec![0.1; 6],
        ..planar_params()
    })
    .err()
    .expect("refused");
    assert!(e.to_string().contains("initial_joints"), "{e}");
}

/// Four static updates of the planar arm at q = 0; which of them raised `event`.
fn contacts(p: Params, event: &str) -> Vec<bool> {
    let mut d = Drive::new(p, DT);
    (0..4).map(|_| d.step().contains(&event)).collect()
}

fn step(p: Params) -> Params {
    Params {
        physics: Physics::Step,
        ..p
    }
}

/// A static scene: every update sees the same intersection (or none).
fn assert_contact(p: Params, event: &str, want: bool, what: &str) {
    let got = contacts(p, event);
    assert!(got.iter().all(|c| *c == want), "{what}: {event} {got:?}");
}

#[test]
fn physics_step_reports_link_and_camera_contacts_by_their_shapes() {
    // The links lie on the base x axis (capsules of radius r from x = 0 to 0.6 m, z = 0), the
    // camera ball at x = 0.6 m.
    let floor = |z: f64, link: f64, cam: f64| Params {
        floor_z: Some(z),
        link_radius: link,
        camera_radius: cam,
        ..planar_params()
    };
    let sc = "link_scene_contact";
    // floor_z: a floor 5 cm below clears links of 4 cm; one 3 cm below does not.
    assert_contact(step(floor(-0.05, 0.04, 0.03)), sc, false, "floor −5 cm");
    assert_contact(step(floor(-0.03, 0.04, 0.03)), sc, true, "floor −3 cm");
    // No floor: nothing to touch.
    assert_contact(step(planar_params()), sc, false, "no floor");
    // camera_radius: links of 1 cm clear a floor 2 cm below; a camera ball of 3 cm does not.
    assert_contact(step(floor(-0.02, 0.01, 0.03)), sc, true, "camera 3 cm");
    assert_contact(step(floor(-0.02, 0.01, 0.01)), sc, false, "camera 1 cm");
    // physics = pose_update: the same intersection, no contact computed.
    assert_contact(floor(-0.03, 0.04, 0.03), sc, false, "pose_update");

    // The target card (2 mm thick) in the base x-y plane centred at (0.3, 0.2): its edge is at
    // y = 0.2 − h from the links' axis.
    let card = |h: f64, link: f64| Params {
        base_to_target: [0.3, 0.2, 0.0, 0.0, 0.0, 0.0],
        target_half_size: h,
        link_radius: link,
        ..planar_params()
    };
    let tc = "link_target_contact";
    assert_contact(
        step(card(0.15, 0.04)),
        tc,
        false,
        "half-size 15 cm, links 4 cm",
    );
    assert_contact(
        step(card(0.17, 0.04)),
        tc,
        true,
        "half-size 17 cm, links 4 cm",
    );
    assert_contact(
        step(card(0.15, 0.06)),
        tc,
        true,
        "half-size 15 cm, links 6 cm",
    );
    assert_contact(card(0.17, 0.04), tc, false, "pose_update");
    // A card 5 cm above the camera (its face at 4.8 cm): a 6 cm camera ball touches it, a 3 cm one
    // does not, and the 4 cm links stay clear.
    let above = |cam: f64| Params {
        base_to_target: [0.6, 0.0, 0.05, 0.0, 0.0, 0.0],
        camera_radius: cam,
        ..planar_params()
    };
    assert_contact(step(above(0.03)), tc, false, "camera 3 cm");
    assert_contact(step(above(0.06)), tc, true, "camera 6 cm");
}

#[test]
fn a_non_finite_rate_is_applied_as_zero_and_reported() {
    let mut d = Drive::new(planar_params(), DT);
    d.rates([0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert!(!d.step().contains(&"input_nonfinite"));
    d.rates([0.5, f64::NAN, 0.0, 0.0, 0.0, 0.0]);
    assert!(d.step().contains(&"input_nonfinite"));
    close(
        &d.out_now("q"),
        &[0.01, 0.0, 0.0, 0.0, 0.0, 0.0],
        EPS,
        "held",
    );
}

#[test]
fn physics_step_places_the_target_of_the_next_sample() {
    // A card (half-size 0.1 m, 2 mm thick) over the links at x = 0.3 m, z = 0.2 − t (m): update
    // k hands rapier the poses of t_{k+1} = (k + 1)·0.01 s, and rapier reports the intersection of
    // the poses it holds, those of t_k. The card's lower face (z − 0.002) is below the 4 cm
    // capsules' top from z < 0.042: t_k = 0.16 s (2 mm inside; 0.15 s leaves 8 mm), so the
    // first contact is reported by update k = 16.
    let p = Params {
        base_to_target: [0.3, 0.0, 0.2, 0.0, 0.0, 0.0],
        target_velocity: [0.0, 0.0, -1.0],
        physics: Physics::Step,
        ..planar_params()
    };
    let mut d = Drive::new(p, 0.01);
    let first = (0..30).find(|_| d.step().contains(&"link_target_contact"));
    assert_eq!(first, Some(16));
}

#[test]
fn link_capsules_follow_the_joints() {
    // Joint 1 at π/2: the arm lies on the base +y axis, link 4 from y = 0.3 to 0.4 m. A small card
    // (half-size 1 cm) flat at z = 6 cm over y = 0.35 m: its lower face (5.8 cm) is inside a
    // 6.5 cm capsule, but 7.05 cm from the nearest joint origins (√(4² + 5.8²) cm), so only the
    // capsule between them touches it; the same card over y = −0.35 m touches nothing.
    let card = |y: f64| Params {
        initial_joints: vec![std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0],
        base_to_target: [0.0, y, 0.06, 0.0, 0.0, 0.0],
        target_half_size: 0.01,
        link_radius: 0.065,
        physics: Physics::Step,
        ..planar_params()
    };
    let tc = "link_target_contact";
    assert_contact(card(0.35), tc, true, "over link 4");
    assert_contact(card(-0.35), tc, false, "on the other side");
}

#[test]
fn stop_frees_the_robot_when_the_step_goes_back_inside() {
    // arm.md §1: frozen "for as long as q_j + dt q̇_j would stay past that limit". Frozen on joint
    // 1's 0.05 rad as in `joint_max_under_the_three_policies`, a reversed joint 1
    // (q + dt q̇ = 0.03 rad, inside) moves the robot its full step again.
    let mut d = limited(Limits::Stop);
    run(&mut d, [1.0, 0.5, 0.3, 0.0, 0.0, 0.0], 5);
    check(
        &run(&mut d, [-1.0, 0.5, 0.0, 0.0, 0.0, 0.0], 2),
        &[([0.03, 0.035, 0.015], NONE), ([0.01, 0.045, 0.015], NONE)],
        "stop, reversed",
    );
}
