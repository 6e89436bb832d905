//! Reliability (issue 10): names, distributions files, size limits, staged output folders,
//! verified merges and crash safety under SIGKILL, through the binary as a user runs it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const FIXED_POINT: &str = "tests/pipelines/loop_fixed_point.toml";

use crate::common::root;

fn cmd(args: &[&str]) -> Command {
    crate::common::command(args)
}

/// Runs the binary; returns (exit code, stderr), failing on a panic.
#[track_caller]
fn sf(args: &[&str]) -> (i32, String) {
    let o: Output = cmd(args).output().expect("binary runs");
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!err.contains("panicked"), "{args:?} panicked:\n{err}");
    (o.status.code().unwrap_or(-1), err)
}

fn scratch(name: &str) -> PathBuf {
    crate::common::scratch("reliability", name)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Every entry of `dir` (recursively, relative paths) with its bytes.
fn tree(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = vec![];
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("readable folder").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

/// The tree without the wall time of summaries (the one value that differs between equal runs).
fn comparable(dir: &Path) -> Vec<(String, Vec<u8>)> {
    tree(dir)
        .into_iter()
        .map(|(n, b)| {
            if n.ends_with("summary.json") {
                let mut v: serde_json::Value = serde_json::from_slice(&b).expect("summary is JSON");
                v.as_object_mut().unwrap().remove("wall_time_s");
                (n, v.to_string().into_bytes())
            } else {
                (n, b)
            }
        })
        .collect()
}

/// Hidden leftovers (`.NAME.staging-*`, `.NAME.old-*`) next to `dir`.
fn leftovers(dir: &Path) -> Vec<String> {
    let name = dir.file_name().unwrap().to_string_lossy().to_string();
    std::fs::read_dir(dir.parent().unwrap())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with(&format!(".{name}.")))
        .collect()
}

#[test]
fn nan_in_a_distributions_file_is_reported_there() {
    let dir = scratch("dist-nan");
    let d = dir.join("d.toml");
    std::fs::write(&d, "[distributions]\nk = { normal = [nan, 0.1] }\n").unwrap();
    let (code, err) = sf(&[
        "run",
        FIXED_POINT,
        "--distributions",
        s(&d),
        "--quiet",
        "--out",
        s(&dir.join("o")),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.starts_with(&format!("{}:2:", d.display())) && err.contains("not finite"),
        "{err}"
    );
    assert!(!dir.join("o").exists());
    // Huge but finite values are accepted; whatever they do to the run, nothing panics.
    std::fs::write(&d, "[distributions]\nk = { normal = [1e308, 1e308] }\n").unwrap();
    let (code, err) = sf(&[
        "run",
        FIXED_POINT,
        "--distributions",
        s(&d),
        "--quiet",
        "--out",
        s(&dir.join("o")),
    ]);
    assert!(code == 0 || code == 1, "{err}");
}

#[test]
fn unicode_space_and_keyword_names_give_a_correct_csv() {
    let dir = scratch("names");
    let p = dir.join("names.toml");
    std::fs::write(
        &p,
        "[run]\ndt = 0.1\nduration = 0.3\n\n[blocks.\"größe Ω\"]\ntype = \"constant\"\nvalue = 1.0\n\n\
         [blocks.t]\ntype = \"constant\"\nvalue = 2.0\n\n[blocks.fn]\ntype = \"gain\"\nk = 3.0\n\n\
         [[wire]]\nfrom = \"t.out\"\nto = \"fn.in\"\n",
    )
    .unwrap();
    let out = dir.join("o");
    let (code, err) = sf(&["run", s(&p), "--quiet", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(out.join("signals.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(
        header.contains(&"größe Ω.out") && header.contains(&"t.out") && header.contains(&"fn.out"),
        "{header:?}"
    );
    for l in lines {
        assert_eq!(l.split(',').count(), header.len(), "{csv}");
    }
    let fcol = header.iter().position(|h| *h == "fn.out").unwrap();
    assert_eq!(csv.lines().nth(1).unwrap().split(',').nth(fcol), Some("6"));
}

#[test]
fn an_escaping_variant_name_writes_nothing_anywhere() {
    let dir = scratch("escape");
    let out = dir.join("a/b/abl");
    let (code, err) = sf(&[
        "ablate",
        "tests/bad/name_variant_escape.toml",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("name_variant_escape.toml:13:"), "{err}");
    assert!(!dir.join("a/escape").exists() && !out.exists());
}

#[test]
fn sizes_from_the_command_line_are_bounded() {
    let dir = scratch("sizes");
    let o = dir.join("o");
    for (args, says) in [
        (vec!["--seeds", "4000000000"], "more than the 100000 seeds"),
        (
            vec!["--sweep", "k=1:2:4000000000"],
            "must be an integer from 1 to 10000",
        ),
        (
            vec!["--seeds", "100000", "--sweep", "k=1:2:100"],
            "more than the 1000000 an ablation may have",
        ),
    ] {
        let mut a = vec!["ablate", FIXED_POINT, "--quiet", "--out", s(&o)];
        a.extend(args.iter().copied());
        let (code, err) = sf(&a);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!o.exists());
    }
}

#[test]
fn a_rerun_replaces_the_folder_as_a_whole_or_leaves_it_as_it_was() {
    let dir = scratch("staged");
    let out = dir.join("h");
    let (code, err) = sf(&["run", FIXED_POINT, "--quiet", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    std::fs::write(out.join("stale.txt"), "from before").unwrap();
    let (code, err) = sf(&[
        "run",
        FIXED_POINT,
        "--variant",
        "delay",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        !out.join("stale.txt").exists(),
        "the new folder replaced the old as a whole"
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"variant\": \"delay\""));
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
    // An entry that cannot be replaced by a file: exit 1, the folder as it was.
    std::fs::remove_file(out.join("signals.csv")).unwrap();
    std::fs::create_dir(out.join("signals.csv")).unwrap();
    let before = tree(&out);
    let (code, err) = sf(&["run", FIXED_POINT, "--quiet", "--out", s(&out)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("cannot replace"), "{err}");
    assert_eq!(tree(&out), before);
    assert!(out.join("signals.csv").is_dir());
    assert!(leftovers(&out).is_empty(), "{:?}", leftovers(&out));
}

#[test]
fn ablate_with_a_smaller_grid_removes_stale_run_folders() {
    let dir = scratch("smaller");
    let out = dir.join("abl");
    let (code, err) = sf(&[
        "ablate",
        FIXED_POINT,
        "--seeds",
        "3",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_dir(out.join("runs")).unwrap().count(), 3);
    let (code, err) = sf(&[
        "ablate",
        FIXED_POINT,
        "--seeds",
        "2",
        "--quiet",
        "--out",
        s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let mut names: Vec<String> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    assert_eq!(names, ["delay-seed0", "delay-seed1"]);
}

/// Two shards of FIXED_POINT (with a metric) × 2 seeds into `dir/s1`, `dir/s2`.
fn shards(dir: &Path) -> [PathBuf; 2] {
    let file = dir.join("metric.toml");
    let text = std::fs::read_to_string(root().join(FIXED_POINT)).unwrap()
        + "\n[metrics.gain_out]\nsignal = \"gain.out\"\nreduce = [\"rms\", \"final\"]\n";
    std::fs::write(&file, text).unwrap();
    let out = [dir.join("s1"), dir.join("s2")];
    for (i, o) in out.iter().enumerate() {
        let shard = format!("{}/2", i + 1);
        let (code, err) = sf(&[
            "ablate",
            s(&file),
            "--seeds",
            "2",
            "--shard",
            &shard,
            "--quiet",
            "--out",
            s(o),
        ]);
        assert_eq!(code, 0, "{err}");
    }
    out
}

#[test]
fn merge_verifies_every_shard_and_run_folder() {
    let dir = scratch("merge-verify");
    let [s1, s2] = shards(&dir);
    let merged = dir.join("m");
    let (code, err) = sf(&["merge", s(&s1), s(&s2), "--out", s(&merged)]);
    assert_eq!(code, 0, "{err}");
    let good = std::fs::read_to_string(s1.join("shard.json")).unwrap();
    // A real metric value of the first run, as written (`"name": "value"`).
    let doc: serde_json::Value = serde_json::from_str(&good).unwrap();
    let (key, value) = doc["runs"][0]["metrics"]
        .as_object()
        .and_then(|m| {
            m.iter()
                .find_map(|(k, v)| v.as_str().map(|v| (k.clone(), v.to_string())))
        })
        .expect("the first run has a metric value");
    let metric = format!("\"{key}\": \"{value}\"");
    assert!(good.contains(&metric), "{metric} in\n{good}");
    let edits: Vec<(&str, String)> = vec![
        (
            "an edited metric value",
            good.replacen(&metric, &format!("\"{key}\": \"{value}1\""), 1),
        ),
        (
            "a NaN string for a metric value",
            good.replacen(&metric, &format!("\"{key}\": \"NaN\""), 1),
        ),
        (
            "a NaN string for the sample count",
            good.replacen("\"samples\": 100", "\"samples\": \"NaN\"", 1),
        ),
        (
            "a renamed run",
            good.replacen("delay-seed0", "delay-seed7", 1),
        ),
    ];
    let refusal = format!(
        "{}: the checksum does not match the content",
        s1.join("shard.json").display()
    );
    for (what, text) in edits {
        assert_ne!(text, good, "{what}: the edit must change shard.json");
        std::fs::write(s1.join("shard.json"), &text).unwrap();
        let out = dir.join("bad");
        let (code, err) = sf(&["merge", s(&s1), s(&s2), "--out", s(&out)]);
        assert_eq!(code, 1, "{what}: {err}");
        assert!(err.contains(&refusal), "{what}: {err}");
        assert!(!out.exists(), "{what}: merge wrote {out:?}");
    }
    std::fs::write(s1.join("shard.json"), &good).unwrap();
    // A deleted run folder, then an edited signals.csv.
    std::fs::remove_dir_all(s2.join("runs/delay-seed1")).unwrap();
    let (code, err) = sf(&["merge", s(&s1), s(&s2), "--out", s(&dir.join("bad"))]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("are missing since the shard was written"),
        "{err}"
    );
    let csv = s1.join("runs/delay-seed0/signals.csv");
    let mut t = std::fs::read_to_string(&csv).unwrap();
    t.push_str("1,2,3\n");
    std::fs::write(&csv, t).unwrap();
    let (code, err) = sf(&["merge", s(&s1), "--out", s(&dir.join("bad"))]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("changed since the shard was written"), "{err}");
}

/// A small deterministic generator (xorshift), so the kill times are the same on every run.
struct Rng(u64);
impl Rng {
    fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0 % n
    }
}

/// Starts `args`, SIGKILLs it after `ms` milliseconds (if still running).
fn kill_after(args: &[&str], ms: u64) {
    let mut child = cmd(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("binary starts");
    std::thread::sleep(Duration::from_millis(ms));
    let _ = child.kill(); // SIGKILL on Unix
    let _ = child.wait();
}

#[test]
fn sigkill_at_random_moments_leaves_complete_or_recognisably_incomplete_folders() {
    let dir = scratch("sigkill");
    let long = dir.join("long.toml");
    let text = std::fs::read_to_string(root().join(FIXED_POINT))
        .unwrap()
        .replace("duration = 1.0", "duration = 300.0");
    std::fs::write(&long, text).unwrap();
    let long = s(&long).to_string();
    let reference = |args: &[&str], name: &str| -> PathBuf {
        let out = dir.join(name);
        let mut a = args.to_vec();
        a.extend(["--out", s(&out)]);
        let (code, err) = sf(&a);
        assert_eq!(code, 0, "{err}");
        out
    };
    let run_ref = reference(&["run", &long, "--quiet"], "run-ref");
    let abl_ref = reference(&["ablate", &long, "--seeds", "2", "--quiet"], "abl-ref");
    let sh = [dir.join("sh1"), dir.join("sh2")];
    for (i, o) in sh.iter().enumerate() {
        let shard = format!("{}/2", i + 1);
        let (code, err) = sf(&[
            "ablate",
            &long,
            "--seeds",
            "2",
            "--shard",
            &shard,
            "--quiet",
            "--out",
            s(o),
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let merge_ref = reference(&["merge", s(&sh[0]), s(&sh[1])], "merge-ref");
    let mut rng = Rng(0x9e3779b97f4a7c15);
    let cases: [(&str, Vec<String>, &PathBuf); 3] = [
        (
            "run",
            vec!["run".into(), long.clone(), "--quiet".into()],
            &run_ref,
        ),
        (
            "ablate",
            vec![
                "ablate".into(),
                long.clone(),
                "--seeds".into(),
                "2".into(),
                "--quiet".into(),
            ],
            &abl_ref,
        ),
        (
            "merge",
            vec!["merge".into(), s(&sh[0]).into(), s(&sh[1]).into()],
            &merge_ref,
        ),
    ];
    for (what, args, reference) in cases {
        let want = comparable(reference);
        let out = dir.join(format!("{what}-killed"));
        let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
        a.extend(["--out", s(&out)]);
        for _ in 0..4 {
            kill_after(&a, 20 + rng.below(400));
            // Either absent, or exactly a complete folder (the previous or the new one).
            if out.exists() {
                assert_eq!(
                    comparable(&out),
                    want,
                    "{what}: a killed rerun left a folder that is not a complete run"
                );
            }
            for l in leftovers(&out) {
                assert!(
                    l.contains(".staging-") || l.contains(".old-"),
                    "{what}: leftover {l}"
                );
            }
        }
        let (code, err) = sf(&a);
        assert_eq!(code, 0, "{what}: {err}");
        assert_eq!(
            comparable(&out),
            want,
            "{what}: the rerun differs from a clean run"
        );
        assert!(leftovers(&out).is_empty(), "{what}: {:?}", leftovers(&out));
    }
}

/// Runs the binary in a 4 GB address space (`ulimit -v 4000000`); returns (exit code, stderr).
fn sf_in_4gb(args: &[&str]) -> (i32, String) {
    let mut line = String::from("ulimit -v 4000000; exec \"$0\"");
    for i in 1..=args.len() {
        line.push_str(&format!(" \"${{{i}}}\""));
    }
    let o = Command::new("sh")
        .current_dir(root())
        .arg("-c")
        .arg(line)
        .arg(env!("CARGO_BIN_EXE_servoflow"))
        .args(args)
        .output()
        .expect("sh runs");
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    (o.status.code().unwrap_or(-1), err)
}

#[test]
fn resource_bombs_are_refused_up_front_in_a_4_gb_address_space() {
    let dir = scratch("ulimit");
    let o = dir.join("o");
    let files = [
        ("tests/bad/camera_latency_bomb.toml", "must be ≤ 1000000"),
        ("tests/bad/patch_points_bomb.toml", "must be ≤ 100"),
        ("tests/bad/huge_delay.toml", "delay"),
        (
            "tests/bad/recording_too_large.toml",
            "more than the 50000000 values",
        ),
        (
            "tests/bad/software_camera_memory_bomb.toml",
            "lower latency",
        ),
        (
            "tests/bad/wire_delay_line_bomb.toml",
            "lower the wire's delay",
        ),
        (
            "tests/bad/pipeline_memory_bomb.toml",
            "more than the 1610612736 a pipeline may hold",
        ),
        ("tests/bad/max_tracks_bomb.toml", "must be ≤ 10000"),
    ];
    let mut cases: Vec<(Vec<&str>, &str)> = files
        .iter()
        .flat_map(|(f, says)| {
            [
                (vec!["validate", *f], *says),
                (vec!["run", *f, "--quiet", "--out", s(&o)], *says),
            ]
        })
        .collect();
    for (flag, value, says) in [
        ("--seeds", "4000000000", "more than the 100000 seeds"),
        (
            "--sweep",
            "k=1:2:4000000000",
            "must be an integer from 1 to 10000",
        ),
    ] {
        cases.push((
            vec![
                "ablate",
                FIXED_POINT,
                flag,
                value,
                "--quiet",
                "--out",
                s(&o),
            ],
            says,
        ));
    }
    for (args, says) in cases {
        let (code, err) = sf_in_4gb(&args);
        assert_eq!(
            code, 1,
            "{args:?} (exit 134 is an abort, 101 a panic):\n{err}"
        );
        assert!(
            err.contains(says) && !err.contains("panicked"),
            "{args:?}:\n{err}"
        );
        assert!(!o.exists(), "{args:?} wrote {o:?}");
    }
}

#[test]
fn the_largest_camera_the_limits_allow_runs_in_a_4_gb_address_space() {
    let dir = scratch("ulimit-largest");
    let p = dir.join("largest.toml");
    // 8192² px with the most latency frames one block may hold (10): about 1 GiB of images.
    let text = std::fs::read_to_string(root().join("tests/bad/software_camera_memory_bomb.toml"))
        .unwrap()
        .replace("latency = 64", "latency = 10");
    std::fs::write(&p, text).unwrap();
    let out = dir.join("o");
    let (code, err) = sf_in_4gb(&["run", s(&p), "--quiet", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.join("summary.json").exists());
    // Four 8192² cameras (about 1.25 GiB of images, under the pipeline's 1.5 GiB) run as well.
    let text = std::fs::read_to_string(root().join("tests/bad/pipeline_memory_bomb.toml")).unwrap();
    let four = &text[..text.find("\n[blocks.cam5]").expect("the fifth camera")];
    std::fs::write(&p, four).unwrap();
    let (code, err) = sf_in_4gb(&["run", s(&p), "--quiet", "--out", s(&out)]);
    assert_eq!(code, 0, "{err}");
}
