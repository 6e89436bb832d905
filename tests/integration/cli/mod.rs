//! End-to-end tests of the `servoflow` binary: the acceptance tests of the framework issue
//! (algebraic loops, the bad-input catalog in `tests/bad/`, determinism) and the CLI's
//! `blocks`, `graph` and `--help` surfaces. One integration-test binary, so cargo builds and links
//! it once.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What one run of the binary gave.
struct Out {
    code: i32,
    stdout: String,
    stderr: String,
}

impl Out {
    /// Fails with everything the binary printed, so a failing assertion shows why.
    #[track_caller]
    fn expect_code(&self, code: i32, what: &str) {
        assert_eq!(
            self.code, code,
            "{what}: expected exit code {code}, got {}\n--- stdout\n{}\n--- stderr\n{}",
            self.code, self.stdout, self.stderr
        );
        self.expect_no_panic(what);
    }

    #[track_caller]
    fn expect_no_panic(&self, what: &str) {
        assert!(
            !self.stderr.contains("panicked"),
            "{what}: the binary panicked\n{}",
            self.stderr
        );
    }
}

/// The repository root (paths in the tests are relative to it, as a user would type them).
fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `servoflow ARGS...` from the repository root and returns its exit code and output.
fn servoflow<I, S>(args: I) -> Out
where
    I: IntoIterator<Item = S>,
    S: AsRef<std::ffi::OsStr>,
{
    let out = Command::new(env!("CARGO_BIN_EXE_servoflow"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the servoflow binary runs");
    Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// `servoflow!("run", file, "--out", dir)`: any mix of `&str`, `String` and paths.
macro_rules! servoflow {
    ($($arg:expr),* $(,)?) => {{
        let args: Vec<std::ffi::OsString> = vec![$(std::ffi::OsString::from($arg)),*];
        servoflow(args)
    }};
}

/// A fresh, empty folder under cargo's scratch directory for integration tests.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// A parsed `FILE:LINE:COL: message` diagnostic (the shape `^[^:]+:\d+:\d+: .+`).
#[derive(Debug)]
struct Diag {
    file: String,
    line: usize,
    col: usize,
    message: String,
}

fn parse_diag(text: &str) -> Option<Diag> {
    let mut parts = text.splitn(4, ':');
    let file = parts.next()?;
    let line = parts.next()?;
    let col = parts.next()?;
    let message = parts.next()?.strip_prefix(' ')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if file.is_empty() || !digits(line) || !digits(col) || message.trim().is_empty() {
        return None;
    }
    Some(Diag {
        file: file.to_string(),
        line: line.parse().ok()?,
        col: col.parse().ok()?,
        message: message.to_string(),
    })
}

fn diags(stderr: &str) -> Vec<Diag> {
    stderr.lines().filter_map(parse_diag).collect()
}

/// Reads a `signals.csv`: the header and the rows as numbers.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header row")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap_or_else(|e| panic!("`{x}`: {e}")))
                .collect::<Vec<f64>>()
        })
        .collect();
    (header, rows)
}

/// The values of one column.
fn column(header: &[String], rows: &[Vec<f64>], name: &str) -> Vec<f64> {
    let i = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"));
    rows.iter().map(|r| r[i]).collect()
}

/// The 1-based line of the first line of `file` that contains `needle`.
fn line_of(file: &str, needle: &str) -> usize {
    let text = std::fs::read_to_string(root().join(file)).expect("test pipeline exists");
    text.lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("`{needle}` not in {file}"))
        + 1
}

/// The line of the `[[wire]]` header of the wire whose `from` line is `from_line`.
fn wire_header_line(file: &str, from_line: usize) -> usize {
    let text = std::fs::read_to_string(root().join(file)).expect("test pipeline exists");
    let lines: Vec<&str> = text.lines().collect();
    (0..from_line)
        .rev()
        .find(|&i| lines[i].trim() == "[[wire]]")
        .expect("a [[wire]] header above")
        + 1
}

// ---------------------------------------------------------------------------------------------
// Algebraic loop acceptance: constant c → sum.a, sum.out → gain.in, gain.out → sum.b, k = 0.5.

const UNRESOLVED: &str = "tests/pipelines/loop_unresolved.toml";
const FIXED_POINT: &str = "tests/pipelines/loop_fixed_point.toml";
/// c / (1 − k) with c = 1, k = 0.5.
const LOOP_VALUE: f64 = 2.0;

#[test]
fn unresolved_loop_fails_validation_naming_blocks_cycle_and_lines() {
    let out = servoflow!("validate", UNRESOLVED);
    out.expect_code(1, "validate of an unresolved loop");
    let ds = diags(&out.stderr);
    let d = ds
        .iter()
        .find(|d| d.message.contains("algebraic loop"))
        .unwrap_or_else(|| panic!("no algebraic-loop diagnostic in\n{}", out.stderr));
    assert_eq!(d.file, UNRESOLVED);
    for block in ["`sum`", "`gain`"] {
        assert!(d.message.contains(block), "names {block}: {}", d.message);
    }
    let l1 = wire_header_line(UNRESOLVED, line_of(UNRESOLVED, "from = \"sum.out\""));
    let l2 = wire_header_line(UNRESOLVED, line_of(UNRESOLVED, "from = \"gain.out\""));
    for (wire, line) in [("sum.out -> gain.in", l1), ("gain.out -> sum.b", l2)] {
        let want = format!("{wire} (line {line})");
        assert!(
            d.message.contains(&want),
            "the cycle names `{want}`: {}",
            d.message
        );
    }
    // The diagnostic itself points at the first wire of the cycle, and offers the fixes.
    assert_eq!(d.line, l1, "{d:?}");
    for fix in [
        "policy = \"fixed_point\"",
        "policy = \"delay\"",
        "delay = 1",
    ] {
        assert!(d.message.contains(fix), "suggests {fix}: {}", d.message);
    }
}

#[test]
fn fixed_point_loop_gives_c_over_one_minus_k_on_every_tick() {
    let dir = scratch("fixed_point");
    let out = servoflow!("run", FIXED_POINT, "--quiet", "--out", &dir);
    out.expect_code(0, "run of the fixed-point loop");
    let (header, rows) = read_csv(&dir.join("signals.csv"));
    let sum = column(&header, &rows, "sum.out");
    assert_eq!(sum.len(), 100, "one row per tick (duration 1 s, dt 0.01 s)");
    for (k, y) in sum.iter().enumerate() {
        assert!(
            (y - LOOP_VALUE).abs() <= 1e-12,
            "tick {k}: sum.out = {y}, expected {LOOP_VALUE} to 1e-12"
        );
    }
    // The iteration counts are recorded per tick and summarised.
    let iters = column(&header, &rows, "loop.gain+sum.iterations");
    assert!(iters.iter().all(|n| *n >= 1.0));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["samples"], 100);
    assert_eq!(summary["loops"]["gain+sum"]["nonconverged_ticks"], 0);
}

#[test]
fn delay_policy_converges_geometrically_to_the_same_value() {
    let dir = scratch("delay_policy");
    let out = servoflow!(
        "run",
        FIXED_POINT,
        "--variant",
        "delay",
        "--quiet",
        "--out",
        &dir
    );
    out.expect_code(0, "run of the delay variant");
    let (header, rows) = read_csv(&dir.join("signals.csv"));
    let sum = column(&header, &rows, "sum.out");
    let err: Vec<f64> = sum.iter().map(|y| (y - LOOP_VALUE).abs()).collect();
    // e_k = k·e_{k−1} with k = 0.5: check the ratio while the error is well above rounding.
    let mut checked = 0;
    for w in err.windows(2) {
        if w[0] > 1e-10 {
            let ratio = w[1] / w[0];
            assert!(
                (ratio - 0.5).abs() < 1e-6,
                "error ratio {ratio}, expected the loop gain 0.5 (errors {w:?})"
            );
            checked += 1;
        }
    }
    assert!(checked >= 20, "only {checked} error ratios were checked");
    let last = *sum.last().unwrap();
    assert!((last - LOOP_VALUE).abs() <= 1e-9, "final sum.out = {last}");
}

#[test]
fn fixed_point_with_loop_gain_two_does_not_converge_and_says_so() {
    let dir = scratch("k2");
    let out = servoflow!("run", FIXED_POINT, "--set", "k=2", "--quiet", "--out", &dir);
    out.expect_code(1, "run with k = 2");
    assert!(
        out.stderr.contains("did not converge"),
        "says the loop did not converge:\n{}",
        out.stderr
    );
    assert!(out.stderr.contains("gain+sum"), "names the loop");
    assert!(out.stderr.contains("tick 0"), "names the tick");
    // The outputs say the run is incomplete.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["completed"], false);
}

// ---------------------------------------------------------------------------------------------
// Bad input catalog: every case exits 1 with a `FILE:LINE:COL: message` at the offending line.

struct Case {
    /// Pipeline file (relative to the repository root).
    file: &'static str,
    /// Extra arguments for `run` (the command-line cases); empty for the file cases.
    args: &'static [&'static str],
    /// The line the first diagnostic must point at.
    line: usize,
    /// Expected in that diagnostic's message (what to change).
    message: &'static str,
}

const CATALOG: &[Case] = &[
    Case {
        file: "tests/bad/malformed_toml.toml",
        args: &[],
        line: 6,
        message: "malformed TOML",
    },
    Case {
        file: "tests/bad/empty.toml",
        args: &[],
        line: 1,
        message: "needs at least a [run] table",
    },
    Case {
        file: "tests/bad/unknown_block_type.toml",
        args: &[],
        line: 11,
        message: "unknown block type `gian` (did you mean `gain`?)",
    },
    Case {
        file: "tests/bad/unknown_param_key.toml",
        args: &[],
        line: 12,
        message: "has no parameter `kk` (did you mean `k`?)",
    },
    Case {
        file: "tests/bad/wrong_param_type.toml",
        args: &[],
        line: 12,
        message: "expected float, found a string",
    },
    Case {
        file: "tests/bad/unknown_port.toml",
        args: &[],
        line: 16,
        message: "has no input `input` (expected one of: in)",
    },
    Case {
        file: "tests/bad/input_wired_twice.toml",
        args: &[],
        line: 24,
        message: "input `g.in` is wired twice: here and at line 18",
    },
    Case {
        file: "tests/bad/missing_input.toml",
        args: &[],
        line: 10,
        message: "input `sum.b` is not wired: add a [[wire]] with to = \"sum.b\"",
    },
    Case {
        file: "tests/bad/shape_mismatch.toml",
        args: &[],
        line: 21,
        message: "shape mismatch: `b.out` is vector[2] but `sum.b` is vector[3]",
    },
    Case {
        file: "tests/bad/unresolved_loop.toml",
        args: &[],
        line: 25,
        message: "algebraic loop between blocks `sum`, `gain`",
    },
    Case {
        file: "tests/bad/unknown_param_ref.toml",
        args: &[],
        line: 15,
        message: "unknown parameter `$gain`: [params] has no `gain`",
    },
    Case {
        file: "tests/bad/zero_dt.toml",
        args: &[],
        line: 3,
        message: "dt must be > 0 s",
    },
    Case {
        file: "tests/bad/negative_dt.toml",
        args: &[],
        line: 3,
        message: "dt must be > 0 s",
    },
    Case {
        file: "tests/bad/zero_duration.toml",
        args: &[],
        line: 4,
        message: "duration must be > 0 s",
    },
    Case {
        // The error points at the `$duration` reference in [run], which takes the bad value.
        file: "tests/bad/negative_duration.toml",
        args: &[],
        line: 7,
        message: "duration must be > 0 s, got -1",
    },
    Case {
        file: "tests/bad/nan.toml",
        args: &[],
        line: 8,
        message: "every number in a pipeline must be finite",
    },
    Case {
        file: "tests/bad/inf.toml",
        args: &[],
        line: 12,
        message: "the number -inf is not finite",
    },
    Case {
        file: "tests/bad/too_many_ticks.toml",
        args: &[],
        line: 2,
        message: "use a larger dt or a shorter duration",
    },
    Case {
        file: "tests/bad/huge_delay.toml",
        args: &[],
        line: 16,
        message: "is more than the 1000000 a wire may have",
    },
    Case {
        file: "tests/bad/loop_not_a_loop.toml",
        args: &[],
        line: 18,
        message: "do not form an algebraic loop; this pipeline has no algebraic loop: remove the [[loop]] entry",
    },
    Case {
        // Points at the file's [variants] table.
        file: FIXED_POINT,
        args: &["--variant", "nope"],
        line: 39,
        message: "unknown variant `nope` (expected one of: delay)",
    },
    Case {
        file: FIXED_POINT,
        args: &["--variant", "dleay"],
        line: 39,
        message: "unknown variant `dleay` (did you mean `delay`?)",
    },
    Case {
        // Points at the file's [params] table.
        file: FIXED_POINT,
        args: &["--set", "kk=1"],
        line: 2,
        message: "[params] has no `kk` (did you mean `k`?); add it to [params] first",
    },
    Case {
        // Points at the param being set.
        file: FIXED_POINT,
        args: &["--set", "k=nan"],
        line: 4,
        message: "--set k=nan: the number NaN is not finite",
    },
    Case {
        file: FIXED_POINT,
        args: &["--set", "c=[1, -inf]"],
        line: 3,
        message: "the number -inf is not finite",
    },
    Case {
        file: "tests/bad/name_variant_escape.toml",
        args: &[],
        line: 13,
        message: "holds a path separator",
    },
    Case {
        file: "tests/bad/name_variant_dotdot.toml",
        args: &[],
        line: 13,
        message: "is `.` or `..`",
    },
    Case {
        file: "tests/bad/name_block_comma.toml",
        args: &[],
        line: 6,
        message: "holds `,` or `\"`",
    },
    Case {
        file: "tests/bad/name_block_quote.toml",
        args: &[],
        line: 6,
        message: "holds `,` or `\"`",
    },
    Case {
        file: "tests/bad/name_block_slash.toml",
        args: &[],
        line: 6,
        message: "holds a path separator",
    },
    Case {
        file: "tests/bad/name_loop_newline.toml",
        args: &[],
        line: 32,
        message: "holds a newline or another control character",
    },
    Case {
        file: "tests/bad/duplicate_loop.toml",
        args: &[],
        line: 33,
        message: "a second [[loop]] for the blocks [gain, sum] (the first is at line 29)",
    },
    Case {
        // Two delay policies for one loop: reported at the second, naming the first.
        file: "tests/bad/duplicate_loop_delays.toml",
        args: &[],
        line: 35,
        message: "a second [[loop]] for the blocks [gain, sum] (the first is at line 29): keep one policy per loop",
    },
    Case {
        file: "tests/bad/delay_wire_not_on_loop.toml",
        args: &[],
        line: 29,
        message: "loop `gain+sum`: the wire `src.out -> sum.a` (line 17) is not on the loop of [gain, sum], so delaying it cannot break the loop; set wire to one of the loop's wires: \"sum.out -> gain.in\" (line 21), \"gain.out -> sum.b\" (line 25)",
    },
    Case {
        file: "tests/bad/delay_wire_missing.toml",
        args: &[],
        line: 29,
        message: "loop `gain+sum`: there is no wire `gain.out -> sum.a` to delay; set wire to one of the loop's wires: \"sum.out -> gain.in\" (line 21)",
    },
    Case {
        file: "tests/bad/record_unknown_key.toml",
        args: &[],
        line: 12,
        message: "unknown key `signal` in [record] (did you mean `signals`?)",
    },
    Case {
        file: "tests/bad/param_ref_in_params.toml",
        args: &[],
        line: 4,
        message: "[params] values are literal",
    },
    Case {
        file: "tests/bad/software_camera_memory_bomb.toml",
        args: &[],
        line: 15,
        message: "need 4697620480 bytes of image buffers, more than the 1073741824 a block may hold: lower latency (at most 10 at this size)",
    },
    Case {
        file: "tests/bad/wire_delay_line_bomb.toml",
        args: &[],
        line: 17,
        message: "would hold 1000000 ticks × 524288 bytes = 524288000000 bytes, more than the 1073741824 one delay line may hold: lower the wire's delay",
    },
    Case {
        file: "tests/bad/pipeline_memory_bomb.toml",
        args: &[],
        line: 11,
        message: "more than the 1610612736 a pipeline may hold",
    },
    Case {
        file: "tests/bad/max_tracks_bomb.toml",
        args: &[],
        line: 8,
        message: "must be ≤ 10000, got 1000000000",
    },
    Case {
        file: "tests/bad/camera_latency_bomb.toml",
        args: &[],
        line: 8,
        message: "must be ≤ 1000000, got 1000000000",
    },
    Case {
        file: "tests/bad/patch_points_bomb.toml",
        args: &[],
        line: 8,
        message: "must be ≤ 100, got 100000",
    },
    Case {
        file: "tests/bad/recording_too_large.toml",
        args: &[],
        line: 2,
        message: "more than the 50000000 values a run may record",
    },
    Case {
        // A number TOML cannot hold arrives as text; it is reported as not finite.
        file: FIXED_POINT,
        args: &["--set", "k=1e400"],
        line: 4,
        message: "--set k=1e400: the number inf is not finite",
    },
    Case {
        file: "tests/bad/does_not_exist.toml",
        args: &[],
        line: 1,
        message: "cannot read the pipeline file",
    },
];

/// Checks one invocation of a catalog case; returns a description of what is wrong, if anything.
fn check_case(case: &Case, cmd: &str, out: &Out) -> Result<(), String> {
    let ctx = || {
        format!(
            "{} {cmd} {:?}\n--- stderr\n{}",
            case.file, case.args, out.stderr
        )
    };
    if out.code != 1 {
        return Err(format!("exit code {} instead of 1: {}", out.code, ctx()));
    }
    if out.stderr.contains("panicked") {
        return Err(format!("panicked: {}", ctx()));
    }
    let ds = diags(&out.stderr);
    let Some(first) = ds.first() else {
        return Err(format!("no FILE:LINE:COL: message line: {}", ctx()));
    };
    if first.file != case.file {
        return Err(format!("names file `{}`: {}", first.file, ctx()));
    }
    if first.line != case.line || first.col == 0 {
        return Err(format!(
            "points at {}:{} instead of line {}: {}",
            first.line,
            first.col,
            case.line,
            ctx()
        ));
    }
    if !first.message.contains(case.message) {
        return Err(format!("message lacks `{}`: {}", case.message, ctx()));
    }
    Ok(())
}

#[test]
fn bad_input_catalog() {
    // Every file in tests/bad/ is in the catalog (so a new bad file cannot go untested).
    let mut listed: Vec<String> = std::fs::read_dir(root().join("tests/bad"))
        .expect("tests/bad exists")
        .map(|e| format!("tests/bad/{}", e.unwrap().file_name().to_string_lossy()))
        .filter(|f| f.ends_with(".toml"))
        .collect();
    listed.sort();
    for f in &listed {
        assert!(
            CATALOG.iter().any(|c| c.file == f),
            "{f} is not in the catalog"
        );
    }

    let mut failures = Vec::new();
    for (i, case) in CATALOG.iter().enumerate() {
        // `run` with the case's arguments ...
        let dir = scratch(&format!("bad{i}"));
        let mut args: Vec<std::ffi::OsString> = vec!["run".into(), case.file.into()];
        args.extend(case.args.iter().map(Into::into));
        args.extend(["--quiet".into(), "--out".into(), dir.clone().into()]);
        let out = servoflow(&args);
        if let Err(e) = check_case(case, "run", &out) {
            failures.push(e);
        }
        // ... writes nothing,
        if dir.join("signals.csv").exists() {
            failures.push(format!("{}: run wrote outputs", case.file));
        }
        // ... and `validate` of the file cases reports the same.
        if case.args.is_empty() {
            let out = servoflow!("validate", case.file);
            if let Err(e) = check_case(case, "validate", &out) {
                failures.push(e);
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} catalog checks failed:\n\n{}",
        failures.len(),
        CATALOG.len(),
        failures.join("\n\n")
    );
}

#[test]
fn validate_collects_errors_from_several_files() {
    let out = servoflow!(
        "validate",
        "tests/bad/unknown_block_type.toml",
        FIXED_POINT,
        "tests/bad/zero_dt.toml"
    );
    out.expect_code(1, "validate of a mix of good and bad files");
    assert!(out.stderr.contains("tests/bad/unknown_block_type.toml:11:"));
    assert!(out.stderr.contains("tests/bad/zero_dt.toml:3:"));
    assert!(out.stdout.contains(&format!("{FIXED_POINT}: ok")));
}

#[test]
fn validate_accepts_good_files_with_their_variants() {
    let out = servoflow!("validate", FIXED_POINT, "tests/pipelines/std_blocks.toml");
    out.expect_code(0, "validate of good files");
    assert!(out.stdout.contains("1 variant"), "{}", out.stdout);
}

// ---------------------------------------------------------------------------------------------
// Determinism.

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

// ---------------------------------------------------------------------------------------------
// blocks, graph, --help.

#[test]
fn blocks_json_describes_the_standard_blocks() {
    let out = servoflow!("blocks", "--json");
    out.expect_code(0, "blocks --json");
    let v: serde_json::Value = serde_json::from_str(&out.stdout).expect("valid JSON");
    let all = v.as_array().expect("an array of block types");
    let get = |name: &str| {
        all.iter()
            .find(|b| b["type"] == name)
            .unwrap_or_else(|| panic!("`{name}` is not listed"))
    };
    let names = |list: &serde_json::Value| -> Vec<String> {
        list.as_array()
            .unwrap()
            .iter()
            .map(|p| p["name"].as_str().unwrap().to_string())
            .collect()
    };
    /// (type, inputs, outputs, params, feedthrough pairs)
    type Expected<'a> = (
        &'a str,
        &'a [&'a str],
        &'a [&'a str],
        &'a [&'a str],
        &'a [[&'a str; 2]],
    );
    let expected: [Expected; 5] = [
        ("constant", &[], &["out"], &["value"], &[]),
        ("gain", &["in"], &["out"], &["k"], &[["in", "out"]]),
        (
            "sum",
            &["a", "b"],
            &["out"],
            &["signs"],
            &[["a", "out"], ["b", "out"]],
        ),
        ("unit_delay", &["in"], &["out"], &["initial"], &[]),
        (
            "sine",
            &[],
            &["out"],
            &["amplitude", "omega", "phase", "offset"],
            &[],
        ),
    ];
    for (ty, ins, outs, params, ft) in expected {
        let b = get(ty);
        assert_eq!(names(&b["inputs"]), ins, "{ty} inputs");
        assert_eq!(names(&b["outputs"]), outs, "{ty} outputs");
        assert_eq!(names(&b["params"]), params, "{ty} params");
        for p in b["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .chain(b["outputs"].as_array().unwrap())
        {
            assert!(
                p["shape"].as_str().is_some_and(|s| s.starts_with("vector")),
                "{ty} port shape: {p}"
            );
            assert_eq!(p["kind"], "vector");
        }
        for p in b["params"].as_array().unwrap() {
            for key in ["type", "unit", "doc"] {
                assert!(
                    p[key].as_str().is_some_and(|s| !s.is_empty()),
                    "{ty}.{}: `{key}` missing in {p}",
                    p["name"]
                );
            }
            assert!(!p["default"].is_null(), "{ty}.{}: no default", p["name"]);
        }
        let pairs: Vec<[String; 2]> = b["feedthrough"]
            .as_array()
            .expect("feedthrough is a list")
            .iter()
            .map(|p| {
                [
                    p[0].as_str().unwrap().to_string(),
                    p[1].as_str().unwrap().to_string(),
                ]
            })
            .collect();
        let want: Vec<[String; 2]> = ft
            .iter()
            .map(|[a, b]| [a.to_string(), b.to_string()])
            .collect();
        assert_eq!(pairs, want, "{ty} feedthrough");
    }
    assert_eq!(
        get("sum")["params"][0]["default"],
        serde_json::json!([1.0, 1.0])
    );
    assert_eq!(get("gain")["params"][0]["type"], "float");

    // One type alone, as text and as JSON; an unknown type is an error with a suggestion.
    let one = servoflow!("blocks", "unit_delay", "--json");
    one.expect_code(0, "blocks unit_delay --json");
    let v: serde_json::Value = serde_json::from_str(&one.stdout).unwrap();
    assert_eq!(v["type"], "unit_delay");
    let text = servoflow!("blocks", "sum");
    text.expect_code(0, "blocks sum");
    assert!(
        text.stdout.contains("feedthrough: a -> out, b -> out"),
        "{}",
        text.stdout
    );
    let bad = servoflow!("blocks", "gian");
    bad.expect_code(1, "blocks gian");
    assert!(
        bad.stderr.contains("did you mean `gain`?"),
        "{}",
        bad.stderr
    );
}

#[test]
fn graph_prints_dot_and_mermaid_with_loops_marked() {
    let dot = servoflow!("graph", FIXED_POINT);
    dot.expect_code(0, "graph (dot)");
    assert!(dot.stdout.starts_with("digraph"), "{}", dot.stdout);
    assert!(dot.stdout.contains("\"sum\" -> \"gain\""));
    assert!(
        dot.stdout.contains("fixed_point"),
        "loop marked: {}",
        dot.stdout
    );
    assert!(dot.stdout.trim_end().ends_with('}'));

    let mm = servoflow!("graph", FIXED_POINT, "--format", "mermaid");
    mm.expect_code(0, "graph --format mermaid");
    assert!(mm.stdout.starts_with("flowchart LR"), "{}", mm.stdout);
    assert!(mm.stdout.contains("subgraph") && mm.stdout.contains("fixed_point"));
    assert!(mm.stdout.contains("sum -->"), "{}", mm.stdout);

    let delay = servoflow!(
        "graph",
        FIXED_POINT,
        "--variant",
        "delay",
        "--format",
        "dot"
    );
    delay.expect_code(0, "graph of the delay variant");
    assert!(delay.stdout.contains("delay policy"), "{}", delay.stdout);

    let bad = servoflow!("graph", UNRESOLVED);
    bad.expect_code(1, "graph of an invalid pipeline");
    assert!(bad.stderr.contains("algebraic loop"));

    let usage = servoflow!("graph", FIXED_POINT, "--format", "svg");
    usage.expect_code(2, "graph with an unknown format is a usage error");
}

#[test]
fn help_works_for_every_subcommand() {
    let top = servoflow!("--help");
    top.expect_code(0, "--help");
    // Every subcommand that `--help` lists (so new ones are covered too).
    let commands: Vec<String> = top
        .stdout
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    for cmd in ["run", "validate", "graph", "blocks"] {
        assert!(
            commands.iter().any(|c| c == cmd),
            "--help lists {cmd}: {commands:?}"
        );
    }
    for cmd in &commands {
        let cmd = cmd.as_str();
        let out = servoflow!(cmd, "--help");
        out.expect_code(0, &format!("{cmd} --help"));
        assert!(
            out.stdout.contains("Usage:"),
            "{cmd} --help:\n{}",
            out.stdout
        );
        let out = servoflow!("help", cmd);
        out.expect_code(0, &format!("help {cmd}"));
    }
    servoflow!("--version").expect_code(0, "--version");
}

#[test]
fn usage_errors_exit_with_code_two() {
    servoflow!().expect_code(2, "no subcommand");
    servoflow!("frobnicate").expect_code(2, "unknown subcommand");
    servoflow!("run").expect_code(2, "run without a file");
    servoflow!("validate").expect_code(2, "validate without a file");
    servoflow!("run", FIXED_POINT, "--seed", "-1").expect_code(2, "negative seed");
    let out = servoflow!("run", FIXED_POINT, "--set", "novalue");
    out.expect_code(2, "--set without =");
    assert!(out.stderr.contains("NAME=VALUE"), "{}", out.stderr);
}

#[test]
fn set_overrides_params_with_toml_values() {
    // --set k=0.25 (a float) and c=3 (an integer where a float is expected): c/(1-k) = 4.
    let dir = scratch("set");
    let out = servoflow!(
        "run",
        FIXED_POINT,
        "--set",
        "k=0.25",
        "--set",
        "c=3",
        "--quiet",
        "--out",
        &dir
    );
    out.expect_code(0, "run with --set");
    let (header, rows) = read_csv(&dir.join("signals.csv"));
    for y in column(&header, &rows, "sum.out") {
        assert!((y - 4.0).abs() < 1e-12, "sum.out = {y}");
    }
}

// ---------------------------------------------------------------------------------------------
// The documentation's pipeline examples are valid pipelines.

/// The ```toml blocks of a Markdown file.
fn toml_blocks(md: &str) -> Vec<String> {
    let text = std::fs::read_to_string(root().join(md)).expect("the doc exists");
    let mut blocks = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        match (&mut cur, line.trim_start()) {
            (None, l) if l.starts_with("```toml") => cur = Some(String::new()),
            (Some(_), l) if l.starts_with("```") => blocks.extend(cur.take()),
            (Some(b), _) => {
                b.push_str(line);
                b.push('\n');
            }
            _ => {}
        }
    }
    blocks
}

#[test]
fn documented_pipelines_validate_and_run() {
    let readme = toml_blocks("README.md");
    let format = toml_blocks("docs/pipeline-format.md");
    assert!(!readme.is_empty() && format.len() >= 2);
    // The format page's second example overlays its first.
    let cases = [
        ("readme", readme[0].clone()),
        ("format", format[0].clone()),
        ("format-variants", format[0].clone() + &format[1]),
    ];
    let dir = scratch("docs");
    for (name, text) in cases {
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out = servoflow!("validate", &file);
        out.expect_code(0, &format!("validate of the {name} example"));
        let variants: Vec<String> = text
            .lines()
            .filter_map(|l| l.strip_prefix("[variants."))
            .filter_map(|l| l.split(['.', ']']).next().map(str::to_string))
            .collect();
        for v in std::iter::once(None).chain(variants.iter().map(Some)) {
            let out_dir = dir.join(format!("{name}-{}", v.map_or("base", |v| v.as_str())));
            let mut args: Vec<std::ffi::OsString> = vec!["run".into(), file.clone().into()];
            if let Some(v) = v {
                args.extend(["--variant".into(), v.into()]);
            }
            args.extend(["--quiet".into(), "--out".into(), out_dir.into()]);
            servoflow(&args).expect_code(0, &format!("run of the {name} example, variant {v:?}"));
        }
    }
}
