#!/usr/bin/env python3
"""List the Rust functions longer than N lines and the files longer than M lines.

The code-shape rule of docs/style (issue 11): no function over ~100 lines, no file over ~600
lines without a reason. This script reads every `.rs` file under crates/, src/, tests/,
examples/ and benches/ (from the repository root, or the folder given with --root), finds each
`fn` item outside comments and string literals, matches its body's braces (skipping strings,
raw strings, char literals and comments) and counts the lines from the `fn` line to the closing
brace, both included. A function is a *test* function when it is in a test file (a `tests/`
folder, a `benches/` folder, or a file a `#[cfg(test)] mod x;` declares), inside a
`#[cfg(test)]` item, or marked `#[test]`.

Usage:
  scripts/long_fns.py                     # functions > 100 lines, files > 600 lines
  scripts/long_fns.py --fn-lines 80 --file-lines 500
  scripts/long_fns.py --no-tests          # leave out test functions
Output: one line per function, `LINES path:LINE name [test]`, longest first, then one line per
file, `LINES path`. Exit status 0 (it reports; tests/integration/shape.rs enforces).
Stdlib only.
"""

import argparse
import os
import re
import sys

DIRS = ["crates", "src", "tests", "examples", "benches"]
SKIP_DIRS = {"target", ".git", "node_modules"}


def blank_code(text):
    """The text with comments, string and char literal contents replaced by spaces.

    Newlines are kept, so line numbers and byte offsets stay valid; quotes are kept so a
    blanked string still reads as one token."""
    out = list(text)
    i, n = 0, len(text)

    def blank(a, b):
        for k in range(a, b):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = text[i]
        nxt = text[i + 1] if i + 1 < n else ""
        if c == "/" and nxt == "/":
            j = text.find("\n", i)
            j = n if j < 0 else j
            blank(i, j)
            i = j
        elif c == "/" and nxt == "*":
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            blank(i, j)
            i = j
        elif c in "rb" and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.compile(r'(?:br|r|b)(#*)"').match(text, i)
            if m and (m.group(0).startswith("r") or m.group(0).startswith("br")):
                close = '"' + m.group(1)
                j = text.find(close, m.end())
                j = n if j < 0 else j + len(close)
                blank(m.end(), j - len(close))
                i = j
            elif m:  # b"..."
                i = skip_string(text, m.end() - 1, blank)
            elif text.startswith("b'", i):
                i = skip_char(text, i + 1, blank)
            else:
                i += 1
        elif c == '"':
            i = skip_string(text, i, blank)
        elif c == "'":
            i = skip_char(text, i, blank)
        else:
            i += 1
    return "".join(out)


def skip_string(text, i, blank):
    """Past the string literal whose opening quote is at `i`."""
    j, n = i + 1, len(text)
    while j < n and text[j] != '"':
        j += 2 if text[j] == "\\" else 1
    blank(i + 1, min(j, n))
    return j + 1


CHAR = re.compile(r"'(?:\\(?:x[0-9a-fA-F]{2}|u\{[0-9a-fA-F]{1,6}\}|.)|[^\\'\n])'")


def skip_char(text, i, blank):
    """Past a char literal at `i`, or just past the quote of a lifetime / label."""
    m = CHAR.match(text, i)
    if m:
        blank(i + 1, m.end() - 1)
        return m.end()
    return i + 1


FN = re.compile(r"\bfn\s+([A-Za-z_][A-Za-z0-9_]*)")
CFG_TEST = re.compile(r"#\[cfg\(test\)\]")
TEST_ATTR = re.compile(r"#\[(?:test|tokio::test)\]")
MOD_DECL = re.compile(r"#\[cfg\(test\)\]\s*(?:pub(?:\([^)]*\))?\s+)?mod\s+([A-Za-z_][A-Za-z0-9_]*)\s*;")


def matching_brace(code, open_at):
    """The offset of the `}` matching the `{` at `open_at` (in blanked code)."""
    depth = 0
    for k in range(open_at, len(code)):
        if code[k] == "{":
            depth += 1
        elif code[k] == "}":
            depth -= 1
            if depth == 0:
                return k
    return len(code) - 1


def body_open(code, start):
    """The offset of the body's `{` of the fn whose keyword is at `start`, or None for a
    declaration without a body (`fn f();` in a trait). Skips `<...>`, `(...)`, `[...]` nests of
    the signature, so a `{` inside a const generic or a where clause's closure type is not taken."""
    depth = 0
    for k in range(start, len(code)):
        ch = code[k]
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        elif depth == 0 and ch == "{":
            return k
        elif depth == 0 and ch == ";":
            return None
    return None


def test_spans(code):
    """Byte spans of the items marked `#[cfg(test)]` (a module or fn with a body)."""
    spans = []
    for m in CFG_TEST.finditer(code):
        k = m.end()
        # the item: up to its first `{` (then its braces) or `;`
        while k < len(code) and code[k] not in "{;":
            k += 1
        if k < len(code) and code[k] == "{":
            spans.append((m.start(), matching_brace(code, k)))
    return spans


def line_of(code, offset, starts):
    """1-based line of `offset`, `starts` being the line-start offsets."""
    lo, hi = 0, len(starts) - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if starts[mid] <= offset:
            lo = mid
        else:
            hi = mid - 1
    return lo + 1


def functions(path, text, whole_file_is_test):
    """(lines, line, name, is_test) for every fn with a body in the file."""
    code = blank_code(text)
    starts = [0] + [m.end() for m in re.finditer("\n", code)]
    spans = test_spans(code)
    found = []
    for m in FN.finditer(code):
        open_at = body_open(code, m.end())
        if open_at is None:
            continue
        close = matching_brace(code, open_at)
        first, last = line_of(code, m.start(), starts), line_of(code, close, starts)
        # attributes in the few lines above the fn (up to a blank line or a `}`/`;` line)
        above = code[max(0, m.start() - 400):m.start()]
        above = re.split(r"[;}]", above)[-1].split("\n\n")[-1]
        is_test = (
            whole_file_is_test
            or any(a <= m.start() <= b for a, b in spans)
            or bool(TEST_ATTR.search(above))
        )
        found.append((last - first + 1, first, m.group(1), is_test))
    return found


def rust_files(root):
    """Every `.rs` file under the scanned folders, relative to `root`, sorted."""
    files = []
    for d in DIRS:
        for dirpath, dirnames, filenames in os.walk(os.path.join(root, d)):
            dirnames[:] = sorted(x for x in dirnames if x not in SKIP_DIRS)
            for f in sorted(filenames):
                if f.endswith(".rs"):
                    files.append(os.path.relpath(os.path.join(dirpath, f), root))
    return files


def test_files(root, files):
    """Files that hold only test code: under a `tests/` or `benches/` folder, or declared by a
    `#[cfg(test)] mod x;` (as `x.rs` or `x/mod.rs` next to the declaring file, or in the folder
    the declaring file owns)."""
    tests = {f for f in files if {"tests", "benches"} & set(f.split(os.sep)[:-1])}
    for f in files:
        with open(os.path.join(root, f), encoding="utf-8") as fh:
            code = blank_code(fh.read())
        base = os.path.dirname(f)
        stem = os.path.splitext(os.path.basename(f))[0]
        own = base if stem in ("mod", "lib", "main") else os.path.join(base, stem)
        for m in MOD_DECL.finditer(code):
            for cand in (os.path.join(own, m.group(1) + ".rs"), os.path.join(own, m.group(1), "mod.rs")):
                tests.add(os.path.normpath(cand))
    return tests


def scan(root):
    """All functions [(lines, path, line, name, is_test)] and file lengths {path: lines}."""
    files = rust_files(root)
    tests = test_files(root, files)
    fns, lengths = [], {}
    for f in files:
        with open(os.path.join(root, f), encoding="utf-8") as fh:
            text = fh.read()
        lengths[f] = text.count("\n") + (0 if text.endswith("\n") or not text else 1)
        for lines, line, name, is_test in functions(f, text, f in tests):
            fns.append((lines, f, line, name, is_test))
    return fns, lengths


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fn-lines", type=int, default=100, help="list functions over this many lines")
    ap.add_argument("--file-lines", type=int, default=600, help="list files over this many lines")
    ap.add_argument("--no-tests", action="store_true", help="leave out test functions")
    ap.add_argument("--root", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    a = ap.parse_args(argv)
    fns, lengths = scan(a.root)
    long = sorted((f for f in fns if f[0] > a.fn_lines and not (a.no_tests and f[4])), reverse=True)
    print(f"functions over {a.fn_lines} lines: {len(long)}")
    for lines, path, line, name, is_test in long:
        print(f"{lines:5} {path}:{line} {name}{' [test]' if is_test else ''}")
    big = sorted(((n, p) for p, n in lengths.items() if n > a.file_lines), reverse=True)
    print(f"files over {a.file_lines} lines: {len(big)}")
    for n, p in big:
        print(f"{n:5} {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
