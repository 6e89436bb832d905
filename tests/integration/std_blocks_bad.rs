//! Bad standard-block parameters, in the style of the `cli` catalog: each inline pipeline fails
//! `servoflow validate` (and `run`) with exit code 1 and a first `FILE:LINE:COL: message` at the
//! offending value's line, saying what to change.

use std::path::PathBuf;

struct Case {
    /// Name of the scratch file.
    name: &'static str,
    /// The pipeline's `[blocks.b]` body (the rest is a fixed header: `[run] dt = 0.01`).
    block: &'static str,
    /// Wires and other blocks after it.
    rest: &'static str,
    /// Text of the line the first diagnostic must point at.
    line_with: &'static str,
    /// Expected in that diagnostic's message.
    message: &'static str,
}

const HEADER: &str = "[run]\ndt = 0.01\nduration = 0.1\n\n[blocks.src]\ntype = \"constant\"\nvalue = 1.0\n\n[blocks.b]\n";
const WIRE_IN: &str = "\n[[wire]]\nfrom = \"src.out\"\nto = \"b.in\"\n";

const CASES: &[Case] = &[
    Case {
        name: "den0_zero",
        block: "type = \"transfer_function\"\nnum = [1.0]\nden = [0.0, 1.0]\n",
        rest: WIRE_IN,
        line_with: "den = [0.0, 1.0]",
        message: "den[0] = 0: the leading denominator coefficient must be non-zero",
    },
    Case {
        name: "saturation_lower_above_upper",
        block: "type = \"saturation\"\nlower = 2.0\nupper = 1.0\n",
        rest: WIRE_IN,
        line_with: "upper = 1.0",
        message: "lower = 2 > upper = 1",
    },
    Case {
        name: "integrator_lower_above_upper",
        block: "type = \"integrator\"\nlower = 0.5\nupper = -0.5\n",
        rest: WIRE_IN,
        line_with: "upper = -0.5",
        message: "lower = 0.5 > upper = -0.5",
    },
    Case {
        name: "negative_sigma",
        block: "type = \"white_noise\"\nsigma = -1.0\n",
        rest: "",
        line_with: "sigma = -1.0",
        message: "must be ≥ 0, got -1",
    },
    Case {
        name: "delay_not_whole_ticks",
        block: "type = \"transport_delay\"\ndelay = 0.015\n",
        rest: WIRE_IN,
        line_with: "delay = 0.015",
        message: "not a whole number of ticks: use a multiple of dt such as 0.01 or 0.02 (it is refused, not rounded)",
    },
    Case {
        // 0.05 s is 5 base ticks but 2.5 ticks of the block's own 0.02 s period.
        name: "delay_not_whole_block_ticks",
        block: "type = \"transport_delay\"\nsample_period = 0.02\ndelay = 0.05\n",
        rest: WIRE_IN,
        line_with: "delay = 0.05",
        message: "2.5 ticks of dt = 0.02 s",
    },
    Case {
        name: "lookup_not_increasing",
        block: "type = \"lookup_table\"\nx = [0.0, 2.0, 1.0]\ny = [0.0, 1.0, 2.0]\n",
        rest: WIRE_IN,
        line_with: "x = [0.0, 2.0, 1.0]",
        message: "breakpoints must be strictly increasing: x[2] = 1 ≤ x[1] = 2",
    },
    Case {
        name: "state_space_dimensions",
        block: "type = \"state_space\"\na = [[1.0, 0.1], [0.0, 1.0]]\nb = [[0.0], [0.1]]\nc = [[1.0, 0.0, 0.0]]\n",
        rest: WIRE_IN,
        line_with: "c = [[1.0, 0.0, 0.0]]",
        message: "row 0 has 3 columns, expected 2",
    },
    Case {
        name: "mux_fractional_size",
        block: "type = \"mux\"\nsizes = [2, 1.5]\n",
        rest: "",
        line_with: "sizes = [2, 1.5]",
        message: "element 1 must be a whole number, got 1.5",
    },
    Case {
        name: "rate_limiter_positive_falling",
        block: "type = \"rate_limiter\"\nfalling = 1.0\n",
        rest: WIRE_IN,
        line_with: "falling = 1.0",
        message: "must be < 0, got 1",
    },
    Case {
        name: "pid_lower_above_upper",
        block: "type = \"pid\"\nlower = 1.0\nupper = -1.0\n",
        rest: WIRE_IN,
        line_with: "upper = -1.0",
        message: "lower = 1 > upper = -1",
    },
];

fn scratch() -> PathBuf {
    crate::common::scratch("std_blocks_bad", "cases")
}

/// Checks one command's output; returns what is wrong, if anything.
fn check(case: &Case, file: &str, text: &str, out: &std::process::Output) -> Result<(), String> {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let ctx = || format!("{}:\n{text}\n--- stderr\n{stderr}", case.name);
    if out.status.code() != Some(1) || stderr.contains("panicked") {
        return Err(format!("exit {:?}: {}", out.status.code(), ctx()));
    }
    let want_line = text
        .lines()
        .position(|l| l == case.line_with)
        .expect("the case's line is in its file")
        + 1;
    let first = stderr
        .lines()
        .find(|l| l.starts_with(file))
        .ok_or_else(|| format!("no FILE:LINE:COL: diagnostic: {}", ctx()))?;
    let mut parts = first[file.len() + 1..].splitn(3, ':');
    let line: usize = parts.next().and_then(|l| l.parse().ok()).unwrap_or(0);
    let col: usize = parts.next().and_then(|c| c.parse().ok()).unwrap_or(0);
    let message = parts.next().unwrap_or("");
    if line != want_line || col == 0 {
        return Err(format!(
            "points at {line}:{col}, not line {want_line}: {}",
            ctx()
        ));
    }
    if !message.contains(case.message) {
        return Err(format!("message lacks `{}`: {}", case.message, ctx()));
    }
    Ok(())
}

#[test]
fn bad_standard_block_params_are_reported_at_their_value() {
    let dir = scratch();
    let mut failures = Vec::new();
    for case in CASES {
        let text = format!("{HEADER}{}{}", case.block, case.rest);
        let path = dir.join(format!("{}.toml", case.name));
        std::fs::write(&path, &text).expect("write the case");
        let file = path.to_string_lossy().into_owned();
        for cmd in ["validate", "run"] {
            let mut c = crate::common::command([cmd]);
            c.arg(&path);
            if cmd == "run" {
                c.arg("--quiet").arg("--out").arg(dir.join(case.name));
            }
            let out = c.output().expect("the servoflow binary runs");
            if let Err(e) = check(case, &file, &text, &out) {
                failures.push(format!("{cmd} {e}"));
            }
        }
        if dir.join(case.name).join("signals.csv").exists() {
            failures.push(format!("{}: run wrote outputs", case.name));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} checks failed:\n\n{}",
        failures.len(),
        2 * CASES.len(),
        failures.join("\n\n")
    );
}
