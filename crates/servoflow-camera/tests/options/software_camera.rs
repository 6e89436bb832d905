//! `software_camera`: each option against a renderer of the fronto-parallel card written here
//! from the module docs (render.rs): the camera at the world origin looking along +z, the card
//! parallel to the image at `t`, so card point (a, b) is seen at centred pixel
//! `λ·(t_x + a, t_y + b)/t_z`; a pixel's grey level is `255·exposure·albedo` of its centre's card
//! point, with the card edge and each dot's edge ramped over one pixel (`s = λ/t_z` px per metre),
//! dot albedo 0.06 on the white disc's 0.94, background `background/255`.
//!
//! The reference computes in f64 where the renderer uses f32: a level that falls within a
//! rounding error of a half rounds the other way, so images agree within one grey level, and on
//! few pixels ([`MAX_OFF`]).

use servoflow_camera::software_camera::{Params, SoftwareCamera};
use servoflow_core::testkit::Harness;

use crate::common::{self, pose};

const WHITE: f64 = 0.94;
const BLACK: f64 = 0.06;
/// Pixels of an image allowed one grey level off the reference (f32 against f64 rounding).
const MAX_OFF: usize = 5;

/// One frame's outputs: image bytes, frame number, feature_true, visible.
struct Shot {
    data: Vec<u8>,
    frame: u64,
    truth: Vec<f64>,
    visible: Vec<f64>,
}

fn camera(p: Params) -> Harness {
    common::harness(SoftwareCamera::new(p).expect("valid params"))
}

/// One tick with the card at `t` (no rotation), the camera at the origin.
fn tick(h: &mut Harness, t: [f64; 3]) -> Shot {
    h.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&pose([0.0; 3], [0.0; 3]));
    h.inputs[1]
        .as_vector_mut()
        .copy_from_slice(&pose(t, [0.0; 3]));
    h.step();
    let img = common::image(&h.outputs[0]);
    Shot {
        data: img.data.clone(),
        frame: img.frame,
        truth: h.outputs[1].as_vector().to_vec(),
        visible: h.outputs[2].as_vector().to_vec(),
    }
}

fn shoot(p: Params, t: [f64; 3]) -> Shot {
    tick(&mut camera(p), t)
}

/// The card point (m) whose image is the centre of pixel (c, r).
fn card_point(p: &Params, t: [f64; 3], c: usize, r: usize) -> [f64; 2] {
    let s = p.focal_px / t[2];
    let u = c as f64 - 0.5 * p.width as f64;
    let v = r as f64 - 0.5 * p.height as f64;
    [u / s - t[0], v / s - t[1]]
}

/// Grey levels (unrounded) of the plain card at `t`; dots flagged in `hidden` are drawn white.
fn reference(p: &Params, t: [f64; 3], hidden: &[bool]) -> Vec<f64> {
    let (w, h) = (p.width as usize, p.height as usize);
    let s = p.focal_px / t[2];
    let (half, bg) = (0.5 * p.card_size, p.background / 255.0);
    let mut out = vec![0.0; w * h];
    for r in 0..h {
        for c in 0..w {
            let [a, b] = card_point(p, t, c, r);
            let edge = (a.abs().max(b.abs()) - half) * s;
            let alb = if edge >= 0.5 {
                bg
            } else {
                let mut card = WHITE;
                for (q, hid) in p.points.iter().zip(hidden) {
                    let d = (a - q[0]).hypot(b - q[1]);
                    if d < p.ring_radius && !hid {
                        let cov = (0.5 - (d - p.dot_radius) * s).clamp(0.0, 1.0);
                        card = WHITE + (BLACK - WHITE) * cov;
                    }
                }
                if edge > -0.5 {
                    bg + (0.5 - edge) * (card - bg)
                } else {
                    card
                }
            };
            out[r * w + c] = 255.0 * p.exposure * alb;
        }
    }
    out
}

/// `passes` separable [1 2 1]/4 passes over a `w`-wide image (edges replicated).
fn blur(img: &mut [f64], w: usize, passes: usize) {
    let h = img.len() / w;
    for _ in 0..passes {
        let src = img.to_vec();
        for r in 0..h {
            for c in 0..w {
                let at = |cc: usize| src[r * w + cc];
                img[r * w + c] =
                    0.25 * (at(c.saturating_sub(1)) + at((c + 1).min(w - 1))) + 0.5 * at(c);
            }
        }
        let src = img.to_vec();
        for r in 0..h {
            for c in 0..w {
                let at = |rr: usize| src[rr * w + c];
                img[r * w + c] =
                    0.25 * (at(r.saturating_sub(1)) + at((r + 1).min(h - 1))) + 0.5 * at(r);
            }
        }
    }
}

/// Asserts `img` is `want` rounded (clamped to 0–255): exactly, but for at most [`MAX_OFF`]
/// pixels one grey level off (none was in any image here when this was written).
fn assert_image(img: &[u8], want: &[f64], what: &str) {
    assert_eq!(img.len(), want.len(), "{what}: image size");
    let mut off = 0;
    for (i, (&g, &x)) in img.iter().zip(want).enumerate() {
        let e = x.round().clamp(0.0, 255.0) as u8;
        assert!(g.abs_diff(e) <= 1, "{what}: pixel {i} is {g}, want {x}");
        off += (g != e) as usize;
    }
    assert!(off <= MAX_OFF, "{what}: {off} pixels one level off");
}

fn plain(points: Vec<Vec<f64>>) -> Params {
    Params {
        points,
        texture_cells: 0,
        ..Default::default()
    }
}

/// λ (X/Z, Y/Z) of card point (a, b) with the card at `t`.
fn projection(focal: f64, t: [f64; 3], a: f64, b: f64) -> [f64; 2] {
    [focal * (t[0] + a) / t[2], focal * (t[1] + b) / t[2]]
}

fn assert_truth(truth: &[f64], want: &[[f64; 2]]) {
    for (i, w) in want.iter().enumerate() {
        for j in 0..2 {
            let g = truth[2 * i + j];
            assert!(
                (g - w[j]).abs() <= 1e-9 * w[j].abs().max(1.0),
                "point {i}: {g} vs {w:?}"
            );
        }
    }
}

#[test]
fn focal_px_scales_the_projection_and_the_drawn_card() {
    let t = [0.05, -0.03, 1.2];
    for focal in [500.0, 800.0, 1100.0] {
        let p = Params {
            focal_px: focal,
            ..plain(vec![vec![0.02, 0.01, 0.0]])
        };
        let shot = shoot(p.clone(), t);
        assert_truth(&shot.truth, &[projection(focal, t, 0.02, 0.01)]);
        assert_image(&shot.data, &reference(&p, t, &[false]), "focal");
    }
}

#[test]
fn width_and_height_set_the_image_and_its_principal_point() {
    let (w, h) = (320u64, 200u64);
    let p = Params {
        width: w,
        height: h,
        ..plain(vec![vec![0.0; 3]])
    };
    let t = [0.01, 0.02, 1.0];
    let shot = shoot(p.clone(), t);
    assert_eq!(shot.data.len(), 320 * 200);
    assert_image(&shot.data, &reference(&p, t, &[false]), "320×200");
    // Visible while f_u ∈ [−W/2, W/2 − 1] and f_v ∈ [−H/2, H/2 − 1] (λ = 800, Z = 1).
    let vis =
        |p: &Params, fu: f64, fv: f64| shoot(p.clone(), [fu / 800.0, fv / 800.0, 1.0]).visible;
    assert_eq!(vis(&p, 158.9, 0.0), [1.0]);
    assert_eq!(vis(&p, 159.1, 0.0), [0.0]);
    assert_eq!(vis(&p, -159.9, 0.0), [1.0]);
    assert_eq!(vis(&p, -160.1, 0.0), [0.0]);
    assert_eq!(vis(&p, 0.0, 98.9), [1.0]);
    assert_eq!(vis(&p, 0.0, 99.1), [0.0]);
    assert_eq!(vis(&p, 0.0, -99.9), [1.0]);
    assert_eq!(vis(&p, 0.0, -100.1), [0.0]);
    // The default 640 × 480 image still holds the points the small one does not.
    let big = plain(vec![vec![0.0; 3]]);
    assert_eq!(vis(&big, 159.1, 99.1), [1.0]);
}

#[test]
fn points_are_drawn_and_projected_in_their_order() {
    let pts = vec![
        vec![0.03, -0.02, 0.0],
        vec![-0.035, 0.0, 0.0],
        vec![0.0, 0.035, 0.0],
    ];
    let p = plain(pts.clone());
    let t = [-0.02, 0.01, 0.9];
    let shot = shoot(p.clone(), t);
    let want: Vec<[f64; 2]> = pts
        .iter()
        .map(|q| projection(800.0, t, q[0], q[1]))
        .collect();
    assert_truth(&shot.truth, &want);
    assert_eq!(shot.visible, [1.0; 3]);
    assert_image(&shot.data, &reference(&p, t, &[false; 3]), "three dots");
}

#[test]
fn card_size_and_dot_radius_set_the_drawn_shapes() {
    let t = [0.0, 0.0, 1.0];
    for (card, dot, ring) in [
        (0.06, 0.004, 0.01),
        (0.2, 0.012, 0.02),
        (0.12, 0.002, 0.016),
    ] {
        let p = Params {
            card_size: card,
            dot_radius: dot,
            ring_radius: ring,
            ..plain(vec![vec![0.01, 0.0, 0.0]])
        };
        let shot = shoot(p.clone(), t);
        assert_image(&shot.data, &reference(&p, t, &[false]), "card and dot");
        // The dark area (level < the midpoint of dot and white) is the dot's disc, π(λr/Z)²,
        // within its one-pixel ramp's perimeter.
        let mid = 0.5 * 255.0 * (WHITE + BLACK);
        let s = 800.0;
        let on_card = |i: usize| {
            let [a, b] = card_point(&p, t, i % 640, i / 640);
            a.abs().max(b.abs()) < 0.5 * card - 1.0 / s
        };
        let dark = (0..shot.data.len())
            .filter(|&i| on_card(i) && (shot.data[i] as f64) < mid)
            .count() as f64;
        let rp = 800.0 * dot;
        let area = std::f64::consts::PI * rp * rp;
        assert!(
            (dark - area).abs() <= 2.0 * std::f64::consts::PI * rp + 4.0,
            "{dark} vs {area}"
        );
        // The card's white area (not background, not dot): (λ·card)² minus the dot.
        let white = shot.data.iter().filter(|&&g| g as f64 > mid).count() as f64;
        let side = 800.0 * card;
        assert!(
            (white - (side * side - area)).abs() <= 4.0 * side + 8.0,
            "{white} vs {side}²"
        );
    }
}

/// The card point, distance from the default dot (at the origin) and grey level of every
/// pixel of the textured card at `t` that lies at least 2 px inside the card's edge.
fn inner_card(p: &Params, t: [f64; 3], data: &[u8]) -> Vec<([f64; 2], f64, u8)> {
    let s = p.focal_px / t[2];
    let half = 0.5 * p.card_size - 2.0 / s;
    let mut v = Vec::new();
    for r in 0..p.height as usize {
        for c in 0..p.width as usize {
            let [a, b] = card_point(p, t, c, r);
            if a.abs() < half && b.abs() < half {
                v.push(([a, b], a.hypot(b), data[r * p.width as usize + c]));
            }
        }
    }
    v
}

#[test]
fn ring_radius_is_the_white_disc_around_the_dot_on_the_texture() {
    // On the textured card the disc between the dot's ramp and the ring's is white (0.94·255 =
    // 239.7 → 240); beyond it the texture's cells have albedos in [0.40, 0.90] (≤ 229.5).
    let t = [0.0, 0.0, 1.0];
    for ring in [0.012, 0.02, 0.03] {
        let p = Params {
            ring_radius: ring,
            ..Default::default()
        };
        let shot = shoot(p.clone(), t);
        let px = 1.0 / 800.0;
        let (mut inside, mut outside) = (0, 0);
        for (_, d, g) in inner_card(&p, t, &shot.data) {
            if d > p.dot_radius + 2.0 * px && d < ring - 2.0 * px {
                assert_eq!(g, 240, "ring {ring}: at {d} m");
                inside += 1;
            } else if d > ring + 2.0 * px {
                assert!(g <= 230, "ring {ring}: texture at {d} m is {g}");
                outside += 1;
            }
        }
        let (r0, r1) = (800.0 * p.dot_radius + 2.0, 800.0 * ring - 2.0);
        let annulus = std::f64::consts::PI * (r1 * r1 - r0 * r0);
        assert!(inside as f64 > 0.8 * annulus, "{inside} of {annulus}");
        assert!(outside > 1000, "{outside}");
    }
}

#[test]
fn texture_cells_sets_the_cell_pattern_or_a_plain_card() {
    let t = [0.0, 0.0, 1.0];
    let levels = |cells: u64| {
        let p = Params {
            texture_cells: cells,
            ..Default::default()
        };
        let shot = shoot(p.clone(), t);
        let far = p.ring_radius + 2.0 / 800.0;
        let pts: Vec<_> = inner_card(&p, t, &shot.data)
            .into_iter()
            .filter(|x| x.1 > far)
            .collect();
        (p, pts)
    };
    // 0: plain white.
    let (_, pts) = levels(0);
    assert!(pts.len() > 5000 && pts.iter().all(|x| x.2 == 240));
    // 1: one cell, smoothing a constant leaves it constant: one level of the texture's range.
    let (_, pts) = levels(1);
    let g0 = pts[0].2;
    assert!((102..=230).contains(&g0), "{g0}");
    assert!(pts.iter().all(|x| x.2 == g0));
    // 4: cells of 32 texels (128/4); texels more than 4 from a cell's edge are untouched by the
    // two radius-2 box passes, so each cell's core (texel coordinate 5 to 26 within the cell,
    // the bilinear pair included) has one level; at least two cells differ.
    let (p, pts) = levels(4);
    let cell = p.card_size / 4.0;
    let mut core: Vec<Option<u8>> = vec![None; 16];
    for ([a, b], _, g) in pts {
        let (ta, tb) = (
            (a + 0.06) * 128.0 / p.card_size - 0.5,
            (b + 0.06) * 128.0 / p.card_size - 0.5,
        );
        let (ci, cj) = (((a + 0.06) / cell) as usize, ((b + 0.06) / cell) as usize);
        let (ia, ib) = (ta - 32.0 * ci as f64, tb - 32.0 * cj as f64);
        if (5.0..=26.0).contains(&ia) && (5.0..=26.0).contains(&ib) {
            let slot = &mut core[cj * 4 + ci];
            assert_eq!(*slot.get_or_insert(g), g, "cell ({ci}, {cj})");
        }
    }
    let mut seen: Vec<u8> = core.iter().flatten().copied().collect();
    assert_eq!(seen.len(), 16, "every cell has a core");
    seen.sort_unstable();
    seen.dedup();
    assert!(seen.len() >= 2, "{seen:?}");
}

#[test]
fn background_and_exposure_scale_the_grey_levels() {
    let t = [0.01, -0.01, 1.0];
    for (bg, exposure) in [(30.0, 1.0), (200.0, 1.0), (80.0, 0.5), (60.0, 2.0)] {
        let p = Params {
            background: bg,
            exposure,
            ..plain(vec![vec![0.0; 3]])
        };
        let shot = shoot(p.clone(), t);
        assert_image(&shot.data, &reference(&p, t, &[false]), "levels");
        // Far from the card: the background times the exposure.
        assert_eq!(shot.data[0], (bg * exposure).round() as u8);
        // The white card saturates at 255 for exposure 2 (0.94·510 = 479.4).
        let centre_white = shot.data[(240 + 20) * 640 + 320];
        assert_eq!(
            centre_white,
            (WHITE * 255.0 * exposure).round().min(255.0) as u8
        );
    }
}

#[test]
fn noise_has_its_sigma_inside_the_rendered_box_only() {
    let t = [0.0, 0.0, 1.0];
    for sigma in [1.5, 4.0] {
        let p = Params {
            noise: sigma,
            ..plain(vec![vec![0.0; 3]])
        };
        let shot = shoot(p.clone(), t);
        // The white card away from the dot and the edge: 239.7 + noise, rounded (never clipped:
        // Irwin–Hall(4) reaches ±2√3·σ < 14).
        let dev: Vec<f64> = inner_card(&p, t, &shot.data)
            .iter()
            .filter(|x| x.1 > p.dot_radius + 2.0 / 800.0)
            .map(|x| x.2 as f64 - 255.0 * WHITE)
            .collect();
        let n = dev.len() as f64;
        let (m, s) = common::mean_std(&dev);
        // Rounding adds 1/12 to the variance. Bounds: 5 standard errors (σ/√n for the mean,
        // σ/√(2n) for σ), n ≈ 9000.
        let want = (sigma * sigma + 1.0 / 12.0).sqrt();
        assert!(m.abs() < 5.0 * sigma / n.sqrt(), "σ {sigma}: mean {m}");
        assert!(
            (s - want).abs() < 5.0 * sigma / (2.0 * n).sqrt(),
            "σ {sigma}: {s} vs {want}"
        );
        // Outside the card's box (its edge ± 2 px): the exact background.
        let far: Vec<u8> = (0..480)
            .flat_map(|r| (0..640).map(move |c| (r, c)))
            .filter(|&(r, c)| (r as f64 - 240.0).abs().max((c as f64 - 320.0).abs()) > 53.0)
            .map(|(r, c)| shot.data[r * 640 + c])
            .collect();
        assert!(far.len() > 290_000 && far.iter().all(|&g| g == 80));
        // Exactly the seeded stream (harness seed 1): one draw per pixel of the box, row after
        // row; the box is the card's image (±48 px around the centre) widened by 2 px and
        // rounded out, [270, 370) × [190, 290); noise = σ·√3·(Irwin–Hall(4) of the draw's four
        // 16-bit parts − 2).
        let want = reference(&p, t, &[false]);
        let mut g = common::Gauss::new(1);
        let mut off = 0;
        for r in 190..290 {
            for c in 270..370 {
                let z = g.next_u64();
                let parts = (0..4).map(|i| (z >> (16 * i)) & 0xffff).sum::<u64>();
                let n = (parts as f64 / 65536.0 - 2.0) * 3f64.sqrt();
                let e = (want[r * 640 + c] + sigma * n).round().clamp(0.0, 255.0) as u8;
                let got = shot.data[r * 640 + c];
                assert!(
                    got.abs_diff(e) <= 1,
                    "σ {sigma}: pixel ({c}, {r}) is {got}, want {e}"
                );
                off += (got != e) as usize;
            }
        }
        assert!(off <= MAX_OFF, "σ {sigma}: {off} pixels one level off");
    }
}

#[test]
fn blur_px_is_round_two_sigma_squared_binomial_passes() {
    let t = [0.004, -0.003, 1.0];
    for (b, passes) in [(0.35, 0), (0.5, 1), (1.0, 2), (1.5, 5)] {
        let p = Params {
            blur_px: b,
            ..plain(vec![vec![0.0; 3]])
        };
        let shot = shoot(p.clone(), t);
        let mut want = reference(&p, t, &[false]);
        blur(&mut want, 640, passes);
        assert_image(&shot.data, &want, &format!("blur {b}"));
    }
}

#[test]
fn latency_shows_the_frame_rendered_that_many_frames_ago() {
    let at = |k: usize| [0.002 * k as f64 - 0.01, 0.001 * k as f64, 1.0];
    let mut now = camera(Params::default());
    let mut late = camera(Params {
        latency: 3,
        ..Default::default()
    });
    let fresh: Vec<Shot> = (0..8).map(|k| tick(&mut now, at(k))).collect();
    for k in 0..8 {
        let shot = tick(&mut late, at(k));
        let shown = &fresh[k.saturating_sub(3)];
        assert!(shot.data == shown.data, "tick {k}");
        assert_eq!(shot.truth, shown.truth, "tick {k}");
        assert_eq!(shot.frame, k as u64 + 1, "a new frame every tick");
    }
    assert!(fresh[0].data != fresh[3].data, "the card moved");
}

#[test]
fn occlusion_and_occluded_points_hide_the_dots_in_the_window() {
    let pts = vec![vec![-0.03, 0.0, 0.0], vec![0.03, 0.0, 0.0]];
    let t = [0.0, 0.0, 1.0];
    // t0 ≤ t < t1 with t = k·0.01: ticks 2 and 3.
    for (which, hid) in [(vec![], [true, true]), (vec![1.0], [false, true])] {
        let p = Params {
            occlusion: vec![0.015, 0.035],
            occluded_points: which,
            ..plain(pts.clone())
        };
        let mut h = camera(p.clone());
        for k in 0..6 {
            let shot = tick(&mut h, t);
            let inside = (2..4).contains(&k);
            let hidden = if inside { hid } else { [false; 2] };
            let vis: Vec<f64> = hidden.iter().map(|&x| if x { 0.0 } else { 1.0 }).collect();
            assert_eq!(shot.visible, vis, "tick {k}");
            assert_image(&shot.data, &reference(&p, t, &hidden), &format!("tick {k}"));
        }
    }
}

#[test]
fn drop_frames_hold_the_previous_frame_within_half_a_period() {
    let at = |k: usize| [0.003 * k as f64, 0.0, 1.0];
    // 0.034 is 0.4 periods from tick 3; 0.056 is 0.4 from tick 6 (and 0.6 from tick 5).
    let mut h = camera(Params {
        drop_frames: vec![0.034, 0.056],
        ..Default::default()
    });
    let mut free = camera(Params::default());
    let mut last: Option<Shot> = None;
    for k in 0..8 {
        let shot = tick(&mut h, at(k));
        let fresh = tick(&mut free, at(k));
        if k == 3 || k == 6 {
            let prev = last.as_ref().unwrap();
            assert!(shot.data == prev.data, "tick {k}: held image");
            assert_eq!(
                (shot.frame, &shot.truth),
                (prev.frame, &prev.truth),
                "tick {k}"
            );
        } else {
            assert!(shot.data == fresh.data, "tick {k}: new frame");
            assert_eq!(shot.truth, fresh.truth, "tick {k}");
            let dropped = (k > 3) as u64 + (k > 6) as u64;
            assert_eq!(shot.frame, k as u64 + 1 - dropped, "tick {k}");
        }
        last = Some(shot);
    }
}

/// Each frame clears the box the previous one drew: a card cut by the image's top edge (its box
/// from row 0, columns 272 to 368), then centred, then cut by the top edge again, gives on each
/// frame the image a new camera gives of that pose alone.
#[test]
fn each_frame_clears_the_previous_frames_box() {
    let (top, centre) = ([0.0, -0.28, 1.0], [0.0, 0.0, 1.0]);
    let mut h = camera(Params::default());
    for (k, t) in [top, centre, top, centre].into_iter().enumerate() {
        let shot = tick(&mut h, t);
        let fresh = shoot(Params::default(), t);
        assert!(shot.data == fresh.data, "frame {}: {t:?}", k + 1);
    }
    // The top-edge pose draws on row 0 (so the next frame clears from row 0) and not everywhere.
    let shot = shoot(Params::default(), top);
    let bg = shot.data[0];
    assert!(shot.data[..640].iter().any(|&g| g != bg));
    assert!(shot.data[..272].iter().all(|&g| g == bg));
}

/// The texture is drawn from the block's seed, all of its bits: the same seed draws the same card,
/// seeds differing in one bit (bit 0, bit 15, bit 40) each another card.
#[test]
fn the_texture_is_drawn_from_every_bit_of_the_seed() {
    let shot = |seed: u64| {
        let cam = SoftwareCamera::new(Params::default()).expect("valid params");
        let mut h = Harness::new(Box::new(cam), common::DT, seed).expect("allocates");
        tick(&mut h, [0.0, 0.0, 1.0]).data
    };
    let base = shot(1);
    assert_eq!(base, shot(1));
    for other in [0, 1 | 1 << 15, 1 | 1 << 40] {
        assert_ne!(base, shot(other), "seed {other:#x}");
    }
}

/// A card with a corner behind the camera (3 cm in front of it, turned 80° about y: corners at
/// z = 0.03 ± 0.059 m) is not drawn: the frame is the background. Turned 20° (all corners in front) it is.
#[test]
fn a_card_with_a_corner_behind_the_camera_is_not_drawn() {
    let shot = |deg: f64| {
        let mut h = camera(Params::default());
        h.inputs[0]
            .as_vector_mut()
            .copy_from_slice(&pose([0.0; 3], [0.0; 3]));
        h.inputs[1]
            .as_vector_mut()
            .copy_from_slice(&pose([0.0, 0.0, 0.03], [0.0, deg.to_radians(), 0.0]));
        h.step();
        common::image(&h.outputs[0]).data.clone()
    };
    let bg = shoot(Params::default(), [0.0, 0.0, -1.0]).data;
    assert!(
        bg.iter().all(|&g| g == bg[0]),
        "a card behind the camera draws nothing"
    );
    assert_eq!(shot(80.0), bg);
    assert_ne!(shot(20.0), bg);
}
