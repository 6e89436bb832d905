//! Resolved rate with damped least squares near singularities.

use servoflow_arm::{resolved_rate, Arm, DampingPolicy, Joints};

fn deg(v: [f64; 6]) -> Joints {
    Joints::from_fn(|i, _| v[i].to_radians())
}

#[test]
fn plain_inverse_far_from_singularities() {
    let arm = Arm::viper850().unwrap();
    let q = deg([20.0, -70.0, 140.0, 10.0, 80.0, 5.0]);
    let (_, cje) = arm.fmc_cje(&q);
    let nu = nalgebra::Vector6::new(0.05, -0.02, 0.03, 0.1, -0.2, 0.05);
    let (qdot, rep) = resolved_rate(&cje, &nu, &DampingPolicy::default());
    assert_eq!(rep.damping, 0.0);
    assert!(rep.sigma_min > DampingPolicy::default().sigma_switch);
    let exact = cje.try_inverse().unwrap() * nu;
    assert!((qdot - exact).amax() < 1e-10);
}

#[test]
fn damping_switches_on_near_the_wrist_singularity_and_bounds_the_rates() {
    let arm = Arm::viper850().unwrap();
    let p = DampingPolicy::default();
    let nu = nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.1, 0.1, 0.0);
    let mut last_lambda = 0.0;
    for q5 in [1e-2, 1e-3, 1e-5, 0.0] {
        let (_, cje) = arm.fmc_cje(&deg([20.0, -70.0, 140.0, 10.0, q5, 5.0]));
        let (qdot, rep) = resolved_rate(&cje, &nu, &p);
        assert!(rep.sigma_min < p.sigma_switch);
        assert!(rep.damping > last_lambda && rep.damping <= p.lambda_max);
        last_lambda = rep.damping;
        assert!(qdot.amax().is_finite() && qdot.amax() < 0.2 / rep.damping, "q̇ {qdot:?}");
        // Damped least squares: q̇ solves (JᵀJ + λ²I) q̇ = Jᵀ ν.
        let lhs = (cje.transpose() * cje + nalgebra::Matrix6::identity() * rep.damping.powi(2)) * qdot;
        assert!((lhs - cje.transpose() * nu).amax() < 1e-10);
    }
}

#[test]
fn damping_is_continuous_at_the_switch() {
    let p = DampingPolicy { sigma_switch: 0.5, lambda_max: 0.1 };
    let j = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::new(1.0, 1.0, 1.0, 1.0, 1.0, 0.5 - 1e-9));
    let nu = nalgebra::Vector6::repeat(1.0);
    let (q_in, rep) = resolved_rate(&j, &nu, &p);
    assert!(rep.damping > 0.0 && rep.damping < 1e-4);
    assert!((q_in[5] - 2.0).abs() < 1e-6);
}
