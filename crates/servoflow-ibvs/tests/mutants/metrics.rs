//! The `ibvs` metric preset (metrics.rs): its keys, the metrics they stand for, and the
//! `summary.json` entries it writes, against the table of the module's doc comment.

use serde_json::{json, Map, Value};
use servoflow_core::metrics::{MetricResult, MetricSpec, Reduction, TableRole};
use servoflow_ibvs::metrics::preset;

use Reduction::{Final, Max, Mean, Min, Rms};

#[test]
fn keys_and_their_lengths() {
    let p = preset();
    assert_eq!(p.name, "ibvs");
    let keys: Vec<(&str, Option<usize>)> = p.keys.iter().map(|k| (k.name, k.len)).collect();
    assert_eq!(
        keys,
        vec![
            ("error", None),
            ("true_depth", Some(1)),
            ("depth_estimate", Some(1)),
            ("true_target_velocity", Some(3)),
            ("target_velocity_estimate", Some(3)),
        ]
    );
    assert!(p.keys.iter().all(|k| !k.doc.is_empty()));
}

#[test]
fn metrics_reductions_columns_and_tables() {
    let p = preset();
    type Row<'a> = (
        &'a str,
        &'a str,
        Option<&'a str>,
        Vec<Reduction>,
        Vec<Reduction>,
    );
    let want: Vec<(Row, TableRole, bool, Option<&str>, usize)> = vec![
        (
            (
                "error",
                "error",
                None,
                vec![Max, Mean, Rms, Final],
                vec![Max, Mean, Rms],
            ),
            TableRole::Compare,
            false,
            Some("px"),
            3,
        ),
        (
            (
                "true_depth",
                "true_depth",
                None,
                vec![Min, Max, Final],
                vec![],
            ),
            TableRole::None,
            true,
            None,
            3,
        ),
        (
            (
                "depth_estimate",
                "depth_estimate",
                None,
                vec![Min, Max, Final],
                vec![],
            ),
            TableRole::None,
            true,
            None,
            3,
        ),
        (
            (
                "depth_error",
                "depth_estimate",
                Some("true_depth"),
                vec![Max, Mean, Rms, Final],
                vec![Rms],
            ),
            TableRole::Brief,
            false,
            Some("m"),
            4,
        ),
        (
            (
                "target_velocity_error",
                "target_velocity_estimate",
                Some("true_target_velocity"),
                vec![Rms, Max],
                vec![Rms],
            ),
            TableRole::Brief,
            false,
            Some("mps"),
            4,
        ),
        (
            (
                "target_velocity_error_components",
                "target_velocity_estimate",
                Some("true_target_velocity"),
                vec![Rms],
                vec![],
            ),
            TableRole::None,
            true,
            None,
            3,
        ),
    ];
    assert_eq!(p.metrics.len(), want.len());
    for (m, ((name, sig, rf, red, cols), table, per, unit, digits)) in p.metrics.iter().zip(want) {
        assert_eq!(m.spec.name, name);
        assert_eq!(m.signal, sig, "{name}");
        assert_eq!(m.reference, rf, "{name}");
        assert_eq!(m.spec.reduce, red, "{name}");
        assert_eq!(m.spec.columns, cols, "{name}");
        assert_eq!(m.spec.table, table, "{name}");
        assert_eq!(m.spec.per_component, per, "{name}");
        assert_eq!(m.spec.unit.as_deref(), unit, "{name}");
        assert_eq!(m.spec.digits, digits, "{name}");
        assert!(
            !m.spec.in_summary,
            "{name}: the preset writes its own summary keys"
        );
    }
    let titles: Vec<Option<&str>> = p.metrics.iter().map(|m| m.spec.title.as_deref()).collect();
    assert_eq!(
        titles,
        vec![
            Some("{} ‖e‖ [px]"),
            None,
            None,
            Some("depth error {} [m]"),
            Some("v̂_P error {} [m/s]"),
            None
        ]
    );
}

fn result(
    name: &str,
    reduce: &[Reduction],
    count: u64,
    values: Vec<f64>,
    per: Vec<Vec<f64>>,
) -> MetricResult {
    MetricResult {
        spec: MetricSpec::new(name, reduce),
        components: (0..per.len()).collect(),
        count,
        values,
        per_component: per,
    }
}

#[test]
fn summary_entries() {
    let p = preset();
    let rs = vec![
        result(
            "error",
            &[Max, Mean, Rms, Final],
            10,
            vec![4.0, 2.0, 2.5, 0.5],
            vec![],
        ),
        result(
            "true_depth",
            &[Min, Max, Final],
            10,
            vec![],
            vec![vec![0.7, 1.2, 0.8], vec![9.0, 9.0, 9.0]],
        ),
        result(
            "depth_estimate",
            &[Min, Max, Final],
            10,
            vec![],
            vec![vec![0.6, 1.1, 0.79]],
        ),
        result(
            "depth_error",
            &[Max, Mean, Rms, Final],
            10,
            vec![0.3, 0.1, 0.12, 0.01],
            vec![],
        ),
        result(
            "target_velocity_error",
            &[Rms, Max],
            10,
            vec![0.05, 0.09],
            vec![],
        ),
        result(
            "target_velocity_error_components",
            &[Rms],
            10,
            vec![],
            vec![vec![0.01], vec![0.02], vec![0.04]],
        ),
    ];
    let mut out = Map::new();
    (p.summary)(&rs, &mut out);
    let want = json!({
        "error_norm_px": {"max": 4.0, "mean": 2.0, "rms": 2.5, "final": 0.5},
        "true_depth_m": {"min": 0.7, "max": 1.2, "final": 0.8},
        "depth_estimate_m": {"min": 0.6, "max": 1.1, "final": 0.79},
        "depth_error_m": {"max": 0.3, "mean": 0.1, "rms": 0.12, "final": 0.01},
        "target_velocity_error_mps": {"rms": [0.01, 0.02, 0.04], "norm_rms": 0.05, "norm_max": 0.09},
    });
    assert_eq!(Value::Object(out), want);
    // Metrics without samples write nothing; the velocity entry needs both of its metrics.
    let mut empty = rs.clone();
    for r in &mut empty {
        r.count = 0;
    }
    let mut out = Map::new();
    (p.summary)(&empty, &mut out);
    assert!(out.is_empty(), "{out:?}");
    let mut out = Map::new();
    (p.summary)(&rs[..5], &mut out);
    assert!(!out.contains_key("target_velocity_error_mps"));
    assert_eq!(out.len(), 4);
    let mut out = Map::new();
    let only_comp: Vec<MetricResult> = rs[5..].to_vec();
    (p.summary)(&only_comp, &mut out);
    assert!(out.is_empty());
    // A per-component metric with no component writes an empty object.
    let mut out = Map::new();
    (p.summary)(
        &[result("true_depth", &[Min, Max, Final], 3, vec![], vec![])],
        &mut out,
    );
    assert_eq!(out["true_depth_m"], json!({}));
}
