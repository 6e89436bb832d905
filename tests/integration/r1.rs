//! Scenario R1 (scenarios.md) in geometric mode: every variant reproduces the reference table, the
//! proposed scheme matches the reference trace sample by sample, and the spec's closed-loop
//! findings hold (equations.md §8, §13).

use std::path::Path;

use serde_json::Value;
use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};
use servoflow::run::run_model;

fn r1_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/r1.toml"))
        .expect("pipelines/r1.toml")
}

/// Runs R1 text (optionally with extra TOML appended) and returns the simulation and its summary.
fn run_text(text: &str, variant: Option<&str>, sets: &[(&str, &str)]) -> (Simulation, Value) {
    let opts = LoadOptions {
        variant: variant.map(str::to_string),
        sets: sets
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        seed: None,
    };
    let model =
        load_model_from_source(&Source::new("r1.toml", text), &opts, &servoflow::registry())
            .unwrap_or_else(|d| panic!("{d}"));
    let out = run_model(model, None, &mut |_, _| {}).expect("runs");
    assert!(out.error.is_none(), "{:?}", out.error);
    (out.sim, out.summary)
}

fn run_r1(variant: &str, sets: &[(&str, &str)]) -> (Simulation, Value) {
    run_text(&r1_text(), Some(variant), sets)
}

fn column(sim: &Simulation, name: &str) -> Vec<f64> {
    let cols = sim.columns();
    let i = cols
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    sim.data().chunks(cols.len()).map(|r| r[i]).collect()
}

fn err(s: &Value) -> (f64, f64, f64) {
    let e = &s["error_norm_px"];
    (
        e["max"].as_f64().unwrap(),
        e["mean"].as_f64().unwrap(),
        e["rms"].as_f64().unwrap(),
    )
}

/// (variant, max, mean, rms) from scenarios.md.
const R1: [(&str, f64, f64, f64); 6] = [
    ("classical", 87.8917, 56.1738, 58.7514),
    ("proposed", 14.7626, 6.7581, 7.1154),
    ("no_foe", 14.7617, 6.7561, 7.1136),
    ("constant_depth", 14.7810, 6.8355, 7.1948),
    ("no_compensation", 84.1967, 53.8904, 56.5277),
    ("ideal", 0.2415, 0.1667, 0.1759),
];

const R1O: [(&str, f64, f64, f64); 6] = [
    ("classical", 88.6494, 56.9155, 59.3928),
    ("proposed", 38.0486, 7.6506, 8.9765),
    ("no_foe", 38.0486, 7.6494, 8.9759),
    ("constant_depth", 38.0486, 7.7493, 9.0596),
    ("no_compensation", 84.8519, 54.5823, 57.1299),
    ("ideal", 38.0486, 1.4009, 4.9281),
];

fn check_table(table: &[(&str, f64, f64, f64)], sets: &[(&str, &str)]) {
    for &(v, max, mean, rms) in table {
        let (_, s) = run_r1(v, sets);
        assert_eq!(s["samples"], 3000);
        let got = err(&s);
        for (name, g, want) in [
            ("max", got.0, max),
            ("mean", got.1, mean),
            ("rms", got.2, rms),
        ] {
            let ok = if v == "classical" || v == "ideal" {
                (g - want).abs() <= 0.01
            } else {
                (g - want).abs() <= 0.01 * want
            };
            assert!(ok, "{v} {name}: {g} vs reference {want}");
        }
    }
}

#[test]
fn r1_every_variant_reproduces_the_reference_table() {
    check_table(&R1, &[]);
}

#[test]
fn r1o_off_centre_start_reproduces_the_reference_table() {
    check_table(&R1O, &[("target_offset", "[0.05, -0.03, 1.476]")]);
}

/// Compares a run with a reference trace, column by column, with the tolerance of equations.md §11:
/// |a − b| ≤ 1e-6·max(|b|, RMS of the column). Columns that are analytically zero (w_cz: a single
/// centred point never needs a rotation about the optical axis) hold only round-off (RMS ~5e-21 in
/// the trace); there the bound is 1e-15 absolute, since two evaluation orders cannot agree on noise.
fn compare_with_trace(sim: &Simulation, case: &str, depth: &str, vphat: Option<&str>) {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/traces_r1/{case}.csv"));
    let text = std::fs::read_to_string(&path).expect("trace");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), sim.data().len() / sim.columns().len());
    let mut map: Vec<(&str, String)> = vec![
        ("t", "t".into()),
        ("f_u", "camera.feature[0]".into()),
        ("f_v", "camera.feature[1]".into()),
        ("Z_true", "plant.depth".into()),
        ("Z_hat", depth.into()),
        ("vP_x", "plant.target_velocity[0]".into()),
        ("vP_y", "plant.target_velocity[1]".into()),
        ("vP_z", "plant.target_velocity[2]".into()),
    ];
    if let Some(v) = vphat {
        for (i, c) in ["vPhat_x", "vPhat_y", "vPhat_z"].iter().enumerate() {
            map.push((c, format!("{v}[{i}]")));
        }
    }
    for (i, c) in ["v_cx", "v_cy", "v_cz", "w_cx", "w_cy", "w_cz"]
        .iter()
        .enumerate()
    {
        map.push((c, format!("law.twist[{i}]")));
    }
    for (rc, sc) in map {
        let j = header.iter().position(|h| *h == rc).unwrap();
        let b: Vec<f64> = rows.iter().map(|r| r[j]).collect();
        let a = column(sim, &sc);
        let rms = (b.iter().map(|x| x * x).sum::<f64>() / b.len() as f64).sqrt();
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            let bound = if rms < 1e-12 {
                1e-15
            } else {
                1e-6 * y.abs().max(rms)
            };
            assert!(
                (x - y).abs() <= bound,
                "{case} {rc} at sample {k}: {x} vs {y} (bound {bound:e})"
            );
        }
    }
}

#[test]
fn proposed_matches_trace_case_b_sample_by_sample() {
    let (sim, _) = run_r1("proposed", &[]);
    compare_with_trace(&sim, "case_b", "depth.depth", Some("fusion.velocity"));
}

#[test]
fn other_variants_match_their_traces() {
    let (sim, _) = run_r1("classical", &[]);
    compare_with_trace(&sim, "case_a", "zbar.depth", None);
    let (sim, _) = run_r1("no_foe", &[]);
    compare_with_trace(&sim, "case_c", "depth.depth", Some("dob.velocity"));
    let (sim, _) = run_r1("constant_depth", &[]);
    compare_with_trace(&sim, "case_d", "zbar.depth", Some("fusion.velocity"));
    let (sim, _) = run_r1("no_compensation", &[]);
    compare_with_trace(&sim, "case_e2", "depth.depth", Some("fusion.velocity"));
    let (sim, _) = run_r1("ideal", &[]);
    compare_with_trace(&sim, "case_f", "plant.depth", Some("plant.target_velocity"));
}

const A_POSTERIORI: &str = r#"
[variants.a_posteriori]
[variants.a_posteriori.blocks.depth]
mode = "a_posteriori"
[[variants.a_posteriori.loop]]
blocks = ["depth", "dob", "fusion", "law"]
policy = "fixed_point"
tolerance = 1e-13
max_iterations = 50
"#;

#[test]
fn a_posteriori_depth_needs_a_loop_policy() {
    // Without the [[loop]] entry the scheduler reports the loop of §8.1 and refuses to run.
    let text = r1_text()
        + "\n[variants.ap_no_loop]\n[variants.ap_no_loop.blocks.depth]\nmode = \"a_posteriori\"\n";
    let opts = LoadOptions {
        variant: Some("ap_no_loop".into()),
        ..Default::default()
    };
    let err = match load_model_from_source(
        &Source::new("r1.toml", text),
        &opts,
        &servoflow::registry(),
    ) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("an a-posteriori depth without a loop policy must not build"),
    };
    assert!(
        err.contains("algebraic loop") && err.contains("`depth`") && err.contains("`law`"),
        "{err}"
    );
}

#[test]
fn a_posteriori_fixed_point_reaches_machine_precision_in_three_iterations() {
    let text = r1_text() + A_POSTERIORI;
    let (sim, s) = run_text(&text, Some("a_posteriori"), &[]);
    let l = &s["loops"]["depth+dob+fusion+law"];
    assert_eq!(l["nonconverged_ticks"], 0);
    // Iteration 1 starts from the previous tick's values; the last iteration only confirms.
    assert!(l["iterations_max"].as_u64().unwrap() <= 5, "{l}");
    // Three iterations per tick give the converged run: per tick the third iterate is within
    // round-off of the fixed point, so over 3000 ticks the whole twist trajectory agrees to 1e-12
    // relative (what remains is round-off carried through the closed loop).
    let three = text.replace(
        "max_iterations = 50",
        "max_iterations = 3\non_nonconvergence = \"record\"",
    );
    let (sim3, _) = run_text(&three, Some("a_posteriori"), &[]);
    for c in 0..6 {
        let (a, b) = (
            column(&sim, &format!("law.twist[{c}]")),
            column(&sim3, &format!("law.twist[{c}]")),
        );
        let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
        let d = a
            .iter()
            .zip(&b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(
            d <= 1e-12 * scale.max(1e-3),
            "twist[{c}]: 3 iterations differ by {d:e}"
        );
    }
    // The a-posteriori depth changes the image error only marginally (§13: it is insensitive to Ẑ).
    let mean = s["error_norm_px"]["mean"].as_f64().unwrap();
    assert!((mean - 6.7581).abs() < 0.1, "{mean}");
}

#[test]
fn paper_literal_fusion_is_unstable_in_closed_loop() {
    // §7 / §12.9: the literal recipe drifts the camera away from the target; lag-consistent keeps it.
    let text = r1_text()
        + "\n[variants.literal]\n[variants.literal.blocks.fusion]\nfusion = \"paper_literal\"\n";
    let (_, s) = run_text(&text, Some("literal"), &[]);
    let zmax = s["true_depth_m"]["max"].as_f64().unwrap();
    let (_, good) = run_r1("proposed", &[]);
    let zgood = good["true_depth_m"]["max"].as_f64().unwrap();
    assert!(zgood < 1.26, "lag-consistent keeps the depth: {zgood}");
    assert!(
        zmax > 3.0,
        "paper-literal fusion should drift the depth far away, got max Z = {zmax} m"
    );
}

#[test]
fn depth_observer_converges_from_1_3_z_when_fed_the_true_target_velocity() {
    // §13: with the true v_P as input and no compensation, the observer converges from 1.3·Z0 to
    // within 5 % in about 10.4 s (k3 = 2e-4). This validates the observer itself.
    let text = r1_text()
        + r#"
[variants.true_vp]
remove_blocks = ["fusion"]
[[variants.true_vp.wire]]
from = "plant.target_velocity"
to = "depth.target_velocity"
"#;
    let (sim, _) = run_text(&text, Some("true_vp"), &[("depth_guess", "1.5938")]);
    let (z, zh) = (column(&sim, "plant.depth"), column(&sim, "depth.depth"));
    let rel: Vec<f64> = z.iter().zip(&zh).map(|(a, b)| (b - a).abs() / a).collect();
    assert!(rel[0] > 0.29);
    let first = rel
        .iter()
        .position(|r| *r < 0.05)
        .expect("converges within 5 %");
    let t = first as f64 * 0.01;
    assert!(
        (8.0..13.0).contains(&t),
        "reached 5 % at t = {t} s (spec: about 10.4 s)"
    );
    assert!(
        rel[first..].iter().all(|r| *r < 0.05),
        "stays within 5 % after {t} s"
    );
}

#[test]
fn not_tuned_to_r1_other_scenarios_match_the_hand_written_reference() {
    // The same pipeline with other named params against servoflow::fused, an independent
    // one-loop implementation of equations.md §9 (no framework, no blocks).
    use nalgebra::Vector3;
    use servoflow::fused::{run, FusedConfig, FusedTrace};
    use servoflow_plant::trajectory::Trajectory;
    struct Sc {
        focal: f64,
        dt: f64,
        duration: f64,
        depth_guess: f64,
        offset: [f64; 3],
        amplitude: [f64; 3],
        omega: [f64; 3],
        phase: [f64; 3],
        h: f64,
    }
    let scenarios = [
        Sc {
            focal: 600.0,
            dt: 0.005,
            duration: 12.0,
            depth_guess: 1.0,
            offset: [0.04, 0.02, 1.3],
            amplitude: [0.2, 0.25, 0.15],
            omega: [0.7, 0.5, 0.4],
            phase: [0.3, 1.0, 0.0],
            h: 5.0,
        },
        Sc {
            focal: 1000.0,
            dt: 0.02,
            duration: 20.0,
            depth_guess: 1.6,
            offset: [-0.05, 0.03, 2.0],
            amplitude: [0.1, 0.3, -0.2],
            omega: [0.9, 0.3, 0.5],
            phase: [0.0, 0.0, 1.2],
            h: 2.0,
        },
    ];
    let arr = |a: [f64; 3]| format!("[{}, {}, {}]", a[0], a[1], a[2]);
    for (i, sc) in scenarios.iter().enumerate() {
        for (variant, proposed) in [("proposed", true), ("classical", false)] {
            let sets = [
                ("focal_px", sc.focal.to_string()),
                ("dt", sc.dt.to_string()),
                ("duration", sc.duration.to_string()),
                ("depth_guess", sc.depth_guess.to_string()),
                ("target_offset", arr(sc.offset)),
                ("target_amplitude", arr(sc.amplitude)),
                ("target_omega", arr(sc.omega)),
                ("target_phase", arr(sc.phase)),
                ("dob_bandwidth", sc.h.to_string()),
            ];
            let sets: Vec<(&str, &str)> = sets.iter().map(|(k, v)| (*k, v.as_str())).collect();
            let (sim, _) = run_r1(variant, &sets);
            let cfg = FusedConfig {
                focal_px: sc.focal,
                dt: sc.dt,
                ticks: (sc.duration / sc.dt).round() as usize,
                depth_guess: sc.depth_guess,
                trajectory: Trajectory::Sinusoid {
                    offset: Vector3::from(sc.offset),
                    amplitude: Vector3::from(sc.amplitude),
                    omega: Vector3::from(sc.omega),
                    phase: Vector3::from(sc.phase),
                },
                h: sc.h,
                proposed,
                ..FusedConfig::r1()
            };
            let mut tr = FusedTrace::default();
            run(&cfg, &mut tr);
            let e = column(&sim, "law.error[0]")
                .iter()
                .zip(column(&sim, "law.error[1]"))
                .map(|(a, b)| (a * a + b * b).sqrt())
                .collect::<Vec<_>>();
            assert_eq!(e.len(), tr.error_norm.len());
            let scale = tr.error_norm.iter().fold(0.0f64, |m, x| m.max(*x));
            for (k, (a, b)) in e.iter().zip(&tr.error_norm).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-9 * scale,
                    "scenario {i} {variant} tick {k}: ‖e‖ {a} vs {b}"
                );
            }
            let zcol = if proposed {
                "depth.depth"
            } else {
                "zbar.depth"
            };
            for (k, (a, b)) in column(&sim, zcol)
                .iter()
                .zip(&tr.depth_estimate)
                .enumerate()
            {
                assert!(
                    (a - b).abs() <= 1e-9 * b,
                    "scenario {i} {variant} tick {k}: Ẑ {a} vs {b}"
                );
            }
        }
    }
}

fn event(s: &Value, name: &str) -> u64 {
    s["events"][name]
        .as_u64()
        .unwrap_or_else(|| panic!("no event {name} in {}", s["events"]))
}

#[test]
fn feature_leaving_the_image_and_coming_back_is_recorded_and_the_estimates_recover() {
    // A slow law (K = 0.1) and a wide target motion: the feature leaves the image near t = 18.6 s
    // and comes back about 2.2 s later. The estimators keep running (no compensation variant).
    let (sim, s) = run_r1(
        "no_compensation",
        &[
            ("ibvs_gain", "0.1"),
            ("target_amplitude", "[0.6, 0.2, -0.25]"),
        ],
    );
    assert_eq!(s["completed"], true);
    let lost = event(&s, "camera.feature_lost");
    assert!(lost > 100, "feature lost in {lost} ticks");
    for b in ["law", "depth", "dob"] {
        assert_eq!(event(&s, &format!("{b}.feature_lost")), lost);
    }
    let vis = column(&sim, "camera.visible");
    let back = (1..vis.len()).filter(|&k| vis[k] > vis[k - 1]).count();
    assert!(
        back >= 1 && *vis.last().unwrap() == 1.0,
        "the feature comes back"
    );
    for c in 0..6 {
        assert!(column(&sim, &format!("law.twist[{c}]"))
            .iter()
            .all(|x| x.is_finite()));
    }
    // v̂_P,xy error after re-acquisition is no worse than before the loss.
    let rms = |a: usize, b: usize| {
        let mut s2 = 0.0;
        for i in 0..2 {
            let (e, t) = (
                column(&sim, &format!("fusion.velocity[{i}]")),
                column(&sim, &format!("plant.target_velocity[{i}]")),
            );
            s2 += (a..b).map(|k| (e[k] - t[k]).powi(2)).sum::<f64>();
        }
        (s2 / (b - a) as f64).sqrt()
    };
    let (before, after) = (rms(1000, 1800), rms(2600, 3000));
    assert!(
        after <= 1.2 * before,
        "v̂ error {after} after vs {before} before"
    );
}

#[test]
fn depth_at_its_clamp_is_recorded_and_bounded() {
    let (sim, s) = run_r1("proposed", &[("k3", "1.0")]);
    assert!(event(&s, "depth.depth_clamped") > 100);
    assert!(column(&sim, "depth.depth")
        .iter()
        .all(|z| (0.05 - 1e-12..=20.0 + 1e-9).contains(z)));
    let (sim, s) = run_r1("proposed", &[("k3", "-1.0")]);
    assert!(event(&s, "depth.depth_clamped") > 100);
    assert!(column(&sim, "depth.depth")
        .iter()
        .all(|z| *z >= 0.05 - 1e-12));
}

#[test]
fn foe_guards_trip_and_hold_mu() {
    // 2×2 patch: 4 tracks < 6, so the FOE is never used and μ holds its initial 0.
    let text = r1_text().replace("patch_points = 5", "patch_points = 2");
    let (sim, s) = run_text(&text, Some("proposed"), &[]);
    assert_eq!(event(&s, "fusion.foe_few_tracks"), 2999);
    assert!(column(&sim, "fusion.mu").iter().all(|m| *m == 0.0));
    // A patch of zero size: all flows are equal, the FOE is ambiguous or at infinity → guarded.
    let text = r1_text().replace("patch_size = 0.05", "patch_size = 0.0");
    let (sim, s) = run_text(&text, Some("proposed"), &[]);
    let tripped: u64 = ["foe_ambiguous", "foe_small_flow", "foe_at_target"]
        .iter()
        .map(|e| event(&s, &format!("fusion.{e}")))
        .sum();
    assert!(tripped > 2900, "{}", s["events"]);
    assert!(column(&sim, "fusion.mu").iter().all(|m| m.is_finite()));
}

#[test]
fn scale_ambiguous_pairs_give_identical_features() {
    // §13 (V8): (Z, v_P) and (sZ, v_c − s(v_c − v_P)) give identical images for every s > 0, so
    // the depth of one moving point with unknown velocity is unobservable.
    use nalgebra::Vector3;
    use servoflow_plant::se3::{exp_twist, Pose};
    let (p0, v_p, v_c) = (
        Vector3::new(0.05, -0.02, 1.226),
        Vector3::new(0.12, 0.1, -0.03),
        Vector3::new(0.08, 0.05, 0.02),
    );
    let lambda = 800.0;
    for s in [0.5, 1.7, 3.0] {
        let (mut cam, dt) = (Pose::identity(), 0.01);
        let v_b = v_c - s * (v_c - v_p);
        for k in 0..500 {
            let t = k as f64 * dt;
            let (a, b) = (
                cam.to_local(&(p0 + v_p * t)),
                cam.to_local(&(s * p0 + v_b * t)),
            );
            let (fa, fb) = (
                [lambda * a.x / a.z, lambda * a.y / a.z],
                [lambda * b.x / b.z, lambda * b.y / b.z],
            );
            assert!(
                (fa[0] - fb[0]).abs() < 1e-9 && (fa[1] - fb[1]).abs() < 1e-9,
                "s = {s}, tick {k}: {fa:?} vs {fb:?}"
            );
            assert!((b.z - s * a.z).abs() < 1e-12);
            cam = cam.compose(&exp_twist(&v_c, &Vector3::zeros(), dt));
        }
    }
}

#[test]
fn pixel_noise_half_a_pixel_matches_the_reference_over_five_seeds() {
    // equations.md §14: σ_f = 0.5 px (5 seeds): a 56.18/87.88, b 6.76/14.78, f 0.17/0.32 (mean/max).
    // The metric is the true visual error (the law sees the noisy feature).
    for (variant, mean_ref, max_ref) in [
        ("classical", 56.18, 87.88),
        ("proposed", 6.76, 14.78),
        ("ideal", 0.17, 0.32),
    ] {
        let (mut mean, mut max) = (0.0, 0.0);
        for seed in 0..5u64 {
            let opts = LoadOptions {
                variant: Some(variant.into()),
                sets: vec![("pixel_noise".into(), "0.5".into())],
                seed: Some(seed),
            };
            let model = load_model_from_source(
                &Source::new("r1.toml", r1_text()),
                &opts,
                &servoflow::registry(),
            )
            .unwrap();
            let out = run_model(model, None, &mut |_, _| {}).unwrap();
            let (mx, mn, _) = err(&out.summary);
            mean += mn / 5.0;
            max += mx / 5.0;
        }
        // The reference is printed to 2 decimals and is itself a 5-seed estimate: 2 % on the mean,
        // 7 % on the max (a max over 3000 noisy samples varies from seed set to seed set).
        assert!(
            (mean - mean_ref).abs() <= 0.02 * mean_ref + 0.005,
            "{variant} mean {mean} vs {mean_ref}"
        );
        assert!(
            (max - max_ref).abs() <= 0.07 * max_ref,
            "{variant} max {max} vs {max_ref}"
        );
    }
}
