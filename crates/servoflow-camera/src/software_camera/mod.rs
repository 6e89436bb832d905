//! `software_camera`: renders an 8-bit grey image of the target card posed by the plant.
//!
//! The card is a square of side `card_size` (m) in the target body's x-y plane, centred on the
//! target frame's origin. It carries N black dots of radius `dot_radius`, one at each point of
//! `points` (m, in the target frame, on the card: z = 0; the default is the single dot at the
//! origin, the target point P of `paper.toml`), each on a white disc of radius `ring_radius` (so
//! the dot tracker sees only dot and white). Around them the card is either a seeded texture of
//! smoothed random grey cells (corners for Lucas–Kanade; `texture_cells ≥ 1`) or plain white
//! (`texture_cells = 0`, like ViSP's `target_square` image). The background is uniform grey.
//!
//! Each pixel `(c, r)` is sampled at its centre, centred coordinates `(c − W/2, r − H/2)` (see
//! the crate docs), inverse-mapped through the plane homography to card coordinates; the texture
//! is sampled bilinearly, the dots and the card edge are anti-aliased analytically (coverage of a
//! one-pixel-wide ramp), so sub-pixel motion changes the grey levels continuously. Only the card's
//! bounding box is rendered, and only the previous frame's box is cleared (see [`render`] for the
//! plain card's faster row loop).
//!
//! Outputs: `feature_true` (2N: `λ (X_i/Z_i, Y_i/Z_i)` of every point, in the order of `points`)
//! and `visible` (N: point i in front of the camera, inside the image and not occluded).
//!
//! Optional: sensor noise (seeded, approximately Gaussian, σ in grey levels, applied inside the
//! rendered box), a blur (binomial [1 2 1]/4 passes), an exposure gain, a latency in frames, an
//! occlusion time window (the dots of `occluded_points`, or all, are hidden) and dropped frames (no
//! new frame is produced: the previous image and its frame number are held).

mod render;

use nalgebra::Matrix3;
use servoflow_core::block::{AnyInput, ImageKind};
use servoflow_core::limits::{MAX_BLOCK_BUFFER_BYTES, MAX_HISTORY, MAX_IMAGE_SIDE, MAX_POINTS};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::geometry::card_homography;
use crate::rng::Rng;
use render::TEX_N;

servoflow_core::params! {
    /// Parameters of [`SoftwareCamera`].
    pub struct Params {
        /// focal length λ (principal point at the image centre W/2, H/2)
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// image width W
        width: u64 = 640, unit = "px", min = 16.0, max = MAX_IMAGE_SIDE as f64;
        /// image height H
        height: u64 = 480, unit = "px", min = 16.0, max = MAX_IMAGE_SIDE as f64;
        /// the N dots [x, y, z] in the target frame (on the card: z = 0), in feature order
        points: Vec<Vec<f64>> = vec![vec![0.0, 0.0, 0.0]], unit = "m", max_len = MAX_POINTS;
        /// side of the square target card (in the target's x-y plane, centred on its origin)
        card_size: f64 = 0.12, unit = "m", gt = 0.0;
        /// radius of each black dot
        dot_radius: f64 = 0.006, unit = "m", gt = 0.0;
        /// radius of the white disc around each dot (no texture inside)
        ring_radius: f64 = 0.016, unit = "m", gt = 0.0;
        /// texture cells per card side (seeded grey levels, smoothed); 0 = a plain white card
        texture_cells: u64 = 12, min = 0.0, max = TEX_N as f64;
        /// background grey level before exposure
        background: f64 = 80.0, unit = "grey";
        /// gain on every grey level (saturates at 255)
        exposure: f64 = 1.0, min = 0.0;
        /// σ of the sensor noise inside the rendered box (seeded)
        noise: f64 = 0.0, unit = "grey", min = 0.0;
        /// σ of the blur (round(2σ²) binomial passes); 0 = off
        blur_px: f64 = 0.0, unit = "px", min = 0.0, max = 50.0;
        /// the image shows the frame rendered this many frames ago
        latency: u64 = 0, unit = "frames", max = MAX_LATENCY_FRAMES as f64;
        /// [t0, t1]: the dots of `occluded_points` are hidden for t0 ≤ t < t1; empty = never
        occlusion: Vec<f64> = Vec::new(), unit = "s", max_len = 2;
        /// indices (0-based, into `points`) of the dots the occlusion hides; empty = all
        occluded_points: Vec<f64> = Vec::new(), max_len = MAX_POINTS;
        /// times of frames that are dropped (no new frame; the previous one is held)
        drop_frames: Vec<f64> = Vec::new(), unit = "s", max_len = MAX_HISTORY as usize;
    }
}

/// Most frames of latency: each frame of latency keeps one W×H image (at most 64 of them, and
/// at most [`MAX_BLOCK_BUFFER_BYTES`] of image buffers in all: see [`image_buffer_bytes`]).
pub const MAX_LATENCY_FRAMES: u64 = 64;

/// Bytes of the image buffers a camera of `width` × `height` px with `latency` frames holds: the
/// output image (1 byte/px), the f32 blur scratch (4 bytes/px) and, with a latency, `latency + 1`
/// ring frames (1 byte/px each).
pub fn image_buffer_bytes(width: u64, height: u64, latency: u64) -> u64 {
    let frames = if latency > 0 { latency + 1 } else { 0 };
    width
        .saturating_mul(height)
        .saturating_mul(frames.saturating_add(5))
}

/// Refuses, at `latency`, a camera whose image buffers exceed [`MAX_BLOCK_BUFFER_BYTES`].
fn check_buffers(p: &Params) -> Result<(), BuildError> {
    let bytes = image_buffer_bytes(p.width, p.height, p.latency);
    if bytes <= MAX_BLOCK_BUFFER_BYTES {
        return Ok(());
    }
    let frame = p.width * p.height;
    let most = (MAX_BLOCK_BUFFER_BYTES / frame.max(1)).saturating_sub(6);
    Err(BuildError::param(
        "latency",
        format!(
            "{} latency frames of {}×{} px need {bytes} bytes of image buffers, more than the \
             {MAX_BLOCK_BUFFER_BYTES} a block may hold: lower latency (at most {most} at this size), \
             width or height",
            p.latency, p.width, p.height
        ),
    ))
}

/// One rendered frame buffer with its bookkeeping (the output image itself when latency = 0).
struct Slot {
    data: Vec<u8>,
    bbox: Option<[usize; 4]>,
    truth: Vec<f64>,
    visible: Vec<bool>,
    filled: bool,
}

/// The software camera as a block.
pub struct SoftwareCamera {
    p: Params,
    w: usize,
    h: usize,
    /// Dot centres on the card (m), in the order of `points`.
    dots: Vec<[f32; 2]>,
    /// Which dots the occlusion window hides.
    occludable: Vec<bool>,
    /// Dots hidden in the frame being rendered.
    hidden: Vec<bool>,
    /// Per-frame image boxes of the dots (see `render`).
    boxes: Vec<[usize; 4]>,
    row_dots: Vec<usize>,
    tex: Vec<f32>,
    scratch: Vec<f32>,
    row_tmp: Vec<f32>,
    ring: Vec<Slot>,
    out_bbox: Option<[usize; 4]>,
    out_filled: bool,
    frames: u64,
    truth: Vec<f64>,
    vis: Vec<bool>,
    rendered_k: Option<u64>,
    blur_passes: usize,
    rng: Rng,
    ports: Ports,
    camera_pose: In,
    target_pose: In,
    image: Out<ImageKind>,
    feature_true: Out,
    visible: Out,
    not_visible_ev: Event,
    occluded_ev: Event,
    dropped_ev: Event,
    nonfinite_ev: Event,
}

/// The block type `software_camera`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "software_camera",
        "Software camera: renders an 8-bit grey W×H image of a planar card posed by the target body (N black dots at the \
         given points, each on a white disc; seeded smoothed-cell texture or a plain white card; uniform background) by \
         inverse-mapping each pixel centre through the plane homography; bilinear texture, anti-aliased dots and edge; only \
         the card's bounding box is redrawn. Outputs the true projections (2N) and per-point visibility (N). Optional \
         sensor noise, blur, exposure, latency (frames), occlusion window, dropped frames. Frame period = the block's sample_period.",
        SoftwareCamera::new,
    )
}

/// Checks the dots: on the card plane, inside the card with their white disc, discs apart.
fn card_dots(p: &Params) -> Result<Vec<[f32; 2]>, BuildError> {
    if p.points.is_empty() {
        return Err(BuildError::param("points", "must hold at least one point"));
    }
    let half = 0.5 * p.card_size;
    let mut dots: Vec<[f32; 2]> = Vec::with_capacity(p.points.len());
    for (i, q) in p.points.iter().enumerate() {
        if q.len() != 3 {
            return Err(BuildError::param(
                "points",
                format!("point {i} must be [x, y, z] (m), got {} numbers", q.len()),
            ));
        }
        if !q.iter().all(|x| x.is_finite()) || q[2] != 0.0 {
            return Err(BuildError::param(
                "points",
                format!("point {i} must be finite and on the card plane (z = 0), got {q:?}"),
            ));
        }
        if q[0].abs() + p.ring_radius > half || q[1].abs() + p.ring_radius > half {
            return Err(BuildError::param(
                "points",
                format!(
                    "point {i} {q:?}: its white disc (ring_radius {} m) must lie on the card \
                     (|x|, |y| + ring_radius ≤ card_size/2 = {half} m)",
                    p.ring_radius
                ),
            ));
        }
        for (j, d) in dots.iter().enumerate() {
            if (q[0] - d[0] as f64).hypot(q[1] - d[1] as f64) < 2.0 * p.ring_radius {
                return Err(BuildError::param(
                    "points",
                    format!("points {j} and {i} are closer than 2·ring_radius: their white discs overlap"),
                ));
            }
        }
        dots.push([q[0] as f32, q[1] as f32]);
    }
    Ok(dots)
}

impl SoftwareCamera {
    /// A camera with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        if p.ring_radius <= p.dot_radius {
            return Err(BuildError::param("ring_radius", "must be > dot_radius"));
        }
        if 2.0 * p.ring_radius > p.card_size {
            return Err(BuildError::param(
                "ring_radius",
                "must fit on the card (2·ring_radius ≤ card_size)",
            ));
        }
        if !p.occlusion.is_empty() && p.occlusion.len() != 2 {
            return Err(BuildError::param("occlusion", "must be empty or [t0, t1]"));
        }
        check_buffers(&p)?;
        let dots = card_dots(&p)?;
        let n = dots.len();
        let mut occludable = vec![p.occluded_points.is_empty(); n];
        for &i in &p.occluded_points {
            if i.fract() != 0.0 || i < 0.0 || i >= n as f64 {
                return Err(BuildError::param(
                    "occluded_points",
                    format!("{i} is not a point index (an integer in 0..{n})"),
                ));
            }
            occludable[i as usize] = true;
        }
        let (w, h) = (p.width as usize, p.height as usize);
        let blur_passes = (2.0 * p.blur_px * p.blur_px).round() as usize;
        let mut ports = Ports::new();
        let camera_pose = ports.input(Port::vector(
            "camera_pose",
            7,
            "camera pose in the world [x, y, z (m), qw, qx, qy, qz]",
        ));
        let target_pose = ports.input(Port::vector(
            "target_pose",
            7,
            "target body pose in the world [x, y, z (m), qw, qx, qy, qz]",
        ));
        let both: [&dyn AnyInput; 2] = [&camera_pose, &target_pose];
        let image = ports.output(
            Port::image("image", w, h, "rendered 8-bit grey image"),
            &both,
        );
        let feature_true = ports.output(
            Port::vector(
                "feature_true",
                2 * n,
                "true projections λ(X_i/Z_i, Y_i/Z_i) of the points in the frame shown (centred px, 2N); \
                 held on non-finite input or Z = 0",
            ),
            &both,
        );
        let visible = ports.output(
            Port::vector(
                "visible",
                n,
                "per point: 1 when it is in front of the camera, inside the image and not occluded",
            ),
            &both,
        );
        Ok(SoftwareCamera {
            w,
            h,
            hidden: vec![false; n],
            boxes: vec![[0; 4]; n],
            row_dots: Vec::with_capacity(n),
            truth: vec![0.0; 2 * n],
            vis: vec![false; n],
            dots,
            occludable,
            tex: Vec::new(),
            scratch: Vec::new(),
            row_tmp: Vec::new(),
            ring: Vec::new(),
            out_bbox: None,
            out_filled: false,
            frames: 0,
            rendered_k: None,
            blur_passes,
            rng: Rng::new(0),
            camera_pose,
            target_pose,
            image,
            feature_true,
            visible,
            not_visible_ev: ports.event("target_not_visible"),
            occluded_ev: ports.event("occluded"),
            dropped_ev: ports.event("frame_dropped"),
            nonfinite_ev: ports.event("input_nonfinite"),
            ports,
            p,
        })
    }

    fn make_texture(&mut self, seed: u64) {
        let n = TEX_N;
        let cells = self.p.texture_cells as usize;
        if cells == 0 {
            self.tex = Vec::new(); // A plain white card.
            return;
        }
        let mut rng = Rng::new(seed ^ 0x7e57_u64);
        let vals: Vec<f32> = (0..cells * cells)
            .map(|_| (0.40 + 0.50 * rng.uniform()) as f32)
            .collect();
        let mut t = vec![0.0f32; n * n];
        for j in 0..n {
            for i in 0..n {
                t[j * n + i] = vals[(j * cells / n) * cells + i * cells / n];
            }
        }
        // Two separable box passes of radius 2 texels: smooth ramps, corners kept.
        let mut tmp = vec![0.0f32; n * n];
        for _ in 0..2 {
            for j in 0..n {
                for i in 0..n {
                    let mut s = 0.0;
                    for d in -2i64..=2 {
                        let ii = (i as i64 + d).clamp(0, n as i64 - 1) as usize;
                        s += t[j * n + ii];
                    }
                    tmp[j * n + i] = s / 5.0;
                }
            }
            for j in 0..n {
                for i in 0..n {
                    let mut s = 0.0;
                    for d in -2i64..=2 {
                        let jj = (j as i64 + d).clamp(0, n as i64 - 1) as usize;
                        s += tmp[jj * n + i];
                    }
                    t[j * n + i] = s / 5.0;
                }
            }
        }
        self.tex = t;
    }

    fn occluded(&self, t: f64) -> bool {
        self.p.occlusion.len() == 2 && t >= self.p.occlusion[0] && t < self.p.occlusion[1]
    }

    fn dropped(&self, t: f64, period: f64) -> bool {
        self.p
            .drop_frames
            .iter()
            .any(|&d| (t - d).abs() < 0.5 * period)
    }
}

/// One separable [1 2 1]/4 pass over a `bw` × `bh` buffer (edges replicated).
fn binomial_pass(buf: &mut [f32], bw: usize, bh: usize, tmp: &mut [f32]) {
    for r in 0..bh {
        let row = &mut buf[r * bw..(r + 1) * bw];
        tmp[..bw].copy_from_slice(row);
        for i in 0..bw {
            let a = tmp[i.saturating_sub(1)];
            let c = tmp[(i + 1).min(bw - 1)];
            row[i] = 0.25 * (a + c) + 0.5 * tmp[i];
        }
    }
    for i in 0..bw {
        for r in 0..bh {
            tmp[r] = buf[r * bw + i];
        }
        for r in 0..bh {
            let a = tmp[r.saturating_sub(1)];
            let c = tmp[(r + 1).min(bh - 1)];
            buf[r * bw + i] = 0.25 * (a + c) + 0.5 * tmp[r];
        }
    }
}

impl SoftwareCamera {
    /// Makes the texture uniformly white (after `allocate`): the textured row loop then shades
    /// the same image as the plain card's span fill.
    #[cfg(test)]
    pub(crate) fn whiten_texture(&mut self) {
        self.tex = vec![render::WHITE; TEX_N * TEX_N];
    }

    /// The texel map (row-major, `TEX_N` × `TEX_N`; empty for a plain card), after `allocate`.
    #[cfg(test)]
    pub(crate) fn texture(&self) -> (&[f32], usize) {
        (&self.tex, TEX_N)
    }

    /// Number of frame slots of the latency ring, after `allocate`.
    #[cfg(test)]
    pub(crate) fn ring_slots(&self) -> usize {
        self.ring.len()
    }

    /// Updates `truth` and `vis` from homography `hm` (`None`: non-finite poses, truth held).
    fn project_points(&mut self, hm: Option<&Matrix3<f64>>, occluded: bool) {
        let (hw, hh) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        for (i, q) in self.p.points.iter().enumerate() {
            let Some(hm) = hm else {
                self.vis[i] = false;
                continue;
            };
            let (a, b) = (q[0], q[1]);
            let z = hm[(2, 0)] * a + hm[(2, 1)] * b + hm[(2, 2)];
            let f = [
                (hm[(0, 0)] * a + hm[(0, 1)] * b + hm[(0, 2)]) / z,
                (hm[(1, 0)] * a + hm[(1, 1)] * b + hm[(1, 2)]) / z,
            ];
            let inside =
                z > 0.0 && f[0] >= -hw && f[0] <= hw - 1.0 && f[1] >= -hh && f[1] <= hh - 1.0;
            if z.abs() > 1e-9 {
                self.truth[2 * i..2 * i + 2].copy_from_slice(&f);
            }
            self.vis[i] = inside && !(occluded && self.occludable[i]);
        }
    }
}

impl Block for SoftwareCamera {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn buffer_bytes(&self) -> u64 {
        // The output image is a signal, counted by the model.
        let (w, h) = (self.w as u64, self.h as u64);
        image_buffer_bytes(w, h, self.p.latency) - w * h
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.make_texture(setup.seed);
        self.scratch = vec![0.0; self.w * self.h];
        self.row_tmp = vec![0.0; self.w.max(self.h)];
        let slots = if self.p.latency > 0 {
            self.p.latency as usize + 1
        } else {
            0
        };
        let n = self.dots.len();
        self.ring = (0..slots)
            .map(|_| Slot {
                data: vec![0; self.w * self.h],
                bbox: None,
                truth: vec![f64::NAN; 2 * n],
                visible: vec![false; n],
                filled: false,
            })
            .collect();
        self.out_bbox = None;
        self.out_filled = false;
        self.frames = 0;
        self.truth.fill(0.0);
        self.vis.fill(false);
        self.rendered_k = None;
        self.rng = Rng::new(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        if self.rendered_k == Some(tick.k) {
            return; // Already rendered in this tick (the outputs are still in place).
        }
        self.rendered_k = Some(tick.k);
        if self.frames > 0 && self.dropped(tick.t, tick.dt) {
            ev.raise(self.dropped_ev);
            return; // Hold the previous frame (image, frame number, truth, visibility).
        }
        let (cv, tv) = (inp.vector(self.camera_pose), inp.vector(self.target_pose));
        let finite = cv.iter().chain(tv).all(|x| x.is_finite());
        let occluded = self.occluded(tick.t);
        if occluded {
            ev.raise(self.occluded_ev);
        }
        let hm = if finite {
            Some(card_homography(cv, tv, self.p.focal_px))
        } else {
            ev.raise(self.nonfinite_ev);
            None
        };
        self.project_points(hm.as_ref(), occluded);
        if self.vis.iter().any(|v| !v) {
            ev.raise(self.not_visible_ev);
        }
        for (h, &o) in self.hidden.iter_mut().zip(&self.occludable) {
            *h = occluded && o;
        }
        let img = out.image(self.image);
        let slot = if self.ring.is_empty() {
            None
        } else {
            Some((self.frames % self.ring.len() as u64) as usize)
        };
        let bbox = self.render(hm.as_ref(), slot, &mut img.data);
        let shown = match slot {
            None => {
                self.out_bbox = bbox;
                self.out_filled = true;
                None
            }
            Some(s) => {
                let sl = &mut self.ring[s];
                sl.bbox = bbox;
                sl.filled = true;
                sl.truth.copy_from_slice(&self.truth);
                sl.visible.copy_from_slice(&self.vis);
                let lat = self.p.latency;
                let shown = if self.frames >= lat {
                    ((self.frames - lat) % self.ring.len() as u64) as usize
                } else {
                    0
                };
                let shown = if self.ring[shown].filled { shown } else { s };
                img.data.copy_from_slice(&self.ring[shown].data);
                Some(shown)
            }
        };
        img.frame += 1;
        self.frames += 1;
        let (truth, vis) = match shown {
            None => (&self.truth, &self.vis),
            Some(s) => (&self.ring[s].truth, &self.ring[s].visible),
        };
        out.set(self.feature_true, truth);
        for (o, &v) in out.vector(self.visible).iter_mut().zip(vis) {
            *o = if v { 1.0 } else { 0.0 };
        }
    }
}
