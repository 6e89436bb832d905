//! The memory of a model's signals, bounded before anything is allocated (issue 10): each delayed
//! wire's delay line ([`MAX_BLOCK_BUFFER_BYTES`]) and the total of every output value, every
//! delay line and every block's [`buffer_bytes`](crate::Block::buffer_bytes)
//! ([`MAX_SIGNAL_BYTES`]), so that an oversized pipeline is refused by `validate` with
//! the key to lower rather than aborting a run on a failed allocation.

use super::{Instance, Wire};
use crate::diag::{Diagnostic, Diagnostics};
use crate::limits::{MAX_BLOCK_BUFFER_BYTES, MAX_SIGNAL_BYTES};
use crate::pipeline::PipelineDef;
use crate::signal::Shape;

/// Bytes one signal of `shape` holds (a vector: 8 per element; an image: 1 per pixel; a flow
/// set: 41 per pair).
pub fn shape_bytes(shape: &Shape) -> u64 {
    match *shape {
        Shape::Vector(n) => 8 * n.unwrap_or(0) as u64,
        Shape::Image { width, height } => (width as u64).saturating_mul(height as u64),
        Shape::Flow { capacity } => 41 * capacity as u64,
    }
}

/// Checks the delay lines and the total signal memory of a built model.
pub(super) fn check(
    def: &PipelineDef,
    instances: &[Instance],
    wires: &[Wire],
) -> Result<(), Diagnostics> {
    let src = &def.source;
    let mut errors: Vec<Diagnostic> = Vec::new();
    let mut total: u64 = 0;
    // The largest single contributor, for the position of a total that is too large.
    let mut largest: (u64, usize) = (0, 0);
    for (i, inst) in instances.iter().enumerate() {
        let outputs: u64 = inst.output_shapes.iter().map(shape_bytes).sum();
        let bytes = outputs.saturating_add(inst.block.buffer_bytes());
        total = total.saturating_add(bytes);
        if bytes > largest.0 {
            largest = (bytes, def.blocks[i].name.span.start);
        }
    }
    for w in wires.iter().filter(|w| w.delay > 0) {
        let signal = shape_bytes(&instances[w.from_block].output_shapes[w.from_port]);
        let bytes = w.delay.saturating_mul(signal);
        total = total.saturating_add(bytes);
        let wd = &def.wires[w.def];
        if bytes > largest.0 {
            largest = (bytes, wd.span.start);
        }
        if bytes > MAX_BLOCK_BUFFER_BYTES {
            errors.push(src.diag(
                // At the `delay` key; a delay a `delay` loop policy added has none: the table.
                wd.delay_span.as_ref().map_or(wd.span.start, |k| k.start),
                format!(
                    "the delay line of [[wire]] {} would hold {} tick{} × {signal} bytes = {bytes} bytes, \
                     more than the {MAX_BLOCK_BUFFER_BYTES} one delay line may hold: lower the wire's \
                     delay or the size of `{}`",
                    wd.label(),
                    w.delay,
                    if w.delay == 1 { "" } else { "s" },
                    wd.from
                ),
            ));
        }
    }
    if errors.is_empty() && total > MAX_SIGNAL_BYTES {
        errors.push(src.diag(
            largest.1,
            format!(
                "the pipeline's signals and buffers would take {total} bytes (every output port, delay \
                 line and block buffer), more than the {MAX_SIGNAL_BYTES} a pipeline may hold: use fewer \
                 or smaller blocks (vector sizes, image sides, latencies) or shorter wire delays; this \
                 one holds the most ({} bytes)",
                largest.0
            ),
        ));
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(Diagnostics(errors))
    }
}
