//! Algebraic loop acceptance: constant c → sum.a, sum.out → gain.in, gain.out → sum.b, k = 0.5.

use super::*;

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
