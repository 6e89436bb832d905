//! Step 5: the pipeline's wires and `[[loop]]` tables turned into the scheduler's plain
//! [`Topology`], and planned.

use super::{Instance, Wire};
use crate::diag::Diagnostics;
use crate::graph::{self, BlockTopology, DelayWire, LoopSpec, Plan, Topology, WireSite};
use crate::pipeline::{LoopDef, PipelineDef};

/// The loops analysed and the blocks ordered; a `delay` policy adds its tick to `wires`.
pub(super) fn plan(
    def: &PipelineDef,
    instances: &[Instance],
    wires: &mut [Wire],
) -> Result<Plan, Diagnostics> {
    let blocks: Vec<BlockTopology> = instances
        .iter()
        .map(|i| BlockTopology::of(&i.name, i.block.as_ref()))
        .collect();
    let sites: Vec<WireSite> = def
        .wires
        .iter()
        .map(|w| WireSite {
            label: w.label(),
            pos: w.span.start,
        })
        .collect();
    let loops: Vec<LoopSpec> = def.loops.iter().map(|l| loop_spec(def, wires, l)).collect();
    let top = Topology {
        source: &def.source,
        blocks: &blocks,
        sites: &sites,
        loops: &loops,
    };
    graph::plan(&top, wires)
}

/// One `[[loop]]` table as a loop spec: its delayed wire found among the resolved `wires`.
fn loop_spec(def: &PipelineDef, wires: &[Wire], l: &LoopDef) -> LoopSpec {
    let policy = l.policy.map_wire(|(from, to)| DelayWire {
        index: wires
            .iter()
            .position(|w| def.wires[w.def].from == *from && def.wires[w.def].to == *to),
        label: format!("{from} -> {to}"),
    });
    LoopSpec {
        name: l.name.clone(),
        blocks: l.blocks.clone(),
        policy,
        pos: l.span.start,
    }
}
