//! The N-point moving-target scheme (multipoint.md §4–§5) against an independent numpy
//! implementation of the spec (`scripts/multipoint_reference.py`, stored traces in
//! tests/data/multipoint/; Python is not needed here). pipelines/four_points.toml runs every
//! variant of §5 with the scenario's `--set` params and is compared sample by sample: the error
//! components, the applied twist, the camera pose, the depths the law uses and v̂_P.
//!
//! Scenarios (the script's header has them in full; other params are the file's defaults):
//! `sin4` the 4-point square from ViSP's tutorial pose, sinusoidal target, 15 s; `five` 5 points
//! (non-coplanar), another pose, constant velocity plus a sinusoid, 15 s; `sat4` the sinusoid
//! from a far pose with k = 1.5 (the twist saturates at first), 10 s; `sin4_mean` `sin4` with
//! `interaction = "mean"`.
//!
//! Tolerance convention (equations.md §11): |a − b| ≤ tol · max(|b|, RMS of that column).
//! Both sides evaluate the same formulas in a different order (SVD pseudo-inverses from different
//! libraries, another SE(3) exponential), so they differ by rounding only; the measured worst
//! deviations are printed by each test (run with `--nocapture`): 4.4e-13 relative (`five_ideal`)
//! and 2.4e-12 px (`sat4_ideal`), 1.5e-13 for every case without `ideal`. (Before servoflow-plant's
//! SE(3) exponential computed its coefficients without cancellation, 2869440, its direct form
//! (1 − cos θ)/θ² lost digits at small ‖ω‖dt and the worst was 5.5e-11 and 3.2e-10 px.)

use servoflow::core::Simulation;

use super::four_points::{column, four_points_toml, run_text, theta_u, trace_in};

const D: f64 = std::f64::consts::PI / 180.0;
const SQUARE: &str = "[[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]";
const FIVE: &str =
    "[[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0], [0.03, 0.02, -0.12]]";

/// Bound for `ideal` and `classical*` (relative, convention above). The acceptance is 0.01 px
/// (also asserted); the rounding-only difference (worst 4.4e-13) supports this much tighter bound.
const TOL_PLAIN: f64 = 1e-9;
/// Bound for the estimator variants (acceptance: 1 %; worst measured 1.5e-13): the observers and
/// the DOB are contracting, so rounding does not grow and the same bound holds.
const TOL_ESTIMATORS: f64 = 1e-9;

/// One scenario: trace prefix, number of points, `--set` params, variants with a trace.
struct Scenario {
    name: &'static str,
    n: usize,
    sets: Vec<(String, String)>,
    variants: &'static [&'static str],
}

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

fn sets(pairs: &[(&str, String)]) -> Vec<(String, String)> {
    pairs
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect()
}

fn sinusoid() -> Vec<(&'static str, String)> {
    vec![
        ("target_amplitude", "[0.10, 0.05, 0.05]".into()),
        ("target_omega", "[1.0, 1.5, 0.7]".into()),
        ("target_phase", "[0.0, 1.5707963267948966, 0.3]".into()),
    ]
}

fn scenarios() -> Vec<Scenario> {
    const ALL: &[&str] = &[
        "classical_true",
        "classical",
        "ideal",
        "proposed",
        "constant_depth",
        "no_compensation",
    ];
    let tut = pose([0.15, -0.1, 1.0], [10.0, -10.0, 50.0]);
    let mut sin4 = sinusoid();
    sin4.extend([
        ("points", SQUARE.to_string()),
        ("initial_pose", tut),
        ("duration", "15.0".into()),
    ]);
    let five = vec![
        ("points", FIVE.to_string()),
        (
            "initial_pose",
            pose([-0.1, 0.05, 1.2], [-15.0, 20.0, -30.0]),
        ),
        ("duration", "15.0".into()),
        ("target_velocity", "[0.02, -0.01, 0.01]".into()),
        ("target_amplitude", "[0.05, 0.08, 0.06]".into()),
        ("target_omega", "[0.8, 1.2, 0.5]".into()),
        ("target_phase", "[0.2, 0.0, 1.0]".into()),
    ];
    let mut sat4 = sinusoid();
    sat4.extend([
        ("initial_pose", pose([0.5, -0.4, 2.0], [20.0, -25.0, 70.0])),
        ("ibvs_gain", "1.5".into()),
        ("duration", "10.0".into()),
    ]);
    let mut mean = sin4.clone();
    mean.push(("interaction", "\"mean\"".into()));
    vec![
        Scenario {
            name: "sin4",
            n: 4,
            sets: sets(&sin4),
            variants: ALL,
        },
        Scenario {
            name: "five",
            n: 5,
            sets: sets(&five),
            variants: ALL,
        },
        Scenario {
            name: "sat4",
            n: 4,
            sets: sets(&sat4),
            variants: &["ideal", "proposed", "no_compensation"],
        },
        Scenario {
            name: "sin4_mean",
            n: 4,
            sets: sets(&mean),
            variants: &["classical", "proposed"],
        },
    ]
}

/// Runs pipelines/four_points.toml, recording every port (the estimators' outputs too).
fn run(variant: &str, sets: &[(String, String)]) -> Simulation {
    let text: String = four_points_toml()
        .lines()
        .map(|l| {
            if l.starts_with("signals = [") {
                "signals = \"all\""
            } else {
                l
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    run_text(&text, variant, sets)
}

/// A stored reference trace of `scripts/multipoint_reference.py`: header and rows.
fn trace(file: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    trace_in("tests/data/multipoint", file)
}

/// The servoflow columns matching the trace's, for one variant: (trace column, values).
fn servoflow_columns(sim: &Simulation, variant: &str, n: usize) -> Vec<(String, Vec<f64>)> {
    let mut out = vec![];
    for i in 0..n {
        for (a, c) in ["u", "v"].iter().enumerate() {
            out.push((
                format!("e{i}{c}"),
                column(sim, &format!("law.error[{}]", 2 * i + a)),
            ));
        }
    }
    let depth = match variant {
        "classical_true" | "ideal" => "camera.depth",
        "classical" | "constant_depth" => "zbar.depth",
        _ => "depth.depth",
    };
    for i in 0..n {
        out.push((format!("zhat{i}"), column(sim, &format!("{depth}[{i}]"))));
    }
    let vhat = match variant {
        "ideal" => Some("plant.target_velocity"),
        "proposed" | "constant_depth" | "no_compensation" => Some("dob.velocity"),
        _ => None,
    };
    for (i, c) in ["x", "y", "z"].iter().enumerate() {
        if let Some(v) = vhat {
            out.push((format!("vhat_{c}"), column(sim, &format!("{v}[{i}]"))));
        }
        out.push((
            format!("vP_{c}"),
            column(sim, &format!("plant.target_velocity[{i}]")),
        ));
    }
    for i in 0..6 {
        out.push((
            format!("nu{i}"),
            column(sim, &format!("saturation.out[{i}]")),
        ));
    }
    out.push(("sat_scale".into(), column(sim, "saturation.scale")));
    let pose: Vec<Vec<f64>> = (0..7)
        .map(|i| column(sim, &format!("plant.camera_pose[{i}]")))
        .collect();
    for (i, c) in ["cam_tx", "cam_ty", "cam_tz"].iter().enumerate() {
        out.push((c.to_string(), pose[i].clone()));
    }
    let tu: Vec<[f64; 3]> = (0..pose[0].len())
        .map(|k| theta_u([pose[3][k], pose[4][k], pose[5][k], pose[6][k]]))
        .collect();
    for (i, c) in ["cam_tux", "cam_tuy", "cam_tuz"].iter().enumerate() {
        out.push((c.to_string(), tu.iter().map(|r| r[i]).collect()));
    }
    out
}

/// Runs one scenario × variant and returns (worst relative deviation and its column, worst
/// absolute error-component deviation in px).
fn compare(sc: &Scenario, variant: &str) -> (f64, String, f64) {
    let file = format!("{}_{variant}.csv", sc.name);
    let (head, rows) = trace(&file);
    let sim = run(variant, &sc.sets);
    let mine = servoflow_columns(&sim, variant, sc.n);
    let (mut worst, mut at, mut worst_px) = (0.0f64, String::new(), 0.0f64);
    for (name, got) in &mine {
        let c = head
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("{file}: no column {name}"));
        let want: Vec<f64> = rows.iter().map(|r| r[c]).collect();
        assert_eq!(got.len(), want.len(), "{file}: samples");
        let rms = (want.iter().map(|x| x * x).sum::<f64>() / want.len() as f64).sqrt();
        for (k, (a, b)) in got.iter().zip(&want).enumerate() {
            let dev = (a - b).abs();
            let rel = dev / b.abs().max(rms).max(1e-300);
            assert!(rel.is_finite(), "{file} row {k} {name}: {a} vs {b}");
            if rel > worst {
                (worst, at) = (rel, format!("{name} row {k}"));
            }
            if name.starts_with('e') {
                worst_px = worst_px.max(dev);
            }
        }
    }
    (worst, at, worst_px)
}

fn check(plain: bool, tol: f64) {
    for sc in scenarios() {
        for &v in sc.variants {
            let is_plain = matches!(v, "ideal" | "classical" | "classical_true");
            if is_plain != plain {
                continue;
            }
            let (worst, at, px) = compare(&sc, v);
            eprintln!(
                "{}_{v}: worst {worst:.2e} relative ({at}), worst error component {px:.2e} px",
                sc.name
            );
            assert!(px < 0.01, "{}_{v}: error deviation {px} px", sc.name);
            assert!(worst < tol, "{}_{v}: {worst:e} at {at}", sc.name);
        }
    }
}

#[test]
fn ideal_and_classical_match_the_reference() {
    check(true, TOL_PLAIN);
}

#[test]
fn estimator_variants_match_the_reference() {
    check(false, TOL_ESTIMATORS);
}
