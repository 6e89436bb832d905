//! `servoflow study` (issue 16) through the binary, on a small study of R1: at σ = 0 the study's
//! points equal the single runs to the printed digit, the files are byte-identical across
//! `--jobs` and across shards merged, `plot` redraws a study folder, and bad study files exit 1
//! with `FILE:LINE:COL`.

use std::path::{Path, PathBuf};

use crate::common::root;

/// (exit code, stdout, stderr) of `servoflow ARGS` run from the repository root.
fn servoflow(args: &[&str]) -> (i32, String, String) {
    let out = crate::common::run(args);
    out.expect_no_panic(&format!("servoflow {args:?}"));
    (out.code, out.stdout, out.stderr)
}

#[track_caller]
fn ok(args: &[&str]) -> String {
    let (code, o, e) = servoflow(args);
    assert_eq!(code, 0, "servoflow {args:?}:\n{o}\n{e}");
    o
}

fn scratch(name: &str) -> PathBuf {
    crate::common::scratch("study", name)
}

/// A small study of R1 written into `dir`: proposed over h ∈ {2, 5}, classical over K ∈ {1, 2},
/// ideal; σ ∈ {0, 0.5} px; 3 seeds; full 30 s runs (3000 ticks each, 42 runs).
fn small_study(dir: &Path) -> PathBuf {
    let r1 = root().join("pipelines/r1.toml");
    let text = format!(
        "pipeline = {:?}\nseeds = 3\n\
         metrics = [\"error_mean_px\", \"command_roughness_rms_mps2\", \"estimate_noise_rms_mps\"]\n\
         [noise]\npixel_noise = [0.0, 0.5]\n\
         [variants.proposed]\nsweep = {{ dob_bandwidth = [2, 5] }}\n\
         [variants.classical]\nsweep = {{ ibvs_gain = [1, 2] }}\n\
         [variants.ideal]\nbound = true\n\
         [[plot]]\nx = \"command_roughness_rms_mps2\"\ny = \"error_mean_px\"\n",
        r1.display().to_string()
    );
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The study.csv row of (variant, swept value, noise level) as column → cell.
fn row(csv: &str, variant: &str, col: &str, val: &str, sigma: &str) -> Vec<(String, String)> {
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let (ci, ni) = (
        head.iter().position(|h| *h == col).unwrap(),
        head.iter().position(|h| *h == "pixel_noise").unwrap(),
    );
    let cells: Vec<&str> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|c| c[0] == variant && c[ci] == val && c[ni] == sigma)
        .unwrap_or_else(|| panic!("no row {variant} {col}={val} σ={sigma} in\n{csv}"));
    head.iter()
        .map(|h| h.to_string())
        .zip(cells.into_iter().map(str::to_string))
        .collect()
}

fn cell(r: &[(String, String)], name: &str) -> String {
    r.iter()
        .find(|(k, _)| k == name)
        .map(|(_, v)| v.clone())
        .unwrap()
}

#[test]
fn study_at_zero_noise_equals_the_single_runs_and_is_deterministic() {
    let d = scratch("main");
    let study = small_study(&d);
    let (s, a, b) = (study.display().to_string(), d.join("j1"), d.join("j2"));
    ok(&[
        "study",
        &s,
        "--out",
        &a.display().to_string(),
        "--jobs",
        "1",
        "--quiet",
    ]);
    ok(&[
        "study",
        &s,
        "--out",
        &b.display().to_string(),
        "--jobs",
        "2",
        "--quiet",
    ]);
    let csv = read(&a.join("study.csv"));
    assert!(csv.starts_with(
        "variant,dob_bandwidth,ibvs_gain,pixel_noise,seeds,error_mean_px,error_mean_px_std,error_mean_px_ci95,"
    ));
    assert_eq!(csv.lines().count(), 1 + (2 + 2 + 1) * 2, "{csv}");
    for f in ["study.csv", "study.md", "study.json"] {
        assert_eq!(
            read(&a.join(f)),
            read(&b.join(f)),
            "{f} differs across --jobs"
        );
    }
    let p = a.join("pareto_error_mean_px_vs_command_roughness_rms_mps2_pixel_noise=0.5.png");
    assert!(
        std::fs::metadata(&p)
            .map(|m| m.len() > 10_000)
            .unwrap_or(false),
        "{}",
        p.display()
    );

    // σ = 0: each point is the single run, to the printed digit (6 decimals).
    for (variant, col, val) in [
        ("proposed", "dob_bandwidth", "5"),
        ("classical", "ibvs_gain", "2"),
    ] {
        let run = d.join(format!("run-{variant}"));
        ok(&[
            "run",
            "pipelines/r1.toml",
            "--variant",
            variant,
            "--set",
            &format!("{col}={val}"),
            "--out",
            &run.display().to_string(),
            "--quiet",
        ]);
        let summary: serde_json::Value =
            serde_json::from_str(&read(&run.join("summary.json"))).unwrap();
        let mean = summary["error_norm_px"]["mean"].as_f64().unwrap();
        let rough = summary["metrics"]["command_roughness"]["rms"]
            .as_f64()
            .unwrap();
        let r = row(&csv, variant, col, val, "0.0");
        assert_eq!(cell(&r, "error_mean_px"), format!("{mean:.6}"));
        assert_eq!(cell(&r, "error_mean_px_std"), "0.000000");
        assert_eq!(
            cell(&r, "command_roughness_rms_mps2"),
            format!("{rough:.6}")
        );
        if variant == "proposed" {
            assert!(cell(&r, "error_mean_px").starts_with("6.7581"), "{r:?}");
        } else {
            assert_eq!(
                cell(&r, "estimate_noise_rms_mps"),
                "",
                "classical has no estimate"
            );
        }
    }
    // Under noise, the rows vary across seeds and h = 5 has a rougher command than h = 2.
    let n5 = row(&csv, "proposed", "dob_bandwidth", "5", "0.5");
    let n2 = row(&csv, "proposed", "dob_bandwidth", "2", "0.5");
    assert_ne!(cell(&n5, "error_mean_px_std"), "0.000000");
    let f = |r: &[(String, String)], c: &str| cell(r, c).parse::<f64>().unwrap();
    assert!(f(&n5, "command_roughness_rms_mps2") > f(&n2, "command_roughness_rms_mps2"));
    assert!(f(&n5, "error_mean_px") < f(&n2, "error_mean_px"));

    // Shards merged (given in reverse order) are the single study, byte for byte.
    let shards: Vec<String> = (1..=3)
        .map(|i| {
            let out = d.join(format!("shard{i}")).display().to_string();
            ok(&[
                "study",
                &s,
                "--shard",
                &format!("{i}/3"),
                "--out",
                &out,
                "--quiet",
            ]);
            out
        })
        .collect();
    let m = d.join("merged");
    ok(&[
        "merge",
        &shards[2],
        &shards[0],
        &shards[1],
        "--out",
        &m.display().to_string(),
    ]);
    for f in ["study.csv", "study.md", "study.json"] {
        assert_eq!(
            read(&a.join(f)),
            read(&m.join(f)),
            "{f} differs when merged from shards"
        );
    }
    let (code, _, e) = servoflow(&[
        "merge",
        &shards[0],
        &shards[1],
        "--out",
        &m.display().to_string(),
    ]);
    assert_eq!(code, 1, "a missing shard is refused");
    assert!(e.contains("missing"), "{e}");

    // `plot` redraws a study folder.
    let p = a.join("pareto_error_mean_px_vs_command_roughness_rms_mps2_pixel_noise=0.0.png");
    std::fs::remove_file(&p).unwrap();
    ok(&["plot", &a.display().to_string()]);
    assert!(p.is_file());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_study_files_exit_1_with_their_position() {
    let d = scratch("bad");
    let r1 = root().join("pipelines/r1.toml").display().to_string();
    let cases = [
        (
            "metrics = [\"error_mean_px\"]\n[variants.proposed]\nsweep = { dob_bandwith = [1, 2] }\n",
            ":4:26:",
            "(did you mean `dob_bandwidth`?)",
        ),
        (
            "metrics = [\"error_mean_pix\"]\n[variants.proposed]\n",
            ":2:12:",
            "(did you mean `error_mean_px`?)",
        ),
        ("metrics = [\"error_mean_px\"]\n[variants.proposd]\n", ":3:11:", "did you mean `proposed`"),
        ("metrics = [\"error_mean_px\"]\nseeds = 0\n[variants.ideal]\n", ":3:9:", "integer ≥ 1"),
        (
            "metrics = [\"error_mean_px\"]\n[noise]\npixel_noise = [0, 1]\nflow_noise = [0]\n[variants.ideal]\n",
            ":5:14:",
            "zipped",
        ),
        (
            "metrics = [\"error_mean_px\"]\n[variants.ideal]\n[[plot]]\nx = \"rough\"\ny = \"error_mean_px\"\n",
            ":5:5:",
            "not among `metrics`",
        ),
    ];
    for (i, (body, pos, msg)) in cases.iter().enumerate() {
        let p = d.join(format!("bad{i}.toml"));
        std::fs::write(&p, format!("pipeline = {r1:?}\n{body}")).unwrap();
        let ps = p.display().to_string();
        let (code, _, e) = servoflow(&["study", &ps, "--out", &d.join("o").display().to_string()]);
        assert_eq!(code, 1, "case {i}: {e}");
        assert!(
            e.contains(&format!("{ps}{pos}")),
            "case {i}: expected {pos} in\n{e}"
        );
        assert!(e.contains(msg), "case {i}: expected `{msg}` in\n{e}");
        assert!(
            !d.join("o").join("study.csv").exists(),
            "case {i} wrote a table"
        );
    }
    let _ = std::fs::remove_dir_all(&d);
}
