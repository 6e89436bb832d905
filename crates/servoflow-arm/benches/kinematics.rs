//! Per-tick arm kinematics: fMc + cVe·eJe, then the resolved rate (bench key
//! `arm_kinematics_us_per_tick` in issue 14), and the joint-space IBVS solve for 4 points.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{DMatrix, DVector, Vector6};
use servoflow_arm::{
    resolved_rate, Arm, DampingPolicy, JointIbvs, JointStepper, Joints, LimitPolicy,
};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let arm = Arm::viper850().expect("built-in viper850");
    let policy = DampingPolicy::default();
    let q = Joints::from_fn(|i, _| [41.07f64, -83.9, 135.7, -9.5, 138.6, -15.0][i].to_radians());
    let nu = Vector6::new(0.01, -0.04, -0.06, 0.07, 0.001, 0.5);
    c.bench_function("arm_kinematics_per_tick", |b| {
        b.iter(|| {
            let (f_m_c, cje) = arm.fmc_cje(black_box(&q));
            let (qdot, rep) = resolved_rate(&cje, black_box(&nu), &policy);
            black_box((f_m_c, qdot, rep))
        })
    });
    let l = DMatrix::from_fn(8, 6, |r, k| ((r * 7 + k * 3) % 11) as f64 * 0.1 - 0.5);
    let ke = DVector::from_fn(8, |r, _| 0.01 * r as f64);
    let mut ibvs = JointIbvs::new(8);
    c.bench_function("arm_joint_ibvs_4pts_per_tick", |b| {
        b.iter(|| {
            let (f_m_c, cje) = arm.fmc_cje(black_box(&q));
            black_box((f_m_c, ibvs.rate(black_box(&l), &cje, &ke)))
        })
    });
    let mut stepper = JointStepper::new(arm.limits, arm.qdot_max, LimitPolicy::StopAtLimit);
    c.bench_function("arm_joint_step", |b| {
        b.iter(|| {
            let mut qq = q;
            black_box(stepper.step(&mut qq, black_box(&nu), 0.01))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
