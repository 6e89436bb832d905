//! Unit tests of the N-dot image chain: the camera and the tracker driven by hand, frame by frame.

use nalgebra::{UnitQuaternion, Vector3};
use servoflow_core::{Block, Events, Inputs, Outputs, Setup, Signal, Tick};

use crate::dot_tracker::{self, DotTracker};
use crate::software_camera::{self, SoftwareCamera};

/// A block with its signals and per-event tick counts.
struct Rig<B: Block> {
    block: B,
    inputs: Vec<Signal>,
    outputs: Vec<Signal>,
    connected: Vec<bool>,
    counts: Vec<u64>,
    k: u64,
}

impl<B: Block> Rig<B> {
    fn new(mut block: B, connected: Vec<bool>) -> Result<Self, String> {
        let ins: Vec<_> = block.ports().inputs().iter().map(|p| p.shape).collect();
        let outs: Vec<_> = block.ports().outputs().iter().map(|p| p.shape).collect();
        block.allocate(&Setup {
            dt: 0.01,
            seed: 1,
            input_shapes: ins.clone(),
            output_shapes: outs.clone(),
            connected: connected.clone(),
            name: "under_test".into(),
        })?;
        let counts = vec![0; block.ports().events().len()];
        Ok(Rig {
            block,
            inputs: ins.iter().map(|s| s.allocate()).collect(),
            outputs: outs.iter().map(|s| s.allocate()).collect(),
            connected,
            counts,
            k: 0,
        })
    }
    fn step(&mut self) {
        let t = Tick {
            k: self.k,
            t: self.k as f64 * 0.01,
            dt: 0.01,
        };
        let mut flags = vec![false; self.counts.len()];
        let view = Inputs::new(&self.inputs, &self.connected);
        self.block.output(
            &t,
            &view,
            &mut Outputs::new(&mut self.outputs),
            &mut Events::new(&mut flags),
        );
        self.block.update(&t, &view, &mut Events::new(&mut flags));
        for (c, f) in self.counts.iter_mut().zip(flags) {
            *c += f as u64;
        }
        self.k += 1;
    }
    fn count(&self, name: &str) -> u64 {
        let i = self.block.ports().events().iter().position(|e| *e == name);
        self.counts[i.unwrap_or_else(|| panic!("no event {name}"))]
    }
}

/// ViSP's tutorial square (±0.1 m), on a 0.3 m card.
fn square() -> Vec<Vec<f64>> {
    [[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]]
        .iter()
        .map(|p| vec![p[0], p[1], 0.0])
        .collect()
}

fn four_dot_camera(textured: bool, occlusion: Vec<f64>, occluded: Vec<f64>) -> Rig<SoftwareCamera> {
    let p = software_camera::Params {
        points: square(),
        card_size: 0.3,
        dot_radius: 0.004,
        ring_radius: 0.012,
        texture_cells: if textured { 12 } else { 0 },
        occlusion,
        occluded_points: occluded,
        ..Default::default()
    };
    Rig::new(SoftwareCamera::new(p).unwrap(), vec![true; 2]).unwrap()
}

/// World pose `[x, y, z, qw, qx, qy, qz]` of translation `t` and rotation vector `r` (rad).
fn pose(t: [f64; 3], r: [f64; 3]) -> Vec<f64> {
    let q = UnitQuaternion::from_scaled_axis(Vector3::new(r[0], r[1], r[2]));
    vec![t[0], t[1], t[2], q.w, q.i, q.j, q.k]
}

/// The target at frame `k`: drifting, tilting and turning 130° about the optical axis in 80 frames.
fn target_at(k: usize) -> Vec<f64> {
    let s = k as f64;
    pose(
        [0.03 - 0.001 * s, -0.02 + 0.0007 * s, 0.9 + 0.002 * s],
        [0.15 + 0.002 * s, -0.1, 0.2 + 130f64.to_radians() * s / 80.0],
    )
}

fn render(cam: &mut Rig<SoftwareCamera>, target: &[f64]) {
    cam.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&pose([0.0; 3], [0.0; 3]));
    cam.inputs[1].as_vector_mut().copy_from_slice(target);
    cam.step();
}

fn tracker(n: usize, initial: Vec<Vec<f64>>, guess_wired: bool) -> Result<Rig<DotTracker>, String> {
    let p = dot_tracker::Params {
        dots: n as u64,
        initial,
        ..Default::default()
    };
    let t = DotTracker::new(p).map_err(|e| e.to_string())?;
    Rig::new(t, vec![true, guess_wired])
}

/// Runs camera and tracker over `frames` frames (the guess input wired to the camera's truth);
/// returns per frame the squared centroid errors of each tracked dot (NaN while not tracked).
fn run(cam: &mut Rig<SoftwareCamera>, trk: &mut Rig<DotTracker>, frames: usize) -> Vec<Vec<f64>> {
    let mut errs = Vec::new();
    for k in 0..frames {
        render(cam, &target_at(k));
        trk.inputs[0].copy_from(&cam.outputs[0]);
        trk.inputs[1].copy_from(&cam.outputs[1]);
        trk.step();
        let (f, vis) = (trk.outputs[0].as_vector(), trk.outputs[1].as_vector());
        let truth = cam.outputs[1].as_vector();
        errs.push(
            (0..vis.len())
                .map(|i| {
                    if vis[i] > 0.5 {
                        (f[2 * i] - truth[2 * i]).powi(2)
                            + (f[2 * i + 1] - truth[2 * i + 1]).powi(2)
                    } else {
                        f64::NAN
                    }
                })
                .collect(),
        );
    }
    errs
}

fn rms(e: impl Iterator<Item = f64>) -> (f64, usize) {
    let (s, n) = e.fold((0.0, 0), |(s, n), x| (s + x, n + 1));
    ((s / n.max(1) as f64).sqrt(), n)
}

#[test]
fn four_dots_are_tracked_at_their_true_projections() {
    for textured in [false, true] {
        let mut cam = four_dot_camera(textured, vec![], vec![]);
        let mut trk = tracker(4, vec![], true).unwrap();
        let errs = run(&mut cam, &mut trk, 80);
        let (r, n) = rms(errs.iter().flatten().copied());
        eprintln!("textured {textured}: 4-dot centroid RMS {r:.4} px over {n} dot-frames");
        assert_eq!(n, 320, "every dot tracked in every frame");
        assert!(r <= 0.1, "centroid RMS {r} px");
        assert_eq!(trk.count("dot_lost"), 0);
        assert_eq!(cam.count("target_not_visible"), 0);
    }
}

#[test]
fn plain_card_span_fill_matches_the_per_pixel_renderer() {
    // The textured row loop with a uniformly white texture shades every pixel exactly; the plain
    // card's span fill must give the same image (up to one grey level from the inverse mapping's
    // rounding, on the card's anti-aliased edge).
    let mut plain = four_dot_camera(false, vec![], vec![]);
    let mut white = four_dot_camera(true, vec![], vec![]);
    white.block.whiten_texture();
    for k in [0, 40, 79] {
        same_image(&mut plain, &mut white, &target_at(k), &format!("frame {k}"));
    }
}

/// Renders the target pose with the plain card's span fill and with the per-pixel renderer
/// (a white texture) and checks the two images agree up to one grey level from the inverse
/// mapping's rounding, on fewer than 50 pixels of the card's anti-aliased edge; returns the
/// plain image.
fn same_image<'a>(
    plain: &'a mut Rig<SoftwareCamera>,
    white: &mut Rig<SoftwareCamera>,
    target: &[f64],
    what: &str,
) -> &'a [u8] {
    render(plain, target);
    render(white, target);
    let (a, b) = (
        &plain.outputs[0].as_image().unwrap().data,
        &white.outputs[0].as_image().unwrap().data,
    );
    let worst = a.iter().zip(b).map(|(x, y)| x.abs_diff(*y)).max().unwrap();
    let differ = a.iter().zip(b).filter(|(x, y)| x != y).count();
    assert!(
        worst <= 1 && differ < 50,
        "{what}: {differ} px differ, worst {worst}"
    );
    a
}

#[test]
fn the_texture_is_smoothed_along_both_axes() {
    // 12 × 12 cells of albedo in [0.40, 0.90] on 128 texels, then two passes of a 5-texel box
    // along each axis: a step between cells (at most 0.5) becomes a ramp whose slope is at most a
    // fifth of it, so no two neighbouring texels differ by more than 0.1, along rows or columns.
    // Unsmoothed cell edges (steps up to 0.5) must be gone along both axes.
    let cam = four_dot_camera(true, vec![], vec![]);
    let (t, n) = cam.block.texture();
    assert_eq!(t.len(), n * n);
    let (mut along_rows, mut along_columns) = (0.0f32, 0.0f32);
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            along_rows = along_rows.max((t[j * n + i + 1] - t[j * n + i]).abs());
            along_columns = along_columns.max((t[(j + 1) * n + i] - t[j * n + i]).abs());
        }
    }
    for (axis, step) in [("rows", along_rows), ("columns", along_columns)] {
        assert!(step <= 0.1 + 1e-6, "largest step along {axis}: {step}");
        // The cells differ (the texture is not flat): some ramp is steeper than a tenth of that.
        assert!(step > 0.01, "no ramp along {axis}: {step}");
    }
    assert!(t.iter().all(|&x| (0.40..=0.90).contains(&x)));
}

#[test]
fn latency_zero_renders_into_the_output_without_a_frame_ring() {
    // A frame shown `latency` frames late needs latency + 1 slots; no latency needs none (the
    // image is rendered straight into the output, which the model counts as a signal).
    for (latency, slots) in [(0, 0), (1, 2), (3, 4)] {
        let p = software_camera::Params {
            points: square(),
            card_size: 0.3,
            latency,
            ..Default::default()
        };
        let cam = Rig::new(SoftwareCamera::new(p).unwrap(), vec![true; 2]).unwrap();
        assert_eq!(cam.block.ring_slots(), slots, "latency {latency}");
    }
}

#[test]
fn plain_card_span_fill_matches_the_per_pixel_renderer_under_strong_perspective() {
    // A wide card turned 70° about its vertical axis: one dot is much nearer the camera than the
    // card's centre P (0.62 m against 1 m), so its image is larger than the scale at P predicts.
    // The plain card's dot boxes must still hold each dot's whole anti-aliased ramp.
    let cam = |textured: bool| {
        let p = software_camera::Params {
            points: vec![vec![0.4, 0.0, 0.0], vec![-0.4, 0.0, 0.0]],
            card_size: 0.9,
            dot_radius: 0.004,
            ring_radius: 0.012,
            texture_cells: if textured { 12 } else { 0 },
            ..Default::default()
        };
        Rig::new(SoftwareCamera::new(p).unwrap(), vec![true; 2]).unwrap()
    };
    let (mut plain, mut white) = (cam(false), cam(true));
    white.block.whiten_texture();
    for turn in [-70f64, 70.0] {
        let target = pose([0.0, 0.0, 1.0], [0.0, turn.to_radians(), 0.0]);
        let a = same_image(&mut plain, &mut white, &target, &format!("turn {turn}°"));
        // Both dots are drawn (dark pixels on the card).
        assert!(
            a.iter().filter(|&&g| g < 60).count() >= 30,
            "turn {turn}°: dots missing"
        );
    }
}

#[test]
fn identities_are_kept_through_motion_and_a_lost_dot() {
    // Dot 2 is hidden for frames 30..45 while the card keeps turning (130° in all, so the dots
    // pass through each other's initial places): it is reported lost, re-acquired once, and every
    // dot keeps its identity (its centroid matches its own true projection).
    let mut cam = four_dot_camera(false, vec![0.30, 0.45], vec![2.0]);
    let mut trk = tracker(4, vec![], true).unwrap();
    let errs = run(&mut cam, &mut trk, 80);
    for (k, e) in errs.iter().enumerate() {
        let hidden = (30..45).contains(&k);
        assert_eq!(
            e[2].is_nan(),
            hidden,
            "frame {k}: dot 2 tracked = {}",
            !e[2].is_nan()
        );
        for i in [0, 1, 3] {
            assert!(
                e[i] <= 0.3 * 0.3,
                "frame {k}: dot {i} error {} px",
                e[i].sqrt()
            );
        }
    }
    assert_eq!(trk.count("dot_lost"), 15);
    assert_eq!(trk.count("dot_not_found"), 1);
    assert_eq!(trk.count("dot_reacquired"), 1);
    assert_eq!(trk.count("dot_merged"), 0);
    let (r, n) = rms(errs[45..].iter().map(|e| e[2]));
    eprintln!("dot 2 after re-acquisition: RMS {r:.4} px over {n} frames");
    assert!(r <= 0.1, "{r}");
}

#[test]
fn initial_param_gives_the_identities_in_its_order() {
    // The guess listed in reverse order: the outputs follow that order.
    let mut cam = four_dot_camera(false, vec![], vec![]);
    render(&mut cam, &target_at(0));
    let t = cam.outputs[1].as_vector().to_vec();
    let initial: Vec<Vec<f64>> = (0..4)
        .rev()
        .map(|i| vec![t[2 * i] + 3.0, t[2 * i + 1] - 2.0])
        .collect();
    let mut cam = four_dot_camera(false, vec![], vec![]);
    let mut trk = tracker(4, initial, false).unwrap();
    render(&mut cam, &target_at(0));
    trk.inputs[0].copy_from(&cam.outputs[0]);
    trk.step();
    let f = trk.outputs[0].as_vector();
    for i in 0..4 {
        let j = 3 - i;
        let e = (f[2 * i] - t[2 * j]).hypot(f[2 * i + 1] - t[2 * j + 1]);
        assert!(e < 0.1, "dot {i}: {e} px from point {j}");
    }
}

#[test]
fn a_card_beyond_any_edge_of_the_image_leaves_a_plain_background() {
    // The card in front of the camera but wholly outside the image, beyond each edge in turn
    // (overlapping the image's rows or columns): nothing is drawn, every dot is out of view.
    for (x, y) in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
        let mut cam = four_dot_camera(true, vec![], vec![]);
        render(&mut cam, &pose([x, y, 0.8], [0.0; 3]));
        let img = &cam.outputs[0].as_image().unwrap().data;
        assert!(img.iter().all(|&g| g == img[0]), "card at ({x}, {y}) drawn");
        assert!(cam.outputs[2].as_vector().iter().all(|&v| v == 0.0));
        assert_eq!(cam.count("target_not_visible"), 1);
    }
}

#[test]
fn a_dot_that_leaves_the_image_is_reported_lost() {
    let mut cam = four_dot_camera(false, vec![], vec![]);
    let mut trk = tracker(4, vec![], true).unwrap();
    let mut lost_frames = 0;
    for k in 0..60 {
        // Slide the card right until the right-hand dots leave the 640-px image.
        let target = pose([0.006 * k as f64, 0.0, 0.8], [0.0; 3]);
        render(&mut cam, &target);
        trk.inputs[0].copy_from(&cam.outputs[0]);
        trk.inputs[1].copy_from(&cam.outputs[1]);
        trk.step();
        let (tv, v) = (cam.outputs[2].as_vector(), trk.outputs[1].as_vector());
        if v.iter().any(|x| *x < 0.5) {
            lost_frames += 1;
        }
        // The left-hand dots (0 and 3) stay in view and tracked throughout; a right-hand dot
        // outside the image is never reported tracked.
        assert!(tv[0] > 0.5 && v[0] > 0.5 && v[3] > 0.5, "frame {k}");
        for i in [1, 2] {
            assert!(
                tv[i] > 0.5 || v[i] < 0.5,
                "frame {k}: dot {i} out of view but tracked"
            );
        }
    }
    assert!(lost_frames > 10, "{lost_frames}");
    assert_eq!(trk.count("dot_lost"), lost_frames);
    // Both right-hand dots leave in the same frame: one tick with a loss cause.
    assert!(trk.count("dot_at_border") + trk.count("dot_not_found") >= 1);
    assert!(cam.count("target_not_visible") > 0);
}

#[test]
fn several_dots_need_an_initial_association() {
    let e = tracker(4, vec![], false).err().expect("refused");
    assert!(e.contains("initial") && e.contains("guess"), "{e}");
    let e = tracker(4, vec![vec![0.0, 0.0]], true)
        .err()
        .expect("refused");
    assert!(e.contains("one [u, v] per dot"), "{e}");
    let bad = software_camera::Params {
        points: vec![vec![0.0, 0.0, 0.1]],
        ..Default::default()
    };
    let e = SoftwareCamera::new(bad).err().expect("refused").to_string();
    assert!(e.contains("z = 0"), "{e}");
    let bad = software_camera::Params {
        points: square(),
        ..Default::default()
    };
    let e = SoftwareCamera::new(bad).err().expect("refused").to_string();
    assert!(e.contains("must lie on the card"), "{e}");
}

/// A white 640 × 480 frame `frame` with black squares `(x0, y0, side)`.
fn squares(frame: u64, sq: &[(usize, usize, usize)]) -> Signal {
    let mut img = servoflow_core::Image::new(640, 480);
    img.data.fill(200);
    for &(x0, y0, side) in sq {
        for y in y0..y0 + side {
            img.data[y * 640 + x0..y * 640 + x0 + side].fill(0);
        }
    }
    img.frame = frame;
    Signal::Image(img)
}

#[test]
fn single_dot_loss_causes_and_reacquisition_raise_their_events() {
    let mut trk = tracker(1, vec![], false).unwrap();
    let frames = [
        vec![(300, 200, 6)], // acquired (no re-acquisition event for the first one)
        vec![],              // not found
        vec![(310, 205, 6)], // re-acquired
        vec![(310, 205, 2)], // area 4 < min_area_px 6: too small
        vec![(0, 100, 6)],   // dark pixels on the image border
        vec![(0, 100, 6)],   // held frame (same number): nothing new
    ];
    let want = [
        // (visible, lost, not_found, reacquired, too_small, at_border) after each frame
        (1.0, 0, 0, 0, 0, 0),
        (0.0, 1, 1, 0, 0, 0),
        (1.0, 1, 1, 1, 0, 0),
        (0.0, 2, 1, 1, 1, 0),
        (0.0, 3, 1, 1, 1, 1),
        (0.0, 4, 1, 1, 1, 1),
    ];
    for (k, (sq, w)) in frames.iter().zip(want).enumerate() {
        trk.inputs[0] = squares((k as u64 + 1).min(5), sq);
        trk.step();
        let got = (
            trk.outputs[1].as_vector()[0],
            trk.count("dot_lost"),
            trk.count("dot_not_found"),
            trk.count("dot_reacquired"),
            trk.count("dot_too_small"),
            trk.count("dot_at_border"),
        );
        assert_eq!(got, w, "frame {k}");
    }
    // The re-acquired dot's centroid: the square's centre (312.5, 207.5) in centred px.
    let mut trk = tracker(1, vec![], false).unwrap();
    trk.inputs[0] = squares(1, &[(310, 205, 6)]);
    trk.step();
    assert_eq!(trk.outputs[0].as_vector(), [312.5 - 320.0, 207.5 - 240.0]);
}
