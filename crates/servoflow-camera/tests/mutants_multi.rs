//! dot_tracker/multi.rs (N dots): which blobs the re-acquisition may give to a lost dot. Images
//! are hand-drawn black 6 × 6 squares on white 200 (centroid: the square's centre, radius
//! R̂ = √(36/π) = 3.385 px), driven through the block's `Block` interface in the test kit.

use servoflow_camera::dot_tracker::{DotTracker, Params};
use servoflow_core::testkit::Harness;

const WHITE: u8 = 200;
const W: usize = 128;
const H: usize = 128;

/// A white canvas with black 6 × 6 squares at the given top-left pixels.
fn image(tops: &[(usize, usize)]) -> Vec<u8> {
    let mut img = vec![WHITE; W * H];
    for &(x0, y0) in tops {
        for y in y0..y0 + 6 {
            img[y * W + x0..y * W + x0 + 6].fill(0);
        }
    }
    img
}

/// The centred coordinates (px) of the square whose top-left pixel is (x0, y0).
fn centre(x0: usize, y0: usize) -> [f64; 2] {
    [
        x0 as f64 + 2.5 - 0.5 * W as f64,
        y0 as f64 + 2.5 - 0.5 * H as f64,
    ]
}

/// Feeds `img` as frame `k`; returns (feature, visible).
fn frame(h: &mut Harness, img: &[u8], k: u64) -> (Vec<f64>, Vec<f64>) {
    let im = h.inputs[0].as_image_mut().expect("an image input");
    im.data.copy_from_slice(img);
    im.frame = k;
    h.step();
    (
        h.outputs[0].as_vector().to_vec(),
        h.outputs[1].as_vector().to_vec(),
    )
}

/// N dots in a `W` × `H` tracker with `initial` at the squares with these top-left pixels.
fn tracker(tops: &[(usize, usize)]) -> Harness {
    let initial = tops.iter().map(|&(x, y)| centre(x, y).to_vec()).collect();
    let p = Params {
        width: W as u64,
        height: H as u64,
        dots: tops.len() as u64,
        initial,
        ..Default::default()
    };
    Harness::new(Box::new(DotTracker::new(p).expect("valid params")), 0.01, 1).expect("allocates")
}

/// Asserts that `f` (centred px, 2N) holds the centres of the squares at `tops`, in order.
fn assert_at(f: &[f64], tops: &[(usize, usize)]) {
    let want: Vec<f64> = tops.iter().flat_map(|&(x, y)| centre(x, y)).collect();
    assert_eq!(f.len(), want.len());
    assert!(
        f.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9),
        "{f:?} vs {want:?}"
    );
}

/// A blob is claimed by a tracked dot (so not offered to a lost one) only within twice that dot's
/// coarse window, 2 (window_factor · R̂ + 2) = 2 (1.6 · 3.385 + 2) = 14.83 px. Dot 1, 20 px below
/// dot 0 (outside dot 0's windows), vanishes for a frame and comes back at the same place: it is
/// re-acquired there. A reach of 4 · window_factor · R̂ = 21.7 px would leave it to dot 0.
#[test]
fn a_blob_beyond_a_tracked_dots_claim_is_reacquired() {
    let (a, b) = ((40, 40), (40, 60));
    let initial = vec![centre(a.0, a.1).to_vec(), centre(b.0, b.1).to_vec()];
    let mut t = Harness::new(
        Box::new(
            DotTracker::new(Params {
                width: W as u64,
                height: H as u64,
                dots: 2,
                initial,
                ..Default::default()
            })
            .expect("valid params"),
        ),
        0.01,
        1,
    )
    .expect("allocates");
    let want = [centre(a.0, a.1), centre(b.0, b.1)].concat();
    let both = image(&[a, b]);
    let (f, vis) = frame(&mut t, &both, 1);
    assert_eq!(vis, [1.0, 1.0]);
    assert!(
        f.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9),
        "{f:?}"
    );
    let (_, vis) = frame(&mut t, &image(&[a]), 2);
    assert_eq!(vis, [1.0, 0.0], "dot 1 gone");
    let (f, vis) = frame(&mut t, &both, 3);
    assert_eq!(vis, [1.0, 1.0], "dot 1 back");
    assert!(
        f.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9),
        "{f:?}"
    );
}

/// With one or two dots tracked a lost dot's prediction moves by their mean translation: dots 0
/// and 1 move by d = (10, 8) px a frame while dot 2 is gone for five frames, so its prediction is
/// its last position + d, …, + 6d, where it comes back (re-acquired: distance 0 ≤ reacquire_px =
/// 40). The sum of the two motions times 2 (4d a frame) would put it 18·|d| away; that sum modulo 2
/// on one axis (0: the prediction left in place on it) 60 px (u) or 48 px (v) away.
#[test]
fn a_lost_dot_follows_the_mean_translation_of_two_tracked_dots() {
    let at = |k: usize| {
        [
            (20 + 10 * k, 20 + 8 * k),
            (60 + 10 * k, 20 + 8 * k),
            (40 + 10 * k, 60 + 8 * k),
        ]
    };
    let mut t = tracker(&at(0));
    let (f, vis) = frame(&mut t, &image(&at(0)), 1);
    assert_eq!(vis, [1.0; 3]);
    assert_at(&f, &at(0));
    for k in 1..6 {
        let (_, vis) = frame(&mut t, &image(&at(k)[..2]), k as u64 + 1);
        assert_eq!(vis, [1.0, 1.0, 0.0], "dot 2 gone, frame {}", k + 1);
    }
    let (f, vis) = frame(&mut t, &image(&at(6)), 7);
    assert_eq!(
        vis, [1.0; 3],
        "dot 2 back where the motion of the others puts it"
    );
    assert_at(&f, &at(6));
}

/// Every dot lost, then exactly N blobs: the predictions are first shifted by the mean offset
/// from them to the blobs, so a card that moved by (45, 31) px (54.6 px, beyond reacquire_px =
/// 40) while nothing was tracked gets its identities back.
#[test]
fn all_lost_then_n_blobs_shift_the_predictions_onto_them() {
    let before = [(20, 20), (20, 50)];
    let after = [(65, 51), (65, 81)];
    let mut t = tracker(&before);
    let (f, vis) = frame(&mut t, &image(&before), 1);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &before);
    let (_, vis) = frame(&mut t, &image(&[]), 2);
    assert_eq!(vis, [0.0, 0.0], "both gone");
    let (f, vis) = frame(&mut t, &image(&after), 3);
    assert_eq!(vis, [1.0, 1.0], "both back, moved");
    assert_at(&f, &after);
}

/// Greedy re-acquisition takes the closest (dot, blob) pair first; of pairs at the same distance
/// the first found (blobs in reading order) is kept. Dot 1 is lost and two blobs come up
/// exactly 20 px left and right of its prediction (the centroids of whole squares are exact):
/// it takes the left one, the first in reading order.
#[test]
fn a_tie_in_distance_goes_to_the_first_blob_in_reading_order() {
    let tops = [(20, 20), (58, 70)];
    let mut t = tracker(&tops);
    let (f, vis) = frame(&mut t, &image(&tops), 1);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &tops);
    let (_, vis) = frame(&mut t, &image(&tops[..1]), 2);
    assert_eq!(vis, [1.0, 0.0], "dot 1 gone");
    let (f, vis) = frame(&mut t, &image(&[(20, 20), (38, 70), (78, 70)]), 3);
    assert_eq!(vis, [1.0, 1.0], "dot 1 re-acquired");
    assert_at(&f, &[(20, 20), (38, 70)]);
}

/// Two tracked dots whose windows both land on one blob: the one that jumped further loses it
/// (no identity is duplicated). Dots 18 px apart, then a single blob 7 px from dot 0 and 11 px
/// from dot 1: dot 0 tracks it, dot 1 is lost.
#[test]
fn two_tracks_on_one_blob_keep_the_one_that_jumped_less() {
    let tops = [(40, 40), (40, 58)];
    let mut t = tracker(&tops);
    let (f, vis) = frame(&mut t, &image(&tops), 1);
    assert_eq!(vis, [1.0, 1.0]);
    assert_at(&f, &tops);
    let (f, vis) = frame(&mut t, &image(&[(40, 47)]), 2);
    assert_eq!(vis, [1.0, 0.0], "dot 1 dropped");
    assert_at(&f[..2], &[(40, 47)]);
}

/// A white `w` × `h` canvas with black rectangles `(x0, y0, width, height)` (top-left pixel, px).
fn canvas(w: usize, h: usize, rects: &[(usize, usize, usize, usize)]) -> Vec<u8> {
    let mut img = vec![WHITE; w * h];
    for &(x0, y0, rw, rh) in rects {
        for y in y0..y0 + rh {
            img[y * w + x0..y * w + x0 + rw].fill(0);
        }
    }
    img
}

/// The centred coordinates (px) of a rectangle's centre in a `w` × `h` image.
fn rect_centre(w: usize, h: usize, r: (usize, usize, usize, usize)) -> [f64; 2] {
    [
        r.0 as f64 + 0.5 * (r.2 as f64 - 1.0) - 0.5 * w as f64,
        r.1 as f64 + 0.5 * (r.3 as f64 - 1.0) - 0.5 * h as f64,
    ]
}

/// A default tracker of the dots `rects` (initial guesses on their centres) in a `w` × `h` image.
fn rect_tracker(w: usize, h: usize, rects: &[(usize, usize, usize, usize)]) -> Harness {
    let p = Params {
        width: w as u64,
        height: h as u64,
        dots: rects.len() as u64,
        initial: rects
            .iter()
            .map(|&r| rect_centre(w, h, r).to_vec())
            .collect(),
        ..Default::default()
    };
    Harness::new(Box::new(DotTracker::new(p).expect("valid params")), 0.01, 1).expect("allocates")
}

/// Asserts that `f` (centred px) holds the centres of `rects`, in order.
fn assert_rects(f: &[f64], w: usize, h: usize, rects: &[(usize, usize, usize, usize)]) {
    let want: Vec<f64> = rects.iter().flat_map(|&r| rect_centre(w, h, r)).collect();
    assert_eq!(f.len(), want.len());
    assert!(
        f.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9),
        "{f:?} vs {want:?}"
    );
}

/// The claim of a tracked dot scales with its radius: 2 (window_factor · R̂ + 2) px. A 50 × 50
/// square (R̂ = √(2500/π) = 28.21 px) claims every blob within 2 (1.6 · 28.21 + 2) = 94.3 px of
/// its centre. Dot 1, a 6 × 6 square 75 px right of it, vanishes for a frame and comes back at the
/// same place: inside that claim, so it stays lost (the claim is the big dot's coarse window, whose
/// dark centroid it shifts by 36 · 75 / 2536 = 1.06 px, too little to move the big dot's refined
/// centroid). A claim of 2 (window_factor + R̂ + 2) = 63.6 px would give the blob back to dot 1.
#[test]
fn a_large_dot_claims_the_blobs_within_its_coarse_window() {
    let (w, h) = (200, 200);
    let (big, small) = ((30, 75, 50, 50), (127, 97, 6, 6));
    let mut t = rect_tracker(w, h, &[big, small]);
    let (f, vis) = frame(&mut t, &canvas(w, h, &[big, small]), 1);
    assert_eq!(vis, [1.0, 1.0]);
    assert_rects(&f, w, h, &[big, small]);
    let (f, vis) = frame(&mut t, &canvas(w, h, &[big]), 2);
    assert_eq!(vis, [1.0, 0.0], "dot 1 gone");
    assert_rects(&f[..2], w, h, &[big]);
    let (f, vis) = frame(&mut t, &canvas(w, h, &[big, small]), 3);
    assert_eq!(vis, [1.0, 0.0], "dot 1's blob is claimed by dot 0");
    assert_rects(&f, w, h, &[big, small]);
    // 90 px away: still within the 94.3 px claim (a claim of 2 (1.6 · 28.21 − 2) = 86.3 px
    // would not hold it).
    let (_, vis) = frame(&mut t, &canvas(w, h, &[big, (142, 97, 6, 6)]), 4);
    assert_eq!(vis, [1.0, 0.0], "a blob 90 px away is claimed too");
}

/// Three tracked dots on one line to within 0.5 px over 320 px are (nearly) collinear for the
/// affine fit of a lost dot's prediction: det S = L²ε²/3 ≤ 1e-6 (tr S)² ≈ 4e-6 L⁴ (ε = 0.5; for
/// L = 160: 2133 ≤ 2621 px⁴, for L = 168: 2352 ≤ 3186), so the prediction takes their mean
/// translation. While dot 3, 200 px along the line from its middle, is lost, the line stretches
/// about its middle dot in two frames (the ends move ∓8 px a frame: mean translation 0, stretch
/// 168/160 then 176/168). Two blobs come up, one where dot 3 was (the translation's prediction)
/// and one at the twice-stretched place 20 px further (the affine fit's): it is re-acquired on the
/// first. (An absolute bound, det ≤ 1e-6, would accept the fit and take the second.)
#[test]
fn nearly_collinear_tracked_dots_predict_with_their_mean_translation() {
    assert_eq!(
        stretch_a_line((6, 7), 98),
        0,
        "the translation's prediction"
    );
}

/// As above with the end dot 1 px off the line (ε = 1: det S = 8533 > 2621 px⁴, then 9408 >
/// 3186): the sources are not collinear for the fit, whose prediction is exact for this stretch,
/// so dot 3 is re-acquired at the stretched place. (A bound of 1e-6 tr S + tr S ≈ 51200 px⁴
/// would reject the fit.)
#[test]
fn dots_one_pixel_off_a_line_predict_with_the_affine_fit() {
    assert_eq!(
        stretch_a_line((6, 6), 99),
        20,
        "the affine fit's prediction"
    );
}

/// The line of the two tests above: its end dot a `size` rectangle with top row `top`; returns
/// how far (px, along the line) from its last position dot 3 is re-acquired (0 or 20).
fn stretch_a_line(size: (usize, usize), top: usize) -> usize {
    let (w, h) = (440, 200);
    let line = |s: usize| {
        [
            (38 - s, 98, 6, 6),
            (198, 98, 6, 6),
            (358 + s, top, size.0, size.1),
        ]
    };
    let (was, stretched) = ((398, 98, 6, 6), (418, 98, 6, 6));
    let mut dots = line(0).to_vec();
    dots.push(was);
    let mut t = rect_tracker(w, h, &dots);
    let (f, vis) = frame(&mut t, &canvas(w, h, &dots), 1);
    assert_eq!(vis, [1.0; 4]);
    assert_rects(&f, w, h, &dots);
    let (_, vis) = frame(&mut t, &canvas(w, h, &line(0)), 2);
    assert_eq!(vis, [1.0, 1.0, 1.0, 0.0], "dot 3 gone");
    let (f, vis) = frame(&mut t, &canvas(w, h, &line(8)), 3);
    assert_eq!(vis, [1.0, 1.0, 1.0, 0.0], "dot 3 still gone");
    assert_rects(&f[..6], w, h, &line(8));
    let mut back = line(16).to_vec();
    back.extend([was, stretched]);
    let (f, vis) = frame(&mut t, &canvas(w, h, &back), 4);
    assert_eq!(vis, [1.0; 4], "dot 3 re-acquired");
    assert_rects(&f[..6], w, h, &line(16));
    let at = |r| {
        let c = rect_centre(w, h, r);
        (f[6] - c[0]).abs() < 1e-9 && (f[7] - c[1]).abs() < 1e-9
    };
    match (at(was), at(stretched)) {
        (true, false) => 0,
        (false, true) => 20,
        _ => panic!("dot 3 at {:?}", &f[6..]),
    }
}

/// With three or more tracked dots a lost dot's prediction moves by their least-squares affine
/// motion, which is exact when the motion is affine. The card moves by p' = c + A (p − c),
/// A = [[1.05, 0.1], [−0.05, 1.05]] about c = (100.5, 100.5) px: the tracked dots at offsets
/// (−60, −40), (60, −20), (−20, 40) move by (−7, 1), (1, −4), (3, 3) px (no term of the fit is
/// zero: the sources' Σ dx dy is 266.7 px²), and dot 3 (offset (40, 40)), lost the frame before,
/// comes back 6 px right of where it was, at A's image of it. With
/// `reacquire_px` = 1e-6 it is re-acquired only if its prediction is that point to 1e-6 px
/// (the fit's rounding is ~1e-12 px here).
#[test]
fn a_lost_dot_follows_the_affine_motion_of_three_tracked_dots_exactly() {
    let (w, h) = (200, 200);
    // Top-left pixels of 6 × 6 squares centred on c + offset (c = 100.5: top-left 98 + offset).
    let sq = |dx: i64, dy: i64| ((98 + dx) as usize, (98 + dy) as usize, 6, 6);
    let before = [sq(-60, -40), sq(60, -20), sq(-20, 40), sq(40, 40)];
    let after = [sq(-67, -39), sq(61, -24), sq(-17, 43), sq(46, 40)];
    let p = Params {
        width: w as u64,
        height: h as u64,
        dots: 4,
        initial: before
            .iter()
            .map(|&r| rect_centre(w, h, r).to_vec())
            .collect(),
        reacquire_px: 1e-6,
        ..Default::default()
    };
    let mut t = Harness::new(Box::new(DotTracker::new(p).expect("valid params")), 0.01, 1)
        .expect("allocates");
    let (f, vis) = frame(&mut t, &canvas(w, h, &before), 1);
    assert_eq!(vis, [1.0; 4]);
    assert_rects(&f, w, h, &before);
    let (_, vis) = frame(&mut t, &canvas(w, h, &before[..3]), 2);
    assert_eq!(vis, [1.0, 1.0, 1.0, 0.0], "dot 3 gone");
    let (f, vis) = frame(&mut t, &canvas(w, h, &after), 3);
    assert_eq!(vis, [1.0; 4], "dot 3 re-acquired at its affine prediction");
    assert_rects(&f, w, h, &after);
}
