//! `software_camera`: renders an 8-bit grey image of the target card posed by the plant.
//!
//! The card is a square of side `card_size` (m) in the target body's x-y plane, centred on the
//! target point P (like `ideal_camera`'s patch). It carries a black dot of radius `dot_radius` at
//! P on a white disc of radius `ring_radius` (so the dot tracker sees only dot and white), and a
//! seeded texture of smoothed random grey cells around it (corners for Lucas–Kanade). The
//! background is uniform grey.
//!
//! Each pixel `(c, r)` is sampled at its centre, centred coordinates `(c − W/2, r − H/2)` (see
//! the crate docs), inverse-mapped through the plane homography to card coordinates; the texture
//! is sampled bilinearly, the dot and the card edge are anti-aliased analytically (coverage of a
//! one-pixel-wide ramp), so sub-pixel motion changes the grey levels continuously. Only the card's
//! bounding box is rendered, and only the previous frame's box is cleared.
//!
//! Optional: sensor noise (seeded, approximately Gaussian, σ in grey levels, applied inside the
//! rendered box), a blur (binomial [1 2 1]/4 passes), an exposure gain, a latency in frames, an
//! occlusion time window (the dot is hidden) and dropped frames (no new frame is produced: the
//! previous image and its frame number are held).

use nalgebra::{Matrix3, Vector3};
use servoflow_core::block::ImageKind;
use servoflow_core::limits::{MAX_HISTORY, MAX_IMAGE_SIDE};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, Image, In, Inputs, Out, Outputs, Port, Ports,
    Setup, Tick,
};

use crate::geometry::card_homography;
use crate::rng::Rng;

servoflow_core::params! {
    /// Parameters of [`SoftwareCamera`].
    pub struct Params {
        /// focal length λ (principal point at the image centre W/2, H/2)
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// image width W
        width: u64 = 640, unit = "px", min = 16.0, max = MAX_IMAGE_SIDE as f64;
        /// image height H
        height: u64 = 480, unit = "px", min = 16.0, max = MAX_IMAGE_SIDE as f64;
        /// side of the square target card (in the target's x-y plane, centred on P)
        card_size: f64 = 0.12, unit = "m", gt = 0.0;
        /// radius of the black dot at P
        dot_radius: f64 = 0.006, unit = "m", gt = 0.0;
        /// radius of the white disc around the dot (no texture inside)
        ring_radius: f64 = 0.016, unit = "m", gt = 0.0;
        /// texture cells per card side (seeded grey levels, smoothed)
        texture_cells: u64 = 12, min = 1.0, max = TEX_N as f64;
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
        /// [t0, t1]: the dot is hidden for t0 ≤ t < t1; empty = never
        occlusion: Vec<f64> = Vec::new(), unit = "s", max_len = 2;
        /// times of frames that are dropped (no new frame; the previous one is held)
        drop_frames: Vec<f64> = Vec::new(), unit = "s", max_len = MAX_HISTORY as usize;
    }
}

/// Most frames of latency: each frame of latency keeps one W×H image (at most 64 of them).
pub const MAX_LATENCY_FRAMES: u64 = 64;

const TEX_N: usize = 128;
const WHITE: f32 = 0.94;
const BLACK: f32 = 0.06;

/// One rendered frame buffer with its bookkeeping (the output image itself when latency = 0).
struct Slot {
    data: Vec<u8>,
    bbox: Option<[usize; 4]>,
    truth: [f64; 2],
    visible: bool,
    filled: bool,
}

/// The software camera as a block.
pub struct SoftwareCamera {
    p: Params,
    w: usize,
    h: usize,
    tex: Vec<f32>,
    scratch: Vec<f32>,
    row_tmp: Vec<f32>,
    ring: Vec<Slot>,
    out_bbox: Option<[usize; 4]>,
    out_filled: bool,
    frames: u64,
    last_truth: [f64; 2],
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
        "Software camera: renders an 8-bit grey W×H image of a planar card posed by the target body (black dot at the target \
         point P on a white disc, seeded smoothed-cell texture, uniform background) by inverse-mapping each pixel centre through \
         the plane homography; bilinear texture, anti-aliased dot and edge; only the card's bounding box is redrawn. Optional \
         sensor noise, blur, exposure, latency (frames), occlusion window, dropped frames. Frame period = the block's sample_period.",
        SoftwareCamera::new,
    )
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
        let both: [&dyn servoflow_core::block::AnyInput; 2] = [&camera_pose, &target_pose];
        let image = ports.output(
            Port::image("image", w, h, "rendered 8-bit grey image"),
            &both,
        );
        let feature_true = ports.output(
            Port::vector(
                "feature_true",
                2,
                "true projection λ(X/Z, Y/Z) of P in the frame shown (centred px); held on non-finite input or Z = 0",
            ),
            &both,
        );
        let visible = ports.output(
            Port::scalar(
                "visible",
                "1 when P is in front of the camera, inside the image and not occluded",
            ),
            &both,
        );
        Ok(SoftwareCamera {
            w,
            h,
            tex: Vec::new(),
            scratch: Vec::new(),
            row_tmp: Vec::new(),
            ring: Vec::new(),
            out_bbox: None,
            out_filled: false,
            frames: 0,
            last_truth: [0.0; 2],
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

    /// Renders the card (homography `hm`) into `buf`, clearing `old` first; returns the new box.
    fn render(
        &mut self,
        hm: Option<&Matrix3<f64>>,
        occluded: bool,
        buf_sel: Option<usize>,
        out: &mut [u8],
    ) -> Option<[usize; 4]> {
        let (w, h) = (self.w, self.h);
        let bg = (self.p.background * self.p.exposure)
            .round()
            .clamp(0.0, 255.0) as u8;
        let (old, filled) = match buf_sel {
            Some(s) => (self.ring[s].bbox, self.ring[s].filled),
            None => (self.out_bbox, self.out_filled),
        };
        let buf: &mut [u8] = match buf_sel {
            Some(s) => &mut self.ring[s].data,
            None => out,
        };
        if !filled {
            buf.fill(bg);
        } else if let Some([x0, y0, x1, y1]) = old {
            for r in y0..y1 {
                buf[r * w + x0..r * w + x1].fill(bg);
            }
        }
        let hm = hm?;
        // Bounding box of the card's corners.
        let half = 0.5 * self.p.card_size;
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for (a, b) in [(-half, -half), (half, -half), (half, half), (-half, half)] {
            let q = hm * Vector3::new(a, b, 1.0);
            if q.z.is_nan() || q.z <= 1e-3 {
                return None;
            }
            let f = [q.x / q.z, q.y / q.z];
            for i in 0..2 {
                lo[i] = lo[i].min(f[i]);
                hi[i] = hi[i].max(f[i]);
            }
        }
        let m = 2.0 + self.blur_passes as f64;
        let cx = 0.5 * w as f64;
        let cy = 0.5 * h as f64;
        let x0 = (lo[0] + cx - m).floor().max(0.0);
        let y0 = (lo[1] + cy - m).floor().max(0.0);
        let x1 = (hi[0] + cx + m).ceil().min(w as f64);
        let y1 = (hi[1] + cy + m).ceil().min(h as f64);
        if !(x1 > x0 && y1 > y0) {
            return None;
        }
        let (x0, y0, x1, y1) = (x0 as usize, y0 as usize, x1 as usize, y1 as usize);
        let bw = x1 - x0;
        let hinv = hm.try_inverse()?;
        // Pixels per metre on the card, near P (the anti-aliasing ramp is one pixel wide).
        let s = (self.p.focal_px / hm[(2, 2)].max(1e-6)) as f32;
        let (rdot, rring) = (self.p.dot_radius as f32, self.p.ring_radius as f32);
        let rring2 = rring * rring;
        let half_f = half as f32;
        let tex_scale = TEX_N as f32 / self.p.card_size as f32;
        let bgf = (self.p.background / 255.0) as f32;
        let n = TEX_N;
        for r in y0..y1 {
            let v = r as f64 - cy;
            let u0 = x0 as f64 - cx;
            let mut qx = hinv[(0, 0)] * u0 + hinv[(0, 1)] * v + hinv[(0, 2)];
            let mut qy = hinv[(1, 0)] * u0 + hinv[(1, 1)] * v + hinv[(1, 2)];
            let mut qz = hinv[(2, 0)] * u0 + hinv[(2, 1)] * v + hinv[(2, 2)];
            let row = &mut self.scratch[(r - y0) * bw..(r - y0 + 1) * bw];
            for px in row.iter_mut() {
                let iz = 1.0 / qz;
                let a = (qx * iz) as f32;
                let b = (qy * iz) as f32;
                qx += hinv[(0, 0)];
                qy += hinv[(1, 0)];
                qz += hinv[(2, 0)];
                let edge = (a.abs().max(b.abs()) - half_f) * s;
                if edge >= 0.5 {
                    *px = bgf;
                    continue;
                }
                let r2 = a * a + b * b;
                let alb = if r2 < rring2 {
                    if occluded {
                        WHITE
                    } else {
                        let cov = (0.5 - (r2.sqrt() - rdot) * s).clamp(0.0, 1.0);
                        WHITE + (BLACK - WHITE) * cov
                    }
                } else {
                    let tu = ((a + half_f) * tex_scale - 0.5).clamp(0.0, (n - 1) as f32 - 1e-3);
                    let tv = ((b + half_f) * tex_scale - 0.5).clamp(0.0, (n - 1) as f32 - 1e-3);
                    let (iu, iv) = (tu as usize, tv as usize);
                    let (fu, fv) = (tu - iu as f32, tv - iv as f32);
                    let i0 = iv * n + iu;
                    let t0 = self.tex[i0] + fu * (self.tex[i0 + 1] - self.tex[i0]);
                    let t1 = self.tex[i0 + n] + fu * (self.tex[i0 + n + 1] - self.tex[i0 + n]);
                    t0 + fv * (t1 - t0)
                };
                *px = if edge > -0.5 {
                    let c = 0.5 - edge;
                    bgf + c * (alb - bgf)
                } else {
                    alb
                };
            }
        }
        let bh = y1 - y0;
        for _ in 0..self.blur_passes {
            binomial_pass(&mut self.scratch[..bw * bh], bw, bh, &mut self.row_tmp);
        }
        let gain = (255.0 * self.p.exposure) as f32;
        let sigma = self.p.noise as f32;
        let buf: &mut [u8] = match buf_sel {
            Some(s) => &mut self.ring[s].data,
            None => out,
        };
        for r in 0..bh {
            let src = &self.scratch[r * bw..(r + 1) * bw];
            let dst = &mut buf[(r + y0) * w + x0..(r + y0) * w + x1];
            if sigma > 0.0 {
                for (d, &sv) in dst.iter_mut().zip(src) {
                    // Irwin–Hall(4) of 16-bit uniforms: mean 2, variance 4/12 → scaled to σ.
                    let z = self.rng.next_u64();
                    let sum =
                        (z & 0xffff) + ((z >> 16) & 0xffff) + ((z >> 32) & 0xffff) + (z >> 48);
                    let g = (sum as f32 / 65536.0 - 2.0) * 1.732_050_8;
                    *d = (sv * gain + sigma * g).round().clamp(0.0, 255.0) as u8;
                }
            } else {
                for (d, &sv) in dst.iter_mut().zip(src) {
                    *d = (sv * gain).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        Some([x0, y0, x1, y1])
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

impl Block for SoftwareCamera {
    fn ports(&self) -> &Ports {
        &self.ports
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
        self.ring = (0..slots)
            .map(|_| Slot {
                data: vec![0; self.w * self.h],
                bbox: None,
                truth: [f64::NAN; 2],
                visible: false,
                filled: false,
            })
            .collect();
        self.out_bbox = None;
        self.out_filled = false;
        self.frames = 0;
        self.last_truth = [0.0; 2];
        self.rendered_k = None;
        self.rng = Rng::new(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &dyn Inputs, out: &mut Outputs, ev: &mut Events) {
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
        let (hm, truth, in_view) = if finite {
            let hm = card_homography(cv, tv, self.p.focal_px);
            let z = hm[(2, 2)];
            let f = [hm[(0, 2)] / z, hm[(1, 2)] / z];
            let (hw, hh) = (0.5 * self.w as f64, 0.5 * self.h as f64);
            let inside =
                z > 0.0 && f[0] >= -hw && f[0] <= hw - 1.0 && f[1] >= -hh && f[1] <= hh - 1.0;
            let f = if z.abs() > 1e-9 { f } else { self.last_truth };
            (Some(hm), f, inside)
        } else {
            ev.raise(self.nonfinite_ev);
            (None, self.last_truth, false)
        };
        self.last_truth = truth;
        let visible = in_view && !occluded;
        if !visible {
            ev.raise(self.not_visible_ev);
        }
        let img = out.image(self.image);
        let slot = if self.ring.is_empty() {
            None
        } else {
            Some((self.frames % self.ring.len() as u64) as usize)
        };
        let bbox = self.render(hm.as_ref(), occluded, slot, &mut img.data);
        let (shown_truth, shown_visible) = match slot {
            None => {
                self.out_bbox = bbox;
                self.out_filled = true;
                (truth, visible)
            }
            Some(s) => {
                let sl = &mut self.ring[s];
                sl.bbox = bbox;
                sl.filled = true;
                sl.truth = truth;
                sl.visible = visible;
                let lat = self.p.latency;
                let shown = if self.frames >= lat {
                    ((self.frames - lat) % self.ring.len() as u64) as usize
                } else {
                    0
                };
                let sh = &self.ring[shown];
                if sh.filled {
                    img.data.copy_from_slice(&sh.data);
                } else {
                    img.data.copy_from_slice(&self.ring[s].data);
                }
                let sh = &self.ring[if sh.filled { shown } else { s }];
                (sh.truth, sh.visible)
            }
        };
        bump(img);
        self.frames += 1;
        out.set(self.feature_true, &shown_truth);
        out.set_scalar(self.visible, if shown_visible { 1.0 } else { 0.0 });
    }
}

fn bump(img: &mut Image) {
    img.frame += 1;
}
