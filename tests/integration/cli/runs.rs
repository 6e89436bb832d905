//! Determinism and the files a run writes.

use super::*;

#[test]
fn same_pipeline_twice_gives_byte_identical_signals() {
    for (file, extra) in [
        ("tests/pipelines/std_blocks.toml", None),
        ("tests/pipelines/std_blocks.toml", Some("no_bias")),
        (FIXED_POINT, None),
    ] {
        let mut csv = Vec::new();
        for run in 0..2 {
            let dir = scratch(&format!("determinism-{}-{run}", extra.unwrap_or("base")));
            let mut args: Vec<std::ffi::OsString> = vec!["run".into(), file.into()];
            if let Some(v) = extra {
                args.extend(["--variant".into(), v.into()]);
            }
            args.extend([
                "--seed".into(),
                "42".into(),
                "--quiet".into(),
                "--out".into(),
                dir.clone().into(),
            ]);
            servoflow(&args).expect_code(0, file);
            csv.push(std::fs::read(dir.join("signals.csv")).expect("signals.csv written"));
        }
        assert!(!csv[0].is_empty());
        assert!(
            csv[0] == csv[1],
            "{file} {extra:?}: signals.csv differs between two runs"
        );
    }
}

#[test]
fn run_writes_the_three_output_files() {
    let dir = scratch("outputs");
    let out = servoflow!(
        "run",
        "tests/pipelines/std_blocks.toml",
        "--quiet",
        "--out",
        &dir
    );
    out.expect_code(0, "run");
    let (header, rows) = read_csv(&dir.join("signals.csv"));
    assert_eq!(rows.len(), 200);
    assert_eq!(header[0], "t");
    assert!(header.contains(&"wave.out[2]".to_string()), "{header:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples"], 200);
    assert_eq!(summary["completed"], true);
    // The resolved pipeline loads again and runs to the same signals.
    let again = scratch("outputs-again");
    let resolved = dir.join("pipeline.toml");
    servoflow!("run", &resolved, "--quiet", "--out", &again).expect_code(0, "resolved pipeline");
    assert!(
        std::fs::read(dir.join("signals.csv")).unwrap()
            == std::fs::read(again.join("signals.csv")).unwrap(),
        "the resolved pipeline.toml does not reproduce the run's signals.csv byte for byte"
    );
    // No temporary files are left behind.
    for e in std::fs::read_dir(&dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".partial"), "left-over {name}");
    }
}
