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

/// Compares a run of `variant` with a reference trace, every column the trace holds, with the
/// tolerance `tol` (see [`assert_column_matches`]).
fn compare_with_trace(sim: &Simulation, path: &Path, variant: &str, tol: f64) -> (f64, String) {
    let (header, rows) = read_trace(path);
    let label = path.file_stem().unwrap().to_string_lossy();
    let col = |name: &str| {
        let j = header.iter().position(|h| h == name).unwrap();
        rows.iter().map(|r| r[j]).collect::<Vec<f64>>()
    };
    let mut worst = (0.0f64, String::new());
    let mut keep = |w: (f64, String)| {
        if w.0 > worst.0 {
            worst = w;
        }
    };
    for (rc, sc) in reference_columns(variant) {
        if header.iter().any(|h| h == rc) {
            let label = format!("{label} {rc}");
            keep(assert_column_matches(
                &label,
                &column(sim, &sc),
                &col(rc),
                tol,
            ));
        }
    }
    if header.iter().any(|h| h == "e_norm") {
        let (e0, e1) = (column(sim, "law.error[0]"), column(sim, "law.error[1]"));
        let e: Vec<f64> = e0.iter().zip(&e1).map(|(a, b)| a.hypot(*b)).collect();
        keep(assert_column_matches(
            &format!("{label} e_norm"),
            &e,
            &col("e_norm"),
            tol,
        ));
    }
    worst
}

fn trace_r1(case: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/data/traces_r1/{case}.csv"))
}

/// equations.md §11: the reference traces match an implementation of §9 to about 1e-6 relative
/// (they carry 9 significant digits).
const TRACE_TOL: f64 = 1e-6;

#[test]
fn proposed_matches_trace_case_b_sample_by_sample() {
    let (sim, _) = run_r1("proposed", &[]);
    compare_with_trace(&sim, &trace_r1("case_b"), "proposed", TRACE_TOL);
}

#[test]
fn other_variants_match_their_traces() {
    for (variant, case) in [
        ("classical", "case_a"),
        ("no_foe", "case_c"),
        ("constant_depth", "case_d"),
        ("no_compensation", "case_e2"),
        ("ideal", "case_f"),
    ] {
        let (sim, _) = run_r1(variant, &[]);
        compare_with_trace(&sim, &trace_r1(case), variant, TRACE_TOL);
    }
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

/// One stored scenario of `tests/data/r1_scenarios/scenarios.csv`: its id and the `--set`s.
fn stored_scenarios() -> Vec<(String, Vec<(String, String)>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/r1_scenarios");
    let text = std::fs::read_to_string(dir.join("scenarios.csv")).expect("scenarios.csv");
    let mut out: Vec<(String, Vec<(String, String)>)> = Vec::new();
    for line in text.lines().skip(1) {
        let mut it = line.splitn(3, ',');
        let (id, param, value) = (it.next().unwrap(), it.next().unwrap(), it.next().unwrap());
        let value = value.trim_matches('"').to_string();
        match out.last_mut() {
            Some((last, sets)) if last == id => sets.push((param.into(), value)),
            _ => out.push((id.into(), vec![(param.into(), value)])),
        }
    }
    out
}

/// Reads a stored reference trace: its header and rows.
fn read_trace(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// Relative tolerance against `scripts/r1_reference.py` (an independent numpy loop, 17 significant
/// digits stored). The two implementations differ by round-off only, which the closed loop carries
/// to at most 1.5e-11 relative (measured, every column of every variant but `ideal`; the test
/// prints the figures with --nocapture): 1e-10 leaves a margin of 7. In `ideal` the image error is
/// a ~0.2 px residual of ~0.3 m positions accumulated over up to 1600 ticks, so f, e and ω carry
/// that cancellation: 4.6e-10 measured (ω in s3), hence 2e-9 there. A wrong term moves these
/// columns by far more (docs/testing.md, mutations).
fn ref_tol(variant: &str) -> f64 {
    if variant == "ideal" {
        2e-9
    } else {
        1e-10
    }
}

/// Compares `a` with the reference column `b` sample by sample: |a − b| ≤ tol·max(|b|, RMS(b)), or
/// 1e-15 absolute for an analytically zero column (w_cz of one centred point holds only round-off,
/// RMS ~1e-20, on which two evaluation orders cannot agree).
fn assert_column_matches(label: &str, a: &[f64], b: &[f64], tol: f64) -> (f64, String) {
    assert_eq!(a.len(), b.len(), "{label}: sample count");
    let rms = (b.iter().map(|x| x * x).sum::<f64>() / b.len() as f64).sqrt();
    let mut worst = (0.0f64, String::new());
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let bound = if rms < 1e-12 {
            1e-15
        } else {
            let d = (x - y).abs() / y.abs().max(rms);
            if d > worst.0 {
                worst = (d, format!("{label} at sample {k}"));
            }
            tol * y.abs().max(rms)
        };
        assert!(
            (x - y).abs() <= bound,
            "{label} at sample {k}: {x} vs reference {y} (bound {bound:e})"
        );
    }
    worst
}

/// Pipeline columns of each variant, named as `scripts/r1_reference.py` writes them.
fn reference_columns(variant: &str) -> Vec<(&'static str, String)> {
    let (depth, vphat, mu) = match variant {
        "classical" => ("zbar.depth", None, None),
        "proposed" | "no_compensation" => {
            ("depth.depth", Some("fusion.velocity"), Some("fusion.mu"))
        }
        "no_foe" => ("depth.depth", Some("dob.velocity"), None),
        "constant_depth" => ("zbar.depth", Some("fusion.velocity"), Some("fusion.mu")),
        "ideal" => ("plant.depth", Some("plant.target_velocity"), None),
        v => panic!("no reference wiring for {v}"),
    };
    let mut map: Vec<(&str, String)> = vec![
        ("t", "t".into()),
        ("f_u", "camera.feature[0]".into()),
        ("f_v", "camera.feature[1]".into()),
        ("Z_true", "plant.depth".into()),
        ("Z_hat", depth.into()),
    ];
    for (i, c) in ["vP_x", "vP_y", "vP_z"].iter().enumerate() {
        map.push((c, format!("plant.target_velocity[{i}]")));
    }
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
    if let Some(m) = mu {
        map.push(("mu", m.into()));
    }
    map
}

const REFERENCE_VARIANTS: [&str; 6] = [
    "classical",
    "proposed",
    "no_foe",
    "constant_depth",
    "no_compensation",
    "ideal",
];

#[test]
fn not_tuned_to_r1_other_scenarios_match_the_independent_reference() {
    // The same pipeline with every named param changed, against the stored traces of
    // scripts/r1_reference.py: a numpy loop written from equations.md §9 and scenarios.md, sharing
    // no code with servoflow (it reproduces traces_r1 to their 9 stored digits and the R1o table).
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/r1_scenarios");
    // The largest deviation per variant (printed with --nocapture; docs/testing.md quotes them).
    let mut worst: std::collections::BTreeMap<&str, (f64, String)> = Default::default();
    let mut keep = |v: &'static str, w: (f64, String)| {
        let e = worst.entry(v).or_insert((0.0, String::new()));
        if w.0 > e.0 {
            *e = w;
        }
    };
    for (id, sets) in stored_scenarios() {
        let sets: Vec<(&str, &str)> = sets.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect();
        for variant in REFERENCE_VARIANTS {
            let (sim, _) = run_r1(variant, &sets);
            let path = dir.join(format!("{id}_{variant}.csv"));
            keep(
                variant,
                compare_with_trace(&sim, &path, variant, ref_tol(variant)),
            );
        }
        // `proposed` with the other z-estimators of §6 (c), (d), where the reference has them.
        for (method, v) in [
            ("line_ls", "proposed_line_ls"),
            ("divergence", "proposed_divergence"),
        ] {
            let path = dir.join(format!("{id}_proposed_{method}.csv"));
            if path.exists() {
                let mut with = sets.clone();
                with.push(("foe_method", method));
                let (sim, _) = run_r1("proposed", &with);
                keep(
                    v,
                    compare_with_trace(&sim, &path, "proposed", ref_tol("proposed")),
                );
            }
        }
    }
    assert!(dir.join("s1_proposed_divergence.csv").exists());
    for (v, (d, at)) in &worst {
        eprintln!("{v}: largest deviation from the reference {d:e} relative ({at})");
    }
}

#[test]
fn the_fused_bench_loop_matches_the_independent_reference() {
    // servoflow::fused (the baseline of `servoflow bench`) computes the same scheme as the
    // pipeline: its ‖e‖ and Ẑ against the stored reference traces of R1 scenario s1.
    use nalgebra::Vector3;
    use servoflow::fused::{run, FusedConfig, FusedTrace};
    use servoflow_plant::trajectory::Trajectory;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/r1_scenarios");
    let (id, sets) = stored_scenarios().remove(0);
    let get = |k: &str| sets.iter().find(|(n, _)| n == k).unwrap().1.clone();
    let num = |k: &str| get(k).parse::<f64>().unwrap();
    let vec3 = |k: &str| {
        let v: Vec<f64> = get(k)
            .trim_matches(|c| c == '[' || c == ']')
            .split(',')
            .map(|x| x.trim().parse().unwrap())
            .collect();
        Vector3::new(v[0], v[1], v[2])
    };
    for (variant, proposed) in [("proposed", true), ("classical", false)] {
        let cfg = FusedConfig {
            focal_px: num("focal_px"),
            dt: num("dt"),
            ticks: (num("duration") / num("dt")).round() as usize,
            depth_guess: num("depth_guess"),
            trajectory: Trajectory::Sinusoid {
                offset: vec3("target_offset"),
                amplitude: vec3("target_amplitude"),
                omega: vec3("target_omega"),
                phase: vec3("target_phase"),
            },
            h: num("dob_bandwidth"),
            proposed,
            ..FusedConfig::r1()
        };
        let mut tr = FusedTrace::default();
        run(&cfg, &mut tr);
        let (header, rows) = read_trace(&dir.join(format!("{id}_{variant}.csv")));
        let col = |name: &str| {
            let j = header.iter().position(|h| h == name).unwrap();
            rows.iter().map(|r| r[j]).collect::<Vec<f64>>()
        };
        assert_column_matches(
            &format!("fused {id} {variant} e_norm"),
            &tr.error_norm,
            &col("e_norm"),
            ref_tol("proposed"),
        );
        assert_column_matches(
            &format!("fused {id} {variant} Z_hat"),
            &tr.depth_estimate,
            &col("Z_hat"),
            ref_tol("proposed"),
        );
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
