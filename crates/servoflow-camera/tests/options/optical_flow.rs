//! `optical_flow`: each option on analytic images: a field of Gaussian blobs shifted by a known
//! amount per frame (so every track's true motion is that shift), or bright squares whose corner
//! strengths are known in ratio. The block's docs (module comment) fix the ROI, the validity rule
//! and the re-seeding rule checked here; OpenCV's documented semantics fix the rest (the
//! iteration and ε termination of `calcOpticalFlowPyrLK`, the quality and distance rules of
//! `goodFeaturesToTrack`).

use servoflow_camera::optical_flow::{OpticalFlow, Params};
use servoflow_core::FlowSet;

use crate::common::{self, mean_std, Gauss};

pub(crate) const W: usize = 160;
pub(crate) const H: usize = 120;

/// Gaussian blobs `[x, y, amplitude]` (image px, grey) on a jittered 9-px grid over the image.
pub(crate) fn blobs() -> Vec<[f64; 3]> {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut v = Vec::new();
    for j in 0..16 {
        for i in 0..20 {
            let (x, y) = (9.0 * i as f64 + 4.0 * u(), 9.0 * j as f64 + 4.0 * u());
            let a = (40.0 + 30.0 * u()) * if u() < 0.5 { -1.0 } else { 1.0 };
            v.push([x - 10.0, y - 10.0, a]);
        }
    }
    v
}

/// The blob field moved by `shift` (px) in a `w` × `h` image (absolute pixel positions).
pub(crate) fn field(b: &[[f64; 3]], w: usize, h: usize, shift: [f64; 2]) -> Vec<u8> {
    let mut img = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut g = 128.0;
            for &[bx, by, a] in b {
                let (dx, dy) = (x as f64 - bx - shift[0], y as f64 - by - shift[1]);
                let r2 = dx * dx + dy * dy;
                if r2 < 100.0 {
                    g += a * (-r2 / 8.0).exp();
                }
            }
            img[y * w + x] = g.round().clamp(0.0, 255.0) as u8;
        }
    }
    img
}

/// Runs the block over `frames` (image, feature in centred px), frame numbers 1, 2, …; the flow
/// output of each.
fn run(p: Params, frames: &[(Vec<u8>, [f64; 2])]) -> Vec<FlowSet> {
    let mut h = common::harness(OpticalFlow::new(p).expect("valid params"));
    let mut out = Vec::new();
    for (k, (img, f)) in frames.iter().enumerate() {
        common::set_image(&mut h, 0, img, k as u64 + 1);
        h.inputs[1].as_vector_mut().copy_from_slice(f);
        h.inputs[2].as_vector_mut()[0] = 1.0;
        h.step();
        out.push(h.outputs[0].as_flow().expect("a flow").clone());
    }
    out
}

pub(crate) fn params() -> Params {
    Params {
        width: W as u64,
        height: H as u64,
        ..Default::default()
    }
}

/// `n` frames of the field moving by `step` px per frame, the feature at the centre.
fn moving(step: [f64; 2], n: usize) -> Vec<(Vec<u8>, [f64; 2])> {
    let b = blobs();
    (0..n)
        .map(|k| {
            let s = [step[0] * k as f64, step[1] * k as f64];
            (field(&b, W, H, s), [0.0, 0.0])
        })
        .collect()
}

/// Per pair of `f`: its error against the motion `step` (px).
fn errors(f: &FlowSet, step: [f64; 2]) -> Vec<f64> {
    (0..f.len)
        .map(|i| (f.cur[i][0] - f.prev[i][0] - step[0]).hypot(f.cur[i][1] - f.prev[i][1] - step[1]))
        .collect()
}

/// The analytic gradient (grey/px) of the blob field moved by `shift` at (x, y) (image px).
fn gradient(b: &[[f64; 3]], shift: [f64; 2], x: f64, y: f64) -> [f64; 2] {
    let mut g = [0.0; 2];
    for &[bx, by, a] in b {
        let (dx, dy) = (x - bx - shift[0], y - by - shift[1]);
        let r2 = dx * dx + dy * dy;
        if r2 < 100.0 {
            let e = a * (-r2 / 8.0).exp() / 4.0;
            g[0] -= e * dx;
            g[1] -= e * dy;
        }
    }
    g
}

/// OpenCV's LK eigenvalue test quantity for a window of side `win` at image point `p`: the
/// smaller eigenvalue of the mean of g gᵀ over the window, with g in Scharr units (32·grey/px)
/// and OpenCV's fixed-point scale 2⁻²⁰, i.e. λ_min(mean g gᵀ)/1024 for g in grey/px.
fn min_eig_at(b: &[[f64; 3]], p: [f64; 2], win: i32) -> f64 {
    let half = win / 2;
    let (mut a11, mut a12, mut a22) = (0.0, 0.0, 0.0);
    for j in -half..=half {
        for i in -half..=half {
            let g = gradient(b, [0.0; 2], p[0] + i as f64, p[1] + j as f64);
            a11 += g[0] * g[0];
            a12 += g[0] * g[1];
            a22 += g[1] * g[1];
        }
    }
    let n = (win * win) as f64;
    let (a11, a12, a22) = (a11 / n, a12 / n, a22 / n);
    let l = 0.5 * (a11 + a22 - ((a11 - a22).powi(2) + 4.0 * a12 * a12).sqrt());
    l / 1024.0
}

fn centre_px(f: [f64; 2]) -> [f64; 2] {
    [f[0] + 0.5 * W as f64, f[1] + 0.5 * H as f64]
}

#[test]
fn width_and_height_set_the_centred_origin_of_every_point() {
    // The same pixels in a 160 × 120 and a 200 × 150 image (the feature on the same pixel): the
    // tracks are the same, and their centred coordinates differ by the principal points'
    // difference (20, 15) px exactly.
    let b = blobs();
    let step = [1.3, -0.7];
    let frames = |w: usize, h: usize, f: [f64; 2]| -> Vec<(Vec<u8>, [f64; 2])> {
        (0..3)
            .map(|k| (field(&b, w, h, [step[0] * k as f64, step[1] * k as f64]), f))
            .collect()
    };
    let small = run(params(), &frames(W, H, [0.0, 0.0]));
    let big = run(
        Params {
            width: 200,
            height: 150,
            ..Default::default()
        },
        &frames(200, 150, [-20.0, -15.0]),
    );
    for k in 1..3 {
        let (s, g) = (&small[k], &big[k]);
        assert_eq!(
            (s.len, &s.valid, &s.ids),
            (g.len, &g.valid, &g.ids),
            "frame {k}"
        );
        for i in 0..s.len {
            for j in 0..2 {
                let d = [20.0, 15.0][j];
                assert_eq!(s.prev[i][j], g.prev[i][j] + d, "frame {k} track {i}");
                assert_eq!(s.cur[i][j], g.cur[i][j] + d, "frame {k} track {i}");
            }
        }
        // And they follow the motion: LK on the quantised field is within 0.05 px.
        assert_eq!(s.valid_count(), s.len);
        assert!(
            errors(s, step).iter().all(|&e| e < 0.05),
            "{:?}",
            errors(s, step)
        );
    }
}

#[test]
fn max_tracks_is_the_capacity_and_the_strongest_corners_come_first() {
    let fr = moving([0.5, 0.25], 2);
    let ten = run(
        Params {
            max_tracks: 10,
            ..params()
        },
        &fr,
    );
    let four = run(
        Params {
            max_tracks: 4,
            ..params()
        },
        &fr,
    );
    let all = run(params(), &fr);
    assert_eq!((four[1].capacity(), four[1].len), (4, 4));
    assert_eq!((ten[1].capacity(), ten[1].len), (10, 10));
    assert_eq!((all[1].capacity(), all[1].len), (32, 32));
    // goodFeaturesToTrack returns the strongest corners first: the first 4 of 10 are the 4.
    assert_eq!(four[1].prev[..4], ten[1].prev[..4]);
    assert_eq!(four[1].cur[..4], ten[1].cur[..4]);
}

#[test]
fn min_tracks_sets_when_the_tracks_are_re_seeded_with_new_ids() {
    // A still image: every seeded track survives, so n survivors re-seed iff n < min_tracks.
    let fr = moving([0.0, 0.0], 5);
    let n = run(params(), &fr)[1].len as u64;
    assert_eq!(n, 32);
    for (min, reseed) in [(1, false), (n, false), (n + 1, true)] {
        let f = run(
            Params {
                min_tracks: min,
                ..params()
            },
            &fr,
        );
        for (k, fk) in f.iter().enumerate().skip(1) {
            assert_eq!(fk.valid_count() as u64, n, "frame {k}");
            let first = if reseed { (k as u64 - 1) * n } else { 0 };
            let want: Vec<u64> = (first..first + n).collect();
            assert_eq!(
                fk.ids[..n as usize],
                want[..],
                "min_tracks {min}, frame {k}"
            );
        }
    }
}

#[test]
fn roi_half_px_bounds_the_seeds_and_the_valid_tracks() {
    // Seeds lie in the ROI square (half-size r, its pixel bounds rounded out: ≤ r + 1) around
    // the feature. Then, on the same image, the feature moves by (12, 9) px: a track is valid iff
    // it is within 1.25·r of the new feature.
    let img = moving([0.0, 0.0], 1).remove(0).0;
    let d = [12.0, 9.0];
    let fr = vec![(img.clone(), [0.0, 0.0]), (img, d)];
    for (r, some_invalid) in [(20.0, true), (40.0, false)] {
        let f = &run(
            Params {
                roi_half_px: r,
                ..params()
            },
            &fr,
        )[1];
        assert!(f.len > 10, "r {r}: {} seeds", f.len);
        let far = (0..f.len).map(|i| f.prev[i][0].abs().max(f.prev[i][1].abs()));
        let widest = far.fold(0.0, f64::max);
        assert!(
            widest <= r + 1.0 && widest > 0.6 * r,
            "r {r}: seeds up to {widest}"
        );
        let lim = 1.25 * r;
        let rel = |i: usize| [f.cur[i][0] - d[0], f.cur[i][1] - d[1]];
        for i in 0..f.len {
            let inside = rel(i)[0].abs() <= lim && rel(i)[1].abs() <= lim;
            assert_eq!(f.valid[i], inside, "r {r}: track {i} at {:?}", f.cur[i]);
        }
        // The image did not move: the tracks whose LK window stays in the new crop (half-size
        // r + win/2 + 2^max_level + 2 around the new feature, so |cur − f| ≤ r + 4) stay put
        // within 0.01 px. (Valid tracks beyond that, up to 1.25·r, see the crop's reflected
        // border and may be wrong.)
        let e = errors(f, [0.0, 0.0]);
        let in_crop = |i: usize| rel(i)[0].abs().max(rel(i)[1].abs()) <= r + 4.0;
        assert!(
            (0..f.len).all(|i| !in_crop(i) || e[i] < 0.01),
            "r {r}: {e:?}"
        );
        assert_eq!(f.valid_count() < f.len, some_invalid, "r {r}");
    }
}

#[test]
fn win_px_sets_how_far_lk_sees_without_a_pyramid() {
    // Without a pyramid (max_level = 0), a 5-px motion is found by a 21-px window and lost by a
    // 3-px one, which does not reach the moved blobs (the blobs' σ is 2 px).
    let step = [5.0, 0.0];
    let fr = moving(step, 2);
    let good = |win: u64| {
        let f = &run(
            Params {
                win_px: win,
                max_level: 0,
                ..params()
            },
            &fr,
        )[1];
        let e = errors(f, step);
        (0..f.len).filter(|&i| f.valid[i] && e[i] < 0.1).count()
    };
    assert_eq!(good(21), 32);
    assert!(good(3) < 16, "{}", good(3));
}

#[test]
fn max_level_lets_the_pyramid_follow_larger_motions() {
    // A 12-px motion with a 13-px window: out of reach at the base level, within reach at
    // level 3 (12/8 = 1.5 px there).
    let step = [12.0, 0.0];
    let fr = moving(step, 2);
    let good = |lvl: u64| {
        let f = &run(
            Params {
                max_level: lvl,
                ..params()
            },
            &fr,
        )[1];
        let e = errors(f, step);
        (0..f.len).filter(|&i| f.valid[i] && e[i] < 0.1).count()
    };
    assert!(good(3) >= 24, "{}", good(3));
    assert!(good(0) <= 8, "{}", good(0));
}

#[test]
fn max_iterations_and_epsilon_px_end_the_lk_iterations() {
    let step = [0.7, 0.0];
    let fr = moving(step, 2);
    let flow = |p: Params| run(p, &fr).remove(1);
    // No iteration: each point stays at its initial guess, the previous position.
    let none = flow(Params {
        max_iterations: 0,
        ..params()
    });
    assert_eq!(none.valid_count(), 32);
    assert!((0..32).all(|i| none.cur[i] == none.prev[i]));
    // ε = 10 px (OpenCV's largest) stops after the first step, as one iteration does.
    let one = flow(Params {
        max_iterations: 1,
        ..params()
    });
    let eps = flow(Params {
        epsilon_px: 10.0,
        ..params()
    });
    assert_eq!(one.cur[..32], eps.cur[..32]);
    // Iterating to ε = 0.01 px moves the points further, onto the motion.
    let conv = flow(params());
    assert!((0..32).any(|i| conv.cur[i] != one.cur[i]));
    let (eo, ec) = (errors(&one, step), errors(&conv, step));
    let mean = |e: &[f64]| e.iter().sum::<f64>() / e.len() as f64;
    assert!(mean(&ec) < mean(&eo), "{} vs {}", mean(&ec), mean(&eo));
    assert!(ec.iter().all(|&e| e < 0.05));
}

#[test]
fn min_eig_drops_the_tracks_whose_window_has_too_little_texture() {
    // λ_min of each track's window from the field's analytic gradient; OpenCV's Scharr
    // derivatives of the 8-bit image differ from it by a few per cent, so only tracks more than
    // 20 % from the threshold are judged.
    let b = blobs();
    let fr = moving([0.5, 0.0], 2);
    let base = &run(params(), &fr)[1];
    let eig: Vec<f64> = (0..base.len)
        .map(|i| min_eig_at(&b, centre_px(base.prev[i]), 13))
        .collect();
    let mut sorted = eig.clone();
    sorted.sort_by(f64::total_cmp);
    let t = sorted[sorted.len() / 2];
    let f = &run(
        Params {
            min_eig: t,
            ..params()
        },
        &fr,
    )[1];
    let (mut kept, mut dropped) = (0, 0);
    assert_eq!(f.prev[..f.len], base.prev[..base.len], "same seeds");
    for (i, &l) in eig.iter().enumerate() {
        if l > 1.2 * t {
            assert!(f.valid[i], "track {i}: λ {l} > {t}");
            kept += 1;
        } else if l < t / 1.2 {
            assert!(!f.valid[i], "track {i}: λ {l} < {t}");
            dropped += 1;
        }
    }
    assert!(kept >= 4 && dropped >= 4, "{kept} kept, {dropped} dropped");
    assert_eq!(base.valid_count(), 32);
}

#[test]
fn quality_keeps_corners_stronger_than_that_fraction_of_the_best() {
    // Three bright 10-px squares on grey 100, contrasts 100, 50, 20: corner strengths (∝ contrast²)
    // 1, 0.25, 0.04 of the best; quality q keeps the 4 corners of each square with ratio ≥ q.
    let mut img = vec![100u8; W * H];
    let squares = [(56usize, 200u8), (76, 150), (96, 120)];
    for &(x0, g) in &squares {
        for y in 55..65 {
            img[y * W + x0..y * W + x0 + 10].fill(g);
        }
    }
    let fr = vec![(img.clone(), [0.0, 0.0]), (img, [0.0, 0.0])];
    for (q, n_sq) in [(0.01, 3), (0.1, 2), (0.3, 1)] {
        let f = &run(
            Params {
                quality: q,
                ..params()
            },
            &fr,
        )[1];
        assert_eq!(f.len, 4 * n_sq, "quality {q}");
        for i in 0..f.len {
            let p = centre_px(f.prev[i]);
            let near = squares[..n_sq].iter().any(|&(x0, _)| {
                let x0 = x0 as f64;
                [x0, x0 + 9.0].iter().any(|cx| (p[0] - cx).abs() <= 1.5)
                    && [55.0, 64.0].iter().any(|cy: &f64| (p[1] - cy).abs() <= 1.5)
            });
            assert!(
                near,
                "quality {q}: seed at {p:?} is not a kept square's corner"
            );
        }
    }
}

#[test]
fn min_distance_px_spaces_the_seeds() {
    let fr = moving([0.0, 0.0], 2);
    let mut counts = Vec::new();
    for d in [2.0, 8.0, 14.0] {
        let f = &run(
            Params {
                min_distance_px: d,
                max_tracks: 200,
                min_tracks: 200,
                ..params()
            },
            &fr,
        )[1];
        for i in 0..f.len {
            for j in 0..i {
                let s = (f.prev[i][0] - f.prev[j][0]).hypot(f.prev[i][1] - f.prev[j][1]);
                assert!(s >= d, "min_distance {d}: seeds {i}, {j} are {s} px apart");
            }
        }
        counts.push(f.len);
    }
    assert!(counts[0] > counts[1] && counts[1] > counts[2], "{counts:?}");
}

#[test]
fn noise_px_adds_zero_mean_noise_of_that_sigma_to_the_current_points() {
    let fr = moving([0.4, 0.3], 30);
    let clean = run(params(), &fr);
    let sigma = 0.25;
    let noisy = run(
        Params {
            noise_px: sigma,
            ..params()
        },
        &fr,
    );
    let mut d = Vec::new();
    for (c, n) in clean.iter().zip(&noisy).skip(1) {
        assert_eq!((c.len, &c.valid, &c.ids), (n.len, &n.valid, &n.ids));
        assert_eq!(
            c.prev[..c.len],
            n.prev[..n.len],
            "the tracks go on from the clean points"
        );
        for i in 0..c.len {
            for j in 0..2 {
                let e = n.cur[i][j] - c.cur[i][j];
                if c.valid[i] {
                    d.push(e);
                } else {
                    assert_eq!(e, 0.0);
                }
            }
        }
    }
    // Exactly σ times the seeded stream (harness seed 1), x then y of each valid track in order.
    let mut g = Gauss::new(1);
    for (k, &e) in d.iter().enumerate() {
        let want = sigma * g.next();
        assert!((e - want).abs() < 1e-9, "draw {k}: {e} vs {want}");
    }
    // 5 standard errors: σ/√n for the mean, σ/√(2n) for σ (n ≈ 1800).
    let n = d.len() as f64;
    assert!(n > 1500.0, "{n}");
    let (m, s) = mean_std(&d);
    assert!(m.abs() < 5.0 * sigma / n.sqrt(), "mean {m}");
    assert!((s - sigma).abs() < 5.0 * sigma / (2.0 * n).sqrt(), "σ {s}");
}
