//! Metrics as data (issue 11 item 3): `[metrics.NAME]` tables reduced by the framework, carried
//! through `summary.json` and `ablate` with no code — checked on `pipelines/first_order.toml`, a
//! loop of standard blocks whose error has a closed form — and their errors at the value's position.

use std::path::PathBuf;

use serde_json::Value;
use servoflow::core::diag::Source;
use servoflow::core::{load_model_from_source, LoadOptions};

use crate::common::root;

fn scratch(name: &str) -> PathBuf {
    crate::common::scratch("metrics", name)
}

#[track_caller]
fn servoflow(args: &[&str]) -> String {
    let out = crate::common::run(args);
    out.expect_code(0, &format!("servoflow {args:?}"));
    out.stdout
}

/// The loop e_k = r (1 − g)^k with r = 1, N = 100 ticks of dt = 0.1 s: the tracking error's
/// reductions, the settled window's (t ≥ 5 s: k ≥ 50) and the command roughness
/// RMS_{k≥1} |g (e_k − e_{k−1})| / dt.
struct Closed {
    max: f64,
    mean: f64,
    rms: f64,
    fin: f64,
    settled_max: f64,
    settled_rms: f64,
    roughness_rms: f64,
}

fn closed_form(g: f64) -> Closed {
    let e: Vec<f64> = (0..100).map(|k| (1.0 - g).powi(k)).collect();
    let abs: Vec<f64> = e.iter().map(|x| x.abs()).collect();
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let rate: Vec<f64> = (1..100).map(|k| g * (e[k] - e[k - 1]) / 0.1).collect();
    Closed {
        max: abs.iter().cloned().fold(0.0, f64::max),
        mean: abs.iter().sum::<f64>() / 100.0,
        rms: rms(&abs),
        fin: abs[99],
        settled_max: abs[50..].iter().cloned().fold(0.0, f64::max),
        settled_rms: rms(&abs[50..]),
        roughness_rms: rms(&rate),
    }
}

#[test]
fn a_non_vision_pipeline_gets_its_ablation_table_with_no_code() {
    let dir = scratch("first-order-ablate");
    let out = dir.to_str().unwrap();
    servoflow(&[
        "ablate",
        "pipelines/first_order.toml",
        "--seeds",
        "2",
        "--out",
        out,
    ]);
    let csv = std::fs::read_to_string(dir.join("ablation.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let compared = [
        "tracking_max",
        "tracking_mean",
        "tracking_rms",
        "tracking_final",
        "settled_max",
        "settled_rms",
    ];
    let mut want: Vec<String> = vec!["variant".into(), "samples".into()];
    want.extend(compared.iter().map(|c| c.to_string()));
    want.extend(compared.iter().map(|c| format!("{c}_std")));
    for c in compared {
        want.push(format!("{c}_ci95_lo"));
        want.push(format!("{c}_ci95_hi"));
    }
    want.extend(compared.iter().map(|c| format!("{c}_change_pct")));
    for c in compared {
        for s in ["std", "ci95_lo", "ci95_hi"] {
            want.push(format!("{c}_change_pct_{s}"));
        }
    }
    want.push("command_roughness_rms_per_s".into());
    want.push("command_roughness_rms_per_s_std".into());
    want.push("failed_runs".into());
    assert_eq!(
        head, want,
        "the columns follow the file's [metrics.*] tables"
    );

    let col = |row: &[&str], name: &str| -> f64 {
        row[head.iter().position(|h| *h == name).unwrap()]
            .parse()
            .unwrap()
    };
    let slow = closed_form(0.1);
    let mut variants = vec![];
    for line in lines {
        let row: Vec<&str> = line.split(',').collect();
        variants.push(row[0].to_string());
        let g = match row[0] {
            "slow" => 0.1,
            "nominal" => 0.2,
            "fast" => 0.6,
            "overshoot" => 1.5,
            v => panic!("unexpected variant {v}"),
        };
        let c = closed_form(g);
        let near = |name: &str, want: f64| {
            let got = col(&row, name);
            assert!(
                (got - want).abs() <= 1e-6,
                "{} {name}: {got} vs {want}",
                row[0]
            );
        };
        assert_eq!(col(&row, "samples"), 100.0);
        near("tracking_max", c.max);
        near("tracking_mean", c.mean);
        near("tracking_rms", c.rms);
        near("tracking_final", c.fin);
        near("settled_max", c.settled_max);
        near("settled_rms", c.settled_rms);
        near("command_roughness_rms_per_s", c.roughness_rms);
        near("tracking_mean_std", 0.0);
        // The change against the file's `[ablate] baseline = "slow"`, in %.
        let change = 100.0 * (c.mean - slow.mean) / slow.mean;
        assert!((col(&row, "tracking_mean_change_pct") - change).abs() <= 1e-4);
        assert_eq!(col(&row, "failed_runs"), 0.0);
    }
    assert_eq!(variants, ["slow", "nominal", "fast", "overshoot"]);
    let md = std::fs::read_to_string(dir.join("ablation.md")).unwrap();
    assert!(
        md.starts_with("# Ablation: first_order\n\n4 variants × 2 seeds (0…1).\n"),
        "{md}"
    );
    // Per compared metric, the interval of its mean (else of its first column) and the changes
    // of its mean and max (else of its first column); brief metrics last, by title.
    // (Titles hold `|`: the header is compared as text, its padding collapsed.)
    let header = md.lines().find(|l| l.starts_with("| variant")).unwrap();
    let header = header.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        header.ends_with(
            "| RMS |e| (t ≥ 5 s) | 95 % CI of mean |y − r| | 95 % CI of max |e| (t ≥ 5 s) \
             | mean |y − r| vs slow | max |y − r| vs slow | max |e| (t ≥ 5 s) vs slow \
             | command roughness RMS [1/s] |"
        ),
        "{header}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn baseline_flag_beats_the_file_and_the_first_variant_is_the_default() {
    let dir = scratch("first-order-baseline");
    let out = dir.to_str().unwrap();
    servoflow(&[
        "ablate",
        "pipelines/first_order.toml",
        "--baseline",
        "fast",
        "--out",
        out,
    ]);
    let md = std::fs::read_to_string(dir.join("ablation.md")).unwrap();
    assert!(md.contains("mean |y − r| vs fast"), "{md}");
    // Unseeded rows, every column padded to its widest cell; a worse variant's change has its
    // sign, no change is unsigned, a change from 0 is ±inf or NaN (slow's mean 0.1 against
    // fast's 1/60: +500 %).
    for row in [
        "| slow      |      1.0000 |       0.1000 |      0.2294 |        0.0000 |            0.0052 \
         |            0.0017 |             +500.0 % |               0.0 % |                    +inf % \
         |                      0.0231 |",
        "| fast      |      1.0000 |       0.0167 |      0.1091 |        0.0000 |            0.0000 \
         |            0.0000 |                0.0 % |               0.0 % |                     NaN % \
         |                      0.3948 |",
    ] {
        assert!(md.lines().any(|l| l == row), "{row}\n{md}");
    }
    // A copy of the file without its [ablate] table compares against its first variant.
    let text = std::fs::read_to_string(root().join("pipelines/first_order.toml")).unwrap();
    let file = dir.join("no_ablate.toml");
    std::fs::write(&file, text.replace("[ablate]\nbaseline = \"slow\"\n", "")).unwrap();
    let out2 = dir.join("out2");
    servoflow(&[
        "ablate",
        file.to_str().unwrap(),
        "--variants",
        "fast,slow",
        "--out",
        out2.to_str().unwrap(),
    ]);
    let md = std::fs::read_to_string(out2.join("ablation.md")).unwrap();
    assert!(md.contains("mean |y − r| vs fast"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A cell whose runs failed says how many in its variant cell; its values are empty.
#[test]
fn ablation_md_counts_the_failed_runs_of_a_cell() {
    let dir = scratch("failed-cell");
    let text =
        std::fs::read_to_string(root().join("tests/pipelines/loop_fixed_point.toml")).unwrap();
    let file = dir.join("no_variants.toml");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(&file, &text[..text.find("[variants.delay]").unwrap()]).unwrap();
    let out = dir.join("out");
    // k = 2: the fixed-point loop does not converge, the run fails (exit 1 for the ablation).
    let res = crate::common::run([
        "ablate",
        file.to_str().unwrap(),
        "--sweep",
        "k=0.5,2",
        "--out",
        out.to_str().unwrap(),
    ]);
    res.expect_code(1, "one failed run");
    let md = std::fs::read_to_string(out.join("ablation.md")).unwrap();
    assert!(
        md.starts_with("# Sweep: no_variants\n\n1 variant, seed 0 × k = 0.5, 2.\n"),
        "{md}"
    );
    let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| base")).collect();
    assert_eq!(
        rows,
        ["| base            | 0.5 |", "| base (1 failed) |   2 |"],
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn summary_json_carries_the_declared_metrics() {
    let dir = scratch("first-order-run");
    servoflow(&[
        "run",
        "pipelines/first_order.toml",
        "--variant",
        "overshoot",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let c = closed_form(1.5);
    let m = &s["metrics"];
    let get = |name: &str, r: &str| m[name][r].as_f64().unwrap();
    assert!((get("tracking", "mean") - c.mean).abs() < 1e-12);
    assert!((get("tracking", "final") - c.fin).abs() < 1e-12);
    assert!((get("settled", "max") - c.settled_max).abs() < 1e-12);
    assert!((get("command_roughness", "rms") - c.roughness_rms).abs() < 1e-9);
    // `max` is reduced (summary) though not tabulated (`columns = ["rms"]`).
    assert!(get("command_roughness", "max") > 0.0);
    // No preset key: none of the vision summary keys appear.
    assert!(s.get("error_norm_px").is_none());
    // The resolved pipeline loads again and runs to the same metrics.
    let again = scratch("first-order-again");
    servoflow(&[
        "run",
        dir.join("pipeline.toml").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    let s2: Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["metrics"], s2["metrics"]);
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&again);
}

/// Loads `text` with every shipped block and preset; the error lines, if any.
fn errors(text: &str) -> Vec<String> {
    match load_model_from_source(
        &Source::new("m.toml", text),
        &LoadOptions::default(),
        &servoflow::registry(),
    ) {
        Ok(_) => vec![],
        Err(d) => d.0.iter().map(|e| e.to_string()).collect(),
    }
}

const BASE: &str = r#"
[run]
dt = 0.1
duration = 1.0
[blocks.a]
type = "constant"
value = [1.0, 2.0, 3.0]
[blocks.b]
type = "constant"
value = [1.0, 2.0]
"#;

#[test]
fn metric_errors_name_the_value_and_the_fix() {
    let cases: [(&str, &str); 6] = [
        (
            "[metrics.m]\nsignal = \"a.out\"\nreference = \"b.out\"\n",
            "m.toml:13:13: [metrics.m]: the reference `b.out` is vector[2] but the signal `a.out` is vector[3]",
        ),
        (
            "[metrics.m]\nsignal = \"a.out\"\ncomponents = [0, 3]\n",
            "m.toml:13:14: [metrics.m] components: index 3 is out of range: `a.out` has 3 components (0 … 2)",
        ),
        (
            "[metrics.m]\nsignal = \"a.out\"\nfrom = 2.0\n",
            "m.toml:13:8: [metrics.m]: its window holds no tick of the run",
        ),
        (
            "[metrics.m]\nsignal = \"c.out\"\n",
            "m.toml:12:10: no block `c`",
        ),
        (
            "[metrics]\nerorr = \"a.out\"\n",
            "m.toml:12:9: unknown metric key `erorr` (did you mean `error`?)",
        ),
        (
            "[metrics]\ntrue_depth = \"a.out\"\n",
            "m.toml:12:14: metric `true_depth` needs a vector[1] port, `a.out` is vector[3]",
        ),
    ];
    for (tail, want) in &cases {
        let e = errors(&format!("{BASE}{tail}"));
        assert!(
            e.iter().any(|m| m.starts_with(want)),
            "{tail}: expected `{want}`, got {e:?}"
        );
    }
    // A table may take a preset metric's name when the preset is not used.
    let text = format!("{BASE}[metrics.error]\nsignal = \"a.out\"\n");
    assert_eq!(errors(&text), Vec::<String>::new());
    // ...but not when it is.
    let text =
        format!("{BASE}[metrics]\nerror = \"b.out\"\n[metrics.depth_error]\nsignal = \"a.out\"\n");
    let e = errors(&text);
    assert!(
        e.iter()
            .any(|m| m.contains("already defined by the [metrics] keys of a preset")),
        "{e:?}"
    );
}
