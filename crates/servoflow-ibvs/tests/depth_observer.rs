//! The depth observer (§3, eqs. 6–8 corrected) driven through its block interface. Each term of
//! x̂̇ = α(x̂, y) u + β is isolated by comparing two blocks that differ in one gain, from a state off
//! the true one (where the innovation e = y − x̂₁₂ is not zero); the α part is checked against the
//! rates written out here from `equations.md` §3, not from the crate's `observer_step`.
//!
//! Ports: inputs (feature, twist, target_velocity, visible); outputs (depth, state, excitation).

use servoflow_core::testkit::Harness;
use servoflow_ibvs::depth_observer::{DepthObserver, Mode, Params};

const LAMBDA: f64 = 800.0;
const DT: f64 = 0.01;

fn params() -> Params {
    Params {
        focal_px: LAMBDA,
        k1: 10.0,
        k2: 10.0,
        k3: 2e-4,
        z_min: 0.05,
        z_max: 20.0,
        initial_depth: 1.0,
        mode: Mode::APriori,
        points: vec![vec![0.0; 3]],
    }
}

fn harness(p: Params) -> Harness {
    Harness::new(Box::new(DepthObserver::new(p).unwrap()), DT, 1).unwrap()
}

fn set(hs: &mut Harness, y: [f64; 2], u: [f64; 6], vp: Option<[f64; 3]>) {
    hs.inputs[0].as_vector_mut().copy_from_slice(&y);
    hs.inputs[1].as_vector_mut().copy_from_slice(&u);
    hs.connected[2] = vp.is_some();
    hs.inputs[2]
        .as_vector_mut()
        .copy_from_slice(&vp.unwrap_or([0.0; 3]));
    hs.inputs[3].as_vector_mut()[0] = 1.0;
}

fn state(hs: &mut Harness) -> [f64; 3] {
    hs.output();
    let s = hs.outputs[1].as_vector();
    [s[0], s[1], s[2]]
}

/// α(x̂, y) u for x̂3 = 1/Ẑ (§3): the feature rows are J_f(y, Ẑ)u, the third row
/// d(1/Z)/dt = x̂3² u3 + x̂3 (y2 u4 − y1 u5)/λ.
fn alpha_u(x3: f64, y: [f64; 2], u: [f64; 6]) -> [f64; 3] {
    let (y1, y2, l) = (y[0], y[1], LAMBDA);
    let [u1, u2, u3, u4, u5, u6] = u;
    [
        -l * x3 * u1 + y1 * x3 * u3 + y1 * y2 / l * u4 - (l + y1 * y1 / l) * u5 + y2 * u6,
        -l * x3 * u2 + y2 * x3 * u3 + (l + y2 * y2 / l) * u4 - y1 * y2 / l * u5 - y1 * u6,
        x3 * x3 * u3 + x3 * (y2 * u4 - y1 * u5) / l,
    ]
}

const Y0: [f64; 2] = [40.0, -25.0];
const Y1: [f64; 2] = [43.0, -21.5];
const U: [f64; 6] = [0.06, -0.04, 0.05, 0.02, -0.03, 0.01];

/// Two steps: the first from x̂₁₂ = y (e = 0), the second with y1 off the predicted feature.
/// Returns (x̂ after one step, x̂ after two).
fn two_steps(p: Params) -> ([f64; 3], [f64; 3]) {
    let mut hs = harness(p);
    set(&mut hs, Y0, U, None);
    hs.step();
    set(&mut hs, Y1, U, None);
    let x1 = state(&mut hs);
    hs.update();
    (x1, state(&mut hs))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn first_step_is_the_true_dynamics() {
    // x̂₁₂ starts at y, so β = 0 and the step is dt·α(x̂, y)u from x̂3 = 1/initial_depth.
    let (x1, _) = two_steps(params());
    let a = alpha_u(1.0, Y0, U);
    let want = [Y0[0] + DT * a[0], Y0[1] + DT * a[1], 1.0 + DT * a[2]];
    for i in 0..3 {
        assert!(
            rel(x1[i], want[i]) < 1e-12,
            "x̂{i}: {} vs {}",
            x1[i],
            want[i]
        );
    }
}

#[test]
fn second_step_matches_alpha_plus_beta() {
    let p = params();
    let (x1, x2) = two_steps(p.clone());
    let a = alpha_u(x1[2], Y1, U);
    let (e1, e2) = (Y1[0] - x1[0], Y1[1] - x1[1]);
    assert!(
        e1.abs() > 0.1 && e2.abs() > 0.1,
        "off the true state: e = ({e1}, {e2})"
    );
    let c1 = -LAMBDA * U[0] + Y1[0] * U[2];
    let c2 = -LAMBDA * U[1] + Y1[1] * U[2];
    let want = [
        x1[0] + DT * (a[0] + p.k1 * e1),
        x1[1] + DT * (a[1] + p.k2 * e2),
        x1[2] + DT * (a[2] + p.k3 * (c1 * e1 + c2 * e2)),
    ];
    for i in 0..3 {
        assert!(
            rel(x2[i], want[i]) < 1e-12,
            "x̂{i}: {} vs {}",
            x2[i],
            want[i]
        );
    }
}

/// Each innovation term alone, by the difference of two blocks that differ only in its gain.
#[test]
fn each_gain_adds_its_own_term_with_its_sign() {
    let base = Params {
        k1: 0.0,
        k2: 0.0,
        k3: 0.0,
        ..params()
    };
    let (x1, x2_base) = two_steps(base.clone());
    let (e1, e2) = (Y1[0] - x1[0], Y1[1] - x1[1]);
    let c1 = -LAMBDA * U[0] + Y1[0] * U[2];
    let c2 = -LAMBDA * U[1] + Y1[1] * U[2];
    let k3_term = c1 * e1 + c2 * e2;
    assert!(
        k3_term.abs() > 1.0,
        "c·e = {k3_term} must be far from 0 here"
    );
    let cases: [(Params, usize, f64); 3] = [
        (
            Params {
                k1: 7.0,
                ..base.clone()
            },
            0,
            7.0 * e1,
        ),
        (
            Params {
                k2: 3.0,
                ..base.clone()
            },
            1,
            3.0 * e2,
        ),
        (
            Params {
                k3: 5e-4,
                ..base.clone()
            },
            2,
            5e-4 * k3_term,
        ),
    ];
    for (p, i, term) in cases {
        let (_, x2) = two_steps(p);
        for j in 0..3 {
            let d = x2[j] - x2_base[j];
            let want = if j == i { DT * term } else { 0.0 };
            assert!(
                (d - want).abs() <= 1e-9 * want.abs().max(1e-6),
                "gain of row {i}: Δx̂{j} = {d}, want {want}"
            );
        }
    }
}

#[test]
fn target_velocity_is_subtracted_from_the_camera_velocity() {
    let vp = [0.02, 0.01, -0.03];
    let mut a = harness(params());
    let mut b = harness(params());
    let u_rel = [U[0] - vp[0], U[1] - vp[1], U[2] - vp[2], U[3], U[4], U[5]];
    for y in [Y0, Y1, [45.0, -20.0]] {
        set(&mut a, y, U, Some(vp));
        set(&mut b, y, u_rel, None);
        a.step();
        b.step();
    }
    assert_eq!(state(&mut a), state(&mut b));
    let (_, x_static) = two_steps(params());
    assert_ne!(state(&mut a)[2], x_static[2]);
}

#[test]
fn excitation_is_the_norm_of_c() {
    let mut hs = harness(params());
    set(&mut hs, Y0, U, None);
    hs.step();
    hs.output();
    let c1 = -LAMBDA * U[0] + Y0[0] * U[2];
    let c2 = -LAMBDA * U[1] + Y0[1] * U[2];
    let got = hs.outputs[2].as_vector()[0];
    assert!(rel(got, (c1 * c1 + c2 * c2).sqrt()) < 1e-12, "{got}");
}

#[test]
fn depth_output_is_the_inverse_of_the_third_state() {
    let mut hs = harness(Params {
        initial_depth: 2.5,
        ..params()
    });
    set(&mut hs, Y0, U, None);
    hs.output();
    assert!(rel(hs.outputs[0].as_vector()[0], 2.5) < 1e-15);
    hs.update();
    let x = state(&mut hs);
    assert!(rel(hs.outputs[0].as_vector()[0], 1.0 / x[2]) < 1e-15);
    assert!((x[2] - 0.4).abs() > 1e-6, "the step moved 1/Ẑ");
}

#[test]
fn one_over_depth_is_clamped_to_the_bounds() {
    // A large approach speed drives 1/Ẑ up past 1/z_min within one step; a large retreat speed
    // drives it down past 1/z_max.
    for (vz, bound) in [(2000.0, 1.0 / 0.5), (-2000.0, 1.0 / 4.0)] {
        let mut hs = harness(Params {
            z_min: 0.5,
            z_max: 4.0,
            ..params()
        });
        set(&mut hs, [0.0, 0.0], [0.0, 0.0, vz, 0.0, 0.0, 0.0], None);
        hs.step();
        assert_eq!(state(&mut hs)[2], bound, "v_z {vz}");
    }
    // Exactly at a bound is kept as it is.
    let mut hs = harness(Params {
        z_min: 0.5,
        z_max: 4.0,
        initial_depth: 4.0,
        ..params()
    });
    set(&mut hs, [0.0, 0.0], [0.0; 6], None);
    hs.step();
    assert_eq!(state(&mut hs)[2], 0.25);
    // The initial depth is clamped too.
    let mut hs = harness(Params {
        z_min: 0.5,
        z_max: 4.0,
        initial_depth: 9.0,
        ..params()
    });
    assert_eq!(state(&mut hs)[2], 0.25);
}

#[test]
fn z_max_must_exceed_z_min() {
    for z_max in [0.5, 0.3] {
        let p = Params {
            z_min: 0.5,
            z_max,
            ..params()
        };
        assert!(DepthObserver::new(p).is_err(), "z_max {z_max}");
    }
}

#[test]
fn a_posteriori_outputs_the_next_a_priori_state() {
    let mut prior = harness(params());
    let mut post = harness(Params {
        mode: Mode::APosteriori,
        ..params()
    });
    for y in [Y0, Y1, [45.0, -20.0], [47.0, -18.0]] {
        set(&mut prior, y, U, None);
        set(&mut post, y, U, None);
        let x_post = state(&mut post);
        prior.update();
        post.update();
        assert_eq!(x_post, state(&mut prior));
    }
}

#[test]
fn lost_feature_holds_the_state_and_reinitialises_the_feature() {
    let mut hs = harness(params());
    set(&mut hs, Y0, U, None);
    hs.step();
    let held = state(&mut hs);
    hs.inputs[3].as_vector_mut()[0] = 0.0;
    for _ in 0..5 {
        hs.step();
    }
    assert_eq!(state(&mut hs), held);
    // Re-acquired at Y1: the feature part restarts from y (e = 0), 1/Ẑ continues from the hold.
    set(&mut hs, Y1, U, None);
    hs.step();
    let x = state(&mut hs);
    let a = alpha_u(held[2], Y1, U);
    let want = [Y1[0] + DT * a[0], Y1[1] + DT * a[1], held[2] + DT * a[2]];
    for i in 0..3 {
        assert!(rel(x[i], want[i]) < 1e-12, "x̂{i}: {} vs {}", x[i], want[i]);
    }
}

#[test]
fn non_finite_input_skips_the_step() {
    let mut hs = harness(params());
    set(&mut hs, Y0, U, None);
    hs.step();
    let held = state(&mut hs);
    set(&mut hs, [f64::NAN, 1.0], U, None);
    hs.step();
    set(&mut hs, Y0, [f64::INFINITY, 0.0, 0.0, 0.0, 0.0, 0.0], None);
    hs.step();
    assert_eq!(state(&mut hs), held);
}
