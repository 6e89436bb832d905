//! Figures as PNG (plotters, bitmap backend, with the DejaVu Sans font embedded so no system font
//! library is needed):
//! - a run: `error_norm.png` (‖e‖ vs t, the paper's Fig. 6 for one scheme), `depth.png` (true vs
//!   estimated depth, Fig. 7), `target_velocity.png` (true vs estimated v_P, three panels, Fig. 8)
//!   and `paths.png` (camera and target 3-D paths, Fig. 5); `features.png` (N-point feature
//!   trajectories in the image) for an N-point law, `joints.png` for an arm;
//! - an ablation: `error_norms.png` (‖e‖ of every variant overlaid, Fig. 6), `boxplot.png` (the
//!   per-seed metrics of each variant, with `--seeds`) and `sweep.png` (each metric against the
//!   swept param).
//!
//! Every PNG is drawn to a temporary file in the same folder and renamed, so a failed or
//! interrupted plot never leaves a half-written image.

mod boxplot;
mod features;
mod joints;
mod metrics;
mod run;
mod signals;

pub use boxplot::box_figure;
pub use features::feature_figure;
pub use joints::joint_figure;
pub use metrics::metric_figures;
pub use run::{paths_figure, plot_run};
pub use signals::{metrics_of, read_signals_csv, SignalTable};

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

pub(crate) const FONT: &str = "sans-serif";
/// The width of every figure (px).
const W: u32 = 1200;

/// Colour-blind-safe palette (Okabe–Ito), in the order variants are plotted.
const PALETTE: [RGBColor; 8] = [
    RGBColor(213, 94, 0),
    RGBColor(0, 114, 178),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
    RGBColor(150, 150, 150),
];

/// The colour of the `i`-th series.
pub fn color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            include_bytes!("../../assets/DejaVuSans.ttf"),
        )
        .map_err(|_| "the embedded font could not be loaded".to_string())
    })
    .clone()
}

pub(crate) fn e2s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws into `path` through a temporary file + rename.
pub(crate) fn draw_png(
    path: &Path,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<BitMapBackend, Shift>) -> Result<(), String>,
) -> Result<(), String> {
    register_font()?;
    let tmp = servoflow_core::output::partial_path(path, ".png");
    let result = (|| {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(e2s)?;
        f(&root)?;
        root.present().map_err(e2s)?;
        Ok::<(), String>(())
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|e| e.to_string()),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
    .map_err(|e| format!("cannot draw {}: {e}", path.display()))
}

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Colour index (see [`color`]).
    pub color: usize,
    /// Dashed (for "true" reference curves).
    pub dashed: bool,
}

/// One panel of a figure: a y axis and its series.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title (empty: none).
    pub title: String,
    /// y-axis description with units.
    pub y_desc: String,
    /// The lines.
    pub series: Vec<Series>,
}

pub(crate) fn range(vals: impl Iterator<Item = f64>, zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if zero {
        lo = lo.min(0.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-9 * hi.abs().max(1.0));
    if hi - lo < 1e-12 {
        return (lo - pad.max(0.5), hi + pad.max(0.5));
    }
    (if zero && lo >= 0.0 { 0.0 } else { lo - pad }, hi + pad)
}

/// At most `max` points (every k-th and the last): thick strokes over sub-pixel segments look
/// ragged in the bitmap backend, and 3000 samples across 1100 px add nothing visible.
fn thin<T: Copy>(pts: &[T], max: usize) -> Vec<T> {
    if pts.len() <= max {
        return pts.to_vec();
    }
    let k = pts.len().div_ceil(max);
    let mut out: Vec<T> = pts.iter().step_by(k).copied().collect();
    if !(pts.len() - 1).is_multiple_of(k) {
        out.push(pts[pts.len() - 1]);
    }
    out
}

/// Tick label: shortest of up to 4 decimals, never `-0`.
pub(crate) fn tick(x: f64) -> String {
    let mut s = format!("{x:.4}");
    if s.contains('.') {
        s = s.trim_end_matches('0').trim_end_matches('.').to_string();
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

fn dashed_points(pts: &[(f64, f64)], every: usize) -> Vec<Vec<(f64, f64)>> {
    pts.chunks(every)
        .enumerate()
        .filter(|(i, _)| i % 2 == 0)
        .map(|(_, c)| c.to_vec())
        .collect()
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    panel: &Panel,
    x_desc: &str,
    zero_y: bool,
    legend_pos: SeriesLabelPosition,
) -> Result<(), String> {
    let (x0, x1) = range(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0)),
        false,
    );
    let (y0, y1) = range(
        panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1)),
        zero_y,
    );
    let mut b = ChartBuilder::on(area);
    if !panel.title.is_empty() {
        b.caption(&panel.title, (FONT, 24));
    }
    let mut chart = b
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(&panel.y_desc)
        .x_label_formatter(&|x| tick(*x))
        .y_label_formatter(&|y| tick(*y))
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 19))
        .light_line_style(BLACK.mix(0.06))
        .bold_line_style(BLACK.mix(0.15))
        .draw()
        .map_err(e2s)?;
    for s in &panel.series {
        let c = color(s.color);
        let style = c.stroke_width(2);
        let pts = thin(&s.points, 700);
        if s.dashed {
            let step = (pts.len() / 120).max(2);
            chart
                .draw_series(
                    dashed_points(&pts, step)
                        .into_iter()
                        .map(move |seg| PathElement::new(seg, style)),
                )
                .map_err(e2s)?
                .label(&s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 10, y)], style).into_dyn()
                });
        } else {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), style))
                .map_err(e2s)?
                .label(&s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
            if pts.len() <= 40 {
                // Few points (a sweep): mark the measured ones.
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled())))
                    .map_err(e2s)?;
            }
        }
    }
    if panel.series.iter().any(|s| !s.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(legend_pos)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 17))
            .draw()
            .map_err(e2s)?;
    }
    Ok(())
}

/// A figure of one or more panels stacked vertically, sharing the x description.
pub fn line_figure(
    path: &Path,
    title: &str,
    x_desc: &str,
    panels: &[Panel],
    zero_y: bool,
) -> Result<(), String> {
    let h = if panels.len() == 1 {
        650
    } else {
        60 + 330 * panels.len() as u32
    };
    draw_png(path, (W, h), |root| {
        let body = root
            .titled(title, (FONT, 30))
            .map_err(e2s)?
            .margin(0, 0, 10, 10);
        let areas = body.split_evenly((panels.len(), 1));
        for (a, p) in areas.iter().zip(panels) {
            draw_panel(a, p, x_desc, zero_y, SeriesLabelPosition::UpperRight)?;
        }
        Ok(())
    })
}
