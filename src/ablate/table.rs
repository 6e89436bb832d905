//! The tables: one row per (variant, sweep point) cell, `ablation.csv` / `sweep.csv`,
//! `ablation.md`, and the files one ablation writes.

use std::fmt::Write as _;
use std::path::Path;

use serde_json::json;
use servoflow_core::output::write_atomic;

use super::exec::{runs_json, RunResult};
use super::figures::plot_ablation;
use super::grid::Plan;
use super::stats::{num, stats, Stats};
use super::Failure;

/// One row of the tables: a (variant, sweep point) cell aggregated over seeds.
pub(super) struct Row {
    pub(super) variant: String,
    pub(super) point: Option<String>,
    pub(super) samples: f64,
    pub(super) error: [Stats; 3],
    pub(super) change: Option<[Stats; 3]>,
    pub(super) depth: Option<Stats>,
    pub(super) velocity: Option<Stats>,
    pub(super) failed: usize,
    /// Per-seed values (max, mean) for the box plot.
    pub(super) per_seed: [Vec<f64>; 2],
}

pub(super) fn rows(plan: &Plan, results: &[RunResult]) -> Vec<Row> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let cell = |vi: usize, pi: usize| &results[(vi * p + pi) * s..(vi * p + pi + 1) * s];
    let bi = plan
        .baseline
        .as_ref()
        .and_then(|b| plan.variants.iter().position(|v| v == b));
    let mut out = vec![];
    for vi in 0..plan.variants.len() {
        for pi in 0..p {
            let runs = cell(vi, pi);
            let metric = |m: usize| -> Vec<f64> {
                runs.iter()
                    .map(|r| r.error()[m].unwrap_or(f64::NAN))
                    .collect()
            };
            let error = [stats(&metric(0)), stats(&metric(1)), stats(&metric(2))];
            let change = bi.map(|bi| {
                let base = cell(bi, pi);
                let ch = |m: usize| -> Vec<f64> {
                    runs.iter()
                        .zip(base)
                        .map(|(r, b)| {
                            let (x, y) = (
                                r.error()[m].unwrap_or(f64::NAN),
                                b.error()[m].unwrap_or(f64::NAN),
                            );
                            100.0 * (x - y) / y
                        })
                        .collect()
                };
                [stats(&ch(0)), stats(&ch(1)), stats(&ch(2))]
            });
            let opt = |f: &dyn Fn(&RunResult) -> Option<f64>| -> Option<Stats> {
                if runs.iter().all(|r| f(r).is_none()) {
                    None
                } else {
                    Some(stats(
                        &runs
                            .iter()
                            .map(|r| f(r).unwrap_or(f64::NAN))
                            .collect::<Vec<_>>(),
                    ))
                }
            };
            out.push(Row {
                variant: plan.variants[vi].clone(),
                point: plan.sweep.as_ref().map(|sw| sw.values[pi].clone()),
                samples: runs.iter().map(|r| r.samples as f64).sum::<f64>() / s as f64,
                error,
                change,
                depth: opt(&|r| r.depth_error_rms),
                velocity: opt(&|r| r.velocity_error_rms),
                failed: runs.iter().filter(|r| !r.completed).count(),
                per_seed: [metric(0), metric(1)],
            });
        }
    }
    out
}

const PX: usize = 6;
const PCT: usize = 4;

/// `ablation.csv` (or `sweep.csv`): the contract columns first, then the extras.
pub(super) fn table_csv(plan: &Plan, rows: &[Row]) -> String {
    let seeded = plan.seeds.is_some();
    let names = ["error_max_px", "error_mean_px", "error_rms_px"];
    let mut h: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        h.push(sw.param.clone());
    }
    h.push("samples".into());
    h.extend(names.iter().map(|n| n.to_string()));
    if seeded {
        h.extend(names.iter().map(|n| format!("{n}_std")));
        for n in names {
            h.push(format!("{n}_ci95_lo"));
            h.push(format!("{n}_ci95_hi"));
        }
    }
    let cnames = [
        "error_max_change_pct",
        "error_mean_change_pct",
        "error_rms_change_pct",
    ];
    if plan.baseline.is_some() {
        h.extend(cnames.iter().map(|n| n.to_string()));
        if seeded {
            for n in cnames {
                h.push(format!("{n}_std"));
                h.push(format!("{n}_ci95_lo"));
                h.push(format!("{n}_ci95_hi"));
            }
        }
    }
    h.push("depth_error_rms_m".into());
    h.push("target_velocity_error_rms_mps".into());
    if seeded {
        h.push("depth_error_rms_m_std".into());
        h.push("target_velocity_error_rms_mps_std".into());
    }
    h.push("failed_runs".into());
    let mut out = h.join(",") + "\n";
    for r in rows {
        let mut c: Vec<String> = vec![r.variant.clone()];
        if let Some(p) = &r.point {
            c.push(if p.contains(',') {
                format!("\"{}\"", p.replace('"', "\"\""))
            } else {
                p.clone()
            });
        }
        c.push(num(r.samples, if r.samples.fract() == 0.0 { 0 } else { 2 }));
        c.extend(r.error.iter().map(|s| num(s.mean, PX)));
        if seeded {
            c.extend(r.error.iter().map(|s| num(s.std, PX)));
            for s in &r.error {
                c.push(num(s.lo, PX));
                c.push(num(s.hi, PX));
            }
        }
        if let Some(ch) = &r.change {
            c.extend(ch.iter().map(|s| num(s.mean, PCT)));
            if seeded {
                for s in ch {
                    c.push(num(s.std, PCT));
                    c.push(num(s.lo, PCT));
                    c.push(num(s.hi, PCT));
                }
            }
        }
        let o = |s: &Option<Stats>, f: &dyn Fn(&Stats) -> f64| {
            s.as_ref().map(|s| num(f(s), PX)).unwrap_or_default()
        };
        c.push(o(&r.depth, &|s| s.mean));
        c.push(o(&r.velocity, &|s| s.mean));
        if seeded {
            c.push(o(&r.depth, &|s| s.std));
            c.push(o(&r.velocity, &|s| s.std));
        }
        c.push(r.failed.to_string());
        out.push_str(&c.join(","));
        out.push('\n');
    }
    out
}

/// The comparison table as padded Markdown (also what `ablate` prints).
pub(super) fn table_md(plan: &Plan, rows: &[Row]) -> String {
    let seeded = plan.seeds.is_some();
    let pm = |s: &Stats, d: usize| {
        if seeded {
            format!("{} ± {}", num(s.mean, d), num(s.std, d))
        } else {
            num(s.mean, d)
        }
    };
    let mut head: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        head.push(sw.param.clone());
    }
    head.extend(
        ["max ‖e‖ [px]", "mean ‖e‖ [px]", "RMS ‖e‖ [px]"]
            .iter()
            .map(|s| s.to_string()),
    );
    if seeded {
        head.push("95 % CI of mean ‖e‖ [px]".into());
    }
    if let Some(b) = &plan.baseline {
        head.push(format!("mean ‖e‖ vs {b}"));
        head.push(format!("max ‖e‖ vs {b}"));
    }
    head.push("depth error RMS [m]".into());
    head.push("v̂_P error RMS [m/s]".into());
    let mut body: Vec<Vec<String>> = vec![];
    for r in rows {
        let mut c = vec![r.variant.clone()];
        if let Some(p) = &r.point {
            c.push(p.clone());
        }
        c.extend(r.error.iter().map(|s| pm(s, 3)));
        if seeded {
            c.push(format!(
                "[{}, {}]",
                num(r.error[1].lo, 3),
                num(r.error[1].hi, 3)
            ));
        }
        if let Some(ch) = &r.change {
            for s in [&ch[1], &ch[0]] {
                let mut t = if seeded {
                    format!("{} ± {} %", num(s.mean, 1), num(s.std, 1))
                } else {
                    format!("{} %", num(s.mean, 1))
                };
                if !t.starts_with('-') && !t.starts_with("NaN") && !t.starts_with("0.0 ") {
                    t.insert(0, '+');
                }
                c.push(t);
            }
        }
        let o = |s: &Option<Stats>, d: usize| s.as_ref().map(|s| pm(s, d)).unwrap_or("–".into());
        c.push(o(&r.depth, 4));
        c.push(o(&r.velocity, 4));
        if r.failed > 0 {
            c[0] = format!("{} ({} failed)", c[0], r.failed);
        }
        body.push(c);
    }
    let width = |i: usize| {
        body.iter()
            .map(|r| r[i].chars().count())
            .chain([head[i].chars().count()])
            .max()
            .unwrap_or(0)
    };
    let widths: Vec<usize> = (0..head.len()).map(width).collect();
    let line = |cells: &[String]| {
        let mut s = String::from("|");
        for (i, c) in cells.iter().enumerate() {
            let pad = widths[i] - c.chars().count();
            if i == 0 {
                let _ = write!(s, " {c}{} |", " ".repeat(pad));
            } else {
                let _ = write!(s, " {}{c} |", " ".repeat(pad));
            }
        }
        s + "\n"
    };
    let mut out = line(&head);
    out.push('|');
    for (i, w) in widths.iter().enumerate() {
        if i == 0 {
            let _ = write!(out, ":{}|", "-".repeat(w + 1));
        } else {
            let _ = write!(out, "{}:|", "-".repeat(w + 1));
        }
    }
    out.push('\n');
    for r in &body {
        out.push_str(&line(r));
    }
    out
}

pub(super) fn describe_plan(plan: &Plan) -> String {
    let mut s = format!(
        "{} variant{}",
        plan.variants.len(),
        if plan.variants.len() == 1 { "" } else { "s" }
    );
    if let Some(n) = plan.seeds {
        let _ = write!(
            s,
            " × {n} seed{} ({}…{})",
            if n == 1 { "" } else { "s" },
            plan.seed,
            plan.seed + n - 1
        );
    } else {
        let _ = write!(s, ", seed {}", plan.seed);
    }
    if let Some(sw) = &plan.sweep {
        let _ = write!(s, " × {} = {}", sw.param, sw.values.join(", "));
    }
    s
}

/// Writes the tables, `runs.json` and the figures; returns the Markdown table and the CSV text.
pub(super) fn write_outputs(
    plan: &Plan,
    results: &[RunResult],
    dir: &Path,
) -> Result<(String, String), Failure> {
    let rows = rows(plan, results);
    let csv = table_csv(plan, &rows);
    let md_table = table_md(plan, &rows);
    let mut md = format!(
        "# {}: {}\n\n{}",
        if plan.sweep.is_some() {
            "Sweep"
        } else {
            "Ablation"
        },
        plan.pipeline,
        describe_plan(plan)
    );
    if !plan.sets.is_empty() {
        let sets: Vec<String> = plan.sets.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let _ = write!(md, "; --set {}", sets.join(" --set "));
    }
    if plan.distributions_hash.is_some() {
        md.push_str("; params sampled from --distributions");
    }
    md.push_str(".\n\n");
    md.push_str(&md_table);
    md.push('\n');
    if plan.seeds.is_some() {
        md.push_str("Values are the mean ± sample standard deviation over the seeds; the interval is the 95 % confidence interval of the mean (Student t).\n");
    }
    if let Some(b) = &plan.baseline {
        let _ = writeln!(md, "Changes are paired: (variant − {b}) / {b} per seed{}, then averaged; negative is better.", if plan.sweep.is_some() { " and sweep point" } else { "" });
    }
    let w = |name: &str, bytes: &[u8]| {
        write_atomic(&dir.join(name), bytes)
            .map_err(|e| Failure(format!("cannot write {}: {e}", dir.join(name).display())))
    };
    let runs_doc = json!({
        "servoflow_ablation": 1,
        "fingerprint": plan.fingerprint(),
        "plan": plan,
        "runs": runs_json(results),
    });
    w(
        "runs.json",
        (serde_json::to_string_pretty(&runs_doc).unwrap_or_default() + "\n").as_bytes(),
    )?;
    w(
        if plan.sweep.is_some() {
            "sweep.csv"
        } else {
            "ablation.csv"
        },
        csv.as_bytes(),
    )?;
    w("ablation.md", md.as_bytes())?;
    plot_ablation(dir, plan, results).map_err(Failure)?;
    Ok((md_table, csv))
}
