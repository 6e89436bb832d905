//! Behaviour tests written against the survivors of mutation testing (issue 17, docs/mutation-testing.md
//! "servoflow-core"): the standard blocks against closed forms, the engine's scheduling, loops
//! and recording through small pipelines, the metric reductions against hand-computed numbers,
//! and the parameter schemas. One test binary (each mutant relinks every binary of the crate), named
//! to run before the slow `deep_graphs` binary so that a caught mutant fails early.

/// Counts this binary's heap allocations per thread (read by the copy tests of `signals_ports`).
#[global_allocator]
static ALLOC: servoflow_core::alloc_count::CountingAllocator =
    servoflow_core::alloc_count::CountingAllocator;

#[allow(dead_code)]
mod common;

mod blocks_basic;
mod blocks_linear;
mod blocks_nonlinear;
mod distributions;
mod engine;
mod graph_plan;
mod memory;
mod metrics;
mod model;
mod output;
mod params_diag;
mod pipeline_file;
mod pipeline_params;
mod presets_runs;
mod profiling;
mod signals_ports;
mod testkit;
