//! Block options whose effect shows at pipeline level, and the check that keeps the "Options
//! coverage" table of docs/testing.md complete: every parameter (and every non-default choice
//! value) of every registered block type has a row, and every test a row names exists.

use std::collections::BTreeSet;
use std::path::Path;

use serde_json::Value;
use servoflow::core::diag::Source;
use servoflow::core::params::ParamKind;
use servoflow::core::{load_model_from_source, LoadOptions, Simulation};
use servoflow::run::run_model;

fn run(name: &str, text: &str, variant: Option<&str>) -> (Simulation, Value) {
    let opts = LoadOptions {
        variant: variant.map(str::to_string),
        ..Default::default()
    };
    let model = load_model_from_source(&Source::new(name, text), &opts, &servoflow::registry())
        .unwrap_or_else(|d| panic!("{d}"));
    let out = run_model(model, None, &mut |_, _| {}).expect("runs");
    assert!(out.error.is_none(), "{:?}", out.error);
    (out.sim, out.summary)
}

fn column(sim: &Simulation, name: &str) -> Vec<f64> {
    let cols = sim.columns();
    let i = cols
        .iter()
        .position(|c| c == name)
        .unwrap_or_else(|| panic!("no column {name} in {cols:?}"));
    sim.data().chunks(cols.len()).map(|r| r[i]).collect()
}

fn event_count(s: &Value, name: &str) -> u64 {
    s["events"][name].as_u64().unwrap_or(0)
}

/// A camera driven at 0.5 m/s along +z towards a target card (half-size `half`, 2 mm thick) at
/// z = 1 m, the camera `x` m to the side.
fn approach(physics: &str, radius: f64, half: f64, x: f64) -> (Simulation, Value) {
    let text = format!(
        r#"
[run]
dt = 0.01
duration = 3.0
[blocks.drive]
type = "constant"
value = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]
[blocks.plant]
type = "kinematic_plant"
offset = [0.0, 0.0, 1.0]
camera_position = [{x}, 0.0, 0.0]
physics = "{physics}"
camera_radius = {radius}
target_half_size = {half}
[[wire]]
from = "drive.out"
to = "plant.twist"
"#
    );
    run("approach.toml", &text, None)
}

#[test]
fn physics_step_counts_the_ticks_the_camera_ball_intersects_the_card() {
    // The camera centre after update k is at z = 0.005 (k + 1); the ball (radius r) meets the
    // card (|z − 1| ≤ 0.002) while |z − 1| ≤ r + 0.002: for r = 0.03, z ∈ [0.968, 1.032], i.e.
    // k + 1 = 194…206, 13 ticks; for r = 0.06, z ∈ [0.938, 1.062], 188…212, 25 ticks.
    for (radius, want) in [(0.03, 13), (0.06, 25)] {
        let (sim, s) = approach("step", radius, 0.1, 0.0);
        assert_eq!(
            event_count(&s, "plant.camera_target_contact"),
            want,
            "camera_radius {radius}: {}",
            s["events"]
        );
        // The kinematics are the same with either physics mode.
        let (sim0, s0) = approach("pose_update", radius, 0.1, 0.0);
        assert_eq!(event_count(&s0, "plant.camera_target_contact"), 0);
        assert_eq!(column(&sim, "plant.depth"), column(&sim0, "plant.depth"));
    }
    // 15 cm to the side: outside a 10 cm half-size card by 5 cm > r, inside a 20 cm one.
    let (_, s) = approach("step", 0.03, 0.1, 0.15);
    assert_eq!(event_count(&s, "plant.camera_target_contact"), 0);
    let (_, s) = approach("step", 0.03, 0.2, 0.15);
    assert_eq!(event_count(&s, "plant.camera_target_contact"), 13);
}

fn r1_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/r1.toml"))
        .expect("pipelines/r1.toml")
}

#[test]
fn matched_filter_line_search_in_r1_bounds_the_vz_error() {
    // equations.md §14: "Noise-free matched-filter line search: v_z error 0.012 m/s (about 10 % of
    // samples are rejected)"; no z-estimate at all (no_foe, case c) gives .0549 m/s. (The §14
    // v̂_P error columns are not reproduced by a plain RMS over all samples — the independent
    // reference gives .0096/.0121/.0031 for case b against .0066/.0098/.0030 — so they are not
    // compared here.) servoflow's line search (its kernel is not fixed by the spec,
    // §6a) measures 0.0033 m/s: the test asserts it is no worse than the spec's 0.012 (half a unit
    // of its last digit), that it differs from the homogeneous LS (the option takes effect) and
    // that the FOE is rejected on some samples (it lies beyond the window or near the ray).
    let text = r1_text()
        + "\n[variants.mf_line]\n[variants.mf_line.blocks.fusion]\nmethod = \"matched_filter_line\"\n";
    let rms_vz = |sim: &Simulation| {
        let (a, b) = (
            column(sim, "fusion.velocity[2]"),
            column(sim, "plant.target_velocity[2]"),
        );
        (a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    let (sim, s) = run("r1.toml", &text, Some("mf_line"));
    let e_mf = rms_vz(&sim);
    let rejected =
        event_count(&s, "fusion.foe_outside_window") + event_count(&s, "fusion.foe_at_target");
    eprintln!("matched-filter line: v_z error {e_mf} m/s, {rejected} samples rejected");
    assert!(e_mf <= 0.0125, "matched-filter line v_z error {e_mf}");
    assert!(rejected > 0, "{}", s["events"]);
    let (sim, _) = run("r1.toml", &r1_text(), Some("proposed"));
    let e_h = rms_vz(&sim);
    assert!((e_mf - e_h).abs() > 1e-5, "{e_mf} vs {e_h}");
}

/// The rows of the "Options coverage" table: (block, param or `param = "value"`, tests).
fn coverage_rows() -> Vec<(String, String, Vec<String>)> {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/testing.md"))
            .expect("docs/testing.md");
    let start = text
        .find("\n## Options coverage")
        .expect("an Options coverage section");
    let section = &text[start + 1..];
    let end = section[3..].find("\n## ").map_or(section.len(), |i| i + 3);
    let mut rows = Vec::new();
    for line in section[..end].lines() {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        if cells.len() != 3 || !cells[0].starts_with('`') {
            continue;
        }
        let unquote = |s: &str| s.trim_matches('`').to_string();
        let tests = cells[2]
            .split(", ")
            .filter(|t| t.starts_with('`'))
            .map(unquote)
            .collect();
        rows.push((unquote(cells[0]), cells[1].replace('`', ""), tests));
    }
    rows
}

#[test]
fn every_block_option_is_in_the_options_coverage_table() {
    let rows = coverage_rows();
    let listed: BTreeSet<(String, String)> = rows
        .iter()
        .map(|(b, p, _)| (b.clone(), p.clone()))
        .collect();
    let mut missing = Vec::new();
    for t in servoflow::registry().types() {
        for p in &t.params {
            let mut keys = vec![p.name.to_string()];
            if let ParamKind::Choice(values) = &p.kind {
                let default = p
                    .default
                    .as_ref()
                    .and_then(|d| d.as_str().map(str::to_string));
                for v in values {
                    if Some(v.to_string()) != default {
                        keys.push(format!("{} = \"{v}\"", p.name));
                    }
                }
            }
            for k in keys {
                if !listed.contains(&(t.name.to_string(), k.clone())) {
                    missing.push(format!("{} {k}", t.name));
                }
            }
        }
    }
    assert!(
        missing.is_empty(),
        "docs/testing.md, Options coverage: no row for {} option(s):\n{}",
        missing.len(),
        missing.join("\n")
    );
    // Every test a row names exists: `path/to/file.rs::name` has a `fn name(` in that file.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (block, param, tests) in &rows {
        for t in tests {
            let (file, name) = t
                .rsplit_once("::")
                .unwrap_or_else(|| panic!("{block} {param}: `{t}` is not FILE::TEST"));
            let src = std::fs::read_to_string(root.join(file))
                .unwrap_or_else(|e| panic!("{block} {param}: {file}: {e}"));
            assert!(
                src.contains(&format!("fn {name}(")),
                "{block} {param}: no test `{name}` in {file}"
            );
        }
    }
}
