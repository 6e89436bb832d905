//! Scenario R1 with the image chain (`pipelines/paper.toml`): the dot tracker and Lucas–Kanade
//! against ground truth, every variant against the geometric reference, depth keeping with the
//! FOE, and the bad conditions (docs/image-chain.md).

use serde_json::Value;
use servoflow::core::testkit::Harness;
use servoflow::core::{ParamValues, Simulation};

use super::four_points_paper::{column, mean_err, run};
use servoflow_camera::geometry::{card_homography, exact_flow};

fn run_paper(variant: &str, sets: &[(&str, &str)]) -> (Simulation, Value) {
    run("paper.toml", variant, sets)
}

fn event(s: &Value, name: &str) -> u64 {
    s["events"][name]
        .as_u64()
        .unwrap_or_else(|| panic!("no event {name}"))
}

/// Geometric reference means of R1 (equations.md §14, tests/integration/r1.rs).
const GEO_CLASSICAL_MEAN: f64 = 56.1738;
const GEO_PROPOSED_MEAN: f64 = 6.7581;

/// RMS of the distance between the tracked dot and the true projection, over ticks where `mask`.
fn dot_rms(sim: &Simulation, mask: impl Fn(usize) -> bool) -> (f64, usize) {
    let dot = [
        "tracker.visible",
        "tracker.feature[0]",
        "tracker.feature[1]",
        "camera.feature_true[0]",
        "camera.feature_true[1]",
    ]
    .map(String::from);
    super::four_points_paper::dot_rms(sim, &[dot], mask)
}

#[test]
fn dot_centroid_matches_ground_truth_over_r1() {
    let (sim, s) = run_paper("proposed", &[]);
    let (rms, n) = dot_rms(&sim, |_| true);
    eprintln!("dot centroid RMS error {rms:.4} px over {n} frames");
    assert_eq!(n, 3000, "the dot is tracked in every frame");
    assert_eq!(event(&s, "tracker.dot_lost"), 0);
    assert!(rms <= 0.1, "dot RMS {rms} px");
}

#[test]
fn lk_flows_match_the_exact_flows_of_the_same_points() {
    // Replay R1's closed-loop poses through the camera and LK, and compare every valid track with
    // the exact motion of the card point it started on.
    let (sim, _) = run_paper("proposed", &[]);
    let cam: Vec<Vec<f64>> = (0..7)
        .map(|i| column(&sim, &format!("plant.camera_pose[{i}]")))
        .collect();
    let tgt: Vec<Vec<f64>> = (0..7)
        .map(|i| column(&sim, &format!("plant.target_pose[{i}]")))
        .collect();
    let reg = servoflow::registry();
    let build = |name: &str| {
        let bt = reg.get(name).unwrap();
        (bt.build)(&ParamValues::defaults(&bt.params)).unwrap()
    };
    let mut camera = Harness::new(build("software_camera"), 0.01, 0).unwrap();
    let mut lk = Harness::new(build("optical_flow"), 0.01, 0).unwrap();
    let (mut s, mut n, mut worst) = (0.0, 0usize, 0.0f64);
    let mut h_prev = None;
    for k in 0..cam[0].len() {
        let c: Vec<f64> = (0..7).map(|i| cam[i][k]).collect();
        let t: Vec<f64> = (0..7).map(|i| tgt[i][k]).collect();
        camera.inputs[0].as_vector_mut().copy_from_slice(&c);
        camera.inputs[1].as_vector_mut().copy_from_slice(&t);
        camera.step();
        lk.inputs[0].copy_from(&camera.outputs[0]);
        lk.inputs[1].copy_from(&camera.outputs[1]);
        lk.inputs[2].as_vector_mut()[0] = 1.0;
        lk.step();
        let h = card_homography(&c, &t, 800.0);
        let flow = lk.outputs[0].as_flow().unwrap();
        if let Some(hp) = h_prev {
            for i in 0..flow.len {
                if !flow.valid[i] {
                    continue;
                }
                let ex = exact_flow(&hp, &h, flow.prev[i]).unwrap();
                let e2 = (flow.cur[i][0] - ex[0]).powi(2) + (flow.cur[i][1] - ex[1]).powi(2);
                s += e2;
                n += 1;
                worst = worst.max(e2.sqrt());
            }
        }
        h_prev = Some(h);
    }
    let rms = (s / n.max(1) as f64).sqrt();
    eprintln!("LK vs exact flow: RMS {rms:.4} px, worst {worst:.3} px over {n} tracks");
    assert!(n > 3000 * 10, "too few tracks: {n}");
    assert!(rms <= 0.05, "LK RMS {rms} px");
}

#[test]
fn classical_matches_the_geometric_reference() {
    let (_, s) = run_paper("classical", &[]);
    let m = mean_err(&s);
    eprintln!("classical mean {m:.4} px (geometric {GEO_CLASSICAL_MEAN})");
    assert!(
        (m - GEO_CLASSICAL_MEAN).abs() <= 0.02 * GEO_CLASSICAL_MEAN,
        "classical mean {m}"
    );
}

#[test]
fn proposed_is_close_to_geometric_and_far_below_classical() {
    let (_, c) = run_paper("classical", &[]);
    let (_, p) = run_paper("proposed", &[]);
    let (mc, mp) = (mean_err(&c), mean_err(&p));
    eprintln!(
        "proposed mean {mp:.4} px (geometric {GEO_PROPOSED_MEAN}), classical {mc:.4}: −{:.1} %",
        100.0 * (1.0 - mp / mc)
    );
    assert!(mp <= 1.3 * GEO_PROPOSED_MEAN, "proposed mean {mp}");
    assert!(mp <= 0.2 * mc, "proposed {mp} vs classical {mc}");
}

fn depth_band(sim: &Simulation) -> (f64, f64, f64) {
    let z = column(sim, "plant.depth");
    let lo = z.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = z.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (z[0], lo, hi)
}

#[test]
fn the_foe_keeps_the_true_depth_bounded_and_without_it_it_drifts() {
    let (sim, _) = run_paper("proposed", &[]);
    let (z0, lo, hi) = depth_band(&sim);
    eprintln!("proposed: true depth {lo:.4}–{hi:.4} m (Z0 = {z0:.4})");
    assert!(lo >= 0.85 * z0 && hi <= 1.15 * z0, "{lo}–{hi} m");
    let (sim, _) = run_paper("no_foe", &[]);
    let (z0, lo, hi) = depth_band(&sim);
    eprintln!("no_foe: true depth {lo:.4}–{hi:.4} m (Z0 = {z0:.4})");
    assert!(hi > 1.3 * z0, "no_foe should drift: {lo}–{hi} m");
}

/// Mean error norm over the ticks with t ≥ `from`.
fn tail_mean(sim: &Simulation, from: f64) -> f64 {
    let t = column(sim, "t");
    let e0 = column(sim, "law.error[0]");
    let e1 = column(sim, "law.error[1]");
    let (mut s, mut n) = (0.0, 0);
    for k in 0..t.len() {
        if t[k] >= from {
            s += (e0[k] * e0[k] + e1[k] * e1[k]).sqrt();
            n += 1;
        }
    }
    s / n as f64
}

#[test]
fn bad_condition_dot_occluded_for_half_a_second() {
    let (nominal, _) = run_paper("proposed", &[]);
    let (sim, s) = run_paper("proposed", &[("occlusion", "[10.0, 10.5]")]);
    let lost = event(&s, "tracker.dot_lost");
    eprintln!(
        "occlusion: dot_lost {lost}, reacquired {}, camera.occluded {}",
        event(&s, "tracker.dot_reacquired"),
        event(&s, "camera.occluded")
    );
    assert_eq!(event(&s, "camera.occluded"), 50);
    assert!((50..=55).contains(&lost), "lost {lost}");
    assert_eq!(event(&s, "tracker.dot_reacquired"), 1);
    // Recovered: the dot is tracked accurately again, and the error is back near nominal.
    let (rms, _) = dot_rms(&sim, |k| k >= 1100);
    assert!(rms <= 0.1, "dot RMS after recovery {rms}");
    let (a, b) = (tail_mean(&sim, 15.0), tail_mean(&nominal, 15.0));
    eprintln!("occlusion: error mean after 15 s {a:.3} px (nominal {b:.3})");
    assert!(a <= 1.2 * b + 0.5, "{a} vs {b}");
    let (z0, lo, hi) = depth_band(&sim);
    assert!(lo >= 0.85 * z0 && hi <= 1.15 * z0, "{lo}–{hi} m");
}

#[test]
fn bad_condition_dropped_frames() {
    let (sim, s) = run_paper("proposed", &[("drop_frames", "[5.0, 12.34, 20.0]")]);
    assert_eq!(event(&s, "camera.frame_dropped"), 3);
    assert_eq!(event(&s, "tracker.dot_lost"), 0);
    let m = mean_err(&s);
    eprintln!("dropped frames: mean {m:.4} px");
    assert!(m <= 1.3 * GEO_PROPOSED_MEAN);
    let (z0, lo, hi) = depth_band(&sim);
    assert!(lo >= 0.85 * z0 && hi <= 1.15 * z0, "{lo}–{hi} m");
}

#[test]
fn bad_condition_too_few_lk_points() {
    // A 2×6 px ROI inside the dot's white disc: hardly any corners, so the FOE is held.
    let (_, s) = run_paper("proposed", &[("roi_half", "6.0")]);
    let few = event(&s, "fusion.foe_few_tracks");
    eprintln!(
        "too few LK points: fusion.foe_few_tracks {few}, lk.lk_reseeded {}",
        event(&s, "lk.lk_reseeded")
    );
    assert!(few > 100, "few {few}");
    let m = mean_err(&s);
    assert!(m <= 1.3 * GEO_PROPOSED_MEAN, "mean {m}");
    assert!(s["depth_estimate_m"]["max"].as_f64().unwrap().is_finite());
}

#[test]
fn bad_condition_target_leaves_the_image_and_comes_back() {
    // The camera holds still (gain 0, no compensation) while the target swings 0.6 m sideways at
    // about 1.2–1.7 m: the dot leaves the image on both sides and comes back each time.
    let (sim, s) = run_paper(
        "classical",
        &[
            ("ibvs_gain", "0.0"),
            ("target_amplitude", "[0.6, 0.2, -0.25]"),
        ],
    );
    let lost = event(&s, "tracker.dot_lost");
    let back = event(&s, "tracker.dot_reacquired");
    eprintln!(
        "leaves the image: dot_lost {lost}, reacquired {back}, at_border {}",
        event(&s, "tracker.dot_at_border")
    );
    assert!(lost > 100, "lost {lost}");
    assert!(back >= 2, "reacquired {back}");
    let tvis = column(&sim, "camera.visible");
    let vis = column(&sim, "tracker.visible");
    let tu = column(&sim, "camera.feature_true[0]");
    // Tracked whenever the dot is well inside the image; accurate whenever tracked.
    let disagree = (0..vis.len())
        .filter(|&k| tvis[k] > 0.5 && tu[k].abs() < 300.0 && vis[k] < 0.5)
        .count();
    assert!(
        disagree <= 2,
        "{disagree} frames well inside the image without a track"
    );
    let (rms, n) = dot_rms(&sim, |_| true);
    eprintln!("leaves the image: dot RMS {rms:.4} px over {n} tracked frames");
    assert!(rms <= 0.1, "{rms}");
}

#[test]
fn bad_condition_foe_at_infinity() {
    // A target that moves only sideways: the relative motion is nearly parallel to the image
    // plane, v_Rz → 0, so the FOE is at infinity (§6 "degenerate cases"). With the divergence fit
    // (default) and with homogeneous LS the run completes, μ stays finite and the depth bounded.
    for method in ["divergence", "homogeneous_ls"] {
        let sets = [
            ("target_amplitude", "[0.3, 0.2, 0.0]"),
            ("foe_method", method),
        ];
        let (sim, s) = run_paper("proposed", &sets);
        assert_eq!(s["completed"], true);
        assert!(
            column(&sim, "fusion.mu").iter().all(|m| m.is_finite()),
            "{method}"
        );
        let z = column(&sim, "plant.depth");
        let (lo, hi) = z
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!(
            lo > 0.85 * z[0] && hi < 1.15 * z[0],
            "{method}: true depth {lo}–{hi} m"
        );
        let m = mean_err(&s);
        assert!(m < 0.2 * 56.0, "{method}: mean error {m} px");
        eprintln!(
            "FOE at infinity, {method}: mean {m:.3} px, Z {lo:.3}–{hi:.3} m, events {}",
            s["events"]
        );
    }
}
