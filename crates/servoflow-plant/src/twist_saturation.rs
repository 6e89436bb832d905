//! `twist_saturation`: vpSimulatorCamera's velocity saturation (`multipoint.md` §3), the plant's
//! actuator limit as its own stateless block between the law and the plant.
//!
//! If some |v_i| > `max_linear_speed` (i = x, y, z) or |ω_i| > `max_angular_speed`, the whole twist
//! is scaled by s = min_i(limit_i/|ν_i|) over the exceeding components (ViSP's
//! `vpRobot::saturateVelocities`); otherwise it passes unchanged (s = 1). It is a block of its own
//! rather than a plant input with direct feedthrough: the estimators need the applied twist of this
//! tick, and a plant output that depended on its input would join the plant, the camera and the law
//! in one block-level cycle.

use servoflow_core::{Block, BlockType, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};

servoflow_core::params! {
    /// Parameters of [`TwistSaturation`].
    pub struct Params {
        /// false: pass the twist through unchanged (s = 1)
        enabled: bool = true;
        /// per-axis translational speed limit (vpSimulatorCamera: 1 m/s)
        max_linear_speed: f64 = 1.0, unit = "m/s", gt = 0.0;
        /// per-axis rotational speed limit (vpSimulatorCamera: 90 °/s)
        max_angular_speed: f64 = std::f64::consts::FRAC_PI_2, unit = "rad/s", gt = 0.0;
    }
}

/// The saturation as a block.
pub struct TwistSaturation {
    p: Params,
    ports: Ports,
    input: In,
    out: Out,
    scale: Out,
    active: servoflow_core::Event,
}

/// The block type `twist_saturation`.
pub fn block_type() -> BlockType {
    BlockType::of(
        "twist_saturation",
        "vpSimulatorCamera's twist saturation (multipoint.md §3): when a component exceeds its limit (1 m/s per \
         translation axis, 90 °/s per rotation axis by default), the whole twist is scaled by min_i(limit_i/|ν_i|).",
        |p: Params| Ok(TwistSaturation::new(p)),
    )
}

/// The whole-vector factor s = min_i(limit_i/|ν_i|) over the components past their limit (1 if none).
pub fn saturation_scale(nu: &[f64], max_linear: f64, max_angular: f64) -> f64 {
    let mut s: f64 = 1.0;
    for (i, x) in nu.iter().enumerate().take(6) {
        let lim = if i < 3 { max_linear } else { max_angular };
        if x.abs() > lim {
            s = s.min(lim / x.abs());
        }
    }
    s
}

impl TwistSaturation {
    /// A saturation with the given params.
    pub fn new(p: Params) -> Self {
        let mut ports = Ports::new();
        let input = ports.input(Port::vector(
            "in",
            6,
            "commanded twist ν (m/s, rad/s), camera frame",
        ));
        let out = ports.output(
            Port::vector("out", 6, "applied twist s·ν (m/s, rad/s)"),
            &[&input],
        );
        let scale = ports.output(
            Port::scalar(
                "scale",
                "the factor s ≤ 1 applied this tick (1: no saturation)",
            ),
            &[&input],
        );
        TwistSaturation {
            p,
            input,
            out,
            scale,
            active: ports.event("saturated"),
            ports,
        }
    }
}

impl Block for TwistSaturation {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, ev: &mut Events) {
        let nu = inp.vector(self.input);
        let s = if self.p.enabled {
            saturation_scale(nu, self.p.max_linear_speed, self.p.max_angular_speed)
        } else {
            1.0
        };
        if s < 1.0 {
            ev.raise(self.active);
            for (o, x) in out.vector(self.out).iter_mut().zip(nu) {
                *o = s * x;
            }
        } else {
            out.set(self.out, nu);
        }
        out.set_scalar(self.scale, s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn whole_twist_scaled_by_the_worst_component() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        assert_eq!(
            saturation_scale(&[0.5, -0.9, 0.2, 1.0, 0.0, -1.5], 1.0, half_pi),
            1.0
        );
        // vz = −2 m/s (limit 1) and ωx = π (limit π/2): both give 0.5; vx = 1.6 gives 0.625.
        let s = saturation_scale(
            &[1.6, 0.0, -2.0, std::f64::consts::PI, 0.0, 0.0],
            1.0,
            half_pi,
        );
        assert!((s - 0.5).abs() < 1e-15);
        // ωz = 1.25π rad/s against π/2: scale (π/2)/(1.25π) = 0.4.
        let s = saturation_scale(
            &[0.0, 0.0, 0.0, 0.0, 0.0, 2.0 * half_pi * 1.25],
            1.0,
            half_pi,
        );
        assert!((s - 0.4).abs() < 1e-15, "{s}");
    }
}
