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

mod distributions;
mod loops;
mod overlay;
mod params;
pub mod schema;
mod sections;
mod syntax;

use std::ops::Range;
use std::path::Path;

use crate::diag::{Diagnostic, Diagnostics, Source};
use crate::doc::{self, Key, Node};

use syntax::Ctx;
pub use syntax::{name_problem, split_port};

/// The distribution kinds `[distributions]` accepts (see [`schema::DISTRIBUTIONS`]).
pub const DISTRIBUTION_KINDS: &[&str] = schema::DISTRIBUTIONS.keys;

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
    /// Span of the `delay` key, when the wire has one (errors about its delay line point there).
    pub delay_span: Option<Range<usize>>,
}

impl WireDef {
    /// `a.out -> b.in`.
    pub fn label(&self) -> String {
        format!("{} -> {}", self.from, self.to)
    }
}

/// How a loop is resolved: `fixed_point`, or `delay` on the wire `from -> to`.
pub type LoopPolicy = crate::graph::LoopPolicy<(PortRef, PortRef)>;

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
        .map(|root| variant_names_of(&root))
        .unwrap_or_default()
}

/// The variant names of a parsed file, in file order.
fn variant_names_of(root: &Node) -> Vec<String> {
    root.get("variants")
        .and_then(|v| v.as_table())
        .map(|t| t.iter().map(|(k, _)| k.name.clone()).collect())
        .unwrap_or_default()
}

/// Loads and resolves a pipeline from its text.
pub fn load(src: &Source, opts: &LoadOptions) -> Result<PipelineDef, Diagnostics> {
    load_with_distributions(src, opts, None)
}

/// Loads like [`load`], sampling the `[distributions]` of `extra` (a file holding only a
/// `[distributions]` table, `--distributions FILE`) as well; its entries replace the pipeline's
/// own entries of the same name. Errors in `extra` carry its own `FILE:LINE:COL`.
///
/// The stages, in order: syntax and finiteness of the whole file, `[params]`, the variant's
/// params, `[distributions]`, `--set`, the variant's overlay of blocks, wires, loops and metrics,
/// then each section parsed with `$name` references substituted. Every error of every stage is
/// collected (an unknown variant stops early: nothing else could be checked against it).
pub fn load_with_distributions(
    src: &Source,
    opts: &LoadOptions,
    extra: Option<&Source>,
) -> Result<PipelineDef, Diagnostics> {
    let extra_root = extra.map(distributions::parse_extra).transpose()?;
    let root = doc::parse(src)?;
    let mut cx = Ctx::new(src);
    if src.text.trim().is_empty() {
        cx.err(&(0..0), "the pipeline file is empty: it needs at least a [run] table with dt and duration, and [blocks.*]");
        return Err(Diagnostics(cx.errors));
    }
    schema::TOP.check_table(&mut cx, &root);
    root.visit_floats(&mut |x, span| {
        if !x.is_finite() {
            cx.errors.push(src.diag(
                span.start,
                format!("the number {x} is not finite: every number in a pipeline must be finite"),
            ));
        }
    });
    for (k, _) in root
        .get("variants")
        .and_then(Node::as_table)
        .into_iter()
        .flatten()
    {
        syntax::check_name(&mut cx, "variant", &k.name, &k.span);
    }
    let (mut params, params_span) = params::read_params(&mut cx, &root);
    let Ok(variant) = overlay::select(&mut cx, &root, opts.variant.as_deref()) else {
        return Err(Diagnostics(cx.errors));
    };
    if let Some(v) = variant {
        params::apply_variant_params(&mut cx, &mut params, v);
    }
    let seed = params::run_seed(&root, &params, &opts.sets, opts.seed);
    let extra_pair = extra.zip(extra_root.as_ref());
    distributions::apply_all(&mut cx, &root, extra_pair, &mut params, seed);
    params::apply_sets(&mut cx, &mut params, &opts.sets, &params_span);
    let lookup = params.clone();

    let mut parts = overlay::base_parts(&mut cx, &root);
    if let Some(v) = variant {
        overlay::apply(&mut cx, &mut parts, v);
    }
    let def = resolve(&mut cx, &root, &parts, &lookup, opts.seed);
    if !cx.errors.is_empty() {
        return Err(Diagnostics(cx.errors));
    }
    let (run, blocks, wires, loops, (metrics, metric_defs), record) = def;
    let variant_names = variant_names_of(&root);
    let ablate_baseline = sections::parse_ablate(&mut cx, root.get("ablate"), &variant_names);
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
        blocks,
        wires,
        loops,
        metrics,
        metric_defs,
        ablate_baseline,
        record,
        variant_names,
    })
}

/// The sections parsed from the overlaid parts, `$name` references substituted from `lookup`.
type Resolved = (
    Option<RunDef>,
    Vec<BlockDef>,
    Vec<WireDef>,
    Vec<LoopDef>,
    (
        Vec<(String, PortRef, Range<usize>)>,
        Vec<crate::metrics::MetricDef>,
    ),
    RecordDef,
);

/// Parses `[run]`, the blocks, wires, loops, metrics and `[record]`.
fn resolve(
    cx: &mut Ctx,
    root: &Node,
    parts: &overlay::Parts,
    lookup: &[(Key, Node)],
    seed: Option<u64>,
) -> Resolved {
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
            params::substitute(cx, &mut r, lookup);
            sections::parse_run(cx, &r, seed)
        }
    };
    let blocks = sections::parse_blocks(cx, &parts.blocks, lookup, run.as_ref());
    let wires = sections::parse_wires(cx, &parts.wires);
    let mut loops = Vec::new();
    for l in &parts.loops {
        let mut l = l.clone();
        params::substitute(cx, &mut l, lookup);
        if let Some(d) = loops::parse_loop(cx, &l) {
            loops.push(d);
        }
    }
    let metrics = sections::parse_metrics(cx, &parts.metrics, lookup);
    let unrecorded = overlay::unrecorded_blocks(root, parts);
    let record = sections::parse_record(cx, root.get("record"), &unrecorded);
    (run, blocks, wires, loops, metrics, record)
}
