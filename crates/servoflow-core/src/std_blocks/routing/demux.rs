//! `demux`: [out0; out1; …; out{n−1}] = in.

use super::{part_sizes, MAX_PARTS};
use crate::block::{Block, Events, In, Inputs, Out, Outputs, Port, Ports, Tick};
use crate::registry::BlockType;

crate::params! {
    /// Parameters of [`Demux`].
    pub struct DemuxParams {
        /// length of each output out0, out1, … (one whole number ≥ 1 per output)
        sizes: Vec<f64> = vec![1.0, 1.0], unit = "", min = 1.0, max_len = MAX_PARTS;
    }
}

/// Demultiplexer: splits `in` (length Σ sizes) into `out0` … `out{n−1}` (lengths `sizes`), in
/// order. Direct feedthrough to every output.
pub struct Demux {
    outs: Vec<Out>,
    ports: Ports,
    x: In,
}

pub(crate) fn block_type() -> BlockType {
    BlockType::of(
        "demux",
        "Demultiplexer: [out0; out1; …] = in (output i has length sizes[i]); direct feedthrough.",
        |p: DemuxParams| {
            let sizes = part_sizes(&p.sizes)?;
            let mut ports = Ports::new();
            let x = ports.input(Port::vector("in", sizes.iter().sum(), "vector to split"));
            let outs = sizes
                .iter()
                .enumerate()
                .map(|(i, n)| {
                    ports.output(Port::vector(&format!("out{i}"), *n, "part of in"), &[&x])
                })
                .collect();
            Ok(Demux { outs, ports, x })
        },
    )
}

impl Block for Demux {
    fn ports(&self) -> &Ports {
        &self.ports
    }
    fn has_update(&self) -> bool {
        false
    }
    fn output(&mut self, _: &Tick, inp: &Inputs, out: &mut Outputs, _: &mut Events) {
        let x = inp.vector(self.x);
        let mut at = 0;
        for &h in &self.outs {
            let o = out.vector(h);
            let n = o.len();
            o.copy_from_slice(&x[at..at + n]);
            at += n;
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::signal::Signal;
    use crate::std_blocks::util::test_util::harness;

    #[test]
    fn splits_its_input_in_order() {
        let mut h = harness(&super::block_type(), "sizes = [1, 2]", 0.01, 1);
        h.inputs[0] = Signal::Vector(vec![1.0, 2.0, 3.0]);
        h.output();
        assert_eq!(h.outputs[0].as_vector(), [1.0]);
        assert_eq!(h.outputs[1].as_vector(), [2.0, 3.0]);
        assert_eq!(h.block.outputs()[1].name, "out1");
    }
}
