//! The card's pixels: per-pixel shading (card edge, dots, texture or plain white), the row loop,
//! the blur passes and the 8-bit conversion with sensor noise.
//!
//! Two row loops give the same pixels (up to the last bit of the inverse mapping):
//! * the **textured** card (`texture_cells ≥ 1`) inverse-maps every pixel of the card's box, one
//!   division per pixel, row-incremental (the single-dot renderer of `paper.toml`, unchanged);
//! * the **plain** card (`texture_cells = 0`, white like ViSP's `target_square`) fills each row's
//!   interior span (the image of the card shrunk by one pixel of the anti-aliasing ramp, which is
//!   uniformly white) with one slice fill, and inverse-maps only the pixels outside that span (the
//!   card's edge and the background of the box) and those inside the dots' boxes. Its cost scales
//!   with the card's perimeter and the dots' area, not the card's area.

use nalgebra::{Matrix3, Vector3};

use super::SoftwareCamera;
use crate::rng::Rng;

/// Albedo of the white disc around each dot and of the plain card (0–1).
pub(super) const WHITE: f32 = 0.94;
/// Albedo of a dot (0–1).
pub(super) const BLACK: f32 = 0.06;
/// Side of the square texel map (texels).
pub(super) const TEX_N: usize = 128;

/// The per-frame constants of the shading of one pixel.
struct Shade<'a> {
    /// Half the card side (m).
    half: f32,
    /// Pixels per metre on the card near P (the anti-aliasing ramp is one pixel wide).
    s: f32,
    rdot: f32,
    rring2: f32,
    /// Background albedo.
    bg: f32,
    /// The texel map; empty for a plain card.
    tex: &'a [f32],
    tex_scale: f32,
    /// Dot centres on the card (m).
    dots: &'a [[f32; 2]],
    /// Dots hidden in this frame (drawn white).
    hidden: &'a [bool],
    /// Each dot's image box `[x0, y0, x1, y1)` (px, clipped to the card's box).
    boxes: &'a [[usize; 4]],
}

impl Shade<'_> {
    /// Albedo of card point `(a, b)` (m) seen at column `c`, with the dots whose boxes cross this
    /// row in `row_dots`.
    #[inline(always)]
    fn pixel(&self, a: f32, b: f32, c: usize, row_dots: &[usize]) -> f32 {
        let edge = (a.abs().max(b.abs()) - self.half) * self.s;
        if edge >= 0.5 {
            return self.bg;
        }
        let mut alb = None;
        for &j in row_dots {
            let bx = &self.boxes[j];
            if c < bx[0] || c >= bx[2] {
                continue;
            }
            let (da, db) = (a - self.dots[j][0], b - self.dots[j][1]);
            let r2 = da * da + db * db;
            if r2 < self.rring2 {
                alb = Some(if self.hidden[j] {
                    WHITE
                } else {
                    let cov = (0.5 - (r2.sqrt() - self.rdot) * self.s).clamp(0.0, 1.0);
                    WHITE + (BLACK - WHITE) * cov
                });
                break;
            }
        }
        let alb = alb.unwrap_or_else(|| self.card(a, b));
        if edge > -0.5 {
            let c = 0.5 - edge;
            self.bg + c * (alb - self.bg)
        } else {
            alb
        }
    }

    /// Albedo of the card away from the dots: the bilinear texture, or white.
    #[inline(always)]
    fn card(&self, a: f32, b: f32) -> f32 {
        if self.tex.is_empty() {
            return WHITE;
        }
        let n = TEX_N;
        let tu = ((a + self.half) * self.tex_scale - 0.5).clamp(0.0, (n - 1) as f32 - 1e-3);
        let tv = ((b + self.half) * self.tex_scale - 0.5).clamp(0.0, (n - 1) as f32 - 1e-3);
        let (iu, iv) = (tu as usize, tv as usize);
        let (fu, fv) = (tu - iu as f32, tv - iv as f32);
        let i0 = iv * n + iu;
        let t = self.tex;
        let t0 = t[i0] + fu * (t[i0 + 1] - t[i0]);
        let t1 = t[i0 + n] + fu * (t[i0 + n + 1] - t[i0 + n]);
        t0 + fv * (t1 - t0)
    }
}

/// Image coordinates (px, not centred) of card point `(a, b)` through `hm`, or `None` when it is
/// less than 1 mm in front of the camera.
fn to_image(hm: &Matrix3<f64>, a: f64, b: f64, cx: f64, cy: f64) -> Option<[f64; 2]> {
    let q = hm * Vector3::new(a, b, 1.0);
    if q.z.is_nan() || q.z <= 1e-3 {
        return None;
    }
    Some([q.x / q.z + cx, q.y / q.z + cy])
}

/// A convex quadrilateral in the image (px), corner after corner.
type Quad = [[f64; 2]; 4];

/// The plain card's interior (the card shrunk by one ramp pixel, 0.5/s inside the ramp: uniformly
/// white) and exterior (grown by one: background) as image quads (px), or `None` when a corner
/// is behind the camera. `half`: half the card side (m); `s`: pixels per metre near P.
fn plain_quads(hm: &Matrix3<f64>, half: f64, s: f64, cx: f64, cy: f64) -> Option<(Quad, Quad)> {
    let quad = |e: f64| {
        let c = [(-e, -e), (e, -e), (e, e), (-e, e)].map(|(a, b)| to_image(hm, a, b, cx, cy));
        match c {
            [Some(p0), Some(p1), Some(p2), Some(p3)] if e > 0.0 => Some([p0, p1, p2, p3]),
            _ => None,
        }
    };
    Some((quad(half - 1.0 / s)?, quad(half + 1.0 / s)?))
}

/// Where row `v` (image px) crosses the convex quad `quad` (image px): the leftmost and
/// rightmost crossing abscissae, or `None` when it does not.
fn span(quad: &[[f64; 2]; 4], v: f64) -> Option<(f64, f64)> {
    let (mut ul, mut ur) = (f64::INFINITY, f64::NEG_INFINITY);
    for i in 0..4 {
        let (p, q) = (quad[i], quad[(i + 1) % 4]);
        if (p[1] - v) * (q[1] - v) <= 0.0 && p[1] != q[1] {
            let u = p[0] + (v - p[1]) * (q[0] - p[0]) / (q[1] - p[1]);
            ul = ul.min(u);
            ur = ur.max(u);
        }
    }
    (ul <= ur).then_some((ul, ur))
}

impl SoftwareCamera {
    /// Renders the card (homography `hm`) into the selected buffer (a latency slot, or `out`),
    /// clearing the previous box first; returns the new box `[x0, y0, x1, y1)`.
    pub(super) fn render(
        &mut self,
        hm: Option<&Matrix3<f64>>,
        buf_sel: Option<usize>,
        out: &mut [u8],
    ) -> Option<[usize; 4]> {
        let w = self.w;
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
        let (x0, y0, x1, y1) = self.card_box(hm)?;
        let bw = x1 - x0;
        let hinv = hm.try_inverse()?;
        self.shade_box(hm, &hinv, [x0, y0, x1, y1]);
        let bh = y1 - y0;
        for _ in 0..self.blur_passes {
            super::binomial_pass(&mut self.scratch[..bw * bh], bw, bh, &mut self.row_tmp);
        }
        let buf: &mut [u8] = match buf_sel {
            Some(s) => &mut self.ring[s].data,
            None => out,
        };
        let gain = (255.0 * self.p.exposure) as f32;
        let q = Quantise {
            w,
            gain,
            sigma: self.p.noise as f32,
        };
        q.run(&self.scratch, buf, [x0, y0, x1, y1], &mut self.rng);
        Some([x0, y0, x1, y1])
    }

    /// The card's bounding box in the image, widened by the blur's reach, or `None` when a
    /// corner is behind the camera or the box is empty.
    fn card_box(&self, hm: &Matrix3<f64>) -> Option<(usize, usize, usize, usize)> {
        let (w, h) = (self.w, self.h);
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
        Some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
    }

    /// Each dot's image box (the bounding square of its white disc, or on a plain card of its
    /// anti-aliased dot, projected, 2 px margin), clipped to the card's box `bx`; the whole card
    /// box when a corner is behind the camera. `s`: pixels per metre near P.
    fn dot_boxes(&mut self, hm: &Matrix3<f64>, bx: [usize; 4], s: f64) {
        let (cx, cy) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        let rr = if self.tex.is_empty() {
            (self.p.dot_radius + 1.0 / s).min(self.p.ring_radius)
        } else {
            self.p.ring_radius
        };
        for (j, d) in self.dots.iter().enumerate() {
            let (a, b) = (d[0] as f64, d[1] as f64);
            let mut lo = [f64::INFINITY; 2];
            let mut hi = [f64::NEG_INFINITY; 2];
            let mut whole = false;
            for (da, db) in [(-rr, -rr), (rr, -rr), (rr, rr), (-rr, rr)] {
                match to_image(hm, a + da, b + db, cx, cy) {
                    Some(p) => {
                        for i in 0..2 {
                            lo[i] = lo[i].min(p[i]);
                            hi[i] = hi[i].max(p[i]);
                        }
                    }
                    None => whole = true,
                }
            }
            self.boxes[j] = if whole {
                bx
            } else {
                let c = |x: f64, lo: usize, hi: usize| (x.max(lo as f64) as usize).min(hi);
                [
                    c((lo[0] - 2.0).floor(), bx[0], bx[2]),
                    c((lo[1] - 2.0).floor(), bx[1], bx[3]),
                    c((hi[0] + 3.0).ceil(), bx[0], bx[2]),
                    c((hi[1] + 3.0).ceil(), bx[1], bx[3]),
                ]
            };
        }
    }

    /// Shades the card's box `bx` into `scratch` (albedo 0–1).
    fn shade_box(&mut self, hm: &Matrix3<f64>, hinv: &Matrix3<f64>, bx: [usize; 4]) {
        let [x0, y0, x1, y1] = bx;
        let bw = x1 - x0;
        let (cx, cy) = (0.5 * self.w as f64, 0.5 * self.h as f64);
        let half = 0.5 * self.p.card_size;
        let s = (self.p.focal_px / hm[(2, 2)].max(1e-6)) as f32;
        let plain = self.tex.is_empty();
        self.dot_boxes(hm, bx, s as f64);
        let quads = if plain {
            plain_quads(hm, half, s as f64, cx, cy)
        } else {
            None
        };
        let shade = Shade {
            half: half as f32,
            s,
            rdot: self.p.dot_radius as f32,
            rring2: (self.p.ring_radius as f32) * (self.p.ring_radius as f32),
            bg: (self.p.background / 255.0) as f32,
            tex: &self.tex,
            tex_scale: TEX_N as f32 / self.p.card_size as f32,
            dots: &self.dots,
            hidden: &self.hidden,
            boxes: &self.boxes,
        };
        let row_dots = &mut self.row_dots;
        for r in y0..y1 {
            row_dots.clear();
            row_dots.extend((0..shade.dots.len()).filter(|&j| {
                let b = &shade.boxes[j];
                r >= b[1] && r < b[3] && b[2] > b[0]
            }));
            let v = r as f64 - cy;
            let row = &mut self.scratch[(r - y0) * bw..(r - y0 + 1) * bw];
            let exact = |row: &mut [f32], c0: usize, c1: usize| {
                for c in c0..c1 {
                    let u = c as f64 - cx;
                    let qx = hinv[(0, 0)] * u + hinv[(0, 1)] * v + hinv[(0, 2)];
                    let qy = hinv[(1, 0)] * u + hinv[(1, 1)] * v + hinv[(1, 2)];
                    let qz = hinv[(2, 0)] * u + hinv[(2, 1)] * v + hinv[(2, 2)];
                    let iz = 1.0 / qz;
                    row[c - x0] = shade.pixel((qx * iz) as f32, (qy * iz) as f32, c, row_dots);
                }
            };
            let Some((inner, outer)) = &quads else {
                if plain {
                    exact(row, x0, x1);
                    continue;
                }
                // Textured: every pixel, row-incremental.
                let u0 = x0 as f64 - cx;
                let mut qx = hinv[(0, 0)] * u0 + hinv[(0, 1)] * v + hinv[(0, 2)];
                let mut qy = hinv[(1, 0)] * u0 + hinv[(1, 1)] * v + hinv[(1, 2)];
                let mut qz = hinv[(2, 0)] * u0 + hinv[(2, 1)] * v + hinv[(2, 2)];
                for (i, px) in row.iter_mut().enumerate() {
                    let iz = 1.0 / qz;
                    let a = (qx * iz) as f32;
                    let b = (qy * iz) as f32;
                    qx += hinv[(0, 0)];
                    qy += hinv[(1, 0)];
                    qz += hinv[(2, 0)];
                    *px = shade.pixel(a, b, x0 + i, row_dots);
                }
                continue;
            };
            // Plain: background outside the outer span, white inside the inner span, the
            // pixels in between (the card's edge) and those of the dots' boxes shaded exactly.
            let clip = |x: f64| (x.max(x0 as f64) as usize).min(x1);
            let (ol, or) = match span(outer, r as f64) {
                Some((l, h)) => (clip((l - 1.0).floor()), clip((h + 1.0).ceil() + 1.0)),
                None => (x1, x1),
            };
            let (il, ir) = match span(inner, r as f64) {
                Some((l, h)) => {
                    let il = clip((l + 1.0).ceil()).max(ol);
                    (il, clip((h - 1.0).floor() + 1.0).max(il).min(or.max(il)))
                }
                None => (ol, ol),
            };
            row[..ol - x0].fill(shade.bg);
            row[or.max(ol) - x0..].fill(shade.bg);
            row[il - x0..ir - x0].fill(WHITE);
            exact(row, ol, il);
            exact(row, ir, or.max(ir));
            for &j in row_dots.iter() {
                let b = &shade.boxes[j];
                exact(row, b[0].max(il), b[2].min(ir));
            }
        }
    }
}

/// The 8-bit conversion of the rendered box.
struct Quantise {
    /// Image width (px).
    w: usize,
    /// Grey levels per unit albedo (255 × exposure).
    gain: f32,
    /// σ of the sensor noise (grey levels).
    sigma: f32,
}

impl Quantise {
    /// Converts the albedo of box `bx` in `scratch` to grey levels in `buf` (sensor noise:
    /// Irwin–Hall(4), approximately Gaussian, drawn from `rng`).
    fn run(&self, scratch: &[f32], buf: &mut [u8], bx: [usize; 4], rng: &mut Rng) {
        let [x0, y0, x1, y1] = bx;
        let (w, bw) = (self.w, x1 - x0);
        let (gain, sigma) = (self.gain, self.sigma);
        for r in 0..y1 - y0 {
            let src = &scratch[r * bw..(r + 1) * bw];
            let dst = &mut buf[(r + y0) * w + x0..(r + y0) * w + x1];
            if sigma > 0.0 {
                for (d, &sv) in dst.iter_mut().zip(src) {
                    // Irwin–Hall(4) of 16-bit uniforms: mean 2, variance 4/12 → scaled to σ.
                    let z = rng.next_u64();
                    let sum =
                        (z & 0xffff) + ((z >> 16) & 0xffff) + ((z >> 32) & 0xffff) + (z >> 48);
                    let g = (sum as f32 / 65536.0 - 2.0) * 1.732_050_8;
                    *d = grey(sv * gain + sigma * g);
                }
            } else {
                for (d, &sv) in dst.iter_mut().zip(src) {
                    *d = grey(sv * gain);
                }
            }
        }
    }
}

/// `x.round().clamp(0.0, 255.0) as u8` (round half away from zero; NaN gives 0), without the
/// library call `f32::round` compiles to on baseline x86-64, and branch-free so the conversion
/// loop vectorises: clamp first, then the integer part by truncation and the
/// fraction compared with one half.
#[inline(always)]
fn grey(x: f32) -> u8 {
    let y = x.clamp(0.0, 255.0); // NaN stays NaN and truncates to 0
    let i = y as i32;
    (i + ((y - i as f32) >= 0.5) as i32) as u8
}

#[cfg(test)]
mod tests {
    use super::{grey, Shade, TEX_N};

    /// The card's albedo is the bilinear interpolation of the texels around the card point: exact
    /// for a texture linear in both texel coordinates (value 3i + 2j at texel (i, j)), between
    /// texels on both axes.
    #[test]
    fn the_texture_is_interpolated_bilinearly() {
        let n = TEX_N;
        let tex: Vec<f32> = (0..n * n)
            .map(|k| 3.0 * (k % n) as f32 + 2.0 * (k / n) as f32)
            .collect();
        let shade = Shade {
            half: 0.06,
            s: 800.0,
            rdot: 0.005,
            rring2: 0.0,
            bg: 0.5,
            tex: &tex,
            tex_scale: n as f32 / 0.12,
            dots: &[],
            hidden: &[],
            boxes: &[],
        };
        for (a, b) in [(0.0123f32, -0.031f32), (-0.047, 0.0381), (0.0, 0.0)] {
            let tu = (a + 0.06) * shade.tex_scale - 0.5;
            let tv = (b + 0.06) * shade.tex_scale - 0.5;
            let got = shade.card(a, b);
            let want = 3.0 * tu + 2.0 * tv;
            assert!((got - want).abs() < 1e-3, "({a}, {b}): {got} vs {want}");
        }
    }

    #[test]
    fn grey_is_round_then_clamp() {
        let mut x = -3.0f32;
        while x < 260.0 {
            for v in [x, x.next_up(), x.next_down()] {
                assert_eq!(grey(v), v.round().clamp(0.0, 255.0) as u8, "{v}");
            }
            x += 0.125;
        }
        for v in [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.5,
            0.49999997,
            254.5,
            -0.0,
        ] {
            assert_eq!(grey(v), v.round().clamp(0.0, 255.0) as u8, "{v}");
        }
    }
}
