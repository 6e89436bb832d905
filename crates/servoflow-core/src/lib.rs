//! # servoflow-core
//!
//! servoflow's block-diagram framework. It knows nothing of vision or robotics: blocks with typed,
//! named ports ([`block`]), a registry of block types by name ([`registry`]), pipeline files in
//! TOML ([`pipeline`]), a port-level scheduler that finds algebraic loops and runs them under a
//! declared policy ([`graph`], [`engine`]), and the run outputs ([`output`]).
//!
//! See `docs/architecture.md` for the concepts and the data flow of one tick.
#![warn(missing_docs)]
// No unsafe code except the counting allocator of `alloc_count` (an unsafe trait by definition).
#![deny(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it is also true for NaN, which must be
// rejected as well.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod alloc_count;
pub mod block;
pub mod diag;
pub mod doc;
pub mod engine;
pub mod graph;
pub mod limits;
pub mod metrics;
pub mod model;
pub mod output;
pub mod params;
pub mod pipeline;
pub mod registry;
pub mod seed;
pub mod signal;
pub mod std_blocks;
pub mod testkit;

#[doc(hidden)]
pub use toml as __toml;

pub use block::{
    Block, Event, Events, FlowKind, ImageKind, In, Inputs, Out, Outputs, PeriodMismatch, Port,
    PortSpec, Ports, Setup, Tick, Vector,
};
pub use diag::{Diagnostic, Diagnostics};
pub use engine::{RunError, Simulation};
pub use model::Model;
pub use params::{FloatOrArray, ParamKind, ParamSpec, ParamType, ParamValues, Params};
pub use pipeline::{LoadOptions, PipelineDef};
pub use registry::{BlockType, BuildError, Registry};
pub use signal::{FlowSet, Image, Shape, Signal, SignalKind};

use std::path::Path;

/// Reads, resolves and builds a pipeline file in one call: the usual entry point.
pub fn load_model(
    path: &Path,
    opts: &LoadOptions,
    registry: &Registry,
) -> Result<Model, Diagnostics> {
    let src = pipeline::read_source(path)?;
    load_model_from_source(&src, opts, registry)
}

/// Resolves and builds a pipeline from text already read.
pub fn load_model_from_source(
    src: &diag::Source,
    opts: &LoadOptions,
    registry: &Registry,
) -> Result<Model, Diagnostics> {
    let def = pipeline::load(src, opts)?;
    model::build(def, registry)
}
