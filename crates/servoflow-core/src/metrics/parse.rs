//! A `[metrics.NAME]` table parsed into a [`MetricDef`], every error at its value's position.

use std::ops::Range;

use super::{MetricSpec, Rate, Reduction, TableRole};
use crate::diag::hint;
use crate::doc::{Key, Node, Value};

/// The keys a `[metrics.NAME]` table accepts.
pub const METRIC_TABLE_KEYS: [&str; 13] = [
    "signal",
    "reference",
    "reduce",
    "columns",
    "unit",
    "from",
    "to",
    "components",
    "per_component",
    "rate",
    "table",
    "title",
    "digits",
];

/// The reductions a table reduces when it names none.
const DEFAULT_REDUCE: [Reduction; 4] = [
    Reduction::Max,
    Reduction::Mean,
    Reduction::Rms,
    Reduction::Final,
];

/// A `[metrics.NAME]` table: the declaration and its sources as written (`"block.port"`), with
/// their positions.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricDef {
    /// The declaration.
    pub spec: MetricSpec,
    /// `signal = "block.port"` and its span.
    pub signal: (String, Range<usize>),
    /// `reference = "block.port"` and its span, if given.
    pub reference: Option<(String, Range<usize>)>,
    /// Span of the table (its header).
    pub span: Range<usize>,
    /// Span of `components`, if given (for length errors found when building).
    pub components_span: Option<Range<usize>>,
    /// Span of `from`, if given (for window errors found when building).
    pub from_span: Option<Range<usize>>,
}

fn is_word(s: &str) -> bool {
    !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn is_port(s: &str) -> bool {
    matches!(s.split_once('.'), Some((b, p)) if !b.is_empty() && !p.is_empty() && !p.contains('.'))
}

/// Parses `[metrics.NAME]` (`key` is NAME with its span, `node` the table), reporting each error
/// through `err(span, message)`. Returns `None` if anything was wrong.
pub fn parse_metric_table(
    key: &Key,
    node: &Node,
    err: &mut dyn FnMut(&Range<usize>, String),
) -> Option<MetricDef> {
    let name = &key.name;
    let mut r = Reader {
        name,
        node,
        err,
        errors: 0,
    };
    if !is_word(name) {
        r.fail(
            &key.span,
            format!(
                "metric name `{name}`: use letters, digits and `_` only (it prefixes column names)"
            ),
        );
    }
    let Some(table) = node.as_table() else {
        r.fail(&node.span, format!("[metrics.{name}] must be a table"));
        return None;
    };
    r.unknown_keys(table);
    let signal = r.port("signal");
    if node.get("signal").is_none() {
        r.fail(
            &node.span,
            format!("[metrics.{name}] needs `signal = \"block.port\"` (the signal it measures)"),
        );
    }
    let reference = r.port("reference");
    let mut spec = MetricSpec::new(name, &DEFAULT_REDUCE);
    r.reduce_and_columns(&mut spec);
    r.unit_and_title(&mut spec);
    r.window(&mut spec);
    r.components(&mut spec);
    r.per_component(&mut spec);
    r.rate(&mut spec);
    r.table_role(&mut spec);
    r.digits(&mut spec);
    if r.errors > 0 {
        return None;
    }
    Some(MetricDef {
        spec,
        signal: signal?,
        reference,
        span: node.span.clone(),
        components_span: node.get("components").map(|n| n.span.clone()),
        from_span: node.get("from").map(|n| n.span.clone()),
    })
}

/// Reads the keys of one `[metrics.NAME]` table, reporting each error through `err` and counting
/// them.
struct Reader<'a> {
    /// NAME.
    name: &'a str,
    /// The table.
    node: &'a Node,
    /// Where errors go.
    err: &'a mut dyn FnMut(&Range<usize>, String),
    /// How many errors were reported.
    errors: usize,
}

impl Reader<'_> {
    /// Reports `msg` at `span`.
    fn fail(&mut self, span: &Range<usize>, msg: String) {
        self.errors += 1;
        (self.err)(span, msg);
    }

    /// Every key of the table that is not one of [`METRIC_TABLE_KEYS`].
    fn unknown_keys(&mut self, table: &[(Key, Node)]) {
        for (k, _) in table {
            if !METRIC_TABLE_KEYS.contains(&k.name.as_str()) {
                let msg = format!(
                    "[metrics.{}]: unknown key `{}`{}",
                    self.name,
                    k.name,
                    hint(&k.name, METRIC_TABLE_KEYS)
                );
                self.fail(&k.span, msg);
            }
        }
    }

    /// `k = "block.port"`, if given.
    fn port(&mut self, k: &str) -> Option<(String, Range<usize>)> {
        let (name, v) = (self.name, self.node.get(k)?);
        match v.as_str() {
            Some(s) if is_port(s.trim()) => Some((s.trim().to_string(), v.span.clone())),
            _ => {
                self.fail(
                    &v.span,
                    format!("[metrics.{name}] {k} must name an output port as \"block.port\""),
                );
                None
            }
        }
    }

    /// `k = ["max", …]`, if given (empty when the value is not a list or lists only errors).
    fn reductions(&mut self, k: &str) -> Option<Vec<Reduction>> {
        let (name, v) = (self.name, self.node.get(k)?);
        let Some(items) = v.as_array() else {
            self.fail(
                &v.span,
                format!("[metrics.{name}] {k} must be a list such as [\"max\", \"mean\"]"),
            );
            return Some(vec![]);
        };
        let mut out = vec![];
        for it in items {
            match it.as_str().and_then(Reduction::parse) {
                Some(r) if out.contains(&r) => self.fail(
                    &it.span,
                    format!("[metrics.{name}] {k}: `{}` is listed twice", r.name()),
                ),
                Some(r) => out.push(r),
                None => self.fail(
                    &it.span,
                    format!(
                        "[metrics.{name}] {k}: unknown reduction {}{} (one of {})",
                        it.to_toml(),
                        it.as_str()
                            .map(|s| hint(s, Reduction::ALL.iter().map(|r| r.name())))
                            .unwrap_or_default(),
                        Reduction::ALL.map(|r| r.name()).join(", ")
                    ),
                ),
            }
        }
        if out.is_empty() && !items.is_empty() {
            return Some(out);
        }
        if items.is_empty() {
            self.fail(
                &v.span,
                format!("[metrics.{name}] {k} is empty: name at least one reduction"),
            );
        }
        Some(out)
    }

    /// `reduce` (also the default `columns`) and `columns` (a subset of `reduce`).
    fn reduce_and_columns(&mut self, spec: &mut MetricSpec) {
        if let Some(r) = self.reductions("reduce") {
            spec.reduce = r.clone();
            spec.columns = r;
        }
        if let Some(c) = self.reductions("columns") {
            if let (Some(bad), Some(v)) = (
                c.iter().find(|r| !spec.reduce.contains(r)),
                self.node.get("columns"),
            ) {
                let msg = format!(
                    "[metrics.{}] columns: `{}` is not in reduce",
                    self.name,
                    bad.name()
                );
                self.fail(&v.span, msg);
            }
            spec.columns = c;
        }
    }

    /// `k = "…"`, if given.
    fn text(&mut self, k: &str) -> Option<(String, Range<usize>)> {
        let (name, v) = (self.name, self.node.get(k)?);
        match v.as_str() {
            Some(s) => Some((s.to_string(), v.span.clone())),
            None => {
                self.fail(
                    &v.span,
                    format!(
                        "[metrics.{name}] {k} must be a string, not {}",
                        v.a_type_name()
                    ),
                );
                None
            }
        }
    }

    /// `unit` (a word: it ends column names) and `title`.
    fn unit_and_title(&mut self, spec: &mut MetricSpec) {
        let name = self.name;
        if let Some((u, span)) = self.text("unit") {
            if !is_word(&u) {
                self.fail(&span, format!("[metrics.{name}] unit `{u}`: use letters, digits and `_` only (it ends column names; write m/s as `mps`)"));
            }
            spec.unit = Some(u);
        }
        spec.title = self.text("title").map(|(t, _)| t);
    }

    /// `k`, a time ≥ 0 (s), if given.
    fn time(&mut self, k: &str) -> Option<f64> {
        let (name, v) = (self.name, self.node.get(k)?);
        match v.as_f64() {
            Some(x) if x >= 0.0 => Some(x),
            _ => {
                self.fail(
                    &v.span,
                    format!("[metrics.{name}] {k} must be a time ≥ 0 in seconds"),
                );
                None
            }
        }
    }

    /// The window `from`, `to` (s), `to` not before `from`.
    fn window(&mut self, spec: &mut MetricSpec) {
        spec.from = self.time("from");
        spec.to = self.time("to");
        if let (Some(a), Some(b), Some(v)) = (spec.from, spec.to, self.node.get("to")) {
            if b < a {
                let msg = format!("[metrics.{}] to = {b} s is before from = {a} s", self.name);
                self.fail(&v.span, msg);
            }
        }
    }

    /// `components`: distinct indices ≥ 0, at least one.
    fn components(&mut self, spec: &mut MetricSpec) {
        let (name, Some(v)) = (self.name, self.node.get("components")) else {
            return;
        };
        let items = v.as_array().map(|a| {
            a.iter()
                .map(|n| match n.value {
                    Value::Int(i) if i >= 0 => Some(i as usize),
                    _ => None,
                })
                .collect::<Option<Vec<usize>>>()
        });
        match items {
            Some(Some(c)) if !c.is_empty() => {
                let mut seen = c.clone();
                seen.sort_unstable();
                seen.dedup();
                if seen.len() != c.len() {
                    self.fail(&v.span, format!("[metrics.{name}] components: an index is listed twice"));
                }
                spec.components = Some(c);
            }
            _ => self.fail(
                &v.span,
                format!("[metrics.{name}] components must be a non-empty list of indices ≥ 0, e.g. [0, 1, 2]"),
            ),
        }
    }

    /// `per_component`, a bool.
    fn per_component(&mut self, spec: &mut MetricSpec) {
        let (name, Some(v)) = (self.name, self.node.get("per_component")) else {
            return;
        };
        match v.value {
            Value::Bool(b) => spec.per_component = b,
            _ => self.fail(
                &v.span,
                format!("[metrics.{name}] per_component must be true or false"),
            ),
        }
    }

    /// `rate`: `"per_tick"` or `"per_second"`.
    fn rate(&mut self, spec: &mut MetricSpec) {
        let name = self.name;
        if let Some((r, span)) = self.text("rate") {
            spec.rate = match r.as_str() {
                "per_tick" => Some(Rate::PerTick),
                "per_second" => Some(Rate::PerSecond),
                _ => {
                    self.fail(&span, format!("[metrics.{name}] rate = \"{r}\": use \"per_tick\" (y_k − y_k−1) or \"per_second\" ((y_k − y_k−1)/dt){}", hint(&r, ["per_tick", "per_second"])));
                    None
                }
            };
        }
    }

    /// `table`: `"compare"`, `"brief"` or `"none"`.
    fn table_role(&mut self, spec: &mut MetricSpec) {
        let name = self.name;
        if let Some((t, span)) = self.text("table") {
            spec.table = match t.as_str() {
                "compare" => TableRole::Compare,
                "brief" => TableRole::Brief,
                "none" => TableRole::None,
                _ => {
                    self.fail(&span, format!("[metrics.{name}] table = \"{t}\": use \"compare\", \"brief\" or \"none\"{}", hint(&t, ["compare", "brief", "none"])));
                    TableRole::Compare
                }
            };
        }
    }

    /// `digits`: an integer from 0 to 12.
    fn digits(&mut self, spec: &mut MetricSpec) {
        let (name, Some(v)) = (self.name, self.node.get("digits")) else {
            return;
        };
        match v.value {
            Value::Int(d) if (0..=12).contains(&d) => spec.digits = d as usize,
            _ => self.fail(
                &v.span,
                format!("[metrics.{name}] digits must be an integer from 0 to 12"),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::Source;
    use crate::doc;

    fn parse(text: &str) -> Result<MetricDef, Vec<String>> {
        let src = Source::new("t.toml", text);
        let root = doc::parse(&src).unwrap();
        let (k, n) = root.get("metrics").unwrap().as_table().unwrap()[0].clone();
        let mut errs = vec![];
        let r = parse_metric_table(&k, &n, &mut |s, m| {
            errs.push(src.diag(s.start, m).to_string())
        });
        r.ok_or(errs)
    }

    #[test]
    fn a_full_table() {
        let d = parse(
            "[metrics.roughness]\nsignal = \"law.twist\"\nreduce = [\"rms\", \"max\"]\ncolumns = [\"rms\"]\nunit = \"mps2\"\nfrom = 5\ncomponents = [0, 1, 2]\nrate = \"per_second\"\ntable = \"brief\"\n",
        )
        .unwrap();
        assert_eq!(d.signal.0, "law.twist");
        assert_eq!(d.spec.reduce, vec![Reduction::Rms, Reduction::Max]);
        assert_eq!(d.spec.columns, vec![Reduction::Rms]);
        assert_eq!(d.spec.from, Some(5.0));
        assert_eq!(d.spec.components, Some(vec![0, 1, 2]));
        assert_eq!(d.spec.rate, Some(Rate::PerSecond));
        assert_eq!(d.spec.table, TableRole::Brief);
        let cols = d.spec.table_columns(&[0, 1, 2]);
        assert_eq!(cols[0].name, "roughness_rms_mps2");
    }

    #[test]
    fn errors_are_at_the_value_and_suggest() {
        let e = parse(
            "[metrics.e]\nsignal = \"a.out\"\nreduce = [\"rmss\"]\nrate = 3\nunits = \"m\"\n",
        )
        .unwrap_err();
        assert!(
            e.iter()
                .any(|m| m.starts_with("t.toml:5:1:") && m.contains("did you mean `unit`")),
            "{e:?}"
        );
        assert!(
            e.iter()
                .any(|m| m.starts_with("t.toml:3:11:") && m.contains("did you mean `rms`")),
            "{e:?}"
        );
        assert!(
            e.iter()
                .any(|m| m.starts_with("t.toml:4:8:") && m.contains("rate must be a string")),
            "{e:?}"
        );
    }

    #[test]
    fn signal_is_required_and_must_be_a_port() {
        let e = parse("[metrics.e]\nreduce = [\"max\"]\n").unwrap_err();
        assert!(e[0].contains("needs `signal = \"block.port\"`"), "{e:?}");
        let e = parse("[metrics.e]\nsignal = \"nodot\"\n").unwrap_err();
        assert!(
            e[0].starts_with("t.toml:2:10:") && e[0].contains("block.port"),
            "{e:?}"
        );
    }

    #[test]
    fn per_component_columns_carry_the_index() {
        let d = parse("[metrics.v]\nsignal = \"a.out\"\nreduce = [\"rms\"]\nper_component = true\ncomponents = [3, 5]\n").unwrap();
        let names: Vec<String> = d
            .spec
            .table_columns(&[3, 5])
            .into_iter()
            .map(|c| c.name)
            .collect();
        assert_eq!(names, ["v_rms[3]", "v_rms[5]"]);
    }
}
