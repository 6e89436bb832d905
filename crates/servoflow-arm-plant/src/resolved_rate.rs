//! `resolved_rate`: joint rates from a camera twist, `q̇ = (cVe·eJe)⁺ ν` (arm.md §1), with
//! damped least squares near singularities (`servoflow_arm::resolved_rate`).
//!
//! Fed by an IBVS law's twist `ν = −λ L⁺ e` and the arm's `jacobian` output, this gives ViSP's
//! `EYEINHAND_L_cVe_eJe` law `q̇ = −λ (L·cVe·eJe)⁺ e` exactly whenever L has full column rank
//! (N ≥ 3 points in general position) and `cVe·eJe` is invertible (no damping): then
//! `(L cVe eJe)⁺ = (cVe eJe)⁻¹ L⁺`. With one point (L is 2×6) the composition is the minimum-norm
//! twist in camera space, mapped exactly to joint space (not ViSP's minimum norm in joint space).
//!
//! Damping: for `w = |det(cVe eJe)| ≥ w_switch` the exact inverse; below, `λ² = λ_max²(1 − w/w_switch)²`
//! (continuous at the switch) and the event `damped`.

use nalgebra::{Matrix6, Vector6};
use servoflow_arm::DampingPolicy;
use servoflow_core::{
    Block, BlockType, Event, Events, In, Inputs, Out, Outputs, Port, Ports, Tick,
};

servoflow_core::params! {
    /// Parameters of [`ResolvedRate`].
    pub struct Params {
        /// manipulability |det(cVe eJe)| below which damped least squares switches on
        w_switch: f64 = 2e-3, unit = "m³", min = 0.0;
        /// damping factor λ reached at w = 0
        lambda_max: f64 = 0.05, min = 0.0;
    }
}

/// The resolved-rate block.
pub struct ResolvedRate {
    policy: DampingPolicy,
    ports: Ports,
    twist: In,
    jacobian: In,
    qdot: Out,
    manipulability: Out,
    damping: Out,
    damped: Event,
}

/// The block type `resolved_rate`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "resolved_rate",
        "Resolved rate q̇ = (cVe·eJe)⁺ν (arm.md §1): the camera twist ν to joint rates, exact inverse while |det(cVe eJe)| ≥ w_switch, \
         damped least squares λ² = λ_max²(1 − w/w_switch)² below. With an N ≥ 3-point IBVS twist it equals ViSP's (L·cVe·eJe)⁺ law.",
        |p: Params| Ok(ResolvedRate::new(p)),
    )
}

impl ResolvedRate {
    /// A resolved-rate block with the given params.
    pub fn new(p: Params) -> Self {
        let mut ports = Ports::new();
        let twist = ports.input(Port::vector(
            "twist",
            6,
            "camera twist ν = (v [m/s], ω [rad/s]), camera frame",
        ));
        let jacobian = ports.input(Port::vector(
            "jacobian",
            36,
            "cVe·eJe(q), row-major (the arm plant's `jacobian`)",
        ));
        let qdot = ports.output(
            Port::vector("qdot", 6, "joint rates q̇ (rad/s)"),
            &[&twist, &jacobian],
        );
        let manipulability = ports.output(
            Port::scalar("manipulability", "w = |det(cVe eJe)| (m³)"),
            &[&jacobian],
        );
        let damping = ports.output(
            Port::scalar("damping", "damping factor λ used (0 = exact inverse)"),
            &[&jacobian],
        );
        ResolvedRate {
            policy: DampingPolicy {
                w_switch: p.w_switch,
                lambda_max: p.lambda_max,
            },
            damped: ports.event("damped"),
            ports,
            twist,
            jacobian,
            qdot,
            manipulability,
            damping,
        }
    }
}

impl Block for ResolvedRate {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let (jv, tv) = (inp.vector(self.jacobian), inp.vector(self.twist));
        if !jv.iter().chain(tv).all(|x| x.is_finite()) {
            // No SVD of a non-finite matrix: NaN out, which the engine reports as
            // `nonfinite_output` (the arm plant applies no non-finite command).
            out.vector(self.qdot).fill(f64::NAN);
            out.set_scalar(self.manipulability, f64::NAN);
            out.set_scalar(self.damping, f64::NAN);
            return;
        }
        let j = Matrix6::from_row_slice(jv);
        let nu = Vector6::from_column_slice(tv);
        let (qdot, rep) = servoflow_arm::resolved_rate(&j, &nu, &self.policy);
        out.set(self.qdot, qdot.as_slice());
        out.set_scalar(self.manipulability, rep.manipulability);
        out.set_scalar(self.damping, rep.damping);
        if rep.damping > 0.0 {
            ev.raise(self.damped);
        }
    }
}
