//! The `servoflow` command line (a thin binary over the library).

/// Counts each thread's heap allocations, so `servoflow bench` can report Rust allocations per
/// tick (one non-atomic thread-local increment per allocation).
#[global_allocator]
static ALLOC: servoflow::core::alloc_count::CountingAllocator =
    servoflow::core::alloc_count::CountingAllocator;

fn main() -> std::process::ExitCode {
    servoflow::bench::set_allocation_counter(servoflow::core::alloc_count::thread_allocations);
    servoflow::cli::main_with(servoflow::registry())
}
