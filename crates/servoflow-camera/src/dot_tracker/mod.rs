//! `dot_tracker`: sub-pixel centroid of a dark dot in a tracking window that follows it (in the
//! manner of ViSP's `vpDot2`), with loss detection and re-acquisition.
//!
//! Per new frame (a change of the image's frame number; held frames are ignored):
//! 1. the centroid of the pixels darker than `threshold` within 2ρ of the previous centroid gives a
//!    coarse centre; the window is the disc of radius `ρ = window_factor·R̂ + 2` px around it (R̂ the
//!    dot radius from the previous area), re-centred once on the refined centroid;
//! 2. the white level `W` is the mean grey of the window's rim, and each pixel weighs `W − I`
//!    (signed, unclipped, so zero-mean noise does not bias it); the centroid is
//!    `Σ (W − I)·x / Σ (W − I)` over the window, in pixel-centre coordinates, and the area
//!    `Σ (W − I)/(W − I_min)` px² gives R̂;
//! 3. loss: no pixel darker than `threshold` (`dot_not_found`), an area below `min_area_px`
//!    (`dot_too_small`), or a dark pixel on the image border or still on the window rim after one
//!    doubling of the window (`dot_at_border`). While lost, every frame is searched (a 2-px grid
//!    over the whole image) for dark pixels, and tracking resumes on their centroid
//!    (`dot_reacquired`, not raised for the first acquisition).
//!
//! Output `feature` is centred px (`f = (x − W/2, y − H/2)`, see the crate docs), held while lost.

use servoflow_core::block::ImageKind;
use servoflow_core::limits::MAX_IMAGE_SIDE;
use servoflow_core::{
    Block, BlockType, Event, Events, Image, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::rng::Rng;

servoflow_core::params! {
    /// Parameters of [`DotTracker`].
    pub struct Params {
        /// image width W
        width: u64 = 640, unit = "px", min = 4.0, max = MAX_IMAGE_SIDE as f64;
        /// image height H
        height: u64 = 480, unit = "px", min = 4.0, max = MAX_IMAGE_SIDE as f64;
        /// pixels darker than this belong to the dot
        threshold: f64 = 60.0, unit = "grey";
        /// smaller dots are lost (too small)
        min_area_px: f64 = 6.0, unit = "px²", min = 0.0;
        /// window radius over dot radius (keep it inside the white disc)
        window_factor: f64 = 1.6, gt = 1.0;
        /// larger dark blobs are not a dot
        max_radius_px: f64 = 80.0, unit = "px", gt = 0.0;
        /// σ of extra Gaussian noise on the output feature (seeded)
        noise_px: f64 = 0.0, unit = "px", min = 0.0;
    }
}

/// The events of [`DotTracker`].
struct DotEvents {
    lost: Event,
    not_found: Event,
    too_small: Event,
    at_border: Event,
    reacquired: Event,
}

enum Measure {
    Ok { x: f64, y: f64, radius: f64 },
    NotFound,
    TooSmall,
    Border,
}

/// The dot tracker as a block.
pub struct DotTracker {
    p: Params,
    w: usize,
    h: usize,
    tracking: bool,
    ever_tracked: bool,
    pos: [f64; 2],
    radius: f64,
    feature: [f64; 2],
    visible: bool,
    last_frame: Option<u64>,
    done_k: Option<u64>,
    rng: Rng,
    ports: Ports,
    image: In<ImageKind>,
    feature_out: Out,
    visible_out: Out,
    evs: DotEvents,
}

/// The block type `dot_tracker`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "dot_tracker",
        "Dark-dot tracker (like ViSP vpDot2): sub-pixel weighted centroid (weight = rim white level − grey) in a circular \
         window that follows the dot; loss events (not found, too small, at the border) and a visible output; re-acquires \
         by a coarse full-image search. Output in centred px, held while lost.",
        |p: Params| Ok(DotTracker::new(p)),
    )
}

impl DotTracker {
    /// A tracker with the given params.
    pub fn new(p: Params) -> Self {
        let (w, h) = (p.width as usize, p.height as usize);
        let mut ports = Ports::new();
        let image = ports.input(Port::image("image", w, h, "8-bit grey image"));
        let feature_out = ports.output(
            Port::vector("feature", 2, "dot centroid f (centred px), held while lost"),
            &[&image],
        );
        let visible_out = ports.output(
            Port::scalar("visible", "1 while the dot is tracked"),
            &[&image],
        );
        DotTracker {
            w,
            h,
            tracking: false,
            ever_tracked: false,
            pos: [0.0; 2],
            radius: 4.0,
            feature: [0.0; 2],
            visible: false,
            last_frame: None,
            done_k: None,
            rng: Rng::new(0),
            evs: DotEvents {
                lost: ports.event("dot_lost"),
                not_found: ports.event("dot_not_found"),
                too_small: ports.event("dot_too_small"),
                at_border: ports.event("dot_at_border"),
                reacquired: ports.event("dot_reacquired"),
            },
            image,
            feature_out,
            visible_out,
            ports,
            p,
        }
    }

    /// Weighted centroid in the disc of radius `rho` around `(cx, cy)` (pixel-centre coordinates).
    fn measure(&self, img: &Image, cx: f64, cy: f64, rho: f64) -> (Measure, bool) {
        let (w, h) = (self.w as i64, self.h as i64);
        let d = &img.data;
        let x0 = ((cx - rho).floor() as i64).max(0);
        let x1 = ((cx + rho).ceil() as i64).min(w - 1);
        let y0 = ((cy - rho).floor() as i64).max(0);
        let y1 = ((cy + rho).ceil() as i64).min(h - 1);
        if x1 < x0 || y1 < y0 {
            return (Measure::NotFound, false);
        }
        let rho2 = rho * rho;
        let rim2 = (rho - 1.5).max(0.0).powi(2);
        let thr = self.p.threshold;
        let (mut rim_sum, mut rim_n, mut dark, mut min_i) = (0.0, 0u32, 0u32, 255.0f64);
        let mut dark_on_rim = false;
        let mut dark_on_edge = false;
        for y in y0..=y1 {
            let dy = y as f64 - cy;
            let row = &d[(y * w) as usize..((y + 1) * w) as usize];
            for x in x0..=x1 {
                let dx = x as f64 - cx;
                let r2 = dx * dx + dy * dy;
                if r2 > rho2 {
                    continue;
                }
                let i = row[x as usize] as f64;
                if i < thr {
                    dark += 1;
                    if r2 >= rim2 {
                        dark_on_rim = true;
                    }
                    if x == 0 || y == 0 || x == w - 1 || y == h - 1 {
                        dark_on_edge = true;
                    }
                } else if r2 >= rim2 {
                    rim_sum += i;
                    rim_n += 1;
                }
                min_i = min_i.min(i);
            }
        }
        if dark == 0 {
            return (Measure::NotFound, false);
        }
        if dark_on_edge {
            return (Measure::Border, false);
        }
        if dark_on_rim || rim_n == 0 {
            return (Measure::Border, true);
        }
        let white = rim_sum / rim_n as f64;
        let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for y in y0..=y1 {
            let dy = y as f64 - cy;
            let row = &d[(y * w) as usize..((y + 1) * w) as usize];
            for x in x0..=x1 {
                let dx = x as f64 - cx;
                if dx * dx + dy * dy > rho2 {
                    continue;
                }
                let wgt = white - row[x as usize] as f64;
                s += wgt;
                sx += wgt * dx;
                sy += wgt * dy;
            }
        }
        let contrast = white - min_i;
        if !(s > 0.0 && contrast > 0.0) {
            return (Measure::NotFound, false);
        }
        let area = s / contrast;
        if area < self.p.min_area_px {
            return (Measure::TooSmall, false);
        }
        let radius = (area / std::f64::consts::PI).sqrt();
        if radius > self.p.max_radius_px {
            return (Measure::NotFound, false);
        }
        (
            Measure::Ok {
                x: cx + sx / s,
                y: cy + sy / s,
                radius,
            },
            false,
        )
    }

    /// Tracks around `(cx, cy)` with window radius `rho`, doubling it once if the dot reaches the rim.
    /// Then re-centres the window on the centroid found (once, if it moved by more than 0.05 px), so
    /// a fast dot does not bring the texture beyond the white disc into the window.
    fn track(&self, img: &Image, cx: f64, cy: f64, rho: f64) -> Measure {
        let (mut m, grow) = self.measure(img, cx, cy, rho);
        if grow {
            let (m2, grow2) = self.measure(img, cx, cy, 2.0 * rho);
            if grow2 {
                return Measure::Border;
            }
            m = m2;
        }
        if let Measure::Ok { x, y, radius } = m {
            if (x - cx).hypot(y - cy) > 0.05 {
                let rho2 = self.p.window_factor * radius + 2.0;
                if let (m3 @ Measure::Ok { .. }, false) = self.measure(img, x, y, rho2) {
                    return m3;
                }
            }
        }
        m
    }

    /// Centroid of the pixels darker than `threshold` in the square of half-size `r` around `(cx, cy)`.
    fn dark_centroid(&self, img: &Image, cx: f64, cy: f64, r: f64) -> Option<[f64; 2]> {
        let (w, h) = (self.w as i64, self.h as i64);
        let x0 = ((cx - r).floor() as i64).max(0);
        let x1 = ((cx + r).ceil() as i64).min(w - 1);
        let y0 = ((cy - r).floor() as i64).max(0);
        let y1 = ((cy + r).ceil() as i64).min(h - 1);
        let thr = self.p.threshold;
        let (mut n, mut sx, mut sy) = (0u64, 0i64, 0i64);
        for y in y0..=y1 {
            let row = &img.data[(y * w) as usize..((y + 1) * w) as usize];
            for x in x0..=x1 {
                if (row[x as usize] as f64) < thr {
                    n += 1;
                    sx += x;
                    sy += y;
                }
            }
        }
        (n > 0).then(|| [sx as f64 / n as f64, sy as f64 / n as f64])
    }

    /// Coarse search (every second pixel and row) for dark pixels: their centroid and count.
    fn search(&self, img: &Image) -> Option<([f64; 2], f64)> {
        let thr = self.p.threshold as u8;
        let (mut n, mut sx, mut sy) = (0u64, 0u64, 0u64);
        for y in (0..self.h).step_by(2) {
            let row = &img.data[y * self.w..(y + 1) * self.w];
            for x in (0..self.w).step_by(2) {
                if row[x] < thr {
                    n += 1;
                    sx += x as u64;
                    sy += y as u64;
                }
            }
        }
        if n == 0 {
            return None;
        }
        let c = [sx as f64 / n as f64, sy as f64 / n as f64];
        Some((c, (4 * n) as f64))
    }

    fn process(&mut self, img: &Image, ev: &mut Events) {
        let rho = self.p.window_factor * self.radius + 2.0;
        let result = if self.tracking {
            // Coarse centre first (the dark pixels within 2ρ), so a dot that moved far within one
            // frame does not bring the texture into the fine window.
            match self.dark_centroid(img, self.pos[0], self.pos[1], 2.0 * rho) {
                Some(c) => self.track(img, c[0], c[1], rho),
                None => Measure::NotFound,
            }
        } else {
            match self.search(img) {
                None => Measure::NotFound,
                Some((c, area)) => {
                    let r = (area / std::f64::consts::PI).sqrt();
                    let rho0 = self.p.window_factor * r + 3.0;
                    match self.track(img, c[0], c[1], rho0) {
                        // Refine once more around the found centroid.
                        Measure::Ok { x, y, radius } => {
                            self.track(img, x, y, self.p.window_factor * radius + 2.0)
                        }
                        other => other,
                    }
                }
            }
        };
        match result {
            Measure::Ok { x, y, radius } => {
                if !self.tracking && self.ever_tracked {
                    ev.raise(self.evs.reacquired);
                }
                self.tracking = true;
                self.ever_tracked = true;
                self.visible = true;
                self.pos = [x, y];
                self.radius = radius;
                let mut f = [x - 0.5 * self.w as f64, y - 0.5 * self.h as f64];
                if self.p.noise_px > 0.0 {
                    f[0] += self.p.noise_px * self.rng.gauss();
                    f[1] += self.p.noise_px * self.rng.gauss();
                }
                self.feature = f;
            }
            other => {
                self.tracking = false;
                self.visible = false;
                ev.raise(match other {
                    Measure::TooSmall => self.evs.too_small,
                    Measure::Border => self.evs.at_border,
                    _ => self.evs.not_found,
                });
            }
        }
    }
}

impl Block for DotTracker {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.tracking = false;
        self.ever_tracked = false;
        self.visible = false;
        self.radius = 4.0;
        self.feature = [0.0; 2];
        self.last_frame = None;
        self.done_k = None;
        self.rng = Rng::new(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &dyn Inputs, out: &mut Outputs, ev: &mut Events) {
        if self.done_k != Some(tick.k) {
            self.done_k = Some(tick.k);
            let img = inp.image(self.image);
            if img.data.len() == self.w * self.h && self.last_frame != Some(img.frame) {
                self.last_frame = Some(img.frame);
                self.process(img, ev);
            }
            if !self.visible {
                ev.raise(self.evs.lost);
            }
        }
        out.set(self.feature_out, &self.feature);
        out.set_scalar(self.visible_out, if self.visible { 1.0 } else { 0.0 });
    }
}
