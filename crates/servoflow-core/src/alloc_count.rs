//! A counting global allocator, to show that ticks allocate nothing. Install it in a binary or a
//! test binary and read the current thread's count around the code under test:
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: servoflow_core::alloc_count::CountingAllocator = servoflow_core::alloc_count::CountingAllocator;
//! let before = servoflow_core::alloc_count::thread_allocations();
//! sim.step()?;
//! assert_eq!(servoflow_core::alloc_count::thread_allocations() - before, 0);
//! ```
//!
//! The count is per thread (tests run in parallel threads; a process-wide count would see the
//! others' allocations) and counts the Rust heap only: C and C++ libraries (OpenCV) allocate with
//! their own allocator, invisible here.
// The one place servoflow uses `unsafe`: implementing `GlobalAlloc` is an unsafe trait by
// definition. Every method forwards its arguments unchanged to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

/// The system allocator plus a per-thread count of allocations (alloc, alloc_zeroed, realloc).
pub struct CountingAllocator;

fn bump() {
    // `try_with`: during thread teardown the thread-local may be gone; then nothing is counted.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: each method calls the same method of `System` with the same arguments and returns its
// result unchanged, so `System`'s guarantees carry over. The added counter is a const-initialised
// thread-local `Cell<u64>`: touching it neither allocates nor reads or writes the handed-out memory.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged (see above).
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations made so far by the current thread (0 unless [`CountingAllocator`] is the global allocator).
pub fn thread_allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}
