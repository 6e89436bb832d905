//! `dot_tracker`: each option on hand-drawn images (uniform dark squares on white 200), whose
//! centroids are known exactly: the weighted centroid of the module docs, weight `W − I` with the
//! white level W of the window's rim, is the square's centre when the rim is all white (white
//! pixels weigh 0). Centroids are exact up to rounding (1e-9 px).

use servoflow_camera::dot_tracker::{DotTracker, Params};
use servoflow_core::testkit::Harness;

use crate::common::{self, mean_std, Gauss};

const WHITE: u8 = 200;

/// A white `w` × `h` canvas.
fn canvas(w: usize, h: usize) -> Vec<u8> {
    vec![WHITE; w * h]
}

/// Draws a `side` × `side` square of grey `g` with its top-left pixel at (x0, y0); returns its
/// centroid (image px, pixel-centre coordinates).
fn square(img: &mut [u8], w: usize, x0: usize, y0: usize, side: usize, g: u8) -> [f64; 2] {
    for y in y0..y0 + side {
        img[y * w + x0..y * w + x0 + side].fill(g);
    }
    let c = (side - 1) as f64 / 2.0;
    [x0 as f64 + c, y0 as f64 + c]
}

fn tracker(p: Params) -> Harness {
    common::harness(DotTracker::new(p).expect("valid params"))
}

/// Feeds `img` as frame `frame` (guess input: `guess`, centred px); returns (feature, visible).
fn frame(h: &mut Harness, img: &[u8], frame: u64, guess: &[f64]) -> (Vec<f64>, Vec<f64>) {
    common::set_image(h, 0, img, frame);
    h.inputs[1].as_vector_mut().copy_from_slice(guess);
    h.step();
    (
        h.outputs[0].as_vector().to_vec(),
        h.outputs[1].as_vector().to_vec(),
    )
}

/// Image px → centred px for a `w` × `h` image.
fn centred(c: [f64; 2], w: usize, h: usize) -> [f64; 2] {
    [c[0] - 0.5 * w as f64, c[1] - 0.5 * h as f64]
}

fn assert_at(f: &[f64], want: &[[f64; 2]]) {
    assert_eq!(f.len(), 2 * want.len());
    for (i, w) in want.iter().enumerate() {
        let e = (f[2 * i] - w[0]).hypot(f[2 * i + 1] - w[1]);
        assert!(
            e < 1e-9,
            "dot {i}: ({}, {}) vs {w:?}",
            f[2 * i],
            f[2 * i + 1]
        );
    }
}

fn one(w: usize, h: usize) -> Params {
    Params {
        width: w as u64,
        height: h as u64,
        ..Default::default()
    }
}

#[test]
fn width_and_height_set_the_image_and_the_centred_origin() {
    for (w, h) in [(96, 64), (128, 80), (640, 480)] {
        let mut img = canvas(w, h);
        let c = square(&mut img, w, 40, 20, 6, 0);
        let mut t = tracker(one(w, h));
        let (f, vis) = frame(&mut t, &img, 1, &[0.0; 2]);
        assert_eq!(vis, [1.0]);
        assert_at(&f, &[centred(c, w, h)]);
    }
}

#[test]
fn dots_and_initial_give_the_identities_in_the_order_of_initial() {
    let (w, h) = (160, 120);
    let mut img = canvas(w, h);
    let c = [
        square(&mut img, w, 20, 20, 6, 0),
        square(&mut img, w, 120, 30, 6, 0),
        square(&mut img, w, 70, 90, 6, 0),
    ];
    // `initial` lists them 2, 0, 1, each guess a few px off: the outputs follow that order.
    let order = [2, 0, 1];
    let initial: Vec<Vec<f64>> = order
        .iter()
        .map(|&i| {
            let f = centred(c[i], w, h);
            vec![f[0] + 4.0, f[1] - 3.0]
        })
        .collect();
    let mut t = tracker(Params {
        dots: 3,
        initial,
        ..one(w, h)
    });
    // N ≥ 2 keeps the blob search's grid of 2-px samples, 5 bytes each (a flag and a u32 slot).
    assert_eq!(t.block.buffer_bytes(), 5 * 80 * 60);
    assert_eq!(tracker(one(w, h)).block.buffer_bytes(), 0);
    let want: Vec<[f64; 2]> = order.iter().map(|&i| centred(c[i], w, h)).collect();
    for k in 1..4 {
        let (f, vis) = frame(&mut t, &img, k, &[0.0; 6]);
        assert_eq!(vis, [1.0; 3]);
        assert_at(&f, &want);
    }
    // Without `initial`, two dots take the order of the `guess` input.
    let mut t = tracker(Params {
        dots: 2,
        ..one(w, h)
    });
    let g: Vec<f64> = [1, 0].iter().flat_map(|&i| centred(c[i], w, h)).collect();
    let (f, vis) = frame(&mut t, &img, 1, &g);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &[centred(c[1], w, h), centred(c[0], w, h)]);
    // The guess is centred px: in a 200 × 60 image, dots at centred u = 9.5 and 89.5. Read
    // without the (W/2, H/2) offset, scaled by it, or with the offsets swapped, the first guess
    // would be nearer the second dot and the identities would swap.
    let (w, h) = (200, 60);
    let mut img = canvas(w, h);
    let c = [
        square(&mut img, w, 107, 27, 6, 0),
        square(&mut img, w, 187, 27, 6, 0),
    ];
    let mut t = tracker(Params {
        dots: 2,
        ..one(w, h)
    });
    let g: Vec<f64> = c.iter().flat_map(|&p| centred(p, w, h)).collect();
    let (f, vis) = frame(&mut t, &img, 1, &g);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &[centred(c[0], w, h), centred(c[1], w, h)]);
}

#[test]
fn reacquire_px_gates_the_blob_a_lost_dot_may_take() {
    // Dot 1 vanishes in frame 2 and comes back 30 px lower in frame 3; dot 0 does not move, so
    // dot 1's prediction is its last position: re-acquired iff 30 ≤ reacquire_px.
    let (w, h) = (128, 96);
    for (gate, back) in [(30.5, true), (29.5, false), (40.0, true)] {
        let mut t = tracker(Params {
            dots: 2,
            initial: vec![vec![-41.0, -5.0], vec![28.0, -5.0]],
            reacquire_px: gate,
            ..one(w, h)
        });
        let mut img = canvas(w, h);
        let c0 = square(&mut img, w, 20, 40, 6, 0);
        let mut full = img.clone();
        let c1 = square(&mut full, w, 90, 40, 6, 0);
        let mut moved = img.clone();
        let c1b = square(&mut moved, w, 90, 70, 6, 0);
        let (f, vis) = frame(&mut t, &full, 1, &[0.0; 4]);
        assert_eq!(vis, [1.0, 1.0]);
        assert_at(&f, &[centred(c0, w, h), centred(c1, w, h)]);
        let (f, vis) = frame(&mut t, &img, 2, &[0.0; 4]);
        assert_eq!(vis, [1.0, 0.0], "gate {gate}: lost");
        assert_at(&f, &[centred(c0, w, h), centred(c1, w, h)]);
        let (f, vis) = frame(&mut t, &moved, 3, &[0.0; 4]);
        if back {
            assert_eq!(vis, [1.0, 1.0], "gate {gate}");
            assert_at(&f, &[centred(c0, w, h), centred(c1b, w, h)]);
        } else {
            assert_eq!(vis, [1.0, 0.0], "gate {gate}");
            assert_at(&f, &[centred(c0, w, h), centred(c1, w, h)]);
        }
    }
}

#[test]
fn threshold_decides_which_pixels_are_the_dot() {
    // A grey-100 square: a dot for thresholds above 100, nothing at or below (strictly darker).
    let (w, h) = (96, 64);
    let mut img = canvas(w, h);
    let c = square(&mut img, w, 50, 30, 6, 100);
    for (thr, found) in [(60.0, false), (100.0, false), (100.5, true), (150.0, true)] {
        let mut t = tracker(Params {
            threshold: thr,
            ..one(w, h)
        });
        let (f, vis) = frame(&mut t, &img, 1, &[0.0; 2]);
        assert_eq!(vis, [if found { 1.0 } else { 0.0 }], "threshold {thr}");
        if found {
            assert_at(&f, &[centred(c, w, h)]);
        }
    }
    // Two grey-100 dots (N ≥ 2 uses the blob search).
    let mut img2 = img.clone();
    let c2 = square(&mut img2, w, 10, 10, 6, 100);
    for (thr, found) in [(100.0, 0.0), (100.5, 1.0)] {
        let mut t = tracker(Params {
            dots: 2,
            threshold: thr,
            initial: vec![centred(c, w, h).to_vec(), centred(c2, w, h).to_vec()],
            ..one(w, h)
        });
        let (f, vis) = frame(&mut t, &img2, 1, &[0.0; 4]);
        assert_eq!(vis, [found; 2], "threshold {thr}");
        if found > 0.0 {
            assert_at(&f, &[centred(c, w, h), centred(c2, w, h)]);
        }
    }
}

#[test]
fn min_area_px_loses_dots_smaller_than_it() {
    // A black 3 × 3 square on white: area Σ(W − I)/(W − I_min) = 9 px² exactly.
    let (w, h) = (96, 64);
    let mut img = canvas(w, h);
    let c = square(&mut img, w, 40, 30, 3, 0);
    for (min, found) in [(6.0, true), (9.0, true), (9.5, false)] {
        let mut t = tracker(Params {
            min_area_px: min,
            ..one(w, h)
        });
        let (f, vis) = frame(&mut t, &img, 1, &[0.0; 2]);
        assert_eq!(vis, [if found { 1.0 } else { 0.0 }], "min_area {min}");
        if found {
            assert_at(&f, &[centred(c, w, h)]);
        }
    }
}

#[test]
fn window_factor_sets_how_far_from_the_dot_texture_is_weighed() {
    // A black 6 × 6 square (R̂ = √(36/π) = 3.39 px) and two grey-150 pixels 12.5 px to its
    // right. ρ = window_factor·R̂ + 2: 7.4 px at 1.6 leaves them out (the centroid is the
    // square's); 15.6 px at 4 takes them in, weight 50 each against 200 per dot pixel:
    // x̄ = (200·36·42.5 + 50·2·55)/(200·36 + 50·2).
    let (w, h) = (128, 96);
    let mut img = canvas(w, h);
    let c = square(&mut img, w, 40, 40, 6, 0);
    img[42 * w + 55] = 150;
    img[43 * w + 55] = 150;
    let pulled = [(7200.0 * 42.5 + 100.0 * 55.0) / 7300.0, 42.5];
    for (wf, want) in [(1.6, c), (4.0, pulled)] {
        let mut t = tracker(Params {
            window_factor: wf,
            ..one(w, h)
        });
        for k in 1..3 {
            let (f, vis) = frame(&mut t, &img, k, &[0.0; 2]);
            assert_eq!(vis, [1.0]);
            assert_at(&f, &[centred(want, w, h)]);
        }
    }
}

#[test]
fn window_factor_sets_the_fine_window_and_the_coarse_reach() {
    // The fine window ρ = 1.6·R̂ + 2 = 7.42 px (R̂ = 3.39) around the black 6 × 6 square leaves
    // out a grey-180 pixel 7.52 px from its centre: acquired and tracked exactly at the square's
    // centre (a window any wider would be pulled by 20·7.5/7220 ≈ 0.02 px).
    let (w, h) = (128, 96);
    let mut img = canvas(w, h);
    let c = square(&mut img, w, 40, 40, 6, 0);
    img[42 * w + 50] = 180;
    let mut t = tracker(one(w, h));
    for k in 1..4 {
        let (f, vis) = frame(&mut t, &img, k, &[0.0; 2]);
        assert_eq!(vis, [1.0]);
        assert_at(&f, &[centred(c, w, h)]);
    }
    // The coarse search looks for dark pixels within 2ρ = 14.84 px (a square, its pixel bounds
    // rounded out: columns up to ⌈42.5 + 14.84⌉ = 58): a jump of 18 px right is followed, one of
    // 19 px is lost.
    for (jump, found) in [(18, true), (19, false)] {
        let mut t = tracker(one(w, h));
        let mut a = canvas(w, h);
        let c0 = square(&mut a, w, 40, 40, 6, 0);
        let mut b = canvas(w, h);
        let c1 = square(&mut b, w, 40 + jump, 40, 6, 0);
        assert_at(&frame(&mut t, &a, 1, &[0.0; 2]).0, &[centred(c0, w, h)]);
        let (f, vis) = frame(&mut t, &b, 2, &[0.0; 2]);
        assert_eq!(vis, [if found { 1.0 } else { 0.0 }], "jump {jump}");
        let want = if found { c1 } else { c0 };
        assert_at(&f, &[centred(want, w, h)]);
    }
}

#[test]
fn max_radius_px_rejects_larger_blobs() {
    // A black 6 × 6 square: R̂ = √(36/π) = 3.385 px.
    let (w, h) = (96, 64);
    let mut img = canvas(w, h);
    let c = square(&mut img, w, 40, 30, 6, 0);
    for (max, found) in [(3.3, false), (3.4, true)] {
        let mut t = tracker(Params {
            max_radius_px: max,
            ..one(w, h)
        });
        let (f, vis) = frame(&mut t, &img, 1, &[0.0; 2]);
        assert_eq!(vis, [if found { 1.0 } else { 0.0 }], "max_radius {max}");
        if found {
            assert_at(&f, &[centred(c, w, h)]);
        }
    }
}

#[test]
fn noise_px_adds_zero_mean_noise_of_that_sigma_to_the_feature() {
    let (w, h) = (64, 48);
    let mut single = canvas(w, h);
    let c0 = square(&mut single, w, 10, 10, 6, 0);
    let mut both = single.clone();
    let c = [c0, square(&mut both, w, 40, 30, 6, 0)];
    let frames = 1500;
    for dots in [1u64, 2] {
        for sigma in [0.0, 0.3] {
            let initial = if dots == 2 {
                c.iter().map(|&p| centred(p, w, h).to_vec()).collect()
            } else {
                vec![]
            };
            let mut t = tracker(Params {
                dots,
                initial,
                noise_px: sigma,
                ..one(w, h)
            });
            let img = if dots == 2 { &both } else { &single };
            let mut dev = vec![Vec::new(); 2 * dots as usize];
            for k in 1..=frames {
                let (f, vis) = frame(&mut t, img, k, &vec![0.0; 2 * dots as usize]);
                assert!(vis.iter().all(|&v| v == 1.0));
                for (i, d) in dev.iter_mut().enumerate() {
                    let truth = centred(c[i / 2], w, h)[i % 2];
                    d.push(f[i] - truth);
                }
            }
            // Exactly σ times the seeded stream (harness seed 1), x then y of each dot per frame.
            let mut g = Gauss::new(1);
            for k in 0..frames as usize {
                for (i, d) in dev.iter().enumerate() {
                    let want = sigma * g.next();
                    assert!(
                        (d[k] - want).abs() < 1e-9,
                        "dots {dots}, frame {k}, {i}: {}",
                        d[k]
                    );
                }
            }
            for (i, d) in dev.iter().enumerate() {
                let (m, s) = mean_std(d);
                if sigma == 0.0 {
                    assert!(
                        m.abs() < 1e-9 && s < 1e-9,
                        "dots {dots}, coordinate {i}: {m} {s}"
                    );
                } else {
                    // 5 standard errors: σ/√n for the mean, σ/√(2n) for σ, n = 1500.
                    let n = frames as f64;
                    assert!(
                        m.abs() < 5.0 * sigma / n.sqrt(),
                        "dots {dots}, {i}: mean {m}"
                    );
                    assert!(
                        (s - sigma).abs() < 5.0 * sigma / (2.0 * n).sqrt(),
                        "dots {dots}, {i}: σ {s}"
                    );
                }
            }
        }
    }
}
