//! The generator of random pipeline files for the property test: block types from the
//! registry, their params, wirings, loops and `[[loop]]` policies, the other sections and names
//! (hostile ones too), all drawn from one seeded stream.

use servoflow::core::{ParamSpec, Registry, Shape};

use super::values::{lit, q, Gen, Level, Rng};

/// What the generator knows of one block type: its params and its default ports.
pub(super) struct TypeInfo {
    name: &'static str,
    params: Vec<ParamSpec>,
    /// (name, shape, optional)
    inputs: Vec<(String, Shape, bool)>,
    /// (name, shape)
    outputs: Vec<(String, Shape)>,
}

pub(super) fn catalog(reg: &Registry) -> Vec<TypeInfo> {
    reg.types()
        .map(|t| {
            let (inputs, outputs) = match t.build_default() {
                Ok(b) => (
                    b.ports()
                        .inputs()
                        .iter()
                        .map(|p| (p.name.clone(), p.shape, p.optional))
                        .collect(),
                    b.ports()
                        .outputs()
                        .iter()
                        .map(|p| (p.name.clone(), p.shape))
                        .collect(),
                ),
                Err(_) => (vec![], vec![]),
            };
            TypeInfo {
                name: t.name,
                params: t.params.clone(),
                inputs,
                outputs,
            }
        })
        .collect()
}

/// One generated block: its name and type, and fixed params (a provider) or random ones.
struct Blk<'a> {
    name: String,
    ty: &'a TypeInfo,
    fixed: Option<String>,
}

/// Whether an output of shape `s` may feed an input of shape `want` (as far as defaults tell).
fn fits(s: &Shape, want: &Shape) -> bool {
    match (s, want) {
        (Shape::Vector(a), Shape::Vector(b)) => a.is_none() || b.is_none() || a == b,
        (a, b) => a.kind() == b.kind(),
    }
}

/// At level 0, a block that provides each required input no block provides yet: a `constant`
/// of the input's length, a `software_camera` for an image (its poses from constants), an
/// `optical_flow` for a flow set; so that plausible pipelines mostly validate and run.
fn add_providers<'a>(types: &'a [TypeInfo], blocks: &mut Vec<Blk<'a>>) {
    let ty = |n: &str| types.iter().find(|t| t.name == n).expect("a shipped type");
    let mut i = 0;
    while i < blocks.len() && blocks.len() < 40 {
        let needs: Vec<Shape> = blocks[i]
            .ty
            .inputs
            .iter()
            .filter(|(_, s, optional)| {
                !optional
                    && !blocks
                        .iter()
                        .any(|b| b.ty.outputs.iter().any(|(_, o)| fits(o, s)))
            })
            .map(|(_, s, _)| *s)
            .collect();
        for s in needs {
            let n = blocks.len();
            let (t, fixed) = match s {
                Shape::Vector(len) => {
                    let zeros = vec!["0.5"; len.unwrap_or(3)].join(", ");
                    ("constant", format!("value = [{zeros}]\n"))
                }
                Shape::Image { .. } => ("software_camera", String::new()),
                Shape::Flow { .. } => ("optical_flow", String::new()),
            };
            blocks.push(Blk {
                name: format!("p{n}"),
                ty: ty(t),
                fixed: Some(fixed),
            });
        }
        i += 1;
    }
}

/// An output whose default shape fits `want` (or any output at level ≥ 1, now and then).
fn source_for<'b>(g: &mut Gen, blocks: &'b [Blk], want: &Shape) -> Option<(&'b str, &'b str)> {
    let any = g.level.0 >= 1 && g.rng.chance(0.15);
    // An inferred input is best fed from a port of known length (else nothing fixes its length).
    let known = *want == Shape::Vector(None) && g.rng.chance(0.8);
    let outputs = || {
        blocks
            .iter()
            .flat_map(|b| b.ty.outputs.iter().map(move |(p, s)| (b, p, s)))
    };
    let mut all: Vec<(&str, &str)> = outputs()
        .filter(|(_, _, s)| any || (fits(s, want) && !(known && **s == Shape::Vector(None))))
        .map(|(b, p, _)| (b.name.as_str(), p.as_str()))
        .collect();
    if all.is_empty() {
        all = outputs()
            .filter(|(_, _, s)| fits(s, want))
            .map(|(b, p, _)| (b.name.as_str(), p.as_str()))
            .collect();
    }
    (!all.is_empty()).then(|| *g.rng.pick(&all))
}

/// A random pipeline file.
pub(super) fn generate(seed: u64, types: &[TypeInfo]) -> String {
    let mut rng = Rng(seed);
    let level = Level(*rng.pick(&[0, 0, 0, 1, 2]));
    let mut g = Gen {
        rng,
        level,
        params: vec![],
    };
    let mut t = format!("# random pipeline {seed}, level {}\n", level.0);
    params_section(&mut g, &mut t);
    run_section(&mut g, &mut t);
    let most = if g.rng.chance(0.1) { 24 } else { 7 };
    let n = 1 + g.rng.below(most);
    let mut blocks: Vec<Blk> = Vec::with_capacity(n);
    for i in 0..n {
        let name = g.name(i, "b");
        let ty = g.rng.pick(types);
        blocks.push(Blk {
            name,
            ty,
            fixed: None,
        });
    }
    if g.level.0 == 0 {
        add_providers(types, &mut blocks);
    }
    for b in &blocks {
        block_section(&mut g, &mut t, b);
    }
    let wires = wire_sections(&mut g, &mut t, &blocks);
    loop_sections(&mut g, &mut t, &blocks, &wires, "loop");
    extra_sections(&mut g, &mut t, &blocks, &wires);
    t
}

fn params_section(g: &mut Gen, t: &mut String) {
    if !g.rng.chance(0.3) {
        return;
    }
    t.push_str("[params]\n");
    for i in 0..1 + g.rng.below(3) {
        let name = format!("p{i}");
        let v = *g.rng.pick(&[0.0, 0.5, 1.0, 2.0, 3.0, 7.0, -1.0]);
        t.push_str(&format!("{name} = {}\n", lit(v)));
        g.params.push(name);
    }
    t.push('\n');
}

fn run_section(g: &mut Gen, t: &mut String) {
    let dt = *g.rng.pick(&[0.01, 0.02, 0.05, 0.1, 0.001]);
    let mut duration = dt * (1 + g.rng.below(60)) as f64;
    let mut dt_text = lit(dt);
    if g.level.0 >= 1 && g.rng.chance(0.1) {
        duration = *g.rng.pick(&[0.0, -1.0, 1e300, 1e7, 5e-324]);
        dt_text = g
            .rng
            .pick(&["0.0", "-0.1", "1e-300", "0.01", "\"$p0\""])
            .to_string();
    }
    t.push_str(&format!(
        "[run]\ndt = {dt_text}\nduration = {}\n",
        lit(duration)
    ));
    if g.rng.chance(0.3) {
        let seed = if g.level.0 == 0 {
            *g.rng.pick(&["0", "1", "12345"])
        } else {
            *g.rng.pick(&["9223372036854775807", "-1", "1.5"])
        };
        t.push_str(&format!("seed = {seed}\n"));
    }
    t.push('\n');
}

fn block_section(g: &mut Gen, t: &mut String, b: &Blk) {
    t.push_str(&format!("[blocks.{}]\n", q(&b.name)));
    let ty = if g.level.0 == 2 && g.rng.chance(0.02) {
        "no_such_type"
    } else {
        b.ty.name
    };
    t.push_str(&format!("type = {}\n", q(ty)));
    let p = if g.level.0 == 0 { 0.08 } else { 0.4 };
    if let Some(fixed) = &b.fixed {
        t.push_str(fixed);
        t.push('\n');
        return;
    }
    for spec in &b.ty.params {
        if g.rng.chance(p) {
            let v = g.value(spec);
            t.push_str(&format!("{} = {v}\n", spec.name));
        }
    }
    if g.level.0 >= 1 && g.rng.chance(0.05) {
        let sp = g.rng.pick(&["0.02", "0.1", "0.015", "0.0", "-1.0"]);
        t.push_str(&format!("sample_period = {sp}\n"));
    }
    if g.level.0 >= 2 && g.rng.chance(0.05) {
        t.push_str("zzz = 1\n");
    }
    t.push('\n');
}

/// Wires every (or almost every) input; returns the wires as (from, to) `block.port` labels.
fn wire_sections(g: &mut Gen, t: &mut String, blocks: &[Blk]) -> Vec<(String, String)> {
    let mut wires = vec![];
    for b in blocks {
        for (port, shape, optional) in &b.ty.inputs {
            let p = match (*optional, g.level.0) {
                (true, _) => 0.5,
                (false, 0) => 1.0,
                _ => 0.97,
            };
            if !g.rng.chance(p) {
                continue;
            }
            let Some((fb, fp)) = source_for(g, blocks, shape) else {
                continue;
            };
            let mut to = format!("{}.{port}", b.name);
            if g.level.0 >= 2 && g.rng.chance(0.03) {
                to = format!("{}.nope", b.name);
            }
            let from = format!("{fb}.{fp}");
            t.push_str(&format!("[[wire]]\nfrom = {}\nto = {}\n", q(&from), q(&to)));
            if g.rng.chance(0.1) {
                let d = if g.level.0 == 0 {
                    *g.rng.pick(&["0", "1", "2", "5"])
                } else {
                    *g.rng
                        .pick(&["1", "3", "1000000", "1000001", "9223372036854775807", "-1"])
                };
                t.push_str(&format!("delay = {d}\n"));
            }
            t.push('\n');
            if g.level.0 >= 2 && g.rng.chance(0.03) {
                t.push_str(&format!(
                    "[[wire]]\nfrom = {}\nto = {}\n\n",
                    q(&from),
                    q(&to)
                ));
            }
            wires.push((from, to));
        }
    }
    wires
}

/// `[[loop]]` entries (or `[[variants.V.loop]]` with `header`): mostly over the two ends of a
/// wire (a real loop when wires run both ways), sometimes any blocks.
fn loop_sections(
    g: &mut Gen,
    t: &mut String,
    blocks: &[Blk],
    wires: &[(String, String)],
    header: &str,
) {
    let p = if g.level.0 == 0 { 0.2 } else { 0.35 };
    let count = if g.rng.chance(p) {
        1 + g.rng.below(2)
    } else {
        0
    };
    for _ in 0..count {
        let mut names: Vec<String> = if !wires.is_empty() && g.rng.chance(0.7) {
            let (f, to) = g.rng.pick(wires);
            let bf = f.rsplit_once('.').map_or(f.as_str(), |x| x.0).to_string();
            let bt = to.rsplit_once('.').map_or(to.as_str(), |x| x.0).to_string();
            vec![bf, bt]
        } else {
            (0..1 + g.rng.below(3))
                .map(|_| g.rng.pick(blocks).name.clone())
                .collect()
        };
        names.dedup();
        let list: Vec<String> = names.iter().map(|n| q(n)).collect();
        t.push_str(&format!("[[{header}]]\nblocks = [{}]\n", list.join(", ")));
        if g.rng.chance(0.6) || wires.is_empty() {
            let tol = if g.level.0 == 0 {
                *g.rng.pick(&["1e-9", "1e-14", "1e-3"])
            } else {
                *g.rng.pick(&["1e-9", "0.0", "-1.0", "5e-324"])
            };
            let it = if g.level.0 == 0 {
                *g.rng.pick(&["1", "10", "100", "1000"])
            } else {
                *g.rng.pick(&["0", "1", "1000000", "1000001", "-5"])
            };
            let on = if g.level.0 == 0 {
                *g.rng.pick(&["error", "record"])
            } else {
                *g.rng.pick(&["error", "record", "bogus"])
            };
            t.push_str(&format!(
                "policy = \"fixed_point\"\ntolerance = {tol}\nmax_iterations = {it}\non_nonconvergence = \"{on}\"\n"
            ));
        } else {
            let (f, to) = g.rng.pick(wires);
            t.push_str(&format!(
                "policy = \"delay\"\nwire = {}\n",
                q(&format!("{f} -> {to}"))
            ));
        }
        if g.rng.chance(0.2) {
            let n = g.name(0, "loop");
            t.push_str(&format!("name = {}\n", q(&n)));
        }
        t.push('\n');
    }
}

/// `[record]`, `[metrics]` (a preset key, a `[metrics.NAME]` table) and `[variants.*]`.
fn extra_sections(g: &mut Gen, t: &mut String, blocks: &[Blk], wires: &[(String, String)]) {
    let ports: Vec<String> = blocks
        .iter()
        .flat_map(|b| {
            b.ty.outputs
                .iter()
                .map(move |(p, _)| format!("{}.{p}", b.name))
        })
        .collect();
    if !ports.is_empty() && g.rng.chance(0.25) {
        let sel: Vec<String> = (0..1 + g.rng.below(3))
            .map(|_| q(g.rng.pick(&ports).as_str()))
            .collect();
        t.push_str(&format!("[record]\nsignals = [{}]\n\n", sel.join(", ")));
    }
    if !ports.is_empty() && g.rng.chance(0.15) {
        let key = g
            .rng
            .pick(&["error", "true_depth", "true_target_velocity", "bogus"]);
        let port = g.rng.pick(&ports).clone();
        t.push_str(&format!("[metrics]\n{key} = {}\n\n", q(&port)));
        if g.rng.chance(0.5) {
            let port = g.rng.pick(&ports).clone();
            let reduce = g
                .rng
                .pick(&["[\"rms\"]", "[\"max\", \"final\"]", "[]", "[\"bogus\"]"]);
            let reduce = if g.level.0 == 0 { "[\"rms\"]" } else { reduce };
            let comps = g.rng.pick(&["[0]", "[0, 1, 2]", "[]", "[99]"]);
            let rate = g.rng.pick(&["per_second", "per_tick", "none"]);
            t.push_str(&format!(
                "[metrics.m]\nsignal = {}\nreduce = {reduce}\ncomponents = {comps}\nrate = \"{rate}\"\n\n",
                q(&port)
            ));
        }
    }
    for i in 0..if g.rng.chance(0.25) {
        1 + g.rng.below(2)
    } else {
        0
    } {
        let v = g.name(i, "v");
        t.push_str(&format!("[variants.{}]\n", q(&v)));
        if let Some(p) = g.params.first().cloned().filter(|_| g.rng.chance(0.5)) {
            t.push_str(&format!(
                "params = {{ {p} = {} }}\n",
                lit(g.rng.uniform(-2.0, 5.0))
            ));
        }
        if g.rng.chance(0.3) {
            t.push_str(&format!(
                "remove_blocks = [{}]\n",
                q(&g.rng.pick(blocks).name)
            ));
        }
        if !wires.is_empty() && g.rng.chance(0.2) {
            let (f, to) = g.rng.pick(wires);
            t.push_str(&format!(
                "remove_wires = [{}]\n",
                q(&format!("{f} -> {to}"))
            ));
        }
        let b = g.rng.pick(blocks);
        if let Some(spec) = (!b.ty.params.is_empty()).then(|| g.rng.pick(&b.ty.params).clone()) {
            let value = g.value(&spec);
            t.push_str(&format!(
                "[variants.{}.blocks.{}]\n{} = {value}\n",
                q(&v),
                q(&b.name),
                spec.name
            ));
        }
        t.push('\n');
        let header = format!("variants.{}.loop", q(&v));
        loop_sections(g, t, blocks, wires, &header);
    }
}
