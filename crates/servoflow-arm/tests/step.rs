//! Joint stepping (arm.md §1): whole-vector speed scaling, Euler, the `stop` and `clamp` limit
//! policies, and a tutorial run that hits a limit.

mod common;

use common::{c_m_o0, cd_m_o, f_m_o, features, interaction};
use nalgebra::DVector;
use servoflow_arm::{Arm, JointIbvs, JointLimits, JointStepper, Joints, LimitPolicy, StepEvent};

fn limits() -> JointLimits {
    JointLimits {
        min: Joints::repeat(-1.0),
        max: Joints::new(1.0, 0.0, 1.0, 1.0, 1.0, 1.0),
    }
}

#[test]
fn speed_scaling_scales_the_whole_vector() {
    let mut st = JointStepper::new(limits(), Joints::repeat(0.7), LimitPolicy::StopAtLimit);
    let mut q = Joints::repeat(-0.5);
    let cmd = Joints::new(1.4, 0.35, -0.7, 0.0, 0.1, -0.2);
    let rep = st.step(&mut q, &cmd, 0.1);
    assert_eq!(rep.speed_scale, 0.5);
    assert_eq!(rep.applied_qdot, cmd * 0.5);
    assert!((q - (Joints::repeat(-0.5) + cmd * 0.05)).amax() < 1e-15);
    assert!(rep.event.is_none());
    // Within the limit: untouched.
    let (v, s) = st.scale_speed(&Joints::repeat(0.7));
    assert_eq!((v, s), (Joints::repeat(0.7), 1.0));
}

#[test]
fn stop_moves_back_to_the_limit_then_freezes_while_the_step_stays_past() {
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::StopAtLimit);
    let q0 = Joints::new(0.1, -0.01, 0.2, 0.0, 0.0, 0.0);
    let mut q = q0;
    let cmd = Joints::new(0.2, 0.5, -0.1, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(
        rep.event,
        Some(StepEvent::LimitReached {
            joint: 1,
            upper: true
        })
    );
    assert_eq!(q[1], 0.0, "joint 2 sits exactly on its limit");
    // Every joint moved back along q̇: 0.02 s of motion instead of 0.04 s.
    assert!((q - (q0 + cmd * 0.02)).amax() < 1e-15, "{q:?}");
    assert!((q - (q0 + rep.applied_qdot * 0.04)).amax() < 1e-15);
    assert_eq!(st.frozen_on(), Some(1));
    // Still pushing outwards: frozen, nothing moves.
    let before = q;
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(rep.event, Some(StepEvent::Frozen { joint: 1 }));
    assert_eq!(q, before);
    assert_eq!(rep.applied_qdot, Joints::zeros());
    // q̇_j = 0 keeps q_j + dt q̇_j on the limit: ViSP's `>=` keeps it frozen.
    let rep = st.step(&mut q, &Joints::new(0.3, 0.0, 0.0, 0.0, 0.0, 0.0), 0.04);
    assert_eq!(rep.event, Some(StepEvent::Frozen { joint: 1 }));
    assert_eq!(q, before);
    // Pulling back inside: free again, the full step is made.
    let back = Joints::new(0.3, -0.1, 0.0, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &back, 0.04);
    assert!(rep.event.is_none());
    assert_eq!(st.frozen_on(), None);
    assert!((q - (before + back * 0.04)).amax() < 1e-15);
}

#[test]
fn clamp_holds_only_the_crossing_joint() {
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::Clamp);
    let q0 = Joints::new(0.1, -0.01, 0.2, 0.0, 0.0, 0.0);
    let mut q = q0;
    let cmd = Joints::new(0.2, 0.5, -0.1, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(
        rep.event,
        Some(StepEvent::LimitReached {
            joint: 1,
            upper: true
        })
    );
    assert_eq!(q[1], 0.0);
    assert!((q[0] - (0.1 + 0.2 * 0.04)).abs() < 1e-15 && (q[2] - (0.2 - 0.1 * 0.04)).abs() < 1e-15);
    assert!((rep.applied_qdot[1] - 0.25).abs() < 1e-12);
    let rep = st.step(&mut q, &cmd, 0.04);
    assert_eq!(q[1], 0.0);
    assert!(
        (q[0] - (0.1 + 0.2 * 0.08)).abs() < 1e-15,
        "the other joints keep moving"
    );
    assert_eq!(rep.applied_qdot[1], 0.0);
    assert_eq!(LimitPolicy::from_name("clamp"), Some(LimitPolicy::Clamp));
    assert_eq!(LimitPolicy::from_name("stop"), Some(LimitPolicy::Stop));
    assert_eq!(
        LimitPolicy::from_name("stop_at_limit"),
        Some(LimitPolicy::StopAtLimit)
    );
    assert_eq!(LimitPolicy::from_name("stop_visp"), None);
    assert_eq!(LimitPolicy::from_name("bounce"), None);
}

/// The tutorial with joint 5's upper limit lowered to 2.43 rad (it starts at 2.4183 and rises).
fn tutorial_with_low_q5_max(policy: LimitPolicy) -> (Vec<Joints>, Vec<Option<StepEvent>>) {
    let mut arm = Arm::viper850().unwrap();
    let mut q = arm
        .ik_camera(&(f_m_o() * c_m_o0().inverse()))
        .unwrap()
        .best();
    arm.limits.max[4] = 2.43;
    let mut st = JointStepper::new(arm.limits, arm.qdot_max, policy);
    let mut ibvs = JointIbvs::new(8);
    let (s_star, _) = features(&cd_m_o());
    let (mut qs, mut evs) = (Vec::new(), Vec::new());
    for _ in 0..150 {
        let (f_m_c, c_j_e) = arm.fmc_cje(&q);
        let (s, z) = features(&(f_m_c.inverse() * f_m_o()));
        let ke: DVector<f64> = -0.5 * (&s - &s_star);
        let (qdot, _) = ibvs.rate(&interaction(&s, &z), &c_j_e, &ke);
        qs.push(q);
        evs.push(st.step(&mut q, &qdot, 0.04).event);
    }
    qs.push(q); // qs[k + 1] is the state after step k
    (qs, evs)
}

#[test]
fn tutorial_hitting_a_limit_under_stop_at_limit_and_clamp() {
    let (qs, evs) = tutorial_with_low_q5_max(LimitPolicy::StopAtLimit);
    let hit = evs
        .iter()
        .position(|e| {
            matches!(
                e,
                Some(StepEvent::LimitReached {
                    joint: 4,
                    upper: true
                })
            )
        })
        .expect("joint 5 reaches 2.43");
    assert_eq!(qs[hit + 1][4], 2.43);
    // Frozen afterwards for as long as the law keeps pushing q5 up: nothing moves. On a static
    // target the error, hence q̇, no longer changes, so the robot stays stuck to the end (ViSP too).
    let frozen = evs[hit + 1..]
        .iter()
        .take_while(|e| matches!(e, Some(StepEvent::Frozen { joint: 4 })))
        .count();
    assert_eq!(
        hit + 1 + frozen,
        evs.len(),
        "frozen from the hit to the end"
    );
    for k in hit + 1..=hit + frozen {
        assert_eq!(qs[k + 1], qs[hit + 1]);
    }
    assert!(qs.iter().all(|q| q[4] <= 2.43));
    let (qc, evc) = tutorial_with_low_q5_max(LimitPolicy::Clamp);
    assert!(qc.iter().all(|q| q[4] <= 2.43));
    let k = evc.iter().position(|e| e.is_some()).unwrap();
    assert_eq!(k, hit, "both policies meet the limit on the same step");
    assert_eq!(qc[k + 1][4], 2.43);
    assert_ne!(
        qc[k + 2],
        qc[k + 1],
        "under clamp the other joints keep moving"
    );
}

#[test]
fn stop_visp_leaves_the_limit_when_the_step_goes_back_inside() {
    // ViSP's isInJointLimit reports a joint only when it is strictly past its limit (`difft >
    // diff` from 0), and arm.md §1 freezes "for as long as q_j + dt q̇_j would stay past": a joint
    // sitting exactly on its limit, commanded back inside, moves the full step.
    let mut st = JointStepper::new(limits(), Joints::repeat(10.0), LimitPolicy::Stop);
    let mut q = Joints::new(0.1, -0.03, 0.2, 0.0, 0.0, 0.0);
    let cmd = Joints::new(0.2, 0.5, -0.1, 0.0, 0.0, 0.0);
    st.step(&mut q, &cmd, 0.04); // q2 = −0.01
    st.step(&mut q, &cmd, 0.04); // q2 = 0.01: one sample past
    let rep = st.step(&mut q, &cmd, 0.04); // back onto 0
    assert!(matches!(
        rep.event,
        Some(StepEvent::LimitReached {
            joint: 1,
            upper: true
        })
    ));
    assert_eq!(q[1], 0.0);
    let on = q;
    let back = Joints::new(0.3, -0.1, 0.0, 0.0, 0.0, 0.0);
    let rep = st.step(&mut q, &back, 0.04);
    assert!(rep.event.is_none(), "{:?}", rep.event);
    assert!((q - (on + back * 0.04)).amax() < 1e-15, "{q:?}");
}
