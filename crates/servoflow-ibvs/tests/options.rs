//! Every option of `velocity_fusion` changed and its effect on the outputs checked, through the
//! block interface (docs/testing.md, "Options coverage").
//!
//! Set-up as in `velocity_fusion.rs`: a static camera (ν = 0 unless a test sets it, so v̄_c = 0 and
//! no de-rotation), a fronto-parallel 5 × 5 grid of points 4 cm apart moving at v_P over one frame
//! interval; each flow is the exact difference of two projections. The DOB input is v_P's part
//! orthogonal to the ray of f (its steady state, §4), so every FOE estimator that is exact on exact
//! flows returns μ = v_P·n(f) and v̂_P = v_P.
//!
//! Ports: inputs (dob_velocity, feature, depth, twist, flow, visible); outputs (velocity, mu,
//! camera_velocity_filtered).

use servoflow_core::testkit::Harness;
use servoflow_ibvs::velocity_fusion::{Params, VelocityFusion};
use servoflow_ibvs::FoeMethod;

const DT: f64 = 0.01;
/// Target centre (m, camera frame) and velocity (m/s) of most tests: μ_true ≈ 0.15 m/s, far from 0.
const C: [f64; 3] = [0.05, -0.03, 1.2];
const VP: [f64; 3] = [0.08, -0.04, 0.15];

fn project(p: [f64; 3], lambda: f64) -> [f64; 2] {
    [lambda * p[0] / p[2], lambda * p[1] / p[2]]
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = dot(v, v).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Writes the scene's inputs (projected at `lambda`); returns the feature f and μ_true = v_P·n(f).
fn set_scene(hs: &mut Harness, lambda: f64, c: [f64; 3], vp: [f64; 3], z: f64) -> ([f64; 2], f64) {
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
            flow.prev[n] = project(p, lambda);
            flow.cur[n] = project(moved(p), lambda);
            flow.valid[n] = true;
            flow.ids[n] = n as u64;
            n += 1;
        }
    }
    flow.len = n;
    flow.interval = DT;
    let f = project(moved(c), lambda);
    let n_ray = unit([f[0], f[1], lambda]);
    let d = dot(vp, n_ray);
    let vperp = [
        vp[0] - d * n_ray[0],
        vp[1] - d * n_ray[1],
        vp[2] - d * n_ray[2],
    ];
    hs.inputs[0].as_vector_mut().copy_from_slice(&vperp);
    hs.inputs[1].as_vector_mut().copy_from_slice(&f);
    hs.inputs[2].as_vector_mut()[0] = z;
    hs.inputs[3].as_vector_mut().copy_from_slice(&[0.0; 6]);
    hs.inputs[5].as_vector_mut()[0] = 1.0;
    (f, d)
}

fn harness(p: Params) -> Harness {
    Harness::new(Box::new(VelocityFusion::new(p).unwrap()), DT, 1).unwrap()
}

fn params(method: FoeMethod) -> Params {
    Params {
        method,
        max_tracks: 32,
        ..Default::default()
    }
}

/// μ of the first tick of the default scene (λ = 800) with these params.
fn first_mu(p: Params, vp: [f64; 3]) -> (f64, f64) {
    let mut hs = harness(p);
    let (_, mu_true) = set_scene(&mut hs, 800.0, C, vp, C[2]);
    hs.output();
    (hs.outputs[1].as_vector()[0], mu_true)
}

fn assert_exact(mu: f64, mu_true: f64, what: &str) {
    assert!(
        (mu - mu_true).abs() <= 1e-9 * mu_true.abs(),
        "{what}: μ {mu} vs {mu_true}"
    );
}

fn assert_held(mu: f64, what: &str) {
    assert_eq!(mu, 0.0, "{what}: μ must hold its initial 0");
}

#[test]
fn focal_px_sets_the_ray_and_the_flow_geometry() {
    // The scene projected at λ = 600: exact with focal_px = 600, wrong with the default 800.
    for (focal, exact) in [(600.0, true), (800.0, false)] {
        let mut hs = harness(Params {
            focal_px: focal,
            ..params(FoeMethod::HomogeneousLs)
        });
        let (_, mu_true) = set_scene(&mut hs, 600.0, C, VP, C[2]);
        hs.output();
        let v = hs.outputs[0].as_vector().to_vec();
        let err = (0..3).map(|i| (v[i] - VP[i]).abs()).fold(0.0, f64::max);
        if exact {
            assert_exact(hs.outputs[1].as_vector()[0], mu_true, "focal 600");
            assert!(err < 1e-9, "v̂_P {v:?} vs {VP:?}");
        } else {
            assert!(err > 1e-3, "a wrong λ must show: v̂_P {v:?} vs {VP:?}");
        }
    }
}

#[test]
fn bandwidth_is_the_pole_of_the_camera_velocity_filter() {
    // v̄_c,k+1 = v̄_c,k + h dt (v_c,k − v̄_c,k), v̄_c,0 = 0: under a constant v_c, v̄_c,k = (1 − q^k) v_c.
    let vc = [0.1, -0.05, 0.2];
    for h in [5.0, 2.0] {
        let mut hs = harness(Params {
            bandwidth: h,
            ..params(FoeMethod::HomogeneousLs)
        });
        let q: f64 = 1.0 - h * DT;
        for k in 0..20 {
            set_scene(&mut hs, 800.0, C, VP, C[2]);
            hs.inputs[3].as_vector_mut()[..3].copy_from_slice(&vc);
            hs.output();
            let vbar = hs.outputs[2].as_vector().to_vec();
            for i in 0..3 {
                let want = (1.0 - q.powi(k)) * vc[i];
                assert!(
                    (vbar[i] - want).abs() <= 1e-12,
                    "h {h} tick {k}: v̄_c {vbar:?}"
                );
            }
            hs.update();
        }
    }
}

#[test]
fn mu_bandwidth_low_passes_mu() {
    // The same exact scene every tick (ν = 0, so d̄ = d and v̄_c = 0): the raw μ is μ_true at every
    // tick, and the extra low-pass μ_f,k = μ_f,k−1 + h_z dt (μ − μ_f,k−1), μ_f,−1 = 0, outputs
    // (1 − (1 − h_z dt)^(k+1)) μ_true. h_z = 0 (off) outputs μ_true from the first tick.
    for hz in [0.0, 2.0, 10.0] {
        let mut hs = harness(Params {
            mu_bandwidth: hz,
            ..params(FoeMethod::Divergence)
        });
        let q: f64 = 1.0 - hz * DT;
        for k in 0..30 {
            let (_, mu_true) = set_scene(&mut hs, 800.0, C, VP, C[2] + 0.5 * VP[2] * DT);
            hs.output();
            let mu = hs.outputs[1].as_vector()[0];
            let want = if hz > 0.0 {
                (1.0 - q.powi(k + 1)) * mu_true
            } else {
                mu_true
            };
            assert!(
                (mu - want).abs() <= 1e-9 * mu_true.abs(),
                "h_z {hz} tick {k}: μ {mu} vs {want}"
            );
            hs.update();
        }
    }
}

#[test]
fn line_ls_recovers_mu_exactly() {
    // §6c: on exact flows every row satisfies m_i·v_R = 0, so the closed form gives μ_true.
    let (mu, mu_true) = first_mu(params(FoeMethod::LineLs), VP);
    assert_exact(mu, mu_true, "line_ls");
}

#[test]
fn min_tracks_holds_mu_below_the_track_count() {
    // 25 tracks: a limit of 25 uses them, 26 holds μ.
    let (mu, mu_true) = first_mu(
        Params {
            min_tracks: 25,
            ..params(FoeMethod::HomogeneousLs)
        },
        VP,
    );
    assert_exact(mu, mu_true, "min_tracks 25");
    let (mu, _) = first_mu(
        Params {
            min_tracks: 26,
            ..params(FoeMethod::HomogeneousLs)
        },
        VP,
    );
    assert_held(mu, "min_tracks 26");
}

#[test]
fn min_flow_px_holds_mu_below_the_median_flow() {
    // The median flow length of the scene, computed here from the projections.
    let mut hs = harness(params(FoeMethod::HomogeneousLs));
    set_scene(&mut hs, 800.0, C, VP, C[2]);
    let flow = hs.inputs[4].as_flow_mut().unwrap();
    let mut norms: Vec<f64> = (0..flow.len)
        .map(|i| (flow.cur[i][0] - flow.prev[i][0]).hypot(flow.cur[i][1] - flow.prev[i][1]))
        .collect();
    norms.sort_by(f64::total_cmp);
    let median = norms[norms.len() / 2];
    assert!(median > 0.5, "flows of about a pixel: {median}");
    let (mu, mu_true) = first_mu(
        Params {
            min_flow_px: 0.99 * median,
            ..params(FoeMethod::HomogeneousLs)
        },
        VP,
    );
    assert_exact(mu, mu_true, "min_flow_px below the median");
    let (mu, _) = first_mu(
        Params {
            min_flow_px: 1.01 * median,
            ..params(FoeMethod::HomogeneousLs)
        },
        VP,
    );
    assert_held(mu, "min_flow_px above the median");
}

#[test]
fn max_singular_ratio_holds_an_ambiguous_fit() {
    // Flows perturbed across their direction (±0.2 px, alternating): the homogeneous LS is no
    // longer exact. Its ratio s3/s2 is computed here from the rows of §6b
    // m_i = [−d_v, d_u, (d_v p_u − d_u p_v)/λ] (p = mid-point, d = flow; no rotation here).
    let perturb = |hs: &mut Harness| -> f64 {
        let flow = hs.inputs[4].as_flow_mut().unwrap();
        let mut rows = Vec::new();
        for i in 0..flow.len {
            let s = if i % 2 == 0 { 0.2 } else { -0.2 };
            flow.cur[i][0] += s;
            flow.cur[i][1] -= s;
            let (a, b) = (flow.prev[i], flow.cur[i]);
            let (pu, pv) = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
            let (du, dv) = (b[0] - a[0], b[1] - a[1]);
            rows.extend_from_slice(&[-dv, du, (dv * pu - du * pv) / 800.0]);
        }
        let m = nalgebra::DMatrix::from_row_slice(flow.len, 3, &rows);
        let s = m.singular_values();
        let mut s: Vec<f64> = s.iter().copied().collect();
        s.sort_by(|a, b| b.total_cmp(a));
        s[2] / s[1]
    };
    let mut ratio = 0.0;
    for (scale, held) in [(1.1, false), (0.9, true)] {
        let mut hs = harness(params(FoeMethod::HomogeneousLs));
        set_scene(&mut hs, 800.0, C, VP, C[2]);
        ratio = perturb(&mut hs);
        let mut hs2 = harness(Params {
            max_singular_ratio: scale * ratio,
            ..params(FoeMethod::HomogeneousLs)
        });
        hs2.inputs = hs.inputs.clone();
        hs2.output();
        let mu = hs2.outputs[1].as_vector()[0];
        if held {
            assert_held(mu, "ratio above the limit");
        } else {
            assert!(mu != 0.0 && mu.is_finite(), "ratio below the limit: μ {mu}");
        }
    }
    assert!(
        ratio > 1e-4,
        "the perturbation makes the fit inexact: {ratio}"
    );
}

#[test]
fn min_ray_angle_deg_holds_mu_near_the_target_ray() {
    // The camera is static, so q ∝ v_R = v_P; its angle to the ray n(f) is computed here.
    let f = project(
        [C[0] + VP[0] * DT, C[1] + VP[1] * DT, C[2] + VP[2] * DT],
        800.0,
    );
    let n = unit([f[0], f[1], 800.0]);
    let angle = dot(unit(VP), n).acos().to_degrees();
    assert!(angle > 5.0, "{angle}");
    let (mu, mu_true) = first_mu(
        Params {
            min_ray_angle_deg: angle - 1.0,
            ..params(FoeMethod::HomogeneousLs)
        },
        VP,
    );
    assert_exact(mu, mu_true, "angle above the limit");
    let (mu, _) = first_mu(
        Params {
            min_ray_angle_deg: angle + 1.0,
            ..params(FoeMethod::HomogeneousLs)
        },
        VP,
    );
    assert_held(mu, "angle below the limit");
}

#[test]
fn image_size_and_border_margin_hold_mu_near_the_border() {
    // The FOE is unavailable when |f_u| > W/2 − m or |f_v| > H/2 − m (§10).
    let f = project(
        [C[0] + VP[0] * DT, C[1] + VP[1] * DT, C[2] + VP[2] * DT],
        800.0,
    );
    let (fu, fv) = (f[0].abs(), f[1].abs());
    let m = 30.0;
    assert!(240.0 - fv < 320.0 - fu);
    let cases = [
        ("width", 2.0 * (fu + m) + 1.0, 480.0, m, false),
        ("width", 2.0 * (fu + m) - 1.0, 480.0, m, true),
        ("height", 640.0, 2.0 * (fv + m) + 1.0, m, false),
        ("height", 640.0, 2.0 * (fv + m) - 1.0, m, true),
        // The margin applies to both axes; the v one binds first (240 − |f_v| < 320 − |f_u|).
        ("border_margin_px", 640.0, 480.0, 240.0 - fv - 0.5, false),
        ("border_margin_px", 640.0, 480.0, 240.0 - fv + 0.5, true),
    ];
    for (what, width, height, margin, held) in cases {
        let (mu, mu_true) = first_mu(
            Params {
                width,
                height,
                border_margin_px: margin,
                ..params(FoeMethod::HomogeneousLs)
            },
            VP,
        );
        if held {
            assert_held(mu, what);
        } else {
            assert_exact(mu, mu_true, what);
        }
    }
}

/// v_P whose FOE λ(v_x/v_z, v_y/v_z) is the pixel `foe` (camera static: v_R = v_P), v_z = 0.16.
fn vp_with_foe(foe: [f64; 2]) -> [f64; 3] {
    let vz = 0.16;
    [foe[0] * vz / 800.0, foe[1] * vz / 800.0, vz]
}

#[test]
fn matched_filter_2d_finds_the_foe_on_its_grids() {
    // An FOE on the coarse grid (multiples of s1 = 16 px from −W/2) has cost exactly 0 on exact
    // flows, so the search returns it and μ is exact. An FOE at (98, −47) is on the fine grid
    // (1 px) around the coarse minimum (96, −48) but not on a 3 px one (96 − 32 + 3i ≠ 98): with
    // mf_fine_px = 3 the result is off the truth.
    for (foe, fine, exact) in [
        ([96.0, -48.0], 1.0, true),
        ([98.0, -47.0], 1.0, true),
        ([98.0, -47.0], 3.0, false),
    ] {
        let (mu, mu_true) = first_mu(
            Params {
                mf_fine_px: fine,
                ..params(FoeMethod::MatchedFilter2d)
            },
            vp_with_foe(foe),
        );
        if exact {
            assert_exact(mu, mu_true, &format!("FOE {foe:?}, s2 {fine}"));
        } else {
            let rel = (mu - mu_true).abs() / mu_true.abs();
            assert!(
                rel > 1e-6 && rel < 0.05,
                "FOE {foe:?} off the 3 px grid: μ {mu} vs {mu_true}"
            );
        }
    }
}

#[test]
fn matched_filter_2d_outside_the_window_uses_the_flow_direction() {
    // FOE = λ(0.533, −0.267) ≈ (427, −213) px: outside the 640 × 480 window; the minimum is on the
    // border and q = (d̂_P, 0) replaces it (§6 degenerate cases), which gives a different μ.
    let (mu, mu_true) = first_mu(params(FoeMethod::MatchedFilter2d), VP);
    assert!(
        mu.is_finite() && (mu - mu_true).abs() > 1e-3,
        "μ {mu} vs {mu_true}"
    );
}

#[test]
fn matched_filter_line_half_length_bounds_the_search() {
    // FOE (96, −48) px, about 70 px from f along the flow: a line search of half-length 4000 px
    // finds it (to its 1 px fine step), one of 40 px ends on its border and holds μ.
    let vp = vp_with_foe([96.0, -48.0]);
    let (mu, mu_true) = first_mu(params(FoeMethod::MatchedFilterLine), vp);
    assert!(
        (mu - mu_true).abs() < 0.01 * mu_true.abs(),
        "t_max 4000: μ {mu} vs {mu_true}"
    );
    let (mu, _) = first_mu(
        Params {
            mf_line_half_length_px: 40.0,
            ..params(FoeMethod::MatchedFilterLine)
        },
        vp,
    );
    assert_held(mu, "t_max 40");
}

#[test]
fn max_tracks_is_the_capacity_of_the_flow_input() {
    for cap in [8u64, 64] {
        let b = VelocityFusion::new(Params {
            max_tracks: cap,
            ..Default::default()
        })
        .unwrap();
        let hs = Harness::new(Box::new(b), DT, 1).unwrap();
        assert_eq!(hs.inputs[4].as_flow().unwrap().prev.len(), cap as usize);
    }
}

#[test]
fn matched_filter_2d_coarse_step_places_the_fine_grid() {
    // The fine grid (step s2) starts at c − 2·s1, c the coarse minimum (§6a). With s2 = 2 it
    // keeps the parity of c − 2·s1. An FOE at (96, −48) px is a node of the s1 = 16 coarse grid
    // (−320 + 16·26, −240 + 16·12): found exactly. With s1 = 15 the coarse minimum
    // is (100, −45): the fine grid from (70, −75) in steps of 2 holds x = 96 but not y = −48 (it
    // ends on (96, −49)), so μ is off the truth.
    let vp = vp_with_foe([96.0, -48.0]);
    for (coarse, exact) in [(16.0, true), (15.0, false)] {
        let (mu, mu_true) = first_mu(
            Params {
                mf_coarse_px: coarse,
                mf_fine_px: 2.0,
                ..params(FoeMethod::MatchedFilter2d)
            },
            vp,
        );
        if exact {
            assert_exact(mu, mu_true, &format!("s1 {coarse}"));
        } else {
            let rel = (mu - mu_true).abs() / mu_true.abs();
            assert!(rel > 1e-6 && rel < 0.05, "s1 {coarse}: μ {mu} vs {mu_true}");
        }
    }
}
