//! The detector on hand-drawn images whose centroids, areas and outcomes are computed here
//! (weighted means of a few grey pixels), exact up to rounding.

use super::*;

const W: usize = 48;
const H: usize = 40;

fn img(white: u8, px: &[(usize, usize, u8)]) -> Image {
    let mut im = Image::new(W, H);
    im.data.iter_mut().for_each(|v| *v = white);
    for &(x, y, v) in px {
        im.data[y * W + x] = v;
    }
    im
}

fn det() -> Detector {
    Detector {
        w: W,
        h: H,
        threshold: 50.0,
        min_area_px: 1.0,
        window_factor: 2.0,
        max_radius_px: 10.0,
    }
}

/// A 2 × 2 black square at (20..22, 20..22) and one grey pixel (100) at (25, 20) on white 200:
/// weights 200 − I, so x̄ = (200·82 + 100·25)/900 = 21, ȳ = (200·82 + 100·20)/900 = 20.444…;
/// area = Σw / contrast = 900/200 = 4.5.
fn square() -> Image {
    img(
        200,
        &[
            (20, 20, 0),
            (21, 20, 0),
            (20, 21, 0),
            (21, 21, 0),
            (25, 20, 100),
        ],
    )
}

fn ok(m: Measure) -> (f64, f64, f64) {
    match m {
        Measure::Ok { x, y, radius } => (x, y, radius),
        other => panic!("{other:?}"),
    }
}

/// A dark pixel inside a window whose other interior pixel is brighter than the rim's white:
/// Σ (W − I) = (100 − 0) + (100 − 255) = −55 ≤ 0 although the contrast W − min I = 100 is
/// positive: no dot (not a dot too small).
#[test]
fn a_window_whose_weights_sum_to_at_most_zero_finds_no_dot() {
    let im = img(100, &[(20, 20, 0), (21, 20, 255)]);
    let (m, grow) = det().measure(&im, 20.0, 20.0, 5.0);
    assert!(matches!(m, Measure::NotFound), "{m:?}");
    assert!(!grow);
}

/// The window runs over the columns ⌊c_x − ρ⌋ to ⌈c_x + ρ⌉ and the rows ⌊c_y − ρ⌋ to
/// ⌈c_y + ρ⌉: a disc that just reaches a row or column (one pixel at distance ρ exactly) reads
/// it. The image's only dark pixel is that one, on the rim: on row or column 0 (the image's
/// edge) a border dot; on row or column 6 (inside) a dot reaching the rim, to be re-measured in
/// a doubled window. A window of one column or row (centred ρ outside the image) is measured
/// too.
#[test]
fn the_window_reads_the_rows_and_columns_its_disc_just_reaches() {
    let cases = [
        ("top row", (20, 0), (20.0, 5.0), false),
        ("bottom row", (20, 6), (20.0, 1.0), true),
        ("left column", (0, 20), (5.0, 20.0), false),
        ("right column", (6, 20), (1.0, 20.0), true),
        // A window centred ρ beyond the image's edge is one column (row) wide.
        ("left column from outside", (0, 20), (-5.0, 20.0), false),
        ("top row from outside", (20, 0), (20.0, -5.0), false),
    ];
    for (what, (x, y), (cx, cy), doubled) in cases {
        let (m, grow) = det().measure(&img(200, &[(x, y, 0)]), cx, cy, 5.0);
        assert!(
            matches!(m, Measure::Border) && grow == doubled,
            "{what}: {m:?} {grow}"
        );
    }
}

#[test]
fn weighted_centroid_area_and_radius() {
    let (m, grow) = det().measure(&square(), 20.3, 20.6, 8.0);
    assert!(!grow);
    let (x, y, r) = ok(m);
    assert!((x - 21.0).abs() < 1e-12, "{x}");
    assert!((y - 18400.0 / 900.0).abs() < 1e-12, "{y}");
    assert!(
        (r - (4.5 / std::f64::consts::PI).sqrt()).abs() < 1e-12,
        "{r}"
    );
    // The same from another window centre (the centroid does not depend on it).
    let (x2, y2, _) = ok(det().measure(&square(), 22.0, 19.0, 8.5).0);
    assert!((x2 - 21.0).abs() < 1e-12 && (y2 - y).abs() < 1e-12);
    // Pixels outside the disc do not count: a grey pixel at distance > ρ changes nothing.
    let mut im = square();
    im.data[20 * W + 30] = 120; // (30, 20): 9.7 px from (20.3, 20.6)
    let (x3, y3, _) = ok(det().measure(&im, 20.3, 20.6, 8.0).0);
    assert!((x3 - 21.0).abs() < 1e-12 && (y3 - y).abs() < 1e-12);
}

/// The weighted centroid written out from its definition: W = the mean of the non-dark pixels with
/// (ρ − 1.5)² ≤ r² ≤ ρ², weights W − I over the disc r² ≤ ρ² (pixel centres, r from (c_x, c_y)).
fn centroid_by_definition(im: &Image, cx: f64, cy: f64, rho: f64) -> (f64, f64) {
    let in_disc = |x: usize, y: usize| {
        let r2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
        (r2 <= rho * rho).then_some(r2)
    };
    let grey = |x: usize, y: usize| im.data[y * W + x] as f64;
    let (mut rim, mut n) = (0.0, 0.0);
    for (x, y) in (0..H).flat_map(|y| (0..W).map(move |x| (x, y))) {
        if let Some(r2) = in_disc(x, y) {
            if r2 >= (rho - 1.5).powi(2) && grey(x, y) >= 50.0 {
                rim += grey(x, y);
                n += 1.0;
            }
        }
    }
    let white = rim / n;
    let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (x, y) in (0..H).flat_map(|y| (0..W).map(move |x| (x, y))) {
        if in_disc(x, y).is_some() {
            let w = white - grey(x, y);
            s += w;
            sx += w * x as f64;
            sy += w * y as f64;
        }
    }
    (sx / s, sy / s)
}

/// A pixel exactly ρ from the window's centre is in the disc for the weights too: a grey rim
/// pixel there (120 on white 200, 5 px right of the centre) moves the centroid.
#[test]
fn the_disc_of_the_weights_includes_its_edge() {
    let mut im = square();
    im.data[20 * W + 25] = 200; // the square's own grey pixel off
    im.data[20 * W + 26] = 120; // (26, 20): 5 px from (21, 20)
    let (x, y, _) = ok(det().measure(&im, 21.0, 20.0, 5.0).0);
    let (xr, yr) = centroid_by_definition(&im, 21.0, 20.0, 5.0);
    assert!(
        (x - xr).abs() < 1e-9 && (y - yr).abs() < 1e-9,
        "({x}, {y}) vs ({xr}, {yr})"
    );
    // The edge pixel matters: without it the centroid is elsewhere.
    im.data[20 * W + 26] = 200;
    let (x0, _, _) = ok(det().measure(&im, 21.0, 20.0, 5.0).0);
    assert!((x - x0).abs() > 0.01, "{x} vs {x0}");
}

/// A window far from the dot re-centres on it: the first window (10 px, centred 5 px left of a
/// 6 × 6 px dot) also weighs a grey pixel 12.5 px left of the dot, which pulls its centroid left;
/// the re-centred window (ρ = window_factor·R̂ + 2 = 8.8 px around the first centroid) holds the dot
/// and white only, so the result is the dot's own centroid (22.5, 22.5), exactly.
#[test]
fn tracking_re_centres_a_far_window_on_the_dot() {
    let mut px: Vec<(usize, usize, u8)> = (20..26)
        .flat_map(|y| (20..26).map(move |x| (x, y, 0)))
        .collect();
    px.push((10, 22, 100));
    let im = img(200, &px);
    let (first, _) = det().measure(&im, 17.5, 22.5, 10.0);
    let (x1, _, _) = ok(first);
    assert!(
        (x1 - (7200.0 * 22.5 + 1000.0) / 7300.0).abs() < 1e-9,
        "{x1}"
    );
    let (x, y, _) = ok(det().track(&im, 17.5, 22.5, 10.0));
    assert!(
        (x - 22.5).abs() < 1e-9 && (y - 22.5).abs() < 1e-9,
        "({x}, {y})"
    );
}

/// `white` is the mean of the rim's non-dark pixels: a darker rim lowers every weight.
#[test]
fn the_rim_sets_the_white_level() {
    // All pixels 200 except the square (0) and a rim pixel at (20, 28) (r = 7.4, rim ≥ 6.5) of
    // 150: white = mean over the rim's pixels; computed here by enumerating the rim.
    let mut im = img(200, &[(20, 20, 0), (21, 20, 0), (20, 21, 0), (21, 21, 0)]);
    im.data[28 * W + 20] = 150;
    let (cx, cy, rho) = (20.5, 20.5, 8.0);
    let (mut s, mut n) = (0.0, 0.0);
    for y in 0..H {
        for x in 0..W {
            let r2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
            if r2 <= rho * rho && r2 >= (rho - 1.5f64).powi(2) {
                s += im.data[y * W + x] as f64;
                n += 1.0;
            }
        }
    }
    let white = s / n;
    assert!(white < 200.0);
    // Weights: white − I over the disc; the square's centre is (20.5, 20.5), the pixel at
    // (20, 28) has weight white − 150, every other one white − 200 (negative).
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in 0..H {
        for x in 0..W {
            let (dx, dy) = (x as f64 - cx, y as f64 - cy);
            if dx * dx + dy * dy <= rho * rho {
                let wgt = white - im.data[y * W + x] as f64;
                sw += wgt;
                sx += wgt * dx;
                sy += wgt * dy;
            }
        }
    }
    let (x, y, r) = ok(det().measure(&im, cx, cy, rho).0);
    assert!(
        (x - (cx + sx / sw)).abs() < 1e-9 && (y - (cy + sy / sw)).abs() < 1e-9,
        "{x} {y}"
    );
    let area = sw / white; // contrast = white − 0
    assert!(
        (r - (area / std::f64::consts::PI).sqrt()).abs() < 1e-9,
        "{r}"
    );
}

#[test]
fn outcomes_other_than_found() {
    let d = det();
    // Nothing darker than the threshold.
    assert!(matches!(
        d.measure(&img(200, &[]), 20.0, 20.0, 6.0),
        (Measure::NotFound, false)
    ));
    // A window entirely outside the image.
    assert!(matches!(
        d.measure(&square(), -30.0, 20.0, 6.0),
        (Measure::NotFound, false)
    ));
    assert!(matches!(
        d.measure(&square(), 20.0, 90.0, 6.0),
        (Measure::NotFound, false)
    ));
    // Too small: area 4.5 < 5.
    let small = Detector {
        min_area_px: 5.0,
        ..det()
    };
    assert!(matches!(
        small.measure(&square(), 20.3, 20.6, 8.0),
        (Measure::TooSmall, false)
    ));
    let just = Detector {
        min_area_px: 4.5,
        ..det()
    };
    assert!(matches!(
        just.measure(&square(), 20.3, 20.6, 8.0).0,
        Measure::Ok { .. }
    ));
    // Too large for a dot: radius 1.197 > 1.
    let big = Detector {
        max_radius_px: 1.0,
        ..det()
    };
    assert!(matches!(
        big.measure(&square(), 20.3, 20.6, 8.0),
        (Measure::NotFound, false)
    ));
    // A dark pixel on the image border: Border, no growth.
    for (x, y) in [(0, 10), (10, 0), (W - 1, 10), (10, H - 1)] {
        let im = img(200, &[(x, y, 0)]);
        assert!(
            matches!(
                d.measure(&im, x as f64, y as f64, 4.0),
                (Measure::Border, false)
            ),
            "({x}, {y})"
        );
    }
    // A dark pixel on the window's rim (r = 5 ≥ ρ − 1.5 = 4.5): Border, grow the window.
    let im = img(200, &[(25, 20, 0)]);
    assert!(matches!(
        d.measure(&im, 20.0, 20.0, 6.0),
        (Measure::Border, true)
    ));
    // Just inside the rim (r = 4 < 4.5): found.
    let im = img(200, &[(24, 20, 0)]);
    assert!(matches!(
        d.measure(&im, 20.0, 20.0, 6.0).0,
        Measure::Ok { .. }
    ));
    // Every pixel of the disc dark: no rim to set the white level.
    let all = img(0, &[]);
    assert!(matches!(
        d.measure(&all, 20.0, 20.0, 3.0),
        (Measure::Border, _)
    ));
}

/// track: a dot on the first window's rim is measured with the doubled window, then the window
/// is re-centred on it; a dot still on the doubled window's rim is a Border.
#[test]
fn track_grows_then_recentres() {
    let d = det();
    // Dot at (25.5, 20.5) (2 × 2): from (20, 20) with ρ = 6 it is on the rim.
    let im = img(200, &[(25, 20, 0), (26, 20, 0), (25, 21, 0), (26, 21, 0)]);
    assert!(d.measure(&im, 20.0, 20.0, 6.0).1);
    let (x, y, r) = ok(d.track(&im, 20.0, 20.0, 6.0));
    assert!(
        (x - 25.5).abs() < 1e-12 && (y - 20.5).abs() < 1e-12,
        "{x} {y}"
    );
    assert!((r - (4.0 / std::f64::consts::PI).sqrt()).abs() < 1e-12);
    // Dots at 5 px (on the rim of ρ = 6) and 11 px (on the rim of ρ = 12, r ≥ 10.5): Border.
    let im = img(200, &[(25, 20, 0), (31, 20, 0)]);
    assert!(matches!(d.track(&im, 20.0, 20.0, 6.0), Measure::Border));
    // A centred dot: no re-centring needed, the first measurement stands.
    let (x, y, _) = ok(d.track(&square(), 21.0, 18400.0 / 900.0, 8.0));
    assert!((x - 21.0).abs() < 1e-12 && (y - 18400.0 / 900.0).abs() < 1e-12);
}

/// The re-centred window (ρ₂ = window_factor·radius + 2) leaves out texture that the first
/// window caught: with a grey pixel 5 px beyond the dot, the first window's centroid is pulled
/// towards it, the re-centred one (ρ₂ = 2·√(4.25/π) + 2 = 4.33, area 850/200) is the dot's.
#[test]
fn recentring_drops_far_texture() {
    let d = det();
    let mut px = vec![(20, 20, 0), (21, 20, 0), (20, 21, 0), (21, 21, 0)];
    px.push((26, 20, 150));
    let im = img(200, &px);
    let first = ok(d.measure(&im, 21.0, 20.5, 8.0).0);
    assert!(first.0 > 20.6, "pulled: {first:?}");
    let (x, y, _) = ok(d.track(&im, 21.0, 20.5, 8.0));
    assert!(
        (x - 20.5).abs() < 1e-12 && (y - 20.5).abs() < 1e-12,
        "{x} {y}"
    );
}

#[test]
fn dark_centroid_of_a_square() {
    let d = det();
    let im = img(
        200,
        &[(10, 10, 0), (11, 10, 49), (10, 11, 50), (13, 14, 10)],
    );
    // Threshold 50: (10, 10), (11, 10), (13, 14) are dark; (10, 11) = 50 is not.
    let c = d.dark_centroid(&im, 11.0, 12.0, 3.0).unwrap();
    assert!(
        (c[0] - 34.0 / 3.0).abs() < 1e-12 && (c[1] - 34.0 / 3.0).abs() < 1e-12,
        "{c:?}"
    );
    // A square of half-size 1 around (10, 10) holds only the first two.
    let c = d.dark_centroid(&im, 10.0, 10.0, 1.0).unwrap();
    assert_eq!(c, [10.5, 10.0]);
    // A fractional threshold: v < 49.5 ⇔ v ≤ 49.
    let d2 = Detector {
        threshold: 49.5,
        ..det()
    };
    let c = d2.dark_centroid(&im, 10.0, 10.0, 1.0).unwrap();
    assert_eq!(c, [10.5, 10.0]);
    let d3 = Detector {
        threshold: 49.0,
        ..det()
    };
    assert_eq!(
        d3.dark_centroid(&im, 10.0, 10.0, 1.0).unwrap(),
        [10.0, 10.0]
    );
    assert!(d.dark_centroid(&img(200, &[]), 10.0, 10.0, 3.0).is_none());
    assert!(d.dark_centroid(&im, -20.0, 10.0, 3.0).is_none());
    // Clipped at the image's right and bottom edges.
    let im = img(200, &[(W - 1, H - 1, 0), (W - 2, H - 1, 0)]);
    assert_eq!(
        d.dark_centroid(&im, W as f64, H as f64, 3.0).unwrap(),
        [W as f64 - 1.5, H as f64 - 1.0]
    );
    // A square centred r beyond the left edge is one column wide: column 0 is searched.
    let im = img(200, &[(0, 10, 0)]);
    assert_eq!(d.dark_centroid(&im, -3.0, 10.0, 3.0).unwrap(), [0.0, 10.0]);
}

/// Dark means below the threshold (50): a window whose darkest pixel is 50 finds no dot; one of
/// 49 does (weight 151 over contrast 151: a dot of 1 px² at that pixel).
#[test]
fn the_window_counts_pixels_below_the_threshold_as_dark() {
    let (m, _) = det().measure(&img(200, &[(20, 20, 50)]), 20.0, 20.0, 5.0);
    assert!(matches!(m, Measure::NotFound), "{m:?}");
    let (m, _) = det().measure(&img(200, &[(20, 20, 49)]), 20.0, 20.0, 5.0);
    let (x, y, _) = ok(m);
    assert_eq!((x, y), (20.0, 20.0));
}

/// A grey dot: the contrast is the rim's white minus the darkest pixel, not its sum. A 2 × 2
/// square of 40 on white 200: weights 160, Σ = 640, contrast 160, area 4 px², R̂ = √(4/π).
#[test]
fn a_grey_dots_area_is_its_weight_over_its_contrast() {
    let im = img(
        200,
        &[(20, 20, 40), (21, 20, 40), (20, 21, 40), (21, 21, 40)],
    );
    let (x, y, r) = ok(det().measure(&im, 20.5, 20.5, 6.0).0);
    assert_eq!((x, y), (20.5, 20.5));
    assert!(
        (r - (4.0 / std::f64::consts::PI).sqrt()).abs() < 1e-12,
        "{r}"
    );
}

#[test]
fn coarse_search_samples_even_pixels() {
    let d = det();
    // Even-even pixels count, odd ones are skipped.
    let im = img(
        200,
        &[
            (10, 10, 0),
            (12, 10, 0),
            (11, 10, 0),
            (10, 13, 0),
            (30, 20, 0),
        ],
    );
    let (c, area) = d.search(&im).unwrap();
    assert_eq!(c, [52.0 / 3.0, 40.0 / 3.0]);
    assert_eq!(area, 12.0);
    assert!(d.search(&img(200, &[(11, 11, 0)])).is_none());
    // Dark means below the threshold (50): a pixel of 50 is not, one of 49 is.
    assert!(d.search(&img(200, &[(10, 10, 50)])).is_none());
    assert_eq!(
        d.search(&img(200, &[(10, 10, 49)])).unwrap().0,
        [10.0, 10.0]
    );
}

#[test]
fn blob_search_groups_8_connected_samples() {
    let mut b = BlobSearch::new(W, H);
    // Blob A: samples (10, 10), (12, 12) (diagonal neighbours on the 2-px grid) and (14, 12);
    // blob B: (30, 30) alone; (31, 31) is off the grid.
    let im = img(
        200,
        &[
            (10, 10, 0),
            (12, 12, 0),
            (14, 12, 0),
            (30, 30, 0),
            (31, 31, 0),
        ],
    );
    b.run(&im, W, 50.0);
    assert_eq!(b.blobs.len(), 2);
    assert_eq!(b.blobs[0].c, [12.0, 34.0 / 3.0]);
    assert_eq!(b.blobs[0].area, 12.0);
    assert_eq!(b.blobs[1].c, [30.0, 30.0]);
    assert_eq!(b.blobs[1].area, 4.0);
    // Two samples 4 px apart (a grid gap) are two blobs; a second run starts afresh.
    let im = img(200, &[(10, 10, 0), (14, 10, 0)]);
    b.run(&im, W, 50.0);
    assert_eq!(b.blobs.len(), 2);
    // Dark means below the threshold: a sample of 50 is no blob at 50, one of 49 is; at a
    // threshold of 49.5, 49 is dark and 50 is not.
    for (grey, threshold, blobs) in [(50, 50.0, 0), (49, 50.0, 1), (49, 49.5, 1), (50, 49.5, 0)] {
        b.run(&img(200, &[(10, 10, grey)]), W, threshold);
        assert_eq!(b.blobs.len(), blobs, "grey {grey}, threshold {threshold}");
    }
    // At most MAX_BLOBS are kept.
    let mut big = BlobSearch::new(200, 200);
    let mut im = Image::new(200, 200);
    im.data.iter_mut().for_each(|v| *v = 200);
    for k in 0..300 {
        let (x, y) = (4 * (k % 50), 4 * (k / 50));
        im.data[y * 200 + x] = 0;
    }
    big.run(&im, 200, 50.0);
    assert_eq!(big.blobs.len(), MAX_BLOBS);
    assert_eq!(big.blobs[0].c, [0.0, 0.0]);
}
