//! N-point IBVS (multipoint.md) against ViSP 3.5: every reference trace of tests/data/visp/
//! (free camera: the tutorial, other poses, desired/mean, saturated runs, 5 non-coplanar points,
//! moving targets plain and with ideal compensation) reproduced sample by sample by
//! pipelines/four_points.toml — error (features), camera pose — to 1e-6 relative; and the
//! feature-trajectory figure of an N-point run.

use std::path::Path;

use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};
use servoflow::run::run_model;

const D: f64 = std::f64::consts::PI / 180.0;
const FIVE: &str =
    "[[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [0.03, 0.02, -0.12]]";
const SIN: [(&str, &str); 3] = [
    ("target_amplitude", "[0.10, 0.05, 0.05]"),
    ("target_omega", "[1.0, 1.5, 0.7]"),
    ("target_phase", "[0.0, 1.5707963267948966, 0.3]"),
];

fn pose(t: [f64; 3], deg: [f64; 3]) -> String {
    format!(
        "[{}, {}, {}, {}, {}, {}]",
        t[0],
        t[1],
        t[2],
        deg[0] * D,
        deg[1] * D,
        deg[2] * D
    )
}

fn run(variant: &str, sets: &[(String, String)]) -> Simulation {
    run_text(&four_points_toml(), variant, sets)
}

/// The text of pipelines/four_points.toml.
pub(crate) fn four_points_toml() -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/four_points.toml");
    std::fs::read_to_string(&path).expect("pipelines/four_points.toml")
}

/// Loads `text` (a version of pipelines/four_points.toml) with `variant` and `sets`, and runs it.
pub(crate) fn run_text(text: &str, variant: &str, sets: &[(String, String)]) -> Simulation {
    let opts = LoadOptions {
        variant: Some(variant.to_string()),
        sets: sets.to_vec(),
        seed: None,
    };
    let model = load_model_from_source(
        &Source::new("four_points.toml", text),
        &opts,
        &servoflow::registry(),
    )
    .unwrap_or_else(|d| panic!("{d}"));
    let out = run_model(model, None, &mut |_, _| {}).expect("runs");
    assert!(out.error.is_none(), "{:?}", out.error);
    out.sim
}

/// The recorded column `name`, one value a tick.
pub(super) fn column(sim: &Simulation, name: &str) -> Vec<f64> {
    let cols = sim.columns();
    let i = cols
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {cols:?}"));
    sim.data().chunks(cols.len()).map(|r| r[i]).collect()
}

/// A ViSP trace: header and rows.
fn trace(file: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    trace_in("tests/data/visp", file)
}

/// A stored CSV trace under `dir` (relative to the repository): header and rows.
pub(super) fn trace_in(dir: &str, file: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir).join(file);
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut lines = text.lines();
    let head: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (head, rows)
}

/// θu of the quaternion (w, x, y, z).
pub(super) fn theta_u(q: [f64; 4]) -> [f64; 3] {
    let (w, v) = (q[0], [q[1], q[2], q[3]]);
    let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if s == 0.0 {
        return [0.0; 3];
    }
    let sign = if w < 0.0 { -1.0 } else { 1.0 };
    let angle = 2.0 * (s).atan2(w * sign);
    [
        sign * v[0] / s * angle,
        sign * v[1] / s * angle,
        sign * v[2] / s * angle,
    ]
}

/// Runs one case and compares it with its trace row by row: every error component (px) to 1e-6
/// of that row's ‖e‖, the camera translation and θu to 1e-6 (of 1 m / 1 rad, or their size).
fn check(file: &str, variant: &str, n_points: usize, sets: &[(&str, String)]) {
    let (head, rows) = trace(file);
    let mut s: Vec<(String, String)> = sets
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    s.push(("duration".into(), format!("{}", rows.len() as f64 * 0.04)));
    let sim = run(variant, &s);
    let col = |n: &str| {
        head.iter()
            .position(|h| h == n)
            .unwrap_or_else(|| panic!("{file}: {n}"))
    };
    let err: Vec<Vec<f64>> = (0..2 * n_points)
        .map(|i| column(&sim, &format!("law.error[{i}]")))
        .collect();
    let pose: Vec<Vec<f64>> = (0..7)
        .map(|i| column(&sim, &format!("plant.camera_pose[{i}]")))
        .collect();
    assert_eq!(err[0].len(), rows.len(), "{file}: samples");
    let mut worst: f64 = 0.0;
    for (k, row) in rows.iter().enumerate() {
        let norm = row[col("err_norm_px")];
        for i in 0..n_points {
            for (a, name) in ["ex", "ey"].iter().enumerate() {
                // servoflow's e = f_d − f = −800 (s − s*).
                let want = -row[col(&format!("{name}{i}_px"))];
                let got = err[2 * i + a][k];
                let rel = (got - want).abs() / norm;
                worst = worst.max(rel);
                assert!(
                    rel < 1e-6,
                    "{file} row {k} e{name}{i}: {got} vs {want} (rel {rel:e})"
                );
            }
        }
        let t = [pose[0][k], pose[1][k], pose[2][k]];
        let tu = theta_u([pose[3][k], pose[4][k], pose[5][k], pose[6][k]]);
        for (a, n) in ["cam_tx", "cam_ty", "cam_tz"].iter().enumerate() {
            let want = row[col(n)];
            assert!(
                (t[a] - want).abs() < 1e-6 * want.abs().max(1.0),
                "{file} row {k} {n}: {} vs {want}",
                t[a]
            );
        }
        for (a, n) in ["cam_tux", "cam_tuy", "cam_tuz"].iter().enumerate() {
            let want = row[col(n)];
            assert!(
                (tu[a] - want).abs() < 1e-6 * want.abs().max(1.0),
                "{file} row {k} {n}: {} vs {want}",
                tu[a]
            );
        }
    }
    eprintln!("{file}: worst relative error deviation {worst:.2e}");
}

fn tut() -> (String, String) {
    (
        pose([0.15, -0.1, 1.0], [10.0, -10.0, 50.0]),
        pose([0.0, 0.0, 0.75], [0.0; 3]),
    )
}

#[test]
fn tutorial_norms_match_the_spec() {
    for (interaction, want) in [("current", 18.40), ("desired", 27.81), ("mean", 23.41)] {
        let sim = run(
            "classical_true",
            &[("interaction".into(), format!("\"{interaction}\""))],
        );
        let n: Vec<f64> = {
            let e: Vec<Vec<f64>> = (0..8)
                .map(|i| column(&sim, &format!("law.error[{i}]")))
                .collect();
            (0..e[0].len())
                .map(|k| e.iter().map(|c| c[k] * c[k]).sum::<f64>().sqrt())
                .collect()
        };
        assert_eq!(n.len(), 150);
        assert!((n[0] - 375.3).abs() < 0.05, "{interaction}: row 0 {}", n[0]);
        assert!(
            (n[149] - want).abs() < 0.005,
            "{interaction}: row 149 {}",
            n[149]
        );
    }
}

#[test]
fn static_cases_match_visp() {
    let (p0, pd) = tut();
    let cases: [(&str, String, String, f64); 5] = [
        ("tut", p0, pd.clone(), 0.5),
        (
            "fp_poseA",
            pose([-0.1, 0.05, 1.2], [-15.0, 20.0, -30.0]),
            pd.clone(),
            0.5,
        ),
        (
            "fp_poseB",
            pose([0.05, 0.1, 0.6], [5.0, 15.0, 90.0]),
            pose([0.02, -0.01, 0.5], [0.0, 0.0, 10.0]),
            0.8,
        ),
        (
            "fp_poseC",
            pose([-0.15, -0.1, 1.3], [20.0, -10.0, -70.0]),
            pd.clone(),
            0.5,
        ),
        (
            "fp_sat",
            pose([0.5, -0.4, 2.0], [20.0, -25.0, 70.0]),
            pd,
            1.5,
        ),
    ];
    for (name, p0, pd, gain) in cases {
        for interaction in ["current", "desired", "mean"] {
            let file = format!("{name}_{interaction}.csv");
            if !Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/visp")
                .join(&file)
                .exists()
            {
                continue;
            }
            let sets = [
                ("initial_pose", p0.clone()),
                ("desired_pose", pd.clone()),
                ("ibvs_gain", gain.to_string()),
                ("interaction", format!("\"{interaction}\"")),
            ];
            check(&file, "classical_true", 4, &sets);
        }
    }
}

#[test]
fn five_non_coplanar_points_match_visp() {
    for interaction in ["current", "desired", "mean"] {
        let sets = [
            ("points", FIVE.to_string()),
            ("interaction", format!("\"{interaction}\"")),
        ];
        check(
            &format!("fp5_{interaction}.csv"),
            "classical_true",
            5,
            &sets,
        );
    }
}

#[test]
fn moving_targets_match_visp_plain_and_ideal() {
    let sat0 = pose([0.5, -0.4, 2.0], [20.0, -25.0, 70.0]);
    for variant in ["classical_true", "ideal"] {
        check(
            &format!("fp_cv_{variant}.csv"),
            variant,
            4,
            &[("target_velocity", "[0.05, -0.03, 0.02]".to_string())],
        );
        let sin: Vec<(&str, String)> = SIN.iter().map(|(k, v)| (*k, v.to_string())).collect();
        check(&format!("fp_sin_{variant}.csv"), variant, 4, &sin);
        let mut five = sin.clone();
        five.push(("points", FIVE.to_string()));
        check(&format!("fp5_sin_{variant}.csv"), variant, 5, &five);
    }
    let mut sat: Vec<(&str, String)> = SIN.iter().map(|(k, v)| (*k, v.to_string())).collect();
    sat.push(("initial_pose", sat0));
    sat.push(("ibvs_gain", "1.5".into()));
    check("fp_sin_sat_ideal.csv", "ideal", 4, &sat);
}

/// `servoflow run` of an N-point pipeline draws `features.png` (the feature trajectories in the
/// image, src/plot/features.rs) and `paths.png`; a one-point pipeline draws no `features.png`.
#[test]
fn an_n_point_run_draws_its_feature_trajectories() {
    let run = |file: &str, tag: &str| {
        let out = std::env::temp_dir().join(format!("servoflow-fp-{tag}-{}", std::process::id()));
        let status = std::process::Command::new(env!("CARGO_BIN_EXE_servoflow"))
            .args(["run", file, "--set", "duration=0.4", "--out"])
            .arg(&out)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("servoflow runs");
        assert!(
            status.status.success(),
            "{}",
            String::from_utf8_lossy(&status.stderr)
        );
        out
    };
    let out = run("pipelines/four_points.toml", "features");
    for png in ["features.png", "paths.png", "error_norm.png"] {
        let m = std::fs::metadata(out.join(png)).unwrap_or_else(|e| panic!("{png}: {e}"));
        assert!(m.len() > 10_000, "{png} is {} bytes", m.len());
    }
    let _ = std::fs::remove_dir_all(&out);
    let one = run("pipelines/r1.toml", "one-point");
    assert!(one.join("error_norm.png").exists());
    assert!(
        !one.join("features.png").exists(),
        "one point: no feature figure"
    );
    let _ = std::fs::remove_dir_all(&one);
}
