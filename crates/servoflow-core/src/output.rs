//! Run outputs: `signals.csv`, `summary.json` and the resolved `pipeline.toml`, each written to a
//! temporary file in the same folder and renamed, so an interrupted run never leaves a file that
//! looks complete.

use std::io::Write;
use std::path::Path;

use serde_json::{json, Map, Value};

use crate::engine::Simulation;
use crate::metrics::{json_num, MetricDef, MetricResult};
use crate::model::Model;
use crate::pipeline::{LoopDef, LoopPolicy, PipelineDef, RecordDef, WireDef};

/// The hidden temporary sibling `.NAME.partial-PID{ext}` of `path`, which an atomic write fills
/// and then renames over `path` (`ext` keeps an extension a writer needs, e.g. `".png"`).
pub fn partial_path(path: &Path, ext: &str) -> std::path::PathBuf {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    dir.join(format!(".{name}.partial-{}{ext}", std::process::id()))
}

/// Writes `bytes` to `path` atomically (temporary file + rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = partial_path(path, "");
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)
}

/// The recording as CSV text: a header, then one row per tick. Numbers use Rust's shortest
/// round-trip formatting, so equal runs give byte-identical files.
pub fn signals_csv(sim: &Simulation) -> String {
    let cols = sim.columns();
    let data = sim.data();
    let mut s = String::with_capacity(data.len() * 12);
    s.push_str(&cols.join(","));
    s.push('\n');
    for row in data.chunks(cols.len()) {
        for (i, x) in row.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            use std::fmt::Write as _;
            let _ = write!(s, "{x}");
        }
        s.push('\n');
    }
    s
}

/// The summary object: samples, metrics, events, loop statistics and wall time.
pub fn summary_json(
    sim: &Simulation,
    def: &PipelineDef,
    wall_time_s: f64,
    completed: bool,
) -> Value {
    let mut m = Map::new();
    m.insert("samples".into(), json!(sim.k()));
    m.insert("completed".into(), json!(completed));
    // `base` for the base pipeline, as in the default run folder `runs/<stem>-base/`.
    m.insert(
        "variant".into(),
        json!(def.variant.as_deref().unwrap_or("base")),
    );
    m.insert("seed".into(), json!(def.run.seed));
    m.insert("dt_s".into(), json!(def.run.dt));
    let results = sim.metrics().results();
    for f in sim.metric_summaries() {
        f(&results, &mut m);
    }
    let declared = metrics_json(&results);
    if !declared.is_empty() {
        m.insert("metrics".into(), Value::Object(declared));
    }
    let mut ev = Map::new();
    for (name, count) in sim.events() {
        if count > 0 || !name.ends_with(".nonfinite_output") {
            ev.insert(name.to_string(), json!(count));
        }
    }
    m.insert("events".into(), Value::Object(ev));
    if !sim.loop_stats().is_empty() {
        let mut loops = Map::new();
        for l in sim.loop_stats() {
            let mean = if sim.k() > 0 {
                l.total_iterations as f64 / sim.k() as f64
            } else {
                0.0
            };
            loops.insert(
                l.name.clone(),
                json!({"iterations_total": l.total_iterations, "iterations_mean": mean, "iterations_max": l.max_iterations, "nonconverged_ticks": l.nonconverged_ticks}),
            );
        }
        m.insert("loops".into(), Value::Object(loops));
    }
    m.insert("wall_time_s".into(), json!(wall_time_s));
    Value::Object(m)
}

/// A `[metrics.NAME]` table as TOML, every setting written out.
fn metric_table(m: &MetricDef) -> toml::Table {
    let s = &m.spec;
    let mut t = toml::Table::new();
    let text = |x: &str| toml::Value::String(x.to_string());
    let list = |rs: &[crate::metrics::Reduction]| {
        toml::Value::Array(rs.iter().map(|r| text(r.name())).collect())
    };
    t.insert("signal".into(), text(&m.signal.0));
    if let Some((r, _)) = &m.reference {
        t.insert("reference".into(), text(r));
    }
    t.insert("reduce".into(), list(&s.reduce));
    t.insert("columns".into(), list(&s.columns));
    if let Some(u) = &s.unit {
        t.insert("unit".into(), text(u));
    }
    if let Some(f) = s.from {
        t.insert("from".into(), toml::Value::Float(f));
    }
    if let Some(x) = s.to {
        t.insert("to".into(), toml::Value::Float(x));
    }
    if let Some(c) = &s.components {
        t.insert(
            "components".into(),
            toml::Value::Array(c.iter().map(|&i| toml::Value::Integer(i as i64)).collect()),
        );
    }
    t.insert(
        "per_component".into(),
        toml::Value::Boolean(s.per_component),
    );
    if let Some(r) = s.rate {
        t.insert("rate".into(), text(r.name()));
    }
    t.insert("table".into(), text(s.table.name()));
    if let Some(x) = &s.title {
        t.insert("title".into(), text(x));
    }
    t.insert("digits".into(), toml::Value::Integer(s.digits as i64));
    t
}

/// `summary.json`'s `"metrics"` object: every `[metrics.NAME]` metric with values, as
/// `{"NAME": {"REDUCTION": value, ...}}` (per component: `{"REDUCTION": [value, ...]}`, in the
/// order of its components).
pub fn metrics_json(results: &[MetricResult]) -> Map<String, Value> {
    let mut out = Map::new();
    for r in results
        .iter()
        .filter(|r| r.spec.in_summary && r.has_values())
    {
        let mut m = Map::new();
        for (i, red) in r.spec.reduce.iter().enumerate() {
            let v = if r.spec.per_component {
                Value::Array(r.per_component.iter().map(|c| json_num(c[i])).collect())
            } else {
                json_num(r.values[i])
            };
            m.insert(red.name().into(), v);
        }
        out.insert(r.spec.name.clone(), Value::Object(m));
    }
    out
}

/// The fully resolved pipeline (params substituted, variant applied, defaults filled) as TOML that
/// servoflow can load again.
pub fn resolved_pipeline_toml(model: &Model) -> String {
    let def = &model.def;
    let mut root = toml::Table::new();
    let mut params = toml::Table::new();
    for (k, v) in &def.params {
        params.insert(k.clone(), v.clone());
    }
    root.insert("params".into(), toml::Value::Table(params));
    let mut run = toml::Table::new();
    run.insert("dt".into(), toml::Value::Float(def.run.dt));
    run.insert("duration".into(), toml::Value::Float(def.run.duration));
    run.insert("seed".into(), toml::Value::Integer(def.run.seed as i64));
    root.insert("run".into(), toml::Value::Table(run));
    root.insert("blocks".into(), toml::Value::Table(blocks_table(model)));
    let wires = def.wires.iter().map(wire_table).collect();
    root.insert("wire".into(), toml::Value::Array(wires));
    if !def.loops.is_empty() {
        let loops = def.loops.iter().map(loop_table).collect();
        root.insert("loop".into(), toml::Value::Array(loops));
    }
    if !def.metrics.is_empty() || !def.metric_defs.is_empty() {
        let mut t = toml::Table::new();
        for (k, p, _) in &def.metrics {
            t.insert(k.clone(), toml::Value::String(p.to_string()));
        }
        for m in &def.metric_defs {
            t.insert(m.spec.name.clone(), toml::Value::Table(metric_table(m)));
        }
        root.insert("metrics".into(), toml::Value::Table(t));
    }
    // No [ablate]: the resolved pipeline has no variants for its baseline to name.
    root.insert(
        "record".into(),
        toml::Value::Table(record_table(&def.record)),
    );
    let header = format!(
        "# Resolved pipeline: {}{} (params substituted, defaults filled)\n",
        def.source.name,
        def.variant
            .as_ref()
            .map(|v| format!(", variant `{v}`"))
            .unwrap_or_default()
    );
    header + &toml::to_string(&toml::Value::Table(root)).unwrap_or_default()
}

/// `[blocks]` of the resolved pipeline: each instance's type, sample period (s, when not every
/// tick) and resolved params.
fn blocks_table(model: &Model) -> toml::Table {
    let def = &model.def;
    let mut blocks = toml::Table::new();
    for (inst, bd) in model.instances.iter().zip(&def.blocks) {
        let mut t = toml::Table::new();
        t.insert("type".into(), toml::Value::String(inst.type_name.clone()));
        if bd.period != 1 {
            t.insert(
                "sample_period".into(),
                toml::Value::Float(def.run.dt * bd.period as f64),
            );
        }
        for (k, v) in inst.params.table() {
            t.insert(k.clone(), v.clone());
        }
        blocks.insert(inst.name.clone(), toml::Value::Table(t));
    }
    blocks
}

/// One `[[wire]]` table.
fn wire_table(w: &WireDef) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("from".into(), toml::Value::String(w.from.to_string()));
    t.insert("to".into(), toml::Value::String(w.to.to_string()));
    if w.delay > 0 {
        t.insert("delay".into(), toml::Value::Integer(w.delay as i64));
    }
    toml::Value::Table(t)
}

/// One `[[loop]]` table: its name, blocks and policy.
fn loop_table(l: &LoopDef) -> toml::Value {
    let mut t = toml::Table::new();
    t.insert("name".into(), toml::Value::String(l.name.clone()));
    t.insert(
        "blocks".into(),
        toml::Value::Array(
            l.blocks
                .iter()
                .map(|b| toml::Value::String(b.clone()))
                .collect(),
        ),
    );
    match &l.policy {
        LoopPolicy::FixedPoint {
            tolerance,
            max_iterations,
            record,
        } => {
            t.insert("policy".into(), "fixed_point".into());
            t.insert("tolerance".into(), toml::Value::Float(*tolerance));
            t.insert(
                "max_iterations".into(),
                toml::Value::Integer(*max_iterations as i64),
            );
            t.insert(
                "on_nonconvergence".into(),
                (if *record { "record" } else { "error" }).into(),
            );
        }
        LoopPolicy::Delay { wire } => {
            t.insert("policy".into(), "delay".into());
            t.insert(
                "wire".into(),
                toml::Value::String(format!("{} -> {}", wire.0, wire.1)),
            );
        }
    }
    toml::Value::Table(t)
}

/// `[record]`: `signals = "all"` or the list of recorded ports.
fn record_table(record: &RecordDef) -> toml::Table {
    let mut rec = toml::Table::new();
    match record {
        RecordDef::All => {
            rec.insert("signals".into(), "all".into());
        }
        RecordDef::Signals(list) => {
            rec.insert(
                "signals".into(),
                toml::Value::Array(
                    list.iter()
                        .map(|(p, _)| toml::Value::String(p.to_string()))
                        .collect(),
                ),
            );
        }
    }
    rec
}

/// An output folder written as a whole: every file goes into a hidden sibling staging folder
/// (`.NAME.staging-PID` next to `NAME`), which [`Staged::commit`] moves into place with two
/// renames (the old folder aside to `.NAME.old-PID`, the staging folder in, the old one removed).
/// So the output folder only ever holds one complete run's files: after a crash it is either the
/// previous complete folder, absent (killed between the two renames; the previous one is then in
/// `.NAME.old-PID`), or the new complete folder, and any leftover is a hidden sibling whose name
/// says it is incomplete. Leftovers of earlier crashes are removed when the next staging starts.
/// Dropping a `Staged` without committing removes the staging folder and leaves `NAME` as it was.
#[derive(Debug)]
pub struct Staged {
    target: std::path::PathBuf,
    staging: std::path::PathBuf,
    committed: bool,
}

impl Staged {
    /// Starts staging the folder `target` (created at commit; its parent is created now).
    pub fn new(target: &Path) -> std::io::Result<Staged> {
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = match target.file_name() {
            Some(n) => n.to_string_lossy().to_string(),
            None => {
                return Err(std::io::Error::other(format!(
                    "{} does not end in a folder name",
                    target.display()
                )))
            }
        };
        if target.exists() && !target.is_dir() {
            return Err(std::io::Error::other(format!(
                "{} exists and is not a folder",
                target.display()
            )));
        }
        std::fs::create_dir_all(parent)?;
        for e in std::fs::read_dir(parent)?.flatten() {
            let n = e.file_name().to_string_lossy().to_string();
            if n.starts_with(&format!(".{name}.staging-"))
                || n.starts_with(&format!(".{name}.old-"))
            {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        let staging = parent.join(format!(".{name}.staging-{}", std::process::id()));
        std::fs::create_dir(&staging)?;
        Ok(Staged {
            target: target.to_path_buf(),
            staging,
            committed: false,
        })
    }

    /// The staging folder: write every output here.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Moves the staging folder into place (replacing the previous folder as a whole). On error
    /// the previous folder is put back as it was.
    pub fn commit(mut self) -> std::io::Result<()> {
        let parent = self
            .staging
            .parent()
            .unwrap_or(Path::new("."))
            .to_path_buf();
        if self.target.exists() {
            let name = self
                .target
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            self.check_replaceable()?;
            let old = parent.join(format!(".{name}.old-{}", std::process::id()));
            std::fs::rename(&self.target, &old)?;
            if let Err(e) = std::fs::rename(&self.staging, &self.target) {
                let _ = std::fs::rename(&old, &self.target);
                return Err(e);
            }
            if let Err(e) = std::fs::remove_dir_all(&old) {
                // An entry of the old folder cannot be removed (an immutable file): put it back.
                let _ = std::fs::rename(&self.target, &self.staging);
                let _ = std::fs::rename(&old, &self.target);
                return Err(std::io::Error::other(format!(
                    "cannot replace {}: {e} (the folder is left as it was)",
                    self.target.display()
                )));
            }
            self.committed = true;
        } else {
            std::fs::rename(&self.staging, &self.target)?;
            self.committed = true;
        }
        if let Ok(d) = std::fs::File::open(&parent) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl Staged {
    /// Refuses to replace an entry of the old folder by one of another kind (a folder where a
    /// file goes, or the reverse): the user put it there.
    fn check_replaceable(&self) -> std::io::Result<()> {
        for e in std::fs::read_dir(&self.staging)?.flatten() {
            let old = self.target.join(e.file_name());
            let Ok(meta) = std::fs::symlink_metadata(&old) else {
                continue;
            };
            if meta.is_dir() != e.path().is_dir() {
                return Err(std::io::Error::other(format!(
                    "cannot replace {} ({}) by a {}: move it away (the folder is left as it was)",
                    old.display(),
                    if meta.is_dir() { "a folder" } else { "a file" },
                    if meta.is_dir() { "file" } else { "folder" }
                )));
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}
