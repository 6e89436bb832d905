//! dot_tracker/multi.rs (N dots), continued: the loss causes raised per dot, a tie between two
//! tracks on one blob, predictions checked to 1e-6 px (`reacquire_px` = 1e-6), the first
//! acquisition and the all-lost shift's conditions, and the collinearity test of a diagonal line.
//! Images are black rectangles on white 200, driven through the block's `Block` interface with
//! the events counted per tick.

use servoflow_camera::dot_tracker::{DotTracker, Params};
use servoflow_core::testkit::Harness;

const WHITE: u8 = 200;

/// A rectangle: top-left pixel (x0, y0), width, height (px).
type Rect = (usize, usize, usize, usize);

/// The tracker block in the test kit's harness (which counts its events per tick), and the image size.
struct Rig {
    hs: Harness,
    w: usize,
    h: usize,
    frame: u64,
}

impl Rig {
    /// N dots in a `w` × `h` image, initial guesses at `guess` (image px), `gate` = reacquire_px.
    fn new(w: usize, h: usize, guess: &[[f64; 2]], gate: f64) -> Rig {
        let p = Params {
            width: w as u64,
            height: h as u64,
            dots: guess.len() as u64,
            initial: guess
                .iter()
                .map(|g| vec![g[0] - 0.5 * w as f64, g[1] - 0.5 * h as f64])
                .collect(),
            reacquire_px: gate,
            ..Default::default()
        };
        let block = DotTracker::new(p).expect("valid params");
        let hs = Harness::new(Box::new(block), 0.01, 1).expect("allocates");
        Rig { hs, w, h, frame: 0 }
    }

    /// Feeds a frame of black `rects`; returns (centroids in image px, visible).
    fn frame(&mut self, rects: &[Rect]) -> (Vec<[f64; 2]>, Vec<f64>) {
        self.frame += 1;
        let im = self.hs.inputs[0].as_image_mut().expect("an image input");
        im.data.fill(WHITE);
        for &(x0, y0, rw, rh) in rects {
            for y in y0..y0 + rh {
                im.data[y * self.w + x0..y * self.w + x0 + rw].fill(0);
            }
        }
        im.frame = self.frame;
        self.hs.step();
        let f = self.hs.outputs[0].as_vector();
        let pos = (0..f.len() / 2)
            .map(|i| {
                [
                    f[2 * i] + 0.5 * self.w as f64,
                    f[2 * i + 1] + 0.5 * self.h as f64,
                ]
            })
            .collect();
        (pos, self.hs.outputs[1].as_vector().to_vec())
    }

    fn count(&self, name: &str) -> u64 {
        self.hs
            .event_count(name)
            .unwrap_or_else(|| panic!("no event {name}"))
    }
}

/// The centre (image px, pixel-centre coordinates) of a rectangle.
fn centre(r: Rect) -> [f64; 2] {
    [
        r.0 as f64 + 0.5 * (r.2 as f64 - 1.0),
        r.1 as f64 + 0.5 * (r.3 as f64 - 1.0),
    ]
}

fn sq(x0: usize, y0: usize) -> Rect {
    (x0, y0, 6, 6)
}

/// Asserts that `got` holds the centres of `want`, in order.
fn assert_at(got: &[[f64; 2]], want: &[Rect]) {
    assert_eq!(got.len(), want.len());
    for (g, r) in got.iter().zip(want) {
        let c = centre(*r);
        assert!(
            (g[0] - c[0]).abs() < 1e-9 && (g[1] - c[1]).abs() < 1e-9,
            "{got:?} vs {want:?}"
        );
    }
}

fn guesses(rects: &[Rect]) -> Vec<[f64; 2]> {
    rects.iter().map(|&r| centre(r)).collect()
}

#[test]
fn each_tracked_dot_raises_its_own_loss_cause() {
    let dots = [sq(2, 40), sq(60, 40)];
    let mut rig = Rig::new(128, 128, &guesses(&dots), 40.0);
    let (_, vis) = rig.frame(&dots);
    assert_eq!(vis, [1.0, 1.0]);
    // Dot 1 shrinks to 2 × 2 px (area 4 < min_area_px = 6): too small.
    let (_, vis) = rig.frame(&[dots[0], (62, 42, 2, 2)]);
    assert_eq!(vis, [1.0, 0.0]);
    assert_eq!(rig.count("dot_too_small"), 1);
    assert_eq!(rig.count("dot_not_found"), 0);
    assert_eq!(rig.count("dot_at_border"), 0);
    // Dot 0 moves 2 px left onto the image's first column: at the border.
    let (_, vis) = rig.frame(&[sq(0, 40)]);
    assert_eq!(vis, [0.0, 0.0]);
    assert_eq!(rig.count("dot_at_border"), 1);
    assert_eq!(rig.count("dot_not_found"), 0);
    assert_eq!(rig.count("dot_too_small"), 1);
    assert_eq!(rig.count("dot_lost"), 2);
}

/// Two tracks that jump the same 9 px onto one blob: the second loses it (`dot_merged`).
#[test]
fn two_tracks_jumping_equally_onto_one_blob_keep_the_first() {
    let dots = [sq(40, 40), sq(40, 58)];
    let mut rig = Rig::new(128, 128, &guesses(&dots), 40.0);
    let (f, vis) = rig.frame(&dots);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &dots);
    let (f, vis) = rig.frame(&[sq(40, 49)]);
    assert_eq!(vis, [1.0, 0.0], "dot 1 dropped");
    assert_at(&f[..1], &[sq(40, 49)]);
    assert_eq!(rig.count("dot_merged"), 1);
}

/// As `a_lost_dot_follows_the_mean_translation_of_two_tracked_dots`, with `reacquire_px` =
/// 1e-6: the prediction is the last position plus the mean translation of the frames in which
/// the lost dot was not tracked, exactly (whole-pixel motions), from the frame it was lost in.
#[test]
fn the_mean_translation_prediction_is_exact() {
    let at = |k: usize| {
        [
            sq(20 + 10 * k, 20 + 8 * k),
            sq(60 + 10 * k, 20 + 8 * k),
            sq(40 + 10 * k, 60 + 8 * k),
        ]
    };
    let mut rig = Rig::new(128, 128, &guesses(&at(0)), 1e-6);
    let (_, vis) = rig.frame(&at(0));
    assert_eq!(vis, [1.0; 3]);
    for k in 1..6 {
        let (_, vis) = rig.frame(&at(k)[..2]);
        assert_eq!(vis, [1.0, 1.0, 0.0], "frame {}", k + 1);
    }
    let (f, vis) = rig.frame(&at(6));
    assert_eq!(vis, [1.0; 3], "re-acquired on its exact prediction");
    assert_at(&f, &at(6));
    assert_eq!(rig.count("dot_reacquired"), 1);
}

/// As `all_lost_then_n_blobs_shift_the_predictions_onto_them`, with `reacquire_px` = 1e-6: the
/// shift is the mean offset from the predictions to the blobs, exactly.
#[test]
fn the_all_lost_shift_is_exact() {
    let before = [sq(20, 20), sq(20, 50)];
    let after = [sq(65, 51), sq(65, 81)];
    let mut rig = Rig::new(128, 128, &guesses(&before), 1e-6);
    rig.frame(&before);
    let (_, vis) = rig.frame(&[]);
    assert_eq!(vis, [0.0, 0.0]);
    let (f, vis) = rig.frame(&after);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &after);
}

/// All lost, then more blobs than dots: no shift, so dots whose blobs moved beyond
/// `reacquire_px` (54.6 and 45 px here) stay lost, and an extra blob 60 px away is not taken.
#[test]
fn all_lost_then_more_blobs_than_dots_shifts_nothing() {
    let before = [sq(20, 20), sq(20, 50)];
    let mut rig = Rig::new(128, 128, &guesses(&before), 40.0);
    rig.frame(&before);
    rig.frame(&[]);
    let (_, vis) = rig.frame(&[sq(65, 51), sq(65, 81), sq(20, 110)]);
    assert_eq!(vis, [0.0, 0.0]);
}

/// The first acquisition is greedy nearest-neighbour on the raw guesses (no shift onto the blobs,
/// which the all-lost rule applies only to later frames): guesses 30 px below two blobs 20 px
/// apart give dot 0 the lower blob (10 px from its guess), then dot 1 the upper one.
#[test]
fn the_first_acquisition_takes_the_nearest_blob_to_each_raw_guess() {
    let blobs = [sq(40, 30), sq(40, 50)];
    let g = guesses(&blobs)
        .iter()
        .map(|c| [c[0], c[1] + 30.0])
        .collect::<Vec<_>>();
    let mut rig = Rig::new(128, 128, &g, 40.0);
    let (f, vis) = rig.frame(&blobs);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &[blobs[1], blobs[0]]);
}

/// As `nearly_collinear_tracked_dots_predict_with_their_mean_translation`, on a diagonal line,
/// where the two diagonal terms of S are nearly equal: the collinearity bound is
/// 1e-6 (s_uu + s_vv)², with det S = L²ε²/3 = 833 ≤ 1608 px⁴ (L = 100 px along each axis,
/// ε = 0.5 px) and 919 ≤ 1954 (L = 105). The line stretches by 5 % about its middle dot in two
/// frames while dot 3 (140 px along each axis from the middle) is lost; a blob where it was and one
/// at the stretched place (14 px further on each axis) come up: it takes the first. (A bound on
/// (s_uu − s_vv)² would accept the fit and take the second.)
#[test]
fn nearly_collinear_dots_on_a_diagonal_predict_with_their_mean_translation() {
    let line = |s: usize| [sq(18 - s, 18 - s), sq(118, 118), (218 + s, 218 + s, 6, 7)];
    let (was, stretched) = (sq(258, 258), sq(272, 272));
    let mut dots = line(0).to_vec();
    dots.push(was);
    let mut rig = Rig::new(300, 300, &guesses(&dots), 40.0);
    let (f, vis) = rig.frame(&dots);
    assert_eq!(vis, [1.0; 4]);
    assert_at(&f, &dots);
    let (_, vis) = rig.frame(&line(0));
    assert_eq!(vis, [1.0, 1.0, 1.0, 0.0]);
    let (f, vis) = rig.frame(&line(5));
    assert_eq!(vis, [1.0, 1.0, 1.0, 0.0]);
    assert_at(&f[..3], &line(5));
    let mut back = line(10).to_vec();
    back.extend([was, stretched]);
    let (f, vis) = rig.frame(&back);
    assert_eq!(vis, [1.0; 4], "dot 3 re-acquired");
    let mut want = line(10).to_vec();
    want.push(was);
    assert_at(&f, &want);
}

/// A 50 × 50 dot (R̂ = 28.2 px) with a 6 × 6 dot 55 px from its centre: the large dot's window is
/// the disc ρ = window_factor·R̂ + 2 = 47.1 px, which holds the whole square (its corners are
/// 34.6 px out) and nothing of the small dot (52.5 px), so both centroids are exact, at the
/// acquisition and while tracking. A window of window_factor + R̂ + 2 = 31.8 px would cut the
/// corners, double to 63.6 px and take in the small dot.
#[test]
fn a_large_dots_window_holds_it_and_not_its_neighbour() {
    let dots = [(30, 75, 50, 50), sq(107, 97)];
    let mut rig = Rig::new(200, 200, &guesses(&dots), 40.0);
    for k in 0..3 {
        let (f, vis) = rig.frame(&dots);
        assert_eq!(vis, [1.0, 1.0], "frame {k}");
        assert_at(&f, &dots);
    }
}

/// A dot that jumps 13 px between frames is still found: its dark centroid is searched within
/// 2ρ = 14.8 px of its last centroid (the square spans 10.5 to 15.5 px out, the search's pixel
/// columns reach 15.5), not ρ + 2 = 9.4 px (which sees none of it).
#[test]
fn a_dot_jumping_thirteen_pixels_is_still_tracked() {
    let dots = [sq(30, 30), sq(30, 80)];
    let mut rig = Rig::new(128, 128, &guesses(&dots), 40.0);
    rig.frame(&dots);
    let moved = [sq(43, 30), sq(30, 80)];
    let (f, vis) = rig.frame(&moved);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &moved);
    // Tracked, not lost and found again by the blob search in the same frame.
    assert_eq!(rig.count("dot_not_found"), 0);
    assert_eq!(rig.count("dot_reacquired"), 0);
}

/// Only two tracked dots can merge: a tracked dot that moves onto the last position of a lost
/// one (2 px from it) keeps its track, and the lost dot stays lost (the blob is claimed).
#[test]
fn a_tracked_dot_passing_a_lost_dots_last_position_keeps_its_track() {
    let dots = [sq(40, 40), sq(40, 52)];
    let mut rig = Rig::new(128, 128, &guesses(&dots), 40.0);
    let (_, vis) = rig.frame(&dots);
    assert_eq!(vis, [1.0, 1.0]);
    // Dot 1's window finds dot 0 (12 px away) when dot 1 vanishes: merged, dot 1 dropped.
    let (_, vis) = rig.frame(&dots[..1]);
    assert_eq!(vis, [1.0, 0.0], "dot 1 gone");
    let merged = rig.count("dot_merged");
    let (f, vis) = rig.frame(&[sq(40, 50)]);
    assert_eq!(vis, [1.0, 0.0]);
    assert_at(&f[..1], &[sq(40, 50)]);
    assert_eq!(rig.count("dot_merged"), merged, "no merge with a lost dot");
}

/// The window of a 50 × 50 dot is the disc ρ = window_factor·R̂ + 2 = 47.1 px (R̂ from the
/// area): a one-pixel speck 45.5 px from its centre is inside it and counts in the centroid (the
/// mean of the 2501 dark pixels, every one weighing W − 0 = 200), at the acquisition and while
/// tracking; one 53.5 px out does not (the centroid is the square's centre). A window of
/// window_factor·R̂ − 2 = 43.1 px would leave out the first speck; one of window_factor + R̂ + 2
/// = 31.8 px would cut the square's corners, double to 63.6 px and take in the second.
#[test]
fn a_speck_inside_a_large_dots_window_counts_and_one_outside_does_not() {
    let big = (30, 75, 50, 50);
    let far = sq(150, 20);
    for (speck, inside) in [(100, true), (108, false)] {
        let mut rig = Rig::new(200, 200, &guesses(&[big, far]), 40.0);
        let img = [big, far, (speck, 99, 1, 1)];
        let c = centre(big);
        let want = if inside {
            [
                (2500.0 * c[0] + speck as f64) / 2501.0,
                (2500.0 * c[1] + 99.0) / 2501.0,
            ]
        } else {
            c
        };
        for k in 0..2 {
            let (f, vis) = rig.frame(&img);
            assert_eq!(vis, [1.0, 1.0]);
            assert!(
                (f[0][0] - want[0]).abs() < 1e-9 && (f[0][1] - want[1]).abs() < 1e-9,
                "speck at x = {speck}, frame {k}: {:?} vs {want:?}",
                f[0]
            );
            assert_at(&f[1..], &[far]);
        }
    }
}

/// The first window of an acquisition is window_factor·r + 3 px with r = √(area/π) from the blob
/// search: 39.1 px for a 40 × 40 dot (r = 22.6), which holds it (corners 27.6 px out) and none of
/// a 6 × 6 dot 52 px away. Both are acquired exactly. A first window of window_factor + r + 3 =
/// 27.2 px would cut the corners, double to 54.4 px and meet the small dot on its rim (a border).
#[test]
fn a_large_dots_first_window_holds_it_without_its_neighbour() {
    let dots = [(40, 60, 40, 40), sq(109, 77)];
    let mut rig = Rig::new(200, 200, &guesses(&dots), 40.0);
    let (f, vis) = rig.frame(&dots);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &dots);
    assert_eq!(rig.count("dot_at_border"), 0);
}
