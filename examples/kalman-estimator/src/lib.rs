//! # servoflow-example-kalman
//!
//! A researcher's own target-velocity estimator added to servoflow from a downstream crate,
//! without editing servoflow: the block type `kalman_velocity_estimator`
//! ([`KalmanVelocityEstimator`]), registered by [`register`], and a binary (`servoflow-kalman`)
//! that is the full servoflow CLI over a registry with this block added.
//!
//! ```
//! let mut reg = servoflow::registry();
//! servoflow_example_kalman::register(&mut reg);
//! assert!(reg.get("kalman_velocity_estimator").is_some());
//! ```
#![warn(missing_docs)]
#![forbid(unsafe_code)]

// The guide's code blocks are doctests of this crate.
#[doc = include_str!("../../../docs/extending.md")]
#[cfg(doctest)]
pub struct ExtendingGuide;

use nalgebra::{Matrix2, Vector2, Vector3, Vector6};
use servoflow::core::{
    Block, BlockType, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Registry, Setup, Tick,
};
use servoflow_ibvs::interaction::{interaction_matrix, translational_pinv};

/// Registers every block type of this crate (`kalman_velocity_estimator`).
pub fn register(reg: &mut Registry) {
    reg.register(block_type());
}

servoflow::core::params! {
    /// Parameters of [`KalmanVelocityEstimator`] (the TOML keys of a `kalman_velocity_estimator` block).
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// process noise: PSD of the white image-plane acceleration driving d ((px/s²)² per Hz)
        q: f64 = 1000.0, unit = "px²/s³", min = 0.0;
        /// measurement noise: variance of the measured feature (σ² for σ px)
        r: f64 = 0.25, unit = "px²", gt = 0.0;
        /// standard deviation of the initial target-induced feature velocity
        initial_velocity_std: f64 = 100.0, unit = "px/s", min = 0.0;
        /// depth floor if the depth input is not positive and finite
        z_min: f64 = 0.05, unit = "m", gt = 0.0;
        /// decay time constant of the held estimate while the feature is lost
        lost_time_constant: f64 = 1.0, unit = "s", gt = 0.0;
    }
}

/// The block type `kalman_velocity_estimator` (its schema, doc and constructor).
pub fn block_type() -> BlockType {
    BlockType::of(
        "kalman_velocity_estimator",
        "Kalman target-velocity estimator (constant-velocity model of the target-induced feature motion, \
         in the spirit of ViSP's servoViper850Point2DCamVelocityKalman): state (p, d) per image axis, \
         p_{k+1} = p_k + dt (J_f(f_k, Ẑ_k) ν_k + d_k), d_{k+1} = d_k + w_k, measured f_k = p_k + n_k; \
         v̂_P = −J_v†(f, Ẑ) d̂ (min-norm, ⊥ the ray, as the DOB's v̂_⊥). A drop-in for `disturbance_observer`.",
        |p: Params| Ok(KalmanVelocityEstimator::new(p)),
    )
}

/// A Kalman filter on the feature motion that the camera motion does not explain, giving the
/// target velocity orthogonal to the projection ray. Drop-in for `disturbance_observer`.
///
/// # Model
///
/// The feature of a moving point moves as ḟ = J_f(f, Z) ν − J_v(f, Z) v_P (`equations.md` §1, §4):
/// the camera twist ν (m/s, rad/s) explains J_f ν, and the rest, d = ḟ − J_f(f, Ẑ) ν (px/s), is
/// the *target-induced* image velocity (it also absorbs the effect of a wrong Ẑ). Per image axis
/// the state is x = (p, d): p the predicted feature (px), d the target-induced velocity (px/s),
/// with a constant-velocity model (d is a random walk driven by white acceleration of PSD q):
///
/// ```text
/// p_{k+1} = p_k + dt (J_f(f_k, Ẑ_k) ν_k + d_k)         (known input: the camera-induced motion)
/// d_{k+1} = d_k + w_k,                                  F = [[1, dt], [0, 1]]
/// Q = q [[dt³/3, dt²/2], [dt²/2, dt]]                   q in px²/s³
/// f_k = p_k + n_k,  n_k ~ N(0, r)                       H = [1, 0], r in px²
/// ```
///
/// Both axes have the same F, H, Q and R, so they share one 2×2 covariance P and one gain K:
/// the filter costs one scalar Riccati step per tick. At tick k:
///
/// ```text
/// ε_k  = f_k − p_{k|k−1}                                innovation, px
/// K_k  = P_{k|k−1} Hᵀ / (H P_{k|k−1} Hᵀ + r)             (computed in the previous update)
/// d̂_k  = d_{k|k−1} + K_k[1] ε_k                          posterior velocity, px/s
/// v̂_P  = −J_v†(f_k, Ẑ_k) d̂_k = −Ẑ Aᵀ(AAᵀ)⁻¹ d̂_k          m/s, camera frame, ⊥ the ray
/// ```
///
/// J_v(f, Z) = A(f)/Z with A = [[−λ, 0, f_u], [0, −λ, f_v]]; the minus sign is the DOB's (§4: d ≈
/// −J_v v_P when Ẑ = Z), and J_v† gives the minimum-norm solution, so the along-ray component is
/// zero, exactly as the DOB's v̂_⊥. This is the measured-feature-change form of ViSP's example
/// (which filters the difference quotient (f_k − f_{k−1})/dt − J_f ν): measuring the position
/// keeps the measurement noise white (a difference quotient of white pixel noise is not), so r
/// is simply σ² of the camera's pixel noise. The steady-state filter is a second-order observer
/// with natural frequency ω_n ≈ (q/(r·dt))^{1/4} rad/s (the continuous Kalman–Bucy filter with
/// measurement noise density r·dt; damping 1/√2), so its bandwidth depends on the sample time: at
/// dt = 0.01 s and r = 0.25 px², q = 10, 100, 1000, 10⁴ px²/s³ give ω_n ≈ 8, 14, 25, 45 rad/s.
/// Unlike the DOB (a first-order low-pass of d at h), it has no steady-state lag on a velocity
/// that changes linearly in time, which is why it tracks with less lag at equal noise.
///
/// # Ports, feedthrough, events
///
/// Inputs `feature` (2, px), `depth` (1, m), `twist` (6, m/s and rad/s), `visible` (1, optional);
/// outputs `velocity` (3, m/s) = v̂_P and `image_velocity` (2, px/s) = d̂. The outputs use this
/// tick's feature (the innovation) and visibility, and `velocity` also this tick's depth (J_v†),
/// so those are direct feedthrough; the twist enters only the prediction in `update`, so it is
/// not: this block creates no more algebraic loops than the DOB does.
///
/// While `visible` < 0.5 the filter only predicts: the held v̂_P and d decay with
/// `lost_time_constant`, P grows, and on re-acquisition p restarts at the measured feature.
/// Non-finite inputs skip the tick (event `input_nonfinite`); a depth that is not positive and
/// finite is replaced by `z_min`.
pub struct KalmanVelocityEstimator {
    p: Params,
    /// Predicted feature p_{k|k−1}, px.
    pos: Vector2<f64>,
    /// Predicted target-induced image velocity d_{k|k−1}, px/s.
    vel: Vector2<f64>,
    /// Shared per-axis covariance of (p, d), [px², px²/s; px²/s, px²/s²].
    cov: Matrix2<f64>,
    /// Gain for the next measurement, (px/px, 1/s).
    gain: Vector2<f64>,
    initialised: bool,
    lost: bool,
    v_hold: Vector3<f64>,
    d_hold: Vector2<f64>,
    ports: Ports,
    feature: In,
    depth: In,
    twist: In,
    visible: In,
    velocity: Out,
    image_velocity: Out,
    lost_ev: Event,
    nonfinite_ev: Event,
}

impl KalmanVelocityEstimator {
    /// A filter with the given params (state set in [`Block::allocate`] and on the first sample).
    pub fn new(p: Params) -> Self {
        let mut ports = Ports::new();
        let feature = ports.input(Port::vector("feature", 2, "measured feature f (px)"));
        let depth = ports.input(Port::scalar("depth", "depth estimate Ẑ (m)"));
        let twist = ports.input(Port::vector(
            "twist",
            6,
            "applied camera twist ν (m/s, rad/s)",
        ));
        let visible =
            ports.input(Port::scalar("visible", "1 when the feature is measured").optional());
        // The innovation uses this tick's feature, J_v† (velocity only) this tick's depth, and a
        // lost feature switches to the held estimate; the twist only enters the prediction.
        let velocity = ports.output(
            Port::vector(
                "velocity",
                3,
                "v̂_P: target velocity orthogonal to the ray (m/s, camera frame)",
            ),
            &[&feature, &depth, &visible],
        );
        let image_velocity = ports.output(
            Port::vector(
                "image_velocity",
                2,
                "d̂: target-induced feature velocity (px/s)",
            ),
            &[&feature, &visible],
        );
        KalmanVelocityEstimator {
            p,
            pos: Vector2::zeros(),
            vel: Vector2::zeros(),
            cov: Matrix2::zeros(),
            gain: Vector2::zeros(),
            initialised: false,
            lost: false,
            v_hold: Vector3::zeros(),
            d_hold: Vector2::zeros(),
            feature,
            depth,
            twist,
            visible,
            velocity,
            image_velocity,
            lost_ev: ports.event("feature_lost"),
            nonfinite_ev: ports.event("input_nonfinite"),
            ports,
        }
    }

    fn depth(&self, inp: &Inputs) -> f64 {
        let z = inp.scalar(self.depth);
        if z > 0.0 && z.is_finite() {
            z
        } else {
            self.p.z_min
        }
    }

    fn lost(&self, inp: &Inputs) -> bool {
        inp.is_connected(self.visible) && inp.scalar(self.visible) < 0.5
    }

    /// Posterior velocity d̂_k for the measurement f (uses the stored gain; no state change).
    fn posterior_velocity(&self, f: &Vector2<f64>) -> Vector2<f64> {
        self.vel + self.gain.y * (f - self.pos)
    }

    /// v̂_P = −J_v†(f, Ẑ) d̂ (zero if the pseudo-inverse does not exist).
    fn to_velocity(&self, f: &Vector2<f64>, z: f64, d: &Vector2<f64>) -> Vector3<f64> {
        match translational_pinv(f, z, self.p.focal_px) {
            Some(pinv) => -(pinv * d),
            None => Vector3::zeros(),
        }
    }

    /// The gain K = P Hᵀ/(H P Hᵀ + r) for the current prior covariance.
    fn next_gain(&self) -> Vector2<f64> {
        let s = self.cov[(0, 0)] + self.p.r;
        Vector2::new(self.cov[(0, 0)] / s, self.cov[(1, 0)] / s)
    }

    /// Time update over dt: P ← F P Fᵀ + Q.
    fn predict_cov(&mut self, dt: f64) {
        let f = Matrix2::new(1.0, dt, 0.0, 1.0);
        let q = self.p.q * Matrix2::new(dt * dt * dt / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt);
        self.cov = f * self.cov * f.transpose() + q;
    }

    fn reset(&mut self) {
        self.initialised = false;
        self.lost = false;
        self.pos = Vector2::zeros();
        self.vel = Vector2::zeros();
        self.cov = Matrix2::zeros();
        self.gain = Vector2::zeros();
        self.v_hold = Vector3::zeros();
        self.d_hold = Vector2::zeros();
    }
}

fn read2(v: &[f64]) -> Vector2<f64> {
    Vector2::new(v[0], v[1])
}

impl Block for KalmanVelocityEstimator {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, _setup: &Setup) -> Result<(), String> {
        self.reset();
        Ok(())
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let f = read2(inp.vector(self.feature));
        if !self.initialised || self.lost(inp) || self.lost || !f.iter().all(|x| x.is_finite()) {
            out.set(self.velocity, self.v_hold.as_slice());
            out.set(self.image_velocity, self.d_hold.as_slice());
            return;
        }
        let d = self.posterior_velocity(&f);
        let v = self.to_velocity(&f, self.depth(inp), &d);
        out.set(self.velocity, v.as_slice());
        out.set(self.image_velocity, d.as_slice());
    }
    fn update(&mut self, tick: &Tick, inp: &Inputs, ev: &mut Events) {
        let dt = tick.dt;
        if self.lost(inp) {
            ev.raise(self.lost_ev);
            self.lost = true;
            let decay = (-dt / self.p.lost_time_constant).exp();
            self.v_hold *= decay;
            self.d_hold *= decay;
            self.vel *= decay;
            self.predict_cov(dt);
            return;
        }
        let f = read2(inp.vector(self.feature));
        let nu = Vector6::from_column_slice(inp.vector(self.twist));
        if !f.iter().chain(nu.iter()).all(|x| x.is_finite()) {
            ev.raise(self.nonfinite_ev);
            return;
        }
        let z = self.depth(inp);
        if !self.initialised {
            // First sample: p = f (variance r), d = 0 (variance initial_velocity_std²).
            self.pos = f;
            self.vel = Vector2::zeros();
            self.cov = Matrix2::new(
                self.p.r,
                0.0,
                0.0,
                self.p.initial_velocity_std * self.p.initial_velocity_std,
            );
            self.initialised = true;
        } else if self.lost {
            // Re-acquisition: restart p at the measurement, keep the (decayed) velocity.
            self.pos = f;
            self.cov[(0, 0)] = self.p.r;
            self.cov[(0, 1)] = 0.0;
            self.cov[(1, 0)] = 0.0;
            self.lost = false;
        } else {
            // Measurement update with the gain computed at the last prediction.
            let k = self.gain;
            let eps = f - self.pos;
            self.pos += k.x * eps;
            self.vel += k.y * eps;
            let s = self.cov[(0, 0)] + self.p.r;
            self.cov -= (k * k.transpose()) * s;
            self.cov = 0.5 * (self.cov + self.cov.transpose());
        }
        self.d_hold = self.vel;
        self.v_hold = self.to_velocity(&f, z, &self.vel);
        // Time update: p += dt (J_f(f, Ẑ) ν + d), d constant, P ← F P Fᵀ + Q.
        let j = interaction_matrix(&f, z, self.p.focal_px);
        self.pos += dt * (j * nu + self.vel);
        self.predict_cov(dt);
        self.gain = self.next_gain();
        let sane = self
            .pos
            .iter()
            .chain(self.vel.iter())
            .chain(self.cov.iter())
            .chain(self.v_hold.iter())
            .all(|x| x.is_finite());
        if !sane {
            self.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use servoflow_ibvs::interaction::{ray, translational_jacobian};

    fn params() -> Params {
        Params {
            focal_px: 800.0,
            q: 1000.0,
            r: 0.25,
            initial_velocity_std: 100.0,
            z_min: 0.05,
            lost_time_constant: 1.0,
        }
    }

    #[test]
    fn estimate_is_orthogonal_to_the_ray_and_inverts_j_v() {
        let kf = KalmanVelocityEstimator::new(params());
        let f = Vector2::new(120.0, -40.0);
        let d = Vector2::new(30.0, 12.0);
        let v = kf.to_velocity(&f, 1.3, &d);
        assert!(v.dot(&ray(&f, 800.0)).abs() < 1e-12);
        // J_v v̂ = −d: the estimate explains the target-induced motion.
        let back = translational_jacobian(&f, 1.3, 800.0) * v;
        assert!((back + d).norm() < 1e-9, "{back} vs {d}");
    }

    #[test]
    fn steady_state_gain_matches_the_bandwidth_estimate() {
        // Iterate the Riccati recursion to steady state: the velocity gain K_d ≈ ω_n² dt with
        // ω_n ≈ (q/(r·dt))^{1/4} (the Kalman–Bucy filter of the same model).
        let mut kf = KalmanVelocityEstimator::new(params());
        kf.cov = Matrix2::new(0.25, 0.0, 0.0, 1e4);
        let dt = 0.01;
        for _ in 0..5000 {
            kf.gain = kf.next_gain();
            let s = kf.cov[(0, 0)] + kf.p.r;
            kf.cov -= (kf.gain * kf.gain.transpose()) * s;
            kf.predict_cov(dt);
        }
        let k = kf.next_gain();
        // Continuous equivalent: K_p ≈ √2 ω_n dt, K_d ≈ ω_n² dt.
        let wn = (k.y / dt).sqrt();
        let want = (1000.0f64 / (0.25 * dt)).powf(0.25);
        assert!((wn / want - 1.0).abs() < 0.15, "ω_n {wn} vs {want}");
    }
}
