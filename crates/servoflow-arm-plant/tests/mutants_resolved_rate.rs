//! The `resolved_rate` block against closed forms on a diagonal and a rotated-diagonal Jacobian:
//! q̇_i = ν_i / j_i (exact inverse) and q̇_i = j_i ν_i / (j_i² + λ²) (damped least squares, with
//! λ = λ_max (1 − w/w_switch)); w = |det J| = Π j_i. Ports: inputs twist, jacobian; outputs qdot,
//! manipulability, damping; event damped.

use servoflow_arm_plant::resolved_rate::{Params, ResolvedRate};
use servoflow_core::testkit::Harness;
use servoflow_core::{Block, Events, Inputs, Outputs, Tick};

fn run(hs: &mut Harness, nu: [f64; 6], j: &[f64]) -> bool {
    hs.inputs[0].as_vector_mut().copy_from_slice(&nu);
    hs.inputs[1].as_vector_mut().copy_from_slice(j);
    let mut flags = [false];
    hs.block.output(
        &Tick {
            k: 0,
            t: 0.0,
            dt: 0.01,
        },
        &Inputs::new(&hs.inputs, &hs.connected),
        &mut Outputs::new(&mut hs.outputs),
        &mut Events::new(&mut flags),
    );
    flags[0]
}

fn diag(d: [f64; 6]) -> Vec<f64> {
    let mut j = vec![0.0; 36];
    for i in 0..6 {
        j[i * 6 + i] = d[i];
    }
    j
}

fn block() -> Harness {
    let b = ResolvedRate::new(Params {
        w_switch: 2e-3,
        lambda_max: 0.05,
    });
    assert!(!b.has_update());
    Harness::new(Box::new(b), 0.01, 1).unwrap()
}

#[test]
fn exact_inverse_above_the_switch() {
    let mut hs = block();
    let d = [0.5, -0.4, 0.8, 1.2, 0.3, -0.9];
    let nu = [0.1, -0.2, 0.05, 0.3, -0.1, 0.2];
    assert!(!run(&mut hs, nu, &diag(d)));
    let w: f64 = d.iter().product::<f64>().abs();
    for i in 0..6 {
        let want = nu[i] / d[i];
        assert!(
            (hs.outputs[0].as_vector()[i] - want).abs() < 1e-12,
            "q̇[{i}]"
        );
    }
    assert!((hs.outputs[1].as_vector()[0] - w).abs() < 1e-15);
    assert_eq!(hs.outputs[2].as_vector()[0], 0.0);
    // A full matrix: J = R·diag·Rᵀ with R a rotation about z in the first two axes; then
    // J⁻¹ ν = R diag⁻¹ Rᵀ ν, |det| the same.
    let (c, s) = (0.6f64, 0.8f64);
    let mut j = diag(d);
    let (a, b) = (d[0], d[1]);
    j[0] = c * c * a + s * s * b;
    j[1] = c * s * (a - b);
    j[6] = c * s * (a - b);
    j[7] = s * s * a + c * c * b;
    assert!(!run(&mut hs, nu, &j));
    let rt = [c * nu[0] + s * nu[1], -s * nu[0] + c * nu[1]];
    let x = [rt[0] / a, rt[1] / b];
    let want = [c * x[0] - s * x[1], s * x[0] + c * x[1]];
    for (i, w) in want.iter().enumerate() {
        assert!((hs.outputs[0].as_vector()[i] - w).abs() < 1e-12, "q̇[{i}]");
    }
    assert!((hs.outputs[1].as_vector()[0] - w).abs() < 1e-14);
}

#[test]
fn damped_least_squares_below_the_switch() {
    let mut hs = block();
    // w = 1e-3 = half the switch: λ = 0.05 · 0.5 = 0.025.
    let d = [1.0, 1.0, 1.0, 1.0, 0.1, 0.01];
    let nu = [0.1, -0.2, 0.05, 0.3, -0.1, 0.2];
    assert!(run(&mut hs, nu, &diag(d)));
    let lam: f64 = 0.025;
    for i in 0..6 {
        let want = d[i] * nu[i] / (d[i] * d[i] + lam * lam);
        assert!(
            (hs.outputs[0].as_vector()[i] - want).abs() < 1e-12,
            "q̇[{i}]: {:?}",
            hs.outputs[0].as_vector()
        );
    }
    assert!((hs.outputs[1].as_vector()[0] - 1e-3).abs() < 1e-15);
    assert!((hs.outputs[2].as_vector()[0] - lam).abs() < 1e-15);
}

#[test]
fn non_finite_inputs_give_nan_outputs() {
    let mut hs = block();
    let mut j = diag([1.0; 6]);
    j[7] = f64::NAN;
    assert!(!run(&mut hs, [0.0; 6], &j));
    assert!(hs
        .outputs
        .iter()
        .all(|o| o.as_vector().iter().all(|x| x.is_nan())));
    let mut hs = block();
    assert!(!run(
        &mut hs,
        [0.0, f64::INFINITY, 0.0, 0.0, 0.0, 0.0],
        &diag([1.0; 6])
    ));
    assert!(hs
        .outputs
        .iter()
        .all(|o| o.as_vector().iter().all(|x| x.is_nan())));
}

#[test]
fn block_types_are_registered() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_arm_plant::register(&mut reg);
    assert!(reg.get("arm_plant").is_some());
    let r = servoflow_core::testkit::check_type(&reg, "resolved_rate", "w_switch = 0.01", None)
        .unwrap();
    assert!(r.problems.is_empty(), "{:?}", r.problems);
}

fn with(w_switch: f64, lambda_max: f64) -> Harness {
    let b = ResolvedRate::new(Params {
        w_switch,
        lambda_max,
    });
    Harness::new(Box::new(b), 0.01, 1).unwrap()
}

/// q̇ against the damped least squares of a diagonal Jacobian, q̇_i = j_i ν_i / (j_i² + λ²)
/// (λ = 0: the exact inverse), relative tolerance 1e-12.
fn assert_dls(hs: &Harness, d: [f64; 6], nu: [f64; 6], lam: f64, what: &str) {
    for i in 0..6 {
        let want = d[i] * nu[i] / (d[i] * d[i] + lam * lam);
        let got = hs.outputs[0].as_vector()[i];
        assert!(
            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
            "{what}: q̇[{i}] {got} vs {want}"
        );
    }
    assert!(
        (hs.outputs[2].as_vector()[0] - lam).abs() < 1e-15,
        "{what}: damping {} vs {lam}",
        hs.outputs[2].as_vector()[0]
    );
}

/// w_switch: the same Jacobian (w = 1e-3) is inverted exactly below a switch of 5e-4 and damped
/// with λ = λ_max (1 − w/w_switch) above it: 0.05 · 0.75 for 4e-3.
#[test]
fn w_switch_is_where_damping_starts() {
    let d = [1.0, 1.0, 1.0, 1.0, 0.1, 0.01];
    let nu = [0.1, -0.2, 0.05, 0.3, -0.1, 0.2];
    let mut hs = with(5e-4, 0.05);
    assert!(!run(&mut hs, nu, &diag(d)), "no `damped` below the switch");
    assert_dls(&hs, d, nu, 0.0, "w_switch 5e-4");
    let mut hs = with(4e-3, 0.05);
    assert!(run(&mut hs, nu, &diag(d)));
    assert_dls(&hs, d, nu, 0.05 * 0.75, "w_switch 4e-3");
}

/// lambda_max: λ = λ_max (1 − w/w_switch) at w = w_switch / 2 is λ_max / 2; λ_max = 0 is the
/// exact inverse even below the switch, without the event.
#[test]
fn lambda_max_is_the_damping_at_zero_manipulability() {
    let d = [1.0, 1.0, 1.0, 1.0, 0.1, 0.01];
    let nu = [0.1, -0.2, 0.05, 0.3, -0.1, 0.2];
    let mut hs = with(2e-3, 0.2);
    assert!(run(&mut hs, nu, &diag(d)));
    assert_dls(&hs, d, nu, 0.1, "lambda_max 0.2");
    let mut hs = with(2e-3, 0.0);
    assert!(!run(&mut hs, nu, &diag(d)));
    assert_dls(&hs, d, nu, 0.0, "lambda_max 0");
}
