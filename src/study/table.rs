//! The study's rows (each metric's mean, sample standard deviation and 95 % half-interval over
//! the seeds), the Pareto front of a metric pair, and `study.csv` / `study.md`.

use std::fmt::Write as _;

use super::exec::StudyRun;
use super::grid::StudyPlan;
use crate::ablate::{num, stats};

/// Decimals of every metric in `study.csv` (as `ablation.csv`).
const DIGITS: usize = 6;

/// One metric of one row, over the seeds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cell {
    /// The mean over the seeds (NaN when a seed lacks the value).
    pub mean: f64,
    /// The sample standard deviation (0 with one seed).
    pub std: f64,
    /// Half the width of the 95 % confidence interval of the mean (Student t).
    pub ci95: f64,
}

/// One row: a variant at one sweep point and noise level, aggregated over the seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Index into the plan's rows.
    pub row: usize,
    /// One cell per metric column of the plan (`None`: no seed's run produces the metric).
    pub cells: Vec<Option<Cell>>,
    /// Seeds whose run failed.
    pub failed: usize,
}

/// The rows of a complete grid (`runs` in grid order, one per run).
pub fn rows(plan: &StudyPlan, runs: &[StudyRun]) -> Vec<Row> {
    let s = plan.seeds as usize;
    (0..plan.rows.len())
        .map(|r| {
            let seeds = &runs[r * s..(r + 1) * s];
            let cells = (0..plan.metrics.len())
                .map(|m| {
                    let v: Vec<f64> = seeds
                        .iter()
                        .map(|x| x.values[m].unwrap_or(f64::NAN))
                        .collect();
                    if seeds.iter().all(|x| x.values[m].is_none()) {
                        return None;
                    }
                    let st = stats(&v);
                    // Identical values (a deterministic run): their mean is that value exactly,
                    // so the row equals the single run to the last digit.
                    let mean = if v.iter().all(|x| x.to_bits() == v[0].to_bits()) {
                        v[0]
                    } else {
                        st.mean
                    };
                    Some(Cell {
                        mean,
                        std: st.std,
                        ci95: (st.hi - st.lo) / 2.0,
                    })
                })
                .collect();
            Row {
                row: r,
                cells,
                failed: seeds.iter().filter(|x| !x.completed).count(),
            }
        })
        .collect()
}

/// The indices (into `points`) of the non-dominated points, both coordinates minimised, sorted
/// by x: a point is dominated when another is no worse in both and better in one. Points with
/// a NaN coordinate are never on the front.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let mut front: Vec<usize> = (0..points.len())
        .filter(|&i| ok(&points[i]))
        .filter(|&i| {
            let p = points[i];
            !points
                .iter()
                .any(|q| ok(q) && q.0 <= p.0 && q.1 <= p.1 && (q.0 < p.0 || q.1 < p.1))
        })
        .collect();
    front.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(a.cmp(&b)));
    front
}

/// The rows at noise level `level` on the Pareto front of plot pair `pair` (bound variants
/// excluded).
pub fn front_at(plan: &StudyPlan, rows: &[Row], level: usize, pair: usize) -> Vec<usize> {
    let (x, y) = &plan.plots[pair];
    let (xi, yi) = (col(plan, x), col(plan, y));
    let at: Vec<&Row> = rows
        .iter()
        .filter(|r| plan.rows[r.row].level == level)
        .filter(|r| !plan.variants[plan.rows[r.row].variant].bound)
        .collect();
    let pts: Vec<(f64, f64)> = at
        .iter()
        .map(|r| (mean_of(r, xi), mean_of(r, yi)))
        .collect();
    pareto_front(&pts).into_iter().map(|i| at[i].row).collect()
}

/// The mean of metric `m` in row `r` (NaN when the row lacks it).
pub fn mean_of(r: &Row, m: usize) -> f64 {
    r.cells[m].map(|c| c.mean).unwrap_or(f64::NAN)
}

/// The index of metric column `name` in the plan (plot axes are checked to be metrics).
pub fn col(plan: &StudyPlan, name: &str) -> usize {
    plan.metrics.iter().position(|m| m == name).unwrap_or(0)
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `study.csv`: `variant`, each swept param, each noise param (empty where a row does not set
/// it), `seeds`, then each metric with `_std` and `_ci95`, then `failed_runs`.
pub fn study_csv(plan: &StudyPlan, rows: &[Row]) -> String {
    let mut h: Vec<String> = vec!["variant".into()];
    h.extend(plan.sweep_params.iter().cloned());
    h.extend(plan.noise_params.iter().cloned());
    h.push("seeds".into());
    for m in &plan.metrics {
        h.extend([m.clone(), format!("{m}_std"), format!("{m}_ci95")]);
    }
    h.push("failed_runs".into());
    let mut out = h.iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(",") + "\n";
    for r in rows {
        let key = &plan.rows[r.row];
        let mut f: Vec<String> = vec![plan.variants[key.variant].name.clone()];
        for p in &plan.sweep_params {
            f.push(
                key.point
                    .iter()
                    .find(|(k, _)| k == p)
                    .map(|(_, v)| v.clone())
                    .unwrap_or_default(),
            );
        }
        f.extend(plan.levels[key.level].iter().cloned());
        f.push(plan.seeds.to_string());
        for c in &r.cells {
            match c {
                Some(c) => f.extend([num(c.mean, DIGITS), num(c.std, DIGITS), num(c.ci95, DIGITS)]),
                None => f.extend([String::new(), String::new(), String::new()]),
            }
        }
        f.push(r.failed.to_string());
        out += &(f.iter().map(|c| csv_field(c)).collect::<Vec<_>>().join(",") + "\n");
    }
    out
}

/// `study.md`: what was run, then one table per noise level (mean ± 95 % half-interval of each
/// metric), with the rows on each plotted pair's Pareto front marked.
pub fn study_md(plan: &StudyPlan, rows: &[Row]) -> String {
    let mut out = format!(
        "# Study `{}` on `{}`\n\n{} variants, {} rows × {} seeds = {} runs (first seed {}).\n",
        plan.study,
        plan.pipeline,
        plan.variants.len(),
        plan.rows.len(),
        plan.seeds,
        plan.len(),
        plan.seed
    );
    if !plan.plots.is_empty() {
        out +=
            "\nPareto fronts (both metrics minimised; `*N` marks a row on the front of pair N):\n";
        for (i, (x, y)) in plan.plots.iter().enumerate() {
            let _ = writeln!(out, "{}. `{y}` against `{x}`", i + 1);
        }
    }
    for level in 0..plan.levels.len() {
        let _ = write!(
            out,
            "\n## {}\n\n| variant | point |",
            plan.level_label(level)
        );
        for m in &plan.metrics {
            let _ = write!(out, " {m} |");
        }
        out += " front | failed |\n|---|---|";
        out += &"---|".repeat(plan.metrics.len() + 2);
        out += "\n";
        let fronts: Vec<Vec<usize>> = (0..plan.plots.len())
            .map(|p| front_at(plan, rows, level, p))
            .collect();
        for r in rows.iter().filter(|r| plan.rows[r.row].level == level) {
            let key = &plan.rows[r.row];
            let point = plan.point_label(r.row);
            let _ = write!(
                out,
                "| {} | {} |",
                plan.variants[key.variant].name,
                if point.is_empty() { "–" } else { &point }
            );
            for c in &r.cells {
                match c {
                    Some(c) => {
                        let _ = write!(out, " {} ± {} |", sig(c.mean), sig(c.ci95));
                    }
                    None => out += " – |",
                }
            }
            let marks: Vec<String> = fronts
                .iter()
                .enumerate()
                .filter(|(_, f)| f.contains(&r.row))
                .map(|(i, _)| format!("*{}", i + 1))
                .collect();
            let _ = writeln!(out, " {} | {} |", marks.join(" "), r.failed);
        }
    }
    out
}

/// Four significant digits (at least 0 decimals), for the Markdown table.
fn sig(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return num(x, 0);
    }
    let d = (3 - x.abs().log10().floor() as i64).clamp(0, 9) as usize;
    num(x, d)
}

#[cfg(test)]
mod tests {
    use super::pareto_front;

    #[test]
    fn front_keeps_the_non_dominated_points_sorted_by_x() {
        let pts = [
            (1.0, 5.0),
            (2.0, 2.0),
            (3.0, 3.0),
            (4.0, 1.0),
            (2.0, 2.0),
            (f64::NAN, 0.0),
        ];
        // (3, 3) is dominated by (2, 2); the two equal (2, 2) do not dominate each other.
        assert_eq!(pareto_front(&pts), vec![0, 1, 4, 3]);
        assert!(pareto_front(&[]).is_empty());
    }
}
