//! Tests written for a cargo-mutants pass over servoflow-arm's `step.rs` and `rate.rs`
//! (docs/mutation-testing.md): the lower limits under every policy, two joints past
//! their limits (the furthest wins, lower limits first on a tie), the `stop` policy's unscaled
//! step out of a freeze, and an undamped resolved rate through an exactly singular Jacobian.

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};
use servoflow_arm::{
    resolved_rate, DampingPolicy, JointIbvs, JointLimits, JointStepper, Joints, LimitPolicy,
    StepEvent,
};

fn limits() -> JointLimits {
    JointLimits {
        min: Joints::repeat(-1.0),
        max: Joints::new(1.0, 0.0, 1.0, 1.0, 1.0, 1.0),
    }
}

fn reached(joint: usize, upper: bool) -> Option<StepEvent> {
    Some(StepEvent::LimitReached { joint, upper })
}

#[test]
fn stop_at_limit_on_a_lower_limit_moves_back_freezes_at_it_and_leaves() {
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::StopAtLimit);
    let q0 = Joints::new(0.1, -0.5, -0.99, 0.0, 0.0, 0.0);
    let mut q = q0;
    let cmd = Joints::new(0.2, 0.1, -0.5, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(rep.event, reached(2, false));
    assert_eq!(q[2], -1.0);
    // 0.02 s of motion: joint 3 reaches −1 after 0.01/0.5 s.
    assert!((q - (q0 + cmd * 0.02)).amax() < 1e-15, "{q:?}");
    assert_eq!(st.frozen_on(), Some(2));
    let on = q;
    // q̇₃ = 0 keeps q₃ + dt q̇₃ on the lower limit (≤ min): still frozen.
    let rep = st.step(&mut q, &Joints::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0), 0.04);
    assert_eq!(rep.event, Some(StepEvent::Frozen { joint: 2 }));
    assert_eq!(q, on);
    let back = Joints::new(0.0, 0.0, 0.1, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &back, 0.04);
    assert_eq!(rep.event, None);
    assert_eq!(st.frozen_on(), None);
    assert!((q - (on + back * 0.04)).amax() < 1e-15);
}

#[test]
fn clamp_holds_every_crossing_joint_and_reports_the_first() {
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::Clamp);
    let q0 = Joints::new(0.1, -0.01, 0.2, -0.99, 0.0, 0.0);
    let mut q = q0;
    let cmd = Joints::new(0.2, 0.5, -0.1, -0.5, 0.0, 0.0);
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(rep.event, reached(1, true), "the first crossing joint");
    assert_eq!(q[1], 0.0);
    assert_eq!(q[3], -1.0, "the lower limit holds joint 4");
    assert!((rep.applied_qdot[3] - -0.25).abs() < 1e-12);
    assert!((q[0] - (0.1 + 0.2 * 0.04)).abs() < 1e-15);
    // Only a lower crossing: reported as such.
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::Clamp);
    let mut q = Joints::new(0.0, -0.5, 0.0, -0.99, 0.0, 0.0);
    let rep = st.step(&mut q, &Joints::new(0.0, 0.0, 0.0, -0.5, 0.0, 0.0), 0.04);
    assert_eq!(rep.event, reached(3, false));
    assert_eq!(q[3], -1.0);
}

#[test]
fn stop_brings_back_the_joint_furthest_past_a_limit() {
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::Stop);
    // Joint 2 is 0.02 past its upper limit, joint 4 0.05 past its lower one.
    let q0 = Joints::new(0.1, 0.02, 0.2, -1.05, 0.0, 0.0);
    let mut q = q0;
    let cmd = Joints::new(0.2, 0.1, -0.1, 0.5, 0.0, 0.0);
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(rep.event, reached(3, false));
    assert_eq!(q[3], -1.0);
    // Every joint moved along q̇ by the 0.1 s that brings joint 4 from −1.05 to −1.
    let want = q0 + cmd * 0.1;
    assert!((q - want).abs().max() < 1e-15, "{q:?} vs {want:?}");
    assert!((q - (q0 + rep.applied_qdot * 0.04)).amax() < 1e-15);
    assert_eq!(st.frozen_on(), Some(3));
}

#[test]
fn stop_breaks_a_tie_in_favour_of_the_lower_limits() {
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::Stop);
    // Both exactly 0.25 past: joint 2 above its max 0, joint 5 below its min −1.
    let mut q = Joints::new(0.0, 0.25, 0.0, 0.0, -1.25, 0.0);
    let rep = st.step(&mut q, &Joints::new(0.0, -1.0, 0.0, 0.0, 1.0, 0.0), 0.04);
    assert_eq!(rep.event, reached(4, false));
    assert_eq!(q[4], -1.0);
    assert!(
        q[1].abs() < 1e-15,
        "joint 2 moved back by the same 0.25 s: {}",
        q[1]
    );
}

#[test]
fn stop_steps_out_of_a_freeze_without_speed_scaling() {
    let mut st = JointStepper::new(limits(), Joints::repeat(0.1), LimitPolicy::Stop);
    let mut q = Joints::new(0.0, 0.08, 0.0, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &Joints::new(0.0, 0.05, 0.0, 0.0, 0.0, 0.0), 0.04);
    assert_eq!(rep.event, reached(1, true));
    assert_eq!(q[1], 0.0);
    assert_eq!(st.frozen_on(), Some(1));
    // Frozen: the rates are not scaled (scale 1), and the one that leaves the limit is applied
    // in full, 1.0 rad/s past q̇_max = 0.1, as in vpSimulatorViper850.
    let out = Joints::new(0.0, -1.0, 0.5, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &out, 0.04);
    assert_eq!(rep.event, None);
    assert_eq!(rep.speed_scale, 1.0);
    assert!((q - out * 0.04).amax() < 1e-15, "{q:?}");
    assert_eq!(st.frozen_on(), None);
    // Free again: scaled to 0.1 / 1.0.
    let rep = st.step(&mut q, &out, 0.04);
    assert!((rep.speed_scale - 0.1).abs() < 1e-15);
}

#[test]
fn an_undamped_rate_through_a_singular_jacobian_drops_the_null_direction() {
    let c_j_e = Matrix6::from_diagonal(&Vector6::new(2.0, 1.0, 1.0, 1.0, 0.5, 0.0));
    let nu = Vector6::repeat(1.0);
    let policy = DampingPolicy {
        w_switch: 1e-3,
        lambda_max: 0.0,
    };
    let (qdot, rep) = resolved_rate(&c_j_e, &nu, &policy);
    assert_eq!(rep.manipulability, 0.0);
    assert_eq!(rep.damping, 0.0);
    let want = Joints::new(0.5, 1.0, 1.0, 1.0, 2.0, 0.0);
    assert!((qdot - want).amax() < 1e-12, "{qdot:?}");
}

/// The joint-space pseudo-inverse keeps a singular value 1e-4 of the largest (above the relative
/// threshold 1e-6: its eigenvalue 1e-8 of JᵀJ is above 1e-12) and drops one at 1e-7.
#[test]
fn the_joint_space_pseudo_inverse_cuts_relative_to_the_largest_singular_value() {
    let ke = DVector::from_vec(vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    let mut ibvs = JointIbvs::new(6);
    let small =
        |s: f64| DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 1.0, 1.0, 1.0, 1.0, s]));
    let (qdot, rank) = ibvs.rate(&small(1e-4), &Matrix6::identity(), &ke);
    assert_eq!(rank, 6);
    let want = Joints::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6e4);
    assert!((qdot - want).amax() < 1e-9 * 0.6e4, "{qdot:?}");
    let (qdot, rank) = ibvs.rate(&small(1e-7), &Matrix6::identity(), &ke);
    assert_eq!(rank, 5);
    let want = Joints::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.0);
    assert!((qdot - want).amax() < 1e-12, "{qdot:?}");
}

/// A step that lands exactly on a limit is no crossing (no event, no freeze) under
/// `stop_at_limit` and `clamp`; a frozen joint pulled back slowly (q̇ = 0.01 rad/s, 0.4 mrad a
/// step) is free again.
#[test]
fn a_step_landing_exactly_on_a_limit_crosses_nothing() {
    for policy in [LimitPolicy::StopAtLimit, LimitPolicy::Clamp] {
        let mut st = JointStepper::new(limits(), Joints::repeat(10.0), policy);
        // dt = 1/16 s and 8 rad/s: exactly 0.5 rad, from −0.5 onto −1 (joint 1) and 0 (joint 2).
        let mut q = Joints::new(-0.5, -0.5, 0.0, 0.0, 0.0, 0.0);
        let rep = st.step(&mut q, &Joints::new(-8.0, 8.0, 0.0, 0.0, 0.0, 0.0), 0.0625);
        assert_eq!(rep.event, None, "{policy:?}");
        assert_eq!(st.frozen_on(), None, "{policy:?}");
        assert_eq!((q[0], q[1]), (-1.0, 0.0));
    }
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::StopAtLimit);
    let mut q = Joints::new(0.0, -0.01, 0.0, 0.0, 0.0, 0.0);
    st.step(&mut q, &Joints::new(0.0, 0.5, 0.0, 0.0, 0.0, 0.0), 0.04);
    assert_eq!(st.frozen_on(), Some(1));
    let rep = st.step(&mut q, &Joints::new(0.0, -0.01, 0.0, 0.0, 0.0, 0.0), 0.04);
    assert_eq!(rep.event, None);
    assert_eq!(st.frozen_on(), None);
    assert!((q[1] - -0.0004).abs() < 1e-15, "{}", q[1]);
}
