//! `sine`: out = offset + amplitude · sin(omega · t + phase).

use crate::block::{Block, Events, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::params::FloatOrArray;
use crate::registry::{BlockType, BuildError};

crate::params! {
    /// Parameters of [`Sine`]; arrays give a vector output, numbers are broadcast.
    pub struct SineParams {
        /// amplitude (number or array)
        amplitude: FloatOrArray = FloatOrArray(vec![1.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
        /// angular frequency (number or array)
        omega: FloatOrArray = FloatOrArray(vec![1.0]), unit = "rad/s", max_len = crate::limits::MAX_VECTOR_LEN;
        /// phase at t = 0 (number or array)
        phase: FloatOrArray = FloatOrArray(vec![0.0]), unit = "rad", max_len = crate::limits::MAX_VECTOR_LEN;
        /// constant offset (number or array)
        offset: FloatOrArray = FloatOrArray(vec![0.0]), unit = "any", max_len = crate::limits::MAX_VECTOR_LEN;
    }
}

/// A sinusoid source; array params give a vector output (scalars are broadcast).
pub struct Sine {
    amplitude: Vec<f64>,
    omega: Vec<f64>,
    phase: Vec<f64>,
    offset: Vec<f64>,
    ports: Ports,
    y: Out,
}

/// Broadcasts each named vector to the longest length; a length other than 1 or that one is an
/// error at that parameter.
pub(crate) fn broadcast<const N: usize>(
    parts: [(&str, Vec<f64>); N],
) -> Result<(usize, [Vec<f64>; N]), BuildError> {
    let n = parts.iter().map(|(_, v)| v.len()).max().unwrap_or(1);
    let mut out: [Vec<f64>; N] = std::array::from_fn(|_| Vec::new());
    for (slot, (name, v)) in out.iter_mut().zip(parts) {
        *slot = match v.len() {
            1 => vec![v[0]; n],
            m if m == n => v,
            m => {
                return Err(BuildError::param(
                    name,
                    format!(
                        "has {m} elements but another parameter has {n}: use one number or {n}"
                    ),
                ))
            }
        };
    }
    Ok((n, out))
}

impl Sine {
    /// A sinusoid; every argument has length 1 or the common length n.
    pub fn new(
        amplitude: Vec<f64>,
        omega: Vec<f64>,
        phase: Vec<f64>,
        offset: Vec<f64>,
    ) -> Result<Self, BuildError> {
        let (n, [amplitude, omega, phase, offset]) = broadcast([
            ("amplitude", amplitude),
            ("omega", omega),
            ("phase", phase),
            ("offset", offset),
        ])?;
        let mut ports = Ports::new();
        let y = ports.output(
            Port::vector("out", n, "offset + amplitude·sin(omega·t + phase)"),
            &[],
        );
        Ok(Sine {
            amplitude,
            omega,
            phase,
            offset,
            ports,
            y,
        })
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "sine",
        "Sinusoid source: out = offset + amplitude·sin(omega·t + phase), t = k·dt.",
        |p: SineParams| Sine::new(p.amplitude.0, p.omega.0, p.phase.0, p.offset.0),
    )
}

impl Block for Sine {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, tick: &Tick, _: &Inputs, out: &mut Outputs, _: &mut Events) {
        for (i, o) in out.vector(self.y).iter_mut().enumerate() {
            *o =
                self.offset[i] + self.amplitude[i] * (self.omega[i] * tick.t + self.phase[i]).sin();
        }
    }
}
