//! The per-tick calls do not allocate (a counting global allocator around them).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::{DVector, Vector6};
use servoflow_arm::{
    resolved_rate, Arm, DampingPolicy, JointIbvs, JointStepper, Joints, LimitPolicy,
};

struct Counting;

thread_local! {
    // Per thread: the test harness's own threads (its output capture, its timers) allocate too,
    // and a process-wide count made this test fail now and then on a loaded machine.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    // `try_with`: during thread teardown the thread-local may be gone; then nothing is counted.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

/// Allocations made so far by the current thread.
fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

// SAFETY: every method forwards its arguments unchanged to `System`; the counter is a
// const-initialised thread-local `Cell` whose update neither allocates nor touches the memory.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwards the caller's layout contract to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: forwarded unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn fk_jacobian_rates_and_step_are_allocation_free() {
    let arm = Arm::viper850().unwrap();
    let mut stepper = JointStepper::new(arm.limits, arm.qdot_max, LimitPolicy::StopAtLimit);
    let mut ibvs = JointIbvs::new(8);
    let l = common::interaction(&DVector::from_element(8, 0.1), &[1.0, 1.1, 1.2, 1.3]);
    let ke = DVector::from_element(8, 0.01);
    let policy = DampingPolicy::default();
    let mut q = common::deg([20.0, -70.0, 140.0, 10.0, 80.0, 5.0]);
    let nu = Vector6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.01);
    let before = allocs();
    let mut acc = Joints::zeros();
    for _ in 0..100 {
        let (f_m_c, cje) = arm.fmc_cje(&q);
        let (qd, _) = resolved_rate(&cje, &nu, &policy);
        let (qd2, _) = ibvs.rate(&l, &cje, &ke);
        acc += qd
            + qd2
            + f_m_c
                .translation
                .vector
                .fixed_rows::<3>(0)
                .push(0.0)
                .push(0.0)
                .push(0.0);
        stepper.step(&mut q, &qd, 0.01);
        acc[0] += arm.manipulability(&q);
    }
    let after = allocs();
    let c = |f: &mut dyn FnMut()| {
        let b = allocs();
        f();
        allocs() - b
    };
    let (_, cje) = arm.fmc_cje(&q);
    let per_call = [
        c(&mut || {
            std::hint::black_box(arm.fmc_cje(&q));
        }),
        c(&mut || {
            std::hint::black_box(resolved_rate(&cje, &nu, &policy));
        }),
        c(&mut || {
            std::hint::black_box(ibvs.rate(&l, &cje, &ke));
        }),
        c(&mut || {
            std::hint::black_box(stepper.step(&mut q, &nu, 0.01));
        }),
        c(&mut || {
            std::hint::black_box(arm.manipulability(&q));
        }),
    ];
    assert_eq!(
        per_call, [0; 5],
        "allocations per call: fk+J, resolved rate, joint IBVS, step, manipulability"
    );
    assert!(acc.iter().all(|x| x.is_finite()));
    assert_eq!(
        after - before,
        0,
        "{} allocations in 100 ticks",
        after - before
    );
}
