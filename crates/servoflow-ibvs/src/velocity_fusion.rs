//! `velocity_fusion`: the target velocity v̂_P from the DOB's orthogonal estimate and the focus of
//! expansion of the target's optical flow (paper §IV-B, eq. 11; `equations.md` §5–§7, guards §10).
//!
//! Per tick, with the flow of the tracked target points over the last frame interval:
//! 1. de-rotation with the previous twist's ω (§5, mid-point form):
//!    p̄_i = (p_i,k + p_i,k−1)/2, d_i = (p_i,k − p_i,k−1) − Δt·J_ω(p̄_i)·ω_c,k−1;
//! 2. lag-consistent filtering with the DOB pole (§7): d̄_i ← d̄_i + hΔt (d_i − d̄_i),
//!    v̄_c ← v̄_c + h dt (v_c,k−1 − v̄_c);
//! 3. an FOE estimator (§6) on {(p̄_i, d̄_i)}, the guards of §10, then μ (the along-ray relative
//!    velocity) and v̂_P = v̂_⊥ + μ n(f), |μ| ≤ v_z,max.
//!
//! `fusion = "paper_literal"` implements the paper's recipe literally (v̂_R,xy = v̂_⊥,xy − v_c,xy(k−1)
//! with the instantaneous FOE, v̂_Pz = v̂_Rz + v_cz(k−1)). It is **unstable in closed loop** (§7, §12.9):
//! it is there to reproduce that finding, not to be used.

use nalgebra::{Vector2, Vector3};
use servoflow_core::block::FlowKind;
use servoflow_core::limits::MAX_POINTS;
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, FlowSet, In, Inputs, Out, Outputs, Port, Ports,
    Setup, Tick,
};

use crate::foe::{self, FoeMethod};

mod median;
use crate::interaction::{ray, rotational_jacobian};

servoflow_core::choice! {
    /// How the DOB's orthogonal estimate and the FOE are fused.
    pub enum Fusion {
        /// §7, the reference: flows and camera velocity low-passed with the DOB pole
        LagConsistent = "lag_consistent",
        /// the paper's literal recipe: unstable in closed loop (§7, §12.9)
        PaperLiteral = "paper_literal",
    }
}

servoflow_core::params! {
    /// Parameters of [`VelocityFusion`].
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// h, the DOB bandwidth (pole of the lag-consistent filters)
        bandwidth: f64 = 5.0, unit = "rad/s", min = 0.0;
        /// FOE estimator (§6): homogeneous LS, line LS, matched filter 2-D / line, divergence fit
        method: FoeMethod = FoeMethod::HomogeneousLs;
        /// lag_consistent (§7, reference) or paper_literal (unstable in closed loop)
        fusion: Fusion = Fusion::LagConsistent;
        /// saturation |μ| ≤ v_z,max
        vz_max: f64 = 0.5, unit = "m/s", min = 0.0;
        /// hold μ with fewer valid tracks
        min_tracks: u64 = 6;
        /// hold μ when the median ‖d̄‖ is below this
        min_flow_px: f64 = 1e-6, unit = "px", min = 0.0;
        /// hold μ when s3/s2 of the homogeneous LS exceeds this
        max_singular_ratio: f64 = 0.3, min = 0.0;
        /// hold μ when the FOE direction is within this angle of the target ray
        min_ray_angle_deg: f64 = 2.0, unit = "deg", min = 0.0, max = 90.0;
        /// extra low-pass on μ (h_z); 0 = off
        mu_bandwidth: f64 = 0.0, unit = "rad/s", min = 0.0;
        /// image width W
        width: f64 = 640.0, unit = "px", gt = 0.0;
        /// image height H
        height: f64 = 480.0, unit = "px", gt = 0.0;
        /// FOE unavailable within this margin of the image border
        border_margin_px: f64 = 30.0, unit = "px", min = 0.0;
        /// matched filter coarse grid step s1
        mf_coarse_px: f64 = 16.0, unit = "px", gt = 0.0;
        /// matched filter fine grid step s2
        mf_fine_px: f64 = 1.0, unit = "px", gt = 0.0;
        /// matched filter line search half-length t_max
        mf_line_half_length_px: f64 = 4000.0, unit = "px", gt = 0.0;
        /// capacity of the flow input (tracks)
        max_tracks: u64 = 256, max = MAX_POINTS as f64;
    }
}

/// The ports and events of [`VelocityFusion`].
struct Io {
    dob_velocity: In,
    feature: In,
    depth: In,
    twist: In,
    flow: In<FlowKind>,
    visible: In,
    velocity: Out,
    mu: Out,
    camera_velocity_filtered: Out,
    few_tracks: Event,
    small_flow: Event,
    ambiguous: Event,
    at_target: Event,
    outside_window: Event,
    near_border: Event,
    mu_saturated: Event,
    nonfinite: Event,
}

impl Io {
    fn declare(ports: &mut Ports, cap: usize) -> Self {
        let dob_velocity = ports.input(Port::vector(
            "dob_velocity",
            3,
            "v̂_⊥ from the disturbance observer (m/s)",
        ));
        let feature = ports.input(Port::vector("feature", 2, "measured target feature f (px)"));
        let depth = ports.input(Port::scalar(
            "depth",
            "depth estimate Ẑ (m), used by the divergence fit",
        ));
        let twist = ports.input(Port::vector(
            "twist",
            6,
            "applied camera twist ν_k (m/s, rad/s); used from the next tick on",
        ));
        let flow = ports.input(Port::flow(
            "flow",
            cap,
            "tracked target points, previous → current frame (px)",
        ));
        let visible =
            ports.input(Port::scalar("visible", "1 when the feature is measured").optional());
        let now: [&dyn servoflow_core::block::AnyInput; 5] =
            [&dob_velocity, &feature, &depth, &flow, &visible];
        Io {
            velocity: ports.output(
                Port::vector(
                    "velocity",
                    3,
                    "target velocity estimate v̂_P = v̂_⊥ + μ n (m/s, camera frame)",
                ),
                &now,
            ),
            mu: ports.output(
                Port::scalar("mu", "along-ray relative velocity μ (m/s)"),
                &now,
            ),
            camera_velocity_filtered: ports.output(
                Port::vector(
                    "camera_velocity_filtered",
                    3,
                    "v̄_c, the camera velocity low-passed with the DOB pole (m/s)",
                ),
                &[],
            ),
            few_tracks: ports.event("foe_few_tracks"),
            small_flow: ports.event("foe_small_flow"),
            ambiguous: ports.event("foe_ambiguous"),
            at_target: ports.event("foe_at_target"),
            outside_window: ports.event("foe_outside_window"),
            near_border: ports.event("foe_near_border"),
            mu_saturated: ports.event("mu_saturated"),
            nonfinite: ports.event("input_nonfinite"),
            dob_velocity,
            feature,
            depth,
            twist,
            flow,
            visible,
        }
    }
}

/// Lag-consistent DOB + FOE fusion (§7) as a block.
pub struct VelocityFusion {
    p: Params,
    method: FoeMethod,
    literal: bool,
    min_sin: f64,
    // Committed state.
    dbar: Vec<[f64; 2]>,
    dbar_id: Vec<u64>,
    dbar_ok: Vec<bool>,
    vbar: Vector3<f64>,
    v_prev: Vector3<f64>,
    w_prev: Vector3<f64>,
    mu: f64,
    mu_f: f64,
    // Pending (computed by `output`, committed by `update`).
    dnew: Vec<[f64; 2]>,
    dnew_ok: Vec<bool>,
    mu_new: f64,
    mu_f_new: f64,
    pending_len: usize,
    // Scratch.
    pts: Vec<[f64; 2]>,
    fls: Vec<[f64; 2]>,
    dirs: Vec<[f64; 2]>,
    norms: Vec<f64>,
    ports: Ports,
    io: Io,
}

/// The block type `velocity_fusion`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "velocity_fusion",
        "Target velocity from DOB + focus of expansion (eq. 11, §5–§7): de-rotated flows (mid-point, previous ω), \
         lag-consistent low-pass with the DOB pole, an FOE estimator, guards (§10), then v̂_P = v̂_⊥ + μ·n(f). \
         fusion = \"paper_literal\" is the paper's literal recipe, unstable in closed loop (§7): for reproducing that finding only.",
        VelocityFusion::new,
    )
}

impl VelocityFusion {
    /// A fusion block with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let method = p.method;
        let cap = p.max_tracks as usize;
        let mut ports = Ports::new();
        let io = Io::declare(&mut ports, cap);
        Ok(VelocityFusion {
            method,
            literal: p.fusion == Fusion::PaperLiteral,
            min_sin: p.min_ray_angle_deg.to_radians().sin(),
            dbar: vec![[0.0; 2]; cap],
            dbar_id: vec![u64::MAX; cap],
            dbar_ok: vec![false; cap],
            vbar: Vector3::zeros(),
            v_prev: Vector3::zeros(),
            w_prev: Vector3::zeros(),
            mu: 0.0,
            mu_f: 0.0,
            dnew: vec![[0.0; 2]; cap],
            dnew_ok: vec![false; cap],
            mu_new: 0.0,
            mu_f_new: 0.0,
            pending_len: 0,
            pts: vec![[0.0; 2]; cap],
            fls: vec![[0.0; 2]; cap],
            dirs: vec![[0.0; 2]; cap],
            norms: vec![0.0; cap],
            ports,
            io,
            p,
        })
    }

    /// Computes μ for this tick (or `None` to hold it), filling the pending d̄.
    fn estimate_mu(
        &mut self,
        inp: &Inputs,
        vperp: &Vector3<f64>,
        f: &Vector2<f64>,
        z: f64,
        n: &Vector3<f64>,
        ev: &mut Events,
    ) -> Option<f64> {
        let flow = inp.flow(self.io.flow);
        let dtf = flow.interval;
        let len = flow.len.min(self.dnew.len());
        self.pending_len = len;
        for ok in &mut self.dnew_ok[..len] {
            *ok = false;
        }
        if dtf <= 0.0 || len == 0 {
            return None;
        }
        let m = self.filter_tracks(flow, len, dtf);
        if !self.tracks_usable(f, m, ev) {
            return None;
        }
        if self.literal {
            return self.literal_mu(vperp, m, ev);
        }
        let a = vperp - self.vbar;
        match self.foe(vperp, &a, f, z, n, dtf, m, ev) {
            Foe::Mu(mu) => mu,
            Foe::Direction(q) => match foe::mu_from_direction(&a, n, &q, self.min_sin) {
                Some(mu) => Some(mu),
                None => {
                    ev.raise(self.io.at_target);
                    None
                }
            },
        }
    }

    /// De-rotates and low-passes every valid, finite track of `flow` (its first `len`), filling the
    /// pending d̄ and the first m entries of the scratch points, flows and squared norms; returns m.
    fn filter_tracks(&mut self, flow: &FlowSet, len: usize, dtf: f64) -> usize {
        let h = self.p.bandwidth;
        let (lambda, w_prev, literal) = (self.p.focal_px, self.w_prev, self.literal);
        // Local slices: the loop then keeps every base pointer in a register instead of reloading
        // it from `self` after each store.
        let (dbar, dbar_ok, dbar_id) = (
            &self.dbar[..len],
            &self.dbar_ok[..len],
            &self.dbar_id[..len],
        );
        let (dnew, dnew_ok) = (&mut self.dnew[..len], &mut self.dnew_ok[..len]);
        let (pts, fls, norms) = (
            &mut self.pts[..len],
            &mut self.fls[..len],
            &mut self.norms[..len],
        );
        let (prev, cur, valid, ids) = (
            &flow.prev[..len],
            &flow.cur[..len],
            &flow.valid[..len],
            &flow.ids[..len],
        );
        let mut m = 0;
        for i in 0..len {
            if !valid[i] {
                continue;
            }
            let (a, b) = (prev[i], cur[i]);
            let pbar = Vector2::new(0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
            let rot = rotational_jacobian(&pbar, lambda) * w_prev * dtf;
            let d = [b[0] - a[0] - rot.x, b[1] - a[1] - rot.y];
            if !(d[0].is_finite() && d[1].is_finite()) {
                continue;
            }
            let dn = if dbar_ok[i] && dbar_id[i] == ids[i] {
                [
                    dbar[i][0] + h * dtf * (d[0] - dbar[i][0]),
                    dbar[i][1] + h * dtf * (d[1] - dbar[i][1]),
                ]
            } else {
                d
            };
            dnew[i] = dn;
            dnew_ok[i] = true;
            pts[m] = [pbar.x, pbar.y];
            let used = if literal { d } else { dn };
            fls[m] = used;
            // Squared: the median guard compares ‖d̄‖² with min_flow², no square root per track.
            norms[m] = used[0] * used[0] + used[1] * used[1];
            m += 1;
        }
        m
    }

    /// The guards of §10 before any FOE fit: the feature near the border, too few tracks, too
    /// small a median flow (each raises its event); whether the m tracks may be used.
    fn tracks_usable(&mut self, f: &Vector2<f64>, m: usize, ev: &mut Events) -> bool {
        let half_w = 0.5 * self.p.width - self.p.border_margin_px;
        let half_h = 0.5 * self.p.height - self.p.border_margin_px;
        if f.x.abs() > half_w || f.y.abs() > half_h {
            ev.raise(self.io.near_border);
            return false;
        }
        if m < self.p.min_tracks as usize || m < 2 {
            ev.raise(self.io.few_tracks);
            return false;
        }
        // The median of ‖d̄‖² (rank m/2 in total order) against min_flow², by counting (no sort).
        let min_flow2 = self.p.min_flow_px * self.p.min_flow_px;
        if !median::median_at_least(&self.norms[..m], m / 2, min_flow2) {
            ev.raise(self.io.small_flow);
            return false;
        }
        true
    }

    /// The homogeneous-LS FOE direction q of the m tracks, or `None` (event `ambiguous`) when the
    /// fit fails or is ill-conditioned.
    fn homogeneous_direction(&self, m: usize, ev: &mut Events) -> Option<Vector3<f64>> {
        let (pts, fls) = (&self.pts[..m], &self.fls[..m]);
        let Some((q, ratio)) = foe::homogeneous_ls(pts, fls, self.p.focal_px) else {
            ev.raise(self.io.ambiguous);
            return None;
        };
        if ratio > self.p.max_singular_ratio {
            ev.raise(self.io.ambiguous);
            return None;
        }
        Some(q)
    }

    /// μ by the paper's literal recipe (§7): v̂_R,xy = v̂_P,xy − v_c,xy(k−1); v̂_Rz from q ∝ v_R;
    /// v̂_Pz = v̂_Rz + v_cz(k−1).
    fn literal_mu(&self, vperp: &Vector3<f64>, m: usize, ev: &mut Events) -> Option<f64> {
        let q = self.homogeneous_direction(m, ev)?;
        let (rx, ry) = (vperp.x - self.v_prev.x, vperp.y - self.v_prev.y);
        let qq = q.x * q.x + q.y * q.y;
        if qq <= 0.0 {
            return None;
        }
        let vrz = q.z * (q.x * rx + q.y * ry) / qq;
        Some(vrz + self.v_prev.z)
    }

    /// The configured FOE estimator on the m tracks: a direction q of v_R, or (for the methods that
    /// give it directly) μ itself.
    #[allow(clippy::too_many_arguments)]
    fn foe(
        &mut self,
        vperp: &Vector3<f64>,
        a: &Vector3<f64>,
        f: &Vector2<f64>,
        z: f64,
        n: &Vector3<f64>,
        dtf: f64,
        m: usize,
        ev: &mut Events,
    ) -> Foe {
        let (pts, fls) = (&self.pts[..m], &self.fls[..m]);
        let lambda = self.p.focal_px;
        let q = match self.method {
            FoeMethod::HomogeneousLs => match self.homogeneous_direction(m, ev) {
                Some(q) => q,
                None => return Foe::Mu(None),
            },
            FoeMethod::LineLs => return Foe::Mu(foe::line_ls(pts, fls, lambda, a, n)),
            FoeMethod::Divergence => {
                let Some(b) = foe::divergence_fit(pts, fls, &[f.x, f.y]) else {
                    return Foe::Mu(None);
                };
                let vrz = -z * b / dtf;
                if n.z.abs() < 1e-12 {
                    return Foe::Mu(None);
                }
                return Foe::Mu(Some((vrz + self.vbar.z - vperp.z) / n.z));
            }
            FoeMethod::MatchedFilter2d => {
                foe::unit_directions(fls, &mut self.dirs[..m]);
                let r = foe::matched_filter_2d(
                    pts,
                    &self.dirs[..m],
                    0.5 * self.p.width,
                    0.5 * self.p.height,
                    self.p.mf_coarse_px,
                    self.p.mf_fine_px,
                );
                if r.on_border {
                    ev.raise(self.io.outside_window);
                    let dp = mean_direction(fls);
                    Vector3::new(dp[0], dp[1], 0.0)
                } else {
                    foe::direction_of_pixel(&r.foe, lambda)
                }
            }
            FoeMethod::MatchedFilterLine => {
                foe::unit_directions(fls, &mut self.dirs[..m]);
                let r = foe::matched_filter_line(
                    pts,
                    &self.dirs[..m],
                    &[f.x, f.y],
                    &mean_direction(fls),
                    self.p.mf_line_half_length_px,
                    self.p.mf_coarse_px,
                    self.p.mf_fine_px,
                );
                if r.on_border {
                    ev.raise(self.io.outside_window);
                    return Foe::Mu(None);
                }
                foe::direction_of_pixel(&r.foe, lambda)
            }
        };
        Foe::Direction(q)
    }
}

/// What an FOE estimator gives: a direction of v_R, or μ itself (`None`: hold the last μ).
enum Foe {
    Direction(Vector3<f64>),
    Mu(Option<f64>),
}

impl Block for VelocityFusion {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        // The wiring check already guarantees the source's capacity ≤ max_tracks (Shape::fits).
        let _ = setup;
        self.dbar_ok.iter_mut().for_each(|x| *x = false);
        self.vbar = Vector3::zeros();
        self.v_prev = Vector3::zeros();
        self.w_prev = Vector3::zeros();
        self.mu = 0.0;
        self.mu_f = 0.0;
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let v = inp.vector(self.io.dob_velocity);
        let vperp = Vector3::new(v[0], v[1], v[2]);
        let fv = inp.vector(self.io.feature);
        let f = Vector2::new(fv[0], fv[1]);
        let z = inp.scalar(self.io.depth);
        let lost = inp.is_connected(self.io.visible) && inp.scalar(self.io.visible) < 0.5;
        let finite = vperp.iter().chain(f.iter()).all(|x| x.is_finite()) && z.is_finite();
        if !finite {
            ev.raise(self.io.nonfinite);
        }
        let n = ray(&f, self.p.focal_px);
        let raw = if lost || !finite {
            None
        } else {
            self.estimate_mu(inp, &vperp, &f, z, &n, ev)
        };
        let vz_max = self.p.vz_max;
        let mut mu = match raw {
            Some(m) if m.is_finite() => m,
            _ => self.mu,
        };
        if mu.abs() > vz_max {
            ev.raise(self.io.mu_saturated);
            mu = mu.clamp(-vz_max, vz_max);
        }
        self.mu_new = mu;
        let mu_out = if self.p.mu_bandwidth > 0.0 {
            self.mu_f_new = self.mu_f + self.p.mu_bandwidth * tick.dt * (mu - self.mu_f);
            self.mu_f_new
        } else {
            mu
        };
        let vp = if !finite {
            Vector3::zeros()
        } else if self.literal {
            Vector3::new(vperp.x, vperp.y, mu_out)
        } else {
            vperp + mu_out * n
        };
        out.set(self.io.velocity, vp.as_slice());
        out.set_scalar(self.io.mu, mu_out);
        out.set(self.io.camera_velocity_filtered, self.vbar.as_slice());
    }
    fn update(&mut self, tick: &Tick, inp: &Inputs, _: &mut Events) {
        let nu = inp.vector(self.io.twist);
        let fl = inp.flow(self.io.flow);
        let n = self.pending_len;
        // Every slice taken once: one bounds check each instead of one per track and access.
        let (dnew, dnew_ok) = (&self.dnew[..n], &self.dnew_ok[..n]);
        let (dbar, dbar_ok, dbar_id) = (
            &mut self.dbar[..n],
            &mut self.dbar_ok[..n],
            &mut self.dbar_id[..n],
        );
        for i in 0..n {
            if dnew_ok[i] {
                dbar[i] = dnew[i];
                dbar_ok[i] = true;
                dbar_id[i] = fl.ids[i];
            } else if i < fl.len && !fl.valid[i] {
                dbar_ok[i] = false;
            }
        }
        self.mu = self.mu_new;
        self.mu_f = self.mu_f_new;
        if nu.iter().all(|x| x.is_finite()) {
            let v = Vector3::new(nu[0], nu[1], nu[2]);
            self.vbar += self.p.bandwidth * tick.dt * (v - self.vbar);
            self.v_prev = v;
            self.w_prev = Vector3::new(nu[3], nu[4], nu[5]);
        }
    }
}

/// The unit mean direction d̂_P of the target's flows (the flow at the target point, §6), used by the
/// matched filters only; (0, 0) when the flows cancel.
fn mean_direction(fls: &[[f64; 2]]) -> [f64; 2] {
    let (mut u, mut v) = (0.0, 0.0);
    for d in fls {
        u += d[0];
        v += d[1];
    }
    let n = (u * u + v * v).sqrt();
    if n > 0.0 {
        [u / n, v / n]
    } else {
        [0.0, 0.0]
    }
}
