//! The ablation's figures: the ‖e‖(t) overlay, the per-seed box plot and the sweep plot.

use std::path::{Path, PathBuf};

use super::exec::{read_results, RunResult};
use super::grid::Plan;
use super::table::{headline, of_role, rows, without_unit, Row};
use crate::plot::{self, Panel, Series};
use servoflow_core::metrics::TableRole;

/// Draws an ablation's figures from its `runs.json` and run folders; returns the files written.
pub fn plot_ablation_dir(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let path = dir.join("runs.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let (plan, results) = read_results(&text, "servoflow_ablation")
        .map_err(|e| format!("{}: {e}", path.display()))?;
    plot_ablation(dir, &plan, &results)
}

/// Draws every figure of an ablation into `dir`; returns the files written.
pub(super) fn plot_ablation(
    dir: &Path,
    plan: &Plan,
    results: &[RunResult],
) -> Result<Vec<PathBuf>, String> {
    let mut written = vec![];
    overlay_figure(dir, plan, &mut written)?;
    let rows = rows(plan, results);
    box_figure(dir, plan, &rows, &mut written)?;
    sweep_figure(dir, plan, &rows, &mut written)?;
    Ok(written)
}

/// `error_norms.png`: ‖e‖(t) of the first seed of every cell, overlaid.
fn overlay_figure(dir: &Path, plan: &Plan, written: &mut Vec<PathBuf>) -> Result<(), String> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let label = |vi: usize, pi: usize| match &plan.sweep {
        Some(sw) => format!("{} ({} = {})", plan.variants[vi], sw.param, sw.values[pi]),
        None => plan.variants[vi].clone(),
    };
    // Overlay of ‖e‖(t): the first seed of every cell.
    let mut series = vec![];
    for vi in 0..plan.variants.len() {
        for pi in 0..p {
            let run = dir.join("runs").join(plan.run_name((vi * p + pi) * s));
            let Ok((cols, data)) = plot::read_signals_csv(&run.join("signals.csv")) else {
                continue;
            };
            let resolved = std::fs::read_to_string(run.join("pipeline.toml")).unwrap_or_default();
            let table = plot::SignalTable {
                columns: &cols,
                data: &data,
            };
            let err = plot::metrics_of(&resolved)
                .into_iter()
                .find(|(k, _)| k == "error")
                .and_then(|(_, port)| table.norm(&port));
            if let (Some(t), Some(e)) = (table.column("t"), err) {
                series.push(Series {
                    label: label(vi, pi),
                    points: t.into_iter().zip(e).collect(),
                    color: vi * p + pi,
                    dashed: false,
                });
            }
        }
    }
    if !series.is_empty() {
        let path = dir.join("error_norms.png");
        plot::line_figure(
            &path,
            &format!(
                "Visual error norm ‖e‖, {}{}",
                plan.pipeline,
                if plan.seeds.is_some() {
                    format!(" (seed {})", plan.seed)
                } else {
                    String::new()
                }
            ),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: "‖e‖ [px]".into(),
                series,
            }],
            true,
        )?;
        written.push(path);
    }
    Ok(())
}

/// `boxplot.png`: the per-seed values of the compared metrics' headline columns (mean, max) of
/// every cell (several seeds, no sweep).
fn box_figure(
    dir: &Path,
    plan: &Plan,
    rows: &[Row],
    written: &mut Vec<PathBuf>,
) -> Result<(), String> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let (_, headline) = headline(plan, &of_role(plan, TableRole::Compare));
    if plan.seeds.is_some_and(|n| n > 1) && plan.sweep.is_none() && !headline.is_empty() {
        let names: Vec<String> = (0..plan.variants.len())
            .flat_map(|vi| (0..p).map(move |pi| (vi, pi)))
            .map(|(vi, pi)| match &plan.sweep {
                Some(sw) => format!("{} {}={}", plan.variants[vi], sw.param, sw.values[pi]),
                None => plan.variants[vi].clone(),
            })
            .collect();
        let path = dir.join("boxplot.png");
        plot::box_figure(
            &path,
            &format!(
                "Per-seed metrics, {} ({} seeds from {}; box: quartiles, line: median, dot: mean, whiskers: min–max)",
                plan.pipeline,
                s,
                plan.seed
            ),
            &names,
            &headline
                .iter()
                .map(|&c| {
                    (
                        plan.columns[c].title.clone(),
                        rows.iter().map(|r| r.per_seed[c].clone()).collect(),
                    )
                })
                .collect::<Vec<_>>(),
        )?;
        written.push(path);
    }
    Ok(())
}

/// `sweep.png`: every compared column (and the first headline column's change against the
/// baseline) against the swept param.
fn sweep_figure(
    dir: &Path,
    plan: &Plan,
    rows: &[Row],
    written: &mut Vec<PathBuf>,
) -> Result<(), String> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let cmp = of_role(plan, TableRole::Compare);
    let (_, headline) = headline(plan, &cmp);
    if let Some(sw) = &plan.sweep {
        let xs: Option<Vec<f64>> = sw.values.iter().map(|v| v.parse::<f64>().ok()).collect();
        if let (Some(xs), false) = (xs, cmp.is_empty()) {
            let mut panels = vec![];
            for &m in &cmp {
                panels.push(Panel {
                    title: String::new(),
                    y_desc: plan.columns[m].title.clone(),
                    series: (0..plan.variants.len())
                        .map(|vi| Series {
                            label: plan.variants[vi].clone(),
                            points: (0..p)
                                .map(|pi| {
                                    let v = rows[vi * p + pi].values[m].as_ref();
                                    (xs[pi], v.map(|s| s.mean).unwrap_or(f64::NAN))
                                })
                                .collect(),
                            color: vi,
                            dashed: false,
                        })
                        .collect(),
                });
            }
            if let (Some(b), Some(&h)) = (&plan.baseline, headline.first()) {
                panels.push(Panel {
                    title: String::new(),
                    y_desc: format!("{} vs {b} [%]", without_unit(&plan.columns[h].title)),
                    series: (0..plan.variants.len())
                        .filter(|&vi| &plan.variants[vi] != b)
                        .map(|vi| Series {
                            label: plan.variants[vi].clone(),
                            points: (0..p)
                                .filter_map(|pi| {
                                    rows[vi * p + pi].change[h]
                                        .as_ref()
                                        .map(|c| (xs[pi], c.mean))
                                })
                                .collect(),
                            color: vi,
                            dashed: false,
                        })
                        .collect(),
                });
            }
            let path = dir.join("sweep.png");
            plot::line_figure(
                &path,
                &format!(
                    "Metrics against {}, {}{}",
                    sw.param,
                    plan.pipeline,
                    if plan.seeds.is_some() {
                        format!(" (mean over {s} seeds)")
                    } else {
                        String::new()
                    }
                ),
                &sw.param,
                &panels,
                true,
            )?;
            written.push(path);
        }
    }
    Ok(())
}
