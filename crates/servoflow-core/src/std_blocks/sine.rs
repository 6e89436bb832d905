//! `sine`: out = offset + amplitude · sin(omega · t + phase).

use serde::Deserialize;

use crate::block::{Block, Events, Inputs, Outputs, PortSpec, Tick};
use crate::params::{float_or_array, ParamSpec};
use crate::registry::BlockType;

/// A sinusoid source; array params give a vector output (scalars are broadcast).
pub struct Sine {
    amplitude: Vec<f64>,
    omega: Vec<f64>,
    phase: Vec<f64>,
    offset: Vec<f64>,
    outputs: Vec<PortSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    amplitude: toml::Value,
    omega: toml::Value,
    phase: toml::Value,
    offset: toml::Value,
}

impl Sine {
    /// A sinusoid; every argument has length 1 or the common length n.
    pub fn new(
        amplitude: Vec<f64>,
        omega: Vec<f64>,
        phase: Vec<f64>,
        offset: Vec<f64>,
    ) -> Result<Self, String> {
        let n = [amplitude.len(), omega.len(), phase.len(), offset.len()]
            .into_iter()
            .max()
            .unwrap_or(1);
        let b = |v: Vec<f64>, name: &str| -> Result<Vec<f64>, String> {
            match v.len() {
                1 => Ok(vec![v[0]; n]),
                m if m == n => Ok(v),
                m => Err(format!("`{name}` has {m} elements but another parameter has {n}: use one number or {n}")),
            }
        };
        Ok(Sine {
            amplitude: b(amplitude, "amplitude")?,
            omega: b(omega, "omega")?,
            phase: b(phase, "phase")?,
            offset: b(offset, "offset")?,
            outputs: vec![PortSpec::vector(
                "out",
                n,
                "offset + amplitude·sin(omega·t + phase)",
            )],
        })
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::new::<Params, _>(
        "sine",
        "Sinusoid source: out = offset + amplitude·sin(omega·t + phase), t = k·dt.",
        vec![
            ParamSpec::float_or_array("amplitude", 1.0, "any", "amplitude (number or array)"),
            ParamSpec::float_or_array("omega", 1.0, "rad/s", "angular frequency (number or array)"),
            ParamSpec::float_or_array("phase", 0.0, "rad", "phase at t = 0 (number or array)"),
            ParamSpec::float_or_array("offset", 0.0, "any", "constant offset (number or array)"),
        ],
        |p| {
            Sine::new(
                float_or_array(&p.amplitude),
                float_or_array(&p.omega),
                float_or_array(&p.phase),
                float_or_array(&p.offset),
            )
        },
    )
}

impl Block for Sine {
    fn inputs(&self) -> &[PortSpec] {
        &[]
    }
    fn outputs(&self) -> &[PortSpec] {
        &self.outputs
    }
    fn has_update(&self) -> bool {
        false
    }
    fn feedthrough(&self, _: usize, _: usize) -> bool {
        false
    }
    fn output(&mut self, tick: &Tick, _: &dyn Inputs, out: &mut Outputs, _: &mut Events) {
        for (i, o) in out.vector(0).iter_mut().enumerate() {
            *o =
                self.offset[i] + self.amplitude[i] * (self.omega[i] * tick.t + self.phase[i]).sin();
        }
    }
}
