//! `disturbance_observer`: the target-velocity disturbance observer (eqs. 9–10, sign corrected,
//! `equations.md` §4).
//!
//! ẇ = J_f(f, Ẑ) ν + h (f − w), r = f − w, v̂_⊥ = −J_v†(f, Ẑ) h r.
//! Discrete (forward Euler, pole 1 − h·dt): r_k = f_k − w_k, v̂_⊥,k = −J_v†(f_k, Ẑ_k) h r_k,
//! w_{k+1} = w_k + dt [J_f(f_k, Ẑ_k) ν_k + h r_k]. The estimate is the component of v_P
//! orthogonal to the target ray, low-pass filtered at h.

use nalgebra::{Vector2, Vector3, Vector6};
use servoflow_core::{
    Block, BlockType, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::interaction::{interaction_matrix, translational_jacobian, translational_pinv};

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
    }
}

/// The disturbance observer of §4 as a block.
pub struct DisturbanceObserver {
    p: Params,
    h: f64,
    w: Vector2<f64>,
    initialised: bool,
    lost: bool,
    v_hold: Vector3<f64>,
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
        "Disturbance observer (§4, eqs. 9–10 sign-corrected): ẇ = J_f(f, Ẑ)ν + h(f − w), v̂_⊥ = −J_v†(f, Ẑ)·h·(f − w). \
         Estimates v_P orthogonal to the target ray, low-passed at h. When `visible` is 0 it freezes w and decays \
         v̂ with time constant 1/h (§10).",
        |p: Params| Ok(DisturbanceObserver::new(p)),
    )
}

impl DisturbanceObserver {
    /// A DOB with the given params.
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
        let velocity = ports.output(
            Port::vector(
                "velocity",
                3,
                "v̂_⊥: target velocity orthogonal to the ray (m/s, camera frame)",
            ),
            &[&feature, &depth, &visible],
        );
        let residual = ports.output(
            Port::vector("residual", 2, "r = f − w (px)"),
            &[&feature, &depth, &visible],
        );
        DisturbanceObserver {
            h: p.bandwidth,
            p,
            w: Vector2::zeros(),
            initialised: false,
            lost: false,
            v_hold: Vector3::zeros(),
            feature,
            depth,
            twist,
            visible,
            velocity,
            residual,
            lost_ev: ports.event("feature_lost"),
            nonfinite_ev: ports.event("input_nonfinite"),
            ports,
        }
    }

    fn depth(&self, inp: &dyn Inputs) -> f64 {
        let z = inp.scalar(self.depth);
        if z > 0.0 && z.is_finite() {
            z
        } else {
            self.p.z_min
        }
    }

    fn estimate(&self, f: &Vector2<f64>, z: f64) -> (Vector3<f64>, Vector2<f64>) {
        let r = if self.initialised {
            f - self.w
        } else {
            Vector2::zeros()
        };
        match translational_pinv(f, z, self.p.focal_px) {
            Some(p) => (-(p * (self.h * r)), r),
            None => (Vector3::zeros(), r),
        }
    }

    fn lost(&self, inp: &dyn Inputs) -> bool {
        inp.is_connected(self.visible) && inp.scalar(self.visible) < 0.5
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
    fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        let f = read2(inp.vector(self.feature));
        if self.lost(inp) || !f.iter().all(|x| x.is_finite()) {
            out.set(self.velocity, self.v_hold.as_slice());
            out.set(self.residual, &[0.0, 0.0]);
            return;
        }
        let (v, r) = self.estimate(&f, self.depth(inp));
        out.set(self.velocity, v.as_slice());
        out.set(self.residual, r.as_slice());
    }
    fn update(&mut self, tick: &Tick, inp: &dyn Inputs, ev: &mut Events) {
        let f = read2(inp.vector(self.feature));
        let nu = Vector6::from_column_slice(inp.vector(self.twist));
        let z = self.depth(inp);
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
            // (r = −J_v v̂ / h), or from zero on the first sample.
            let r = if self.lost && self.h > 0.0 {
                -(translational_jacobian(&f, z, self.p.focal_px) * self.v_hold) / self.h
            } else {
                Vector2::zeros()
            };
            self.w = f - r;
            self.initialised = true;
            self.lost = false;
        }
        let (v, r) = self.estimate(&f, z);
        self.v_hold = v;
        let j = interaction_matrix(&f, z, self.p.focal_px);
        self.w += tick.dt * (j * nu + self.h * r);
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
        let mut d = DisturbanceObserver::new(Params {
            focal_px: 800.0,
            bandwidth: 5.0,
            discretisation: Discretisation::Euler,
            z_min: 0.05,
        });
        d.initialised = true;
        d.w = Vector2::new(10.0, 4.0);
        let f = Vector2::new(12.0, 3.0);
        let (v, _) = d.estimate(&f, 1.1);
        assert!(v.dot(&ray(&f, 800.0)).abs() < 1e-15);
        assert!(v.norm() > 0.0);
    }
}
