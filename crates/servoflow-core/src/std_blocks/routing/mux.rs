//! `mux`: out = [in0; in1; …; in{n−1}].

use super::{part_sizes, MAX_PARTS};
use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Mux`].
    pub struct MuxParams {
        /// length of each input in0, in1, … (one whole number ≥ 1 per input)
        sizes: Vec<f64> = vec![1.0, 1.0], unit = "", min = 1.0, max_len = MAX_PARTS;
    }
}

/// Multiplexer: concatenates inputs `in0` … `in{n−1}` (lengths `sizes`) into `out` (their sum).
/// Direct feedthrough from every input.
pub struct Mux {
    ins: Vec<In>,
    ports: Ports,
    y: Out,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "mux",
        "Multiplexer: out = [in0; in1; …] (input i has length sizes[i]); direct feedthrough.",
        |p: MuxParams| {
            let sizes = part_sizes(&p.sizes)?;
            let mut ports = Ports::new();
            let ins: Vec<In> = sizes
                .iter()
                .enumerate()
                .map(|(i, n)| ports.input(Port::vector(&format!("in{i}"), *n, "part of out")))
                .collect();
            let deps: Vec<&dyn crate::block::AnyInput> = ins.iter().map(|i| i as _).collect();
            let y = ports.output(
                Port::vector("out", sizes.iter().sum(), "the inputs, concatenated"),
                &deps,
            );
            Ok(Mux { ins, ports, y })
        },
    )
}

impl Block for Mux {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let o = out.vector(self.y);
        let mut at = 0;
        for &h in &self.ins {
            let v = inp.vector(h);
            o[at..at + v.len()].copy_from_slice(v);
            at += v.len();
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::std_blocks::util::test_util::{build, harness, run};

    #[test]
    fn concatenates_its_inputs_in_order() {
        let mut h = harness(&super::block_type(), "sizes = [2, 1]", 0.01, 1);
        assert_eq!(h.block.inputs()[1].name, "in1");
        let ys = run(&mut h, &[vec![vec![1.0, 2.0], vec![3.0]]]);
        assert_eq!(ys[0], [1.0, 2.0, 3.0]);
    }

    #[test]
    fn fractional_sizes_are_an_error() {
        let e = build(&super::block_type(), "sizes = [1, 1.5]")
            .err()
            .unwrap();
        assert_eq!(e.param.as_deref(), Some("sizes"));
    }
}
