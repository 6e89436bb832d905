//! `depth_observer`: the nonlinear depth observer adapted to a moving target (eqs. 6–8 as
//! corrected in `equations.md` §3; De Luca, Oriolo, Robuffo Giordano's construction).
//!
//! State x̂ = (f̂_u, f̂_v, 1/Ẑ), measurement y = f, input u = (v_c − v̂_P, ω_c):
//! x̂̇ = α(x̂, y) u + β, β = (k1 e1, k2 e2, k3 (c1 e1 + c2 e2)), e = y − x̂₁₂,
//! c = (−λu1 + y1u3, −λu2 + y2u3). Discretised by forward Euler with the input held over the
//! sample, then x̂3 is clamped to [1/Z_max, 1/Z_min] (§10).

use nalgebra::{Vector2, Vector3};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

servoflow_core::choice! {
    /// Which estimate the `depth` output carries.
    pub enum Mode {
        /// Ẑ_k = 1/x̂3,k: no direct feedthrough (the reference)
        APriori = "a_priori",
        /// Ẑ = 1/x̂3,k+1, already updated with this tick's input: direct feedthrough (§8)
        APosteriori = "a_posteriori",
    }
}

servoflow_core::params! {
    /// Parameters of [`DepthObserver`].
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// innovation gain on f_u
        k1: f64 = 10.0, unit = "1/s";
        /// innovation gain on f_v
        k2: f64 = 10.0, unit = "1/s";
        /// 1/Z adaptation gain
        k3: f64 = 2e-4, unit = "1/(px²·m²)";
        /// depth clamp, lower bound
        z_min: f64 = 0.05, unit = "m", gt = 0.0;
        /// depth clamp, upper bound
        z_max: f64 = 20.0, unit = "m", gt = 0.0;
        /// initial estimate Ẑ₀
        initial_depth: f64 = 1.0, unit = "m", gt = 0.0;
        /// which estimate the `depth` output carries
        mode: Mode = Mode::APriori;
        /// target points [x, y, z] (only their number N is used: one independent observer per point, multipoint.md §4)
        points: Vec<Vec<f64>> = vec![vec![0.0, 0.0, 0.0]], unit = "m", max_len = crate::ibvs_law::MAX_POINTS;
    }
}

/// The depth observer of §3 as a block: N independent observers (one per point, `multipoint.md`
/// §4) sharing the input u = (v_c − v̂_P, ω_c).
pub struct DepthObserver {
    p: Params,
    n: usize,
    x: Vec<Vector3<f64>>,
    initialised: Vec<bool>,
    excitation: Vec<f64>,
    a_posteriori: bool,
    ports: Ports,
    feature: In,
    twist: In,
    target_velocity: In,
    visible: In,
    depth_out: Out,
    state_out: Out,
    excitation_out: Out,
    clamped_ev: Event,
    nonfinite_ev: Event,
    lost_ev: Event,
}

/// One forward-Euler step of the observer (§3, "Discrete"): returns x̂_{k+1} (unclamped) and ‖c‖.
/// `u` = (v_c − v̂_P, ω_c); `y` the measured feature (px).
pub fn observer_step(
    x: &Vector3<f64>,
    y: &Vector2<f64>,
    u: &[f64; 6],
    p: &Params,
    dt: f64,
) -> (Vector3<f64>, f64) {
    let l = p.focal_px;
    let (y1, y2, z) = (y.x, y.y, x.z);
    let [u1, u2, u3, u4, u5, u6] = *u;
    let (e1, e2) = (y1 - x.x, y2 - x.y);
    let c1 = -l * u1 + y1 * u3;
    let c2 = -l * u2 + y2 * u3;
    let d1 =
        -l * z * u1 + y1 * z * u3 + y1 * y2 / l * u4 - (l + y1 * y1 / l) * u5 + y2 * u6 + p.k1 * e1;
    let d2 =
        -l * z * u2 + y2 * z * u3 + (l + y2 * y2 / l) * u4 - y1 * y2 / l * u5 - y1 * u6 + p.k2 * e2;
    let d3 = z * z * u3 + y2 * z / l * u4 - y1 * z / l * u5 + p.k3 * (c1 * e1 + c2 * e2);
    (
        x + dt * Vector3::new(d1, d2, d3),
        (c1 * c1 + c2 * c2).sqrt(),
    )
}

/// The block type `depth_observer`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "depth_observer",
        "Depth observer for a moving target (§3, eqs. 6–8 corrected): x̂ = (f̂, 1/Ẑ), input u = (v_c − v̂_P, ω_c), forward Euler, \
         1/Ẑ clamped to [1/z_max, 1/z_min]. Without `target_velocity` it is the static-target observer (u = ν). \
         mode = \"a_posteriori\" outputs the depth already updated with this tick's input: it then has direct feedthrough \
         and forms an algebraic loop with the disturbance observer and the law (§8), to be resolved by a fixed_point [[loop]].",
        DepthObserver::new,
    )
}

impl DepthObserver {
    /// An observer with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        if p.z_max <= p.z_min {
            return Err(BuildError::param(
                "z_max",
                format!("must be > z_min = {}, got {}", p.z_min, p.z_max),
            ));
        }
        let n = crate::target_geometry::read_points("points", &p.points)?.len();
        let a_posteriori = p.mode == Mode::APosteriori;
        let mut ports = Ports::new();
        let feature = ports.input(Port::vector(
            "feature",
            2 * n,
            "measured features y = f = (f_u,1, f_v,1, …) (px)",
        ));
        let twist = ports.input(Port::vector(
            "twist",
            6,
            "applied camera twist ν_k = (v_c, ω_c) (m/s, rad/s)",
        ));
        let target_velocity = ports.input(
            Port::vector(
                "target_velocity",
                3,
                "target velocity estimate v̂_P (m/s); unwired = static target",
            )
            .optional(),
        );
        let visible = ports.input(
            Port::vector(
                "visible",
                n,
                "per point: 1 when the feature is measured; 0 holds that point's state",
            )
            .optional(),
        );
        // a posteriori: depth and state already include this tick's step (feature, twist, v̂_P).
        let step_inputs: &[&dyn servoflow_core::block::AnyInput] = if a_posteriori {
            &[&feature, &twist, &target_velocity, &visible]
        } else {
            &[]
        };
        let depth_out = ports.output(
            Port::vector("depth", n, "depth estimates Ẑ_i (m)"),
            step_inputs,
        );
        let state_out = ports.output(
            Port::vector(
                "state",
                3 * n,
                "observer states x̂_i = (f̂_u [px], f̂_v [px], 1/Ẑ [1/m]), point after point",
            ),
            step_inputs,
        );
        let excitation_out = ports.output(
            Port::vector(
                "excitation",
                n,
                "‖c_i‖ of the input over the last sample (px·m/s): persistent excitation when > 0",
            ),
            &[],
        );
        let x0 = Vector3::new(0.0, 0.0, 1.0 / p.initial_depth.clamp(p.z_min, p.z_max));
        Ok(DepthObserver {
            p,
            n,
            x: vec![x0; n],
            initialised: vec![false; n],
            excitation: vec![0.0; n],
            a_posteriori,
            feature,
            twist,
            target_velocity,
            visible,
            depth_out,
            state_out,
            excitation_out,
            clamped_ev: ports.event("depth_clamped"),
            nonfinite_ev: ports.event("input_nonfinite"),
            lost_ev: ports.event("feature_lost"),
            ports,
        })
    }

    /// The shared input u and point i's measurement y_i, if finite.
    fn input(&self, inp: &Inputs, i: usize) -> Option<(Vector2<f64>, [f64; 6])> {
        let f = inp.vector(self.feature);
        let nu = inp.vector(self.twist);
        let mut u = [nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]];
        if inp.is_connected(self.target_velocity) {
            let vp = inp.vector(self.target_velocity);
            for k in 0..3 {
                u[k] -= vp[k];
            }
        }
        let y = Vector2::new(f[2 * i], f[2 * i + 1]);
        (y.iter().all(|x| x.is_finite()) && u.iter().all(|x| x.is_finite())).then_some((y, u))
    }

    /// x̂_i,k+1 from this tick's inputs (clamped), and whether the clamp acted.
    fn next_state(
        &self,
        i: usize,
        y: &Vector2<f64>,
        u: &[f64; 6],
        dt: f64,
    ) -> (Vector3<f64>, f64, bool) {
        let x0 = if self.initialised[i] {
            self.x[i]
        } else {
            Vector3::new(y.x, y.y, self.x[i].z)
        };
        let (mut x1, c) = observer_step(&x0, y, u, &self.p, dt);
        let (lo, hi) = (1.0 / self.p.z_max, 1.0 / self.p.z_min);
        let clamped = !(x1.z >= lo && x1.z <= hi);
        if clamped {
            x1.z = if x1.z.is_nan() {
                x0.z
            } else {
                x1.z.clamp(lo, hi)
            };
        }
        (x1, c, clamped)
    }

    fn lost(&self, inp: &Inputs, i: usize) -> bool {
        inp.is_connected(self.visible) && inp.vector(self.visible)[i] < 0.5
    }
}

impl Block for DepthObserver {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, _: &Setup) -> Result<(), String> {
        let z0 = 1.0 / self.p.initial_depth.clamp(self.p.z_min, self.p.z_max);
        self.x
            .iter_mut()
            .for_each(|x| *x = Vector3::new(0.0, 0.0, z0));
        self.initialised.iter_mut().for_each(|b| *b = false);
        self.excitation.iter_mut().for_each(|c| *c = 0.0);
        Ok(())
    }
    fn output(&mut self, tick: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        for i in 0..self.n {
            let x = if self.a_posteriori && !self.lost(inp, i) {
                match self.input(inp, i) {
                    Some((y, u)) => self.next_state(i, &y, &u, tick.dt).0,
                    None => self.x[i],
                }
            } else {
                self.x[i]
            };
            out.vector(self.depth_out)[i] = 1.0 / x.z;
            out.vector(self.state_out)[3 * i..3 * i + 3].copy_from_slice(x.as_slice());
        }
        out.set(self.excitation_out, &self.excitation);
    }
    fn update(&mut self, tick: &Tick, inp: &Inputs, ev: &mut Events) {
        for i in 0..self.n {
            if self.lost(inp, i) {
                ev.raise(self.lost_ev);
                // Re-initialise the feature part on re-acquisition; keep 1/Ẑ.
                self.initialised[i] = false;
                continue;
            }
            let Some((y, u)) = self.input(inp, i) else {
                ev.raise(self.nonfinite_ev);
                continue;
            };
            let (x1, c, clamped) = self.next_state(i, &y, &u, tick.dt);
            if clamped {
                ev.raise(self.clamped_ev);
            }
            self.x[i] = x1;
            self.excitation[i] = c;
            self.initialised[i] = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Params {
        Params {
            focal_px: 800.0,
            k1: 10.0,
            k2: 10.0,
            k3: 2e-4,
            z_min: 0.05,
            z_max: 20.0,
            initial_depth: 1.0,
            mode: Mode::APriori,
            points: vec![vec![0.0; 3]],
        }
    }

    #[test]
    fn true_state_is_a_fixed_point_of_the_error_dynamics() {
        // With x̂ = x the innovation vanishes and x̂ follows the true dynamics ẋ = α(x, y)u exactly.
        let p = params();
        let (z, f) = (1.3, Vector2::new(40.0, -25.0));
        let x = Vector3::new(f.x, f.y, 1.0 / z);
        let u = [0.05, -0.02, 0.03, 0.01, -0.02, 0.005];
        // Euler is linear in dt, so dt = 1 reads the rate off exactly.
        let (x1, _) = observer_step(&x, &f, &u, &p, 1.0);
        // Compare with the interaction-matrix feature rate.
        let j = crate::interaction::interaction_matrix(&f, z, p.focal_px);
        let fdot = j * nalgebra::Vector6::from_column_slice(&u);
        assert!(((x1.x - x.x) - fdot.x).abs() < 1e-9);
        assert!(((x1.y - x.y) - fdot.y).abs() < 1e-9);
        // 1/Z rate: d(1/Z)/dt = −Ż/Z² with Ż = −u3 − (ω × P)_z.
        let (xx, yy) = (f.x * z / p.focal_px, f.y * z / p.focal_px);
        let zdot = -u[2] - (u[3] * yy - u[4] * xx);
        assert!(((x1.z - x.z) + zdot / (z * z)).abs() < 1e-12);
    }

    #[test]
    fn lyapunov_cross_terms_cancel() {
        // V = ½(e1² + e2² + e3²/k3): V̇ = −k1e1² − k2e2² + g e3²/k3 (§3), checked by finite differences.
        let p = params();
        let (z, f) = (1.2, Vector2::new(60.0, 30.0));
        let x = Vector3::new(f.x, f.y, 1.0 / z);
        let xh = Vector3::new(f.x - 0.7, f.y + 0.4, 1.0 / 1.5);
        let u = [0.08, -0.05, 0.02, 0.01, 0.02, -0.01];
        let h = 1e-7;
        // True state moves with the same input (the observer sees y = x12).
        let j = crate::interaction::interaction_matrix(&f, z, p.focal_px);
        let fdot = j * nalgebra::Vector6::from_column_slice(&u);
        let (xx, yy) = (f.x * z / p.focal_px, f.y * z / p.focal_px);
        let zdot = -u[2] - (u[3] * yy - u[4] * xx);
        let xdot = Vector3::new(fdot.x, fdot.y, -zdot / (z * z));
        let (xh1, _) = observer_step(&xh, &f, &u, &p, h);
        let e0 = x - xh;
        let e1 = (x + h * xdot) - xh1;
        let v = |e: &Vector3<f64>| 0.5 * (e.x * e.x + e.y * e.y + e.z * e.z / p.k3);
        let vdot = (v(&e1) - v(&e0)) / h;
        let g = (x.z + xh.z) * u[2] + (f.y * u[3] - f.x * u[4]) / p.focal_px;
        let want = -p.k1 * e0.x * e0.x - p.k2 * e0.y * e0.y + g * e0.z * e0.z / p.k3;
        assert!(
            (vdot - want).abs() < 1e-3 * want.abs().max(1.0),
            "V̇ {vdot} vs {want}"
        );
    }
}
