//! A run's figure per `[metrics.NAME]` table, `metric_NAME.png`: the metric's per-tick sample
//! against t (the norm of signal − reference over its components, differenced with `rate`, inside
//! its window; with `per_component`, one curve per component), recomputed from `signals.csv`. A
//! metric whose signal (or reference) the run did not record is skipped.

use std::path::{Path, PathBuf};

use super::{line_figure, Panel, Series, SignalTable};

/// The per-tick samples of one metric table: (t, one value per curve).
fn samples(
    m: &toml::Table,
    table: &SignalTable,
    t: &[f64],
    dt: f64,
) -> Option<Vec<Vec<(f64, f64)>>> {
    let signal = table.port(m.get("signal")?.as_str()?);
    if signal.is_empty() {
        return None;
    }
    let reference = match m.get("reference").and_then(|r| r.as_str()) {
        Some(r) => Some(table.port(r))
            .filter(|c| c.len() == signal.len())?
            .into(),
        None => None,
    };
    let comps: Vec<usize> = match m.get("components").and_then(|c| c.as_array()) {
        Some(c) => c
            .iter()
            .map(|i| i.as_integer().map(|i| i as usize))
            .collect::<Option<Vec<_>>>()?,
        None => (0..signal.len()).collect(),
    };
    if comps.iter().any(|&c| c >= signal.len()) {
        return None;
    }
    let rate = m.get("rate").and_then(|r| r.as_str());
    let per_component = m.get("per_component").and_then(|p| p.as_bool()) == Some(true);
    let from = m
        .get("from")
        .and_then(|x| x.as_float())
        .unwrap_or(f64::NEG_INFINITY);
    let to = m
        .get("to")
        .and_then(|x| x.as_float())
        .unwrap_or(f64::INFINITY);
    let y = |r: usize| -> Vec<f64> {
        comps
            .iter()
            .map(|&c| {
                signal[c][r]
                    - reference
                        .as_ref()
                        .map(|x: &Vec<Vec<f64>>| x[c][r])
                        .unwrap_or(0.0)
            })
            .collect()
    };
    let curves = if per_component { comps.len() } else { 1 };
    let mut out = vec![vec![]; curves];
    for (r, &tr) in t.iter().enumerate() {
        let mut v = y(r);
        if let Some(rate) = rate {
            if r == 0 {
                continue;
            }
            let prev = y(r - 1);
            for (x, p) in v.iter_mut().zip(prev) {
                *x -= p;
                if rate == "per_second" {
                    *x /= dt;
                }
            }
        }
        if tr < from - 1e-9 * dt || tr > to + 1e-9 * dt {
            continue;
        }
        if per_component {
            for (c, x) in v.into_iter().enumerate() {
                out[c].push((tr, x));
            }
        } else {
            out[0].push((tr, v.iter().map(|x| x * x).sum::<f64>().sqrt()));
        }
    }
    Some(out)
}

/// Draws `metric_NAME.png` for every `[metrics.NAME]` table of a resolved `pipeline.toml`.
pub fn metric_figures(
    dir: &Path,
    label: &str,
    table: &SignalTable,
    pipeline_toml: &str,
) -> Result<Vec<PathBuf>, String> {
    let mut written = vec![];
    let Ok(doc) = toml::from_str::<toml::Table>(pipeline_toml) else {
        return Ok(written);
    };
    let dt = doc
        .get("run")
        .and_then(|r| r.get("dt"))
        .and_then(|d| d.as_float())
        .unwrap_or(1.0);
    let Some(t) = table.column("t") else {
        return Ok(written);
    };
    let label = if label.is_empty() { "run" } else { label };
    let Some(metrics) = doc.get("metrics").and_then(|m| m.as_table()) else {
        return Ok(written);
    };
    for (name, m) in metrics {
        let Some(m) = m.as_table() else { continue };
        let Some(curves) = samples(m, table, &t, dt) else {
            continue;
        };
        let unit = m
            .get("unit")
            .and_then(|u| u.as_str())
            .map(|u| format!(" [{u}]"))
            .unwrap_or_default();
        let n = curves.len();
        let series = curves
            .into_iter()
            .enumerate()
            .map(|(i, points)| Series {
                label: if n == 1 {
                    label.to_string()
                } else {
                    format!("{label}, component {i}")
                },
                points,
                color: i + 1,
                dashed: false,
            })
            .collect();
        let path = dir.join(format!("metric_{name}.png"));
        line_figure(
            &path,
            &format!("Metric `{name}` per tick ({label})"),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: format!("{name}{unit}"),
                series,
            }],
            false,
        )?;
        written.push(path);
    }
    Ok(written)
}
