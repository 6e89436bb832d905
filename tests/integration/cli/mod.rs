//! End-to-end tests of the `servoflow` binary: the acceptance tests of the framework issue
//! (algebraic loops, the bad-input catalog in `tests/bad/`, determinism) and the CLI's
//! `blocks`, `graph` and `--help` surfaces, one file per concern; this file holds the helpers they
//! share (running the binary, scratch folders, parsing diagnostics and `signals.csv`).

use std::path::{Path, PathBuf};

use crate::common::{root, run as servoflow, Out};

/// `servoflow!("run", file, "--out", dir)`: any mix of `&str`, `String` and paths.
macro_rules! servoflow {
    ($($arg:expr),* $(,)?) => {{
        let args: Vec<std::ffi::OsString> = vec![$(std::ffi::OsString::from($arg)),*];
        servoflow(args)
    }};
}

/// A fresh, empty folder for one CLI test.
fn scratch(name: &str) -> PathBuf {
    crate::common::scratch("cli", name)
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

/// The pipeline whose algebraic loop has no policy (constant c → sum.a, sum.out → gain.in,
/// gain.out → sum.b, k = 0.5).
const UNRESOLVED: &str = "tests/pipelines/loop_unresolved.toml";
/// The same loop with a `fixed_point` policy.
const FIXED_POINT: &str = "tests/pipelines/loop_fixed_point.toml";
/// c / (1 − k) with c = 1, k = 0.5.
const LOOP_VALUE: f64 = 2.0;

mod bad_input;
mod describe;
mod doc_examples;
mod loops;
mod runs;
