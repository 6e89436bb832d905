//! The core's layering, enforced: every `crate::X` reference in a top-level module's non-test
//! code (its file and its folder) goes to a module of a strictly lower layer, so the module graph
//! has no cycle. Names used through the crate root's re-exports (`crate::Block`) and exported
//! macros (`crate::choice!`) count as references to the module that defines them.
//!
//! The layers, lowest first, are [`LAYERS`]; docs/architecture.md draws them.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The declared layers, lowest first. A module may use only modules of lower layers.
const LAYERS: &[&[&str]] = &[
    // Plain utilities: diagnostics with positions, seeds, size limits, signals.
    &["diag", "seed", "limits", "alloc_count", "signal"],
    // The position-keeping TOML document.
    &["doc"],
    // What a block is, its params, and metric definitions as data.
    &["block", "params", "metrics"],
    // Block types by name.
    &["registry"],
    // The standard blocks; the scheduler's analysis on a plain topology.
    &["std_blocks", "graph"],
    // The pipeline file format (its loop policies are the scheduler's).
    &["pipeline"],
    // A pipeline built into blocks, wires and a plan.
    &["model"],
    // The crate root's own items: `load_model` and `load_model_from_source` (pipeline, then
    // model). Its re-exports count as the modules that define them.
    &["lib"],
    // The tick loop.
    &["engine"],
    // Run folders.
    &["output"],
    // The test kit (it loads whole pipelines).
    &["testkit"],
];

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// All `.rs` files under `dir`.
fn rs_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rs_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The source without comments, string contents, and `#[cfg(test)]` items (test code may use
/// any layer: it builds whole pipelines).
fn code_of(text: &str) -> String {
    let mut out = String::new();
    let mut lines = text.lines();
    while let Some(line) = lines.next() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") {
            // Skip the next item: to the end of its braces, or its `;`.
            let mut depth = 0i32;
            let mut opened = false;
            for l in lines.by_ref() {
                let l = strip_line(l);
                depth += l.matches('{').count() as i32 - l.matches('}').count() as i32;
                opened |= l.contains('{');
                if (opened && depth <= 0) || (!opened && l.trim_end().ends_with(';')) {
                    break;
                }
            }
            continue;
        }
        out.push_str(&strip_line(line));
        out.push('\n');
    }
    out
}

/// A line without its `//` comment and the contents of its string literals.
fn strip_line(line: &str) -> String {
    let mut out = String::new();
    let mut in_str = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        if in_str {
            match c {
                '\\' => {
                    chars.next();
                }
                '"' => {
                    in_str = false;
                    out.push(c);
                }
                _ => {}
            }
        } else if c == '"' {
            in_str = true;
            out.push(c);
        } else if c == '/' && chars.peek() == Some(&'/') {
            break;
        } else if c == '\'' {
            // A char literal such as '"' or '{' (a lifetime has no closing quote soon after).
            let rest: String = chars.clone().take(3).collect();
            if let Some(end) = rest.find('\'') {
                for _ in 0..=end {
                    chars.next();
                }
                out.push_str("' '");
            } else {
                out.push(c);
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// The code with each `super::` chain that climbs to the crate root (from a file `depth` modules
/// deep, plus the inline `mod name { … }` blocks around it) written as `crate::`.
fn roots_of_super(code: &str, depth: usize) -> String {
    let inline = inline_modules(code);
    let mut out = String::new();
    let mut at = 0;
    while let Some(i) = code[at..].find("super::").map(|i| at + i) {
        let before = code[..i].chars().last();
        out.push_str(&code[at..i]);
        let mut k = 0;
        let mut end = i;
        while code[end..].starts_with("super::") {
            end += "super::".len();
            k += 1;
        }
        let here = depth + inline.iter().filter(|(a, b)| *a < i && i < *b).count();
        let starts = !before.is_some_and(|c| c == ':' || c.is_alphanumeric() || c == '_');
        if starts && k >= here {
            out.push_str("crate::");
        } else {
            out.push_str(&code[i..end]);
        }
        at = end;
    }
    out.push_str(&code[at..]);
    out
}

/// The byte ranges of the bodies of inline modules (`mod name { … }`) in `code`.
fn inline_modules(code: &str) -> Vec<(usize, usize)> {
    let bytes = code.as_bytes();
    let mut spans = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find("mod ").map(|i| from + i) {
        from = i + 4;
        if i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_') {
            continue;
        }
        let rest = code[i + 4..].trim_start();
        let name_len = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        if name_len == 0 || !rest[name_len..].trim_start().starts_with('{') {
            continue;
        }
        let open = i + 4 + (code[i + 4..].len() - rest.len()) + name_len;
        let open = open + code[open..].find('{').unwrap_or(0);
        let mut depth = 0usize;
        for (j, c) in code[open..].char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        spans.push((open, open + j));
                        break;
                    }
                }
                _ => {}
            }
        }
    }
    spans
}

/// How many modules deep a file's module is (`src/a.rs` and `src/a/mod.rs`: 1).
fn depth_of(src: &Path, file: &Path) -> usize {
    let rel = file.strip_prefix(src).unwrap();
    let n = rel.components().count();
    if rel.ends_with("mod.rs") {
        n - 1
    } else {
        n
    }
}

/// The first path segment of every `crate::` reference in `code` (not `$crate::`), with
/// `use crate::{a::X, b}` groups expanded.
fn crate_refs(code: &str) -> BTreeSet<String> {
    let mut refs = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c == '$' || c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1;
            let end = group
                .char_indices()
                .find(|&(_, c)| {
                    depth += match c {
                        '{' => 1,
                        '}' => -1,
                        _ => 0,
                    };
                    depth == 0
                })
                .map(|(i, _)| i)
                .unwrap_or(group.len());
            let mut depth = 0;
            let mut item = String::new();
            for c in group[..end].chars().chain([',']) {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        refs.insert(ident(item.trim()));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                item.push(c);
            }
        } else {
            refs.insert(ident(rest));
        }
    }
    refs.remove("");
    refs
}

/// The identifier at the start of `s`.
fn ident(s: &str) -> String {
    s.chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

/// Which module defines each name the crate root re-exports or each exported macro.
fn root_names(src: &Path) -> BTreeMap<String, String> {
    let mut names = BTreeMap::new();
    let lib = code_of(&fs::read_to_string(src.join("lib.rs")).unwrap());
    // `pub use module::{A, B};` and `pub use module::A;`
    for stmt in lib.split(';') {
        let Some(path) = stmt.trim().strip_prefix("pub use ") else {
            continue;
        };
        let Some((module, items)) = path.split_once("::") else {
            continue;
        };
        let items = items.trim_start_matches('{').trim_end_matches('}');
        for item in items.split(',') {
            let name = item.rsplit(" as ").next().unwrap_or(item).trim();
            names.insert(ident(name), module.trim().to_string());
        }
    }
    // `#[macro_export] macro_rules! name` in each module.
    let mut files = Vec::new();
    rs_files(src, &mut files);
    for f in &files {
        let text = fs::read_to_string(f).unwrap();
        let module = module_of(src, f);
        let mut exported = false;
        for line in text.lines() {
            let t = line.trim();
            if t.starts_with("#[macro_export]") {
                exported = true;
            } else if let Some(m) = t.strip_prefix("macro_rules!") {
                if exported {
                    names.insert(ident(m.trim()), module.clone());
                }
                exported = false;
            } else if !t.starts_with("#[") && !t.starts_with("///") {
                exported = false;
            }
        }
    }
    names
}

/// The top-level module a file belongs to (`lib` for the crate root).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

/// Each top-level module's references to other top-level modules.
fn edges() -> BTreeMap<String, BTreeSet<String>> {
    let src = src_dir();
    let names = root_names(&src);
    let mut files = Vec::new();
    rs_files(&src, &mut files);
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(&src, f)).collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let module = module_of(&src, f);
        let code = code_of(&fs::read_to_string(f).unwrap());
        let code = roots_of_super(&code, depth_of(&src, f));
        let entry = edges.entry(module.clone()).or_default();
        for r in crate_refs(&code) {
            // A module, else a name the root re-exports (or an exported macro), else an item of
            // the root itself.
            let target = if modules.contains(&r) {
                r
            } else {
                names.get(&r).cloned().unwrap_or_else(|| "lib".to_string())
            };
            if target != module {
                entry.insert(target);
            }
        }
    }
    edges
}

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

#[test]
fn every_module_is_in_a_layer() {
    for module in edges().keys() {
        assert!(
            layer_of(module).is_some(),
            "module `{module}` is in no layer of tests/layers.rs: add it to LAYERS"
        );
    }
}

#[test]
fn modules_use_only_lower_layers() {
    let mut back = Vec::new();
    for (module, targets) in edges() {
        let Some(own) = layer_of(&module) else {
            continue;
        };
        for t in targets {
            match layer_of(&t) {
                Some(l) if l < own => {}
                _ => back.push(format!("{module} -> {t}")),
            }
        }
    }
    assert!(
        back.is_empty(),
        "references that do not go to a lower layer: {}",
        back.join(", ")
    );
}

#[test]
fn the_reference_scan_sees_groups_reexports_and_skips_tests() {
    let code = code_of(
        "use crate::{block::{In, Out}, diag::Diagnostic};\n\
         // use crate::engine;\n\
         let s = \"crate::model\";\n\
         fn f() -> crate::Block { $crate::params::x }\n\
         #[cfg(test)]\n\
         mod tests {\n    use crate::engine::Simulation;\n}\n\
         use crate::graph::Plan;\n",
    );
    let refs: Vec<String> = crate_refs(&code).into_iter().collect();
    assert_eq!(refs, ["Block", "block", "diag", "graph"]);
    let climbed = roots_of_super("use super::x; use super::super::engine::E;", 2);
    assert_eq!(climbed, "use super::x; use crate::engine::E;");
    let inline = roots_of_super("use super::a::X;\nmod m {\n    use super::Y;\n}\n", 1);
    assert_eq!(inline, "use crate::a::X;\nmod m {\n    use super::Y;\n}\n");
    let names = root_names(&src_dir());
    assert_eq!(names.get("Block").map(String::as_str), Some("block"));
    assert_eq!(names.get("choice").map(String::as_str), Some("params"));
}
