//! Finding a dark dot in an image: the weighted centroid in a window, the window that follows the
//! dot, the coarse dark-pixel centroid, and the full-image searches (one dot; N blobs).

use servoflow_core::Image;

/// The outcome of one measurement.
#[derive(Clone, Copy, Debug)]
pub(super) enum Measure {
    /// Found: the centroid `(x, y)` (image px, pixel-centre coordinates) and the dot radius (px).
    Ok { x: f64, y: f64, radius: f64 },
    /// No pixel darker than the threshold, no contrast, or a blob too large for a dot.
    NotFound,
    /// An area below `min_area_px`.
    TooSmall,
    /// A dark pixel on the image border, or on the window's rim after it was doubled.
    Border,
}

/// A dark blob found by the full-image search: its dark samples' centroid (image px) and area (px²).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Blob {
    pub(super) c: [f64; 2],
    pub(super) area: f64,
}

/// The detector's settings (from the block's params) and the image size.
pub(super) struct Detector {
    pub(super) w: usize,
    pub(super) h: usize,
    pub(super) threshold: f64,
    pub(super) min_area_px: f64,
    pub(super) window_factor: f64,
    pub(super) max_radius_px: f64,
}

impl Detector {
    /// Weighted centroid in the disc of radius `rho` around `(cx, cy)` (pixel-centre coordinates).
    pub(super) fn measure(&self, img: &Image, cx: f64, cy: f64, rho: f64) -> (Measure, bool) {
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
        let thr = self.threshold;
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
        if area < self.min_area_px {
            return (Measure::TooSmall, false);
        }
        let radius = (area / std::f64::consts::PI).sqrt();
        if radius > self.max_radius_px {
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
    pub(super) fn track(&self, img: &Image, cx: f64, cy: f64, rho: f64) -> Measure {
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
                let rho2 = self.window_factor * radius + 2.0;
                if let (m3 @ Measure::Ok { .. }, false) = self.measure(img, x, y, rho2) {
                    return m3;
                }
            }
        }
        m
    }

    /// Centroid of the pixels darker than `threshold` in the square of half-size `r` around `(cx, cy)`.
    pub(super) fn dark_centroid(&self, img: &Image, cx: f64, cy: f64, r: f64) -> Option<[f64; 2]> {
        let (w, h) = (self.w as i64, self.h as i64);
        let x0 = ((cx - r).floor() as i64).max(0);
        let x1 = ((cx + r).ceil() as i64).min(w - 1);
        let y0 = ((cy - r).floor() as i64).max(0);
        let y1 = ((cy + r).ceil() as i64).min(h - 1);
        // `(v as f64) < threshold` ⇔ `v < ⌈threshold⌉` for a grey level v: integer compares,
        // integer sums (the same result as the float test, vectorisable).
        let t = dark_below(self.threshold);
        let (mut n, mut sx, mut sy) = (0i64, 0i64, 0i64);
        if x1 < x0 {
            return None;
        }
        for y in y0..=y1 {
            let start = (y * w + x0) as usize;
            let row = &img.data[start..=start + (x1 - x0) as usize];
            let (mut rn, mut rsx) = (0i64, 0i64);
            for (i, &v) in row.iter().enumerate() {
                let d = ((v as u16) < t) as i64;
                rn += d;
                rsx += d * i as i64;
            }
            n += rn;
            sx += rsx + rn * x0;
            sy += rn * y;
        }
        (n > 0).then(|| [sx as f64 / n as f64, sy as f64 / n as f64])
    }

    /// Coarse search (every second pixel and row) for dark pixels: their centroid and count.
    pub(super) fn search(&self, img: &Image) -> Option<([f64; 2], f64)> {
        let thr = dark_below(self.threshold);
        let (mut n, mut sx, mut sy) = (0u64, 0u64, 0u64);
        for y in (0..self.h).step_by(2) {
            let row = &img.data[y * self.w..(y + 1) * self.w];
            for x in (0..self.w).step_by(2) {
                if (row[x] as u16) < thr {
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
}

/// `⌈threshold⌉` as an integer grey bound: `v < dark_below(t)` ⇔ `(v as f64) < t` for a grey
/// level v (a fractional threshold is not truncated).
fn dark_below(threshold: f64) -> u16 {
    threshold.ceil().clamp(0.0, 256.0) as u16
}

/// Most blobs one full-image search keeps (the first ones in reading order).
pub(super) const MAX_BLOBS: usize = 256;

/// Scratch of the N-blob search, sized once for the image (2-px sampling grid).
pub(super) struct BlobSearch {
    gw: usize,
    gh: usize,
    seen: Vec<bool>,
    stack: Vec<u32>,
    /// The blobs of the last search.
    pub(super) blobs: Vec<Blob>,
}

impl BlobSearch {
    /// Scratch for a `w` × `h` image.
    pub(super) fn new(w: usize, h: usize) -> Self {
        let (gw, gh) = (w.div_ceil(2), h.div_ceil(2));
        BlobSearch {
            gw,
            gh,
            seen: vec![false; gw * gh],
            stack: Vec::with_capacity(gw * gh),
            blobs: Vec::with_capacity(MAX_BLOBS),
        }
    }

    /// Finds the dark blobs: the samples of a 2-px grid darker than `threshold`, grouped into
    /// 8-connected components of the grid; each blob's centroid and area (4 px² per sample).
    pub(super) fn run(&mut self, img: &Image, w: usize, threshold: f64) {
        let thr = dark_below(threshold);
        let (gw, gh) = (self.gw, self.gh);
        let dark = |g: usize| (img.data[(g / gw) * 2 * w + (g % gw) * 2] as u16) < thr;
        self.seen.fill(false);
        self.blobs.clear();
        for g0 in 0..gw * gh {
            if self.seen[g0] || !dark(g0) {
                continue;
            }
            self.seen[g0] = true;
            self.stack.clear();
            self.stack.push(g0 as u32);
            let (mut n, mut sx, mut sy) = (0u64, 0u64, 0u64);
            while let Some(g) = self.stack.pop() {
                let g = g as usize;
                let (gx, gy) = (g % gw, g / gw);
                n += 1;
                sx += 2 * gx as u64;
                sy += 2 * gy as u64;
                for ny in gy.saturating_sub(1)..(gy + 2).min(gh) {
                    for nx in gx.saturating_sub(1)..(gx + 2).min(gw) {
                        let q = ny * gw + nx;
                        if !self.seen[q] && dark(q) {
                            self.seen[q] = true;
                            self.stack.push(q as u32);
                        }
                    }
                }
            }
            if self.blobs.len() < MAX_BLOBS {
                self.blobs.push(Blob {
                    c: [sx as f64 / n as f64, sy as f64 / n as f64],
                    area: (4 * n) as f64,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests;
