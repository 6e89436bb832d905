//! The options of `twist_saturation` (vpSimulatorCamera's saturation, `multipoint.md` §3)
//! changed one by one: the whole twist is scaled by s = min_i(limit_i/|ν_i|) over the components
//! past their limit, computed by hand here. Ports: input `in`; outputs `out`, `scale`.

use servoflow_core::testkit::Harness;
use servoflow_plant::twist_saturation::{Params, TwistSaturation};

/// The applied twist and the scale of `nu` through a saturation with params `p`.
fn apply(p: Params, nu: [f64; 6]) -> (Vec<f64>, f64) {
    let mut hs = Harness::new(Box::new(TwistSaturation::new(p)), 0.01, 1).unwrap();
    hs.inputs[0].as_vector_mut().copy_from_slice(&nu);
    hs.output();
    (
        hs.outputs[0].as_vector().to_vec(),
        hs.outputs[1].as_vector()[0],
    )
}

fn assert_scaled(p: Params, nu: [f64; 6], s: f64, what: &str) {
    let (out, scale) = apply(p, nu);
    assert!((scale - s).abs() <= 1e-15, "{what}: scale {scale} vs {s}");
    for (o, x) in out.iter().zip(nu) {
        assert!(
            (o - s * x).abs() <= 1e-15,
            "{what}: {out:?} vs {s} × {nu:?}"
        );
    }
}

const NU: [f64; 6] = [0.8, -0.2, 0.1, 0.1, -0.5, 0.05];

#[test]
fn max_linear_speed_scales_by_the_fastest_translation() {
    // Defaults (1 m/s, π/2 rad/s): NU is inside.
    assert_scaled(Params::default(), NU, 1.0, "defaults");
    // 0.5 m/s: v_x = 0.8 gives 0.625.
    let p = Params {
        max_linear_speed: 0.5,
        ..Default::default()
    };
    assert_scaled(p, NU, 0.625, "0.5 m/s");
    // 0.1 m/s: v_x gives 0.125, v_y 0.5, v_z exactly on its limit (not past): 0.125.
    let p = Params {
        max_linear_speed: 0.1,
        ..Default::default()
    };
    assert_scaled(p, NU, 0.125, "0.1 m/s");
}

#[test]
fn max_angular_speed_scales_by_the_fastest_rotation() {
    // 0.2 rad/s: |ω_y| = 0.5 gives 0.4 (ω_x = 0.1, ω_z = 0.05 are inside).
    let p = Params {
        max_angular_speed: 0.2,
        ..Default::default()
    };
    assert_scaled(p, NU, 0.4, "0.2 rad/s");
    // Both limits: the smaller factor wins (0.625 from v_x against 0.8 from ω_y at 0.4 rad/s).
    let p = Params {
        max_linear_speed: 0.5,
        max_angular_speed: 0.4,
        ..Default::default()
    };
    assert_scaled(p, NU, 0.625, "both");
    // A rotation past π/2 rad/s (the default) alone: 1.25π gives 0.4.
    let w = [0.0, 0.0, 0.0, 0.0, 0.0, 1.25 * std::f64::consts::PI];
    assert_scaled(Params::default(), w, 0.4, "default angular limit");
}

#[test]
fn disabled_passes_the_twist_unchanged() {
    let fast = [3.0, -2.0, 0.5, 4.0, 0.0, -6.0];
    let off = Params {
        enabled: false,
        ..Default::default()
    };
    let (out, s) = apply(off, fast);
    assert_eq!((out, s), (fast.to_vec(), 1.0));
    // Enabled, the same twist is scaled (by ω_z: (π/2)/6).
    assert_scaled(
        Params::default(),
        fast,
        std::f64::consts::FRAC_PI_2 / 6.0,
        "enabled",
    );
}
