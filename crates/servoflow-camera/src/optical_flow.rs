//! `optical_flow`: OpenCV pyramidal Lucas–Kanade on good features in a region of interest around
//! the target point, output as a [`FlowSet`](servoflow_core::FlowSet) in centred px.
//!
//! Per new frame (a change of the image's frame number; on a held frame the output is empty,
//! `len = 0`, so a consumer sees no new flow):
//! 1. the crop is the square of half-size `roi_half_px + win_px/2 + 2^max_level + 2` around the
//!    input `feature` (clipped to the image), wrapped as a `Mat` over the image buffer without copying
//!    (`Mat::new_rows_cols_with_data` + `roi`);
//! 2. its LK pyramid (with derivatives) is built with `try_reuse_input_image = false`, so the kept
//!    pyramid owns its pixels (the camera redraws the image buffer in place);
//! 3. the tracks of the previous frame are followed with `calc_optical_flow_pyr_lk` from the
//!    **kept previous pyramid** to this one; the initial guess accounts for the shift of the crop
//!    origin (`OPTFLOW_USE_INITIAL_FLOW`). A track is valid when LK's status is 1 and it stays
//!    within 1.25·`roi_half_px` of the feature;
//! 4. when fewer than `min_tracks` survive, `good_features_to_track` re-seeds up to `max_tracks`
//!    features in the ROI (the square of half-size `roi_half_px` around the feature, clipped to the
//!    crop; none when the clipped ROI is under 8 px on either axis), each with a new id; they
//!    become the previous points of the next frame.
//!
//! The output pairs are (previous, current) positions of the same slots, centred px; `interval`
//! is the time between the two frames (s), 0 when there is no previous frame. While the input
//! `visible` is 0 (or the feature is not finite) all tracks are dropped.

use std::sync::Once;

use opencv::core::{self, Mat, Point2f, Rect, Size, TermCriteria, Vector};
use opencv::prelude::*;
use opencv::{imgproc, video};
use servoflow_core::block::{FlowKind, ImageKind};
use servoflow_core::limits::{MAX_BLOCK_BUFFER_BYTES, MAX_IMAGE_SIDE, MAX_POINTS};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, FlowSet, Image, In, Inputs, Out, Outputs, Port,
    Ports, Setup, Tick,
};

use crate::rng::Rng;

servoflow_core::params! {
    /// Parameters of [`OpticalFlow`].
    pub struct Params {
        /// image width W
        width: u64 = 640, unit = "px", min = 16.0, max = MAX_IMAGE_SIDE as f64;
        /// image height H
        height: u64 = 480, unit = "px", min = 16.0, max = MAX_IMAGE_SIDE as f64;
        /// maximum tracks (capacity of the flow output)
        max_tracks: u64 = 32, min = 1.0, max = MAX_POINTS as f64;
        /// re-seed when fewer valid tracks survive (at least 1: with 0 no track would ever be seeded)
        min_tracks: u64 = 12, min = 1.0;
        /// half-size of the square ROI around the feature
        roi_half_px: f64 = 30.0, unit = "px", min = 4.0, max = MAX_IMAGE_SIDE as f64;
        /// LK window side (odd)
        win_px: u64 = 13, unit = "px", min = 3.0, max = 255.0;
        /// LK pyramid levels above the base
        max_level: u64 = 1, max = 6.0;
        /// good_features_to_track quality level
        quality: f64 = 0.01, gt = 0.0;
        /// good_features_to_track minimum distance
        min_distance_px: f64 = 5.0, unit = "px", min = 0.0;
        /// LK iterations per level
        max_iterations: u64 = 30, max = 10000.0;
        /// LK convergence threshold
        epsilon_px: f64 = 0.01, unit = "px", gt = 0.0;
        /// LK minimum eigenvalue threshold
        min_eig: f64 = 1e-4, min = 0.0;
        /// σ of extra Gaussian noise on each current point (seeded)
        noise_px: f64 = 0.0, unit = "px", min = 0.0;
    }
}

/// The events of [`OpticalFlow`].
struct FlowEvents {
    reseeded: Event,
    few_tracks: Event,
    no_target: Event,
    opencv_error: Event,
}

/// The side (px) of the square crop the pyramids are built on, per axis of a `width` × `height`
/// image: 2·⌈roi_half_px + win_px/2 + 2^max_level + 2⌉ + 1, at most the image.
fn crop_sides(p: &Params) -> (u64, u64) {
    let half = p.roi_half_px + 0.5 * p.win_px as f64 + (1u64 << p.max_level) as f64 + 2.0;
    let side = 2 * half.ceil() as u64 + 1;
    (side.min(p.width), side.min(p.height))
}

/// Bytes of the buffers an `optical_flow` block keeps or builds per frame (an upper bound):
/// - the two LK pyramids (the kept previous one and the current one): each level l of the crop
///   (sides ⌈side/2^l⌉, l = 0..=max_level), padded by `win_px` on every side, holds the image
///   (1 byte/px) and its derivatives (two i16, 4 bytes/px);
/// - `good_features_to_track` over the ROI (side ≤ 2·⌈roi_half_px⌉ + 2, at most the crop): the
///   eigenvalue map, its dilation and the x, y derivatives (f32 each) and the 3-f32 covariance
///   image, 28 bytes/px;
/// - the track vectors: 38 bytes per track of `max_tracks`.
pub fn flow_buffer_bytes(p: &Params) -> u64 {
    let (cx, cy) = crop_sides(p);
    let pad = 2 * p.win_px;
    let mut pyramid = 0u64;
    let (mut lx, mut ly) = (cx, cy);
    for _ in 0..=p.max_level {
        pyramid = pyramid.saturating_add((lx + pad).saturating_mul(ly + pad).saturating_mul(5));
        (lx, ly) = (lx.div_ceil(2), ly.div_ceil(2));
    }
    let roi = 2 * p.roi_half_px.ceil() as u64 + 2;
    let search = roi.min(cx).saturating_mul(roi.min(cy)).saturating_mul(28);
    (2 * pyramid)
        .saturating_add(search)
        .saturating_add(38 * p.max_tracks)
}

/// Refuses, at `roi_half_px`, a flow block whose buffers exceed [`MAX_BLOCK_BUFFER_BYTES`].
fn check_buffers(p: &Params) -> Result<(), BuildError> {
    let bytes = flow_buffer_bytes(p);
    if bytes <= MAX_BLOCK_BUFFER_BYTES {
        return Ok(());
    }
    let (cx, cy) = crop_sides(p);
    Err(BuildError::param(
        "roi_half_px",
        format!(
            "the LK pyramids and the feature search of a {cx}×{cy} px crop need {bytes} bytes, more \
             than the {MAX_BLOCK_BUFFER_BYTES} a block may hold: lower roi_half_px (the crop's side \
             is 2·(roi_half_px + win_px/2 + 2^max_level + 2) + 1 px, at most the image)"
        ),
    ))
}

static SINGLE_THREAD: Once = Once::new();

/// The Lucas–Kanade optical flow block.
pub struct OpticalFlow {
    p: Params,
    w: usize,
    h: usize,
    cap: usize,
    win: Size,
    criteria: TermCriteria,
    prev_pyr: Vector<Mat>,
    cur_pyr: Vector<Mat>,
    pts_prev: Vector<Point2f>,
    pts_next: Vector<Point2f>,
    status: Vector<u8>,
    err: Vector<f32>,
    corners: Vector<Point2f>,
    mask: core::_InputOutputArray,
    ids: Vec<u64>,
    alive: Vec<bool>,
    next_id: u64,
    prev_origin: [i32; 2],
    have_prev: bool,
    prev_t: f64,
    last_frame: Option<u64>,
    done_k: Option<u64>,
    rng: Rng,
    ports: Ports,
    image: In<ImageKind>,
    feature: In,
    visible: In,
    flow: Out<FlowKind>,
    evs: FlowEvents,
}

/// The block type `optical_flow`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "optical_flow",
        "OpenCV pyramidal Lucas–Kanade on good features to track in a square ROI around the target feature; the pyramid is \
         built on a crop around the ROI only and the previous one is kept; re-seeds (new ids) when too few tracks survive. \
         Output: point pairs previous → current frame with validity and ids, centred px, interval = time between the frames.",
        OpticalFlow::new,
    )
}

impl OpticalFlow {
    /// A flow block with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        if p.win_px.is_multiple_of(2) {
            return Err(BuildError::param("win_px", "must be odd"));
        }
        check_buffers(&p)?;
        let criteria = TermCriteria::new(
            core::TermCriteria_COUNT + core::TermCriteria_EPS,
            p.max_iterations as i32,
            p.epsilon_px,
        )
        .map_err(|e| BuildError::from(e.to_string()))?;
        let (w, h, cap) = (p.width as usize, p.height as usize, p.max_tracks as usize);
        let mut ports = Ports::new();
        let image = ports.input(Port::image("image", w, h, "8-bit grey image"));
        let feature = ports.input(Port::vector(
            "feature",
            2,
            "target feature f (centred px): the ROI centre",
        ));
        let visible = ports.input(
            Port::scalar(
                "visible",
                "1 when the feature is tracked; 0 drops every track",
            )
            .optional(),
        );
        let flow = ports.output(
            Port::flow(
                "flow",
                cap,
                "tracked points, previous → current frame (centred px), valid mask, ids, interval (s)",
            ),
            &[&image, &feature, &visible],
        );
        Ok(OpticalFlow {
            w,
            h,
            cap,
            win: Size::new(p.win_px as i32, p.win_px as i32),
            criteria,
            prev_pyr: Vector::new(),
            cur_pyr: Vector::new(),
            pts_prev: Vector::with_capacity(cap),
            pts_next: Vector::with_capacity(cap),
            status: Vector::with_capacity(cap),
            err: Vector::with_capacity(cap),
            corners: Vector::with_capacity(cap),
            mask: core::no_array(),
            ids: vec![0; cap],
            alive: vec![false; cap],
            next_id: 0,
            prev_origin: [0; 2],
            have_prev: false,
            prev_t: 0.0,
            last_frame: None,
            done_k: None,
            rng: Rng::new(0),
            evs: FlowEvents {
                reseeded: ports.event("lk_reseeded"),
                few_tracks: ports.event("lk_few_tracks"),
                no_target: ports.event("lk_no_target"),
                opencv_error: ports.event("lk_opencv_error"),
            },
            image,
            feature,
            visible,
            flow,
            ports,
            p,
        })
    }

    fn drop_tracks(&mut self, flow: &mut FlowSet) {
        self.have_prev = false;
        self.pts_prev.clear();
        self.alive.iter_mut().for_each(|a| *a = false);
        flow.len = 0;
        flow.interval = 0.0;
    }

    /// One new frame: track, fill `flow`, re-seed if needed.
    fn process(
        &mut self,
        img: &Image,
        f: [f64; 2],
        t: f64,
        flow: &mut FlowSet,
        ev: &mut Events,
    ) -> opencv::Result<()> {
        let (w, h) = (self.w as i32, self.h as i32);
        let (cx, cy) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        let (x, y) = (f[0] + cx, f[1] + cy);
        let half = self.p.roi_half_px
            + 0.5 * self.p.win_px as f64
            + (1u32 << self.p.max_level) as f64
            + 2.0;
        // A crop of fixed side (LK needs equal pyramid sizes), shifted to stay inside the image.
        let side_x = (2 * half.ceil() as i32 + 1).min(w);
        let side_y = (2 * half.ceil() as i32 + 1).min(h);
        let x0 = (x.round() as i32 - side_x / 2).clamp(0, w - side_x);
        let y0 = (y.round() as i32 - side_y / 2).clamp(0, h - side_y);
        let (x1, y1) = (x0 + side_x, y0 + side_y);
        let min_side = self.p.win_px as i32 + 2;
        if !(x.is_finite() && y.is_finite())
            || x < 0.0
            || y < 0.0
            || x > w as f64
            || y > h as f64
            || side_x < min_side
            || side_y < min_side
        {
            ev.raise(self.evs.no_target);
            self.drop_tracks(flow);
            return Ok(());
        }
        // The whole image as a Mat over the signal's buffer (no copy), then the crop as a ROI view.
        let full = Mat::new_rows_cols_with_data::<u8>(h, w, &img.data)?;
        let crop = full.roi(Rect::new(x0, y0, x1 - x0, y1 - y0))?;
        let max_level = self.p.max_level as i32;
        video::build_optical_flow_pyramid(
            &crop,
            &mut self.cur_pyr,
            self.win,
            max_level,
            true,
            core::BORDER_REFLECT_101,
            core::BORDER_CONSTANT,
            false,
        )?;
        let n = self.pts_prev.len().min(self.cap);
        let mut alive_n = 0usize;
        flow.len = 0;
        flow.interval = 0.0;
        if self.have_prev && n > 0 {
            alive_n = self.track(n, [x0, y0], f, t, flow)?;
        }
        if alive_n < self.p.min_tracks as usize {
            if self.have_prev {
                ev.raise(self.evs.few_tracks);
            }
            self.reseed(&crop, x - x0 as f64, y - y0 as f64)?;
            ev.raise(self.evs.reseeded);
        }
        std::mem::swap(&mut self.prev_pyr, &mut self.cur_pyr);
        self.prev_origin = [x0, y0];
        self.prev_t = t;
        self.have_prev = true;
        Ok(())
    }

    /// Tracks the previous frame's first `n` points into the current pyramid (Lucas–Kanade, the
    /// crop's origin `origin` in image px, the target's feature `f` in centred px), fills `flow`
    /// (centred px) and returns how many tracks stay alive: found, finite and within 1.25 ×
    /// `roi_half_px` of `f`.
    fn track(
        &mut self,
        n: usize,
        origin: [i32; 2],
        f: [f64; 2],
        t: f64,
        flow: &mut FlowSet,
    ) -> opencv::Result<usize> {
        let (cx, cy) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        let [x0, y0] = origin;
        let max_level = self.p.max_level as i32;
        let mut alive_n = 0usize;
        let shift = [
            (self.prev_origin[0] - x0) as f32,
            (self.prev_origin[1] - y0) as f32,
        ];
        self.pts_next.clear();
        for i in 0..n {
            let q = self.pts_prev.get(i)?;
            self.pts_next
                .push(Point2f::new(q.x + shift[0], q.y + shift[1]));
        }
        video::calc_optical_flow_pyr_lk(
            &self.prev_pyr,
            &self.cur_pyr,
            &self.pts_prev,
            &mut self.pts_next,
            &mut self.status,
            &mut self.err,
            self.win,
            max_level,
            self.criteria,
            video::OPTFLOW_USE_INITIAL_FLOW,
            self.p.min_eig,
        )?;
        let lim = 1.25 * self.p.roi_half_px;
        let (ox0, oy0) = (
            self.prev_origin[0] as f64 - cx,
            self.prev_origin[1] as f64 - cy,
        );
        let (ox1, oy1) = (x0 as f64 - cx, y0 as f64 - cy);
        for i in 0..n {
            let a = self.pts_prev.get(i)?;
            let b = self.pts_next.get(i)?;
            let cur = [b.x as f64 + ox1, b.y as f64 + oy1];
            let ok = self.alive[i]
                && self.status.get(i)? == 1
                && cur[0].is_finite()
                && cur[1].is_finite()
                && (cur[0] - f[0]).abs() <= lim
                && (cur[1] - f[1]).abs() <= lim;
            flow.prev[i] = [a.x as f64 + ox0, a.y as f64 + oy0];
            flow.cur[i] = if ok && self.p.noise_px > 0.0 {
                [
                    cur[0] + self.p.noise_px * self.rng.gauss(),
                    cur[1] + self.p.noise_px * self.rng.gauss(),
                ]
            } else {
                cur
            };
            flow.valid[i] = ok;
            flow.ids[i] = self.ids[i];
            self.alive[i] = ok;
            alive_n += ok as usize;
        }
        flow.len = n;
        flow.interval = t - self.prev_t;
        std::mem::swap(&mut self.pts_prev, &mut self.pts_next);
        Ok(alive_n)
    }

    /// New features in the ROI (crop coordinates of its centre `(rx, ry)`), each with a new id.
    fn reseed(&mut self, crop: &impl MatTraitConst, rx: f64, ry: f64) -> opencv::Result<()> {
        let (cw, ch) = (crop.cols(), crop.rows());
        let r = self.p.roi_half_px;
        let x0 = ((rx - r).floor() as i32).clamp(0, cw);
        let x1 = ((rx + r).ceil() as i32 + 1).clamp(0, cw);
        let y0 = ((ry - r).floor() as i32).clamp(0, ch);
        let y1 = ((ry + r).ceil() as i32 + 1).clamp(0, ch);
        self.pts_prev.clear();
        self.alive.iter_mut().for_each(|a| *a = false);
        if x1 - x0 < 8 || y1 - y0 < 8 {
            return Ok(());
        }
        let roi = crop.roi(Rect::new(x0, y0, x1 - x0, y1 - y0))?;
        imgproc::good_features_to_track(
            &roi,
            &mut self.corners,
            self.cap as i32,
            self.p.quality,
            self.p.min_distance_px,
            &self.mask,
            3,
            false,
            0.04,
        )?;
        let n = self.corners.len().min(self.cap);
        for i in 0..n {
            let c = self.corners.get(i)?;
            self.pts_prev
                .push(Point2f::new(c.x + x0 as f32, c.y + y0 as f32));
            self.ids[i] = self.next_id;
            self.next_id += 1;
            self.alive[i] = true;
        }
        Ok(())
    }
}

impl Block for OpticalFlow {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn buffer_bytes(&self) -> u64 {
        flow_buffer_bytes(&self.p)
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        // OpenCV's own thread pool would compete with the scheduler's threads (ablate --jobs).
        SINGLE_THREAD.call_once(|| {
            let _ = core::set_num_threads(1);
        });
        self.have_prev = false;
        self.pts_prev.clear();
        self.alive.iter_mut().for_each(|a| *a = false);
        self.next_id = 0;
        self.last_frame = None;
        self.done_k = None;
        self.rng = Rng::new(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        if self.done_k == Some(tick.k) {
            return; // Already computed in this tick (the output is still in place).
        }
        self.done_k = Some(tick.k);
        let flow = out.flow(self.flow);
        let img = inp.image(self.image);
        if img.data.len() != self.w * self.h || self.last_frame == Some(img.frame) {
            flow.len = 0; // No new frame: no new flow.
            flow.interval = 0.0;
            return;
        }
        self.last_frame = Some(img.frame);
        let fv = inp.vector(self.feature);
        let f = [fv[0], fv[1]];
        let visible = !inp.is_connected(self.visible) || inp.scalar(self.visible) >= 0.5;
        if !(visible && f[0].is_finite() && f[1].is_finite()) {
            ev.raise(self.evs.no_target);
            self.drop_tracks(flow);
            return;
        }
        if self.process(img, f, tick.t, flow, ev).is_err() {
            ev.raise(self.evs.opencv_error);
            self.drop_tracks(flow);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffer_bytes_count_both_padded_pyramids_the_search_and_the_tracks() {
        // Defaults (640×480, roi_half_px 30, win_px 13, max_level 1, 32 tracks), by hand: crop
        // side 2·⌈30 + 6.5 + 2 + 2⌉ + 1 = 83; level 0 (83 + 26)² · 5 = 59 405, level 1
        // (42 + 26)² · 5 = 23 120, two pyramids 165 050; ROI (2·30 + 2)² · 28 = 107 632;
        // tracks 38 · 32 = 1 216.
        let p = Params::default();
        assert_eq!(crop_sides(&p), (83, 83));
        // The pyramid's margin 2^max_level + 2: 2·⌈30 + 6.5 + 1 + 2⌉ + 1 = 81 with no level above
        // the image, 2·⌈30 + 6.5 + 4 + 2⌉ + 1 = 87 with two.
        for (max_level, side) in [(0, 81), (2, 87)] {
            let q = Params {
                max_level,
                ..Params::default()
            };
            assert_eq!(crop_sides(&q), (side, side), "max_level {max_level}");
        }
        assert_eq!(flow_buffer_bytes(&p), 165_050 + 107_632 + 1_216);
        // The crop and the ROI stop at the image: 64 × 48 px, roi_half_px 100, one level.
        let small = Params {
            width: 64,
            height: 48,
            roi_half_px: 100.0,
            max_level: 0,
            max_tracks: 1,
            ..Params::default()
        };
        assert_eq!(crop_sides(&small), (64, 48));
        assert_eq!(
            flow_buffer_bytes(&small),
            2 * (64 + 26) * (48 + 26) * 5 + 64 * 48 * 28 + 38
        );
        let block = OpticalFlow::new(small.clone()).expect("valid params");
        // The block reports the same budget to the engine's memory check.
        assert_eq!(Block::buffer_bytes(&block), flow_buffer_bytes(&small));
        let block = OpticalFlow::new(p.clone()).expect("valid params");
        assert_eq!(Block::buffer_bytes(&block), 165_050 + 107_632 + 1_216);
    }

    #[test]
    fn a_flow_over_the_block_limit_is_refused_at_roi_half_px() {
        let p = Params {
            width: 8192,
            height: 8192,
            roi_half_px: 4000.0,
            ..Params::default()
        };
        let Err(e) = OpticalFlow::new(p) else {
            panic!("an 8023² px crop was accepted");
        };
        assert_eq!(e.param.as_deref(), Some("roi_half_px"));
        assert!(
            e.message
                .contains("8023×8023 px crop need 2603815778 bytes"),
            "{}",
            e.message
        );
    }
}
