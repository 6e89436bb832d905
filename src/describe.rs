//! Describing block types (`servoflow blocks`) and pipelines (`servoflow graph`).

use serde_json::{json, Value};
use servoflow_core::graph::Step;
use servoflow_core::{Model, Registry, Shape};

fn shape_text(s: &Shape, group: u8) -> String {
    match s {
        Shape::Vector(None) if group != 0 => format!("vector[n{group}]"),
        other => other.to_string(),
    }
}

/// One block type as JSON: ports (with shapes), params (type, default, unit, doc), feedthrough pairs.
pub fn block_type_json(reg: &Registry, name: &str) -> Option<Value> {
    let bt = reg.get(name)?;
    let b = bt.build_default().ok();
    let (inputs, outputs, ft, events) = match &b {
        Some(b) => {
            let port = |p: &servoflow_core::PortSpec| json!({"name": p.name, "kind": p.kind().to_string(), "shape": shape_text(&p.shape, p.group), "optional": p.optional, "doc": p.doc});
            let ins: Vec<Value> = b.inputs().iter().map(port).collect();
            let outs: Vec<Value> = b.outputs().iter().map(port).collect();
            let mut ft = vec![];
            for (i, pi) in b.inputs().iter().enumerate() {
                for (o, po) in b.outputs().iter().enumerate() {
                    if b.feedthrough(i, o) {
                        ft.push(json!([pi.name, po.name]));
                    }
                }
            }
            (ins, outs, ft, b.events().to_vec())
        }
        None => (vec![], vec![], vec![], vec![]),
    };
    let params: Vec<Value> = bt
        .params
        .iter()
        .map(|p| json!({"name": p.name, "type": p.kind.describe(), "default": p.default, "range": p.bounds.describe(), "unit": p.unit, "doc": p.doc}))
        .collect();
    Some(
        json!({"type": bt.name, "doc": bt.doc, "inputs": inputs, "outputs": outputs, "params": params, "feedthrough": ft, "events": events}),
    )
}

/// One block type as text.
pub fn block_type_text(reg: &Registry, name: &str) -> Option<String> {
    let v = block_type_json(reg, name)?;
    let mut s = format!("{}\n  {}\n", v["type"].as_str()?, v["doc"].as_str()?);
    let ports = |s: &mut String, title: &str, list: &Value| {
        if let Some(a) = list.as_array() {
            if !a.is_empty() {
                s.push_str(&format!("  {title}:\n"));
                for p in a {
                    let opt = if p["optional"].as_bool() == Some(true) {
                        " (optional)"
                    } else {
                        ""
                    };
                    s.push_str(&format!(
                        "    {:<22} {:<14} {}{}\n",
                        p["name"].as_str().unwrap_or(""),
                        p["shape"].as_str().unwrap_or(""),
                        p["doc"].as_str().unwrap_or(""),
                        opt
                    ));
                }
            }
        }
    };
    ports(&mut s, "inputs", &v["inputs"]);
    ports(&mut s, "outputs", &v["outputs"]);
    if let Some(a) = v["params"].as_array() {
        if !a.is_empty() {
            s.push_str("  params:\n");
            for p in a {
                let range = p["range"].as_str().unwrap_or("");
                s.push_str(&format!(
                    "    {:<22} {:<26} default {:<12} [{}] {}{}\n",
                    p["name"].as_str().unwrap_or(""),
                    p["type"].as_str().unwrap_or(""),
                    p["default"].to_string(),
                    p["unit"].as_str().unwrap_or(""),
                    p["doc"].as_str().unwrap_or(""),
                    if range.is_empty() {
                        String::new()
                    } else {
                        format!(" ({range})")
                    }
                ));
            }
        }
    }
    if let Some(a) = v["feedthrough"].as_array() {
        let pairs: Vec<String> = a
            .iter()
            .map(|p| {
                format!(
                    "{} -> {}",
                    p[0].as_str().unwrap_or(""),
                    p[1].as_str().unwrap_or("")
                )
            })
            .collect();
        s.push_str(&format!(
            "  feedthrough: {}\n",
            if pairs.is_empty() {
                "none".to_string()
            } else {
                pairs.join(", ")
            }
        ));
    }
    if let Some(a) = v["events"].as_array() {
        if !a.is_empty() {
            let ev: Vec<&str> = a.iter().filter_map(|e| e.as_str()).collect();
            s.push_str(&format!("  events: {}\n", ev.join(", ")));
        }
    }
    Some(s)
}

/// The wired diagram as Graphviz DOT or Mermaid, loops and their policies marked.
pub fn graph_text(model: &Model, mermaid: bool) -> String {
    let delayed: Vec<usize> = model.plan.delay_loops.iter().map(|(_, w)| *w).collect();
    if mermaid {
        mermaid_text(model, &delayed)
    } else {
        dot_text(model, &delayed)
    }
}

/// The index of the fixed-point loop that holds block `b`, if any.
fn loop_of(model: &Model, b: usize) -> Option<usize> {
    model.plan.loops.iter().position(|l| l.blocks.contains(&b))
}

/// The diagram as a Mermaid flowchart; `delayed` are the wires a `delay` loop policy delays.
fn mermaid_text(model: &Model, delayed: &[usize]) -> String {
    let mut s = String::new();
    s.push_str("flowchart LR\n");
    for (li, l) in model.plan.loops.iter().enumerate() {
        s.push_str(&format!(
            "  subgraph loop{li}[\"loop {}: fixed_point, tol {:e}, max {}\"]\n",
            l.name, l.tolerance, l.max_iterations
        ));
        for b in &l.blocks {
            let i = &model.instances[*b];
            s.push_str(&format!(
                "    {}[\"{}<br/>{}\"]\n",
                i.name, i.name, i.type_name
            ));
        }
        s.push_str("  end\n");
    }
    for (b, i) in model.instances.iter().enumerate() {
        if loop_of(model, b).is_none() {
            s.push_str(&format!(
                "  {}[\"{}<br/>{}\"]\n",
                i.name, i.name, i.type_name
            ));
        }
    }
    for (wi, w) in model.wires.iter().enumerate() {
        let (a, b) = (&model.instances[w.from_block], &model.instances[w.to_block]);
        let label = format!(
            "{}→{}",
            a.block.outputs()[w.from_port].name,
            b.block.inputs()[w.to_port].name
        );
        let label = if delayed.contains(&wi) {
            format!("{label} (delay policy)")
        } else if w.delay > 0 {
            format!("{label} (z^-{})", w.delay)
        } else {
            label
        };
        let arrow = if w.delay > 0 { "-.->" } else { "-->" };
        s.push_str(&format!("  {} {arrow}|\"{label}\"| {}\n", a.name, b.name));
    }
    s
}

/// The diagram as Graphviz DOT, blocks in execution order; `delayed` are the wires a `delay` loop
/// policy delays.
fn dot_text(model: &Model, delayed: &[usize]) -> String {
    let mut s = String::new();
    let order: Vec<usize> = model
        .plan
        .steps
        .iter()
        .flat_map(|st| match st {
            Step::Block(b) => vec![*b],
            Step::FixedPoint(l) => model.plan.loops[*l].blocks.clone(),
            Step::Passes { blocks, .. } => blocks.clone(),
        })
        .collect();
    s.push_str(&format!(
        "digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, fontname=\"Helvetica\"];\n",
        model.def.source.name
    ));
    for (li, l) in model.plan.loops.iter().enumerate() {
        s.push_str(&format!(
            "  subgraph cluster_loop{li} {{\n    label=\"algebraic loop {}: fixed_point (tol {:e}, max {})\";\n    style=dashed; color=red;\n",
            l.name, l.tolerance, l.max_iterations
        ));
        for b in &l.blocks {
            let i = &model.instances[*b];
            s.push_str(&format!(
                "    \"{}\" [label=\"{}\\n{}\"];\n",
                i.name, i.name, i.type_name
            ));
        }
        s.push_str("  }\n");
    }
    for &b in &order {
        if loop_of(model, b).is_none() {
            let i = &model.instances[b];
            let rate = if i.period > 1 {
                format!("\\nevery {} ticks", i.period)
            } else {
                String::new()
            };
            s.push_str(&format!(
                "  \"{}\" [label=\"{}\\n{}{rate}\"];\n",
                i.name, i.name, i.type_name
            ));
        }
    }
    for (wi, w) in model.wires.iter().enumerate() {
        let (a, b) = (&model.instances[w.from_block], &model.instances[w.to_block]);
        let mut attrs = format!(
            "label=\"{} → {}",
            a.block.outputs()[w.from_port].name,
            b.block.inputs()[w.to_port].name
        );
        if delayed.contains(&wi) {
            attrs.push_str(" (delay policy)\", style=dashed, color=blue");
        } else if w.delay > 0 {
            attrs.push_str(&format!(" (z^-{})\", style=dashed", w.delay));
        } else {
            attrs.push('"');
        }
        s.push_str(&format!("  \"{}\" -> \"{}\" [{attrs}];\n", a.name, b.name));
    }
    s.push_str("}\n");
    s
}

/// `docs/blocks.md`: every registered block type with its ports, params (type, default, unit, doc),
/// feedthrough and events, generated from the registry (a test keeps the file in sync).
pub fn blocks_markdown(reg: &Registry) -> String {
    let mut s = String::from(
        "# Block reference\n\n<!-- Generated from the registry by `servoflow::describe::blocks_markdown`; \
         `UPDATE_DOCS=1 cargo test --test integration -- docs::` rewrites it, and the test fails when it is stale. -->\n\n\
         Every block shipped with servoflow: ports (with shapes; `vector[nK]` is a length inferred from the wiring, \
         shared by ports with the same K), parameters (type, default, unit), direct feedthrough (input → output \
         within one tick) and the events it counts in `summary.json`. Every block also counts `nonfinite_output` \
         (a NaN or ±inf on one of its outputs). Equation numbers refer to the paper; § numbers to `equations.md`.\n\n",
    );
    let names: Vec<&str> = reg.names().collect();
    s.push_str("| type | summary |\n|---|---|\n");
    for n in &names {
        let doc = reg.get(n).map(|b| b.doc).unwrap_or("");
        let first = first_sentence(doc);
        s.push_str(&format!(
            "| [`{n}`](#{n}) | {} |\n",
            first.replace('|', "\\|")
        ));
    }
    for n in names {
        let Some(v) = block_type_json(reg, n) else {
            continue;
        };
        s.push_str(&format!(
            "\n## {n}\n\n{}\n",
            v["doc"].as_str().unwrap_or("")
        ));
        for (title, key) in [("Inputs", "inputs"), ("Outputs", "outputs")] {
            if let Some(a) = v[key].as_array().filter(|a| !a.is_empty()) {
                s.push_str(&format!(
                    "\n**{title}**\n\n| port | shape | | description |\n|---|---|---|---|\n"
                ));
                for p in a {
                    let opt = if p["optional"].as_bool() == Some(true) {
                        "optional"
                    } else {
                        ""
                    };
                    s.push_str(&format!(
                        "| `{}` | {} | {opt} | {} |\n",
                        p["name"].as_str().unwrap_or(""),
                        p["shape"].as_str().unwrap_or(""),
                        p["doc"].as_str().unwrap_or("").replace('|', "\\|")
                    ));
                }
            }
        }
        if let Some(a) = v["params"].as_array().filter(|a| !a.is_empty()) {
            s.push_str("\n**Parameters**\n\n| name | type | default | range | unit | description |\n|---|---|---|---|---|---|\n");
            for p in a {
                s.push_str(&format!(
                    "| `{}` | {} | `{}` | {} | {} | {} |\n",
                    p["name"].as_str().unwrap_or(""),
                    p["type"].as_str().unwrap_or("").replace('|', "\\|"),
                    p["default"],
                    p["range"].as_str().unwrap_or(""),
                    p["unit"].as_str().unwrap_or(""),
                    p["doc"].as_str().unwrap_or("").replace('|', "\\|")
                ));
            }
        }
        let ft: Vec<String> = v["feedthrough"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|p| {
                        format!(
                            "`{}` → `{}`",
                            p[0].as_str().unwrap_or(""),
                            p[1].as_str().unwrap_or("")
                        )
                    })
                    .collect()
            })
            .unwrap_or_default();
        s.push_str(&format!(
            "\n**Feedthrough**: {}\n",
            if ft.is_empty() {
                "none (outputs come from the state only)".to_string()
            } else {
                ft.join(", ")
            }
        ));
        let ev: Vec<String> = v["events"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|e| e.as_str())
                    .map(|e| format!("`{e}`"))
                    .collect()
            })
            .unwrap_or_default();
        if !ev.is_empty() {
            s.push_str(&format!("\n**Events**: {}\n", ev.join(", ")));
        }
    }
    s
}

/// The first sentence of a doc string (a ". " after "eq"/"eqs" or an initial does not end it).
fn first_sentence(doc: &str) -> &str {
    let mut from = 0;
    while let Some(i) = doc[from..].find(". ") {
        let end = from + i;
        let word = doc[..end]
            .rsplit(|c: char| !c.is_alphanumeric())
            .next()
            .unwrap_or("");
        if !(word == "eq" || word == "eqs" || word == "e.g" || word == "i.e" || word.len() == 1) {
            return &doc[..end];
        }
        from = end + 2;
    }
    doc.trim_end_matches('.')
}
