//! The study file: which pipeline, which variants with their own sweeps, which noise levels,
//! seeds, metric columns and metric pairs to plot. Every error names its `FILE:LINE:COL`.
//!
//! ```toml
//! pipeline = "../r1.toml"        # relative to the study file
//! seeds = 8                      # seeds first_seed … first_seed + seeds − 1
//! first_seed = 0                 # optional (default: the pipeline's [run] seed)
//! set = { duration = 30.0 }      # optional: [params] for every run
//! metrics = ["error_mean_px", "estimate_noise_rms_mps", "command_roughness_rms_mps2"]
//!
//! [noise]                        # noise levels: lists of equal length, level i sets element i of each
//! pixel_noise = [0.0, 0.25, 0.5, 1.0]
//!
//! [variants.classical]           # a study variant: the pipeline's variant of the same name …
//! sweep = { ibvs_gain = [0.5, 1, 2, 4] }   # … swept over its own gain(s) (Cartesian product)
//! [variants.ideal]
//! label = "ideal (bound)"        # optional legend text; `variant = "…"` picks another pipeline variant
//! bound = true                   # a reference: drawn, never on the Pareto front
//!
//! [[plot]]
//! x = "command_roughness_rms_mps2"
//! y = "error_mean_px"
//! ```

use std::ops::Range;
use std::path::{Path, PathBuf};

use servoflow_core::diag::{hint, Diagnostic, Source};
use servoflow_core::doc::{self, Node, Value};
use servoflow_core::Diagnostics;

/// The keys a study file may have at its top level.
pub const STUDY_KEYS: [&str; 8] = [
    "pipeline",
    "seeds",
    "first_seed",
    "set",
    "metrics",
    "noise",
    "variants",
    "plot",
];
const VARIANT_KEYS: [&str; 5] = ["variant", "label", "sweep", "set", "bound"];

/// One param with its values (TOML text, as written in the study file).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamList {
    /// The `[params]` name.
    pub param: String,
    /// The values, as TOML text (what `--set` would be given).
    pub values: Vec<String>,
    /// Where the list is written.
    pub span: Range<usize>,
}

/// One variant of the study.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyVariant {
    /// The study's name for it (the `variant` column).
    pub name: String,
    /// The pipeline variant applied (`None`: the base pipeline).
    pub pipeline_variant: Option<String>,
    /// Legend text (default: the name).
    pub label: String,
    /// Its own sweep: every combination of the values (first param outermost).
    pub sweep: Vec<ParamList>,
    /// Params set for this variant only, as (name, TOML text).
    pub sets: Vec<(String, String)>,
    /// A reference bound (e.g. `ideal`, with the true target velocity): drawn, but never on
    /// the Pareto front, which compares what can be built.
    pub bound: bool,
    /// Where the variant's table starts.
    pub span: Range<usize>,
}

/// A metric pair to plot: `y` against `x`, both minimised.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotPair {
    /// The x-axis metric column.
    pub x: String,
    /// The y-axis metric column.
    pub y: String,
}

/// A parsed study file.
#[derive(Clone, Debug)]
pub struct StudyDef {
    /// The study file's source (for positions in later errors).
    pub source: Source,
    /// The pipeline file, resolved against the study file's folder.
    pub pipeline: PathBuf,
    /// Where `pipeline = …` is written.
    pub pipeline_span: Range<usize>,
    /// Number of seeds (≥ 1).
    pub seeds: u64,
    /// The first seed (`None`: the pipeline's `[run] seed`).
    pub first_seed: Option<u64>,
    /// Params set for every run, as (name, TOML text), with their positions.
    pub sets: Vec<(String, String, Range<usize>)>,
    /// The metric columns, as in `ablation.csv` (`error_mean_px`, …).
    pub metrics: Vec<String>,
    /// The noise params, zipped into levels (all lists of one length; empty: one level, no noise).
    pub noise: Vec<ParamList>,
    /// The variants, in the file's order.
    pub variants: Vec<StudyVariant>,
    /// The metric pairs to plot.
    pub plots: Vec<PlotPair>,
}

impl StudyDef {
    /// The number of noise levels (1 without `[noise]`).
    pub fn n_levels(&self) -> usize {
        self.noise.first().map(|n| n.values.len()).unwrap_or(1)
    }
}

/// A value as the TOML text `--set` would take.
fn value_text(n: &Node) -> String {
    match &n.value {
        Value::Str(s) => s.clone(),
        _ => n.to_toml().to_string(),
    }
}

struct Cx<'a> {
    src: &'a Source,
    errors: Vec<Diagnostic>,
}

impl Cx<'_> {
    fn err(&mut self, span: &Range<usize>, msg: impl Into<String>) {
        self.errors.push(self.src.diag(span.start, msg));
    }
    fn table<'n>(&mut self, n: &'n Node, what: &str) -> Option<&'n Vec<(doc::Key, Node)>> {
        let t = n.as_table();
        if t.is_none() {
            self.err(
                &n.span,
                format!("{what} must be a table, not {}", n.a_type_name()),
            );
        }
        t
    }
    fn unknown_keys(&mut self, t: &[(doc::Key, Node)], allowed: &[&str], what: &str) {
        for (k, _) in t {
            if !allowed.contains(&k.name.as_str()) {
                self.err(
                    &k.span,
                    format!(
                        "unknown key `{}` in {what}{}",
                        k.name,
                        hint(&k.name, allowed.iter().copied())
                    ),
                );
            }
        }
    }
    fn sets(&mut self, n: &Node, what: &str) -> Vec<(String, String, Range<usize>)> {
        let Some(t) = self.table(n, what) else {
            return vec![];
        };
        t.iter()
            .map(|(k, v)| (k.name.clone(), value_text(v), v.span.clone()))
            .collect()
    }
    /// `{ param = [v1, v2, …], … }`: every list non-empty, no value twice.
    fn lists(&mut self, n: &Node, what: &str) -> Vec<ParamList> {
        let Some(t) = self.table(n, what) else {
            return vec![];
        };
        let mut out = vec![];
        for (k, v) in t {
            let Some(items) = v.as_array() else {
                self.err(
                    &v.span,
                    format!(
                        "{what}: `{}` must be a list of values, not {}",
                        k.name,
                        v.a_type_name()
                    ),
                );
                continue;
            };
            if items.is_empty() {
                self.err(
                    &v.span,
                    format!("{what}: the list of `{}` is empty", k.name),
                );
                continue;
            }
            let values: Vec<String> = items.iter().map(value_text).collect();
            for (i, x) in values.iter().enumerate() {
                if values[..i].contains(x) {
                    self.err(
                        &items[i].span,
                        format!("{what}: `{}` lists {x} twice", k.name),
                    );
                }
            }
            out.push(ParamList {
                param: k.name.clone(),
                values,
                span: v.span.clone(),
            });
        }
        out
    }
    fn count(&mut self, n: &Node, what: &str, min: i64) -> Option<u64> {
        match n.value {
            Value::Int(i) if i >= min => Some(i as u64),
            _ => {
                self.err(&n.span, format!("`{what}` must be an integer ≥ {min}"));
                None
            }
        }
    }
}

/// Reads and parses the study file at `path`.
pub fn read_study(path: &Path) -> Result<StudyDef, Diagnostics> {
    let src = servoflow_core::pipeline::read_source(path)?;
    parse_study(src, path.parent().unwrap_or(Path::new("")))
}

/// Parses a study file; `dir` is the folder `pipeline = …` is relative to.
pub fn parse_study(src: Source, dir: &Path) -> Result<StudyDef, Diagnostics> {
    let root = doc::parse(&src)?;
    let mut cx = Cx {
        src: &src,
        errors: vec![],
    };
    let top = root.as_table().cloned().unwrap_or_default();
    cx.unknown_keys(&top, &STUDY_KEYS, "the study file");
    let (pipeline, pipeline_span) = match root.get_entry("pipeline") {
        Some((_, n)) => match n.as_str() {
            Some(p) => (dir.join(p), n.span.clone()),
            None => {
                cx.err(&n.span, "`pipeline` must be a path (a string)");
                (PathBuf::new(), n.span.clone())
            }
        },
        None => {
            cx.err(&(0..0), "the study file names no `pipeline = \"FILE\"`");
            (PathBuf::new(), 0..0)
        }
    };
    let seeds = match root.get("seeds") {
        Some(n) => cx.count(n, "seeds", 1).unwrap_or(1),
        None => 1,
    };
    let first_seed = root
        .get("first_seed")
        .and_then(|n| cx.count(n, "first_seed", 0));
    if let Some(f) = first_seed {
        if f.checked_add(seeds - 1).is_none() {
            cx.err(
                &root
                    .get("first_seed")
                    .map(|n| n.span.clone())
                    .unwrap_or(0..0),
                "first_seed + seeds − 1 overflows a 64-bit integer",
            );
        }
    }
    let sets = root
        .get("set")
        .map(|n| cx.sets(n, "`set`"))
        .unwrap_or_default();
    let metrics = metrics_of(&mut cx, &root);
    let noise = root
        .get("noise")
        .map(|n| cx.lists(n, "[noise]"))
        .unwrap_or_default();
    if let Some(first) = noise.first() {
        for n in &noise[1..] {
            if n.values.len() != first.values.len() {
                cx.err(
                    &n.span,
                    format!(
                        "[noise]: `{}` has {} levels but `{}` has {}: the lists are zipped into levels",
                        n.param,
                        n.values.len(),
                        first.param,
                        first.values.len()
                    ),
                );
            }
        }
    }
    let variants = variants_of(&mut cx, &root);
    let plots = plots_of(&mut cx, &root, &metrics);
    if !cx.errors.is_empty() {
        return Err(Diagnostics(cx.errors));
    }
    Ok(StudyDef {
        source: src.clone(),
        pipeline,
        pipeline_span,
        seeds,
        first_seed,
        sets,
        metrics,
        noise,
        variants,
        plots,
    })
}

fn metrics_of(cx: &mut Cx, root: &Node) -> Vec<String> {
    let Some(n) = root.get("metrics") else {
        cx.err(
            &(0..0),
            "the study file names no `metrics = [\"COLUMN\", …]`",
        );
        return vec![];
    };
    let Some(items) = n.as_array().filter(|a| !a.is_empty()) else {
        cx.err(
            &n.span,
            "`metrics` must be a non-empty list of column names (e.g. \"error_mean_px\")",
        );
        return vec![];
    };
    let mut out: Vec<String> = vec![];
    for it in items {
        match it.as_str() {
            Some(s) if out.iter().any(|o| o == s) => {
                cx.err(&it.span, format!("`{s}` is listed twice"))
            }
            Some(s) => out.push(s.to_string()),
            None => cx.err(&it.span, "a metric column must be a string"),
        }
    }
    out
}

fn variants_of(cx: &mut Cx, root: &Node) -> Vec<StudyVariant> {
    let Some(n) = root.get("variants") else {
        cx.err(&(0..0), "the study file has no [variants.NAME] table");
        return vec![];
    };
    let Some(t) = cx.table(n, "[variants]") else {
        return vec![];
    };
    let mut out = vec![];
    for (k, v) in t {
        let what = format!("[variants.{}]", k.name);
        let Some(vt) = cx.table(v, &what) else {
            continue;
        };
        cx.unknown_keys(vt, &VARIANT_KEYS, &what);
        let pipeline_variant = match v.get("variant") {
            Some(p) => match p.as_str() {
                Some("base") => None,
                Some(s) => Some(s.to_string()),
                None => {
                    cx.err(&p.span, format!("{what}: `variant` must be a string"));
                    None
                }
            },
            None => Some(k.name.clone()),
        };
        let label = v
            .get("label")
            .and_then(Node::as_str)
            .unwrap_or(&k.name)
            .to_string();
        let sweep = v
            .get("sweep")
            .map(|s| cx.lists(s, &format!("{what} sweep")))
            .unwrap_or_default();
        let sets = v
            .get("set")
            .map(|s| cx.sets(s, &format!("{what} set")))
            .unwrap_or_default()
            .into_iter()
            .map(|(a, b, _)| (a, b))
            .collect();
        let bound = match v.get("bound") {
            None => false,
            Some(b) => match b.value {
                Value::Bool(b) => b,
                _ => {
                    cx.err(&b.span, format!("{what}: `bound` must be true or false"));
                    false
                }
            },
        };
        out.push(StudyVariant {
            name: k.name.clone(),
            pipeline_variant,
            label,
            sweep,
            sets,
            bound,
            span: k.span.clone(),
        });
    }
    if out.is_empty() {
        cx.err(&n.span, "[variants] is empty: name at least one variant");
    }
    out
}

fn plots_of(cx: &mut Cx, root: &Node, metrics: &[String]) -> Vec<PlotPair> {
    let Some(n) = root.get("plot") else {
        return vec![];
    };
    let Some(items) = n.as_array() else {
        cx.err(
            &n.span,
            "`plot` must be an array of tables ([[plot]] with x and y)",
        );
        return vec![];
    };
    let mut out = vec![];
    for it in items {
        let Some(t) = cx.table(it, "[[plot]]") else {
            continue;
        };
        cx.unknown_keys(t, &["x", "y"], "[[plot]]");
        let mut axis = |a: &str| -> Option<String> {
            let Some(v) = it.get(a) else {
                cx.err(&it.span, format!("[[plot]] has no `{a}` (a metric column)"));
                return None;
            };
            match v.as_str() {
                Some(s) if metrics.iter().any(|m| m == s) => Some(s.to_string()),
                Some(s) => {
                    cx.err(
                        &v.span,
                        format!(
                            "[[plot]] {a} = \"{s}\" is not among `metrics`{}",
                            hint(s, metrics.iter().map(String::as_str))
                        ),
                    );
                    None
                }
                None => {
                    cx.err(
                        &v.span,
                        format!("[[plot]] `{a}` must be a metric column (a string)"),
                    );
                    None
                }
            }
        };
        if let (Some(x), Some(y)) = (axis("x"), axis("y")) {
            out.push(PlotPair { x, y });
        }
    }
    out
}
