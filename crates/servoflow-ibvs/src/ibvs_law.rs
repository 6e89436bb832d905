//! `ibvs_law`: the IBVS control law, eq. 5 (`equations.md` §2):
//! ν_k = J_f†(f_k, Ẑ_k) K e_k + (v̂_P,k, 0), e = f_d − f.
//! Without the `compensation` input it is the classical law (eq. 4 with a depth guess).

use nalgebra::{Vector2, Vector3};
use servoflow_core::{
    Block, BlockType, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Tick,
};

use crate::interaction::ibvs_command;

servoflow_core::params! {
    /// Parameters of [`IbvsLaw`].
    pub struct Params {
        /// focal length λ
        focal_px: f64 = 800.0, unit = "px", gt = 0.0;
        /// IBVS gain K = diag(k, k)
        gain: f64 = 1.0, unit = "1/s";
        /// desired feature f_d (centred pixel coordinates)
        desired: [f64; 2] = [0.0, 0.0], unit = "px";
        /// depth floor if the depth input is not positive and finite
        z_min: f64 = 0.05, unit = "m", gt = 0.0;
    }
}

/// The IBVS law of eq. 5 as a block.
pub struct IbvsLaw {
    p: Params,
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
        "IBVS law, eq. 5: ν = J_f†(f, Ẑ)·K·e + (v̂_P, 0), e = f_d − f (§2). Without `compensation` it is the classical law. \
         When `visible` is wired and 0, it commands ν = (v̂_P, 0) (§10, feature lost).",
        |p: Params| Ok(IbvsLaw::new(p)),
    )
}

impl IbvsLaw {
    /// A law with the given params.
    pub fn new(p: Params) -> Self {
        let mut ports = Ports::new();
        let feature = ports.input(Port::vector("feature", 2, "measured feature f (px)"));
        let depth = ports.input(Port::scalar("depth", "feature depth Ẑ used in J_f (m)"));
        let compensation = ports.input(
            Port::vector(
                "compensation",
                3,
                "target velocity estimate v̂_P (m/s, camera frame); unwired = classical IBVS",
            )
            .optional(),
        );
        let visible = ports.input(
            Port::scalar("visible", "1 when the feature is measured, 0 when lost").optional(),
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
            Port::vector("error", 2, "visual error e = f_d − f (px)"),
            &[&feature],
        );
        IbvsLaw {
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
        }
    }
}

impl Block for IbvsLaw {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, ev: &mut Events) {
        let f = inp.vector(self.feature);
        let f = Vector2::new(f[0], f[1]);
        let e = Vector2::new(self.p.desired[0] - f.x, self.p.desired[1] - f.y);
        out.set(self.error, e.as_slice());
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
        let lost = inp.is_connected(self.visible) && inp.scalar(self.visible) < 0.5;
        let mut z = inp.scalar(self.depth);
        if !(z > 0.0 && z.is_finite()) {
            ev.raise(self.depth_invalid);
            z = self.p.z_min;
        }
        let twist = if lost || !f.iter().all(|x| x.is_finite()) {
            ev.raise(if lost {
                self.feature_lost
            } else {
                self.input_nonfinite
            });
            [comp.x, comp.y, comp.z, 0.0, 0.0, 0.0]
        } else {
            let g = Vector2::new(self.p.gain, self.p.gain);
            match ibvs_command(&f, &e, z, self.p.focal_px, &g, &comp) {
                Some(nu) => [nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]],
                None => [comp.x, comp.y, comp.z, 0.0, 0.0, 0.0],
            }
        };
        out.set(self.twist, &twist);
    }
}
