//! `velocity_fusion` (eq. 11, §5–§7, guards §10) on constructed flow fields whose FOE fit is exact:
//! - affine fields d_i = a + b (p̄_i − f) for the divergence fit (§6d): the fit returns b exactly and
//!   μ = (−Ẑ b/Δt + v̄_c,z − v̂_⊥,z)/n_z;
//! - radial fields d_i = −Δt (v_Rz/Z)(p̄_i − f_FOE) (the first-order translational flow) for the
//!   FOE estimators: every flow line passes through f_FOE, so q ∥ v_R and μ = (v_R + v̄_c)·n
//!   when v̂_⊥ is the part of v_R + v̄_c orthogonal to n.
//!
//! A rotation ω is added as Δt J_ω(p̄_i) ω (eq. 2 written out in `common::jf`), which the block's
//! mid-point de-rotation removes exactly. Bounds 1e-9: every reference is exact up to rounding.
//! Ports: inputs (dob_velocity, feature, depth, twist, flow, visible); outputs (velocity, mu,
//! camera_velocity_filtered).

use servoflow_core::testkit::Harness;
use servoflow_ibvs::velocity_fusion::{Fusion, Params, VelocityFusion};
use servoflow_ibvs::FoeMethod;

use crate::common::{close, jf, output_events};

pub(crate) const L: f64 = 800.0;
pub(crate) const DT: f64 = 0.01;

pub(crate) fn fusion(p: Params) -> Harness {
    Harness::new(Box::new(VelocityFusion::new(p).unwrap()), DT, 1).unwrap()
}

pub(crate) fn params(method: FoeMethod) -> Params {
    Params {
        focal_px: L,
        method,
        max_tracks: 32,
        ..Default::default()
    }
}

pub(crate) fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn ray(f: [f64; 2]) -> [f64; 3] {
    unit([f[0], f[1], L])
}

/// The mid-points of a 5 × 5 grid, `s` px apart, centred on f.
pub(crate) fn grid(f: [f64; 2], s: f64) -> Vec<[f64; 2]> {
    let mut g = vec![];
    for i in -2..=2 {
        for j in -2..=2 {
            g.push([f[0] + s * i as f64, f[1] + s * j as f64]);
        }
    }
    g
}

/// Writes a flow set with mid-points `pbar` and translational flows `d` (per frame), plus the
/// rotational flow Δt J_ω(p̄) ω; ids 0…, all valid, interval DT.
pub(crate) fn set_flow(hs: &mut Harness, pbar: &[[f64; 2]], d: &[[f64; 2]], w: [f64; 3]) {
    let fl = hs.inputs[4].as_flow_mut().unwrap();
    for (i, (p, di)) in pbar.iter().zip(d).enumerate() {
        let j = jf(p[0], p[1], 1.0, L);
        let rot: Vec<f64> = (0..2)
            .map(|r| DT * (j[r][3] * w[0] + j[r][4] * w[1] + j[r][5] * w[2]))
            .collect();
        let full = [di[0] + rot[0], di[1] + rot[1]];
        fl.prev[i] = [p[0] - 0.5 * full[0], p[1] - 0.5 * full[1]];
        fl.cur[i] = [p[0] + 0.5 * full[0], p[1] + 0.5 * full[1]];
        fl.valid[i] = true;
        fl.ids[i] = i as u64;
    }
    fl.len = pbar.len();
    fl.interval = DT;
}

pub(crate) fn set_common(hs: &mut Harness, vperp: [f64; 3], f: [f64; 2], z: f64) {
    hs.inputs[0].as_vector_mut().copy_from_slice(&vperp);
    hs.inputs[1].as_vector_mut().copy_from_slice(&f);
    hs.inputs[2].as_vector_mut()[0] = z;
    hs.inputs[3].as_vector_mut().copy_from_slice(&[0.0; 6]);
    hs.inputs[5].as_vector_mut()[0] = 1.0;
}

pub(crate) fn affine(pbar: &[[f64; 2]], f: [f64; 2], a: [f64; 2], b: f64) -> Vec<[f64; 2]> {
    pbar.iter()
        .map(|p| [a[0] + b * (p[0] - f[0]), a[1] + b * (p[1] - f[1])])
        .collect()
}

pub(crate) fn radial(pbar: &[[f64; 2]], foe: [f64; 2], vrz: f64, z: f64) -> Vec<[f64; 2]> {
    pbar.iter()
        .map(|p| {
            [
                -DT * vrz / z * (p[0] - foe[0]),
                -DT * vrz / z * (p[1] - foe[1]),
            ]
        })
        .collect()
}

pub(crate) fn mu_div(b: f64, z: f64, vbar_z: f64, vperp_z: f64, f: [f64; 2]) -> f64 {
    (-z * b / DT + vbar_z - vperp_z) / ray(f)[2]
}

pub(crate) fn vp_of(vperp: [f64; 3], mu: f64, f: [f64; 2]) -> Vec<f64> {
    let n = ray(f);
    (0..3).map(|i| vperp[i] + mu * n[i]).collect()
}

pub(crate) fn mu_out(hs: &Harness) -> f64 {
    hs.outputs[1].as_vector()[0]
}

/// The μ output equals `want` to 1e-9 relative (the rounding of the fit's sums).
#[track_caller]
pub(crate) fn assert_mu(hs: &Harness, want: f64) {
    let mu = mu_out(hs);
    assert!((mu - want).abs() < 1e-9 * want.abs(), "{mu} vs {want}");
}

/// Divergence, two ticks: the first fit uses d; the twist applied in between sets v̄_c = h dt v and
/// ω_prev; the second tick's flows carry that rotation (removed) and a new slope b₂, filtered with
/// the DOB pole: b̄ = b₁ + h Δt (b₂ − b₁).
#[test]
fn divergence_two_ticks_derotate_filter_and_use_the_filtered_camera_velocity() {
    let h = 7.0;
    let mut hs = fusion(Params {
        bandwidth: h,
        ..params(FoeMethod::Divergence)
    });
    let (f, z) = ([40.0, -25.0], 1.1);
    let pbar = grid(f, 9.0);
    let vperp = [0.03, -0.02, 0.01];
    let (b1, b2) = (-0.004, 0.006);
    set_common(&mut hs, vperp, f, z);
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.3, -0.2], b1), [0.0; 3]);
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let mu1 = mu_div(b1, z, 0.0, vperp[2], f);
    assert!((mu_out(&hs) - mu1).abs() < 1e-9, "{} vs {mu1}", mu_out(&hs));
    close(
        hs.outputs[0].as_vector(),
        &vp_of(vperp, mu1, f),
        1e-9,
        "v̂_P, tick 0",
    );
    close(hs.outputs[2].as_vector(), &[0.0; 3], 0.0, "v̄_c, tick 0");
    let nu = [0.05, -0.04, 0.08, 0.2, -0.3, 0.25];
    hs.inputs[3].as_vector_mut().copy_from_slice(&nu);
    hs.update();
    let w = [nu[3], nu[4], nu[5]];
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [-0.1, 0.4], b2), w);
    assert!(output_events(&mut hs, 1, DT).is_empty());
    let vbar: Vec<f64> = nu[..3].iter().map(|v| h * DT * v).collect();
    close(hs.outputs[2].as_vector(), &vbar, 1e-12, "v̄_c, tick 1");
    let bbar = b1 + h * DT * (b2 - b1);
    let mu2 = mu_div(bbar, z, vbar[2], vperp[2], f);
    assert!(
        (mu_out(&hs) - mu2).abs() < 1e-9 * mu2.abs(),
        "{} vs {mu2}",
        mu_out(&hs)
    );
    close(
        hs.outputs[0].as_vector(),
        &vp_of(vperp, mu2, f),
        1e-9,
        "v̂_P, tick 1",
    );
    // Second update: v̄_c ← v̄_c + h dt (v − v̄_c).
    hs.update();
    hs.output();
    let vbar2: Vec<f64> = (0..3)
        .map(|i| vbar[i] + h * DT * (nu[i] - vbar[i]))
        .collect();
    close(hs.outputs[2].as_vector(), &vbar2, 1e-12, "v̄_c, tick 2");
}

/// New track ids restart the filter: the second tick's flows are used unfiltered.
#[test]
fn new_track_ids_are_not_filtered() {
    let mut hs = fusion(params(FoeMethod::Divergence));
    let (f, z) = ([10.0, 20.0], 0.9);
    let pbar = grid(f, 8.0);
    let vperp = [0.0, 0.01, -0.02];
    set_common(&mut hs, vperp, f, z);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [0.0; 2], -0.003),
        [0.0; 3],
    );
    hs.step();
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.0; 2], 0.005), [0.0; 3]);
    for id in hs.inputs[4].as_flow_mut().unwrap().ids.iter_mut() {
        *id += 100;
    }
    hs.output();
    let want = mu_div(0.005, z, 0.0, vperp[2], f);
    assert_mu(&hs, want);
}

/// A track marked invalid is forgotten: when it comes back (same id) it restarts from its flow.
/// All tracks invalid for one tick, then valid with a new slope: b̄ = b₂, not the filtered value.
#[test]
fn an_invalid_track_restarts_its_filter() {
    let mut hs = fusion(params(FoeMethod::Divergence));
    let (f, z) = ([-30.0, 15.0], 1.0);
    let pbar = grid(f, 8.0);
    let vperp = [0.02, 0.0, 0.01];
    set_common(&mut hs, vperp, f, z);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [0.0; 2], -0.004),
        [0.0; 3],
    );
    hs.step();
    hs.inputs[4]
        .as_flow_mut()
        .unwrap()
        .valid
        .iter_mut()
        .for_each(|v| *v = false);
    assert_eq!(output_events(&mut hs, 1, DT), vec!["foe_few_tracks"]);
    hs.update();
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.0; 2], 0.004), [0.0; 3]);
    hs.output();
    let want = mu_div(0.004, z, 0.0, vperp[2], f);
    assert_mu(&hs, want);
}

/// mu_bandwidth h_z: μ_out = μ_f + h_z dt (μ − μ_f), from μ_f = 0.
#[test]
fn mu_bandwidth_low_passes_mu() {
    let hz = 20.0;
    let mut hs = fusion(Params {
        mu_bandwidth: hz,
        ..params(FoeMethod::Divergence)
    });
    let (f, z) = ([0.0, 0.0], 1.2);
    let pbar = grid(f, 8.0);
    let vperp = [0.01, 0.02, 0.0];
    set_common(&mut hs, vperp, f, z);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [0.0; 2], -0.002),
        [0.0; 3],
    );
    let mu = mu_div(-0.002, z, 0.0, 0.0, f);
    hs.output();
    let m1 = hz * DT * mu;
    assert!((mu_out(&hs) - m1).abs() < 1e-12, "{} vs {m1}", mu_out(&hs));
    close(
        hs.outputs[0].as_vector(),
        &vp_of(vperp, m1, f),
        1e-12,
        "v̂_P",
    );
    hs.update();
    hs.output();
    let m2 = m1 + hz * DT * (mu - m1);
    assert!((mu_out(&hs) - m2).abs() < 1e-12, "{} vs {m2}", mu_out(&hs));
}

/// The holds: lost feature, zero frame interval, near the border, few tracks, small flow — μ keeps
/// the last estimate (μ₁) while v̂_⊥ is the current one.
#[test]
fn guards_hold_the_last_mu() {
    let (f, z) = ([20.0, 10.0], 1.0);
    let pbar = grid(f, 8.0);
    let vperp = [0.01, -0.01, 0.02];
    let field = |hs: &mut Harness| {
        set_common(hs, vperp, f, z);
        set_flow(hs, &pbar, &affine(&pbar, f, [0.0; 2], -0.003), [0.0; 3]);
    };
    let mu1 = mu_div(-0.003, z, 0.0, vperp[2], f);
    type Spoil = fn(&mut Harness);
    let cases: [(&str, Option<&str>, Params, Spoil); 5] = [
        ("lost", None, params(FoeMethod::Divergence), |hs| {
            hs.inputs[5].as_vector_mut()[0] = 0.0
        }),
        ("zero interval", None, params(FoeMethod::Divergence), |hs| {
            hs.inputs[4].as_flow_mut().unwrap().interval = 0.0
        }),
        (
            "near border",
            Some("foe_near_border"),
            params(FoeMethod::Divergence),
            |hs| hs.inputs[1].as_vector_mut()[0] = 291.0,
        ),
        (
            "few tracks",
            Some("foe_few_tracks"),
            params(FoeMethod::Divergence),
            |hs| hs.inputs[4].as_flow_mut().unwrap().len = 5,
        ),
        (
            "small flow",
            Some("foe_small_flow"),
            params(FoeMethod::Divergence),
            |hs| {
                // Zero flows on new tracks (a known track would keep its filtered d̄).
                let fl = hs.inputs[4].as_flow_mut().unwrap();
                for i in 0..fl.len {
                    fl.cur[i] = fl.prev[i];
                    fl.ids[i] += 100;
                }
            },
        ),
    ];
    for (what, event, p, spoil) in cases {
        let mut hs = fusion(p);
        field(&mut hs);
        hs.step();
        assert!((mu_out(&hs) - mu1).abs() < 1e-9, "{what}: first tick");
        field(&mut hs);
        let v2 = [0.03, 0.0, -0.01];
        hs.inputs[0].as_vector_mut().copy_from_slice(&v2);
        spoil(&mut hs);
        let ev = output_events(&mut hs, 1, DT);
        assert_eq!(ev, event.into_iter().collect::<Vec<_>>(), "{what}");
        assert!(
            (mu_out(&hs) - mu1).abs() < 1e-9,
            "{what}: {} vs {mu1}",
            mu_out(&hs)
        );
        let fv = hs.inputs[1].as_vector().to_vec();
        close(
            hs.outputs[0].as_vector(),
            &vp_of(v2, mu1, [fv[0], fv[1]]),
            1e-9,
            what,
        );
    }
    // The thresholds themselves: 5 tracks pass with min_tracks = 5; a median flow of exactly
    // min_flow passes (≥).
    let mut hs = fusion(Params {
        min_tracks: 25,
        ..params(FoeMethod::Divergence)
    });
    field(&mut hs);
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let mut hs = fusion(Params {
        min_tracks: 26,
        ..params(FoeMethod::Divergence)
    });
    field(&mut hs);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["foe_few_tracks"]);
}

/// A non-finite input: `input_nonfinite`, v̂_P = 0, μ held.
#[test]
fn non_finite_input_outputs_zero_velocity() {
    let mut hs = fusion(params(FoeMethod::Divergence));
    let (f, z) = ([0.0, 0.0], 1.0);
    let pbar = grid(f, 8.0);
    set_common(&mut hs, [0.0; 3], f, z);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [0.0; 2], -0.002),
        [0.0; 3],
    );
    hs.step();
    let mu1 = mu_out(&hs);
    assert!(mu1.abs() > 0.1);
    for spoil in 0..3 {
        set_common(&mut hs, [0.01, 0.0, 0.0], f, z);
        match spoil {
            0 => hs.inputs[0].as_vector_mut()[1] = f64::NAN,
            1 => hs.inputs[1].as_vector_mut()[0] = f64::INFINITY,
            _ => hs.inputs[2].as_vector_mut()[0] = f64::NAN,
        }
        assert_eq!(output_events(&mut hs, 1, DT), vec!["input_nonfinite"]);
        close(hs.outputs[0].as_vector(), &[0.0; 3], 0.0, "v̂_P");
        assert_eq!(mu_out(&hs), mu1);
    }
}

/// The FOE estimators on a radial field from f_FOE (interior, on the fine grid of the matched
/// filters), with a camera that moved before (v̄_c ≠ 0) and turned (ω removed).
#[test]
fn foe_estimators_recover_mu_from_a_radial_field() {
    let h = 5.0;
    let (f, z) = ([-52.0, 32.0], 1.3);
    // f_FOE − f = (60, 80): 100 px along the flow line through f, a whole number of fine steps
    // from f for the line search, and on the 1 px grid of the 2-D search.
    let foe = [8.0, 112.0];
    let vrz = 0.12;
    let v_r = [foe[0] * vrz / L, foe[1] * vrz / L, vrz];
    let nu = [0.02, 0.01, -0.03, 0.1, 0.05, -0.2];
    let vbar = [h * DT * nu[0], h * DT * nu[1], h * DT * nu[2]];
    let n = ray(f);
    let vt = [v_r[0] + vbar[0], v_r[1] + vbar[1], v_r[2] + vbar[2]];
    let c = dot(vt, n);
    let vperp = [vt[0] - c * n[0], vt[1] - c * n[1], vt[2] - c * n[2]];
    for method in [
        FoeMethod::HomogeneousLs,
        FoeMethod::LineLs,
        FoeMethod::MatchedFilter2d,
        FoeMethod::MatchedFilterLine,
    ] {
        let mut hs = fusion(Params {
            bandwidth: h,
            ..params(method)
        });
        set_common(&mut hs, vperp, f, z);
        let pbar = grid(f, 6.0);
        let d = radial(&pbar, foe, vrz, z);
        set_flow(&mut hs, &pbar, &d, [0.0; 3]);
        hs.inputs[3].as_vector_mut().copy_from_slice(&nu);
        hs.step();
        hs.inputs[3].as_vector_mut().copy_from_slice(&[0.0; 6]);
        set_flow(&mut hs, &pbar, &d, [nu[3], nu[4], nu[5]]);
        let ev = output_events(&mut hs, 1, DT);
        assert!(ev.is_empty(), "{method:?}: {ev:?}");
        assert!(
            (mu_out(&hs) - c).abs() < 1e-9,
            "{method:?}: μ {} vs {c}",
            mu_out(&hs)
        );
        close(hs.outputs[0].as_vector(), &vt, 1e-9, "v̂_P");
    }
}

/// Flow lines that meet at the target point: q ∥ n, μ unobservable → `foe_at_target`, hold.
#[test]
fn foe_at_the_target_is_rejected() {
    let mut hs = fusion(params(FoeMethod::HomogeneousLs));
    let f = [30.0, 20.0];
    set_common(&mut hs, [0.01, 0.0, 0.0], f, 1.0);
    let pbar = grid(f, 8.0);
    set_flow(&mut hs, &pbar, &radial(&pbar, f, 0.1, 1.0), [0.0; 3]);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["foe_at_target"]);
    assert_eq!(mu_out(&hs), 0.0);
}

/// 25 unit flow directions with no common point (angles 3·sin(2.399963 i)): with the ±300 px
/// grid of `incoherent_flow_is_ambiguous` their lines give s3/s2 ≈ 0.44.
pub(crate) fn incoherent_directions() -> Vec<[f64; 2]> {
    (0..25)
        .map(|i| {
            let a = (i as f64 * 2.399_963).sin() * 3.0;
            [a.cos(), a.sin()]
        })
        .collect()
}

/// Flow directions with no common point: s3/s2 > 0.3 → `foe_ambiguous`, hold; a looser
/// max_singular_ratio lets the same field through.
#[test]
fn incoherent_flow_is_ambiguous() {
    let f = [0.0, 0.0];
    // Spread over ±300 px, so that the third column of M is O(1): s3/s2 = 0.44 for these lines.
    let pbar = grid(f, 150.0);
    let d = incoherent_directions();
    let mut hs = fusion(params(FoeMethod::HomogeneousLs));
    set_common(&mut hs, [0.01, 0.0, 0.0], f, 1.0);
    set_flow(&mut hs, &pbar, &d, [0.0; 3]);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["foe_ambiguous"]);
    assert_eq!(mu_out(&hs), 0.0);
    let mut lit = fusion(Params {
        fusion: Fusion::PaperLiteral,
        ..params(FoeMethod::HomogeneousLs)
    });
    set_common(&mut lit, [0.01, 0.0, 0.0], f, 1.0);
    set_flow(&mut lit, &pbar, &d, [0.0; 3]);
    assert_eq!(output_events(&mut lit, 0, DT), vec!["foe_ambiguous"]);
    let mut hs = fusion(Params {
        max_singular_ratio: 10.0,
        ..params(FoeMethod::HomogeneousLs)
    });
    set_common(&mut hs, [0.01, 0.0, 0.0], f, 1.0);
    set_flow(&mut hs, &pbar, &d, [0.0; 3]);
    assert!(!output_events(&mut hs, 0, DT).contains(&"foe_ambiguous"));
}

/// Parallel flows (FOE at infinity, v_Rz = 0): the 2-D matched filter ends on the window border
/// (`foe_outside_window`) and uses q = (d̂_P, 0), which is exact here; the line search ends at
/// t_max and holds μ.
#[test]
fn foe_at_infinity_in_the_matched_filters() {
    let f = [10.0, -20.0];
    let z = 1.0;
    let v_r = [0.04, -0.03, 0.0];
    let n = ray(f);
    let c = dot(v_r, n);
    let vperp = [v_r[0] - c * n[0], v_r[1] - c * n[1], v_r[2] - c * n[2]];
    let pbar = grid(f, 8.0);
    let d: Vec<[f64; 2]> = pbar
        .iter()
        .map(|_| [DT * L * v_r[0] / z, DT * L * v_r[1] / z])
        .collect();
    let mut hs = fusion(params(FoeMethod::MatchedFilter2d));
    set_common(&mut hs, vperp, f, z);
    set_flow(&mut hs, &pbar, &d, [0.0; 3]);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["foe_outside_window"]);
    assert!((mu_out(&hs) - c).abs() < 1e-9, "μ {} vs {c}", mu_out(&hs));
    close(hs.outputs[0].as_vector(), &v_r, 1e-9, "v̂_P");
    let mut hs = fusion(params(FoeMethod::MatchedFilterLine));
    set_common(&mut hs, vperp, f, z);
    set_flow(&mut hs, &pbar, &d, [0.0; 3]);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["foe_outside_window"]);
    assert_eq!(mu_out(&hs), 0.0);
}

/// paper_literal (§7): v̂_R,xy = v̂_⊥,xy − v_c,xy(k−1), v̂_Rz from the instantaneous FOE q ∝ v_R,
/// v̂_Pz = v̂_Rz + v_cz(k−1); output (v̂_⊥,x, v̂_⊥,y, v̂_Pz).
#[test]
fn paper_literal_recipe() {
    let mut hs = fusion(Params {
        fusion: Fusion::PaperLiteral,
        ..params(FoeMethod::HomogeneousLs)
    });
    let (f, z) = ([15.0, -10.0], 1.0);
    let foe = [-120.0, 60.0];
    let vrz = 0.1;
    let v_r = [foe[0] * vrz / L, foe[1] * vrz / L, vrz];
    let vc = [0.03, -0.02, 0.05];
    let vperp = [v_r[0] + vc[0], v_r[1] + vc[1], 0.7];
    set_common(&mut hs, vperp, f, z);
    let pbar = grid(f, 8.0);
    let d = radial(&pbar, foe, vrz, z);
    // A previous flow far from this one: the literal recipe does not filter.
    set_flow(
        &mut hs,
        &pbar,
        &radial(&pbar, [300.0, -200.0], -0.3, z),
        [0.0; 3],
    );
    hs.inputs[3]
        .as_vector_mut()
        .copy_from_slice(&[vc[0], vc[1], vc[2], 0.0, 0.0, 0.0]);
    hs.step();
    set_flow(&mut hs, &pbar, &d, [0.0; 3]);
    assert!(output_events(&mut hs, 1, DT).is_empty());
    let want = vrz + vc[2];
    assert!(
        (mu_out(&hs) - want).abs() < 1e-9,
        "{} vs {want}",
        mu_out(&hs)
    );
    close(
        hs.outputs[0].as_vector(),
        &[vperp[0], vperp[1], want],
        1e-9,
        "v̂_P",
    );
}

/// Saturation raises `mu_saturated` and clamps with μ's sign, both signs.
#[test]
fn saturation_event_and_both_signs() {
    for b in [-0.01, 0.01] {
        let mut hs = fusion(Params {
            vz_max: 0.2,
            ..params(FoeMethod::Divergence)
        });
        let (f, z) = ([0.0, 0.0], 1.0);
        let pbar = grid(f, 8.0);
        set_common(&mut hs, [0.0; 3], f, z);
        set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.0; 2], b), [0.0; 3]);
        assert_eq!(output_events(&mut hs, 0, DT), vec!["mu_saturated"]);
        assert_eq!(mu_out(&hs), if b < 0.0 { 0.2 } else { -0.2 });
    }
}

/// The median-flow guard compares the median ‖d̄‖ (the 13th of 25 magnitudes 1…25 px) with
/// min_flow_px: 13 passes (≥), 13.0001 holds.
#[test]
fn the_small_flow_guard_uses_the_median_magnitude() {
    let f = [0.0, 0.0];
    let pbar = grid(f, 8.0);
    let d: Vec<[f64; 2]> = (0..25)
        .map(|i| {
            // magnitudes 1…25 in a scrambled order, along x (exact in binary)
            let k = ((i * 7) % 25 + 1) as f64;
            [k, 0.0]
        })
        .collect();
    for (min_flow, held) in [(13.0, false), (13.0001, true)] {
        let mut hs = fusion(Params {
            min_flow_px: min_flow,
            ..params(FoeMethod::Divergence)
        });
        set_common(&mut hs, [0.0; 3], f, 1.0);
        set_flow(&mut hs, &pbar, &d, [0.0; 3]);
        let ev = output_events(&mut hs, 0, DT);
        assert_eq!(ev.contains(&"foe_small_flow"), held, "{min_flow}: {ev:?}");
    }
    // Equal flows (3, 4): ‖d‖ = 5 exactly.
    let d = vec![[3.0, 4.0]; 25];
    for (min_flow, held) in [(5.0, false), (5.0001, true)] {
        let mut hs = fusion(Params {
            min_flow_px: min_flow,
            ..params(FoeMethod::Divergence)
        });
        set_common(&mut hs, [0.0; 3], f, 1.0);
        set_flow(&mut hs, &pbar, &d, [0.0; 3]);
        let ev = output_events(&mut hs, 0, DT);
        assert_eq!(ev.contains(&"foe_small_flow"), held, "{min_flow}: {ev:?}");
    }
}

/// The other guards' thresholds: the vertical border margin (|f_v| > H/2 − margin), at least two
/// tracks whatever min_tracks, no tracks at all (held, no event), and a zero frame interval with
/// an estimator that would still give a finite μ from the held d̄.
#[test]
fn guard_thresholds() {
    let (f, z) = ([0.0, 0.0], 1.0);
    let pbar = grid(f, 8.0);
    let field = affine(&pbar, f, [0.0; 2], -0.003);
    let run = |p: Params, spoil: &dyn Fn(&mut Harness)| {
        let mut hs = fusion(p);
        set_common(&mut hs, [0.01, 0.0, 0.0], f, z);
        set_flow(&mut hs, &pbar, &field, [0.0; 3]);
        spoil(&mut hs);
        output_events(&mut hs, 0, DT)
    };
    let div = || params(FoeMethod::Divergence);
    assert_eq!(
        run(div(), &|hs| hs.inputs[1].as_vector_mut()[1] = 211.0),
        vec!["foe_near_border"]
    );
    assert!(run(div(), &|hs| hs.inputs[1].as_vector_mut()[1] = -209.0).is_empty());
    assert!(run(div(), &|hs| hs.inputs[1].as_vector_mut()[0] = 289.0).is_empty());
    let none = Params {
        min_tracks: 0,
        ..div()
    };
    assert!(run(none.clone(), &|hs| hs.inputs[4]
        .as_flow_mut()
        .unwrap()
        .len = 2)
    .is_empty());
    assert_eq!(
        run(none.clone(), &|hs| hs.inputs[4]
            .as_flow_mut()
            .unwrap()
            .len = 1),
        vec!["foe_few_tracks"]
    );
    assert!(run(none, &|hs| hs.inputs[4].as_flow_mut().unwrap().len = 0).is_empty());
    // Zero interval, homogeneous LS on a radial field: μ stays at the first tick's value even
    // though v̂_⊥ changed (a fit on the held d̄ would give a new μ).
    let foe = [100.0, 50.0];
    let d = radial(&pbar, foe, 0.1, z);
    let mut hs = fusion(params(FoeMethod::HomogeneousLs));
    set_common(&mut hs, [0.01, 0.0, 0.0], f, z);
    set_flow(&mut hs, &pbar, &d, [0.0; 3]);
    hs.step();
    let mu1 = mu_out(&hs);
    hs.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&[0.03, -0.02, 0.0]);
    hs.inputs[4].as_flow_mut().unwrap().interval = 0.0;
    assert!(output_events(&mut hs, 1, DT).is_empty());
    assert_eq!(mu_out(&hs), mu1);
}

/// A fit that overflows (Ẑ = 1e308 m) gives a non-finite μ, which is not used: μ holds.
#[test]
fn a_non_finite_estimate_is_held() {
    let mut hs = fusion(params(FoeMethod::Divergence));
    let f = [0.0, 0.0];
    let pbar = grid(f, 8.0);
    set_common(&mut hs, [0.0; 3], f, 1.0);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [0.0; 2], -0.001),
        [0.0; 3],
    );
    hs.step();
    let mu1 = mu_out(&hs);
    assert!((mu1 - 0.1).abs() < 1e-12, "{mu1}");
    // −Ẑ b/Δt = 1e308 · 0.5 / 0.01 overflows (new track ids: the new slope is used unfiltered).
    hs.inputs[2].as_vector_mut()[0] = 1e308;
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.0; 2], -0.5), [0.0; 3]);
    hs.inputs[4]
        .as_flow_mut()
        .unwrap()
        .ids
        .iter_mut()
        .for_each(|i| *i += 100);
    let ev = output_events(&mut hs, 1, DT);
    assert!(ev.is_empty(), "{ev:?}");
    assert_eq!(mu_out(&hs), mu1);
}
