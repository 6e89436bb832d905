//! Building a pipeline: instantiate each block from its type and params, resolve port shapes,
//! check the wiring, and analyse the loops. The result, a [`Model`], is ready to allocate and run.

use std::collections::{BTreeSet, HashMap};
use std::ops::Range;

mod memory;
mod metrics;
mod plan;

pub use memory::shape_bytes;

use crate::block::{Block, PortSpec};
use crate::diag::{hint, Diagnostic, Diagnostics};
use crate::graph::Plan;
use crate::metrics::{ResolvedMetric, SummaryFn};
use crate::params::ParamValues;
use crate::pipeline::{PipelineDef, PortRef, RecordDef};
use crate::registry::{BuildError, Registry};
use crate::signal::Shape;

/// A block instance in a built model.
pub struct Instance {
    /// Instance name.
    pub name: String,
    /// Type name.
    pub type_name: String,
    /// The block.
    pub block: Box<dyn Block>,
    /// Resolved parameter values (defaults filled).
    pub params: ParamValues,
    /// Sample period in base ticks.
    pub period: u64,
    /// Resolved input shapes.
    pub input_shapes: Vec<Shape>,
    /// Resolved output shapes.
    pub output_shapes: Vec<Shape>,
}

/// A resolved wire between two instances (defined with the scheduler's topology).
pub use crate::graph::Wire;

/// A port by index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PortId {
    /// Block index.
    pub block: usize,
    /// Output index.
    pub port: usize,
}

/// A built pipeline: blocks, wires, resolved shapes and the execution plan.
pub struct Model {
    /// The loaded definition.
    pub def: PipelineDef,
    /// Block instances, in file order.
    pub instances: Vec<Instance>,
    /// Wires.
    pub wires: Vec<Wire>,
    /// Execution plan (order, loops).
    pub plan: Plan,
    /// The metrics, resolved (the presets' first, then the `[metrics.NAME]` tables).
    pub metrics: Vec<ResolvedMetric>,
    /// The `summary.json` writers of the metric presets the pipeline uses.
    pub metric_summaries: Vec<SummaryFn>,
    /// Recorded output ports, in column order.
    pub record: Vec<PortId>,
}

impl Model {
    /// Index of the block called `name`.
    pub fn block_index(&self, name: &str) -> Option<usize> {
        self.instances.iter().position(|i| i.name == name)
    }
    /// `block.port` name of an output.
    pub fn port_name(&self, p: PortId) -> String {
        format!(
            "{}.{}",
            self.instances[p.block].name,
            self.instances[p.block].block.outputs()[p.port].name
        )
    }
}

/// Builds a model from a loaded pipeline, collecting every error.
pub fn build(def: PipelineDef, registry: &Registry) -> Result<Model, Diagnostics> {
    let src = def.source.clone();
    let mut errors: Vec<Diagnostic> = Vec::new();
    let mut err = |span: &Range<usize>, msg: String| errors.push(src.diag(span.start, msg));

    let mut instances = instantiate(&def, registry, &mut err);
    let (mut wires, wired) = resolve_wires(&def, &instances, &mut err);
    check_shapes(&def, &mut instances, &wires, &wired, &mut err);
    if !errors.is_empty() {
        return Err(Diagnostics(errors));
    }
    let instances: Vec<Instance> = instances
        .into_iter()
        .map(|i| i.expect("no errors"))
        .collect();

    // 5. Loops and order (a `delay` loop policy adds a tick of delay to its wire), then the
    // memory bound, which counts those delay lines too.
    let plan = plan::plan(&def, &instances, &mut wires)?;
    memory::check(&def, &instances, &wires)?;

    let (metrics, metric_summaries, record) = metrics_and_record(&def, &instances, registry)?;
    Ok(Model {
        def,
        instances,
        wires,
        plan,
        metrics,
        metric_summaries,
        record,
    })
}

/// Step 1: each block instantiated from the registry with its checked params (`None` where it
/// failed, with the error reported).
fn instantiate(
    def: &PipelineDef,
    registry: &Registry,
    err: &mut dyn FnMut(&Range<usize>, String),
) -> Vec<Option<Instance>> {
    // 1. Instantiate.
    let mut instances: Vec<Option<Instance>> = Vec::new();
    for b in &def.blocks {
        let Some(bt) = registry.get(&b.type_name) else {
            err(
                &b.type_span,
                format!(
                    "unknown block type `{}`{}; `servoflow blocks` lists the registered types",
                    b.type_name,
                    hint(&b.type_name, registry.names())
                ),
            );
            instances.push(None);
            continue;
        };
        let mut ok = true;
        let mut given = Vec::new();
        for (k, v) in &b.params {
            match bt.params.iter().find(|s| s.name == k.name) {
                None => {
                    ok = false;
                    let names = bt.params.iter().map(|s| s.name);
                    err(
                        &k.span,
                        format!(
                            "block `{}` ({}) has no parameter `{}`{}",
                            b.name.name,
                            b.type_name,
                            k.name,
                            hint(&k.name, names)
                        ),
                    );
                }
                Some(spec) => match spec.check(v) {
                    Ok(()) => given.push((k.name.clone(), v.to_toml())),
                    Err(e) => {
                        ok = false;
                        err(
                            &v.span,
                            format!("parameter `{}` of block `{}`: {e}", k.name, b.name.name),
                        );
                    }
                },
            }
        }
        if !ok {
            instances.push(None);
            continue;
        }
        let values = ParamValues::from_checked(&bt.params, &given);
        // A parameter that does not fit the sample period (a delay in seconds that is not a whole
        // number of ticks) is a build error at that parameter too.
        let dt = def.run.dt * b.period as f64;
        let built = (bt.build)(&values).and_then(|block| match block.check_period(dt) {
            Ok(()) => Ok(block),
            Err(e) => Err(BuildError::param(e.param, e.message)),
        });
        match built {
            Ok(block) => {
                let input_shapes = block.inputs().iter().map(|p| p.shape).collect();
                let output_shapes = block.outputs().iter().map(|p| p.shape).collect();
                instances.push(Some(Instance {
                    name: b.name.name.clone(),
                    type_name: b.type_name.clone(),
                    block,
                    params: values,
                    period: b.period,
                    input_shapes,
                    output_shapes,
                }))
            }
            Err(e) => {
                // A fault of one parameter is reported at its value (or at the block's header
                // when the parameter took its default).
                let span = e
                    .param
                    .as_deref()
                    .and_then(|p| b.params.iter().find(|(k, _)| k.name == p))
                    .map_or(&b.name.span, |(_, v)| &v.span);
                err(
                    span,
                    format!("block `{}` ({}): {e}", b.name.name, b.type_name),
                );
                instances.push(None);
            }
        }
    }

    instances
}

/// Step 2: wires resolved to block and port indices, and for each input the wire that feeds it.
#[allow(clippy::type_complexity)]
fn resolve_wires(
    def: &PipelineDef,
    instances: &[Option<Instance>],
    mut err: &mut dyn FnMut(&Range<usize>, String),
) -> (Vec<Wire>, Vec<Vec<Option<usize>>>) {
    let src = &def.source;
    // 2. Resolve wires.
    // Name → index, first declaration wins (a hash map keeps resolution linear in the wire count).
    let mut block_index: HashMap<&str, usize> = HashMap::with_capacity(def.blocks.len());
    for (bi, b) in def.blocks.iter().enumerate() {
        block_index.entry(b.name.name.as_str()).or_insert(bi);
    }
    let find_block = |name: &str| block_index.get(name).copied();
    let mut wires: Vec<Wire> = Vec::new();
    let mut wired: Vec<Vec<Option<usize>>> = instances
        .iter()
        .map(|i| {
            i.as_ref()
                .map(|i| vec![None; i.block.inputs().len()])
                .unwrap_or_default()
        })
        .collect();
    for (wi, w) in def.wires.iter().enumerate() {
        let resolve = |r: &PortRef,
                       span: &Range<usize>,
                       output: bool,
                       err: &mut dyn FnMut(&Range<usize>, String)|
         -> Option<(usize, usize)> {
            let Some(bi) = find_block(&r.block) else {
                err(
                    span,
                    format!(
                        "no block `{}`{}",
                        r.block,
                        hint(&r.block, def.blocks.iter().map(|b| b.name.name.as_str()))
                    ),
                );
                return None;
            };
            let inst = instances[bi].as_ref()?;
            let ports: &[PortSpec] = if output {
                inst.block.outputs()
            } else {
                inst.block.inputs()
            };
            match ports.iter().position(|p| p.name == r.port) {
                Some(pi) => Some((bi, pi)),
                None => {
                    let what = if output { "output" } else { "input" };
                    let names: Vec<&str> = ports.iter().map(|p| p.name.as_str()).collect();
                    let other: &[PortSpec] = if output {
                        inst.block.inputs()
                    } else {
                        inst.block.outputs()
                    };
                    let extra = if other.iter().any(|p| p.name == r.port) {
                        format!(
                            " (`{}` is an {} of it: wires go from an output to an input)",
                            r.port,
                            if output { "input" } else { "output" }
                        )
                    } else {
                        hint(&r.port, names.iter().copied())
                    };
                    err(
                        span,
                        format!(
                            "block `{}` ({}) has no {what} `{}`{extra}",
                            r.block, inst.type_name, r.port
                        ),
                    );
                    None
                }
            }
        };
        let from = resolve(&w.from, &w.from_span, true, &mut err);
        let to = resolve(&w.to, &w.to_span, false, &mut err);
        let (Some((fb, fp)), Some((tb, tp))) = (from, to) else {
            continue;
        };
        if let Some(prev) = wired[tb][tp] {
            let pw = &def.wires[prev];
            let (l, _) = src.line_col(pw.span.start);
            err(&w.to_span, format!("input `{}` is wired twice: here and at line {l} (`{}`); remove one of the wires", w.to, pw.label()));
            continue;
        }
        wired[tb][tp] = Some(wi);
        wires.push(Wire {
            from_block: fb,
            from_port: fp,
            to_block: tb,
            to_port: tp,
            delay: w.delay,
            def: wi,
        });
    }

    (wires, wired)
}

/// Steps 3 and 4: unwired inputs, then vector lengths inferred along the wires and checked.
fn check_shapes(
    def: &PipelineDef,
    instances: &mut [Option<Instance>],
    wires: &[Wire],
    wired: &[Vec<Option<usize>>],
    err: &mut dyn FnMut(&Range<usize>, String),
) {
    // 3. Unwired inputs.
    for (bi, inst) in instances.iter().enumerate() {
        let Some(inst) = inst else { continue };
        for (pi, p) in inst.block.inputs().iter().enumerate() {
            if wired[bi][pi].is_none() && !p.optional {
                err(
                    &def.blocks[bi].name.span,
                    format!(
                        "input `{}.{}` is not wired: add a [[wire]] with to = \"{}.{}\" ({})",
                        inst.name, p.name, inst.name, p.name, p.doc
                    ),
                );
            }
        }
    }

    // 4. Shapes: propagate vector lengths along wires and within groups until nothing changes.
    propagate_shapes(instances, wires);
    for w in wires {
        let (Some(a), Some(b)) = (&instances[w.from_block], &instances[w.to_block]) else {
            continue;
        };
        let (sa, sb) = (a.output_shapes[w.from_port], b.input_shapes[w.to_port]);
        let wd = &def.wires[w.def];
        if sa.kind() != sb.kind() {
            err(
                &wd.span,
                format!(
                    "`{}` carries a {} but `{}` expects a {}",
                    wd.from,
                    sa.kind(),
                    wd.to,
                    sb.kind()
                ),
            );
        } else if sa != Shape::Vector(None) && sb != Shape::Vector(None) && !sa.fits(&sb) {
            err(
                &wd.span,
                format!(
                    "shape mismatch: `{}` is {sa} but `{}` is {sb}; wire `{}` from a port of shape {sb} (or change the source's length)",
                    wd.from, wd.to, wd.to
                ),
            );
        }
    }
    for (bi, inst) in instances.iter().enumerate() {
        let Some(inst) = inst else { continue };
        for (i, s) in inst.input_shapes.iter().enumerate() {
            if *s == Shape::Vector(None) && wired[bi][i].is_some() {
                err(&def.blocks[bi].name.span, format!("cannot infer the length of input `{}.{}` from the wiring; wire it from a port of known length", inst.name, inst.block.inputs()[i].name));
            }
        }
        for (o, s) in inst.output_shapes.iter().enumerate() {
            if *s == Shape::Vector(None) {
                err(&def.blocks[bi].name.span, format!("cannot infer the length of output `{}.{}`: wire its input(s) from ports of known length", inst.name, inst.block.outputs()[o].name));
            }
        }
    }
    // Unwired optional inputs of unknown length get length 0.
    for inst in instances.iter_mut().flatten() {
        for s in inst.input_shapes.iter_mut() {
            if *s == Shape::Vector(None) {
                *s = Shape::Vector(Some(0));
            }
        }
    }
}

/// The output port `r` (written at `span`), or an error naming what is there instead.
fn find_output(
    src: &crate::diag::Source,
    index: &HashMap<&str, usize>,
    instances: &[Instance],
    r: &PortRef,
    span: &Range<usize>,
    errors: &mut Vec<Diagnostic>,
) -> Option<PortId> {
    let Some(bi) = index.get(r.block.as_str()).copied() else {
        errors.push(src.diag(
            span.start,
            format!(
                "no block `{}`{}",
                r.block,
                hint(&r.block, instances.iter().map(|i| i.name.as_str()))
            ),
        ));
        return None;
    };
    let outs = instances[bi].block.outputs();
    match outs.iter().position(|p| p.name == r.port) {
        Some(pi) => Some(PortId {
            block: bi,
            port: pi,
        }),
        None => {
            errors.push(src.diag(
                span.start,
                format!(
                    "block `{}` has no output `{}`{}",
                    r.block,
                    r.port,
                    hint(&r.port, outs.iter().map(|p| p.name.as_str()))
                ),
            ));
            None
        }
    }
}

/// Step 6: the metrics and the `[record]` ports resolved and checked.
#[allow(clippy::type_complexity)]
fn metrics_and_record(
    def: &PipelineDef,
    instances: &[Instance],
    registry: &Registry,
) -> Result<(Vec<ResolvedMetric>, Vec<SummaryFn>, Vec<PortId>), Diagnostics> {
    let src = &def.source;
    // 6. Metrics and record.
    let mut errors = Vec::new();
    let mut instance_index: HashMap<&str, usize> = HashMap::with_capacity(instances.len());
    for (bi, i) in instances.iter().enumerate() {
        instance_index.entry(i.name.as_str()).or_insert(bi);
    }
    let find_output = |r: &PortRef, span: &Range<usize>, errors: &mut Vec<Diagnostic>| {
        find_output(src, &instance_index, instances, r, span, errors)
    };
    let (metrics, summaries) =
        metrics::resolve_metrics(def, instances, &instance_index, registry, &mut errors);
    let record = match &def.record {
        RecordDef::All => instances
            .iter()
            .enumerate()
            .flat_map(|(bi, inst)| {
                inst.output_shapes
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| matches!(s, Shape::Vector(_)))
                    .map(move |(pi, _)| PortId {
                        block: bi,
                        port: pi,
                    })
            })
            .collect(),
        RecordDef::Signals(list) => {
            let mut out = Vec::new();
            for (p, span) in list {
                if let Some(id) = find_output(p, span, &mut errors) {
                    if matches!(instances[id.block].output_shapes[id.port], Shape::Vector(_)) {
                        out.push(id);
                    } else {
                        errors.push(src.diag(
                            span.start,
                            format!("`{p}` is not numeric and cannot be recorded to signals.csv"),
                        ));
                    }
                }
            }
            out
        }
    };
    if !errors.is_empty() {
        return Err(Diagnostics(errors));
    }
    Ok((metrics, summaries, record))
}

/// Fills unknown vector lengths from the other end of each wire (and within port groups) until
/// nothing changes. Equivalent to sweeping all wires in file order until a sweep changes nothing,
/// but a wire is only looked at again once one of its blocks changed: a worklist ordered as the
/// sweeps would visit it, so the result is the same and the cost is near-linear in the wire count
/// (the plain sweep was quadratic on a chain wired in reverse order).
fn propagate_shapes(instances: &mut [Option<Instance>], wires: &[Wire]) {
    let mut wires_of: Vec<Vec<usize>> = vec![Vec::new(); instances.len()];
    for (wi, w) in wires.iter().enumerate() {
        wires_of[w.from_block].push(wi);
        if w.to_block != w.from_block {
            wires_of[w.to_block].push(wi);
        }
    }
    // The wires still to visit in the current sweep (after the current position) and the next.
    let mut current: BTreeSet<usize> = (0..wires.len()).collect();
    let mut next: BTreeSet<usize> = BTreeSet::new();
    while !current.is_empty() {
        while let Some(wi) = current.pop_first() {
            let w = &wires[wi];
            let (Some(a), Some(b)) = (&instances[w.from_block], &instances[w.to_block]) else {
                continue;
            };
            let (sa, sb) = (a.output_shapes[w.from_port], b.input_shapes[w.to_port]);
            let changed_block = match (sa, sb) {
                (Shape::Vector(Some(n)), Shape::Vector(None)) => {
                    set_len(instances[w.to_block].as_mut().unwrap(), false, w.to_port, n);
                    w.to_block
                }
                (Shape::Vector(None), Shape::Vector(Some(n))) => {
                    set_len(
                        instances[w.from_block].as_mut().unwrap(),
                        true,
                        w.from_port,
                        n,
                    );
                    w.from_block
                }
                _ => continue,
            };
            for &other in &wires_of[changed_block] {
                if other > wi {
                    current.insert(other);
                } else {
                    next.insert(other);
                }
            }
        }
        std::mem::swap(&mut current, &mut next);
    }
}

fn set_len(inst: &mut Instance, output: bool, port: usize, n: usize) {
    let group = if output {
        inst.block.outputs()[port].group
    } else {
        inst.block.inputs()[port].group
    };
    let shapes = if output {
        &mut inst.output_shapes
    } else {
        &mut inst.input_shapes
    };
    shapes[port] = Shape::Vector(Some(n));
    if group != 0 {
        for (i, p) in inst.block.inputs().iter().enumerate() {
            if p.group == group && inst.input_shapes[i] == Shape::Vector(None) {
                inst.input_shapes[i] = Shape::Vector(Some(n));
            }
        }
        for (i, p) in inst.block.outputs().iter().enumerate() {
            if p.group == group && inst.output_shapes[i] == Shape::Vector(None) {
                inst.output_shapes[i] = Shape::Vector(Some(n));
            }
        }
    }
}
