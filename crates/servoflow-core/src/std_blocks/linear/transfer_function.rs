//! `transfer_function`: a discrete transfer function in z⁻¹, exactly as
//! `scipy.signal.lfilter(num, den, x)`.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Setup, Tick};
use crate::registry::{BlockType, BuildError};

/// Most coefficients `num` or `den` may have (the filter order is below it).
pub const MAX_COEFFICIENTS: usize = 1024;

crate::params! {
    /// Parameters of [`TransferFunction`].
    pub struct TransferFunctionParams {
        /// numerator coefficients b_0, b_1, … of z⁰, z⁻¹, …
        num: Vec<f64> = vec![1.0], unit = "", max_len = MAX_COEFFICIENTS;
        /// denominator coefficients a_0 (≠ 0), a_1, … of z⁰, z⁻¹, …
        den: Vec<f64> = vec![1.0, -0.5], unit = "", max_len = MAX_COEFFICIENTS;
    }
}

/// H(z) = (b_0 + b_1 z⁻¹ + … + b_M z⁻ᴹ) / (a_0 + a_1 z⁻¹ + … + a_N z⁻ᴺ), zero initial state:
///
/// a_0·y_k = Σ_{i=0}^{M} b_i·x_{k−i} − Σ_{j=1}^{N} a_j·y_{k−j},
///
/// computed as scipy's `lfilter` does: both coefficient lists divided by a_0, padded with zeros to
/// one length n, then the transposed direct form II with n − 1 states z:
/// y_k = b_0·x_k + z_0, z_i ← b_{i+1}·x_k + z_{i+1} − a_{i+1}·y_k. Element-wise on any length
/// (each element has its own state). Direct feedthrough iff b_0 ≠ 0.
pub struct TransferFunction {
    b: Vec<f64>,
    a: Vec<f64>,
    /// n − 1 states per element, element-major.
    z: Vec<f64>,
    ports: Ports,
    x: In,
    y: Out,
}

fn nonempty(name: &str, v: &[f64]) -> Result<(), BuildError> {
    if v.is_empty() {
        return Err(BuildError::param(name, "needs at least one coefficient"));
    }
    Ok(())
}

impl TransferFunction {
    /// The filter `num`/`den` (coefficients of z⁰, z⁻¹, …); `den[0]` must not be 0.
    pub fn new(num: &[f64], den: &[f64]) -> Result<Self, BuildError> {
        nonempty("num", num)?;
        nonempty("den", den)?;
        let a0 = den[0];
        if a0 == 0.0 {
            return Err(BuildError::param(
                "den",
                "den[0] = 0: the leading denominator coefficient must be non-zero (it normalises the filter)",
            ));
        }
        let n = num.len().max(den.len());
        let norm =
            |v: &[f64]| -> Vec<f64> { (0..n).map(|i| v.get(i).map_or(0.0, |c| c / a0)).collect() };
        let (b, a) = (norm(num), norm(den));
        let mut ports = Ports::new();
        let x = ports.input(Port::inferred("in", 1, "input x"));
        let out = Port::inferred("out", 1, "filtered y");
        let y = if b[0] != 0.0 {
            ports.output(out, &[&x])
        } else {
            ports.output(out, &[])
        };
        Ok(TransferFunction {
            b,
            a,
            z: Vec::new(),
            ports,
            x,
            y,
        })
    }
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "transfer_function",
        "Discrete transfer function num(z⁻¹)/den(z⁻¹), zero initial state, exactly scipy.signal.lfilter(num, den, x); feedthrough iff num[0] ≠ 0.",
        |p: TransferFunctionParams| TransferFunction::new(&p.num, &p.den),
    )
}

impl Block for TransferFunction {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn allocate(&mut self, setup: &Setup) -> Result<(), String> {
        let n = setup.input_len(self.x).max(1);
        self.z = vec![0.0; n * (self.b.len() - 1)];
        Ok(())
    }
    fn has_update(&self) -> bool {
        self.b.len() > 1
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let m = self.b.len() - 1;
        let b0 = self.b[0];
        for (e, (o, x)) in out
            .vector(self.y)
            .iter_mut()
            .zip(inp.vector(self.x))
            .enumerate()
        {
            *o = if m == 0 {
                b0 * x
            } else {
                b0 * x + self.z[e * m]
            };
        }
    }
    fn update(&mut self, _: &Tick, inp: &Inputs, _: &mut Events) {
        let m = self.b.len() - 1;
        if m == 0 {
            return;
        }
        for (e, &x) in inp.vector(self.x).iter().enumerate() {
            let z = &mut self.z[e * m..(e + 1) * m];
            let y = self.b[0] * x + z[0];
            for i in 0..m - 1 {
                z[i] = self.b[i + 1] * x + z[i + 1] - self.a[i + 1] * y;
            }
            z[m - 1] = self.b[m] * x - self.a[m] * y;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run_scalar};

    /// The difference equation written out directly, as the reference.
    fn direct(num: &[f64], den: &[f64], x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; x.len()];
        for k in 0..x.len() {
            let mut acc = 0.0;
            for (i, b) in num.iter().enumerate().filter(|(i, _)| *i <= k) {
                acc += b * x[k - i];
            }
            for (j, a) in den.iter().enumerate().skip(1).filter(|(j, _)| *j <= k) {
                acc -= a * y[k - j];
            }
            y[k] = acc / den[0];
        }
        y
    }

    #[test]
    fn equals_the_difference_equation_with_den0_normalised() {
        let x: Vec<f64> = (0..50).map(|k| ((k * 7 % 11) as f64 - 5.0) / 3.0).collect();
        for (num, den) in [
            ("[0.5, 0.2]", "[2.0, -1.2, 0.4]"),
            ("[0.0, 1.0, 0.5, 0.25]", "[1.0, -0.3]"),
            ("[3.0]", "[1.5]"),
        ] {
            let mut h = harness(
                &super::block_type(),
                &format!("num = {num}\nden = {den}"),
                0.01,
                1,
            );
            let nv: Vec<f64> = toml::from_str::<toml::Value>(&format!("v = {num}")).unwrap()["v"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_float().unwrap())
                .collect();
            let dv: Vec<f64> = toml::from_str::<toml::Value>(&format!("v = {den}")).unwrap()["v"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_float().unwrap())
                .collect();
            let want = direct(&nv, &dv, &x);
            let got = run_scalar(&mut h, &x);
            for (g, w) in got.iter().zip(&want) {
                assert!(
                    (g - w).abs() <= 1e-12 * (1.0 + w.abs()),
                    "{num}/{den}: {g} vs {w}"
                );
            }
        }
    }

    #[test]
    fn feedthrough_iff_num0_nonzero() {
        let f = |p: &str| build(&super::block_type(), p).unwrap().feedthrough(0, 0);
        assert!(f("num = [1.0, 0.5]"));
        assert!(!f("num = [0.0, 0.5]"));
    }

    #[test]
    fn den0_zero_is_an_error_at_den() {
        let e = build(&super::block_type(), "den = [0.0, 1.0]")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("den"));
        assert!(e.message.contains("den[0] = 0"));
        let e = build(&super::block_type(), "num = []").err().unwrap();
        assert_eq!(e.param.as_deref(), Some("num"));
    }
}
