//! `[metrics.NAME]` tables end to end: parsed, resolved against a pipeline, reduced tick by tick,
//! and compared with numbers computed by hand. The signal is a vector ramp of slope [3, 4] at
//! dt = 0.25 over 8 ticks, so its norm is 5·t_k = 1.25·k (k = 0 … 7), all binary fractions.

use crate::common;

use common::{has, load_err, pipeline, ran};
use servoflow_core::metrics::{MetricResult, Reduction, TableRole};

const RAMP: &str = "[blocks.r]\ntype = \"ramp\"\nslope = [3, 4]\n\
                    [blocks.c]\ntype = \"constant\"\nvalue = [3, 4]\n";

fn results(metrics: &str) -> Vec<MetricResult> {
    ran(&pipeline(0.25, 2.0, &format!("{RAMP}{metrics}")))
        .metrics()
        .results()
}

fn one(metric: &str) -> MetricResult {
    results(&format!("[metrics.m]\nsignal = \"r.out\"\n{metric}")).remove(0)
}

fn errors(metrics: &str) -> Vec<String> {
    load_err(&pipeline(0.25, 2.0, &format!("{RAMP}{metrics}")))
        .0
        .into_iter()
        .map(|d| format!("{}:{}: {}", d.line, d.col, d.message))
        .collect()
}

#[test]
fn every_reduction_of_the_norm() {
    let r =
        one("reduce = [\"min\", \"max\", \"mean\", \"rms\", \"final\", \"std\", \"integral\"]\n");
    assert_eq!(r.count, 8);
    // Samples 1.25·k: Σk = 28, Σk² = 140, mean k = 3.5, var k = 17.5 − 12.25 = 5.25.
    let want = [
        0.0,
        8.75,
        4.375,
        1.25 * 17.5f64.sqrt(),
        8.75,
        1.25 * 5.25f64.sqrt(),
        0.25 * 35.0,
    ];
    for (i, (g, w)) in r.values.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-12, "{:?}: {g} vs {w}", r.spec.reduce[i]);
    }
    assert_eq!(r.get(Reduction::Mean, None), Some(4.375));
    assert_eq!(r.get(Reduction::Final, None), Some(8.75));
    // The default reductions: max, mean, rms, final.
    let d = one("");
    assert_eq!(
        d.spec.reduce,
        [
            Reduction::Max,
            Reduction::Mean,
            Reduction::Rms,
            Reduction::Final
        ]
    );
    assert_eq!(d.values[..2], [8.75, 4.375]);
}

#[test]
fn window_reference_components_and_rate() {
    // Ticks 2 … 4 (t = 0.5 … 1.0): norms 2.5, 3.75, 5.
    let r = one("from = 0.5\nto = 1.0\nreduce = [\"min\", \"max\", \"mean\"]\n");
    assert_eq!((r.count, r.values.clone()), (3, vec![2.5, 5.0, 3.75]));
    // A window edge between ticks: from = 0.6 starts at tick 3, to = 1.1 ends at tick 4.
    let r = one("from = 0.6\nto = 1.1\nreduce = [\"min\", \"max\"]\n");
    assert_eq!((r.count, r.values.clone()), (2, vec![3.75, 5.0]));
    // Minus the reference [3, 4]: 5·|t − 1|.
    let r = one("reference = \"c.out\"\nreduce = [\"max\", \"final\", \"min\"]\n");
    assert_eq!(r.values, [5.0, 3.75, 0.0]);
    // Component 1 alone: |4t|.
    let r = one("components = [1]\nreduce = [\"max\"]\n");
    assert_eq!(r.values, [7.0]);
    // Per tick: ‖[3, 4]·0.25‖ = 1.25 for k ≥ 1 (7 samples); per second: 5.
    let r = one("rate = \"per_tick\"\nreduce = [\"min\", \"max\"]\n");
    assert_eq!((r.count, r.values.clone()), (7, vec![1.25, 1.25]));
    let r = one("rate = \"per_second\"\nreduce = [\"mean\"]\n");
    assert_eq!((r.count, r.values.clone()), (7, vec![5.0]));
}

#[test]
fn per_component_metrics_keep_the_sign() {
    let r = results(
        "[blocks.n]\ntype = \"gain\"\nk = -1\n[[wire]]\nfrom = \"r.out\"\nto = \"n.in\"\n\
         [metrics.m]\nsignal = \"n.out\"\nper_component = true\nreduce = [\"min\", \"max\", \"mean\"]\n",
    )
    .remove(0);
    // −3t and −4t over t = 0 … 1.75.
    assert_eq!(r.per_component, [[-5.25, 0.0, -2.625], [-7.0, 0.0, -3.5]]);
    assert_eq!(r.get(Reduction::Max, Some(1)), Some(0.0));
    assert_eq!(r.get(Reduction::Min, Some(0)), Some(-5.25));
    assert!(r.values.is_empty() && r.count == 8);
}

#[test]
fn table_columns_carry_name_reduction_unit_and_title() {
    let r = one("reduce = [\"rms\", \"max\"]\ncolumns = [\"max\"]\nunit = \"mps\"\ndigits = 5\ntable = \"brief\"\n");
    let cols = r.spec.table_columns(&r.components);
    assert_eq!(cols.len(), 1);
    assert_eq!(cols[0].name, "m_max_mps");
    assert_eq!(cols[0].slot, 1);
    assert_eq!(cols[0].title, "max m [mps]");
    assert_eq!((cols[0].digits, cols[0].table), (5, TableRole::Brief));
    let r = one("reduce = [\"rms\"]\ntitle = \"{} of e\"\n");
    assert_eq!(r.spec.table_columns(&r.components)[0].title, "RMS of e");
    assert_eq!(r.spec.table_columns(&r.components)[0].name, "m_rms");
    let r = one("table = \"none\"\n");
    assert!(r.spec.table_columns(&r.components).is_empty());
    let r = one("table = \"compare\"\nper_component = true\nreduce = [\"mean\"]\n");
    let cols = r.spec.table_columns(&r.components);
    let names: Vec<&str> = cols.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["m_mean[0]", "m_mean[1]"]);
    assert_eq!(cols[1].component, Some(1));
    assert_eq!(cols[1].title, "mean m (1)");
    assert_eq!(cols[0].table, TableRole::Compare);
}

#[test]
fn names_and_parsing_of_reductions_rates_and_roles() {
    let names: Vec<&str> = Reduction::ALL.iter().map(|r| r.name()).collect();
    assert_eq!(
        names,
        ["min", "max", "mean", "rms", "final", "std", "integral"]
    );
    for r in Reduction::ALL {
        assert_eq!(Reduction::parse(r.name()), Some(r));
    }
    assert_eq!(Reduction::parse("median"), None);
    assert_eq!(Reduction::Rms.title(), "RMS");
    assert_eq!(Reduction::Std.title(), "std");
    use servoflow_core::metrics::Rate;
    assert_eq!(
        (Rate::PerTick.name(), Rate::PerSecond.name()),
        ("per_tick", "per_second")
    );
    assert_eq!(
        [TableRole::Compare, TableRole::Brief, TableRole::None].map(|t| t.name()),
        ["compare", "brief", "none"]
    );
    let c = one("reduce = [\"std\"]\ntable = \"brief\"\n")
        .spec
        .table_columns(&[0, 1]);
    let j = serde_json::to_value(&c[0]).unwrap();
    assert_eq!(
        (j["reduction"].as_str(), j["table"].as_str()),
        (Some("std"), Some("brief"))
    );
    let back: servoflow_core::metrics::Column = serde_json::from_value(j).unwrap();
    assert_eq!(back, c[0]);
    for (field, bad) in [("reduction", "median"), ("table", "often")] {
        let mut j = serde_json::to_value(&c[0]).unwrap();
        j[field] = serde_json::json!(bad);
        assert!(serde_json::from_value::<servoflow_core::metrics::Column>(j).is_err());
    }
    let mut j = serde_json::to_value(&c[0]).unwrap();
    for role in ["compare", "none"] {
        j["table"] = serde_json::json!(role);
        let back: servoflow_core::metrics::Column = serde_json::from_value(j.clone()).unwrap();
        assert_eq!(back.table.name(), role);
    }
    use servoflow_core::metrics::json_num;
    assert_eq!(json_num(1.5), serde_json::json!(1.5));
    assert_eq!(json_num(f64::NAN), serde_json::json!("NaN"));
    assert_eq!(json_num(f64::NEG_INFINITY), serde_json::json!("-inf"));
}

#[test]
fn table_errors_are_reported_at_their_value() {
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nreduce = [\"max\", \"max\"]\n");
    has(&e, "[metrics.m] reduce: `max` is listed twice");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nreduce = []\n");
    has(&e, "[metrics.m] reduce is empty");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nreduce = \"max\"\n");
    has(&e, "reduce must be a list");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nreduce = [\"max\"]\ncolumns = [\"rms\"]\n");
    has(&e, "columns: `rms` is not in reduce");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nfrom = -1\n");
    has(&e, "from must be a time ≥ 0");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nfrom = 1.0\nto = 0.5\n");
    has(&e, "to = 0.5 s is before from = 1 s");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\ncomponents = [0, 0]\n");
    has(&e, "components: an index is listed twice");
    for c in ["[]", "[-1]", "[0.5]", "1"] {
        let e = errors(&format!(
            "[metrics.m]\nsignal = \"r.out\"\ncomponents = {c}\n"
        ));
        has(&e, "components must be a non-empty list of indices");
    }
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nper_component = 1\n");
    has(&e, "per_component must be true or false");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nrate = \"per_minute\"\n");
    has(&e, "rate = \"per_minute\": use \"per_tick\"");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\ntable = \"brie\"\n");
    has(
        &e,
        "table = \"brie\": use \"compare\", \"brief\" or \"none\" (did you mean `brief`?)",
    );
    for d in ["13", "-1", "2.5"] {
        let e = errors(&format!("[metrics.m]\nsignal = \"r.out\"\ndigits = {d}\n"));
        has(&e, "digits must be an integer from 0 to 12");
    }
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nunit = \"m/s\"\n");
    has(&e, "unit `m/s`: use letters, digits and `_` only");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nunit = 3\n");
    has(&e, "unit must be a string, not an integer");
    let e = errors("[metrics.\"a-b\"]\nsignal = \"r.out\"\n");
    has(&e, "metric name `a-b`: use letters, digits and `_` only");
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nsurely = 1\n");
    has(&e, "[metrics.m]: unknown key `surely`");
    for p in ["\"r\"", "\"r.\"", "\".out\"", "\"a.b.c\"", "3"] {
        let e = errors(&format!("[metrics.m]\nsignal = {p}\n"));
        has(
            &e,
            "[metrics.m] signal must name an output port as \"block.port\"",
        );
    }
    let e = errors("[metrics.m]\nreduce = [\"max\"]\n");
    has(&e, "[metrics.m] needs `signal = \"block.port\"`");
    // Positions: the value's line and column.
    let e = errors("[metrics.m]\nsignal = \"r.out\"\ndigits = 40\n");
    assert!(e.iter().any(|m| m.starts_with("12:10: ")), "{e:?}");
}

#[test]
fn good_values_at_the_edges_are_accepted() {
    let r =
        one("digits = 0\nunit = \"m_2\"\nfrom = 0\ncomponents = [1, 0]\nper_component = false\n");
    assert_eq!(r.spec.digits, 0);
    assert_eq!(r.components, [1, 0]);
    assert_eq!(r.spec.unit.as_deref(), Some("m_2"));
    assert_eq!(one("digits = 12\n").spec.digits, 12);
    let r = one("from = 1.0\nto = 1.0\nreduce = [\"final\"]\n");
    assert_eq!((r.count, r.values.clone()), (1, vec![5.0]));
    // A window of tick 0 alone; a rate over one tick after the first (its previous tick exists).
    let r = one("to = 0.1\nreduce = [\"final\"]\n");
    assert_eq!((r.count, r.values.clone()), (1, vec![0.0]));
    let r = one("from = 1.0\nto = 1.0\nrate = \"per_tick\"\nreduce = [\"final\"]\n");
    assert_eq!(r.count, 1);
    let r = results("[metrics.m]\nsignal = \" r.out \"\nreduce = [\"max\"]\n").remove(0);
    assert_eq!(r.values, [8.75], "spaces around the port are trimmed");
}

#[test]
fn resolution_errors_name_the_metric_and_the_port() {
    let e = errors("[metrics.m]\nsignal = \"r.out\"\ncomponents = [2]\n");
    has(
        &e,
        "[metrics.m] components: index 2 is out of range: `r.out` has 2 components (0 … 1)",
    );
    let e =
        errors("[blocks.s]\ntype = \"sine\"\n[metrics.m]\nsignal = \"s.out\"\ncomponents = [1]\n");
    has(&e, "`s.out` has 1 component (0 … 0)");
    let e = errors(
        "[blocks.s]\ntype = \"sine\"\n[metrics.m]\nsignal = \"r.out\"\nreference = \"s.out\"\n",
    );
    has(
        &e,
        "the reference `s.out` is vector[1] but the signal `r.out` is vector[2]",
    );
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nfrom = 5\n");
    has(
        &e,
        "its window holds no tick of the run (ticks 0 … 7, t ≤ 1.75 s)",
    );
    // A rate needs the tick before its first sample: a window of tick 0 alone holds none.
    let e = errors("[metrics.m]\nsignal = \"r.out\"\nto = 0.1\nrate = \"per_tick\"\n");
    has(&e, "its window holds no tick of the run");
    let r = one("from = 1.75\nreduce = [\"final\"]\n");
    assert_eq!(r.values, [8.75]);
    let e = errors("[metrics.m]\nsignal = \"nope.out\"\n");
    assert!(!e.is_empty());
    let e = errors("[metrics]\nsurely = \"r.out\"\n");
    has(&e, "unknown metric key `surely`");
}

#[test]
fn a_nan_sample_makes_min_and_max_nan_wherever_it_falls() {
    // x/x for x = −1, 0, 1: samples 1, NaN (0/0), 1. The NaN is neither the first nor the last
    // sample, so only NaN-propagating min and max carry it.
    let r = ran(&pipeline(
        1.0,
        3.0,
        "[blocks.a]\ntype = \"ramp\"\ninitial = -1\n[blocks.q]\ntype = \"divide\"\n\
         [[wire]]\nfrom = \"a.out\"\nto = \"q.a\"\n[[wire]]\nfrom = \"a.out\"\nto = \"q.b\"\n\
         [metrics.m]\nsignal = \"q.out\"\nreduce = [\"min\", \"max\", \"final\"]\n\
         [metrics.p]\nsignal = \"q.out\"\nper_component = true\nreduce = [\"min\", \"max\"]\n",
    ))
    .metrics()
    .results();
    assert!(
        r[0].values[0].is_nan() && r[0].values[1].is_nan(),
        "{:?}",
        r[0].values
    );
    assert_eq!(r[0].values[2], 1.0);
    assert!(r[1].per_component[0].iter().all(|v| v.is_nan()));
}
