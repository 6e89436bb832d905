//! End-to-end tests of the `servoflow` binary: the acceptance tests of the framework issue
//! (algebraic loops, the bad-input catalog in `tests/bad/`, determinism) and the CLI's
//! `blocks`, `graph` and `--help` surfaces, one file per concern; this file holds the helpers they
//! share (running the binary, scratch folders, parsing diagnostics and `signals.csv`).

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
