//! The `ibvs` metric preset: the first contract's `[metrics]` keys (`error`, `true_depth`,
//! `depth_estimate`, `true_target_velocity`, `target_velocity_estimate`), their length checks,
//! the metrics they stand for and the `summary.json` keys they write (`error_norm_px`,
//! `true_depth_m`, `depth_estimate_m`, `depth_error_m`, `target_velocity_error_mps`).
//!
//! | metric | of | reductions (table columns) | `ablate` |
//! |---|---|---|---|
//! | `error` | ‖e‖ = ‖f_d − f‖ (px) | max, mean, RMS (final) | compared: `error_max_px`, … |
//! | `true_depth`, `depth_estimate` | Z, Ẑ (m), signed | min, max, final | summary only |
//! | `depth_error` | \|Ẑ − Z\| (m) | RMS (max, mean, final) | `depth_error_rms_m` |
//! | `target_velocity_error` | ‖v̂_P − v_P‖ (m/s) | RMS (max) | `target_velocity_error_rms_mps` |
//! | `target_velocity_error_components` | v̂_P − v_P per axis | RMS | summary only |

use serde_json::{json, Map, Value};
use servoflow_core::metrics::{
    json_num, MetricPreset, MetricResult, MetricSpec, PresetKey, PresetMetric, Reduction, TableRole,
};

use Reduction::{Final, Max, Mean, Min, Rms};

fn spec(name: &str, reduce: &[Reduction], columns: &[Reduction], table: TableRole) -> MetricSpec {
    let mut s = MetricSpec::new(name, reduce);
    s.columns = columns.to_vec();
    s.table = table;
    s.in_summary = false;
    s
}

/// The preset (registered by [`crate::register`]).
pub fn preset() -> MetricPreset {
    let mut error = spec(
        "error",
        &[Max, Mean, Rms, Final],
        &[Max, Mean, Rms],
        TableRole::Compare,
    );
    error.unit = Some("px".into());
    error.title = Some("{} ‖e‖ [px]".into());
    let mut depth = spec("true_depth", &[Min, Max, Final], &[], TableRole::None);
    depth.per_component = true;
    let mut depth_est = spec("depth_estimate", &[Min, Max, Final], &[], TableRole::None);
    depth_est.per_component = true;
    let mut depth_err = spec(
        "depth_error",
        &[Max, Mean, Rms, Final],
        &[Rms],
        TableRole::Brief,
    );
    depth_err.unit = Some("m".into());
    depth_err.title = Some("depth error {} [m]".into());
    depth_err.digits = 4;
    let mut vel_err = spec(
        "target_velocity_error",
        &[Rms, Max],
        &[Rms],
        TableRole::Brief,
    );
    vel_err.unit = Some("mps".into());
    vel_err.title = Some("v̂_P error {} [m/s]".into());
    vel_err.digits = 4;
    let mut vel_comp = spec(
        "target_velocity_error_components",
        &[Rms],
        &[],
        TableRole::None,
    );
    vel_comp.per_component = true;
    let m = |spec: MetricSpec, signal, reference| PresetMetric {
        spec,
        signal,
        reference,
    };
    MetricPreset {
        name: "ibvs",
        keys: vec![
            PresetKey {
                name: "error",
                doc: "visual error e (px) → error_norm_px",
                len: None,
            },
            PresetKey {
                name: "true_depth",
                doc: "true depth Z of the target point (m)",
                len: Some(1),
            },
            PresetKey {
                name: "depth_estimate",
                doc: "depth estimate Ẑ (m)",
                len: Some(1),
            },
            PresetKey {
                name: "true_target_velocity",
                doc: "target velocity v_P in the camera frame (m/s)",
                len: Some(3),
            },
            PresetKey {
                name: "target_velocity_estimate",
                doc: "target velocity estimate v̂_P (m/s)",
                len: Some(3),
            },
        ],
        metrics: vec![
            m(error, "error", None),
            m(depth, "true_depth", None),
            m(depth_est, "depth_estimate", None),
            m(depth_err, "depth_estimate", Some("true_depth")),
            m(
                vel_err,
                "target_velocity_estimate",
                Some("true_target_velocity"),
            ),
            m(
                vel_comp,
                "target_velocity_estimate",
                Some("true_target_velocity"),
            ),
        ],
        summary,
    }
}

fn find<'a>(results: &'a [MetricResult], name: &str) -> Option<&'a MetricResult> {
    results
        .iter()
        .find(|r| r.spec.name == name && r.has_values())
}

/// `{"key": value, ...}` of the norm's reductions.
fn reductions(r: &MetricResult) -> Value {
    let mut m = Map::new();
    for (red, v) in r.spec.reduce.iter().zip(&r.values) {
        m.insert(red.name().into(), json_num(*v));
    }
    Value::Object(m)
}

/// The same for the first component of a per-component metric (a scalar signal).
fn scalar(r: &MetricResult) -> Value {
    let mut m = Map::new();
    if let Some(c) = r.per_component.first() {
        for (red, v) in r.spec.reduce.iter().zip(c) {
            m.insert(red.name().into(), json_num(*v));
        }
    }
    Value::Object(m)
}

fn summary(results: &[MetricResult], out: &mut Map<String, Value>) {
    if let Some(r) = find(results, "error") {
        out.insert("error_norm_px".into(), reductions(r));
    }
    if let Some(r) = find(results, "true_depth") {
        out.insert("true_depth_m".into(), scalar(r));
    }
    if let Some(r) = find(results, "depth_estimate") {
        out.insert("depth_estimate_m".into(), scalar(r));
    }
    if let Some(r) = find(results, "depth_error") {
        out.insert("depth_error_m".into(), reductions(r));
    }
    if let (Some(n), Some(c)) = (
        find(results, "target_velocity_error"),
        find(results, "target_velocity_error_components"),
    ) {
        let per: Vec<Value> = c.per_component.iter().map(|v| json_num(v[0])).collect();
        out.insert(
            "target_velocity_error_mps".into(),
            json!({
                "rms": per,
                "norm_rms": json_num(n.values[0]),
                "norm_max": json_num(n.values[1]),
            }),
        );
    }
}
