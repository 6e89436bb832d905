//! What the integration test modules share: the repository root, running the `servoflow` binary
//! as a user would (from the root), fresh scratch folders and the fenced blocks of a Markdown page.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (paths in the tests are relative to it, as a user would type them).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// What one run of the binary gave.
pub struct Out {
    /// Exit code (−1 when killed by a signal).
    pub code: i32,
    /// Standard output, lossily decoded.
    pub stdout: String,
    /// Standard error, lossily decoded.
    pub stderr: String,
}

impl Out {
    /// Fails unless the exit code is `code` and nothing panicked, showing everything the binary
    /// printed, so a failing assertion says why.
    #[track_caller]
    pub fn expect_code(&self, code: i32, what: &str) -> &Self {
        assert_eq!(
            self.code, code,
            "{what}: expected exit code {code}, got {}\n--- stdout\n{}\n--- stderr\n{}",
            self.code, self.stdout, self.stderr
        );
        self.expect_no_panic(what)
    }

    /// Fails if the binary panicked (whatever its exit code).
    #[track_caller]
    pub fn expect_no_panic(&self, what: &str) -> &Self {
        assert!(
            !self.stderr.contains("panicked"),
            "{what}: the binary panicked\n{}",
            self.stderr
        );
        self
    }
}

/// A `servoflow ARGS...` command, to be run from the repository root.
pub fn command<I, S>(args: I) -> Command
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let mut c = Command::new(env!("CARGO_BIN_EXE_servoflow"));
    c.args(args).current_dir(root());
    c
}

/// Runs `servoflow ARGS...` from the repository root and returns its exit code and output.
pub fn run<I, S>(args: I) -> Out
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let out = command(args).output().expect("the servoflow binary runs");
    Out {
        code: out.status.code().unwrap_or(-1),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

/// A fresh, empty folder `group/name` under cargo's scratch directory for integration tests.
pub fn scratch(group: &str, name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(group)
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// The bodies of the fenced blocks of language `lang` (```` ```toml ````, say) of a Markdown file
/// of the repository.
pub fn fenced_blocks(md: &str, lang: &str) -> Vec<String> {
    let text = std::fs::read_to_string(root().join(md)).expect("the doc exists");
    let fence = format!("```{lang}");
    let mut blocks = Vec::new();
    let mut cur: Option<String> = None;
    for line in text.lines() {
        match (&mut cur, line.trim_start()) {
            (None, l) if l.starts_with(&fence) => cur = Some(String::new()),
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
