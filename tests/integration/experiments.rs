//! Experiments (issue 5): `ablate`, Monte Carlo seeds with `[distributions]`, sweeps, shards and
//! `merge`, the figures, and the bad-input catalog — run through the `servoflow` binary as a user
//! would, plus the distribution sampler in-process.

use std::path::{Path, PathBuf};

use servoflow::core::diag::Source;
use servoflow::core::pipeline::load_with_distributions;
use servoflow::core::LoadOptions;

use crate::common::{root, Out};

fn servoflow<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Out {
    crate::common::run(args)
}

/// A fresh scratch folder for one test (removed first if a previous run left it).
fn scratch(name: &str) -> PathBuf {
    crate::common::scratch("experiments", name)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Rows of a CSV as (header, rows of cells).
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let head = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    (
        head,
        lines
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect(),
    )
}

fn cell(head: &[String], row: &[String], col: &str) -> f64 {
    let i = head
        .iter()
        .position(|h| h == col)
        .unwrap_or_else(|| panic!("no column {col}"));
    row[i]
        .parse()
        .unwrap_or_else(|_| panic!("{col} = {}", row[i]))
}

#[track_caller]
fn near(got: f64, want: f64, rel: f64, what: &str) {
    assert!(
        ((got - want) / want).abs() <= rel,
        "{what}: got {got}, want {want} (±{}%)",
        rel * 100.0
    );
}

#[track_caller]
fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert!(
        bytes.len() > 20_000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
}

/// scenarios.md, "The DOB bandwidth sets the improvement": h = 1 → 25.12 px (−55 %), h = 5 →
/// −88 %; with k3 = 0 too, h = 1 → 28.31 px (−50 %). Also the sweep figure.
#[test]
fn dob_bandwidth_sweep_reproduces_the_improvement_curve() {
    let d = scratch("sweep");
    servoflow(&[
        "ablate",
        "pipelines/r1.toml",
        "--variants",
        "classical,proposed",
        "--sweep",
        "dob_bandwidth=1,5",
        "--out",
        &s(&d),
    ])
    .expect_code(0, "sweep");
    let (h, rows) = csv(&d.join("sweep.csv"));
    assert_eq!(
        &h[..6],
        [
            "variant",
            "dob_bandwidth",
            "samples",
            "error_max_px",
            "error_mean_px",
            "error_rms_px"
        ]
    );
    assert_eq!(rows.len(), 4);
    let row = |v: &str, k: &str| {
        rows.iter()
            .find(|r| r[0] == v && r[1] == k)
            .unwrap()
            .clone()
    };
    near(
        cell(&h, &row("classical", "1"), "error_mean_px"),
        56.1738,
        1e-4,
        "classical",
    );
    near(
        cell(&h, &row("proposed", "1"), "error_mean_px"),
        25.12,
        0.01,
        "h = 1 mean",
    );
    near(
        cell(&h, &row("proposed", "1"), "error_mean_change_pct"),
        -55.0,
        0.01,
        "h = 1 change",
    );
    near(
        cell(&h, &row("proposed", "5"), "error_mean_px"),
        6.7581,
        1e-4,
        "h = 5 mean",
    );
    near(
        cell(&h, &row("proposed", "5"), "error_mean_change_pct"),
        -88.0,
        0.01,
        "h = 5 change",
    );
    assert_png(&d.join("sweep.png"));
    assert_png(&d.join("error_norms.png"));
    assert!(std::fs::read_to_string(d.join("ablation.md"))
        .unwrap()
        .contains("dob_bandwidth"));

    let d2 = scratch("sweep-k3");
    servoflow(&[
        "ablate",
        "pipelines/r1.toml",
        "--variants",
        "classical,proposed",
        "--set",
        "k3=0",
        "--sweep",
        "dob_bandwidth=1",
        "--out",
        &s(&d2),
    ])
    .expect_code(0, "sweep k3 = 0");
    let (h, rows) = csv(&d2.join("sweep.csv"));
    let p = rows.iter().find(|r| r[0] == "proposed").unwrap();
    near(
        cell(&h, p, "error_mean_px"),
        28.31,
        0.01,
        "k3 = 0, h = 1 mean",
    );
    near(
        cell(&h, p, "error_mean_change_pct"),
        -50.0,
        0.01,
        "k3 = 0, h = 1 change",
    );
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(&d2);
}

/// The plain ablation of R1: the reference table of scenarios.md, the contract columns, the
/// figures and one folder per run; `plot` re-draws them.
#[test]
fn ablation_of_r1_matches_the_reference_table() {
    let d = scratch("ablate");
    let out = servoflow(&["ablate", "pipelines/r1.toml", "--out", &s(&d)]);
    out.expect_code(0, "ablate");
    assert!(out.stdout.contains("| proposed"), "{}", out.stdout);
    let (h, rows) = csv(&d.join("ablation.csv"));
    assert_eq!(
        &h[..5],
        [
            "variant",
            "samples",
            "error_max_px",
            "error_mean_px",
            "error_rms_px"
        ]
    );
    let order: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    assert_eq!(
        order,
        [
            "proposed",
            "classical",
            "no_foe",
            "constant_depth",
            "no_compensation",
            "ideal"
        ]
    );
    for (v, max, mean, rms) in [
        ("classical", 87.8917, 56.1738, 58.7514),
        ("proposed", 14.7626, 6.7581, 7.1154),
        ("ideal", 0.2415, 0.1667, 0.1759),
    ] {
        let r = rows.iter().find(|r| r[0] == v).unwrap();
        assert_eq!(r[1], "3000");
        near(cell(&h, r, "error_max_px"), max, 5e-4, v);
        near(cell(&h, r, "error_mean_px"), mean, 5e-4, v);
        near(cell(&h, r, "error_rms_px"), rms, 5e-4, v);
    }
    for v in order {
        assert!(
            d.join("runs").join(v).join("summary.json").is_file(),
            "run folder {v}"
        );
    }
    assert_png(&d.join("error_norms.png"));
    std::fs::remove_file(d.join("error_norms.png")).unwrap();
    servoflow(&["plot", &s(&d)]).expect_code(0, "plot an ablation");
    assert_png(&d.join("error_norms.png"));
    let _ = std::fs::remove_dir_all(&d);
}

/// `run` draws the paper's figures; `plot` re-draws them from signals.csv.
#[test]
fn run_draws_its_figures_and_plot_redraws_them() {
    let d = scratch("run");
    servoflow(&[
        "run",
        "pipelines/r1.toml",
        "--variant",
        "proposed",
        "--out",
        &s(&d),
    ])
    .expect_code(0, "run");
    let figs = [
        "error_norm.png",
        "depth.png",
        "target_velocity.png",
        "paths.png",
    ];
    for f in figs {
        assert_png(&d.join(f));
        std::fs::remove_file(d.join(f)).unwrap();
    }
    let out = servoflow(&["plot", &s(&d)]);
    out.expect_code(0, "plot a run");
    for f in figs {
        assert_png(&d.join(f));
    }
    let leftovers: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// Monte Carlo with sampled params: ablation.csv is byte-identical when rerun, with another
/// --jobs, and as 2 shards merged; the `_std` columns follow the contract columns.
#[test]
fn seeded_ablation_is_byte_identical_across_jobs_reruns_and_shards() {
    let d = scratch("identity");
    let common = [
        "ablate",
        "pipelines/r1.toml",
        "--seeds",
        "4",
        "--seed",
        "7",
        "--variants",
        "classical,proposed,ideal",
        "--distributions",
        "pipelines/distributions/r1_uncertainty.toml",
    ];
    let run = |extra: &[&str], dir: &Path| {
        let mut a: Vec<String> = common.iter().map(|x| x.to_string()).collect();
        a.extend(extra.iter().map(|x| x.to_string()));
        a.extend(["--out".into(), s(dir)]);
        servoflow(&a).expect_code(0, &format!("ablate {extra:?}"));
    };
    run(&["--jobs", "1"], &d.join("j1"));
    run(&["--jobs", "2"], &d.join("j2"));
    run(&["--jobs", "2"], &d.join("j2-again"));
    run(&["--shard", "2/2"], &d.join("s2"));
    run(&["--shard", "1/2"], &d.join("s1"));
    assert!(
        !d.join("s1/ablation.csv").exists(),
        "a shard writes no table"
    );
    servoflow(&[
        "merge",
        &s(&d.join("s2")),
        &s(&d.join("s1")),
        "--out",
        &s(&d.join("merged")),
    ])
    .expect_code(0, "merge");
    let read = |p: &str| std::fs::read(d.join(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
    for f in ["ablation.csv", "ablation.md"] {
        let want = read(&format!("j1/{f}"));
        for other in ["j2", "j2-again", "merged"] {
            assert!(
                want == read(&format!("{other}/{f}")),
                "{f} differs between j1 and {other}"
            );
        }
    }
    let (h, rows) = csv(&d.join("j1/ablation.csv"));
    assert_eq!(
        &h[..8],
        [
            "variant",
            "samples",
            "error_max_px",
            "error_mean_px",
            "error_rms_px",
            "error_max_px_std",
            "error_mean_px_std",
            "error_rms_px_std"
        ]
    );
    let classical = rows.iter().find(|r| r[0] == "classical").unwrap();
    assert!(
        cell(&h, classical, "error_mean_px_std") > 0.1,
        "sampled params must spread the results"
    );
    let proposed = rows.iter().find(|r| r[0] == "proposed").unwrap();
    assert!(cell(&h, proposed, "error_mean_change_pct") < -70.0);
    for seed in 7..11 {
        assert!(d
            .join(format!("merged/runs/proposed-seed{seed}/summary.json"))
            .is_file());
    }
    assert_png(&d.join("j1/boxplot.png"));
    assert_png(&d.join("merged/error_norms.png"));
    let _ = std::fs::remove_dir_all(&d);
}

/// Bad input: a clear message, exit code 1, and nothing written.
#[test]
fn bad_input_is_a_clear_error_and_writes_nothing() {
    let d = scratch("bad");
    let cases: [(&[&str], &str); 7] = [
        (
            &["--variants", "classical,propsed"],
            "unknown variant `propsed`",
        ),
        (&["--shard", "3/2"], "1 ≤ i ≤ n"),
        (&["--shard", "0/4"], "1 ≤ i ≤ n"),
        (
            &["--sweep", "dob_bandwith=1,2"],
            "[params] has no `dob_bandwith`",
        ),
        (
            &["--baseline", "ideal", "--variants", "classical"],
            "--baseline ideal",
        ),
        (&["--sweep", "dob_bandwidth=\"fast\""], "bandwidth"),
        (
            &["--distributions", "tests/integration/experiments.rs"],
            "tests/integration/experiments.rs",
        ),
    ];
    for (i, (extra, msg)) in cases.iter().enumerate() {
        let out_dir = d.join(format!("case{i}"));
        let mut a = vec!["ablate".to_string(), "pipelines/r1.toml".into()];
        a.extend(extra.iter().map(|x| x.to_string()));
        a.extend(["--out".into(), s(&out_dir)]);
        let out = servoflow(&a);
        out.expect_code(1, &format!("{extra:?}"));
        assert!(
            out.stderr.contains(msg),
            "{extra:?}: stderr lacks {msg:?}:\n{}",
            out.stderr
        );
        assert!(!out_dir.exists(), "{extra:?} wrote {}", out_dir.display());
    }

    // Shards of different ablations, duplicates, missing ones.
    let shard = |extra: &[&str], name: &str| {
        let dir = d.join(name);
        let mut a: Vec<String> = [
            "ablate",
            "pipelines/r1.toml",
            "--variants",
            "classical,ideal",
        ]
        .iter()
        .chain(extra)
        .map(|x| x.to_string())
        .collect();
        a.extend(["--out".into(), s(&dir)]);
        servoflow(&a).expect_code(0, name);
        dir
    };
    let a1 = shard(&["--seeds", "2", "--shard", "1/2"], "a1");
    let a2 = shard(&["--seeds", "2", "--shard", "2/2"], "a2");
    let b2 = shard(&["--seeds", "3", "--shard", "2/2"], "b2");
    let c2 = shard(&["--seeds", "2", "--set", "k1=5", "--shard", "2/2"], "c2");
    let merged = d.join("merged");
    for (dirs, msg) in [
        (vec![&a1, &b2], "seeds"),
        (vec![&a1, &c2], "--set"),
        (vec![&a1, &a1], "given twice"),
        (vec![&a1], "missing shard 2/2"),
        (vec![&a1, &d.join("nowhere")], "shard.json"),
    ] {
        let mut a = vec!["merge".to_string()];
        a.extend(dirs.iter().map(|p| s(p)));
        a.extend(["--out".into(), s(&merged)]);
        let out = servoflow(&a);
        out.expect_code(1, &format!("merge {msg}"));
        assert!(
            out.stderr.contains(msg),
            "merge: stderr lacks {msg:?}:\n{}",
            out.stderr
        );
        assert!(
            !merged.exists(),
            "a refused merge wrote {}",
            merged.display()
        );
    }
    // A different pipeline text.
    let other = d.join("r1_edited.toml");
    let text = std::fs::read_to_string(root().join("pipelines/r1.toml")).unwrap();
    std::fs::write(&other, text.replace("k1 = 10.0", "k1 = 10.5")).unwrap();
    let e2 = d.join("e2");
    servoflow(&[
        "ablate",
        &s(&other),
        "--variants",
        "classical,ideal",
        "--seeds",
        "2",
        "--shard",
        "2/2",
        "--out",
        &s(&e2),
    ])
    .expect_code(0, "edited shard");
    let out = servoflow(&["merge", &s(&a1), &s(&e2), "--out", &s(&merged)]);
    out.expect_code(1, "merge different pipelines");
    assert!(
        out.stderr.contains("pipeline text differs"),
        "{}",
        out.stderr
    );
    servoflow(&["merge", &s(&a2), &s(&a1), "--out", &s(&merged)]).expect_code(0, "good merge");
    assert!(merged.join("ablation.csv").is_file());
    let _ = std::fs::remove_dir_all(&d);
}

fn r1() -> Source {
    Source::new(
        "r1.toml",
        std::fs::read_to_string(root().join("pipelines/r1.toml")).unwrap(),
    )
}

fn param(def: &servoflow::core::PipelineDef, name: &str) -> toml::Value {
    def.params
        .iter()
        .find(|(k, _)| k == name)
        .unwrap()
        .1
        .clone()
}

/// `[distributions]`: sampled per (seed, param name), independent of entry order, within the
/// bounds; `--set` still wins; errors carry FILE:LINE:COL.
#[test]
fn distributions_are_deterministic_per_seed_and_validated() {
    let src = r1();
    let dist = |text: &str| Source::new("mc.toml", text);
    let a = dist("[distributions]\ndepth_guess = { scale_uniform = [0.7, 1.3] }\ntarget_amplitude = { uniform = [[0.2, 0.15, -0.3], [0.4, 0.25, -0.2]] }\n");
    let b = dist("[distributions]\ntarget_amplitude = { uniform = [[0.2, 0.15, -0.3], [0.4, 0.25, -0.2]] }\ndepth_guess = { scale_uniform = [0.7, 1.3] }\n");
    let load = |d: &Source, seed: u64, sets: &[(&str, &str)]| {
        let opts = LoadOptions {
            variant: Some("classical".into()),
            sets: sets
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            seed: Some(seed),
        };
        load_with_distributions(&src, &opts, Some(d)).unwrap_or_else(|e| panic!("{e}"))
    };
    let (x, y) = (load(&a, 3, &[]), load(&b, 3, &[]));
    assert_eq!(
        param(&x, "depth_guess"),
        param(&y, "depth_guess"),
        "order-independent"
    );
    assert_eq!(param(&x, "target_amplitude"), param(&y, "target_amplitude"));
    let z = load(&a, 4, &[]);
    assert_ne!(
        param(&x, "depth_guess"),
        param(&z, "depth_guess"),
        "seeds differ"
    );
    let g = param(&x, "depth_guess").as_float().unwrap();
    assert!((1.226 * 0.7..=1.226 * 1.3).contains(&g), "{g}");
    let amp = param(&x, "target_amplitude");
    let amp: Vec<f64> = amp
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_float().unwrap())
        .collect();
    assert!(
        (0.2..=0.4).contains(&amp[0])
            && (0.15..=0.25).contains(&amp[1])
            && (-0.3..=-0.2).contains(&amp[2])
    );
    let set = load(&a, 3, &[("depth_guess", "2.0")]);
    assert_eq!(
        param(&set, "depth_guess").as_float(),
        Some(2.0),
        "--set beats a distribution"
    );
    // The same draw when the table sits in the pipeline file itself.
    let inline = Source::new(
        "r1.toml",
        src.text.clone() + "\n[distributions]\ndepth_guess = { scale_uniform = [0.7, 1.3] }\n",
    );
    let opts = LoadOptions {
        variant: Some("classical".into()),
        sets: vec![],
        seed: Some(3),
    };
    let w = servoflow::core::pipeline::load(&inline, &opts).unwrap();
    assert_eq!(param(&w, "depth_guess"), param(&x, "depth_guess"));

    for (text, msg, line) in [
        (
            "[distributions]\ndepth_gess = { uniform = [1, 2] }\n",
            "does not have",
            2,
        ),
        (
            "[distributions]\n\ndepth_guess = { gaussian = [1, 0.1] }\n",
            "unknown distribution `gaussian`",
            3,
        ),
        (
            "[distributions]\ndepth_guess = { uniform = [2, 1] }\n",
            "lower bound",
            2,
        ),
        (
            "[distributions]\ntarget_amplitude = { uniform = [[0, 0], [1, 1]] }\n",
            "2 elements",
            2,
        ),
        (
            "[distributions]\nlatency = { uniform = [0, 3] }\n",
            "integer",
            2,
        ),
        (
            "[distributions]\ndepth_guess = { normal = [1.2, -0.1] }\n",
            "negative",
            2,
        ),
    ] {
        let opts = LoadOptions::default();
        let e = load_with_distributions(&src, &opts, Some(&dist(text)))
            .expect_err(text)
            .to_string();
        assert!(e.contains(msg), "{text}: {e}");
        assert!(e.starts_with(&format!("mc.toml:{line}:")), "{text}: {e}");
    }
}
