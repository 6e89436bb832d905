//! `velocity_fusion` at the edges of its guards (§10) and of its state (§7), written against the
//! survivors of a cargo-mutants pass over `velocity_fusion.rs`: each threshold met with equality,
//! a track whose flow overflows in one component only, a held tick between two filtered ones, a
//! ray parallel to the image plane, flows that cancel. The scenes and references are those of
//! `velocity_fusion.rs` (exact affine or radial fields, μ in closed form); bounds 1e-9 for the
//! same reason (every reference is exact up to rounding).

use servoflow_core::testkit::Harness;
use servoflow_ibvs::velocity_fusion::Params;
use servoflow_ibvs::FoeMethod;

use super::velocity_fusion::{
    affine, assert_mu, fusion, grid, incoherent_directions, mu_div, mu_out, params, ray,
    set_common, set_flow, DT, L,
};
use crate::common::{close, output_events};

/// A track whose flow is not finite in one component only is dropped like a wholly non-finite
/// one. Finite positions can give that: u from −1e308 to 1e308 is an infinite d_u with a finite
/// mid-point (0) and a finite d_v. The other 23 tracks of the affine field give the exact μ.
#[test]
fn a_track_whose_flow_overflows_in_one_component_is_dropped() {
    let mut hs = fusion(params(FoeMethod::Divergence));
    let (f, z) = ([12.0, -8.0], 1.1);
    let pbar = grid(f, 8.0);
    let vperp = [0.01, 0.02, -0.01];
    let b = -0.003;
    set_common(&mut hs, vperp, f, z);
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.2, -0.1], b), [0.0; 3]);
    {
        let fl = hs.inputs[4].as_flow_mut().unwrap();
        (fl.prev[3][0], fl.cur[3][0]) = (-1e308, 1e308);
        (fl.prev[17][1], fl.cur[17][1]) = (-1e308, 1e308);
    }
    assert!(output_events(&mut hs, 0, DT).is_empty());
    let want = mu_div(b, z, 0.0, vperp[2], f);
    assert!(want.abs() > 0.1, "{want}");
    assert_mu(&hs, want);
}

/// The border guard is strict (|f_u| > W/2 − margin, |f_v| > H/2 − margin): a feature exactly at
/// 290 px (640/2 − 30) or 210 px (480/2 − 30), either sign, is used.
#[test]
fn a_feature_exactly_at_the_border_margin_is_used() {
    for f in [[290.0, 0.0], [-290.0, 5.0], [3.0, 210.0], [0.0, -210.0]] {
        let mut hs = fusion(params(FoeMethod::Divergence));
        let pbar = grid(f, 8.0);
        let vperp = [0.01, 0.0, 0.02];
        set_common(&mut hs, vperp, f, 1.0);
        set_flow(
            &mut hs,
            &pbar,
            &affine(&pbar, f, [0.0; 2], -0.004),
            [0.0; 3],
        );
        let ev = output_events(&mut hs, 0, DT);
        assert!(ev.is_empty(), "{f:?}: {ev:?}");
        let want = mu_div(-0.004, 1.0, 0.0, vperp[2], f);
        assert!(
            (mu_out(&hs) - want).abs() < 1e-9 * want.abs(),
            "{f:?}: {} vs {want}",
            mu_out(&hs)
        );
    }
}

/// The points and flows the block fits on its first tick with no rotation (ω_prev = 0): p̄ = (p_k−1
/// + p_k)/2 and d = p_k − p_k−1, computed here as the block does (same floating-point operations).
fn first_tick_points(hs: &Harness) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let fl = hs.inputs[4].as_flow().unwrap();
    let (mut p, mut d) = (vec![], vec![]);
    for i in 0..fl.len {
        let (a, b) = (fl.prev[i], fl.cur[i]);
        p.push([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]);
        d.push([b[0] - a[0], b[1] - a[1]]);
    }
    (p, d)
}

/// The s3/s2 guard is strict: with max_singular_ratio set to the fit's own ratio (of the flow
/// lines of the incoherent field of `incoherent_flow_is_ambiguous`, s3/s2 ≈ 0.44) the fit is
/// used; just below it, it is `foe_ambiguous`.
#[test]
fn max_singular_ratio_equal_to_the_fit_s_ratio_passes() {
    let f = [0.0, 0.0];
    let pbar = grid(f, 150.0);
    let d = incoherent_directions();
    let set = |hs: &mut Harness| {
        set_common(hs, [0.01, 0.0, 0.0], f, 1.0);
        set_flow(hs, &pbar, &d, [0.0; 3]);
    };
    let mut probe = fusion(params(FoeMethod::HomogeneousLs));
    set(&mut probe);
    let (p, fl) = first_tick_points(&probe);
    let (_, ratio) = servoflow_ibvs::foe::homogeneous_ls(&p, &fl, L).unwrap();
    assert!(ratio > 0.3 && ratio < 0.6, "{ratio}");
    for (limit, ambiguous) in [(ratio, false), (ratio * (1.0 - 1e-12), true)] {
        let mut hs = fusion(Params {
            max_singular_ratio: limit,
            ..params(FoeMethod::HomogeneousLs)
        });
        set(&mut hs);
        let ev = output_events(&mut hs, 0, DT);
        assert_eq!(ev.contains(&"foe_ambiguous"), ambiguous, "{limit}: {ev:?}");
    }
}

/// |μ| ≤ v_z,max is strict too: with v_z,max = |μ| exactly, μ passes unchanged and
/// `mu_saturated` is not raised; a limit 1e-12 lower clamps it (with μ's sign) and raises it.
#[test]
fn mu_exactly_at_vz_max_is_not_saturated() {
    let (f, z) = ([-20.0, 35.0], 1.0);
    let pbar = grid(f, 8.0);
    let vperp = [0.0, 0.01, 0.02];
    let run = |vz_max: f64| {
        let mut hs = fusion(Params {
            vz_max,
            ..params(FoeMethod::Divergence)
        });
        set_common(&mut hs, vperp, f, z);
        set_flow(
            &mut hs,
            &pbar,
            &affine(&pbar, f, [0.0; 2], -0.003),
            [0.0; 3],
        );
        let ev = output_events(&mut hs, 0, DT);
        (mu_out(&hs), ev)
    };
    let (mu1, ev) = run(0.5);
    assert!(ev.is_empty(), "{ev:?}");
    let want = mu_div(-0.003, z, 0.0, vperp[2], f);
    assert!((mu1 - want).abs() < 1e-9, "{mu1} vs {want}");
    let (mu2, ev) = run(mu1.abs());
    assert_eq!(mu2, mu1);
    assert!(ev.is_empty(), "{ev:?}");
    let lower = mu1.abs() * (1.0 - 1e-12);
    let (mu3, ev) = run(lower);
    assert_eq!(mu3, lower * mu1.signum());
    assert_eq!(ev, vec!["mu_saturated"]);
}

/// A tick that holds μ before any fit (zero frame interval) keeps every track's d̄: the next tick
/// filters from the flows of the tick before, b̄ = b₁ + h Δt (b₂ − b₁), not from b₂ alone.
#[test]
fn a_held_tick_keeps_the_filtered_flows() {
    let h = 7.0;
    let mut hs = fusion(Params {
        bandwidth: h,
        ..params(FoeMethod::Divergence)
    });
    let (f, z) = ([25.0, 40.0], 1.2);
    let pbar = grid(f, 8.0);
    let vperp = [0.02, -0.01, 0.015];
    let (b1, b2) = (-0.004, 0.006);
    set_common(&mut hs, vperp, f, z);
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.1, 0.2], b1), [0.0; 3]);
    hs.step();
    let mu1 = mu_out(&hs);
    hs.inputs[4].as_flow_mut().unwrap().interval = 0.0;
    assert!(output_events(&mut hs, 1, DT).is_empty());
    assert_eq!(mu_out(&hs), mu1);
    hs.update();
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [-0.3, 0.0], b2), [0.0; 3]);
    assert!(output_events(&mut hs, 2, DT).is_empty());
    let want = mu_div(b1 + h * DT * (b2 - b1), z, 0.0, vperp[2], f);
    assert!(
        (mu_out(&hs) - want).abs() < 1e-9 * want.abs(),
        "{} vs {want} (unfiltered: {})",
        mu_out(&hs),
        mu_div(b2, z, 0.0, vperp[2], f)
    );
}

/// The divergence fit needs n_z (μ = (v̂_Rz + v̄_c,z − v̂_⊥,z)/n_z): with the ray of f within 1e-12
/// of the image plane (f_u = 1e16 px, λ = 800 px: n_z = 8e-14, in a 1e20 px wide image) μ is held,
/// with no event, instead of dividing by n_z. The field is affine with b = 0.5 (flows of ~1000 px,
/// so that every position is exact at 1e16, where the f64 spacing is 2).
#[test]
fn a_ray_parallel_to_the_image_plane_holds_mu() {
    let mut hs = fusion(Params {
        width: 1e20,
        ..params(FoeMethod::Divergence)
    });
    let f = [1e16, 0.0];
    assert!(ray(f)[2] < 1e-12 && ray(f)[2] > 1e-14);
    let pbar = grid(f, 8.0);
    set_common(&mut hs, [0.0, 0.01, 0.0], f, 1.0);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [1000.0, 0.0], 0.5),
        [0.0; 3],
    );
    let fl = hs.inputs[4].as_flow().unwrap();
    for (i, p) in pbar.iter().enumerate() {
        assert_eq!(fl.cur[i][0] - fl.prev[i][0], 1000.0 + 0.5 * (p[0] - f[0]));
    }
    let ev = output_events(&mut hs, 0, DT);
    assert!(ev.is_empty(), "{ev:?}");
    assert_eq!(mu_out(&hs), 0.0);
    close(
        hs.outputs[0].as_vector(),
        &[0.0, 0.01, 0.0],
        0.0,
        "v̂_P = v̂_⊥",
    );
}

/// Flows that cancel exactly (12 along +u, 12 along −u, on horizontal flow lines): the 2-D
/// matched filter ends on the window border (the lines meet at infinity) and the mean direction
/// d̂_P is (0, 0), so q = 0 gives no μ: μ holds with `foe_outside_window` only — not
/// `foe_at_target`, which a NaN direction (0/0) would raise.
#[test]
fn cancelling_flows_give_no_direction_outside_the_window() {
    let mut hs = fusion(params(FoeMethod::MatchedFilter2d));
    let f = [0.0, 0.0];
    let pbar = &grid(f, 8.0)[..24];
    let d: Vec<[f64; 2]> = (0..24)
        .map(|i| if i < 12 { [1.0, 0.0] } else { [-1.0, 0.0] })
        .collect();
    set_common(&mut hs, [0.01, -0.02, 0.0], f, 1.0);
    set_flow(&mut hs, pbar, &d, [0.0; 3]);
    assert_eq!(output_events(&mut hs, 0, DT), vec!["foe_outside_window"]);
    assert_eq!(mu_out(&hs), 0.0);
}

/// The n_z guard is strict (n_z < 1e-12 holds μ): with λ = 1 px and f_u = 1e12 px, ‖(f, λ)‖
/// rounds to 1e12 exactly and n_z is the double nearest 1e-12, which is used: μ = (v̂_Rz −
/// v̂_⊥,z)/n_z = −5e13 m/s, saturated at −v_z,max with its event.
#[test]
fn a_ray_exactly_at_the_n_z_limit_is_used() {
    let mut hs = fusion(Params {
        focal_px: 1.0,
        width: 1e20,
        ..params(FoeMethod::Divergence)
    });
    let f = [1e12, 0.0];
    let norm = (f[0] * f[0] + f[1] * f[1] + 1.0f64).sqrt();
    assert_eq!(1.0 / norm, 1e-12);
    let pbar = grid(f, 8.0);
    set_common(&mut hs, [0.0, 0.01, 0.0], f, 1.0);
    set_flow(
        &mut hs,
        &pbar,
        &affine(&pbar, f, [1000.0, 0.0], 0.5),
        [0.0; 3],
    );
    assert_eq!(output_events(&mut hs, 0, DT), vec!["mu_saturated"]);
    assert_eq!(mu_out(&hs), -0.5);
}

/// A lost tick commits nothing new, even when its flow set is shorter than the last one: a track
/// beyond the new length keeps its filter (here track 24, whose flow overflowed on the tick before,
/// so that it had no pending d̄ while still valid). On the next tick every track, 24 included, is
/// filtered from d̄ = d(b₁): b̄ = b₁ + h Δt (b₃ − b₁) exactly.
#[test]
fn a_lost_tick_with_fewer_tracks_keeps_the_filters_beyond_them() {
    let h = 7.0;
    let mut hs = fusion(Params {
        bandwidth: h,
        ..params(FoeMethod::Divergence)
    });
    let (f, z) = ([-15.0, 30.0], 1.1);
    let pbar = grid(f, 8.0);
    let vperp = [0.01, 0.0, -0.02];
    let (b1, b3) = (-0.004, 0.005);
    set_common(&mut hs, vperp, f, z);
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [0.2, 0.1], b1), [0.0; 3]);
    hs.step();
    {
        let fl = hs.inputs[4].as_flow_mut().unwrap();
        (fl.prev[24][0], fl.cur[24][0]) = (-1e308, 1e308);
    }
    assert!(output_events(&mut hs, 1, DT).is_empty());
    hs.update();
    hs.inputs[5].as_vector_mut()[0] = 0.0;
    {
        let fl = hs.inputs[4].as_flow_mut().unwrap();
        fl.len = 24;
        fl.valid[24] = false;
    }
    output_events(&mut hs, 2, DT);
    hs.update();
    hs.inputs[5].as_vector_mut()[0] = 1.0;
    set_flow(&mut hs, &pbar, &affine(&pbar, f, [-0.1, 0.3], b3), [0.0; 3]);
    assert!(output_events(&mut hs, 3, DT).is_empty());
    let want = mu_div(b1 + h * DT * (b3 - b1), z, 0.0, vperp[2], f);
    assert_mu(&hs, want);
}
