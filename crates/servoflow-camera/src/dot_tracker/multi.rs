//! N dots with identities: each dot tracked in its own window, lost dots predicted from the motion
//! of the tracked ones and re-acquired from a full-image blob search.
//!
//! Identity i is the i-th desired feature. It is fixed once, at the first acquisition, by
//! nearest-neighbour association to the initial guess (the `initial` param or the `guess` input,
//! in the order of the desired features: the programmatic equivalent of clicking the dots in
//! ViSP's image-tracking tutorial). From then on each dot is followed by its own window, so the
//! identity is kept frame to frame without any association. A lost dot keeps a predicted position:
//! its last position moved every frame by the motion of the dots still tracked (an affine fit with
//! three or more of them, their mean translation with one or two). It is re-acquired on a blob that
//! no tracked dot claims, within `reacquire_px` of that prediction (greedy: the closest
//! (dot, blob) pair first). When every dot is lost and the search finds exactly N blobs, the
//! predictions are first shifted onto the blobs' centroid (the card moved while nothing was
//! tracked).

use servoflow_core::{Events, Image};

use super::detect::{BlobSearch, Detector, Measure, MAX_BLOBS};
use super::DotEvents;

/// One dot's track (image px, pixel-centre coordinates).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Track {
    /// Tracked in the current frame.
    pub(super) tracking: bool,
    /// Acquired at least once.
    ever: bool,
    /// Centroid (image px).
    pub(super) pos: [f64; 2],
    /// Dot radius estimate (px).
    radius: f64,
    /// Centroid in the previous frame (valid when `was` is true).
    prev: [f64; 2],
    /// Tracked in the previous frame.
    was: bool,
    /// Predicted position while lost (image px).
    pred: [f64; 2],
}

/// The state of the N-dot tracker.
pub(super) struct Multi {
    pub(super) tracks: Vec<Track>,
    search: BlobSearch,
    /// Refined candidate dots of the last search: centroid, radius, used.
    cands: Vec<([f64; 2], f64, bool)>,
    started: bool,
}

impl Multi {
    /// State for `n` dots in a `w` × `h` image.
    pub(super) fn new(n: usize, w: usize, h: usize) -> Self {
        Multi {
            tracks: vec![Track::default(); n],
            search: BlobSearch::new(w, h),
            cands: Vec::with_capacity(MAX_BLOBS),
            started: false,
        }
    }

    /// Processes one new frame. `guess` (image px, 2N) is the initial association, read on the
    /// first frame only; `gate` the re-acquisition radius (px).
    pub(super) fn process(
        &mut self,
        det: &Detector,
        img: &Image,
        guess: &[f64],
        gate: f64,
        evs: &DotEvents,
        ev: &mut Events,
    ) {
        let first = !self.started;
        if first {
            self.started = true;
            for (i, t) in self.tracks.iter_mut().enumerate() {
                t.pred = [guess[2 * i], guess[2 * i + 1]];
            }
        }
        for t in self.tracks.iter_mut() {
            t.was = t.tracking;
            t.prev = t.pos;
            if !t.tracking {
                continue;
            }
            let rho = det.window_factor * t.radius + 2.0;
            let m = match det.dark_centroid(img, t.pos[0], t.pos[1], 2.0 * rho) {
                Some(c) => det.track(img, c[0], c[1], rho),
                None => Measure::NotFound,
            };
            match m {
                Measure::Ok { x, y, radius } => {
                    t.pos = [x, y];
                    t.radius = radius;
                }
                other => {
                    t.tracking = false;
                    t.pred = t.pos;
                    ev.raise(match other {
                        Measure::TooSmall => evs.too_small,
                        Measure::Border => evs.at_border,
                        _ => evs.not_found,
                    });
                }
            }
        }
        self.drop_merged(evs, ev);
        self.predict();
        if self.tracks.iter().any(|t| !t.tracking) {
            self.reacquire(det, img, if first { f64::INFINITY } else { gate }, evs, ev);
        }
    }

    /// Two tracks on one blob (their centroids closer than the larger radius): the one that
    /// jumped further this frame loses it (`dot_merged`), so no identity is duplicated.
    fn drop_merged(&mut self, evs: &DotEvents, ev: &mut Events) {
        let n = self.tracks.len();
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (self.tracks[i], self.tracks[j]);
                if !(a.tracking && b.tracking) {
                    continue;
                }
                let d = dist(a.pos, b.pos);
                if d >= a.radius.max(b.radius) {
                    continue;
                }
                let k = if dist(a.pos, a.prev) > dist(b.pos, b.prev) {
                    i
                } else {
                    j
                };
                let t = &mut self.tracks[k];
                t.tracking = false;
                t.pos = t.prev;
                t.pred = t.prev;
                ev.raise(evs.merged);
            }
        }
    }

    /// Moves the lost dots' predictions with the tracked dots' motion since the last frame.
    fn predict(&mut self) {
        let pairs = || {
            self.tracks
                .iter()
                .filter(|t| t.was && t.tracking)
                .map(|t| (t.prev, t.pos))
        };
        let k = pairs().count();
        if k == 0 {
            return;
        }
        let mut map = Affine::translation(pairs());
        if k >= 3 {
            if let Some(a) = Affine::fit(pairs()) {
                map = a;
            }
        }
        for t in self.tracks.iter_mut().filter(|t| !t.tracking) {
            t.pred = map.apply(t.pred);
        }
    }

    /// Searches the image for blobs no tracked dot claims and gives them to the lost dots.
    fn reacquire(
        &mut self,
        det: &Detector,
        img: &Image,
        gate: f64,
        evs: &DotEvents,
        ev: &mut Events,
    ) {
        self.search.run(img, det.w, det.threshold);
        self.cands.clear();
        for b in &self.search.blobs {
            let claimed = self.tracks.iter().any(|t| {
                t.tracking && dist(t.pos, b.c) < 2.0 * (det.window_factor * t.radius + 2.0)
            });
            if claimed {
                continue;
            }
            let r = (b.area / std::f64::consts::PI).sqrt();
            if let Measure::Ok { x, y, radius } =
                det.track(img, b.c[0], b.c[1], det.window_factor * r + 3.0)
            {
                if let Measure::Ok { x, y, radius } =
                    det.track(img, x, y, det.window_factor * radius + 2.0)
                {
                    self.cands.push(([x, y], radius, false));
                }
            }
        }
        let lost = self.tracks.iter().filter(|t| !t.tracking).count();
        let mut shift = [0.0; 2];
        if lost == self.tracks.len() && self.cands.len() == lost && gate.is_finite() {
            let n = lost as f64;
            for (t, c) in self.tracks.iter().zip(&self.cands) {
                shift[0] += (c.0[0] - t.pred[0]) / n;
                shift[1] += (c.0[1] - t.pred[1]) / n;
            }
        }
        loop {
            let mut best: Option<(usize, usize, f64)> = None;
            for (i, t) in self.tracks.iter().enumerate().filter(|(_, t)| !t.tracking) {
                let p = [t.pred[0] + shift[0], t.pred[1] + shift[1]];
                for (c, cand) in self.cands.iter().enumerate().filter(|(_, c)| !c.2) {
                    let d = dist(p, cand.0);
                    if d <= gate && best.is_none_or(|b| d < b.2) {
                        best = Some((i, c, d));
                    }
                }
            }
            let Some((i, c, _)) = best else { break };
            let cand = &mut self.cands[c];
            cand.2 = true;
            let t = &mut self.tracks[i];
            if t.ever {
                ev.raise(evs.reacquired);
            }
            t.tracking = true;
            t.ever = true;
            t.pos = cand.0;
            t.radius = cand.1;
        }
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// An affine map of the image plane: `p' = A p + t` (rows `[a00, a01, t0]`, `[a10, a11, t1]`).
struct Affine([[f64; 3]; 2]);

impl Affine {
    /// The mean translation of the pairs `(from, to)` (at least one).
    fn translation(pairs: impl Iterator<Item = ([f64; 2], [f64; 2])>) -> Self {
        let (mut n, mut t) = (0.0, [0.0; 2]);
        for (a, b) in pairs {
            n += 1.0;
            t[0] += b[0] - a[0];
            t[1] += b[1] - a[1];
        }
        Affine([[1.0, 0.0, t[0] / n], [0.0, 1.0, t[1] / n]])
    }

    /// The least-squares affine map of the pairs (coordinates centred on the sources' mean, for
    /// conditioning); `None` when the sources are (nearly) collinear.
    fn fit(pairs: impl Iterator<Item = ([f64; 2], [f64; 2])> + Clone) -> Option<Self> {
        let n = pairs.clone().count() as f64;
        let (mut ma, mut mb) = ([0.0; 2], [0.0; 2]);
        for (a, b) in pairs.clone() {
            for i in 0..2 {
                ma[i] += a[i] / n;
                mb[i] += b[i] / n;
            }
        }
        // Normal equations of b − mb = A (a − ma): S = Σ d dᵀ, C = Σ e dᵀ.
        let (mut s, mut c) = ([[0.0; 2]; 2], [[0.0; 2]; 2]);
        for (a, b) in pairs {
            let d = [a[0] - ma[0], a[1] - ma[1]];
            let e = [b[0] - mb[0], b[1] - mb[1]];
            for i in 0..2 {
                for j in 0..2 {
                    s[i][j] += d[i] * d[j];
                    c[i][j] += e[i] * d[j];
                }
            }
        }
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let scale = s[0][0] + s[1][1];
        if det.is_nan() || det <= 1e-6 * scale * scale {
            return None;
        }
        let inv = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        let mut m = [[0.0; 3]; 2];
        for i in 0..2 {
            for j in 0..2 {
                m[i][j] = c[i][0] * inv[0][j] + c[i][1] * inv[1][j];
            }
            m[i][2] = mb[i] - m[i][0] * ma[0] - m[i][1] * ma[1];
        }
        Some(Affine(m))
    }

    fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let m = &self.0;
        [
            m[0][0] * p[0] + m[0][1] * p[1] + m[0][2],
            m[1][0] * p[0] + m[1][1] * p[1] + m[1][2],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::Affine;

    #[test]
    fn affine_fit_recovers_a_rotation_scale_and_shift() {
        let (c, s) = (0.3f64.cos() * 1.1, 0.3f64.sin() * 1.1);
        let src = [[10.0, 20.0], [200.0, 30.0], [50.0, 180.0], [160.0, 170.0]];
        let map = |p: [f64; 2]| [c * p[0] - s * p[1] + 5.0, s * p[0] + c * p[1] - 7.0];
        let pairs = src.iter().map(|&p| (p, map(p)));
        let a = Affine::fit(pairs).expect("well conditioned");
        let q = a.apply([100.0, 100.0]);
        let e = map([100.0, 100.0]);
        assert!((q[0] - e[0]).abs() < 1e-9 && (q[1] - e[1]).abs() < 1e-9);
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]];
        assert!(Affine::fit(line.iter().map(|&p| (p, p))).is_none());
    }
}
