//! `norm`: out = ‖in‖_p (p = 1, 2 or ∞), a scalar.

use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

crate::choice! {
    /// Which vector norm [`Norm`] computes.
    pub enum NormOrder {
        /// Σ|x_i|
        One = "1",
        /// √(Σ x_i²)
        Two = "2",
        /// max |x_i|
        Inf = "inf",
    }
}

crate::params! {
    /// Parameters of [`Norm`].
    pub struct NormParams {
        /// the norm: "1", "2" (Euclidean) or "inf"
        ord: NormOrder = NormOrder::Two;
    }
}

/// Vector norm of an input of any length: ‖x‖₁ = Σ|x_i|, ‖x‖₂ = √(Σ x_i²) (scaled to avoid
/// overflow), ‖x‖_∞ = max|x_i|; NaN if any element is NaN. Direct feedthrough; the output is a
/// scalar.
pub struct Norm {
    ord: NormOrder,
    ports: Ports,
    x: In,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "norm",
        "Vector norm: out = ‖in‖ (ord \"1\", \"2\" or \"inf\"), a scalar; direct feedthrough.",
        |p: NormParams| {
            let mut ports = Ports::new();
            let x = ports.input(Port::inferred("in", 1, "vector x (any length)"));
            let y = ports.output(Port::scalar("out", "‖x‖"), &[&x]);
            Ok(Norm {
                ord: p.ord,
                ports,
                x,
                y,
            })
        },
    )
}

impl Block for Norm {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let x = inp.vector(self.x);
        let nan = x.iter().any(|v| v.is_nan());
        let inf = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let n = match self.ord {
            _ if nan => f64::NAN,
            NormOrder::One => x.iter().map(|v| v.abs()).sum(),
            NormOrder::Inf => inf,
            NormOrder::Two if inf == 0.0 || inf.is_infinite() => inf,
            NormOrder::Two => inf * x.iter().map(|v| (v / inf).powi(2)).sum::<f64>().sqrt(),
        };
        out.set_scalar(self.y, n);
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{harness, run};

    fn norm(ord: &str, x: &[f64]) -> f64 {
        let mut h = harness(
            &super::block_type(),
            &format!("ord = \"{ord}\""),
            0.01,
            x.len(),
        );
        run(&mut h, &[vec![x.to_vec()]])[0][0]
    }

    #[test]
    fn one_two_and_inf_norms() {
        let x = [3.0, -4.0, 0.0];
        assert_eq!(norm("1", &x), 7.0);
        assert_eq!(norm("2", &x), 5.0);
        assert_eq!(norm("inf", &x), 4.0);
        assert_eq!(norm("2", &[1e300, 1e300]), 1e300 * 2f64.sqrt());
        assert!(norm("2", &[1.0, f64::NAN]).is_nan());
    }
}
