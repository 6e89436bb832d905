//! Docs as tests: every `servoflow` command quoted in a shell block of README.md and docs/*.md is
//! run with the built binary (in order, in one scratch folder that links the repository's files, so
//! `plot runs/r1-base` finds the run before it), and the figures the docs quote in their result
//! tables are compared with what the binary writes.
//!
//! Not run: the commands of `SKIPPED` (long or machine-dependent, each with its reason). Timings quoted in prose
//! ("2.3 s", "0.6 s") are machine-dependent and not compared. Figures: within half a unit of the
//! last printed decimal (the docs round, the binary prints the full values in summary.json).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::common::root;

/// One quoted command: where it is and its arguments (a shell word list, comment removed).
struct Quoted {
    file: String,
    line: usize,
    args: String,
}

const PREFIXES: [&str; 3] = [
    "cargo run --release -- ",
    "target/release/servoflow ",
    "servoflow ",
];

/// The servoflow commands of the shell blocks of one Markdown file; backslash continuations joined.
fn quoted_commands(file: &str) -> Vec<Quoted> {
    let text = std::fs::read_to_string(root().join(file)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut i = 0;
    while i < lines.len() {
        let l = lines[i].trim();
        if let Some(lang) = l.strip_prefix("```") {
            in_sh = !in_sh && matches!(lang, "sh" | "bash" | "console");
            i += 1;
            continue;
        }
        let start = i;
        let mut cmd = l.to_string();
        while cmd.ends_with('\\') && i + 1 < lines.len() {
            cmd.pop();
            i += 1;
            cmd.push(' ');
            cmd.push_str(lines[i].trim());
        }
        i += 1;
        if !in_sh {
            continue;
        }
        let Some(args) = PREFIXES.iter().find_map(|p| cmd.strip_prefix(p)) else {
            continue;
        };
        // A trailing comment starts at " #" (no quoted argument in the docs contains one).
        let args = args.split(" #").next().unwrap_or("").trim().to_string();
        out.push(Quoted {
            file: file.to_string(),
            line: start + 1,
            args,
        });
    }
    out
}

fn doc_files() -> Vec<String> {
    let mut files = vec!["README.md".to_string()];
    let mut docs: Vec<String> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .filter_map(|e| {
            let n = e.ok()?.file_name().into_string().ok()?;
            n.ends_with(".md").then(|| format!("docs/{n}"))
        })
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// A scratch folder whose entries link to the repository's (without `target`, `runs`, `.git`), so
/// commands write their `runs/` there and read the shipped pipelines.
fn scratch(name: &str) -> PathBuf {
    let dir = crate::common::scratch("doc_commands", name);
    for e in std::fs::read_dir(root()).unwrap() {
        let e = e.unwrap();
        let n = e.file_name();
        if ["target", "runs", ".git"].iter().any(|x| n == *x) {
            continue;
        }
        std::os::unix::fs::symlink(e.path(), dir.join(&n)).unwrap();
    }
    dir
}

fn run_in(dir: &Path, args: &str) -> std::process::Output {
    Command::new("sh")
        .arg("-c")
        .arg(format!("\"$SERVOFLOW\" {args}"))
        .env("SERVOFLOW", env!("CARGO_BIN_EXE_servoflow"))
        .current_dir(dir)
        .output()
        .unwrap()
}

/// Commands not run, by prefix, with the reason.
const SKIPPED: [(&str, &str); 2] = [
    (
        "bench",
        "machine-dependent timings, minutes on a loaded machine",
    ),
    (
        "merge runs/mc/",
        "merges the shards of the GNU parallel line before it: 4 × 1024-seed ablations, minutes",
    ),
];

#[test]
fn every_quoted_command_runs() {
    let dir = scratch("doc-commands");
    let mut ran = 0;
    for q in doc_files().iter().flat_map(|f| quoted_commands(f)) {
        if let Some(why) = SKIPPED
            .iter()
            .find_map(|(p, why)| q.args.starts_with(p).then_some(why))
        {
            eprintln!(
                "{}:{}: not run ({why}): servoflow {}",
                q.file, q.line, q.args
            );
            continue;
        }
        let out = run_in(&dir, &q.args);
        assert!(
            out.status.success(),
            "{}:{}: `servoflow {}` exited with {:?}:\n{}",
            q.file,
            q.line,
            q.args,
            out.status.code(),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!out.stdout.is_empty(), "{}:{}: no output", q.file, q.line);
        ran += 1;
    }
    assert!(ran >= 25, "only {ran} quoted commands found");
    // What the README says the first command writes.
    let base = std::fs::read_to_string(dir.join("runs/r1-base/summary.json")).unwrap();
    let base: serde_json::Value = serde_json::from_str(&base).unwrap();
    // docs/pipeline-format.md lists `variant` in summary.json: `base` for the base pipeline.
    assert_eq!(base["variant"], "base");
    assert!(dir.join("runs/classical/signals.csv").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The rows `| \`variant\` | … |` of the first table after `heading` in `file`, as (variant, cells).
fn table_rows(file: &str, heading: &str) -> Vec<(String, Vec<String>)> {
    let text = std::fs::read_to_string(root().join(file)).unwrap();
    let after = &text[text
        .find(heading)
        .unwrap_or_else(|| panic!("{file}: no `{heading}`"))..];
    let mut rows = Vec::new();
    let mut in_table = false;
    for l in after.lines() {
        if l.starts_with('|') {
            in_table = true;
            let cells: Vec<String> = l
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect();
            if let Some(v) = cells[0].strip_prefix('`').and_then(|c| c.strip_suffix('`')) {
                rows.push((v.to_string(), cells));
            }
        } else if in_table {
            break;
        }
    }
    rows
}

fn summary(dir: &Path, args: &str) -> serde_json::Value {
    let out = run_in(dir, &format!("{args} --out runs/fig"));
    assert!(out.status.success(), "servoflow {args}");
    let s = std::fs::read_to_string(dir.join("runs/fig/summary.json")).unwrap();
    serde_json::from_str(&s).unwrap()
}

fn num(cell: &str) -> (f64, f64) {
    let c = cell.trim_matches('*');
    let decimals = c.split('.').nth(1).map_or(0, str::len) as i32;
    (c.parse().unwrap(), 0.5 * 10f64.powi(-decimals))
}

fn check(what: &str, cell: &str, got: f64) {
    let (want, tol) = num(cell);
    assert!(
        (got - want).abs() <= tol + 1e-12,
        "{what}: the docs say {cell}, the binary gives {got}"
    );
}

#[test]
fn reproducing_the_paper_r1_table_matches_the_binary() {
    let dir = scratch("doc-r1-table");
    let rows = table_rows(
        "docs/reproducing-the-paper.md",
        "## Scenario R1, geometric mode",
    );
    assert_eq!(rows.len(), 6);
    for (variant, cells) in rows {
        let s = summary(&dir, &format!("run pipelines/r1.toml --variant {variant}"));
        let e = &s["error_norm_px"];
        for (col, key) in [(2, "max"), (3, "mean"), (4, "rms")] {
            check(
                &format!("r1 {variant} {key}"),
                &cells[col],
                e[key].as_f64().unwrap(),
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reproducing_the_paper_image_table_matches_the_binary() {
    let dir = scratch("doc-paper-table");
    let rows = table_rows(
        "docs/reproducing-the-paper.md",
        "## Scenario R1 with images",
    );
    assert_eq!(rows.len(), 6);
    for (variant, cells) in rows {
        let s = summary(
            &dir,
            &format!("run pipelines/paper.toml --variant {variant}"),
        );
        let e = &s["error_norm_px"];
        for (col, key) in [(1, "max"), (2, "mean"), (3, "rms")] {
            let what = format!("paper {variant} {key}");
            check(&what, &cells[col], e[key].as_f64().unwrap());
        }
        if let Some((lo, hi)) = cells[4].trim_matches('*').split_once('–') {
            let z = &s["true_depth_m"];
            check(
                &format!("paper {variant} Z min"),
                lo,
                z["min"].as_f64().unwrap(),
            );
            check(
                &format!("paper {variant} Z max"),
                hi,
                z["max"].as_f64().unwrap(),
            );
        }
        let g = summary(&dir, &format!("run pipelines/r1.toml --variant {variant}"));
        check(
            &format!("geometric {variant} mean"),
            &cells[5],
            g["error_norm_px"]["mean"].as_f64().unwrap(),
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
