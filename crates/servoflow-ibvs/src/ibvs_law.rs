//! `ibvs_law`: the IBVS control law, eq. 5 (`equations.md` §2):
//! ν_k = J_f†(f_k, Ẑ_k) K e_k + (v̂_P,k, 0), e = f_d − f.
//! Without the `compensation` input it is the classical law (eq. 4 with a depth guess).

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;
use servoflow_core::{Block, BlockType, Events, Inputs, Outputs, ParamSpec, PortSpec, Tick};

use crate::interaction::ibvs_command;

/// The IBVS law of eq. 5 as a block.
pub struct IbvsLaw {
    p: Params,
    inputs: Vec<PortSpec>,
    outputs: Vec<PortSpec>,
}

/// Parameters of [`IbvsLaw`].
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// λ, focal length in px.
    pub focal_px: f64,
    /// K = diag(k, k), 1/s.
    pub gain: f64,
    /// Desired feature f_d (centred px).
    pub desired: [f64; 2],
    /// Depth floor used when the depth input is not positive and finite (m).
    pub z_min: f64,
}

const IN_FEATURE: usize = 0;
const IN_DEPTH: usize = 1;
const IN_COMP: usize = 2;
const IN_VISIBLE: usize = 3;

/// The block type `ibvs_law`.
pub fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "ibvs_law",
        "IBVS law, eq. 5: ν = J_f†(f, Ẑ)·K·e + (v̂_P, 0), e = f_d − f (§2). Without `compensation` it is the classical law. \
         When `visible` is wired and 0, it commands ν = (v̂_P, 0) (§10, feature lost).",
        vec![
            ParamSpec::float("focal_px", 800.0, "px", "focal length λ"),
            ParamSpec::float("gain", 1.0, "1/s", "IBVS gain K = diag(k, k)"),
            ParamSpec::array("desired", Some(2), &[0.0, 0.0], "px", "desired feature f_d (centred pixel coordinates)"),
            ParamSpec::float("z_min", 0.05, "m", "depth floor if the depth input is not positive and finite"),
        ],
        |p: Params| {
            if !(p.focal_px > 0.0) {
                return Err("focal_px must be > 0".into());
            }
            Ok(IbvsLaw::new(p))
        },
    )
}

impl IbvsLaw {
    /// A law with the given params.
    pub fn new(p: Params) -> Self {
        IbvsLaw {
            p,
            inputs: vec![
                PortSpec::vector("feature", 2, "measured feature f (px)"),
                PortSpec::vector("depth", 1, "feature depth Ẑ used in J_f (m)"),
                PortSpec::vector(
                    "compensation",
                    3,
                    "target velocity estimate v̂_P (m/s, camera frame); unwired = classical IBVS",
                )
                .optional(),
                PortSpec::vector("visible", 1, "1 when the feature is measured, 0 when lost")
                    .optional(),
            ],
            outputs: vec![
                PortSpec::vector(
                    "twist",
                    6,
                    "camera twist ν = (v [m/s], ω [rad/s]), camera frame",
                ),
                PortSpec::vector("error", 2, "visual error e = f_d − f (px)"),
            ],
        }
    }
}

impl Block for IbvsLaw {
    fn inputs(&self) -> &[PortSpec] {
        &self.inputs
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.outputs
    }
    fn has_update(&self) -> bool {
        false
    }
    fn feedthrough(&self, input: usize, output: usize) -> bool {
        output == 0 || input == IN_FEATURE
    }
    fn events(&self) -> &[&'static str] {
        &["depth_invalid", "feature_lost", "input_nonfinite"]
    }
    fn output(&mut self, _: &Tick, inp: &dyn Inputs, out: &mut Outputs, ev: &mut Events) {
        let f = inp.vector(IN_FEATURE);
        let f = Vector2::new(f[0], f[1]);
        let e = Vector2::new(self.p.desired[0] - f.x, self.p.desired[1] - f.y);
        out.set(1, e.as_slice());
        let comp = if inp.is_connected(IN_COMP) {
            let c = inp.vector(IN_COMP);
            Vector3::new(c[0], c[1], c[2])
        } else {
            Vector3::zeros()
        };
        let comp = if comp.iter().all(|x| x.is_finite()) {
            comp
        } else {
            ev.raise(2);
            Vector3::zeros()
        };
        let lost = inp.is_connected(IN_VISIBLE) && inp.scalar(IN_VISIBLE) < 0.5;
        let mut z = inp.scalar(IN_DEPTH);
        if !(z > 0.0 && z.is_finite()) {
            ev.raise(0);
            z = self.p.z_min;
        }
        let twist = if lost || !f.iter().all(|x| x.is_finite()) {
            ev.raise(if lost { 1 } else { 2 });
            [comp.x, comp.y, comp.z, 0.0, 0.0, 0.0]
        } else {
            let g = Vector2::new(self.p.gain, self.p.gain);
            match ibvs_command(&f, &e, z, self.p.focal_px, &g, &comp) {
                Some(nu) => [nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]],
                None => [comp.x, comp.y, comp.z, 0.0, 0.0, 0.0],
            }
        };
        out.set(0, &twist);
    }
}
