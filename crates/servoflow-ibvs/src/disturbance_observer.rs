//! `disturbance_observer`: the target-velocity disturbance observer (eqs. 9–10, sign corrected,
//! `equations.md` §4), stacked over N points (`multipoint.md` §4).
//!
//! Per point ẇ_i = J_f(f_i, Ẑ_i) ν + h (f_i − w_i); r = f − w (2N); v̂_P = −J_v(f, Ẑ)⁺ h r.
//! Discrete (forward Euler, pole 1 − h·dt): r_k = f_k − w_k, v̂_k = −J_v⁺(f_k, Ẑ_k) h r_k,
//! w_{k+1} = w_k + dt [J(f_k, Ẑ_k) ν_k + h r_k]. For N = 1, J_v⁺ is the closed form
//! Z Aᵀ(AAᵀ)⁻¹ and the estimate is v̂_⊥, the component of v_P orthogonal to the ray; for N ≥ 2
//! points not on one ray, J_v (2N × 3) has rank 3 and the SVD least-squares solution (ViSP's
//! 1e-6 threshold) estimates all three components, the along-ray one included.

use nalgebra::{Vector2, Vector3, Vector6};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::interaction::{
    interaction_matrix, stacked_translational, translational_jacobian, translational_pinv,
};
use crate::pinv::Pinv;

servoflow_core::choice! {
    /// How the observer's pole is discretised.
    pub enum Discretisation {
        /// forward Euler, pole 1 − h·dt (the reference)
        Euler = "euler",
        /// exact zero-order hold, pole e^{−h·dt}: h replaced by (1 − e^{−h·dt})/dt
        Zoh = "zoh",
    }
}

servoflow_core::params! {
    /// Parameters of [`DisturbanceObserver`].
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// DOB bandwidth h (H = hI; time constant 1/h)
        bandwidth: f64 = 5.0, unit = "rad/s", min = 0.0;
        /// euler: pole 1 − h·dt (reference); zoh: exact ZOH pole e^{−h·dt}
        discretisation: Discretisation = Discretisation::Euler;
        /// depth floor if the depth input is not positive and finite
        z_min: f64 = 0.05, unit = "m", gt = 0.0;
        /// target points [x, y, z] (only their number N is used; the DOB is stacked over them, multipoint.md §4)
        points: Vec<Vec<f64>> = vec![vec![0.0, 0.0, 0.0]], unit = "m", max_len = crate::ibvs_law::MAX_POINTS;
    }
}

/// The disturbance observer of §4 as a block, stacked over N points.
pub struct DisturbanceObserver {
    p: Params,
    n: usize,
    h: f64,
    w: Vec<f64>,
    initialised: bool,
    lost: bool,
    v_hold: Vector3<f64>,
    zbuf: Vec<f64>,
    rbuf: Vec<f64>,
    hr: Vec<f64>,
    jv: Vec<f64>,
    solver: Pinv,
    ports: Ports,
    feature: In,
    depth: In,
    twist: In,
    visible: In,
    velocity: Out,
    residual: Out,
    lost_ev: Event,
    nonfinite_ev: Event,
}

/// The block type `disturbance_observer`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "disturbance_observer",
        "Disturbance observer (§4, eqs. 9–10 sign-corrected), stacked over N points (multipoint.md §4): \
         ẇ_i = J_f(f_i, Ẑ_i)ν + h(f_i − w_i), v̂_P = −J_v(f, Ẑ)⁺·h·(f − w). N = 1: v̂_⊥, orthogonal to the ray; N ≥ 2: \
         all three components (SVD least squares). Low-passed at h. When `visible` marks a point 0 it freezes w and \
         decays v̂ with time constant 1/h (§10).",
        DisturbanceObserver::new,
    )
}

impl DisturbanceObserver {
    /// A DOB with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let n = crate::target_geometry::read_points("points", &p.points)?.len();
        let mut ports = Ports::new();
        let feature = ports.input(Port::vector(
            "feature",
            2 * n,
            "measured features f = (f_u,1, f_v,1, …) (px)",
        ));
        let depth = ports.input(Port::vector("depth", n, "depth estimates Ẑ_i (m)"));
        let twist = ports.input(Port::vector(
            "twist",
            6,
            "applied camera twist ν (m/s, rad/s)",
        ));
        let visible = ports.input(
            Port::vector("visible", n, "per point: 1 when the feature is measured").optional(),
        );
        let velocity = ports.output(
            Port::vector(
                "velocity",
                3,
                "v̂_P: target velocity estimate (m/s, camera frame); orthogonal to the ray for N = 1",
            ),
            &[&feature, &depth, &visible],
        );
        let residual = ports.output(
            Port::vector("residual", 2 * n, "r = f − w (px)"),
            &[&feature, &depth, &visible],
        );
        Ok(DisturbanceObserver {
            h: p.bandwidth,
            p,
            n,
            w: vec![0.0; 2 * n],
            initialised: false,
            lost: false,
            v_hold: Vector3::zeros(),
            zbuf: vec![0.0; n],
            rbuf: vec![0.0; 2 * n],
            hr: vec![0.0; 2 * n],
            jv: vec![0.0; 6 * n],
            solver: Pinv::new(2 * n, 3),
            feature,
            depth,
            twist,
            visible,
            velocity,
            residual,
            lost_ev: ports.event("feature_lost"),
            nonfinite_ev: ports.event("input_nonfinite"),
            ports,
        })
    }

    fn depths(&mut self, inp: &Inputs) {
        for (o, z) in self.zbuf.iter_mut().zip(inp.vector(self.depth)) {
            *o = if *z > 0.0 && z.is_finite() {
                *z
            } else {
                self.p.z_min
            };
        }
    }

    /// v̂ from f and the depths in `zbuf`; the residual r goes to `rbuf`.
    fn estimate(&mut self, f: &[f64]) -> Vector3<f64> {
        for (i, r) in self.rbuf.iter_mut().enumerate() {
            *r = if self.initialised {
                f[i] - self.w[i]
            } else {
                0.0
            };
        }
        if self.n == 1 {
            let (fv, r) = (read2(f), read2(&self.rbuf));
            return match translational_pinv(&fv, self.zbuf[0], self.p.focal_px) {
                Some(p) => -(p * (self.h * r)),
                None => Vector3::zeros(),
            };
        }
        stacked_translational(f, &self.zbuf, self.p.focal_px, &mut self.jv);
        for (o, r) in self.hr.iter_mut().zip(&self.rbuf) {
            *o = self.h * r;
        }
        let mut x = [0.0; 3];
        self.solver.solve(&self.jv, 2 * self.n, &self.hr, &mut x);
        let v = -Vector3::new(x[0], x[1], x[2]);
        if v.iter().all(|z| z.is_finite()) {
            v
        } else {
            Vector3::zeros()
        }
    }

    fn lost(&self, inp: &Inputs) -> bool {
        inp.is_connected(self.visible) && inp.vector(self.visible).iter().any(|v| *v < 0.5)
    }
}

fn read2(v: &[f64]) -> Vector2<f64> {
    Vector2::new(v[0], v[1])
}

impl Block for DisturbanceObserver {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        self.h = if self.p.discretisation == Discretisation::Zoh && setup.dt > 0.0 {
            (1.0 - (-self.p.bandwidth * setup.dt).exp()) / setup.dt
        } else {
            self.p.bandwidth
        };
        self.initialised = false;
        self.lost = false;
        self.v_hold = Vector3::zeros();
        Ok(())
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let f = inp.vector(self.feature);
        if self.lost(inp) || !f.iter().all(|x| x.is_finite()) {
            out.set(self.velocity, self.v_hold.as_slice());
            out.vector(self.residual).iter_mut().for_each(|r| *r = 0.0);
            return;
        }
        self.depths(inp);
        let v = self.estimate(f);
        out.set(self.velocity, v.as_slice());
        out.set(self.residual, &self.rbuf);
    }
    fn update(&mut self, tick: &Tick, inp: &Inputs, ev: &mut Events) {
        let f = inp.vector(self.feature);
        let nu = Vector6::from_column_slice(inp.vector(self.twist));
        self.depths(inp);
        if self.lost(inp) {
            ev.raise(self.lost_ev);
            self.lost = true;
            self.v_hold *= 1.0 - self.h * tick.dt;
            return;
        }
        if !f.iter().chain(nu.iter()).all(|x| x.is_finite()) {
            ev.raise(self.nonfinite_ev);
            return;
        }
        if self.lost || !self.initialised {
            // (Re-)acquisition: start w so that the estimate continues from the held one
            // (r_i = −J_v(f_i, Ẑ_i) v̂ / h), or from zero on the first sample.
            for i in 0..self.n {
                let fi = Vector2::new(f[2 * i], f[2 * i + 1]);
                let r = if self.lost && self.h > 0.0 {
                    -(translational_jacobian(&fi, self.zbuf[i], self.p.focal_px) * self.v_hold)
                        / self.h
                } else {
                    Vector2::zeros()
                };
                let w = fi - r;
                self.w[2 * i] = w.x;
                self.w[2 * i + 1] = w.y;
            }
            self.initialised = true;
            self.lost = false;
        }
        self.v_hold = self.estimate(f);
        for i in 0..self.n {
            let fi = Vector2::new(f[2 * i], f[2 * i + 1]);
            let r = Vector2::new(self.rbuf[2 * i], self.rbuf[2 * i + 1]);
            let j = interaction_matrix(&fi, self.zbuf[i], self.p.focal_px);
            let mut w = Vector2::new(self.w[2 * i], self.w[2 * i + 1]);
            w += tick.dt * (j * nu + self.h * r);
            self.w[2 * i] = w.x;
            self.w[2 * i + 1] = w.y;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interaction::{ibvs_command, ray};

    #[test]
    fn compensated_loop_identity() {
        // §4 (V11): with ν from eq. 5 and v̂_P = v̂_⊥, J_f(Ẑ)ν = K e − h r, so
        // w_{k+1} = w_k + dt·K·e_k exactly, for any Ẑ and h.
        let lambda = 800.0;
        for (zh, h) in [(0.7, 5.0), (1.226, 1.0), (2.5, 12.0)] {
            let f = Vector2::new(35.0, -18.0);
            let w = Vector2::new(33.5, -17.2);
            let r = f - w;
            let v_perp = -(translational_pinv(&f, zh, lambda).unwrap() * (h * r));
            let e = -f;
            let k = Vector2::new(1.0, 1.0);
            let nu = ibvs_command(&f, &e, zh, lambda, &k, &v_perp).unwrap();
            let dt = 0.01;
            let w_next = w + dt * (interaction_matrix(&f, zh, lambda) * nu + h * r);
            let want = w + dt * e;
            assert!(
                (w_next - want).norm() < 1e-10,
                "Ẑ {zh}, h {h}: {w_next} vs {want}"
            );
        }
    }

    #[test]
    fn estimate_is_orthogonal_to_the_ray() {
        let mut d = DisturbanceObserver::new(Params::default()).unwrap();
        d.initialised = true;
        d.w = vec![10.0, 4.0];
        d.zbuf = vec![1.1];
        let f = Vector2::new(12.0, 3.0);
        let v = d.estimate(f.as_slice());
        assert!(v.dot(&ray(&f, 800.0)).abs() < 1e-15);
        assert!(v.norm() > 0.0);
    }
}
