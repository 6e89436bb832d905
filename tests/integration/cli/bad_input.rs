//! The bad-input catalog: every case exits 1 with a `FILE:LINE:COL: message` at the offending
//! line, and writes nothing.

use super::*;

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
        file: "tests/bad/optical_flow_memory_bomb.toml",
        args: &[],
        line: 21,
        message: "the LK pyramids and the feature search of a 8023×8023 px crop need 2603815778 bytes, more than the 1073741824 a block may hold: lower roi_half_px",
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
        file: "tests/bad/lk_min_tracks_zero.toml",
        args: &[],
        line: 8,
        message: "must be ≥ 1, got 0",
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
