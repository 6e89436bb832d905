//! `velocity_fusion` against the truth on exactly projected flows of a moving planar target, through
//! the block interface (the FOE estimators are reached only through the block).
//!
//! Set-up: a static camera (ν = 0, so v̄_c = 0 and no de-rotation), a fronto-parallel grid of points
//! at depth Z moving at v_P over one frame interval Δt. The flow of each point is the exact
//! difference of its two projections, so the test does not depend on the first-order model.
//!
//! Ports: inputs (dob_velocity, feature, depth, twist, flow, visible); outputs (velocity, mu,
//! camera_velocity_filtered).

use servoflow_core::testkit::Harness;
use servoflow_ibvs::velocity_fusion::{Params, VelocityFusion};
use servoflow_ibvs::FoeMethod;

const LAMBDA: f64 = 800.0;
const DT: f64 = 0.01;

fn project(p: [f64; 3]) -> [f64; 2] {
    [LAMBDA * p[0] / p[2], LAMBDA * p[1] / p[2]]
}

/// The target's centre at `c` (m, camera frame, start of the frame interval), a 5 × 5 grid of
/// points 4 cm apart in its fronto-parallel plane, moved by v_P Δt.
fn set_scene(hs: &mut Harness, c: [f64; 3], vp: [f64; 3], z_input: f64) -> [f64; 2] {
    let moved = |p: [f64; 3]| [p[0] + vp[0] * DT, p[1] + vp[1] * DT, p[2] + vp[2] * DT];
    let flow = hs.inputs[4].as_flow_mut().unwrap();
    let mut n = 0;
    for i in 0..5 {
        for j in 0..5 {
            let p = [
                c[0] + 0.04 * (i as f64 - 2.0),
                c[1] + 0.04 * (j as f64 - 2.0),
                c[2],
            ];
            flow.prev[n] = project(p);
            flow.cur[n] = project(moved(p));
            flow.valid[n] = true;
            flow.ids[n] = n as u64;
            n += 1;
        }
    }
    flow.len = n;
    flow.interval = DT;
    let f = project(moved(c));
    let n_ray = unit([f[0], f[1], LAMBDA]);
    // The DOB's part: v_P orthogonal to the ray of f (its steady state, §4).
    let d = dot(vp, n_ray);
    let vperp = [
        vp[0] - d * n_ray[0],
        vp[1] - d * n_ray[1],
        vp[2] - d * n_ray[2],
    ];
    hs.inputs[0].as_vector_mut().copy_from_slice(&vperp);
    hs.inputs[1].as_vector_mut().copy_from_slice(&f);
    hs.inputs[2].as_vector_mut()[0] = z_input;
    hs.inputs[3].as_vector_mut().copy_from_slice(&[0.0; 6]);
    hs.inputs[5].as_vector_mut()[0] = 1.0;
    f
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = dot(v, v).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn fusion(method: FoeMethod) -> Harness {
    let p = Params {
        focal_px: LAMBDA,
        method,
        max_tracks: 32,
        ..Default::default()
    };
    Harness::new(Box::new(VelocityFusion::new(p).unwrap()), DT, 1).unwrap()
}

/// Divergence fit (§6d): for a fronto-parallel plane the exact flow is affine in the mid-point
/// p̄ with slope b = −v_z Δt / Z_m, Z_m the depth at mid-interval (d_u = λΔt(v_x Z − X v_z)/(Z Z₁)
/// and p̄_u = λX(Z + Z₁)/(2 Z Z₁) are both linear in X). With Ẑ = Z_m the fit gives v̂_Rz = v_z, and
/// μ = (v̂_Rz − v̂_⊥,z)/n_z = v_P·n exactly, so v̂_P = v_P up to rounding: 1e-9 relative leaves
/// 5 orders of margin over the error of a 25-point least-squares fit of O(1 px) numbers and is
/// 1e8 times finer than a fit returning twice (or none of) its slope.
#[test]
fn divergence_recovers_mu_and_the_target_velocity() {
    for (c, vp) in [
        ([0.05, -0.03, 1.2], [0.08, -0.04, 0.15]),
        ([-0.1, 0.06, 0.9], [-0.05, 0.02, -0.2]),
    ] {
        let mut hs = fusion(FoeMethod::Divergence);
        let z_mid = c[2] + 0.5 * vp[2] * DT;
        let f = set_scene(&mut hs, c, vp, z_mid);
        hs.output();
        let v = hs.outputs[0].as_vector().to_vec();
        let mu = hs.outputs[1].as_vector()[0];
        let n_ray = unit([f[0], f[1], LAMBDA]);
        let mu_true = dot(vp, n_ray);
        assert!(mu_true.abs() > 0.1, "μ must be far from 0 here: {mu_true}");
        assert!(
            (mu - mu_true).abs() < 1e-9 * mu_true.abs(),
            "μ {mu} vs {mu_true}"
        );
        for i in 0..3 {
            assert!((v[i] - vp[i]).abs() < 1e-9 * 0.2, "v̂_P {v:?} vs {vp:?}");
        }
    }
}

/// The homogeneous LS FOE (§6a) on the same exact flows. The FOE of exact finite-interval flows
/// is the projection of v_P (the translation direction), which every flow line passes through
/// exactly (the two projections and the FOE are collinear for a pure translation); the fit is
/// exact too, so the same 1e-9 bound holds.
#[test]
fn homogeneous_ls_recovers_mu_and_the_target_velocity() {
    let (c, vp) = ([0.05, -0.03, 1.2], [0.08, -0.04, 0.15]);
    let mut hs = fusion(FoeMethod::HomogeneousLs);
    let f = set_scene(&mut hs, c, vp, c[2]);
    hs.output();
    let v = hs.outputs[0].as_vector().to_vec();
    let mu = hs.outputs[1].as_vector()[0];
    let mu_true = dot(vp, unit([f[0], f[1], LAMBDA]));
    assert!((mu - mu_true).abs() < 1e-9, "μ {mu} vs {mu_true}");
    for i in 0..3 {
        assert!((v[i] - vp[i]).abs() < 1e-9, "v̂_P {v:?} vs {vp:?}");
    }
}

/// |μ| ≤ v_z,max: the same scene with a slow limit saturates μ at the limit, with μ's sign.
#[test]
fn mu_is_saturated_at_vz_max() {
    let (c, vp) = ([0.05, -0.03, 1.2], [0.08, -0.04, -0.3]);
    let p = Params {
        focal_px: LAMBDA,
        method: FoeMethod::Divergence,
        max_tracks: 32,
        vz_max: 0.1,
        ..Default::default()
    };
    let mut hs = Harness::new(Box::new(VelocityFusion::new(p).unwrap()), DT, 1).unwrap();
    set_scene(&mut hs, c, vp, c[2] + 0.5 * vp[2] * DT);
    hs.output();
    assert_eq!(hs.outputs[1].as_vector()[0], -0.1);
}
