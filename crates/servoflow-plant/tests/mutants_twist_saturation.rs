//! The `twist_saturation` block through `Block::output`: ν passed through when every component is
//! within its limit (s = 1, no event), else s·ν with s = min_i(limit_i/|ν_i|) over the components
//! past their limit and the `saturated` event; the first three components against the linear
//! limit, the last three against the angular one; `enabled = false` passes anything through.

use servoflow_core::{Block, Events, Inputs, Outputs, Signal, Tick};
use servoflow_plant::twist_saturation::{Params, TwistSaturation};

/// (out, scale, saturated) of one `output` call with input ν.
fn run(p: Params, nu: [f64; 6]) -> (Vec<f64>, f64, bool) {
    let mut b = TwistSaturation::new(p);
    assert!(!b.has_update());
    let d: &dyn Block = &b;
    assert_eq!(d.events(), ["saturated"]);
    let outs: Vec<Signal> = d.outputs().iter().map(|p| p.shape.allocate()).collect();
    let mut outs = outs;
    let ins = [Signal::Vector(nu.to_vec())];
    let mut flags = vec![false; d.events().len()];
    b.output(
        &Tick {
            k: 0,
            t: 0.0,
            dt: 0.01,
        },
        &Inputs::new(&ins, &[true]),
        &mut Outputs::new(&mut outs),
        &mut Events::new(&mut flags),
    );
    (
        outs[0].as_vector().to_vec(),
        outs[1].as_vector()[0],
        flags[0],
    )
}

fn limits(lin: f64, ang: f64) -> Params {
    Params {
        enabled: true,
        max_linear_speed: lin,
        max_angular_speed: ang,
    }
}

#[test]
fn within_the_limits_the_twist_passes_unchanged() {
    // Each component at most its own limit (ωx = 1.5 is over the linear 1.0, not the angular 2.0).
    let nu = [1.0, -0.9, 0.3, 1.5, -2.0, 0.1];
    let (out, s, ev) = run(limits(1.0, 2.0), nu);
    assert_eq!((out.as_slice(), s, ev), (nu.as_slice(), 1.0, false));
}

#[test]
fn past_a_limit_the_whole_twist_is_scaled_by_the_worst_ratio() {
    // vy = −2.5 (limit 1: 0.4) and ωz = 3 (limit 2: 2/3): s = 0.4 for every component.
    let nu = [0.5, -2.5, 0.2, 0.3, 0.0, 3.0];
    let (out, s, ev) = run(limits(1.0, 2.0), nu);
    assert!((s - 0.4).abs() < 1e-15, "{s}");
    assert!(ev);
    for (o, x) in out.iter().zip(nu) {
        assert!((o - 0.4 * x).abs() < 1e-15, "{o} vs {}", 0.4 * x);
    }
    // Only an angular component past its limit: s = 2/4.
    let (out, s, ev) = run(limits(1.0, 2.0), [0.1, 0.0, 0.0, 0.0, -4.0, 0.0]);
    assert_eq!((s, ev), (0.5, true));
    assert_eq!(out, [0.05, 0.0, 0.0, 0.0, -2.0, 0.0]);
}

#[test]
fn disabled_passes_anything_through() {
    let nu = [5.0, -7.0, 3.0, 10.0, 0.0, -9.0];
    let p = Params {
        enabled: false,
        ..limits(1.0, 2.0)
    };
    let (out, s, ev) = run(p, nu);
    assert_eq!((out.as_slice(), s, ev), (nu.as_slice(), 1.0, false));
}

#[test]
fn registered_with_its_defaults() {
    let mut reg = servoflow_core::Registry::new();
    servoflow_plant::register(&mut reg);
    assert!(reg.get("twist_saturation").is_some());
    let p = Params::default();
    assert!(p.enabled);
    assert_eq!(p.max_linear_speed, 1.0);
    assert_eq!(p.max_angular_speed, std::f64::consts::FRAC_PI_2);
}
