//! Pipeline files: `[params]` with `$name` references and `--set` overrides, `[run]`, `[blocks.*]`,
//! `[[wire]]`, `[[loop]]`, `[metrics]`, `[record]` and `[variants.*]` overlays. Loading resolves the
//! text into a [`PipelineDef`] (params substituted, variant applied), collecting every error with
//! its `FILE:LINE:COL`.
//!
//! Variant overlays (`[variants.V]`) may contain:
//! - `description = "..."`;
//! - `params` (a table): new values for names that `[params]` has;
//! - `remove_blocks = ["name", ...]`: drops those blocks, every wire touching them, loops naming
//!   them, and metrics/record entries reading them;
//! - `blocks.NAME`: a table with `type` replaces (or adds) block NAME; without `type` its keys are
//!   merged into the base block's parameters;
//! - `remove_wires = ["a.out -> b.in", ...]`;
//! - `[[variants.V.wire]]`: wires added; one whose `to` is already wired replaces that wire;
//! - `[[variants.V.loop]]`: loop policies added; one naming the same set of blocks as a base
//!   `[[loop]]` replaces it;
//! - `metrics` (a table): keys replacing the base `[metrics]`.
//!
//! `[distributions]` (optional) makes params random, sampled per run seed (Monte Carlo): each key
//! names a `[params]` entry and holds one inline table with exactly one of
//! - `uniform = [lo, hi]` (numbers, or arrays of the param's length: per-element bounds);
//! - `normal = [mean, sd]` (numbers or arrays; sd ≥ 0);
//! - `scale_uniform = [a, b]` / `scale_normal = [mean, sd]`: the param's value (after the variant)
//!   times a random factor, one factor per element;
//! - `choice = [v1, v2, ...]`: one of the listed values.
//!
//! Sampled values replace the param like a variant's params do (a `--set` still beats them). Each
//! param's stream is seeded from (run seed, param name) only, so the values do not depend on the
//! order of the entries, on the variant or on threads. [`load_with_distributions`] takes the table
//! from a second file (`--distributions FILE`), whose entries replace the file's own.

use std::ops::Range;
use std::path::Path;

use crate::diag::{hint, Diagnostic, Diagnostics, Source};
use crate::doc::{self, Key, Node, Value};

const TOP_KEYS: [&str; 10] = [
    "params",
    "run",
    "blocks",
    "wire",
    "loop",
    "metrics",
    "record",
    "ablate",
    "variants",
    "distributions",
];

/// The distribution kinds `[distributions]` accepts.
pub const DISTRIBUTION_KINDS: [&str; 5] = [
    "uniform",
    "normal",
    "scale_uniform",
    "scale_normal",
    "choice",
];
const VARIANT_KEYS: [&str; 8] = [
    "description",
    "params",
    "remove_blocks",
    "blocks",
    "remove_wires",
    "wire",
    "loop",
    "metrics",
];

/// The most ticks a run may have (N = round(duration / dt)).
pub const MAX_TICKS: u64 = 1_000_000_000;
/// The largest `delay` a `[[wire]]` may have, in ticks (a delay line stores one sample per tick).
pub const MAX_WIRE_DELAY: u64 = 1_000_000;

/// Options that select what to load.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Variant to apply (`--variant`).
    pub variant: Option<String>,
    /// `--set name=value` overrides, in order.
    pub sets: Vec<(String, String)>,
    /// `--seed`, overriding `[run] seed`.
    pub seed: Option<u64>,
}

/// A reference to a port, `block.port`, as written in the file.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct PortRef {
    /// Block instance name.
    pub block: String,
    /// Port name.
    pub port: String,
}

impl std::fmt::Display for PortRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.block, self.port)
    }
}

/// `[run]`.
#[derive(Clone, Debug, PartialEq)]
pub struct RunDef {
    /// Base tick, s.
    pub dt: f64,
    /// Duration, s.
    pub duration: f64,
    /// Number of ticks N = round(duration/dt).
    pub ticks: u64,
    /// Seed of every random part.
    pub seed: u64,
}

/// One `[blocks.NAME]`.
#[derive(Clone, Debug)]
pub struct BlockDef {
    /// Instance name and its span.
    pub name: Key,
    /// Type name and its span.
    pub type_name: String,
    /// Span of the `type` value.
    pub type_span: Range<usize>,
    /// The block's own parameters (substituted), with their key spans.
    pub params: Vec<(Key, Node)>,
    /// Sample period in base ticks (1 = every tick).
    pub period: u64,
}

/// One `[[wire]]`.
#[derive(Clone, Debug)]
pub struct WireDef {
    /// Source output.
    pub from: PortRef,
    /// Destination input.
    pub to: PortRef,
    /// Ticks of delay.
    pub delay: u64,
    /// Span of the wire's table (its first key).
    pub span: Range<usize>,
    /// Span of the `from` value.
    pub from_span: Range<usize>,
    /// Span of the `to` value.
    pub to_span: Range<usize>,
}

impl WireDef {
    /// `a.out -> b.in`.
    pub fn label(&self) -> String {
        format!("{} -> {}", self.from, self.to)
    }
}

/// How a loop is resolved.
#[derive(Clone, Debug, PartialEq)]
pub enum LoopPolicy {
    /// Iterate the loop's blocks within the tick.
    FixedPoint {
        /// Stop when no output of the loop changes by more than this between two iterations.
        tolerance: f64,
        /// Give up after this many iterations.
        max_iterations: u32,
        /// Carry on (and count) instead of stopping when it does not converge.
        record: bool,
    },
    /// A unit delay on the named wire (`a.out -> b.in`).
    Delay {
        /// The wire, `from -> to`.
        wire: (PortRef, PortRef),
    },
}

/// One `[[loop]]`.
#[derive(Clone, Debug)]
pub struct LoopDef {
    /// Name used in the summary and the iteration-count column (default: the blocks joined by `+`).
    pub name: String,
    /// The loop's blocks (sorted).
    pub blocks: Vec<String>,
    /// The policy.
    pub policy: LoopPolicy,
    /// Span of the entry.
    pub span: Range<usize>,
}

/// `[record]`.
#[derive(Clone, Debug, PartialEq)]
pub enum RecordDef {
    /// Every numeric output port.
    All,
    /// These ports (with spans).
    Signals(Vec<(PortRef, Range<usize>)>),
}

/// A loaded pipeline: params substituted, variant applied; not yet wired to block types.
#[derive(Clone, Debug)]
pub struct PipelineDef {
    /// The file's text and name (for diagnostics).
    pub source: Source,
    /// The variant applied, if any.
    pub variant: Option<String>,
    /// Final params after variant and `--set`.
    pub params: Vec<(String, toml::Value)>,
    /// `[run]`.
    pub run: RunDef,
    /// Blocks in file order.
    pub blocks: Vec<BlockDef>,
    /// Wires in file order.
    pub wires: Vec<WireDef>,
    /// Loop policies.
    pub loops: Vec<LoopDef>,
    /// `[metrics]` preset keys (key, port, span of the port), checked against the registry's
    /// metric presets when the model is built.
    pub metrics: Vec<(String, PortRef, Range<usize>)>,
    /// `[metrics.NAME]` tables, in file order.
    pub metric_defs: Vec<crate::metrics::MetricDef>,
    /// `[ablate] baseline` (a variant of the file) and its span.
    pub ablate_baseline: Option<(String, Range<usize>)>,
    /// `[record]`.
    pub record: RecordDef,
    /// Variant names declared by the file, in file order.
    pub variant_names: Vec<String>,
}

/// Reads a pipeline file's text; a missing file is a diagnostic naming it.
pub fn read_source(path: &Path) -> Result<Source, Diagnostics> {
    let name = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok(Source::new(name, text)),
        Err(e) => Err(Diagnostic {
            file: name,
            line: 1,
            col: 1,
            message: format!("cannot read the pipeline file: {e}; check the path"),
        }
        .into()),
    }
}

/// The variant names a file declares, in file order (empty if it has none or does not parse).
pub fn variant_names(src: &Source) -> Vec<String> {
    doc::parse(src)
        .ok()
        .and_then(|root| {
            root.get("variants")
                .and_then(|v| v.as_table())
                .map(|t| t.iter().map(|(k, _)| k.name.clone()).collect())
        })
        .unwrap_or_default()
}

struct Ctx<'a> {
    src: &'a Source,
    errors: Vec<Diagnostic>,
}

impl Ctx<'_> {
    fn err(&mut self, span: &Range<usize>, msg: impl Into<String>) {
        self.errors.push(self.src.diag(span.start, msg));
    }
}

/// Loads and resolves a pipeline from its text.
pub fn load(src: &Source, opts: &LoadOptions) -> Result<PipelineDef, Diagnostics> {
    load_with_distributions(src, opts, None)
}

/// Loads like [`load`], sampling the `[distributions]` of `extra` (a file holding only a
/// `[distributions]` table, `--distributions FILE`) as well; its entries replace the pipeline's
/// own entries of the same name. Errors in `extra` carry its own `FILE:LINE:COL`.
pub fn load_with_distributions(
    src: &Source,
    opts: &LoadOptions,
    extra: Option<&Source>,
) -> Result<PipelineDef, Diagnostics> {
    let extra_root = match extra {
        Some(e) => {
            let r = doc::parse(e)?;
            let mut ecx = Ctx {
                src: e,
                errors: Vec::new(),
            };
            match r.as_table() {
                Some(t) if t.iter().any(|(k, _)| k.name == "distributions") => {
                    for (k, _) in t {
                        if k.name != "distributions" {
                            ecx.err(&k.span, format!("unknown section `{}` in a distributions file: it holds only [distributions]", k.name));
                        }
                    }
                }
                _ => ecx.err(
                    &(0..0),
                    "a distributions file needs a [distributions] table (see docs/experiments.md)",
                ),
            }
            if !ecx.errors.is_empty() {
                return Err(Diagnostics(ecx.errors));
            }
            Some((e, r))
        }
        None => None,
    };
    let root = doc::parse(src)?;
    let mut cx = Ctx {
        src,
        errors: Vec::new(),
    };
    if src.text.trim().is_empty() {
        cx.err(&(0..0), "the pipeline file is empty: it needs at least a [run] table with dt and duration, and [blocks.*]");
        return Err(Diagnostics(cx.errors));
    }
    let table = root.as_table().cloned().unwrap_or_default();

    for (k, _) in &table {
        if !TOP_KEYS.contains(&k.name.as_str()) {
            cx.err(
                &k.span,
                format!("unknown section `{}`{}", k.name, hint(&k.name, TOP_KEYS)),
            );
        }
    }
    root.visit_floats(&mut |x, span| {
        if !x.is_finite() {
            cx.errors.push(src.diag(
                span.start,
                format!("the number {x} is not finite: every number in a pipeline must be finite"),
            ));
        }
    });

    // [params]
    let params_node = root.get("params");
    let params_span = root
        .get_entry("params")
        .map(|(k, _)| k.span.clone())
        .unwrap_or(0..0);
    let mut params: Vec<(Key, Node)> = match params_node {
        Some(n) => match n.as_table() {
            Some(t) => t.clone(),
            None => {
                cx.err(&n.span, "[params] must be a table of named values");
                vec![]
            }
        },
        None => vec![],
    };

    // Variant.
    let variants: Vec<(Key, Node)> = root
        .get("variants")
        .and_then(|v| v.as_table())
        .cloned()
        .unwrap_or_default();
    let variant_names: Vec<String> = variants.iter().map(|(k, _)| k.name.clone()).collect();
    let mut variant: Option<&Node> = None;
    if let Some(vname) = &opts.variant {
        match variants.iter().find(|(k, _)| &k.name == vname) {
            Some((_, v)) => variant = Some(v),
            None => {
                let at = root
                    .get_entry("variants")
                    .map(|(k, _)| k.span.clone())
                    .unwrap_or(0..0);
                let msg = if variant_names.is_empty() {
                    format!("unknown variant `{vname}`: this file declares no [variants.*]")
                } else {
                    format!(
                        "unknown variant `{vname}`{}",
                        hint(vname, variant_names.iter().map(String::as_str))
                    )
                };
                cx.err(&at, msg);
                return Err(Diagnostics(cx.errors));
            }
        }
    }
    if let Some(v) = variant {
        if let Some(t) = v.as_table() {
            for (k, _) in t {
                if !VARIANT_KEYS.contains(&k.name.as_str()) {
                    cx.err(
                        &k.span,
                        format!(
                            "unknown key `{}` in a variant{}",
                            k.name,
                            hint(&k.name, VARIANT_KEYS)
                        ),
                    );
                }
            }
        } else {
            cx.err(&v.span, "a variant must be a table");
        }
        if let Some(vp) = v.get("params") {
            match vp.as_table() {
                Some(t) => {
                    for (k, val) in t {
                        set_param(&mut cx, &mut params, k, val.clone());
                    }
                }
                None => cx.err(&vp.span, "a variant's `params` must be a table"),
            }
        }
    }
    // [distributions] (the file's, then the extra file's), sampled from the run seed.
    {
        let seed = run_seed(&root, &params, opts.seed);
        let extra_entries: Vec<(Key, Node)> = extra_root
            .as_ref()
            .and_then(|(_, r)| r.get("distributions"))
            .and_then(Node::as_table)
            .cloned()
            .unwrap_or_default();
        if let Some(d) = root.get("distributions") {
            match d.as_table() {
                Some(t) => {
                    for (k, spec) in t {
                        if extra_entries.iter().any(|(ek, _)| ek.name == k.name) {
                            continue;
                        }
                        apply_distribution(&mut cx, &mut params, k, spec, seed);
                    }
                }
                None => cx.err(
                    &d.span,
                    "[distributions] must be a table: NAME = { uniform = [lo, hi] } etc.",
                ),
            }
        }
        if let Some((esrc, eroot)) = &extra_root {
            let mut ecx = Ctx {
                src: esrc,
                errors: Vec::new(),
            };
            match eroot.get("distributions") {
                Some(d) if d.as_table().is_some() => {
                    for (k, spec) in &extra_entries {
                        apply_distribution(&mut ecx, &mut params, k, spec, seed);
                    }
                }
                Some(d) => ecx.err(&d.span, "[distributions] must be a table"),
                None => {}
            }
            cx.errors.extend(ecx.errors);
        }
    }
    // --set
    for (name, text) in &opts.sets {
        let value = doc::parse_cli_value(text);
        let key = Key {
            name: name.clone(),
            span: params_span.clone(),
        };
        let mut non_finite = None;
        Node::synthetic(value.clone()).visit_floats(&mut |x, _| {
            if !x.is_finite() {
                non_finite.get_or_insert(x);
            }
        });
        match params.iter_mut().find(|(k, _)| &k.name == name) {
            Some((k, _)) if non_finite.is_some() => cx.err(
                &k.span,
                format!(
                    "--set {name}={text}: the number {} is not finite: every number in a pipeline must be finite",
                    non_finite.unwrap_or_default()
                ),
            ),
            Some((_, slot)) => slot.value = value,
            None => {
                let names: Vec<&str> = params.iter().map(|(k, _)| k.name.as_str()).collect();
                cx.err(
                    &key.span,
                    format!(
                        "--set {name}={text}: [params] has no `{name}`{}; add it to [params] first",
                        hint(name, names.iter().copied())
                    ),
                );
            }
        }
    }
    let lookup = params.clone();

    // Blocks (base, then variant).
    let mut blocks: Vec<(Key, Node)> = match root.get("blocks") {
        Some(b) => match b.as_table() {
            Some(t) => t.clone(),
            None => {
                cx.err(
                    &b.span,
                    "`blocks` must be tables: write [blocks.NAME] with type = \"...\"",
                );
                vec![]
            }
        },
        None => vec![],
    };
    let mut wires_nodes: Vec<Node> = array_of_tables(&mut cx, root.get("wire"), "wire");
    let mut loop_nodes: Vec<Node> = array_of_tables(&mut cx, root.get("loop"), "loop");
    let mut metrics_nodes: Vec<(Key, Node)> = root
        .get("metrics")
        .and_then(|m| m.as_table())
        .cloned()
        .unwrap_or_default();
    if let Some(m) = root.get("metrics") {
        if m.as_table().is_none() {
            cx.err(&m.span, "[metrics] must be a table");
        }
    }
    let mut removed: Vec<String> = vec![];
    if let Some(v) = variant {
        if let Some(rb) = v.get("remove_blocks") {
            for n in string_list(&mut cx, rb, "remove_blocks") {
                let (name, span) = n;
                if let Some(pos) = blocks.iter().position(|(k, _)| k.name == name) {
                    blocks.remove(pos);
                    removed.push(name);
                } else {
                    let names: Vec<&str> = blocks.iter().map(|(k, _)| k.name.as_str()).collect();
                    cx.err(
                        &span,
                        format!(
                            "remove_blocks: no block `{name}`{}",
                            hint(&name, names.iter().copied())
                        ),
                    );
                }
            }
        }
        if let Some(vb) = v.get("blocks").and_then(|b| b.as_table()) {
            for (k, node) in vb {
                if node.get("type").is_some() {
                    match blocks.iter_mut().find(|(bk, _)| bk.name == k.name) {
                        Some(slot) => slot.1 = node.clone(),
                        None => blocks.push((k.clone(), node.clone())),
                    }
                } else {
                    match blocks.iter_mut().find(|(bk, _)| bk.name == k.name) {
                        Some((_, base)) => {
                            if let (Some(bt), Some(patch)) = (base.as_table_mut(), node.as_table()) {
                                for (pk, pv) in patch {
                                    match bt.iter_mut().find(|(x, _)| x.name == pk.name) {
                                        Some(e) => *e = (pk.clone(), pv.clone()),
                                        None => bt.push((pk.clone(), pv.clone())),
                                    }
                                }
                            }
                        }
                        None => cx.err(&k.span, format!("variant block `{}` has no `type` and the base pipeline has no such block to patch", k.name)),
                    }
                }
            }
        }
        // Drop everything touching removed blocks.
        let touches = |s: Option<&str>| {
            s.map(|s| {
                removed
                    .iter()
                    .any(|r| s.split('.').next() == Some(r.as_str()))
            })
            .unwrap_or(false)
        };
        wires_nodes.retain(|w| {
            !touches(w.get("from").and_then(Node::as_str))
                && !touches(w.get("to").and_then(Node::as_str))
        });
        loop_nodes.retain(|l| {
            !l.get("blocks")
                .and_then(Node::as_array)
                .map(|a| {
                    a.iter().any(|b| {
                        b.as_str()
                            .map(|s| removed.iter().any(|r| r == s))
                            .unwrap_or(false)
                    })
                })
                .unwrap_or(false)
        });
        metrics_nodes.retain(|(_, m)| {
            !touches(m.as_str())
                && !touches(m.get("signal").and_then(Node::as_str))
                && !touches(m.get("reference").and_then(Node::as_str))
        });
        if let Some(rw) = v.get("remove_wires") {
            for (label, span) in string_list(&mut cx, rw, "remove_wires") {
                let before = wires_nodes.len();
                wires_nodes
                    .retain(|w| wire_label(w).as_deref() != Some(normalise_label(&label).as_str()));
                if wires_nodes.len() == before {
                    cx.err(&span, format!("remove_wires: no wire `{label}` in the base pipeline (write it as \"a.out -> b.in\")"));
                }
            }
        }
        for w in array_of_tables(&mut cx, v.get("wire"), "wire") {
            let to = w.get("to").and_then(Node::as_str).map(str::to_string);
            if let Some(to) = to {
                wires_nodes.retain(|x| x.get("to").and_then(Node::as_str) != Some(to.as_str()));
            }
            wires_nodes.push(w);
        }
        for l in array_of_tables(&mut cx, v.get("loop"), "loop") {
            // A variant's loop policy replaces the base policy for the same set of blocks (as a
            // variant wire replaces the wire into the same input).
            let set = loop_block_set(&l);
            if set.is_some() {
                loop_nodes.retain(|x| loop_block_set(x) != set);
            }
            loop_nodes.push(l);
        }
        if let Some(vm) = v.get("metrics").and_then(|m| m.as_table()) {
            for (k, val) in vm {
                match metrics_nodes.iter_mut().find(|(x, _)| x.name == k.name) {
                    Some(e) => *e = (k.clone(), val.clone()),
                    None => metrics_nodes.push((k.clone(), val.clone())),
                }
            }
        }
    }

    // [run]
    let run = match root.get("run") {
        None => {
            cx.err(
                &(0..0),
                "missing [run] table: add [run] with dt = <s> and duration = <s>",
            );
            None
        }
        Some(r) => {
            let mut r = r.clone();
            substitute(&mut cx, &mut r, &lookup);
            parse_run(&mut cx, &r, opts.seed)
        }
    };

    // Blocks.
    let mut block_defs = Vec::new();
    for (k, node) in &blocks {
        let mut node = node.clone();
        substitute(&mut cx, &mut node, &lookup);
        let Some(t) = node.as_table() else {
            cx.err(
                &k.span,
                format!("block `{}` must be a table with type = \"...\"", k.name),
            );
            continue;
        };
        if k.name.contains('.') || k.name.is_empty() {
            cx.err(
                &k.span,
                format!(
                    "block name `{}` must be non-empty and contain no `.`",
                    k.name
                ),
            );
        }
        let Some((tk, tv)) = node.get_entry("type") else {
            cx.err(&node.span, format!("block `{}` has no `type`: add type = \"<block type>\" (see `servoflow blocks`)", k.name));
            continue;
        };
        let _ = tk;
        let Some(type_name) = tv.as_str() else {
            cx.err(
                &tv.span,
                format!("`type` must be a string, found {}", tv.a_type_name()),
            );
            continue;
        };
        let mut period = 1u64;
        if let Some(sp) = node.get("sample_period") {
            match sp.as_f64() {
                Some(p) if p > 0.0 => {
                    if let Some(run) = &run {
                        let m = (p / run.dt).round();
                        if m < 1.0 || ((m * run.dt - p).abs() > 1e-9 * p.max(run.dt)) {
                            cx.err(
                                &sp.span,
                                format!(
                                    "sample_period = {p} s is not an integer multiple of dt = {} s",
                                    run.dt
                                ),
                            );
                        } else {
                            period = m as u64;
                        }
                    }
                }
                _ => cx.err(
                    &sp.span,
                    "sample_period must be a positive number of seconds (a multiple of [run] dt)",
                ),
            }
        }
        let params: Vec<(Key, Node)> = t
            .iter()
            .filter(|(pk, _)| pk.name != "type" && pk.name != "sample_period")
            .cloned()
            .collect();
        block_defs.push(BlockDef {
            name: k.clone(),
            type_name: type_name.to_string(),
            type_span: tv.span.clone(),
            params,
            period,
        });
    }

    // Wires.
    let mut wires = Vec::new();
    for w in &wires_nodes {
        if let Some(t) = w.as_table() {
            for (k, _) in t {
                if !["from", "to", "delay"].contains(&k.name.as_str()) {
                    cx.err(
                        &k.span,
                        format!(
                            "unknown key `{}` in [[wire]]{}",
                            k.name,
                            hint(&k.name, ["from", "to", "delay"])
                        ),
                    );
                }
            }
        }
        let from = port_ref(&mut cx, w, "from");
        let to = port_ref(&mut cx, w, "to");
        let delay = match w.get("delay") {
            None => 0,
            Some(d) => match d.value {
                Value::Int(i) if (0..=MAX_WIRE_DELAY as i64).contains(&i) => i as u64,
                Value::Int(i) if i > 0 => {
                    cx.err(
                        &d.span,
                        format!("delay = {i} ticks is more than the {MAX_WIRE_DELAY} a wire may have (each tick of delay stores one sample)"),
                    );
                    0
                }
                _ => {
                    cx.err(
                        &d.span,
                        "delay must be a non-negative integer number of ticks",
                    );
                    0
                }
            },
        };
        if let (Some((from, fs)), Some((to, ts))) = (from, to) {
            wires.push(WireDef {
                from,
                to,
                delay,
                span: w.span.clone(),
                from_span: fs,
                to_span: ts,
            });
        }
    }

    // Loops.
    let mut loops = Vec::new();
    for l in &loop_nodes {
        let mut l = l.clone();
        substitute(&mut cx, &mut l, &lookup);
        if let Some(d) = parse_loop(&mut cx, &l) {
            loops.push(d);
        }
    }

    // Metrics: `key = "block.port"` for a preset, `[metrics.NAME]` tables.
    let mut metrics = Vec::new();
    let mut metric_defs = Vec::new();
    for (k, v) in &metrics_nodes {
        if v.as_table().is_some() {
            let mut v = v.clone();
            substitute(&mut cx, &mut v, &lookup);
            let mut errs = vec![];
            if let Some(d) =
                crate::metrics::parse_metric_table(k, &v, &mut |s, m| errs.push((s.clone(), m)))
            {
                metric_defs.push(d);
            }
            for (s, m) in errs {
                cx.err(&s, m);
            }
            continue;
        }
        match v.as_str().and_then(split_port) {
            Some(p) => metrics.push((k.name.clone(), p, v.span.clone())),
            None => cx.err(
                &v.span,
                format!(
                    "metric `{}` must name a port as \"block.port\" (a preset key) or be a table [metrics.{}] with signal = \"block.port\"",
                    k.name, k.name
                ),
            ),
        }
    }
    let ablate_baseline = parse_ablate(&mut cx, root.get("ablate"), &variant_names);

    // Record.
    let record = match root.get("record") {
        None => RecordDef::All,
        Some(r) => match r.get("signals") {
            None => {
                cx.err(
                    &r.span,
                    "[record] needs signals = \"all\" or a list of \"block.port\"",
                );
                RecordDef::All
            }
            Some(s) if s.as_str() == Some("all") => RecordDef::All,
            Some(s) => {
                let mut out = vec![];
                for (text, span) in string_list(&mut cx, s, "signals") {
                    match split_port(&text) {
                        Some(p) if removed.contains(&p.block) => {}
                        Some(p) => out.push((p, span)),
                        None => cx.err(
                            &span,
                            format!("`{text}` is not a port: write \"block.port\""),
                        ),
                    }
                }
                RecordDef::Signals(out)
            }
        },
    };

    if !cx.errors.is_empty() {
        return Err(Diagnostics(cx.errors));
    }
    Ok(PipelineDef {
        source: src.clone(),
        variant: opts.variant.clone(),
        params: params
            .iter()
            .map(|(k, v)| (k.name.clone(), v.to_toml()))
            .collect(),
        run: run.expect("run is Some when there are no errors"),
        blocks: block_defs,
        wires,
        loops,
        metrics,
        metric_defs,
        ablate_baseline,
        record,
        variant_names,
    })
}

/// `[ablate]`: `baseline = "VARIANT"`, which must be a variant of the file.
fn parse_ablate(
    cx: &mut Ctx,
    node: Option<&Node>,
    variants: &[String],
) -> Option<(String, Range<usize>)> {
    let node = node?;
    let Some(t) = node.as_table() else {
        cx.err(&node.span, "[ablate] must be a table");
        return None;
    };
    for (k, _) in t {
        if k.name != "baseline" {
            cx.err(
                &k.span,
                format!(
                    "[ablate]: unknown key `{}`{}",
                    k.name,
                    hint(&k.name, ["baseline"])
                ),
            );
        }
    }
    let b = node.get("baseline")?;
    match b.as_str() {
        Some(s) if variants.iter().any(|v| v == s) => Some((s.to_string(), b.span.clone())),
        Some(s) => {
            cx.err(
                &b.span,
                format!(
                    "[ablate] baseline: no variant `{s}`{}",
                    hint(s, variants.iter().map(String::as_str))
                ),
            );
            None
        }
        None => {
            cx.err(&b.span, "[ablate] baseline must name a variant as a string");
            None
        }
    }
}

fn set_param(cx: &mut Ctx, params: &mut [(Key, Node)], k: &Key, val: Node) {
    match params.iter_mut().find(|(pk, _)| pk.name == k.name) {
        Some((_, slot)) => *slot = val,
        None => {
            let names: Vec<&str> = params.iter().map(|(pk, _)| pk.name.as_str()).collect();
            cx.err(
                &k.span,
                format!(
                    "variant sets `{}`, which [params] does not have{}",
                    k.name,
                    hint(&k.name, names.iter().copied())
                ),
            );
        }
    }
}

fn array_of_tables(cx: &mut Ctx, n: Option<&Node>, what: &str) -> Vec<Node> {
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

fn string_list(cx: &mut Ctx, n: &Node, what: &str) -> Vec<(String, Range<usize>)> {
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
fn loop_block_set(l: &Node) -> Option<Vec<String>> {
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

fn normalise_label(s: &str) -> String {
    s.split("->")
        .map(str::trim)
        .collect::<Vec<_>>()
        .join(" -> ")
}

fn wire_label(w: &Node) -> Option<String> {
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

fn port_ref(cx: &mut Ctx, w: &Node, key: &str) -> Option<(PortRef, Range<usize>)> {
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

/// Replaces every string `"$name"` in the tree by the param's value (keeping the position of the reference).
fn substitute(cx: &mut Ctx, node: &mut Node, params: &[(Key, Node)]) {
    match &mut node.value {
        Value::Str(s) if s.starts_with('$') => {
            let name = &s[1..];
            match params.iter().find(|(k, _)| k.name == name) {
                Some((_, v)) => {
                    let span = node.span.clone();
                    *node = v.clone();
                    node.span = span;
                }
                None => {
                    let names: Vec<&str> = params.iter().map(|(k, _)| k.name.as_str()).collect();
                    let msg = format!(
                        "unknown parameter `${name}`: [params] has no `{name}`{}",
                        hint(name, names.iter().copied())
                    );
                    cx.err(&node.span, msg);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(|n| substitute(cx, n, params)),
        Value::Table(t) => t.iter_mut().for_each(|(_, n)| substitute(cx, n, params)),
        _ => {}
    }
}

fn parse_run(cx: &mut Ctx, r: &Node, seed_override: Option<u64>) -> Option<RunDef> {
    let t = r.as_table()?;
    for (k, _) in t {
        if !["dt", "duration", "seed"].contains(&k.name.as_str()) {
            cx.err(
                &k.span,
                format!(
                    "unknown key `{}` in [run]{}",
                    k.name,
                    hint(&k.name, ["dt", "duration", "seed"])
                ),
            );
        }
    }
    let pos = |cx: &mut Ctx, key: &str| -> Option<f64> {
        match r.get(key) {
            None => {
                cx.err(&r.span, format!("[run] needs `{key}` (seconds, > 0)"));
                None
            }
            Some(v) => match v.as_f64() {
                Some(x) if x > 0.0 && x.is_finite() => Some(x),
                Some(x) => {
                    cx.err(&v.span, format!("[run] {key} must be > 0 s, got {x}"));
                    None
                }
                None => {
                    cx.err(
                        &v.span,
                        format!(
                            "[run] {key} must be a number of seconds, found {}",
                            v.a_type_name()
                        ),
                    );
                    None
                }
            },
        }
    };
    let dt = pos(cx, "dt");
    let duration = pos(cx, "duration");
    let seed = match r.get("seed") {
        None => 0,
        Some(v) => match v.value {
            Value::Int(i) if i >= 0 => i as u64,
            _ => {
                cx.err(&v.span, "[run] seed must be a non-negative integer");
                0
            }
        },
    };
    let (dt, duration) = (dt?, duration?);
    let ticks = (duration / dt).round();
    if ticks < 1.0 {
        cx.err(
            &r.span,
            format!("[run] duration {duration} s is shorter than one tick of dt {dt} s"),
        );
        return None;
    }
    if ticks.is_nan() || ticks > MAX_TICKS as f64 {
        cx.err(
            &r.span,
            format!(
                "[run] duration / dt gives {ticks:e} ticks, more than the {MAX_TICKS:e} a run may have: \
                 use a larger dt or a shorter duration"
            ),
        );
        return None;
    }
    Some(RunDef {
        dt,
        duration,
        ticks: ticks as u64,
        seed: seed_override.unwrap_or(seed),
    })
}

fn parse_loop(cx: &mut Ctx, l: &Node) -> Option<LoopDef> {
    const KEYS: [&str; 7] = [
        "blocks",
        "policy",
        "wire",
        "tolerance",
        "max_iterations",
        "on_nonconvergence",
        "name",
    ];
    for (k, _) in l.as_table()? {
        if !KEYS.contains(&k.name.as_str()) {
            cx.err(
                &k.span,
                format!(
                    "unknown key `{}` in [[loop]]{}",
                    k.name,
                    hint(&k.name, KEYS)
                ),
            );
        }
    }
    let mut blocks: Vec<String> = match l.get("blocks") {
        Some(b) => string_list(cx, b, "blocks")
            .into_iter()
            .map(|(s, _)| s)
            .collect(),
        None => {
            cx.err(
                &l.span,
                "[[loop]] needs blocks = [\"a\", \"b\", ...]: exactly the blocks of the loop",
            );
            return None;
        }
    };
    blocks.sort();
    blocks.dedup();
    let name = l
        .get("name")
        .and_then(Node::as_str)
        .map(str::to_string)
        .unwrap_or_else(|| blocks.join("+"));
    let policy = match l.get("policy").map(|p| (p.as_str(), p.span.clone())) {
        Some((Some("fixed_point"), _)) => {
            let tolerance = match l.get("tolerance") {
                None => 1e-12,
                Some(t) => match t.as_f64() {
                    Some(x) if x > 0.0 => x,
                    _ => {
                        cx.err(&t.span, "tolerance must be a positive number");
                        1e-12
                    }
                },
            };
            let max_iterations = match l.get("max_iterations") {
                None => 50,
                Some(m) => match m.value {
                    Value::Int(i) if (1..=1_000_000).contains(&i) => i as u32,
                    _ => {
                        cx.err(&m.span, "max_iterations must be an integer ≥ 1");
                        50
                    }
                },
            };
            let record = match l.get("on_nonconvergence") {
                None => false,
                Some(o) => match o.as_str() {
                    Some("error") => false,
                    Some("record") => true,
                    _ => {
                        cx.err(&o.span, "on_nonconvergence must be \"error\" or \"record\"");
                        false
                    }
                },
            };
            LoopPolicy::FixedPoint {
                tolerance,
                max_iterations,
                record,
            }
        }
        Some((Some("delay"), _)) => {
            let Some(w) = l.get("wire") else {
                cx.err(&l.span, "policy = \"delay\" needs wire = \"a.out -> b.in\" (the wire that gets a unit delay)");
                return None;
            };
            let parsed = w.as_str().and_then(|s| {
                let (a, b) = s.split_once("->")?;
                Some((split_port(a)?, split_port(b)?))
            });
            match parsed {
                Some(p) => LoopPolicy::Delay { wire: p },
                None => {
                    cx.err(&w.span, "wire must read \"a.out -> b.in\"");
                    return None;
                }
            }
        }
        Some((other, span)) => {
            let o = other.unwrap_or("");
            cx.err(
                &span,
                format!(
                    "unknown loop policy `{o}`{}",
                    hint(o, ["fixed_point", "delay"])
                ),
            );
            return None;
        }
        None => {
            cx.err(
                &l.span,
                "[[loop]] needs policy = \"fixed_point\" or \"delay\"",
            );
            return None;
        }
    };
    Some(LoopDef {
        name,
        blocks,
        policy,
        span: l.span.clone(),
    })
}

/// The run seed before `[run]` is parsed: `--seed`, else `[run] seed` (a literal or a `$param`).
fn run_seed(root: &Node, params: &[(Key, Node)], over: Option<u64>) -> u64 {
    if let Some(s) = over {
        return s;
    }
    let node = root.get("run").and_then(|r| r.get("seed"));
    let value = match node.map(|n| &n.value) {
        Some(Value::Str(s)) if s.starts_with('$') => params
            .iter()
            .find(|(k, _)| k.name == s[1..])
            .map(|(_, v)| v.value.clone()),
        other => other.cloned(),
    };
    match value {
        Some(Value::Int(i)) if i >= 0 => i as u64,
        _ => 0,
    }
}

/// A uniform draw in [0, 1) from 53 random bits (portable and exact).
fn unit(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand_chacha::rand_core::Rng as _;
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal draw (Box–Muller, one pair of uniforms per draw).
fn gauss(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    let u1 = 1.0 - unit(rng); // (0, 1]
    let u2 = unit(rng);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A number or an array of numbers, as a flat vector (`None` if it is neither).
fn numbers(n: &Node) -> Option<(Vec<f64>, bool)> {
    match &n.value {
        Value::Int(_) | Value::Float(_) => Some((vec![n.as_f64()?], false)),
        Value::Array(a) => a
            .iter()
            .map(Node::as_f64)
            .collect::<Option<Vec<f64>>>()
            .map(|v| (v, true)),
        _ => None,
    }
}

/// Validates one `[distributions]` entry and replaces the param by its sample.
fn apply_distribution(cx: &mut Ctx, params: &mut [(Key, Node)], k: &Key, spec: &Node, seed: u64) {
    let names: Vec<String> = params.iter().map(|(pk, _)| pk.name.clone()).collect();
    let Some(slot) = params.iter_mut().find(|(pk, _)| pk.name == k.name) else {
        cx.err(
            &k.span,
            format!(
                "[distributions] names `{}`, which [params] does not have{}",
                k.name,
                hint(&k.name, names.iter().map(String::as_str))
            ),
        );
        return;
    };
    let entries = match spec.as_table() {
        Some(t) if t.len() == 1 => t,
        _ => {
            cx.err(
                &spec.span,
                format!(
                    "distribution of `{}` must be one inline table such as {{ uniform = [lo, hi] }}, {{ normal = [mean, sd] }}, {{ scale_uniform = [0.7, 1.3] }}, {{ scale_normal = [1, 0.1] }} or {{ choice = [a, b] }}",
                    k.name
                ),
            );
            return;
        }
    };
    let (kind, args) = (&entries[0].0, &entries[0].1);
    if !DISTRIBUTION_KINDS.contains(&kind.name.as_str()) {
        cx.err(
            &kind.span,
            format!(
                "unknown distribution `{}`{}",
                kind.name,
                hint(&kind.name, DISTRIBUTION_KINDS)
            ),
        );
        return;
    }
    let mut rng = {
        use rand_chacha::rand_core::SeedableRng as _;
        rand_chacha::ChaCha8Rng::seed_from_u64(crate::seed::mix_seed(
            seed,
            &format!("distributions.{}", k.name),
        ))
    };
    let Some(list) = args.as_array() else {
        cx.err(&args.span, format!("`{}` takes an array", kind.name));
        return;
    };
    if kind.name == "choice" {
        if list.is_empty() {
            cx.err(&args.span, "choice needs at least one value");
            return;
        }
        let i = ((unit(&mut rng) * list.len() as f64) as usize).min(list.len() - 1);
        let mut v = list[i].clone();
        v.span = args.span.clone();
        slot.1 = v;
        return;
    }
    if list.len() != 2 {
        cx.err(
            &args.span,
            format!(
                "`{}` takes two entries, [{}], found {}",
                kind.name,
                if kind.name.contains("uniform") {
                    "lo, hi"
                } else {
                    "mean, sd"
                },
                list.len()
            ),
        );
        return;
    }
    let base = &slot.1;
    let Some((base_vals, base_is_array)) = numbers(base) else {
        cx.err(
            &k.span,
            format!(
                "`{}` is {} in [params]: only numbers and arrays of numbers can have a numeric distribution (use choice)",
                k.name,
                base.a_type_name()
            ),
        );
        return;
    };
    if matches!(base.value, Value::Int(_)) {
        cx.err(&k.span, format!("`{}` is an integer in [params]: a numeric distribution gives floats; use {{ choice = [...] }}", k.name));
        return;
    }
    let n = base_vals.len();
    let mut arg = |i: usize| -> Option<Vec<f64>> {
        let node = &list[i];
        match numbers(node) {
            Some((v, false)) => Some(vec![v[0]; n]),
            Some((v, true)) if v.len() == n && base_is_array => Some(v),
            Some((v, true)) => {
                cx.err(
                    &node.span,
                    format!(
                        "this array has {} elements but `{}` {}",
                        v.len(),
                        k.name,
                        if base_is_array {
                            format!("has {n}")
                        } else {
                            "is a number".to_string()
                        }
                    ),
                );
                None
            }
            None => {
                cx.err(
                    &node.span,
                    format!(
                        "expected a number or an array of numbers, found {}",
                        node.a_type_name()
                    ),
                );
                None
            }
        }
    };
    let (Some(a), Some(b)) = (arg(0), arg(1)) else {
        return;
    };
    let uniform = kind.name.ends_with("uniform");
    for (x, y) in a.iter().zip(&b) {
        if uniform && x > y {
            cx.err(
                &args.span,
                format!(
                    "{}: lower bound {x} is above the upper bound {y}",
                    kind.name
                ),
            );
            return;
        }
        if !uniform && *y < 0.0 {
            cx.err(
                &args.span,
                format!("{}: standard deviation {y} is negative", kind.name),
            );
            return;
        }
    }
    let scale = kind.name.starts_with("scale_");
    let out: Vec<f64> = (0..n)
        .map(|i| {
            let r = if uniform {
                a[i] + (b[i] - a[i]) * unit(&mut rng)
            } else {
                a[i] + b[i] * gauss(&mut rng)
            };
            if scale {
                base_vals[i] * r
            } else {
                r
            }
        })
        .collect();
    let span = args.span.clone();
    let value = if base_is_array {
        Value::Array(
            out.into_iter()
                .map(|x| Node {
                    span: span.clone(),
                    value: Value::Float(x),
                })
                .collect(),
        )
    } else {
        Value::Float(out[0])
    };
    slot.1 = Node { span, value };
}
