//! `ibvs_law`: the IBVS control law, eq. 5 (`equations.md` §2), for N ≥ 1 points
//! (`multipoint.md` §2): ν_k = Ĵ⁺ K e_k + (v̂_P,k, 0), e = f_d − f (2N), Ĵ the stacked 2N × 6
//! interaction matrix chosen by `interaction` (current / desired / mean, ViSP's
//! `setInteractionMatrixType`), Ĵ⁺ the SVD pseudo-inverse with ViSP's 1e-6 relative threshold.
//! For N = 1 it is the closed form Jᵀ(JJᵀ)⁻¹ of §1 (the same matrix). Without the
//! `compensation` input it is the classical law (eq. 4 with a depth source).

use nalgebra::{Vector2, Vector3};
use servoflow_core::{
    Block, BlockType, BuildError, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick,
};

use crate::interaction::{ibvs_command, stacked_interaction};
use crate::pinv::Pinv;
use crate::target_geometry::{desired_from_pose, read_points, read_pose};

servoflow_core::choice! {
    /// Which interaction matrix Ĵ the law inverts (`multipoint.md` §2).
    pub enum Interaction {
        /// Ĵ = J(f_k, Ẑ_k), every tick
        Current = "current",
        /// Ĵ = J(f_d, Z_d), computed once
        Desired = "desired",
        /// Ĵ = ½ (J(f_k, Ẑ_k) + J(f_d, Z_d))
        Mean = "mean",
    }
}

servoflow_core::params! {
    /// Parameters of [`IbvsLaw`].
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// IBVS gain K = k I_2N
        gain: f64 = 1.0, unit = "1/s";
        /// desired features f_d = (f_u,1, f_v,1, …) (centred px; 2N numbers); ignored when desired_pose is set
        desired: Vec<f64> = vec![0.0, 0.0], unit = "px", max_len = 2 * MAX_POINTS;
        /// desired depths Z_d (N numbers; needed by interaction = desired | mean when desired_pose is not set)
        desired_depth: Vec<f64> = Vec::new(), unit = "m", max_len = MAX_POINTS;
        /// desired camera pose relative to the target cdMo [tx, ty, tz, θux, θuy, θuz] (theta-u); empty = use desired
        desired_pose: Vec<f64> = Vec::new(), unit = "m, rad", max_len = 6;
        /// target points [x, y, z] in the target frame (used with desired_pose)
        points: Vec<Vec<f64>> = vec![vec![0.0, 0.0, 0.0]], unit = "m", max_len = MAX_POINTS;
        /// interaction matrix: current J(f, Ẑ), desired J(f_d, Z_d) (once), mean of the two
        interaction: Interaction = Interaction::Current;
        /// depth floor if a depth input is not positive and finite
        z_min: f64 = 0.05, unit = "m", gt = 0.0;
    }
}

/// The largest number of points a block accepts.
pub const MAX_POINTS: usize = 1024;

/// The IBVS law of eq. 5 as a block.
pub struct IbvsLaw {
    p: Params,
    n: usize,
    f_d: Vec<f64>,
    z_d: Vec<f64>,
    j_d: Vec<f64>,
    pinv_d: Vec<f64>,
    j: Vec<f64>,
    ke: Vec<f64>,
    zbuf: Vec<f64>,
    solver: Pinv,
    ports: Ports,
    feature: In,
    depth: In,
    compensation: In,
    visible: In,
    twist: Out,
    error: Out,
    depth_invalid: Event,
    feature_lost: Event,
    input_nonfinite: Event,
}

/// The block type `ibvs_law`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "ibvs_law",
        "IBVS law, eq. 5 for N points: ν = Ĵ⁺·K·e + (v̂_P, 0), e = f_d − f (2N), Ĵ the stacked 2N × 6 interaction matrix \
         (interaction = current J(f, Ẑ) | desired J(f_d, Z_d) | mean), SVD pseudo-inverse with ViSP's 1e-6 threshold \
         (multipoint.md §2). Desired features given (desired, desired_depth) or from a desired pose (desired_pose + points). \
         Without `compensation` it is the classical law. When `visible` is wired, the rows of points marked 0 are dropped; \
         with none left it commands ν = (v̂_P, 0) (§10, feature lost).",
        IbvsLaw::new,
    )
}

/// The desired features f_d (px, 2N) and depths Z_d (m, N or empty when the law needs none):
/// given as `desired`, `desired_depth`, or projected from `desired_pose` and `points`.
fn desired_of(p: &Params) -> Result<(Vec<f64>, Vec<f64>), BuildError> {
    let (f_d, z_d) = if p.desired_pose.is_empty() {
        if p.desired.is_empty() || !p.desired.len().is_multiple_of(2) {
            return Err(BuildError::param(
                "desired",
                format!(
                    "needs 2N numbers (f_u, f_v per point), got {}",
                    p.desired.len()
                ),
            ));
        }
        let n = p.desired.len() / 2;
        if p.interaction != Interaction::Current && p.desired_depth.len() != n {
            return Err(BuildError::param(
                "desired_depth",
                format!(
                    "interaction = \"{}\" needs the {n} desired depths (or a desired_pose), got {}",
                    p.interaction.name(),
                    p.desired_depth.len()
                ),
            ));
        }
        (p.desired.clone(), p.desired_depth.clone())
    } else {
        let pts = read_points("points", &p.points)?;
        desired_from_pose(
            &read_pose("desired_pose", &p.desired_pose)?,
            &pts,
            p.focal_px,
        )?
    };
    if let Some(z) = z_d.iter().find(|z| !(**z > 0.0)) {
        return Err(BuildError::param(
            "desired_depth",
            format!("desired depths must be > 0 m, got {z}"),
        ));
    }
    Ok((f_d, z_d))
}

impl IbvsLaw {
    /// A law with the given params.
    pub fn new(p: Params) -> Result<Self, BuildError> {
        let (f_d, z_d) = desired_of(&p)?;
        let n = f_d.len() / 2;
        let mut solver = Pinv::new(2 * n, 6);
        let (mut j_d, mut pinv_d) = (Vec::new(), Vec::new());
        if p.interaction != Interaction::Current {
            j_d = vec![0.0; 12 * n];
            stacked_interaction(&f_d, &z_d, p.focal_px, &mut j_d);
            pinv_d = vec![0.0; 12 * n];
            solver.matrix(&j_d, 2 * n, &mut pinv_d);
        }
        let mut ports = Ports::new();
        let feature = ports.input(Port::vector(
            "feature",
            2 * n,
            "measured features f = (f_u,1, f_v,1, …) (px)",
        ));
        let depth = ports.input(Port::vector("depth", n, "point depths Ẑ_i used in J (m)"));
        let compensation = ports.input(
            Port::vector(
                "compensation",
                3,
                "target velocity estimate v̂_P (m/s, camera frame); unwired = classical IBVS",
            )
            .optional(),
        );
        let visible = ports.input(
            Port::vector(
                "visible",
                n,
                "per point: 1 when measured, 0 when lost (its rows are dropped); unwired = every point",
            )
            .optional(),
        );
        let twist = ports.output(
            Port::vector(
                "twist",
                6,
                "camera twist ν = (v [m/s], ω [rad/s]), camera frame",
            ),
            &[&feature, &depth, &compensation, &visible],
        );
        let error = ports.output(
            Port::vector("error", 2 * n, "visual error e = f_d − f (px)"),
            &[&feature],
        );
        Ok(IbvsLaw {
            n,
            f_d,
            z_d,
            j_d,
            pinv_d,
            j: vec![0.0; 12 * n],
            ke: vec![0.0; 2 * n],
            zbuf: vec![0.0; n],
            solver,
            p,
            feature,
            depth,
            compensation,
            visible,
            twist,
            error,
            depth_invalid: ports.event("depth_invalid"),
            feature_lost: ports.event("feature_lost"),
            input_nonfinite: ports.event("input_nonfinite"),
            ports,
        })
    }

    /// The desired features f_d (px) and depths Z_d (m; empty when not needed nor given).
    pub fn desired(&self) -> (&[f64], &[f64]) {
        (&self.f_d, &self.z_d)
    }

    /// The single-point law (§2), unchanged from the one-point design.
    fn one_point(&self, f: &[f64], e: &[f64], z: f64, comp: &Vector3<f64>) -> [f64; 6] {
        let f = Vector2::new(f[0], f[1]);
        let e = Vector2::new(e[0], e[1]);
        let g = Vector2::new(self.p.gain, self.p.gain);
        match self.p.interaction {
            Interaction::Current => match ibvs_command(&f, &e, z, self.p.focal_px, &g, comp) {
                Some(nu) => [nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]],
                None => [comp.x, comp.y, comp.z, 0.0, 0.0, 0.0],
            },
            _ => unreachable!("one_point serves the current law only"),
        }
    }

    /// ν = Ĵ⁺ K e (+ compensation) for N points, e = f_d − f; `mask` drops the rows of invisible
    /// points.
    fn stacked(&mut self, f: &[f64], mask: Option<&[f64]>, comp: &Vector3<f64>) -> [f64; 6] {
        let n = self.n;
        let k = self.p.gain;
        for ((o, fd), fi) in self.ke.iter_mut().zip(&self.f_d).zip(f) {
            *o = k * (fd - fi);
        }
        let masked = mask.is_some_and(|m| m.iter().any(|v| *v < 0.5));
        let mut nu = [0.0; 6];
        if self.p.interaction == Interaction::Desired && !masked {
            for (r, o) in nu.iter_mut().enumerate() {
                let row = &self.pinv_d[r * 2 * n..(r + 1) * 2 * n];
                *o = row.iter().zip(&self.ke).map(|(a, b)| a * b).sum();
            }
        } else {
            match self.p.interaction {
                Interaction::Current => {
                    stacked_interaction(f, &self.zbuf, self.p.focal_px, &mut self.j)
                }
                Interaction::Desired => self.j.copy_from_slice(&self.j_d),
                Interaction::Mean => {
                    stacked_interaction(f, &self.zbuf, self.p.focal_px, &mut self.j);
                    for (a, b) in self.j.iter_mut().zip(&self.j_d) {
                        *a = 0.5 * (*a + b);
                    }
                }
            }
            if let (true, Some(m)) = (masked, mask) {
                for (i, vis) in m.iter().enumerate() {
                    if *vis < 0.5 {
                        self.j[12 * i..12 * i + 12]
                            .iter_mut()
                            .for_each(|x| *x = 0.0);
                        self.ke[2 * i] = 0.0;
                        self.ke[2 * i + 1] = 0.0;
                    }
                }
            }
            self.solver.solve(&self.j, 2 * n, &self.ke, &mut nu);
        }
        if !nu.iter().all(|x| x.is_finite()) {
            nu = [0.0; 6];
        }
        nu[0] += comp.x;
        nu[1] += comp.y;
        nu[2] += comp.z;
        nu
    }
}

impl Block for IbvsLaw {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn allocate(&mut self, _: &Setup) -> Result<(), String> {
        Ok(())
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let f = inp.vector(self.feature);
        {
            let e = out.vector(self.error);
            for ((o, fd), fi) in e.iter_mut().zip(&self.f_d).zip(f) {
                *o = fd - fi;
            }
        }
        let comp = if inp.is_connected(self.compensation) {
            let c = inp.vector(self.compensation);
            Vector3::new(c[0], c[1], c[2])
        } else {
            Vector3::zeros()
        };
        let comp = if comp.iter().all(|x| x.is_finite()) {
            comp
        } else {
            ev.raise(self.input_nonfinite);
            Vector3::zeros()
        };
        let mask = inp
            .is_connected(self.visible)
            .then(|| inp.vector(self.visible));
        let all_lost = mask.is_some_and(|m| m.iter().all(|v| *v < 0.5));
        let some_lost = mask.is_some_and(|m| m.iter().any(|v| *v < 0.5));
        for (o, z) in self.zbuf.iter_mut().zip(inp.vector(self.depth)) {
            *o = if *z > 0.0 && z.is_finite() {
                *z
            } else {
                ev.raise(self.depth_invalid);
                self.p.z_min
            };
        }
        let finite = f.iter().all(|x| x.is_finite());
        let hold = [comp.x, comp.y, comp.z, 0.0, 0.0, 0.0];
        let twist = if all_lost || !finite {
            ev.raise(if all_lost {
                self.feature_lost
            } else {
                self.input_nonfinite
            });
            hold
        } else {
            if some_lost {
                ev.raise(self.feature_lost);
            }
            if self.n == 1 && self.p.interaction == Interaction::Current {
                let e = [self.f_d[0] - f[0], self.f_d[1] - f[1]];
                self.one_point(f, &e, self.zbuf[0], &comp)
            } else {
                self.stacked(f, mask, &comp)
            }
        };
        out.set(self.twist, &twist);
    }
}
