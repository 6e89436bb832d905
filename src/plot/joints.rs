//! `joints.png`: the joint trajectories of an arm plant (`arm_plant` recording `NAME.q[0..]`),
//! one panel per joint in degrees, with the joint limits of the resolved pipeline drawn dashed.

use std::path::{Path, PathBuf};

use super::{line_figure, Panel, Series, SignalTable};

/// Draws `joints.png` when the recording holds an arm plant's joints; returns the file written,
/// or `None` when the run has no arm. Limits come from the block's `joint_min` / `joint_max` in
/// the resolved pipeline (rad), when it sets them.
pub fn joint_figure(
    dir: &Path,
    label: &str,
    table: &SignalTable,
    resolved_toml: &str,
) -> Result<Option<PathBuf>, String> {
    let Some(first) = table.columns.iter().find(|c| c.ends_with(".q[0]")) else {
        return Ok(None);
    };
    let block = first.trim_end_matches(".q[0]").to_string();
    let q = table.port(&format!("{block}.q"));
    let Some(t) = table.column("t") else {
        return Ok(None);
    };
    let limits = |key: &str| -> Vec<f64> {
        let doc: toml::Table = resolved_toml.parse().unwrap_or_default();
        doc.get("blocks")
            .and_then(|b| b.get(&block))
            .and_then(|b| b.get(key))
            .and_then(|v| v.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                    .collect()
            })
            .unwrap_or_default()
    };
    let (lo, hi) = (limits("joint_min"), limits("joint_max"));
    let (t0, t1) = (
        t.first().copied().unwrap_or(0.0),
        t.last().copied().unwrap_or(0.0),
    );
    let deg = 180.0 / std::f64::consts::PI;
    let panels: Vec<Panel> = q
        .iter()
        .enumerate()
        .map(|(i, qi)| {
            let mut series = vec![Series {
                label: format!("q{}", i + 1),
                points: t.iter().zip(qi).map(|(a, b)| (*a, b * deg)).collect(),
                color: 1,
                dashed: false,
            }];
            for (name, lim) in [("min", lo.get(i)), ("max", hi.get(i))] {
                if let Some(l) = lim {
                    series.push(Series {
                        label: format!("limit ({name})"),
                        points: vec![(t0, l * deg), (t1, l * deg)],
                        color: 2,
                        dashed: true,
                    });
                }
            }
            Panel {
                title: String::new(),
                y_desc: format!("q{} [deg]", i + 1),
                series,
            }
        })
        .collect();
    if panels.is_empty() {
        return Ok(None);
    }
    let p = dir.join("joints.png");
    let label = if label.is_empty() { "run" } else { label };
    line_figure(
        &p,
        &format!("Joint trajectories and limits ({label})"),
        "time t [s]",
        &panels,
        false,
    )?;
    Ok(Some(p))
}
