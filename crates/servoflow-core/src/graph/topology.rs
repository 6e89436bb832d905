//! The plain data the scheduler plans on: each block's ports and feedthrough pairs, the resolved
//! wires with their delays, where each wire was written, and the loop policies. Nothing here
//! knows the pipeline file format: the model converts its definition into these.

use crate::block::Block;
use crate::diag::Source;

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
    /// Index of the wire's declaration: into [`Topology::sites`] when planning, and into the
    /// pipeline's `[[wire]]` list in a built model.
    pub def: usize,
}

/// Where and how a wire was declared, for messages.
#[derive(Clone, Debug, PartialEq)]
pub struct WireSite {
    /// How it reads, `a.out -> b.in`.
    pub label: String,
    /// Byte offset of its declaration in [`Topology::source`].
    pub pos: usize,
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

/// How a declared loop is resolved; `W` names the wire a `delay` gets (the pipeline file
/// writes it as two port references, the planner takes a [`DelayWire`]).
#[derive(Clone, Debug, PartialEq)]
pub enum LoopPolicy<W = DelayWire> {
    /// Iterate the loop's blocks within the tick.
    FixedPoint {
        /// Stop when no output of the loop changes by more than this between two iterations.
        tolerance: f64,
        /// Give up after this many iterations.
        max_iterations: u32,
        /// Carry on (and count) instead of stopping when it does not converge.
        record: bool,
    },
    /// One tick of delay on a wire of the loop.
    Delay {
        /// The wire.
        wire: W,
    },
}

impl<W> LoopPolicy<W> {
    /// The same policy with its delayed wire given another way.
    pub fn map_wire<V>(&self, f: impl FnOnce(&W) -> V) -> LoopPolicy<V> {
        match self {
            LoopPolicy::FixedPoint {
                tolerance,
                max_iterations,
                record,
            } => LoopPolicy::FixedPoint {
                tolerance: *tolerance,
                max_iterations: *max_iterations,
                record: *record,
            },
            LoopPolicy::Delay { wire } => LoopPolicy::Delay { wire: f(wire) },
        }
    }
}

/// The wire a `delay` policy names, as the planner takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct DelayWire {
    /// Its index into the wires given to [`plan`](super::plan); `None` when the declaration
    /// names a wire that does not exist.
    pub index: Option<usize>,
    /// The wire as the declaration wrote it (`a.out -> b.in`), for messages.
    pub label: String,
}

/// One declared loop policy (a `[[loop]]` entry of a pipeline file).
#[derive(Clone, Debug, PartialEq)]
pub struct LoopSpec {
    /// Name used in the summary and the iteration-count column.
    pub name: String,
    /// Exactly the blocks of the loop, by instance name (any order).
    pub blocks: Vec<String>,
    /// The policy.
    pub policy: LoopPolicy,
    /// Byte offset of the declaration in [`Topology::source`] (where its errors point).
    pub pos: usize,
}

/// Everything [`plan`](super::plan) reads besides the wires it may delay.
#[derive(Clone, Copy, Debug)]
pub struct Topology<'a> {
    /// The text the positions point into (file name and lines of the messages).
    pub source: &'a Source,
    /// The blocks, by index.
    pub blocks: &'a [BlockTopology],
    /// The wire declarations, indexed by [`Wire::def`].
    pub sites: &'a [WireSite],
    /// The declared loop policies.
    pub loops: &'a [LoopSpec],
}

impl Topology<'_> {
    /// The index of the block called `name`.
    pub(super) fn block(&self, name: &str) -> Option<usize> {
        self.blocks.iter().position(|b| b.name == name)
    }
}
