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
    assert!(rep.manipulability > DampingPolicy::default().w_switch);
    assert!((rep.manipulability - arm.manipulability(&q)).abs() < 1e-12);
    let exact = cje.try_inverse().unwrap() * nu;
    assert!((qdot - exact).amax() < 1e-10);
}

#[test]
fn damping_switches_on_near_the_wrist_singularity_and_bounds_the_rates() {
    let arm = Arm::viper850().unwrap();
    let p = DampingPolicy::default();
    let nu = nalgebra::Vector6::new(0.0, 0.0, 0.0, 0.1, 0.1, 0.0);
    let mut last_lambda = 0.0;
    for q5 in [2.0, 1.0, 1e-2, 0.0] {
        let (_, cje) = arm.fmc_cje(&deg([20.0, -70.0, 140.0, 10.0, q5, 5.0]));
        let (qdot, rep) = resolved_rate(&cje, &nu, &p);
        assert!(rep.manipulability < p.w_switch);
        assert!(rep.damping > last_lambda && rep.damping <= p.lambda_max);
        last_lambda = rep.damping;
        assert!(
            qdot.amax().is_finite() && qdot.amax() < 0.2 / rep.damping,
            "q̇ {qdot:?}"
        );
        // Damped least squares: q̇ solves (JᵀJ + λ²I) q̇ = Jᵀ ν.
        let lhs =
            (cje.transpose() * cje + nalgebra::Matrix6::identity() * rep.damping.powi(2)) * qdot;
        assert!((lhs - cje.transpose() * nu).amax() < 1e-10);
    }
}

#[test]
fn damping_is_continuous_at_the_switch() {
    let p = DampingPolicy {
        w_switch: 0.5,
        lambda_max: 0.1,
    };
    let j = nalgebra::Matrix6::from_diagonal(&nalgebra::Vector6::new(
        1.0,
        1.0,
        1.0,
        1.0,
        1.0,
        0.5 - 1e-9,
    ));
    let nu = nalgebra::Vector6::repeat(1.0);
    let (q_in, rep) = resolved_rate(&j, &nu, &p);
    assert!(rep.damping > 0.0 && rep.damping < 1e-4);
    assert!((q_in[5] - 2.0).abs() < 1e-6);
}

#[test]
fn manipulability_figures_quoted_in_the_damping_doc() {
    let arm = Arm::viper850().unwrap();
    let q0 = deg([
        41.068877, -83.908197, 135.719845, -9.508247, 138.560274, -15.022597,
    ]);
    let w0 = arm.manipulability(&q0);
    assert!((w0 - 0.0207).abs() < 5e-5, "tutorial start w = {w0}");
    for q5 in [90.0f64, 10.0, 2.3] {
        let w = arm.manipulability(&deg([20.0, -70.0, 140.0, 10.0, q5, 5.0]));
        assert!(
            (w - 0.0506 * q5.to_radians().sin()).abs() < 1e-4 * w.max(1e-3) * 10.0,
            "w at q5 = {q5}° is {w}"
        );
    }
    let w_edge = arm.manipulability(&deg([20.0, -70.0, 140.0, 10.0, 2.265, 5.0]));
    assert!(
        (w_edge - DampingPolicy::default().w_switch).abs() < 1e-5,
        "{w_edge}"
    );
}
