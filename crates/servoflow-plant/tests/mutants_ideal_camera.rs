//! ideal_camera.rs through its `Block` interface: projections written out here (camera rotated
//! about y, target about z, cP = R_Cᵀ (t_T + R_T oP − c)), visibility, hold / ignore, latency, the
//! patch flow and the noise. Ports: inputs camera_pose, target_pose; outputs feature,
//! feature_true, visible, depth, patch; events feature_lost, point_not_visible, input_nonfinite.

use servoflow_core::testkit::Harness;
use servoflow_core::{Events, Inputs, Outputs, Tick};
use servoflow_plant::ideal_camera::{IdealCamera, Params, Visibility};

const DT: f64 = 0.01;
const L: f64 = 800.0;

/// output at tick k (events: lost, not visible, nonfinite), then update.
fn tick(hs: &mut Harness, k: u64, update: bool) -> [bool; 3] {
    let mut flags = [false; 3];
    let t = Tick {
        k,
        t: k as f64 * DT,
        dt: DT,
    };
    hs.block.output(
        &t,
        &Inputs::new(&hs.inputs, &hs.connected),
        &mut Outputs::new(&mut hs.outputs),
        &mut Events::new(&mut flags),
    );
    if update {
        hs.block.update(
            &t,
            &Inputs::new(&hs.inputs, &hs.connected),
            &mut Events::new(&mut flags),
        );
    }
    flags
}

fn cam(hs: &mut Harness, c: [f64; 3], th_y: f64) {
    let (s, co) = (0.5 * th_y).sin_cos();
    hs.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&[c[0], c[1], c[2], co, 0.0, s, 0.0]);
}

fn tgt(hs: &mut Harness, t: [f64; 3], th_z: f64) {
    let (s, co) = (0.5 * th_z).sin_cos();
    hs.inputs[1]
        .as_vector_mut()
        .copy_from_slice(&[t[0], t[1], t[2], co, 0.0, 0.0, s]);
}

/// The camera-frame point and its projection, by hand.
fn expect(c: [f64; 3], th_y: f64, t: [f64; 3], th_z: f64, o: [f64; 3]) -> ([f64; 2], f64) {
    let (sz, cz) = th_z.sin_cos();
    let w = [
        t[0] + cz * o[0] - sz * o[1],
        t[1] + sz * o[0] + cz * o[1],
        t[2] + o[2],
    ];
    let d = [w[0] - c[0], w[1] - c[1], w[2] - c[2]];
    // R_y(θ)ᵀ d
    let (sy, cy) = th_y.sin_cos();
    let p = [cy * d[0] - sy * d[2], d[1], sy * d[0] + cy * d[2]];
    ([L * p[0] / p[2], L * p[1] / p[2]], p[2])
}

fn camera(p: Params) -> Harness {
    Harness::new(Box::new(IdealCamera::new(p).unwrap()), DT, 3).unwrap()
}

fn two_points() -> Vec<Vec<f64>> {
    vec![vec![0.1, 0.0, 0.0], vec![0.0, 0.2, 0.1]]
}

fn close(a: &[f64], b: &[f64], tol: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}");
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol, "{what}: {a:?} vs {b:?}");
    }
}

#[test]
fn projections_depths_and_visibility() {
    let mut hs = camera(Params {
        points: two_points(),
        patch_points: 0,
        ..Default::default()
    });
    let (c, thy, t, thz) = ([0.02, -0.01, -0.1], 0.1, [0.1, -0.05, 1.0], 0.7);
    cam(&mut hs, c, thy);
    tgt(&mut hs, t, thz);
    assert_eq!(tick(&mut hs, 0, true), [false; 3]);
    let (f1, z1) = expect(c, thy, t, thz, [0.1, 0.0, 0.0]);
    let (f2, z2) = expect(c, thy, t, thz, [0.0, 0.2, 0.1]);
    let want = [f1[0], f1[1], f2[0], f2[1]];
    close(hs.outputs[0].as_vector(), &want, 1e-9, "feature");
    close(hs.outputs[1].as_vector(), &want, 1e-9, "feature_true");
    close(hs.outputs[2].as_vector(), &[1.0, 1.0], 0.0, "visible");
    close(hs.outputs[3].as_vector(), &[z1, z2], 1e-12, "depth");
}

/// The target turning between ticks: each tick's points (and patch) are projected with that
/// tick's orientation, and turning back gives the first tick's numbers bit for bit (the rotated
/// points are cached per orientation; a stale cache would keep the previous tick's).
#[test]
fn a_turning_target_is_projected_with_each_ticks_orientation() {
    let mut hs = camera(Params {
        points: two_points(),
        patch_points: 2,
        patch_size: 0.04,
        ..Default::default()
    });
    let (c, thy, t) = ([0.02, -0.01, -0.1], 0.1, [0.1, -0.05, 1.0]);
    cam(&mut hs, c, thy);
    let mut first = None;
    for (k, thz) in [0.7, 0.2, -0.4, 0.7].into_iter().enumerate() {
        tgt(&mut hs, t, thz);
        tick(&mut hs, k as u64, true);
        let (f1, _) = expect(c, thy, t, thz, [0.1, 0.0, 0.0]);
        let (f2, _) = expect(c, thy, t, thz, [0.0, 0.2, 0.1]);
        let want = [f1[0], f1[1], f2[0], f2[1]];
        close(hs.outputs[1].as_vector(), &want, 1e-9, "feature_true");
        close(hs.outputs[0].as_vector(), &want, 1e-9, "feature");
        let patch = hs.outputs[4].as_flow().unwrap().cur[..4].to_vec();
        let (p0, _) = expect(c, thy, t, thz, [-0.02, -0.02, 0.0]);
        close(&patch[0], &p0, 1e-9, "patch corner");
        let now = (hs.outputs[1].as_vector().to_vec(), patch);
        match &first {
            None => first = Some(now),
            Some(f) if k == 3 => assert_eq!(f, &now, "back at the first orientation"),
            Some(_) => {}
        }
    }
}

/// A point leaving the image: visible 0, `point_not_visible`, and with visibility = hold its last
/// visible measurement and `feature_lost`; with ignore its projection and no `feature_lost`.
#[test]
fn hidden_points_hold_or_pass() {
    for vis in [Visibility::Hold, Visibility::Ignore] {
        let mut hs = camera(Params {
            points: vec![vec![0.0; 3], vec![0.05, 0.0, 0.0]],
            patch_points: 0,
            visibility: vis,
            ..Default::default()
        });
        cam(&mut hs, [0.0; 3], 0.0);
        tgt(&mut hs, [0.0, 0.0, 1.0], 0.0);
        assert_eq!(tick(&mut hs, 0, true), [false; 3]);
        let held = hs.outputs[0].as_vector().to_vec();
        close(&held, &[0.0, 0.0, 40.0, 0.0], 1e-12, "first");
        // Target at x = 0.37 m: point 0 at f_u = 296 (inside 320), point 1 at 336 (outside).
        tgt(&mut hs, [0.37, 0.0, 1.0], 0.0);
        let ev = tick(&mut hs, 1, true);
        assert_eq!(ev, [vis == Visibility::Hold, true, false], "{vis:?}");
        close(hs.outputs[2].as_vector(), &[1.0, 0.0], 0.0, "visible");
        let f = hs.outputs[0].as_vector().to_vec();
        assert!((f[0] - 296.0).abs() < 1e-9);
        let want = if vis == Visibility::Hold { 40.0 } else { 336.0 };
        assert!((f[2] - want).abs() < 1e-9, "{vis:?}: {f:?}");
        close(
            &hs.outputs[1].as_vector()[2..],
            &[336.0, 0.0],
            1e-9,
            "feature_true",
        );
    }
    // The bounds: |f_u| < W/2 and |f_v| < H/2 (strict); behind the camera is not visible.
    let mut hs = camera(Params {
        patch_points: 0,
        ..Default::default()
    });
    cam(&mut hs, [0.0; 3], 0.0);
    for (k, (t, seen)) in [
        ([0.399, 0.0, 1.0], true),
        ([0.4, 0.0, 1.0], false),
        ([-0.4, 0.0, 1.0], false),
        ([0.0, 0.299, 1.0], true),
        ([0.0, 0.3, 1.0], false),
        ([0.0, -0.3, 1.0], false),
        ([0.0, 0.0, -1.0], false),
    ]
    .into_iter()
    .enumerate()
    {
        // One measurement per tick: a new tick index for each pose.
        tgt(&mut hs, t, 0.0);
        tick(&mut hs, k as u64, true);
        assert_eq!(
            hs.outputs[2].as_vector()[0],
            if seen { 1.0 } else { 0.0 },
            "{t:?}"
        );
    }
}

/// latency = 2: the feature of tick k is the projection of tick k − 2 (tick 0's before that);
/// feature_true and depth are this tick's.
#[test]
fn latency_delays_the_measurement() {
    let mut hs = camera(Params {
        latency: 2,
        patch_points: 0,
        ..Default::default()
    });
    cam(&mut hs, [0.0; 3], 0.0);
    let x = |k: u64| 0.01 * k as f64;
    for k in 0..6u64 {
        tgt(&mut hs, [x(k), 0.0, 1.0 + x(k)], 0.0);
        tick(&mut hs, k, true);
        let shown = k.saturating_sub(2);
        let fu = L * x(shown) / (1.0 + x(shown));
        assert!((hs.outputs[0].as_vector()[0] - fu).abs() < 1e-9, "k {k}");
        let now = L * x(k) / (1.0 + x(k));
        assert!((hs.outputs[1].as_vector()[0] - now).abs() < 1e-9, "k {k}");
        assert!(
            (hs.outputs[3].as_vector()[0] - (1.0 + x(k))).abs() < 1e-12,
            "k {k}"
        );
    }
}

/// The patch: a 3 × 3 grid, 4 cm wide, in the target's x-y plane; tick 0 has no previous frame
/// (interval 0, invalid); tick 1's flow runs from tick 0's projections to tick 1's.
#[test]
fn patch_flow_between_frames() {
    let mut hs = camera(Params {
        patch_points: 3,
        patch_size: 0.04,
        ..Default::default()
    });
    cam(&mut hs, [0.0; 3], 0.0);
    let proj = |x: f64, y: f64, z: f64| [L * x / z, L * y / z];
    tgt(&mut hs, [0.05, 0.0, 1.0], 0.0);
    tick(&mut hs, 0, true);
    {
        let fl = hs.outputs[4].as_flow().unwrap();
        assert_eq!(fl.len, 9);
        assert_eq!(fl.interval, 0.0);
        assert!(fl.valid[..9].iter().all(|v| !v));
    }
    tgt(&mut hs, [0.06, 0.01, 1.1], 0.0);
    tick(&mut hs, 1, true);
    let fl = hs.outputs[4].as_flow().unwrap();
    assert_eq!(fl.interval, DT);
    for j in 0..3 {
        for i in 0..3 {
            let n = 3 * j + i;
            let (a, b) = (0.02 * (i as f64 - 1.0), 0.02 * (j as f64 - 1.0));
            let prev = proj(0.05 + a, b, 1.0);
            let cur = proj(0.06 + a, 0.01 + b, 1.1);
            close(&fl.prev[n], &prev, 1e-9, "prev");
            close(&fl.cur[n], &cur, 1e-9, "cur");
            assert!(fl.valid[n]);
            assert_eq!(fl.ids[n], n as u64);
        }
    }
    // One patch point: the target point itself.
    let mut hs = camera(Params {
        patch_points: 1,
        ..Default::default()
    });
    cam(&mut hs, [0.0; 3], 0.0);
    tgt(&mut hs, [0.05, 0.0, 1.0], 0.0);
    tick(&mut hs, 0, true);
    close(
        &hs.outputs[4].as_flow().unwrap().cur[0],
        &[40.0, 0.0],
        1e-12,
        "single",
    );
}

#[test]
fn non_finite_poses_and_bad_parameters() {
    let mut hs = camera(Params {
        patch_points: 0,
        ..Default::default()
    });
    cam(&mut hs, [0.0; 3], 0.0);
    tgt(&mut hs, [0.1, 0.0, 1.0], 0.0);
    tick(&mut hs, 0, true);
    hs.inputs[1].as_vector_mut()[0] = f64::NAN;
    assert_eq!(tick(&mut hs, 1, true), [true, true, true]);
    assert!(hs.outputs[1].as_vector().iter().all(|x| x.is_nan()));
    assert!(hs.outputs[3].as_vector()[0].is_nan());
    assert_eq!(hs.outputs[2].as_vector(), &[0.0]);
    close(hs.outputs[0].as_vector(), &[80.0, 0.0], 1e-9, "held");
    assert!(IdealCamera::new(Params {
        points: vec![],
        ..Default::default()
    })
    .is_err());
    assert!(IdealCamera::new(Params {
        points: vec![vec![0.0, 1.0]],
        ..Default::default()
    })
    .is_err());
}

/// noise_px = σ: feature − feature_true over 4000 samples has mean 0 and std σ (standard errors
/// 0.016σ and 0.011σ; bounds 5 of them); the same seed repeats it, another does not.
#[test]
fn seeded_gaussian_noise() {
    let run = |seed: u64| {
        let b = IdealCamera::new(Params {
            noise_px: 0.5,
            patch_points: 0,
            ..Default::default()
        })
        .unwrap();
        let mut hs = Harness::new(Box::new(b), DT, seed).unwrap();
        cam(&mut hs, [0.0; 3], 0.0);
        tgt(&mut hs, [0.0, 0.0, 1.0], 0.0);
        let mut e = vec![];
        for k in 0..2000 {
            tick(&mut hs, k, true);
            let (f, t) = (hs.outputs[0].as_vector(), hs.outputs[1].as_vector());
            e.push(f[0] - t[0]);
            e.push(f[1] - t[1]);
        }
        e
    };
    let e = run(3);
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    assert!(mean.abs() < 5.0 * 0.016 * 0.5, "{mean}");
    assert!((sd - 0.5).abs() < 5.0 * 0.011 * 0.5, "{sd}");
    assert_eq!(run(3), e);
    assert_ne!(run(4), e);
}

/// width, height: a point is visible while |f_u| < W/2 and |f_v| < H/2. With W × H = 200 × 100 a
/// point at f_u = 99 px is seen, one at 101 px is not (the default 640 × 480 sees both); the same
/// for f_v at 49 and 51 px.
#[test]
fn width_and_height_are_the_visibility_bounds() {
    for (w, h, seen) in [
        (200.0, 100.0, [true, false, true, false]),
        (640.0, 480.0, [true; 4]),
    ] {
        let mut hs = camera(Params {
            width: w,
            height: h,
            points: vec![
                vec![0.099, 0.0, 0.0],
                vec![0.101, 0.0, 0.0],
                vec![0.0, 0.049, 0.0],
                vec![0.0, -0.051, 0.0],
            ],
            patch_points: 0,
            ..Default::default()
        });
        // The target 0.8 m in front of the camera: f = 800 · x / 0.8 = 1000 x px.
        cam(&mut hs, [0.0; 3], 0.0);
        tgt(&mut hs, [0.0, 0.0, 0.8], 0.0);
        let ev = tick(&mut hs, 0, true);
        let want: Vec<f64> = seen.iter().map(|s| if *s { 1.0 } else { 0.0 }).collect();
        close(hs.outputs[2].as_vector(), &want, 0.0, &format!("{w} × {h}"));
        assert_eq!(ev[1], seen.contains(&false), "point_not_visible, {w} × {h}");
        close(
            hs.outputs[1].as_vector(),
            &[99.0, 0.0, 101.0, 0.0, 0.0, 49.0, 0.0, -51.0],
            1e-9,
            "feature_true",
        );
    }
}

/// patch_noise_px = σ: the patch points' measured positions minus their exact projections have
/// mean 0 and standard deviation σ over 9 points × 2 axes × 250 ticks (standard errors 0.015σ
/// and 0.011σ; bounds 5 of them); the feature stays exact (noise_px = 0) and a zero σ gives the
/// exact patch.
#[test]
fn patch_noise_is_gaussian_on_the_patch_only() {
    for sigma in [0.0, 0.8] {
        let mut hs = camera(Params {
            patch_noise_px: sigma,
            patch_points: 3,
            patch_size: 0.04,
            ..Default::default()
        });
        cam(&mut hs, [0.0; 3], 0.0);
        tgt(&mut hs, [0.05, 0.0, 1.0], 0.0);
        let mut e = vec![];
        for k in 0..250 {
            tick(&mut hs, k, true);
            close(hs.outputs[0].as_vector(), &[40.0, 0.0], 1e-12, "feature");
            let fl = hs.outputs[4].as_flow().unwrap();
            for j in 0..3 {
                for i in 0..3 {
                    let (a, b) = (0.02 * (i as f64 - 1.0), 0.02 * (j as f64 - 1.0));
                    let c = fl.cur[3 * j + i];
                    e.push(c[0] - L * (0.05 + a));
                    e.push(c[1] - L * b);
                }
            }
        }
        let n = e.len() as f64;
        let mean = e.iter().sum::<f64>() / n;
        let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
        if sigma == 0.0 {
            assert!(e.iter().all(|x| x.abs() < 1e-9), "exact patch");
        } else {
            assert!(mean.abs() < 5.0 * 0.015 * sigma, "mean {mean}");
            assert!((sd - sigma).abs() < 5.0 * 0.011 * sigma, "sd {sd}");
        }
    }
}

/// A patch point's flow is valid only when it is visible in both frames: a 3 × 3 patch (4 cm)
/// whose right column leaves the image at tick 1 (f_u = 800 · 0.405 = 324 ≥ 320) and comes back
/// at tick 2 is invalid at both ticks in that column, valid elsewhere.
#[test]
fn patch_flow_needs_the_point_in_both_frames() {
    let mut hs = camera(Params {
        patch_points: 3,
        patch_size: 0.04,
        ..Default::default()
    });
    cam(&mut hs, [0.0; 3], 0.0);
    for (k, x) in [(0u64, 0.37), (1, 0.385), (2, 0.37), (3, 0.37)] {
        tgt(&mut hs, [x, 0.0, 1.0], 0.0);
        tick(&mut hs, k, true);
        let fl = hs.outputs[4].as_flow().unwrap();
        for n in 0..9 {
            let right = n % 3 == 2;
            let want = match k {
                0 => false,
                1 | 2 => !right,
                _ => true,
            };
            assert_eq!(fl.valid[n], want, "tick {k}, patch point {n}");
        }
    }
}

/// The noise stream: ChaCha8 seeded with the block's seed, N(0, σ) draws taken in order — each
/// point's u then v (only when noise_px > 0), then each patch point's u then v (only when
/// patch_noise_px > 0). So with one noise source switched off the other starts the stream, and
/// each draw is added (not subtracted) to its coordinate. The reference draws are taken here
/// from the same generator and distribution, in that order.
#[test]
fn noise_draws_follow_the_seeded_stream_in_order() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let draws = |seed: u64, sigma: f64, n: usize| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let d = Normal::new(0.0, sigma).unwrap();
        (0..n).map(|_| d.sample(&mut rng)).collect::<Vec<f64>>()
    };
    // Feature noise only (no patch noise), two points: u₀, v₀, u₁, v₁ of tick 0, then tick 1.
    let b = IdealCamera::new(Params {
        noise_px: 0.7,
        points: two_points(),
        patch_points: 2,
        ..Default::default()
    })
    .unwrap();
    let mut hs = Harness::new(Box::new(b), DT, 11).unwrap();
    cam(&mut hs, [0.0; 3], 0.0);
    tgt(&mut hs, [0.05, 0.0, 1.0], 0.0);
    let want = draws(11, 0.7, 8);
    for k in 0..2 {
        tick(&mut hs, k, true);
        let (f, t) = (hs.outputs[0].as_vector(), hs.outputs[1].as_vector());
        for i in 0..4 {
            let e = f[i] - t[i];
            let w = want[4 * k as usize + i];
            assert!((e - w).abs() < 1e-9, "tick {k}, entry {i}: {e} vs {w}");
        }
    }
    // Patch noise only: the 2 × 2 patch points' u, v from the start of the stream.
    let b = IdealCamera::new(Params {
        patch_noise_px: 0.4,
        patch_points: 2,
        patch_size: 0.04,
        ..Default::default()
    })
    .unwrap();
    let mut hs = Harness::new(Box::new(b), DT, 5).unwrap();
    cam(&mut hs, [0.0; 3], 0.0);
    tgt(&mut hs, [0.05, 0.0, 1.0], 0.0);
    tick(&mut hs, 0, true);
    let want = draws(5, 0.4, 8);
    let fl = hs.outputs[4].as_flow().unwrap();
    for j in 0..2 {
        for i in 0..2 {
            let n = 2 * j + i;
            let exact = [
                L * (0.05 + 0.04 * (i as f64 - 0.5)),
                L * 0.04 * (j as f64 - 0.5),
            ];
            for a in 0..2 {
                let e = fl.cur[n][a] - exact[a];
                assert!(
                    (e - want[2 * n + a]).abs() < 1e-9,
                    "patch point {n} axis {a}: {e} vs {}",
                    want[2 * n + a]
                );
            }
        }
    }
}
