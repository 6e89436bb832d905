//! `blocks`, `graph`, `--help`, usage errors and `--set`.

use super::*;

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
