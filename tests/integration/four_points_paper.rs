//! The 4-point task on rendered images (`pipelines/four_points_paper.toml`) against its geometric
//! twin (`pipelines/four_points.toml`): the tracked dots against the true projections, and the
//! proposed scheme's mean error within 1.3× of the geometric one (docs/four-points.md).

use std::path::Path;

use serde_json::Value;
use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};
use servoflow::run::run_model;

/// Runs `pipelines/FILE` under `variant` with the `--set` pairs `sets`: the simulation (its
/// recorded columns) and the summary. Shared with `paper.rs`.
pub(super) fn run(file: &str, variant: &str, sets: &[(&str, &str)]) -> (Simulation, Value) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("pipelines")
        .join(file);
    let text = std::fs::read_to_string(&path).expect("pipeline file");
    let opts = LoadOptions {
        variant: Some(variant.to_string()),
        sets: sets
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        seed: None,
    };
    let model = load_model_from_source(&Source::new(file, text), &opts, &servoflow::registry())
        .unwrap_or_else(|d| panic!("{d}"));
    let out = run_model(model, None, &mut |_, _| {}).expect("runs");
    assert!(out.error.is_none(), "{:?}", out.error);
    (out.sim, out.summary)
}

/// The recorded column `name`, one value a tick.
pub(super) fn column(sim: &Simulation, name: &str) -> Vec<f64> {
    let cols = sim.columns();
    let i = cols
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    sim.data().chunks(cols.len()).map(|r| r[i]).collect()
}

/// The summary's mean image error (px), from the preset's `error_norm_px` (paper.toml, r1.toml).
pub(super) fn mean_err(s: &Value) -> f64 {
    s["error_norm_px"]["mean"].as_f64().unwrap()
}

/// The mean image error (px) of a pipeline that declares `[metrics.error]` (four_points*.toml).
fn fp_mean_err(s: &Value) -> f64 {
    s["metrics"]["error"]["mean"].as_f64().unwrap()
}

/// The columns of one tracked dot: visibility, tracked u and v, true u and v.
pub(super) type DotColumns = [String; 5];

/// The columns of the dots `0..n` of a tracker of several dots.
fn dots(n: usize) -> Vec<DotColumns> {
    (0..n)
        .map(|i| {
            [
                format!("tracker.visible[{i}]"),
                format!("tracker.feature[{}]", 2 * i),
                format!("tracker.feature[{}]", 2 * i + 1),
                format!("camera.feature_true[{}]", 2 * i),
                format!("camera.feature_true[{}]", 2 * i + 1),
            ]
        })
        .collect()
}

/// RMS distance (px) between each tracked dot and its own true projection over the ticks where
/// it is visible and `mask` holds, and the count of those dot-ticks.
pub(super) fn dot_rms(
    sim: &Simulation,
    dots: &[DotColumns],
    mask: impl Fn(usize) -> bool,
) -> (f64, usize) {
    let (mut s, mut n) = (0.0, 0);
    for [vis, fu, fv, tu, tv] in dots {
        let vis = column(sim, vis);
        let (fu, fv) = (column(sim, fu), column(sim, fv));
        let (tu, tv) = (column(sim, tu), column(sim, tv));
        for k in 0..vis.len() {
            if vis[k] > 0.5 && mask(k) {
                s += (fu[k] - tu[k]).powi(2) + (fv[k] - tv[k]).powi(2);
                n += 1;
            }
        }
    }
    ((s / n.max(1) as f64).sqrt(), n)
}

#[test]
fn four_points_paper_tracks_every_dot_and_matches_its_geometric_twin() {
    // The tutorial's task (static target) and a moving target (multipoint.md §5).
    let moving = [
        ("target_amplitude", "[0.05, 0.04, 0.03]"),
        ("target_omega", "[1.0, 1.3, 0.7]"),
    ];
    for (name, sets) in [("tutorial", &[][..]), ("moving", &moving[..])] {
        let (sim, img) = run("four_points_paper.toml", "proposed", sets);
        let (_, geo) = run("four_points.toml", "proposed", sets);
        let (rms, n) = dot_rms(&sim, &dots(4), |_| true);
        let (mi, mg) = (fp_mean_err(&img), fp_mean_err(&geo));
        eprintln!(
            "{name}: proposed mean {mi:.4} px on images, {mg:.4} px geometric ({:.3}×); dot RMS {rms:.4} px over {n} dot-frames",
            mi / mg
        );
        assert_eq!(
            n,
            4 * sim.data().len() / sim.columns().len(),
            "every dot tracked"
        );
        assert_eq!(img["events"]["tracker.dot_lost"], 0);
        assert!(rms <= 0.1, "{name}: dot RMS {rms} px");
        assert!(mi <= 1.3 * mg, "{name}: {mi} vs geometric {mg}");
    }
}

#[test]
fn four_points_paper_classical_true_matches_the_tutorial_trace_shape() {
    // ViSP's law with true depths: on images the final error stays within 0.2 px of the
    // geometric one (18.40 px at row 149, multipoint.md §3).
    let (_, img) = run("four_points_paper.toml", "classical_true", &[]);
    let (_, geo) = run("four_points.toml", "classical_true", &[]);
    let (fi, fg) = (
        img["metrics"]["error"]["final"].as_f64().unwrap(),
        geo["metrics"]["error"]["final"].as_f64().unwrap(),
    );
    eprintln!("classical_true final error: {fi:.4} px on images, {fg:.4} px geometric");
    assert!((fi - fg).abs() <= 0.2, "{fi} vs {fg}");
}

#[test]
fn four_points_paper_loses_and_reacquires_an_occluded_dot() {
    let sets = [("occlusion", "[2.0, 2.4]"), ("occluded_points", "[1]")];
    let (sim, s) = run("four_points_paper.toml", "proposed", &sets);
    let lost = s["events"]["tracker.dot_lost"].as_u64().unwrap();
    eprintln!(
        "occluded dot 1: dot_lost {lost}, reacquired {}, mean {:.4} px",
        s["events"]["tracker.dot_reacquired"],
        fp_mean_err(&s)
    );
    assert!(
        (10..=11).contains(&lost),
        "lost {lost} frames (0.4 s at 25 Hz)"
    );
    assert_eq!(s["events"]["tracker.dot_reacquired"], 1);
    let (rms, _) = dot_rms(&sim, &dots(4), |_| true);
    assert!(rms <= 0.1, "identities kept: dot RMS {rms} px");
    assert_eq!(s["completed"], true);
}
