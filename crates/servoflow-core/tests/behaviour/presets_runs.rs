//! Metric presets registered by a crate (the `[metrics] key = "block.port"` form), and the run's
//! edges: errors and stop requests at a later tick carry that tick's time, steps past the end
//! are not recorded, and outputs are found by block and port.

use crate::common;

use common::pipeline;
use servoflow_core::diag::Source;
use servoflow_core::metrics::{
    MetricPreset, MetricResult, MetricSpec, PresetKey, PresetMetric, Reduction,
};
use servoflow_core::output::summary_json;
use servoflow_core::{load_model_from_source, LoadOptions, Registry, Simulation};

fn demo_summary(results: &[MetricResult], out: &mut serde_json::Map<String, serde_json::Value>) {
    let n: u64 = results.iter().map(|r| r.count).sum();
    out.insert("demo_samples".into(), serde_json::json!(n));
}

fn registry() -> Registry {
    let mut reg = common::registry();
    let mut hidden = MetricSpec::new("gap", &[Reduction::Max]);
    hidden.in_summary = false;
    reg.register_metric_preset(MetricPreset {
        name: "demo",
        keys: vec![
            PresetKey {
                name: "err",
                doc: "an error",
                len: None,
            },
            PresetKey {
                name: "truth",
                doc: "a scalar",
                len: Some(1),
            },
        ],
        metrics: vec![
            PresetMetric {
                spec: MetricSpec::new("err_norm", &[Reduction::Max, Reduction::Final]),
                signal: "err",
                reference: None,
            },
            PresetMetric {
                spec: hidden,
                signal: "err",
                reference: Some("truth"),
            },
        ],
        summary: demo_summary,
    });
    reg
}

fn load(body: &str) -> Result<servoflow_core::Model, Vec<String>> {
    load_model_from_source(
        &Source::new("t.toml", pipeline(0.5, 1.5, body)),
        &LoadOptions::default(),
        &registry(),
    )
    .map_err(|d| {
        d.0.into_iter()
            .map(|e| format!("{}: {}", e.line, e.message))
            .collect()
    })
}

const BODY: &str = "[blocks.r]\ntype = \"ramp\"\n[blocks.c]\ntype = \"constant\"\nvalue = 0.25\n";

#[test]
fn preset_keys_bring_in_their_metrics_and_summary() {
    let m = load(&format!(
        "{BODY}[metrics]\nerr = \"r.out\"\ntruth = \"c.out\"\n"
    ))
    .unwrap();
    let def = m.def.clone();
    let mut s = Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    assert_eq!(s.metric_summaries().len(), 1);
    let r = s.metrics().results();
    let names: Vec<&str> = r.iter().map(|x| x.spec.name.as_str()).collect();
    assert_eq!(names, ["err_norm", "gap"]);
    assert_eq!(r[0].values, [1.0, 1.0], "ramp 0, 0.5, 1");
    assert_eq!(r[1].values, [0.75], "|1 − 0.25|");
    let j = summary_json(&s, &def, 0.0, true);
    assert_eq!(j["demo_samples"], 6);
    assert!(
        j["metrics"].get("err_norm").is_some() && j["metrics"].get("gap").is_none(),
        "{j}"
    );
    // Without `truth`, the metric that needs it is declared but has no value.
    let m = load(&format!("{BODY}[metrics]\nerr = \"r.out\"\n")).unwrap();
    let mut s = Simulation::new(m).unwrap();
    s.run(&mut |_, _| {}).unwrap();
    let r = s.metrics().results();
    assert!(r[0].has_values() && !r[1].has_values() && r[1].components.is_empty());
    // No preset key: no preset metric and no summary writer.
    let m = load(BODY).unwrap();
    assert!(m.metrics.is_empty() && m.metric_summaries.is_empty());
}

#[test]
fn preset_keys_are_checked_against_their_lengths_and_names() {
    let e = load(&format!("{BODY}[blocks.v]\ntype = \"constant\"\nvalue = [1, 2]\n[metrics]\nerr = \"r.out\"\ntruth = \"v.out\"\n")).err().expect("rejected");
    assert!(
        e.iter()
            .any(|m| m.contains("metric `truth` needs a vector[1] port, `v.out` is vector[2]")),
        "{e:?}"
    );
    let e = load(&format!("{BODY}[metrics]\nerr = \"r.outt\"\n"))
        .err()
        .expect("rejected");
    assert!(
        e.iter()
            .any(|m| m.contains("block `r` has no output `outt`")),
        "{e:?}"
    );
    let e = load(&format!("{BODY}[metrics]\ner = \"r.out\"\n"))
        .err()
        .expect("rejected");
    assert!(
        e.iter()
            .any(|m| m.contains("unknown metric key `er` (did you mean `err`?)")),
        "{e:?}"
    );
    let e = load(&format!(
        "{BODY}[metrics]\nerr = \"r.out\"\n[metrics.err_norm]\nsignal = \"r.out\"\n"
    ))
    .err()
    .expect("rejected");
    assert!(e.iter().any(|m| m.contains("[metrics.err_norm]: a metric `err_norm` is already defined by the [metrics] keys of a preset")), "{e:?}");
    let reg = registry();
    assert_eq!(
        reg.metric_key("truth").map(|(i, k)| (i, k.len)),
        Some((0, Some(1)))
    );
    assert!(reg.metric_key("nope").is_none());
    assert_eq!(reg.metric_presets()[0].name, "demo");
}

#[test]
#[should_panic(expected = "metric key `err` is registered twice")]
fn a_preset_key_registered_twice_panics_at_start_up() {
    let mut reg = registry();
    reg.register_metric_preset(MetricPreset {
        name: "again",
        keys: vec![PresetKey {
            name: "err",
            doc: "",
            len: None,
        }],
        metrics: vec![],
        summary: demo_summary,
    });
}

#[test]
fn a_failure_at_a_later_tick_carries_its_time() {
    // x = u + 0.5·x, u steps from 0 to 1 at tick 3: converged at once before, 41 iterations
    // needed at tick 3, more than the 10 allowed.
    let text = pipeline(
        0.5,
        3.0,
        "[blocks.u]\ntype = \"step\"\ntime = 1.5\n[blocks.s]\ntype = \"sum\"\n[blocks.g]\ntype = \"gain\"\nk = 0.5\n\
         [[wire]]\nfrom = \"u.out\"\nto = \"s.a\"\n[[wire]]\nfrom = \"s.out\"\nto = \"g.in\"\n[[wire]]\nfrom = \"g.out\"\nto = \"s.b\"\n\
         [[loop]]\nblocks = [\"s\", \"g\"]\npolicy = \"fixed_point\"\nmax_iterations = 10\n",
    );
    let mut s = common::sim(&text);
    let e = s.run(&mut |_, _| {}).unwrap_err();
    assert_eq!((e.tick, e.t), (3, 1.5));
    assert!(
        e.to_string()
            .starts_with("tick 3 (t = 1.5 s): loop `g+s` did not converge"),
        "{e}"
    );
    assert_eq!(s.data().len(), 3 * s.columns().len());
}

#[test]
fn steps_past_the_end_are_not_recorded_and_outputs_are_found_by_port() {
    let mut s = common::ran(&pipeline(
        0.5,
        1.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = [1, 2, 3]\n[blocks.d]\ntype = \"demux\"\nsizes = [1, 2]\n\
         [blocks.u]\ntype = \"unit_delay\"\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"d.in\"\n[[wire]]\nfrom = \"c.out\"\nto = \"u.in\"\n",
    ));
    let n = s.data().len();
    s.step().unwrap();
    assert_eq!(
        s.data().len(),
        n,
        "the recording holds the run's ticks only"
    );
    assert_eq!(s.k(), 3);
    assert_eq!(s.output("d", "out1").unwrap().as_vector(), [2.0, 3.0]);
    assert_eq!(s.output("d", "out0").unwrap().as_vector(), [1.0]);
    assert_eq!(s.output("u", "out").unwrap().as_vector(), [1.0, 2.0, 3.0]);
    assert_eq!(
        s.output_shape("d", "out1"),
        Some(servoflow_core::Shape::Vector(Some(2)))
    );
    assert_eq!(s.output_shape("d", "zz"), None);
}

#[test]
fn profiling_measures_some_time_for_blocks_that_work() {
    let mut s = common::sim(&pipeline(
        0.01,
        1.0,
        "[blocks.c]\ntype = \"constant\"\nvalue = [1, 2, 3, 4, 5, 6, 7, 8]\n[blocks.n]\ntype = \"norm\"\n\
         [[wire]]\nfrom = \"c.out\"\nto = \"n.in\"\n",
    ));
    s.enable_profiling();
    s.run(&mut |_, _| {}).unwrap();
    for (name, samples) in s.profile().unwrap() {
        assert_eq!(samples.len(), 100, "{name}");
        assert!(samples.iter().any(|ns| *ns > 0), "{name}: all zero");
    }
}
