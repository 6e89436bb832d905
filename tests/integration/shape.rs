//! The code-shape rule (issue 11, docs/style): no non-test function over [`FN_LINES`] lines and no
//! file over [`FILE_LINES`] lines, except the few in [`LONG_FNS`] and [`LONG_FILES`], each with
//! its reason. An allow-list entry that is no longer needed fails too, so the lists only shrink.
//!
//! The same scan as `scripts/long_fns.py` (which lists the long functions for a person): every
//! `.rs` file under crates/, src/, tests/, examples/ and benches/; comments, strings and char
//! literals blanked; each `fn` with a body counted from its `fn` line to its closing brace. Test
//! code is a file under a `tests/` or `benches/` folder or declared by `#[cfg(test)] mod x;`, an
//! item under `#[cfg(test)]`, or a `#[test]` function.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The longest a non-test function may be (lines, `fn` line to closing brace).
const FN_LINES: usize = 100;
/// The longest a file may be (lines).
const FILE_LINES: usize = 650;

/// Functions allowed over [`FN_LINES`]: (file, function, reason).
const LONG_FNS: &[(&str, &str, &str)] = &[];

/// Files allowed over [`FILE_LINES`]: (file, reason).
const LONG_FILES: &[(&str, &str)] = &[
    (
        "crates/servoflow-ibvs/tests/mutants/velocity_fusion.rs",
        "test code: the mutant-killing tests of velocity_fusion, one per branch, read in its order; \
         the mutation work (issue 17) extends it",
    ),
    (
        "tests/integration/r1.rs",
        "test code: scenario R1 against the reference traces; docs/testing.md's options table cites \
         its tests as tests/integration/r1.rs::NAME (checked by options.rs), so they stay in it",
    ),
];

/// The folders scanned, from the repository root.
const DIRS: [&str; 5] = ["crates", "src", "tests", "examples", "benches"];

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.rs` file under `dir` (no `target` folders), sorted.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd.map(|e| e.unwrap().path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            if p.file_name().is_some_and(|n| n != "target") {
                rust_files(&p, out);
            }
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn is_ident(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// The source with comments and the contents of string and char literals replaced by spaces
/// (newlines kept, so offsets and lines stay valid).
fn blank_code(text: &str) -> Vec<u8> {
    let src = text.as_bytes();
    let mut out = src.to_vec();
    let blank = |out: &mut Vec<u8>, a: usize, b: usize| {
        for c in &mut out[a..b.min(src.len())] {
            if *c != b'\n' {
                *c = b' ';
            }
        }
    };
    let (n, mut i) = (src.len(), 0);
    while i < n {
        let c = src[i];
        let next = src.get(i + 1).copied().unwrap_or(0);
        let word_start = i == 0 || !is_ident(src[i - 1]);
        if c == b'/' && next == b'/' {
            let j = src[i..]
                .iter()
                .position(|&b| b == b'\n')
                .map_or(n, |k| i + k);
            blank(&mut out, i, j);
            i = j;
        } else if c == b'/' && next == b'*' {
            let (mut depth, mut j) = (1, i + 2);
            while j < n && depth > 0 {
                if src[j..].starts_with(b"/*") {
                    (depth, j) = (depth + 1, j + 2);
                } else if src[j..].starts_with(b"*/") {
                    (depth, j) = (depth - 1, j + 2);
                } else {
                    j += 1;
                }
            }
            blank(&mut out, i, j);
            i = j;
        } else if word_start && (c == b'r' || (c == b'b' && next == b'r')) && raw_start(src, i) {
            let mut j = i + if c == b'b' { 2 } else { 1 };
            let hashes = src[j..].iter().take_while(|&&b| b == b'#').count();
            j += hashes + 1;
            let mut close = vec![b'"'];
            close.extend(std::iter::repeat_n(b'#', hashes));
            let end = src[j..]
                .windows(close.len())
                .position(|w| w == close.as_slice())
                .map_or(n, |k| j + k);
            blank(&mut out, j, end);
            i = end + close.len();
        } else if c == b'"' || (word_start && c == b'b' && next == b'"') {
            let mut j = i + if c == b'b' { 2 } else { 1 };
            while j < n && src[j] != b'"' {
                j += if src[j] == b'\\' { 2 } else { 1 };
            }
            blank(&mut out, i + 1 + (c == b'b') as usize, j);
            i = j + 1;
        } else if c == b'\'' {
            i = char_literal(src, i).map_or(i + 1, |end| {
                blank(&mut out, i + 1, end - 1);
                end
            });
        } else {
            i += 1;
        }
    }
    out
}

/// Whether a raw string (`r"`, `r#"`, `br"`, …) starts at `i`.
fn raw_start(src: &[u8], i: usize) -> bool {
    let j = i + if src[i] == b'b' { 2 } else { 1 };
    let hashes = src[j..].iter().take_while(|&&b| b == b'#').count();
    src.get(j + hashes) == Some(&b'"')
}

/// The end (one past the closing quote) of a char literal at `i`, or `None` for a lifetime.
fn char_literal(src: &[u8], i: usize) -> Option<usize> {
    let next = *src.get(i + 1)?;
    if next == b'\\' {
        let close = src[i + 3..].iter().take(10).position(|&b| b == b'\'')?;
        return Some(i + 3 + close + 1);
    }
    let len = match next {
        b if b < 0x80 => 1,
        b if b >= 0xF0 => 4,
        b if b >= 0xE0 => 3,
        _ => 2,
    };
    (next != b'\'' && src.get(i + 1 + len) == Some(&b'\'')).then_some(i + 2 + len)
}

/// The offset of the `}` matching the `{` at `open`.
fn matching_brace(code: &[u8], open: usize) -> usize {
    let mut depth = 0usize;
    for (k, &c) in code.iter().enumerate().skip(open) {
        if c == b'{' {
            depth += 1;
        } else if c == b'}' {
            depth -= 1;
            if depth == 0 {
                return k;
            }
        }
    }
    code.len().saturating_sub(1)
}

/// The body's `{` of the fn whose signature starts at `from`; `None` for a declaration (`;`).
fn body_open(code: &[u8], from: usize) -> Option<usize> {
    let mut depth = 0i32;
    for (k, &c) in code.iter().enumerate().skip(from) {
        match c {
            b'(' | b'[' => depth += 1,
            b')' | b']' => depth -= 1,
            b'{' if depth == 0 => return Some(k),
            b';' if depth == 0 => return None,
            _ => {}
        }
    }
    None
}

/// The byte spans of items marked `#[cfg(test)]` that have a body.
fn test_spans(code: &[u8]) -> Vec<(usize, usize)> {
    let pat = b"#[cfg(test)]";
    let mut spans = vec![];
    for start in (0..code.len()).filter(|&i| code[i..].starts_with(pat)) {
        let k = (start + pat.len()..code.len()).find(|&k| matches!(code[k], b'{' | b';'));
        if let Some(k) = k.filter(|&k| code[k] == b'{') {
            spans.push((start, matching_brace(code, k)));
        }
    }
    spans
}

/// One function with a body: its name, first line, length (lines) and whether it is test code.
struct Func {
    name: String,
    line: usize,
    lines: usize,
    test: bool,
}

/// Every function with a body in `text`; all are test code when `test_file`.
fn functions(text: &str, test_file: bool) -> Vec<Func> {
    let code = blank_code(text);
    let line_at = |off: usize| code[..off].iter().filter(|&&b| b == b'\n').count() + 1;
    let spans = test_spans(&code);
    let mut out = vec![];
    let mut i = 0;
    while let Some(k) = code[i..]
        .windows(3)
        .position(|w| w[..2] == *b"fn" && w[2] == b' ')
    {
        let at = i + k;
        i = at + 3;
        if at > 0 && is_ident(code[at - 1]) {
            continue;
        }
        let name_len = code[i..].iter().take_while(|&&b| is_ident(b)).count();
        if name_len == 0 {
            continue;
        }
        let name = String::from_utf8_lossy(&code[i..i + name_len]).into_owned();
        let Some(open) = body_open(&code, i + name_len) else {
            continue;
        };
        let close = matching_brace(&code, open);
        // Attributes just above the fn: back to the previous `;`, `}` or blank line.
        let above = String::from_utf8_lossy(&code[at.saturating_sub(400)..at]).into_owned();
        let above = above.rsplit(['}', ';']).next().unwrap_or("");
        let above = above.rsplit("\n\n").next().unwrap_or("");
        let test = test_file
            || spans.iter().any(|&(a, b)| a <= at && at <= b)
            || above.contains("#[test]");
        out.push(Func {
            name,
            line: line_at(at),
            lines: line_at(close) - line_at(at) + 1,
            test,
        });
    }
    out
}

/// Files that hold only test code: under a `tests/` or `benches/` folder, or declared by a
/// `#[cfg(test)] mod x;` (as `x.rs` or `x/mod.rs` in the folder the declaring file owns).
fn test_files(files: &[(String, String)]) -> BTreeSet<String> {
    let mut tests: BTreeSet<String> = files
        .iter()
        .map(|(f, _)| f)
        .filter(|f| {
            let dirs: Vec<&str> = f.split('/').collect();
            dirs[..dirs.len() - 1]
                .iter()
                .any(|d| *d == "tests" || *d == "benches")
        })
        .cloned()
        .collect();
    for (f, text) in files {
        let code = String::from_utf8_lossy(&blank_code(text)).into_owned();
        let (dir, file) = f.rsplit_once('/').unwrap_or(("", f));
        let stem = file.trim_end_matches(".rs");
        let own = if matches!(stem, "mod" | "lib" | "main") {
            dir.to_string()
        } else {
            format!("{dir}/{stem}")
        };
        for part in code.split("#[cfg(test)]").skip(1) {
            let decl = part.trim_start();
            let decl = decl.strip_prefix("pub(crate) ").unwrap_or(decl);
            let decl = decl.strip_prefix("pub ").unwrap_or(decl);
            let Some(rest) = decl.strip_prefix("mod ") else {
                continue;
            };
            let name: String = rest.chars().take_while(|c| is_ident(*c as u8)).collect();
            if rest[name.len()..].trim_start().starts_with(';') {
                tests.insert(format!("{own}/{name}.rs"));
                tests.insert(format!("{own}/{name}/mod.rs"));
            }
        }
    }
    tests
}

/// Every scanned file, relative to the root with `/` separators, and its text.
fn sources() -> Vec<(String, String)> {
    let mut paths = vec![];
    for d in DIRS {
        rust_files(&root().join(d), &mut paths);
    }
    paths
        .into_iter()
        .map(|p| {
            let rel = p
                .strip_prefix(root())
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            let text = std::fs::read_to_string(&p).unwrap();
            (rel, text)
        })
        .collect()
}

#[test]
fn no_function_or_file_is_over_the_limit_unless_allowed_with_a_reason() {
    let files = sources();
    assert!(
        files.len() > 100,
        "the scan found only {} files",
        files.len()
    );
    let tests = test_files(&files);
    let mut problems = vec![];
    let (mut used_fns, mut used_files) = (BTreeSet::new(), BTreeSet::new());
    for (path, text) in &files {
        for f in functions(text, tests.contains(path)) {
            if f.test || f.lines <= FN_LINES {
                continue;
            }
            if LONG_FNS.iter().any(|(p, n, _)| p == path && *n == f.name) {
                used_fns.insert((path.clone(), f.name.clone()));
                continue;
            }
            problems.push(format!(
                "{path}:{}: fn `{}` has {} lines (limit {FN_LINES}): split it into named steps",
                f.line, f.name, f.lines
            ));
        }
        let lines = text.lines().count();
        if lines > FILE_LINES {
            if LONG_FILES.iter().any(|(p, _)| p == path) {
                used_files.insert(path.clone());
            } else {
                problems.push(format!(
                    "{path}: {lines} lines (limit {FILE_LINES}): split it by concern"
                ));
            }
        }
    }
    for (p, n, _) in LONG_FNS {
        if !used_fns.contains(&(p.to_string(), n.to_string())) {
            problems.push(format!(
                "{p}: fn `{n}` is in LONG_FNS of tests/integration/shape.rs but no longer over \
                 {FN_LINES} lines (or gone): remove its entry"
            ));
        }
    }
    for (p, _) in LONG_FILES {
        if !used_files.contains(*p) {
            problems.push(format!(
                "{p} is in LONG_FILES of tests/integration/shape.rs but no longer over \
                 {FILE_LINES} lines (or gone): remove its entry"
            ));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_scan_skips_comments_strings_chars_and_test_code() {
    let text = r##"
// fn in_comment() { {{{ }
/* fn in_block() { /* nested { */ } */
fn real(x: &str) -> char {
    let _s = "fn in_string() { {{";
    let _r = r#"fn in_raw() { " {"#;
    let _c = '{';
    let _l: &'static str = "}";
    'x'
}
fn decl_only();
#[cfg(test)]
mod tests {
    fn helper() {
    }
}
#[test]
fn a_test() {}
"##;
    let fs = functions(text, false);
    let got: Vec<(&str, usize, usize, bool)> = fs
        .iter()
        .map(|f| (f.name.as_str(), f.line, f.lines, f.test))
        .collect();
    assert_eq!(
        got,
        [
            ("real", 4, 7, false),
            ("helper", 14, 2, true),
            ("a_test", 18, 1, true)
        ]
    );
}
