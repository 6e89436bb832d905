//! The disturbance observer (§4, eqs. 9–10 sign-corrected) driven through its block interface, one
//! test per identity, sign and term. Expected values come from closed forms written here from
//! `equations.md` §4 (not from the crate's own functions), so a wrong sign or a dropped term in the
//! block cannot also be in the reference.
//!
//! Ports: inputs (feature, depth, twist, visible), outputs (velocity, residual).

use servoflow_core::testkit::Harness;
use servoflow_ibvs::disturbance_observer::{Discretisation, DisturbanceObserver, Params};

const LAMBDA: f64 = 800.0;
const DT: f64 = 0.01;

fn harness(h: f64, disc: Discretisation) -> Harness {
    let p = Params {
        focal_px: LAMBDA,
        bandwidth: h,
        discretisation: disc,
        z_min: 0.05,
        points: vec![vec![0.0; 3]],
    };
    Harness::new(Box::new(DisturbanceObserver::new(p).unwrap()), DT, 1).unwrap()
}

fn set(hs: &mut Harness, f: [f64; 2], z: f64, nu: [f64; 6], visible: f64) {
    hs.inputs[0].as_vector_mut().copy_from_slice(&f);
    hs.inputs[1].as_vector_mut()[0] = z;
    hs.inputs[2].as_vector_mut().copy_from_slice(&nu);
    hs.inputs[3].as_vector_mut()[0] = visible;
}

fn out(hs: &Harness) -> ([f64; 3], [f64; 2]) {
    let v = hs.outputs[0].as_vector();
    let r = hs.outputs[1].as_vector();
    ([v[0], v[1], v[2]], [r[0], r[1]])
}

/// ḟ = J_f(f, Z) ν of a static point (eq. 2), written out.
fn feature_rate(f: [f64; 2], z: f64, nu: [f64; 6]) -> [f64; 2] {
    let (u, v, l) = (f[0], f[1], LAMBDA);
    let [vx, vy, vz, wx, wy, wz] = nu;
    [
        -l / z * vx + u / z * vz + u * v / l * wx - (l + u * u / l) * wy + v * wz,
        -l / z * vy + v / z * vz + (l + v * v / l) * wx - u * v / l * wy - u * wz,
    ]
}

/// J_v(f, Z) v = A(f) v / Z with A = [[−λ, 0, f_u], [0, −λ, f_v]].
fn jv_times(f: [f64; 2], z: f64, v: [f64; 3]) -> [f64; 2] {
    [
        (-LAMBDA * v[0] + f[0] * v[2]) / z,
        (-LAMBDA * v[1] + f[1] * v[2]) / z,
    ]
}

fn ray_dot(f: [f64; 2], v: [f64; 3]) -> f64 {
    let n = (f[0] * f[0] + f[1] * f[1] + LAMBDA * LAMBDA).sqrt();
    (f[0] * v[0] + f[1] * v[1] + LAMBDA * v[2]) / n
}

/// v − n (n·v): the component of v orthogonal to the ray of f.
fn orthogonal_part(f: [f64; 2], v: [f64; 3]) -> [f64; 3] {
    let n = (f[0] * f[0] + f[1] * f[1] + LAMBDA * LAMBDA).sqrt();
    let ray = [f[0] / n, f[1] / n, LAMBDA / n];
    let d = ray_dot(f, v);
    [v[0] - d * ray[0], v[1] - d * ray[1], v[2] - d * ray[2]]
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol * scale)
}

/// A target moving at v_P = (v_x, v_y, 0) in front of a static camera at constant depth Z: the
/// feature moves at the constant rate c = −J_v(f, Z) v_P = λ (v_x, v_y)/Z (independent of f because
/// v_z = 0). With the Euler pole q = 1 − h·dt the residual is r_k = c·dt·(1 − q^k)/(1 − q) and the
/// estimate v̂_k = (1 − q^k)·(v_P orthogonal to the ray of f_k), exactly (§4: v̂ = J_v† J_v v_P at
/// steady state). So the estimate has the sign of v_P, not its opposite.
fn moving_target_transient(disc: Discretisation, h: f64, q: f64) {
    let (z, vp) = (1.5, [0.1, -0.05, 0.0]);
    let c = [LAMBDA * vp[0] / z, LAMBDA * vp[1] / z];
    let mut hs = harness(h, disc);
    let f0 = [20.0, -12.0];
    for k in 0..400u32 {
        let f = [f0[0] + c[0] * DT * k as f64, f0[1] + c[1] * DT * k as f64];
        set(&mut hs, f, z, [0.0; 6], 1.0);
        hs.output();
        let (v, r) = out(&hs);
        let g = 1.0 - q.powi(k as i32);
        let r_want = [c[0] * DT * g / (1.0 - q), c[1] * DT * g / (1.0 - q)];
        let vp_perp = orthogonal_part(f, vp);
        let v_want = [g * vp_perp[0], g * vp_perp[1], g * vp_perp[2]];
        // Rounding only: a few hundred Euler steps of O(1) numbers; 1e-9 relative to the largest
        // component leaves 6 orders of margin and still sees any changed term (≥ 1e-3 relative).
        if k > 0 {
            assert!(close(&r, &r_want, 1e-9), "tick {k}: r {r:?} vs {r_want:?}");
            assert!(close(&v, &v_want, 1e-9), "tick {k}: v̂ {v:?} vs {v_want:?}");
        } else {
            assert_eq!(v, [0.0; 3], "the first sample starts from zero");
            assert_eq!(r, [0.0; 2]);
        }
        hs.update();
    }
    // Settled: v̂ points along v_P (the feature has drifted to ~230 px, where the ray component
    // of v_P that the observer cannot see is about 10 % of it).
    let (v, _) = out(&hs);
    let along = v[0] * vp[0] + v[1] * vp[1] + v[2] * vp[2];
    assert!(
        along > 0.8 * (vp[0] * vp[0] + vp[1] * vp[1]),
        "v̂ {v:?} vs v_P {vp:?}"
    );
}

#[test]
fn euler_estimate_follows_a_moving_target_with_its_sign() {
    let h = 5.0;
    moving_target_transient(Discretisation::Euler, h, 1.0 - h * DT);
}

#[test]
fn zoh_estimate_uses_the_exact_pole() {
    // discretisation = "zoh": pole e^{−h·dt}, i.e. h replaced by (1 − e^{−h·dt})/dt.
    let h = 20.0;
    moving_target_transient(Discretisation::Zoh, h, (-h * DT).exp());
}

/// The J_f(f, Ẑ)ν term of ẇ: when the measured feature moves exactly as the twist predicts (Euler
/// step with the same Ẑ), the residual stays zero and so does the estimate; adding a constant
/// disturbance rate c on top gives J_v(f, Ẑ) v̂ = −h r with v̂ orthogonal to the ray.
#[test]
fn twist_term_is_compensated_and_estimate_solves_jv() {
    let (z, h) = (1.2, 5.0);
    for c in [[0.0, 0.0], [30.0, -14.0]] {
        let mut hs = harness(h, Discretisation::Euler);
        let mut f = [35.0, -18.0];
        for k in 0..300 {
            let t = k as f64 * DT;
            let nu = [
                0.05 * (3.0 * t).sin(),
                -0.03,
                0.02 * (2.0 * t).cos(),
                0.01,
                -0.02 * t.sin(),
                0.03,
            ];
            set(&mut hs, f, z, nu, 1.0);
            hs.output();
            let (v, r) = out(&hs);
            if c == [0.0, 0.0] {
                assert!(
                    v.iter().chain(&r).all(|x| x.abs() < 1e-9),
                    "tick {k}: v̂ {v:?}, r {r:?}"
                );
            } else if k > 0 {
                let jv = jv_times(f, z, v);
                assert!(
                    close(&jv, &[-h * r[0], -h * r[1]], 1e-9),
                    "tick {k}: J_v v̂ {jv:?} vs −h r"
                );
                assert!(ray_dot(f, v).abs() < 1e-12 * v[0].abs().max(1.0));
            }
            hs.update();
            let fd = feature_rate(f, z, nu);
            f = [f[0] + DT * (fd[0] + c[0]), f[1] + DT * (fd[1] + c[1])];
        }
        if c != [0.0, 0.0] {
            // Steady state of r_{k+1} = (1 − h dt) r_k + c dt: r = c/h.
            let (_, r) = out(&hs);
            assert!(close(&r, &[c[0] / h, c[1] / h], 1e-6), "r {r:?}");
        }
    }
}

#[test]
fn lost_feature_holds_and_decays_the_estimate() {
    let (z, h) = (1.5, 5.0);
    let mut hs = harness(h, Discretisation::Euler);
    let c = [40.0, 10.0];
    let mut f = [0.0, 0.0];
    for _ in 0..200 {
        set(&mut hs, f, z, [0.0; 6], 1.0);
        hs.step();
        f = [f[0] + c[0] * DT, f[1] + c[1] * DT];
    }
    set(&mut hs, f, z, [0.0; 6], 1.0);
    hs.output();
    let (v_seen, _) = out(&hs);
    hs.update(); // this update stores v̂ for the hold
                 // Lost: w frozen, v̂ decays by (1 − h dt) per tick (time constant 1/h, §10), residual 0.
    for m in 1..=20 {
        set(&mut hs, [f64::NAN, f64::NAN], z, [0.0; 6], 0.0);
        hs.update();
        hs.output();
        let (v, r) = out(&hs);
        let g = (1.0 - h * DT).powi(m);
        assert_eq!(r, [0.0, 0.0]);
        let held = [v_seen[0] * g, v_seen[1] * g, v_seen[2] * g];
        // The hold stores the estimate of the last measured tick (the same w and f as the output
        // seen then), so only rounding of the repeated product separates the two.
        assert!(close(&v, &held, 1e-12), "lost tick {m}: {v:?} vs {held:?}");
    }
}

#[test]
fn non_positive_depth_uses_z_min() {
    let mut a = harness(5.0, Discretisation::Euler);
    let mut b = harness(5.0, Discretisation::Euler);
    for k in 0..5 {
        let f = [10.0 + 3.0 * k as f64, -4.0];
        set(&mut a, f, -1.0, [0.0; 6], 1.0);
        set(&mut b, f, 0.05, [0.0; 6], 1.0);
        a.step();
        b.step();
    }
    a.output();
    b.output();
    let (va, _) = out(&a);
    let (vb, _) = out(&b);
    assert!(va.iter().any(|x| *x != 0.0));
    assert_eq!(va, vb);
}

#[test]
fn zero_depth_uses_z_min() {
    // The floor applies to every depth that is not > 0, 0 included.
    let mut a = harness(5.0, Discretisation::Euler);
    let mut b = harness(5.0, Discretisation::Euler);
    for k in 0..5 {
        let f = [10.0 + 3.0 * k as f64, -4.0];
        set(&mut a, f, 0.0, [0.0; 6], 1.0);
        set(&mut b, f, 0.05, [0.0; 6], 1.0);
        a.step();
        b.step();
    }
    a.output();
    b.output();
    assert!(out(&a).0.iter().any(|x| *x != 0.0));
    assert_eq!(out(&a), out(&b));
}

/// Runs a moving target to steady state, then `lost` ticks with visible = 0; returns the harness
/// and the held estimate (the output of the last lost tick).
fn settle_then_lose(h: f64, lost: usize) -> (Harness, [f64; 3]) {
    let (z, c) = (1.5, [40.0, 10.0]);
    let mut hs = harness(h, Discretisation::Euler);
    let mut f = [0.0, 0.0];
    for _ in 0..200 {
        set(&mut hs, f, z, [0.0; 6], 1.0);
        hs.step();
        f = [f[0] + c[0] * DT, f[1] + c[1] * DT];
    }
    for _ in 0..lost {
        set(&mut hs, f, z, [0.0; 6], 0.0);
        hs.update();
    }
    hs.output();
    let held = out(&hs).0;
    (hs, held)
}

/// A non-finite feature while `visible` is 1: the output holds the last estimate, residual 0.
#[test]
fn non_finite_feature_holds_the_estimate() {
    let (mut hs, _) = settle_then_lose(5.0, 0);
    set(&mut hs, [20.0, 3.0], 1.5, [0.0; 6], 1.0);
    hs.output();
    let (v_before, _) = out(&hs);
    hs.update();
    set(&mut hs, [f64::NAN, 3.0], 1.5, [0.0; 6], 1.0);
    hs.output();
    let (v, r) = out(&hs);
    assert_eq!(r, [0.0, 0.0]);
    assert_eq!(
        v, v_before,
        "the hold is the estimate of the last valid update"
    );
}

/// Re-acquisition (§10): w restarts at f − r with r = −J_v(f, Ẑ) v̂_hold / h, so that the estimate
/// continues from the held one. With a static feature and ν = 0 the output one tick later is
/// (1 − h dt) times the held estimate's part orthogonal to the new ray.
#[test]
fn reacquisition_continues_from_the_held_estimate() {
    let h = 5.0;
    let (mut hs, held) = settle_then_lose(h, 10);
    assert!(
        held.iter().map(|x| x.abs()).sum::<f64>() > 0.05,
        "held {held:?}"
    );
    let f_new = [60.0, -30.0];
    set(&mut hs, f_new, 1.5, [0.0; 6], 1.0);
    hs.step(); // the re-acquisition update
    hs.output();
    let (v, _) = out(&hs);
    let p = orthogonal_part(f_new, held);
    let want = [
        (1.0 - h * DT) * p[0],
        (1.0 - h * DT) * p[1],
        (1.0 - h * DT) * p[2],
    ];
    assert!(close(&v, &want, 1e-9), "v̂ {v:?} vs {want:?}");
}

/// h = 0 (the observer off): the estimate is zero and stays finite through a loss and a
/// re-acquisition (no division by h).
#[test]
fn zero_bandwidth_stays_zero_through_a_loss() {
    let (mut hs, held) = settle_then_lose(0.0, 5);
    assert_eq!(held, [0.0; 3]);
    set(&mut hs, [60.0, -30.0], 1.5, [0.0; 6], 1.0);
    hs.step();
    for _ in 0..3 {
        hs.step();
        assert_eq!(out(&hs), ([0.0; 3], out(&hs).1));
        assert!(out(&hs).1.iter().all(|x| x.is_finite()));
    }
}
