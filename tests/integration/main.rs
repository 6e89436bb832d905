//! servoflow's integration tests, as one test binary (cargo builds and links it once):
//! the CLI and the framework's acceptance tests, scenario R1 against the reference, the image
//! chain, experiments, the block test kit, allocation counts and the generated docs.

/// Counts allocations per thread, for the zero-allocation tests (`alloc`, `kit`).
#[global_allocator]
static ALLOC: servoflow_core::alloc_count::CountingAllocator =
    servoflow_core::alloc_count::CountingAllocator;

mod alloc;
mod arm;
mod cli;
mod common;
mod doc_commands;
mod docs;
mod experiments;
mod four_points;
mod four_points_moving;
mod four_points_paper;
mod guarded;
mod kit;
mod metrics;
mod options;
mod paper;
mod r1;
mod random_pipelines;
mod reliability;
mod shape;
mod std_blocks;
mod study;
