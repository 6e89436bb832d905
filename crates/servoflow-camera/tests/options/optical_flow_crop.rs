//! `optical_flow`: where the tracks are computed and when there is no target (issue 17, the
//! survivors of cargo-mutants on `optical_flow.rs`). The crop of the module docs (half-size
//! `roi_half_px + win_px/2 + 2^max_level + 2` around the feature, in pixels a square of side
//! 2⌈half⌉ + 1 centred on the feature's rounded pixel, shifted to stay inside the image) is built
//! here with OpenCV's own calls, and LK from the block's previous points must land exactly where
//! the block puts them; a feature outside the image, a crop smaller than the LK window + 2 or
//! `visible = 0` must drop every track.

use opencv::core::{self, Mat, Point2f, Rect, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::video;
use servoflow_camera::optical_flow::{OpticalFlow, Params};
use servoflow_core::{Events, FlowSet, Inputs, Outputs, Tick};

use crate::common;
use crate::optical_flow::{blobs, field, params, H, W};

/// One frame: image, feature (centred px), the `visible` input.
type Frame = (Vec<u8>, [f64; 2], f64);

/// Runs the block over `frames` (frame numbers 1, 2, …) of a `w`-wide image; each flow output.
fn run(p: Params, frames: &[Frame]) -> Vec<FlowSet> {
    let mut h = common::harness(OpticalFlow::new(p).expect("valid params"));
    let mut out = Vec::new();
    for (k, (img, f, vis)) in frames.iter().enumerate() {
        common::set_image(&mut h, 0, img, k as u64 + 1);
        h.inputs[1].as_vector_mut().copy_from_slice(f);
        h.inputs[2].as_vector_mut()[0] = *vis;
        h.step();
        out.push(h.outputs[0].as_flow().expect("a flow").clone());
    }
    out
}

/// The crop `[x0, y0, side_x, side_y]` (image px) of feature `f` (centred px) under `p`.
fn crop(p: &Params, f: [f64; 2]) -> [i32; 4] {
    let (w, h) = (p.width as i32, p.height as i32);
    let half = p.roi_half_px + 0.5 * p.win_px as f64 + (1u32 << p.max_level) as f64 + 2.0;
    let side = 2 * half.ceil() as i32 + 1;
    let (sx, sy) = (side.min(w), side.min(h));
    let x = f[0] + 0.5 * w as f64;
    let y = f[1] + 0.5 * h as f64;
    let x0 = (x.round() as i32 - sx / 2).clamp(0, w - sx);
    let y0 = (y.round() as i32 - sy / 2).clamp(0, h - sy);
    [x0, y0, sx, sy]
}

/// The LK pyramid of crop `c` of `img` as the module docs build it.
fn pyramid(p: &Params, img: &[u8], c: [i32; 4]) -> Vector<Mat> {
    let full = Mat::new_rows_cols_with_data::<u8>(p.height as i32, p.width as i32, img).unwrap();
    let roi = full.roi(Rect::new(c[0], c[1], c[2], c[3])).unwrap();
    let mut pyr = Vector::new();
    let win = Size::new(p.win_px as i32, p.win_px as i32);
    video::build_optical_flow_pyramid(
        &roi,
        &mut pyr,
        win,
        p.max_level as i32,
        true,
        core::BORDER_REFLECT_101,
        core::BORDER_CONSTANT,
        false,
    )
    .unwrap();
    pyr
}

/// The current points (centred px) and LK status of the block's previous points `prev`
/// (centred px) from frame `a` (image, feature) to frame `b`, computed on the crops.
fn reference(p: &Params, prev: &[[f64; 2]], a: &Frame, b: &Frame) -> Vec<([f64; 2], u8)> {
    let (cx, cy) = (0.5 * p.width as f64, 0.5 * p.height as f64);
    let (ca, cb) = (crop(p, a.1), crop(p, b.1));
    let (pa, pb) = (pyramid(p, &a.0, ca), pyramid(p, &b.0, cb));
    let mut from = Vector::<Point2f>::new();
    let mut to = Vector::<Point2f>::new();
    for q in prev {
        let (x, y) = (q[0] + cx - ca[0] as f64, q[1] + cy - ca[1] as f64);
        from.push(Point2f::new(x as f32, y as f32));
        to.push(Point2f::new(
            (x + (ca[0] - cb[0]) as f64) as f32,
            (y + (ca[1] - cb[1]) as f64) as f32,
        ));
    }
    let (mut status, mut err) = (Vector::<u8>::new(), Vector::<f32>::new());
    let crit = TermCriteria::new(
        core::TermCriteria_COUNT + core::TermCriteria_EPS,
        p.max_iterations as i32,
        p.epsilon_px,
    )
    .unwrap();
    let win = Size::new(p.win_px as i32, p.win_px as i32);
    video::calc_optical_flow_pyr_lk(
        &pa,
        &pb,
        &from,
        &mut to,
        &mut status,
        &mut err,
        win,
        p.max_level as i32,
        crit,
        video::OPTFLOW_USE_INITIAL_FLOW,
        p.min_eig,
    )
    .unwrap();
    (0..prev.len())
        .map(|i| {
            let t = to.get(i).unwrap();
            let c = [
                t.x as f64 + cb[0] as f64 - cx,
                t.y as f64 + cb[1] as f64 - cy,
            ];
            (c, status.get(i).unwrap())
        })
        .collect()
}

/// The field moving by `step` px per frame and the feature at `f0 + k·fstep`, `n` frames.
fn frames(step: [f64; 2], f0: [f64; 2], fstep: [f64; 2], n: usize) -> Vec<Frame> {
    let b = blobs();
    (0..n)
        .map(|k| {
            let k = k as f64;
            let img = field(&b, W, H, [step[0] * k, step[1] * k]);
            (img, [f0[0] + fstep[0] * k, f0[1] + fstep[1] * k], 1.0)
        })
        .collect()
}

/// Checks every frame's flow against [`reference`] exactly; the number of valid tracks.
fn check_against_reference(p: &Params, fr: &[Frame], label: &str) -> usize {
    let out = run(p.clone(), fr);
    let mut valid = 0;
    for k in 1..fr.len() {
        let f = &out[k];
        assert!(f.len > 0, "{label}: frame {k} has no tracks");
        let want = reference(p, &f.prev[..f.len], &fr[k - 1], &fr[k]);
        let lim = 1.25 * p.roi_half_px;
        for (i, (c, st)) in want.iter().enumerate() {
            assert_eq!(f.cur[i], *c, "{label}: frame {k} track {i}");
            let near = (c[0] - fr[k].1[0]).abs() <= lim && (c[1] - fr[k].1[1]).abs() <= lim;
            assert_eq!(f.valid[i], *st == 1 && near, "{label}: frame {k} track {i}");
            valid += f.valid[i] as usize;
        }
    }
    valid
}

#[test]
fn the_tracks_are_computed_on_the_crop_around_the_feature() {
    // A fractional feature moving by (0.6, −0.4) px per frame over a field moving by (0.8, 0.5):
    // every crop has a new origin, and the tracks near the ROI's edge see the crop's border.
    let fr = frames([0.8, 0.5], [3.4, -2.6], [0.6, -0.4], 4);
    for p in [
        params(),
        Params {
            roi_half_px: 22.0,
            win_px: 9,
            max_level: 2,
            ..params()
        },
    ] {
        let n = check_against_reference(&p, &fr, "interior");
        assert!(n >= 3 * 24, "interior: {n} valid");
    }
}

#[test]
fn near_the_border_the_crop_is_shifted_inside_and_the_roi_is_clipped() {
    // The feature 4 px from the left and bottom edges, then 3 px from the right and top ones: the
    // crop is shifted into the image (its origin clamped), the ROI is cut by the border, and LK
    // still runs on that crop.
    for (f0, label) in [([-76.0, 56.0], "bottom left"), ([77.0, -57.0], "top right")] {
        let fr = frames([0.5, -0.3], f0, [0.0, 0.0], 3);
        let p = params();
        let n = check_against_reference(&p, &fr, label);
        assert!(n >= 2 * 8, "{label}: {n} valid");
        // Every seed is in the image and in the clipped ROI (pixel bounds rounded out by 1 px).
        let f = &run(p, &fr)[1];
        for i in 0..f.len {
            let q = [f.prev[i][0] + 80.0, f.prev[i][1] + 60.0];
            let fx = [f0[0] + 80.0, f0[1] + 60.0];
            assert!(q[0] >= 0.0 && q[0] <= W as f64 - 1.0, "{label}: seed {q:?}");
            assert!(q[1] >= 0.0 && q[1] <= H as f64 - 1.0, "{label}: seed {q:?}");
            assert!((q[0] - fx[0]).abs() <= 31.0 && (q[1] - fx[1]).abs() <= 31.0);
        }
    }
}

/// The flows of two frames of the still field with the feature at `f` (centred px).
fn two(p: Params, f: [f64; 2], vis: f64) -> Vec<FlowSet> {
    let fr = frames([0.0, 0.0], f, [0.0, 0.0], 2);
    let fr: Vec<Frame> = fr.into_iter().map(|(i, f, _)| (i, f, vis)).collect();
    run(p, &fr)
}

/// Whether the block tracks (frame 2 has valid pairs, `interval` = the period) or drops every
/// track (`len = 0`, `interval = 0` on both frames).
fn tracks(p: Params, f: [f64; 2]) -> bool {
    let out = two(p, f, 1.0);
    assert_eq!((out[0].len, out[0].interval), (0, 0.0), "{f:?}: frame 1");
    if out[1].len == 0 {
        assert_eq!(out[1].interval, 0.0, "{f:?}");
        false
    } else {
        assert!(out[1].valid_count() > 0, "{f:?}");
        assert!((out[1].interval - common::DT).abs() < 1e-12, "{f:?}");
        true
    }
}

#[test]
fn a_feature_on_the_image_edge_is_tracked_and_one_beyond_it_is_not() {
    // The feature's image position (x, y) = f + (W/2, H/2) may be anywhere in [0, W] × [0, H].
    let (cx, cy) = (0.5 * W as f64, 0.5 * H as f64);
    for (f, inside) in [
        ([-cx, 0.0], true),
        ([-cx - 0.01, 0.0], false),
        ([cx, 0.0], true),
        ([cx + 0.01, 0.0], false),
        ([0.0, -cy], true),
        ([0.0, -cy - 0.01], false),
        ([0.0, cy], true),
        ([0.0, cy + 0.01], false),
        ([-cx, cy], true),
    ] {
        assert_eq!(tracks(params(), f), inside, "feature {f:?}");
    }
}

#[test]
fn a_roi_clipped_to_eight_columns_is_seeded_and_one_of_seven_is_not() {
    // roi_half_px = 4 near the left edge: the crop starts at column 0 and the ROI spans columns
    // ⌊x − 4⌋ → 0 to ⌈x + 4⌉ + 1, 8 columns at x = 2.5 (seeded, tracked) and 7 at x = 1.5 (under
    // the 8-pixel minimum of module doc item 4: no seeds, no tracks).
    let p = || Params {
        roi_half_px: 4.0,
        ..params()
    };
    let (cx, cy) = (0.5 * W as f64, 0.5 * H as f64);
    assert!(tracks(p(), [2.5 - cx, 0.0]), "8 columns");
    assert!(!tracks(p(), [1.5 - cx, 0.0]), "7 columns");
    // The same for rows at the top edge (⌊y − 4⌋ → 0 to ⌈y + 4⌉ + 1), at image column 40 (the
    // field's centre column has no corner in its top rows).
    let u = 40.0 - cx;
    assert!(tracks(p(), [u, 2.5 - cy]), "8 rows");
    assert!(!tracks(p(), [u, 1.5 - cy]), "7 rows");
    // At the right and bottom edges the crop ends at the image and the ROI at the crop's side:
    // ⌊x − 4⌋ to W, 8 columns at x = W − 3.5 and 7 at x = W − 2.5 (the same for rows).
    assert!(tracks(p(), [cx - 3.5, 0.0]), "8 columns at the right edge");
    assert!(!tracks(p(), [cx - 2.5, 0.0]), "7 columns at the right edge");
    assert!(tracks(p(), [u, cy - 3.5]), "8 rows at the bottom edge");
    assert!(!tracks(p(), [u, cy - 2.5]), "7 rows at the bottom edge");
}

#[test]
fn a_crop_narrower_than_the_lk_window_plus_two_is_no_target() {
    // The crop's side is at most the image's; below win_px + 2 on either axis there is no target.
    let b = blobs();
    let at = |w: u64, h: u64, win: u64| {
        let p = Params {
            width: w,
            height: h,
            win_px: win,
            ..Default::default()
        };
        let img = field(&b, w as usize, h as usize, [0.0, 0.0]);
        let fr = vec![(img.clone(), [0.0, 0.0], 1.0), (img, [0.0, 0.0], 1.0)];
        let out = run(p, &fr);
        out[1].len > 0
    };
    assert!(at(17, 120, 15), "side 17 = win + 2");
    assert!(!at(16, 120, 15), "side 16 < win + 2");
    assert!(at(120, 17, 15), "side 17 = win + 2");
    assert!(!at(120, 16, 15), "side 16 < win + 2");
    assert!(at(16, 16, 13), "side 16 > win + 2");
}

#[test]
fn visible_zero_drops_every_track_and_the_next_seeds_have_new_ids() {
    // Frames 1–2 track 32 points (ids 0..32); frame 3 with visible = 0 outputs nothing; frame 4
    // (visible again) has no previous frame: nothing, and new seeds; frame 5 tracks them with
    // ids 32..64 and the interval of one frame.
    let mut fr = frames([0.3, 0.2], [0.0, 0.0], [0.0, 0.0], 5);
    fr[2].2 = 0.0;
    let out = run(params(), &fr);
    assert_eq!((out[1].len, out[1].valid_count()), (32, 32));
    assert_eq!(out[1].ids[..32], (0..32).collect::<Vec<u64>>()[..]);
    for k in [2, 3] {
        assert_eq!((out[k].len, out[k].interval), (0, 0.0), "frame {}", k + 1);
    }
    assert_eq!((out[4].len, out[4].valid_count()), (32, 32));
    assert_eq!(out[4].ids[..32], (32..64).collect::<Vec<u64>>()[..]);
    assert!((out[4].interval - common::DT).abs() < 1e-12);
    // A feature beyond the image does the same (frame 3 at x = −1).
    let mut fr2 = frames([0.3, 0.2], [0.0, 0.0], [0.0, 0.0], 5);
    fr2[2].1 = [-81.0, 0.0];
    let out2 = run(params(), &fr2);
    for k in [2, 3] {
        assert_eq!((out2[k].len, out2[k].interval), (0, 0.0), "frame {}", k + 1);
    }
    assert_eq!(out2[4].ids[..32], out[4].ids[..32]);
    assert_eq!(out2[4].cur[..32], out[4].cur[..32]);
}

#[test]
fn without_seeds_there_is_no_flow_no_interval_and_no_opencv_error() {
    // A flat image has no corner: the previous frame exists but has no points, so there is
    // nothing to track (the output stays empty with interval 0) and LK is not asked to (no
    // `lk_opencv_error`). The block is driven by hand here to read its events.
    let mut h = common::harness(OpticalFlow::new(params()).expect("valid params"));
    let names = h.block.events().to_vec();
    let err = names.iter().position(|&e| e == "lk_opencv_error").unwrap();
    let img = vec![128u8; W * H];
    for k in 0..3u64 {
        common::set_image(&mut h, 0, &img, k + 1);
        h.inputs[2].as_vector_mut()[0] = 1.0;
        let mut flags = vec![false; names.len()];
        let tick = Tick {
            k,
            t: k as f64 * common::DT,
            dt: common::DT,
        };
        h.block.output(
            &tick,
            &Inputs::new(&h.inputs, &h.connected),
            &mut Outputs::new(&mut h.outputs),
            &mut Events::new(&mut flags),
        );
        let f = h.outputs[0].as_flow().expect("a flow");
        assert_eq!((f.len, f.interval), (0, 0.0), "frame {}", k + 1);
        assert!(!flags[err], "frame {}: an OpenCV error", k + 1);
    }
}

/// A frame number seen before is no new frame: a held frame (the camera's `drop_frames` or a
/// slower camera) gives an empty flow, and the next new frame is tracked from the last new one.
#[test]
fn a_repeated_frame_number_gives_no_flow() {
    let fr = frames([0.3, 0.2], [0.0, 0.0], [0.0, 0.0], 3);
    let mut h = common::harness(OpticalFlow::new(params()).expect("valid params"));
    let mut out = Vec::new();
    for (img, number) in [(&fr[0], 1), (&fr[1], 2), (&fr[1], 2), (&fr[2], 3)] {
        common::set_image(&mut h, 0, &img.0, number);
        h.inputs[1].as_vector_mut().copy_from_slice(&img.1);
        h.inputs[2].as_vector_mut()[0] = 1.0;
        h.step();
        out.push(h.outputs[0].as_flow().expect("a flow").clone());
    }
    assert!(out[1].len > 0);
    assert_eq!((out[2].len, out[2].interval), (0, 0.0));
    assert!(out[3].len > 0 && out[3].valid_count() > 0);
}

#[test]
fn a_feature_with_one_non_finite_coordinate_is_no_target() {
    // A tracked frame, then the feature with x or y not finite: no tracks and `lk_no_target` (as
    // for a feature outside the image), no reseeding there; both finite again: tracking resumes.
    let b = blobs();
    for bad in [
        [f64::NAN, 0.0],
        [0.0, f64::NAN],
        [f64::INFINITY, 0.0],
        [0.0, -f64::INFINITY],
    ] {
        let img = field(&b, W, H, [0.0, 0.0]);
        let mut h = common::harness(OpticalFlow::new(params()).expect("valid params"));
        let mut step = |k: u64, f: [f64; 2]| {
            common::set_image(&mut h, 0, &img, k);
            h.inputs[1].as_vector_mut().copy_from_slice(&f);
            h.inputs[2].as_vector_mut()[0] = 1.0;
            h.step();
            let n = h.outputs[0].as_flow().expect("a flow").len;
            let ev = |e: &str| h.event_count(e).unwrap();
            (n, ev("lk_no_target"), ev("lk_reseeded"))
        };
        assert_eq!(step(1, [0.0, 0.0]), (0, 0, 1), "{bad:?}: seeded");
        assert!(step(2, [0.0, 0.0]).0 > 0, "{bad:?}: tracked");
        assert_eq!(step(3, bad), (0, 1, 1), "{bad:?}: no target, not reseeded");
    }
}
