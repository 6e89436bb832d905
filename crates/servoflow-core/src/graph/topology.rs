//! The plain data the scheduler plans on: each block's ports and feedthrough pairs, and the
//! resolved wires with their delays.

use crate::block::Block;

/// A resolved wire between two instances, by index.
#[derive(Clone, Debug)]
pub struct Wire {
    /// Source block index.
    pub from_block: usize,
    /// Source output index.
    pub from_port: usize,
    /// Destination block index.
    pub to_block: usize,
    /// Destination input index.
    pub to_port: usize,
    /// Ticks of delay (a `delay` loop policy adds one).
    pub delay: u64,
    /// Index of the wire in [`PipelineDef::wires`](crate::pipeline::PipelineDef::wires).
    pub def: usize,
}

/// What the scheduler needs to know of one block: its name, port counts and which inputs feed
/// which outputs within the tick. Plain data, so that planning knows nothing of the model.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct BlockTopology {
    /// Instance name (messages).
    pub name: String,
    /// Number of inputs.
    pub inputs: usize,
    /// Number of outputs.
    pub outputs: usize,
    /// Direct feedthrough (input, output) pairs, sorted.
    pub feedthrough: Vec<(usize, usize)>,
}

impl BlockTopology {
    /// The topology a block declares through `inputs()`, `outputs()` and `feedthrough(i, o)`.
    pub fn of(name: &str, block: &dyn Block) -> Self {
        let (inputs, outputs) = (block.inputs().len(), block.outputs().len());
        let feedthrough = (0..inputs)
            .flat_map(|i| (0..outputs).map(move |o| (i, o)))
            .filter(|&(i, o)| block.feedthrough(i, o))
            .collect();
        BlockTopology {
            name: name.to_string(),
            inputs,
            outputs,
            feedthrough,
        }
    }

    /// Whether input `i` feeds some output within the tick.
    pub(super) fn feeds_through(&self, i: usize) -> bool {
        self.feedthrough.iter().any(|&(fi, _)| fi == i)
    }
}
