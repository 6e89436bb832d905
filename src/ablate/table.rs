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
use servoflow_core::metrics::{Column, Reduction, TableRole};

/// One row of the tables: a (variant, sweep point) cell aggregated over seeds.
pub(super) struct Row {
    pub(super) variant: String,
    pub(super) point: Option<String>,
    pub(super) samples: f64,
    /// Per column of `Plan::columns`: the statistics over seeds (`None`: no run has a value).
    pub(super) values: Vec<Option<Stats>>,
    /// Per column: the paired change against the baseline (compared columns, with a baseline).
    pub(super) change: Vec<Option<Stats>>,
    pub(super) failed: usize,
    /// Per column: the per-seed values (NaN where a run has none), for the box plot.
    pub(super) per_seed: Vec<Vec<f64>>,
}

pub(super) fn rows(plan: &Plan, results: &[RunResult]) -> Vec<Row> {
    let s = plan.n_seeds();
    let p = plan.n_points();
    let cell = |vi: usize, pi: usize| &results[(vi * p + pi) * s..(vi * p + pi + 1) * s];
    let bi = plan
        .baseline
        .as_ref()
        .and_then(|b| plan.variants.iter().position(|v| v == b));
    let value = |r: &RunResult, c: usize| r.value(&plan.columns[c]);
    let mut out = vec![];
    for vi in 0..plan.variants.len() {
        for pi in 0..p {
            let runs = cell(vi, pi);
            let per_seed: Vec<Vec<f64>> = (0..plan.columns.len())
                .map(|c| {
                    runs.iter()
                        .map(|r| value(r, c).unwrap_or(f64::NAN))
                        .collect()
                })
                .collect();
            let values = (0..plan.columns.len())
                .map(|c| {
                    runs.iter()
                        .any(|r| value(r, c).is_some())
                        .then(|| stats(&per_seed[c]))
                })
                .collect();
            let change = (0..plan.columns.len())
                .map(|c| {
                    let bi = bi.filter(|_| plan.columns[c].table == TableRole::Compare)?;
                    let base = cell(bi, pi);
                    let ch: Vec<f64> = runs
                        .iter()
                        .zip(base)
                        .map(|(r, b)| {
                            let (x, y) = (
                                value(r, c).unwrap_or(f64::NAN),
                                value(b, c).unwrap_or(f64::NAN),
                            );
                            100.0 * (x - y) / y
                        })
                        .collect();
                    Some(stats(&ch))
                })
                .collect();
            out.push(Row {
                variant: plan.variants[vi].clone(),
                point: plan.sweep.as_ref().map(|sw| sw.values[pi].clone()),
                samples: runs.iter().map(|r| r.samples as f64).sum::<f64>() / s as f64,
                values,
                change,
                failed: runs.iter().filter(|r| !r.completed).count(),
                per_seed,
            });
        }
    }
    out
}

const PX: usize = 6;
const PCT: usize = 4;

/// Indices of the plan's columns with table role `role`.
pub(super) fn of_role(plan: &Plan, role: TableRole) -> Vec<usize> {
    (0..plan.columns.len())
        .filter(|&c| plan.columns[c].table == role)
        .collect()
}

/// The change column's name: `NAME_REDUCTION_change_pct` (`[i]` for a component).
fn change_name(c: &Column) -> String {
    let comp = c.name.rfind('[').map(|i| &c.name[i..]).unwrap_or("");
    format!("{}_{}_change_pct{comp}", c.metric, c.reduction.name())
}

/// `ablation.csv` (or `sweep.csv`): per `docs/pipeline-format.md`, the compared metrics' means,
/// `_std`, intervals and changes, then the brief metrics' means and `_std`, then `failed_runs`.
pub(super) fn table_csv(plan: &Plan, rows: &[Row]) -> String {
    let seeded = plan.seeds.is_some();
    let cmp = of_role(plan, TableRole::Compare);
    let brief = of_role(plan, TableRole::Brief);
    let name = |c: usize| plan.columns[c].name.clone();
    let mut h: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        h.push(sw.param.clone());
    }
    h.push("samples".into());
    h.extend(cmp.iter().map(|&c| name(c)));
    if seeded {
        h.extend(cmp.iter().map(|&c| format!("{}_std", name(c))));
        for &c in &cmp {
            h.push(format!("{}_ci95_lo", name(c)));
            h.push(format!("{}_ci95_hi", name(c)));
        }
    }
    if plan.baseline.is_some() {
        h.extend(cmp.iter().map(|&c| change_name(&plan.columns[c])));
        if seeded {
            for &c in &cmp {
                let n = change_name(&plan.columns[c]);
                h.push(format!("{n}_std"));
                h.push(format!("{n}_ci95_lo"));
                h.push(format!("{n}_ci95_hi"));
            }
        }
    }
    h.extend(brief.iter().map(|&c| name(c)));
    if seeded {
        h.extend(brief.iter().map(|&c| format!("{}_std", name(c))));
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
        let o = |s: &Option<Stats>, f: &dyn Fn(&Stats) -> f64, d: usize| {
            s.as_ref().map(|s| num(f(s), d)).unwrap_or_default()
        };
        c.extend(cmp.iter().map(|&i| o(&r.values[i], &|s| s.mean, PX)));
        if seeded {
            c.extend(cmp.iter().map(|&i| o(&r.values[i], &|s| s.std, PX)));
            for &i in &cmp {
                c.push(o(&r.values[i], &|s| s.lo, PX));
                c.push(o(&r.values[i], &|s| s.hi, PX));
            }
        }
        if plan.baseline.is_some() {
            c.extend(cmp.iter().map(|&i| o(&r.change[i], &|s| s.mean, PCT)));
            if seeded {
                for &i in &cmp {
                    c.push(o(&r.change[i], &|s| s.std, PCT));
                    c.push(o(&r.change[i], &|s| s.lo, PCT));
                    c.push(o(&r.change[i], &|s| s.hi, PCT));
                }
            }
        }
        c.extend(brief.iter().map(|&i| o(&r.values[i], &|s| s.mean, PX)));
        if seeded {
            c.extend(brief.iter().map(|&i| o(&r.values[i], &|s| s.std, PX)));
        }
        c.push(r.failed.to_string());
        out.push_str(&c.join(","));
        out.push('\n');
    }
    out
}

/// A title without its trailing ` [unit]`.
pub(super) fn without_unit(t: &str) -> &str {
    match t.rfind(" [") {
        Some(i) if t.ends_with(']') => &t[..i],
        _ => t,
    }
}

/// The columns `ablation.md` summarises per compared metric: its interval column (the mean,
/// else its first column) and its change columns (the mean, then the max, else the first).
pub(super) fn headline(plan: &Plan, cmp: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let mut ci = vec![];
    let mut change = vec![];
    let mut metrics: Vec<&str> = vec![];
    for &c in cmp {
        let m = plan.columns[c].metric.as_str();
        if !metrics.contains(&m) {
            metrics.push(m);
        }
    }
    for m in metrics {
        let cols: Vec<usize> = cmp
            .iter()
            .copied()
            .filter(|&c| plan.columns[c].metric == m)
            .collect();
        let find = |r: Reduction| {
            cols.iter()
                .copied()
                .find(|&c| plan.columns[c].reduction == r && plan.columns[c].component.is_none())
        };
        let (mean, max) = (find(Reduction::Mean), find(Reduction::Max));
        ci.push(mean.unwrap_or(cols[0]));
        match (mean, max) {
            (None, None) => change.push(cols[0]),
            _ => change.extend(mean.into_iter().chain(max)),
        }
    }
    (ci, change)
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
    let cmp = of_role(plan, TableRole::Compare);
    let brief = of_role(plan, TableRole::Brief);
    let (ci, change) = headline(plan, &cmp);
    let title = |c: usize| plan.columns[c].title.clone();
    let mut head: Vec<String> = vec!["variant".into()];
    if let Some(sw) = &plan.sweep {
        head.push(sw.param.clone());
    }
    head.extend(cmp.iter().map(|&c| title(c)));
    if seeded {
        head.extend(ci.iter().map(|&c| format!("95 % CI of {}", title(c))));
    }
    if let Some(b) = &plan.baseline {
        head.extend(
            change
                .iter()
                .map(|&c| format!("{} vs {b}", without_unit(&title(c)))),
        );
    }
    head.extend(brief.iter().map(|&c| title(c)));
    let mut body: Vec<Vec<String>> = vec![];
    for r in rows {
        let mut c = vec![r.variant.clone()];
        if let Some(p) = &r.point {
            c.push(p.clone());
        }
        let o = |i: usize| {
            r.values[i]
                .as_ref()
                .map(|s| pm(s, plan.columns[i].digits))
                .unwrap_or("–".into())
        };
        c.extend(cmp.iter().map(|&i| o(i)));
        if seeded {
            for &i in &ci {
                let d = plan.columns[i].digits;
                c.push(match &r.values[i] {
                    Some(s) => format!("[{}, {}]", num(s.lo, d), num(s.hi, d)),
                    None => "–".into(),
                });
            }
        }
        if plan.baseline.is_some() {
            for &i in &change {
                let Some(s) = &r.change[i] else {
                    c.push("–".into());
                    continue;
                };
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
        c.extend(brief.iter().map(|&i| o(i)));
        if r.failed > 0 {
            c[0] = format!("{} ({} failed)", c[0], r.failed);
        }
        body.push(c);
    }
    pad_table(&head, &body)
}

/// `head` and `body` as a Markdown table, every column padded to its widest cell (the first
/// left-aligned, the others right-aligned).
fn pad_table(head: &[String], body: &[Vec<String>]) -> String {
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
    let mut out = line(head);
    out.push('|');
    for (i, w) in widths.iter().enumerate() {
        if i == 0 {
            let _ = write!(out, ":{}|", "-".repeat(w + 1));
        } else {
            let _ = write!(out, "{}:|", "-".repeat(w + 1));
        }
    }
    out.push('\n');
    for r in body {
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

#[cfg(test)]
mod tests {
    use super::without_unit;

    #[test]
    fn only_a_trailing_unit_is_cut_from_a_title() {
        assert_eq!(
            without_unit("command roughness RMS [1/s]"),
            "command roughness RMS"
        );
        assert_eq!(without_unit("error [px] at t [s]"), "error [px] at t");
        assert_eq!(without_unit("a [b] c"), "a [b] c");
        assert_eq!(without_unit("mean |y − r|"), "mean |y − r|");
        assert_eq!(without_unit("[px]"), "[px]");
    }
}
