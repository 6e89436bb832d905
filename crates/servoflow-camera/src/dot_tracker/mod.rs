//! `dot_tracker`: sub-pixel centroids of N dark dots, each in a tracking window that follows it
//! (in the manner of ViSP's `vpDot2`), with identities kept in the order of the desired features,
//! loss detection and re-acquisition.
//!
//! Per new frame (a change of the image's frame number; held frames are ignored), for each dot:
//! 1. the centroid of the pixels darker than `threshold` within 2ρ of the previous centroid gives a
//!    coarse centre; the window is the disc of radius `ρ = window_factor·R̂ + 2` px around it (R̂ the
//!    dot radius from the previous area), re-centred once on the refined centroid;
//! 2. the white level `W` is the mean grey of the window's rim, and each pixel weighs `W − I`
//!    (signed, unclipped, so zero-mean noise does not bias it); the centroid is
//!    `Σ (W − I)·x / Σ (W − I)` over the window, in pixel-centre coordinates, and the area
//!    `Σ (W − I)/(W − I_min)` px² gives R̂;
//! 3. loss: no pixel darker than `threshold` (`dot_not_found`), an area below `min_area_px`
//!    (`dot_too_small`), or a dark pixel on the image border or still on the window rim after one
//!    doubling of the window (`dot_at_border`).
//!
//! One dot (`dots = 1`, the default): while lost, every frame is searched (a 2-px grid over the
//! whole image) for dark pixels, and tracking resumes on their centroid (`dot_reacquired`, not
//! raised for the first acquisition). N dots: the identities, the prediction of lost dots and the
//! re-acquisition are described in [`multi`]; two tracks on one blob raise `dot_merged`.
//! `dot_lost` counts the frames in which any dot is not tracked; `visible[i]` says which.
//!
//! Output `feature` is centred px (`f = (x − W/2, y − H/2)`, see the crate docs), 2N values in the
//! order of the desired features, each dot's held while it is lost.

mod detect;
pub mod multi;

use servoflow_core::block::{AnyInput, ImageKind};
use servoflow_core::limits::{MAX_IMAGE_SIDE, MAX_POINTS};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, Image, In, Inputs, Out, Outputs, Port, Ports,
    Setup, Tick,
};

use crate::rng::Rng;
use detect::{Detector, Measure};
use multi::Multi;

servoflow_core::params! {
    /// Parameters of [`DotTracker`].
    pub struct Params {
        /// image width W
        width: u64 = 640, unit = "px", min = 4.0, max = MAX_IMAGE_SIDE as f64;
        /// image height H
        height: u64 = 480, unit = "px", min = 4.0, max = MAX_IMAGE_SIDE as f64;
        /// number N of dots tracked (the feature has 2N values)
        dots: u64 = 1, min = 1.0, max = MAX_POINTS as f64;
        /// N ≥ 2: initial guess of each dot [u, v] (centred px), in the order of the desired features; [] = the `guess` input
        initial: Vec<Vec<f64>> = Vec::new(), unit = "px", max_len = MAX_POINTS;
        /// N ≥ 2: a lost dot is re-acquired only on a blob this close to its predicted position
        reacquire_px: f64 = 40.0, unit = "px", gt = 0.0;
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
    merged: Event,
}

/// The single dot's track (N = 1; image px).
struct One {
    tracking: bool,
    ever: bool,
    pos: [f64; 2],
    radius: f64,
}

/// The dot tracker as a block.
pub struct DotTracker {
    p: Params,
    w: usize,
    h: usize,
    det: Detector,
    one: One,
    /// The N-dot state (N ≥ 2).
    multi: Option<Multi>,
    /// The initial guess in image px (2N; from `initial` or the `guess` input).
    guess: Vec<f64>,
    feature: Vec<f64>,
    visible: Vec<bool>,
    last_frame: Option<u64>,
    done_k: Option<u64>,
    rng: Rng,
    ports: Ports,
    image: In<ImageKind>,
    guess_in: In,
    feature_out: Out,
    visible_out: Out,
    evs: DotEvents,
}

/// The block type `dot_tracker`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "dot_tracker",
        "Dark-dot tracker (like ViSP vpDot2) for N dots: sub-pixel weighted centroid (weight = rim white level − grey) in a \
         circular window that follows each dot; identities in the order of the desired features (fixed at the first \
         acquisition by nearest-neighbour to the `initial` guess or the `guess` input); loss events (not found, too small, \
         at the border, merged), per-dot visibility; re-acquires lost dots from a full-image blob search near their \
         position predicted from the tracked dots' motion. Output in centred px, each dot held while lost.",
        DotTracker::new,
    )
}

impl DotTracker {
    /// A tracker with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let n = p.dots as usize;
        if !p.initial.is_empty() && p.initial.len() != n {
            return Err(BuildError::param(
                "initial",
                format!(
                    "must hold one [u, v] per dot: dots = {n}, got {} rows",
                    p.initial.len()
                ),
            ));
        }
        if let Some((i, r)) = p.initial.iter().enumerate().find(|(_, r)| r.len() != 2) {
            return Err(BuildError::param(
                "initial",
                format!(
                    "row {i} must be [u, v] (centred px), got {} numbers",
                    r.len()
                ),
            ));
        }
        let (w, h) = (p.width as usize, p.height as usize);
        let mut ports = Ports::new();
        let image = ports.input(Port::image("image", w, h, "8-bit grey image"));
        let guess_in = ports.input(
            Port::vector(
                "guess",
                2 * n,
                "N ≥ 2 without `initial`: initial guess of the dots (centred px, 2N, in the order of the desired \
                 features), read on the first frame only",
            )
            .optional(),
        );
        let deps: [&dyn AnyInput; 2] = [&image, &guess_in];
        let feature_out = ports.output(
            Port::vector(
                "feature",
                2 * n,
                "dot centroids f (centred px, 2N, in the order of the desired features), each held while lost",
            ),
            &deps,
        );
        let visible_out = ports.output(
            Port::vector("visible", n, "per dot: 1 while it is tracked"),
            &deps,
        );
        let det = Detector {
            w,
            h,
            threshold: p.threshold,
            min_area_px: p.min_area_px,
            window_factor: p.window_factor,
            max_radius_px: p.max_radius_px,
        };
        Ok(DotTracker {
            w,
            h,
            det,
            one: One {
                tracking: false,
                ever: false,
                pos: [0.0; 2],
                radius: 4.0,
            },
            multi: None,
            guess: vec![0.0; 2 * n],
            feature: vec![0.0; 2 * n],
            visible: vec![false; n],
            last_frame: None,
            done_k: None,
            rng: Rng::new(0),
            evs: DotEvents {
                lost: ports.event("dot_lost"),
                not_found: ports.event("dot_not_found"),
                too_small: ports.event("dot_too_small"),
                at_border: ports.event("dot_at_border"),
                reacquired: ports.event("dot_reacquired"),
                merged: ports.event("dot_merged"),
            },
            image,
            guess_in,
            feature_out,
            visible_out,
            ports,
            p,
        })
    }

    /// One new frame, N ≥ 2 dots.
    fn process_multi(&mut self, img: &Image, guess: &[f64], ev: &mut Events) {
        let (cx, cy) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        if self.p.initial.is_empty() {
            for (g, (i, &x)) in self.guess.iter_mut().zip(guess.iter().enumerate()) {
                *g = x + if i % 2 == 0 { cx } else { cy };
            }
        }
        let Some(m) = self.multi.as_mut() else {
            return;
        };
        m.process(
            &self.det,
            img,
            &self.guess,
            self.p.reacquire_px,
            &self.evs,
            ev,
        );
        for (i, t) in m.tracks.iter().enumerate() {
            self.visible[i] = t.tracking;
            if t.tracking {
                let mut f = [t.pos[0] - cx, t.pos[1] - cy];
                if self.p.noise_px > 0.0 {
                    f[0] += self.p.noise_px * self.rng.gauss();
                    f[1] += self.p.noise_px * self.rng.gauss();
                }
                self.feature[2 * i..2 * i + 2].copy_from_slice(&f);
            }
        }
    }

    /// One new frame, single dot (N = 1).
    fn process_one(&mut self, img: &Image, ev: &mut Events) {
        let rho = self.p.window_factor * self.one.radius + 2.0;
        let result = if self.one.tracking {
            // Coarse centre first (the dark pixels within 2ρ), so a dot that moved far within one
            // frame does not bring the texture into the fine window.
            match self
                .det
                .dark_centroid(img, self.one.pos[0], self.one.pos[1], 2.0 * rho)
            {
                Some(c) => self.det.track(img, c[0], c[1], rho),
                None => Measure::NotFound,
            }
        } else {
            match self.det.search(img) {
                None => Measure::NotFound,
                Some((c, area)) => {
                    let r = (area / std::f64::consts::PI).sqrt();
                    let rho0 = self.p.window_factor * r + 3.0;
                    match self.det.track(img, c[0], c[1], rho0) {
                        // Refine once more around the found centroid.
                        Measure::Ok { x, y, radius } => {
                            self.det
                                .track(img, x, y, self.p.window_factor * radius + 2.0)
                        }
                        other => other,
                    }
                }
            }
        };
        match result {
            Measure::Ok { x, y, radius } => {
                if !self.one.tracking && self.one.ever {
                    ev.raise(self.evs.reacquired);
                }
                self.one.tracking = true;
                self.one.ever = true;
                self.visible[0] = true;
                self.one.pos = [x, y];
                self.one.radius = radius;
                let mut f = [x - 0.5 * self.w as f64, y - 0.5 * self.h as f64];
                if self.p.noise_px > 0.0 {
                    f[0] += self.p.noise_px * self.rng.gauss();
                    f[1] += self.p.noise_px * self.rng.gauss();
                }
                self.feature.copy_from_slice(&f);
            }
            other => {
                self.one.tracking = false;
                self.visible[0] = false;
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
    fn buffer_bytes(&self) -> u64 {
        // Several dots: the blob search's grid of 2-px samples (a flag and a u32 stack slot each).
        let grid = (self.w as u64).div_ceil(2) * (self.h as u64).div_ceil(2);
        if self.p.dots >= 2 {
            5 * grid
        } else {
            0
        }
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = self.p.dots as usize;
        if n >= 2 && self.p.initial.is_empty() && !setup.is_connected(self.guess_in) {
            return Err(format!(
                "dot_tracker with dots = {n} needs the initial association of its dots: set `initial` \
                 (N rows [u, v], centred px, in the order of the desired features) or wire its `guess` input"
            ));
        }
        let (cx, cy) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        for (i, r) in self.p.initial.iter().enumerate() {
            self.guess[2 * i] = r[0] + cx;
            self.guess[2 * i + 1] = r[1] + cy;
        }
        self.one = One {
            tracking: false,
            ever: false,
            pos: [0.0; 2],
            radius: 4.0,
        };
        self.multi = (n >= 2).then(|| Multi::new(n, self.w, self.h));
        self.visible.fill(false);
        self.feature.fill(0.0);
        self.last_frame = None;
        self.done_k = None;
        self.rng = Rng::new(setup.seed);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        if self.done_k != Some(tick.k) {
            self.done_k = Some(tick.k);
            let img = inp.image(self.image);
            if img.data.len() == self.w * self.h && self.last_frame != Some(img.frame) {
                self.last_frame = Some(img.frame);
                if self.multi.is_some() {
                    self.process_multi(img, inp.vector(self.guess_in), ev);
                } else {
                    self.process_one(img, ev);
                }
            }
            if self.visible.iter().any(|v| !v) {
                ev.raise(self.evs.lost);
            }
        }
        out.set(self.feature_out, &self.feature);
        for (o, &v) in out.vector(self.visible_out).iter_mut().zip(&self.visible) {
            *o = if v { 1.0 } else { 0.0 };
        }
    }
}
