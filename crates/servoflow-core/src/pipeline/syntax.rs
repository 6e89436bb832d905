//! Syntax helpers shared by the stages: the error collector, arrays of tables, string lists and
//! `block.port` / `a.out -> b.in` references.

use std::ops::Range;

use crate::diag::{Diagnostic, Source};
use crate::doc::Node;

use super::PortRef;

/// Why `name` cannot be a block, loop or variant name (`None` if it can): such names become
/// folder names (`runs/<variant>...`) and CSV headers (`block.port`, `loop.NAME.iterations`),
/// so they may not be empty, `.` or `..`, hold a path separator, `,`, `"` or a control
/// character. Unicode letters, digits, spaces and any other punctuation are fine.
pub fn name_problem(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty")
    } else if name == "." || name == ".." {
        Some("is `.` or `..`, which name folders")
    } else if name.contains('/') || name.contains('\\') {
        Some("holds a path separator (`/` or `\\`)")
    } else if name.contains(',') || name.contains('"') {
        Some("holds `,` or `\"`, which would break the CSV files")
    } else if name.chars().any(char::is_control) {
        Some("holds a newline or another control character")
    } else {
        None
    }
}

/// Reports `name` (a `what` name, at `span`) if [`name_problem`] refuses it.
pub(super) fn check_name(cx: &mut Ctx, what: &str, name: &str, span: &Range<usize>) {
    if let Some(p) = name_problem(name) {
        cx.err(
            span,
            format!(
                "{what} name \"{}\" {p}: rename it (letters, digits, spaces, `_` and `-` are fine)",
                name.escape_debug()
            ),
        );
    }
}

/// The file being loaded and the errors found so far (every stage adds to them).
pub(super) struct Ctx<'a> {
    pub(super) src: &'a Source,
    pub(super) errors: Vec<Diagnostic>,
}

impl<'a> Ctx<'a> {
    /// An empty collector for `src`.
    pub(super) fn new(src: &'a Source) -> Self {
        Ctx {
            src,
            errors: Vec::new(),
        }
    }

    /// Records an error at the start of `span`.
    pub(super) fn err(&mut self, span: &Range<usize>, msg: impl Into<String>) {
        self.errors.push(self.src.diag(span.start, msg));
    }
}

pub(super) fn array_of_tables(cx: &mut Ctx, n: Option<&Node>, what: &str) -> Vec<Node> {
    match n {
        None => vec![],
        Some(n) => match n.as_array() {
            Some(a) => {
                let mut out = vec![];
                for x in a {
                    if x.as_table().is_some() {
                        out.push(x.clone());
                    } else {
                        cx.err(&x.span, format!("each [[{what}]] entry must be a table"));
                    }
                }
                out
            }
            None => {
                cx.err(
                    &n.span,
                    format!("`{what}` must be an array of tables: write [[{what}]]"),
                );
                vec![]
            }
        },
    }
}

pub(super) fn string_list(cx: &mut Ctx, n: &Node, what: &str) -> Vec<(String, Range<usize>)> {
    match n.as_array() {
        Some(a) => a
            .iter()
            .filter_map(|x| match x.as_str() {
                Some(s) => Some((s.to_string(), x.span.clone())),
                None => {
                    cx.err(&x.span, format!("`{what}` entries must be strings"));
                    None
                }
            })
            .collect(),
        None => {
            cx.err(&n.span, format!("`{what}` must be an array of strings"));
            vec![]
        }
    }
}

/// The sorted block names of a `[[loop]]` node (`None` if `blocks` is not an array of strings).
pub(super) fn loop_block_set(l: &Node) -> Option<Vec<String>> {
    let mut set = l
        .get("blocks")?
        .as_array()?
        .iter()
        .map(|b| b.as_str().map(str::to_string))
        .collect::<Option<Vec<String>>>()?;
    set.sort();
    set.dedup();
    Some(set)
}

pub(super) fn normalise_label(s: &str) -> String {
    s.split("->")
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" -> ")
}

pub(super) fn wire_label(w: &Node) -> Option<String> {
    Some(format!(
        "{} -> {}",
        w.get("from")?.as_str()?.trim(),
        w.get("to")?.as_str()?.trim()
    ))
}

/// Splits `block.port`.
pub fn split_port(s: &str) -> Option<PortRef> {
    let (b, p) = s.trim().split_once('.')?;
    if b.is_empty() || p.is_empty() || p.contains('.') {
        return None;
    }
    Some(PortRef {
        block: b.to_string(),
        port: p.to_string(),
    })
}

pub(super) fn port_ref(cx: &mut Ctx, w: &Node, key: &str) -> Option<(PortRef, Range<usize>)> {
    match w.get(key) {
        None => {
            cx.err(&w.span, format!("[[wire]] needs `{key} = \"block.port\"`"));
            None
        }
        Some(v) => match v.as_str().and_then(split_port) {
            Some(p) => Some((p, v.span.clone())),
            None => {
                cx.err(&v.span, format!("`{key}` must be \"block.port\""));
                None
            }
        },
    }
}
