//! The Pareto figures: one PNG per noise level and metric pair, one curve per variant through
//! its sweep points (each labelled with its gain values), the 95 % intervals of both metrics as
//! error bars, and the Pareto front of all the level's points drawn as a dashed staircase.
//! Axes are logarithmic when every value is positive and they span more than a factor of 20
//! (an ideal bound next to a classical law spans three decades).

use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::grid::StudyPlan;
use super::table::{col, front_at, Row};
use crate::plot::{color, draw_png, e2s, range, tick, FONT};

/// An axis: the values' transform (log10 or none) and its range in transformed units.
struct Axis {
    log: bool,
    lo: f64,
    hi: f64,
}

impl Axis {
    fn of(vals: &[f64]) -> Axis {
        let fin: Vec<f64> = vals.iter().copied().filter(|v| v.is_finite()).collect();
        let min = fin.iter().copied().fold(f64::INFINITY, f64::min);
        let max = fin.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let log = !fin.is_empty() && min > 0.0 && max / min > 20.0;
        if log {
            let (a, b) = (min.log10(), max.log10());
            let pad = (b - a) * 0.06;
            Axis {
                log,
                lo: a - pad,
                hi: b + pad,
            }
        } else {
            let (lo, hi) = range(fin.into_iter(), false);
            Axis { log, lo, hi }
        }
    }
    /// The plotted coordinate of value `v` (a non-positive value on a log axis: the axis end).
    fn at(&self, v: f64) -> f64 {
        if !self.log {
            return v;
        }
        if v > 0.0 {
            v.log10()
        } else {
            self.lo
        }
    }
    fn label(&self, c: f64) -> String {
        if self.log {
            let v = 10f64.powf(c);
            if v >= 100.0 {
                format!("{v:.0}")
            } else {
                let d = (2.0 - v.log10().floor()).clamp(0.0, 6.0) as usize;
                tick(format!("{v:.d$}").parse().unwrap_or(v))
            }
        } else {
            tick(c)
        }
    }
}

/// The file name of the figure of plot pair `pair` at noise level `level`.
pub fn figure_name(plan: &StudyPlan, pair: usize, level: usize) -> String {
    let (x, y) = &plan.plots[pair];
    let lvl: String = plan
        .level_label(level)
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._-=".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("pareto_{y}_vs_{x}_{lvl}.png")
}

/// Draws every figure of the study into `dir`; returns the files written.
pub fn draw_all(dir: &Path, plan: &StudyPlan, rows: &[Row]) -> Result<Vec<PathBuf>, String> {
    let mut out = vec![];
    for pair in 0..plan.plots.len() {
        for level in 0..plan.levels.len() {
            let path = dir.join(figure_name(plan, pair, level));
            pareto_figure(&path, plan, rows, pair, level)?;
            out.push(path);
        }
    }
    Ok(out)
}

/// The label of a point: its sweep values, without the param names when the variant sweeps one.
fn point_text(plan: &StudyPlan, r: usize) -> String {
    let p = &plan.rows[r].point;
    if p.len() == 1 {
        p[0].1.clone()
    } else {
        plan.point_label(r)
    }
}

/// The chart a Pareto figure is drawn on.
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// What one Pareto figure shows: the level's rows with both metrics, the metric columns, the
/// axes and the front.
struct Figure<'a> {
    plan: &'a StudyPlan,
    rows: &'a [Row],
    at: Vec<&'a Row>,
    xi: usize,
    yi: usize,
    ax: Axis,
    ay: Axis,
    front: Vec<usize>,
}

impl Figure<'_> {
    /// A row's point in axis units (NaN when a mean is missing or not finite).
    fn pt(&self, r: &Row) -> (f64, f64) {
        match (r.cells[self.xi], r.cells[self.yi]) {
            (Some(x), Some(y)) if x.mean.is_finite() && y.mean.is_finite() => {
                (self.ax.at(x.mean), self.ay.at(y.mean))
            }
            _ => (f64::NAN, f64::NAN),
        }
    }
}

/// One Pareto figure.
fn pareto_figure(
    path: &Path,
    plan: &StudyPlan,
    rows: &[Row],
    pair: usize,
    level: usize,
) -> Result<(), String> {
    let (xn, yn) = &plan.plots[pair];
    let (xi, yi) = (col(plan, xn), col(plan, yn));
    // The rows of this level that have both metrics (classical has no estimate noise).
    let at: Vec<&Row> = rows
        .iter()
        .filter(|r| plan.rows[r.row].level == level)
        .filter(|r| r.cells[xi].is_some() && r.cells[yi].is_some())
        .collect();
    let ends = |i: usize| -> Vec<f64> {
        at.iter()
            .filter_map(|r| r.cells[i])
            .flat_map(|c| [c.mean - c.ci95, c.mean, c.mean + c.ci95])
            .collect()
    };
    let (ax, ay) = (Axis::of(&ends(xi)), Axis::of(&ends(yi)));
    let fig = Figure {
        plan,
        rows,
        front: front_at(plan, rows, level, pair),
        at,
        xi,
        yi,
        ax,
        ay,
    };
    let title = format!(
        "{} — {yn} against {xn} at {} ({} seeds)",
        plan.study,
        plan.level_label(level),
        plan.seeds
    );
    draw_png(path, (1200, 800), |root| {
        let (ax, ay) = (&fig.ax, &fig.ay);
        let mut chart = ChartBuilder::on(root)
            .caption(&title, (FONT, 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d(ax.lo..ax.hi, ay.lo..ay.hi)
            .map_err(e2s)?;
        let log_note = |a: &Axis| if a.log { " (log)" } else { "" };
        chart
            .configure_mesh()
            .x_desc(format!("{xn}{}", log_note(ax)))
            .y_desc(format!("{yn}{}", log_note(ay)))
            .x_label_formatter(&|c| ax.label(*c))
            .y_label_formatter(&|c| ay.label(*c))
            .label_style((FONT, 16))
            .axis_desc_style((FONT, 19))
            .light_line_style(BLACK.mix(0.06))
            .bold_line_style(BLACK.mix(0.15))
            .draw()
            .map_err(e2s)?;
        draw_front(&mut chart, &fig)?;
        for vi in 0..plan.variants.len() {
            draw_variant(&mut chart, &fig, vi)?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(e2s)?;
        Ok(())
    })
}

/// The front first, under the curves: a staircase through the non-dominated points.
fn draw_front(chart: &mut Chart<'_, '_>, fig: &Figure<'_>) -> Result<(), String> {
    let fp: Vec<(f64, f64)> = fig.front.iter().map(|&r| fig.pt(&fig.rows[r])).collect();
    let mut stair = vec![];
    for (k, p) in fp.iter().enumerate() {
        if k > 0 {
            stair.push((p.0, fp[k - 1].1));
        }
        stair.push(*p);
    }
    chart
        .draw_series(DashedLineSeries::new(
            stair,
            8,
            6,
            BLACK.mix(0.6).stroke_width(2),
        ))
        .map_err(e2s)?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    Ok(())
}

/// Variant `vi`'s curve: its points' error bars, the line through them, and the points (ringed
/// when on the front) labelled with their gains.
fn draw_variant(chart: &mut Chart<'_, '_>, fig: &Figure<'_>, vi: usize) -> Result<(), String> {
    let (plan, ax, ay) = (fig.plan, &fig.ax, &fig.ay);
    let (xi, yi) = (fig.xi, fig.yi);
    let mine: Vec<&&Row> = fig
        .at
        .iter()
        .filter(|r| {
            plan.rows[r.row].variant == vi && fig.pt(r).0.is_finite() && fig.pt(r).1.is_finite()
        })
        .collect();
    if mine.is_empty() {
        return Ok(());
    }
    let c = color(vi);
    for r in &mine {
        let (Some(cx), Some(cy)) = (r.cells[xi], r.cells[yi]) else {
            continue;
        };
        let (px, py) = fig.pt(r);
        let bars = [
            vec![
                (ax.at(cx.mean - cx.ci95), py),
                (ax.at(cx.mean + cx.ci95), py),
            ],
            vec![
                (px, ay.at(cy.mean - cy.ci95)),
                (px, ay.at(cy.mean + cy.ci95)),
            ],
        ];
        chart
            .draw_series(
                bars.into_iter()
                    .map(|b| PathElement::new(b, c.mix(0.7).stroke_width(2))),
            )
            .map_err(e2s)?;
    }
    chart
        .draw_series(LineSeries::new(
            mine.iter().map(|r| fig.pt(r)),
            c.stroke_width(2),
        ))
        .map_err(e2s)?
        .label(&plan.variants[vi].label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3)));
    chart
        .draw_series(mine.iter().map(|r| {
            let on = fig.front.contains(&r.row);
            let p = fig.pt(r);
            EmptyElement::at(p)
                + Circle::new((0, 0), 5, c.filled())
                + Circle::new(
                    (0, 0),
                    9,
                    if on {
                        BLACK.stroke_width(2)
                    } else {
                        TRANSPARENT.stroke_width(0)
                    },
                )
                + Text::new(
                    point_text(plan, r.row),
                    (8, -8),
                    TextStyle::from((FONT, 14).into_font())
                        .color(&c)
                        .pos(Pos::new(HPos::Left, VPos::Bottom)),
                )
        }))
        .map_err(e2s)?;
    Ok(())
}
