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

mod features;
mod joints;
mod metrics;

pub use features::feature_figure;
pub use joints::joint_figure;
pub use metrics::metric_figures;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

pub(crate) const FONT: &str = "sans-serif";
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
            include_bytes!("../assets/DejaVuSans.ttf"),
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
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.partial-{}.png", std::process::id()));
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

/// A recorded signal table: column names and row-major data (as in `signals.csv`).
pub struct SignalTable<'a> {
    /// Column names (`t`, `block.port`, `block.port[i]`).
    pub columns: &'a [String],
    /// Row-major values.
    pub data: &'a [f64],
}

impl SignalTable<'_> {
    fn rows(&self) -> usize {
        self.data.len().checked_div(self.columns.len()).unwrap_or(0)
    }
    fn col_at(&self, i: usize) -> Vec<f64> {
        let n = self.columns.len();
        self.data.chunks(n).map(|r| r[i]).collect()
    }
    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.col_at(i))
    }
    /// The components of a port (`block.port` or `block.port[0]`, `[1]`, ...), in order.
    pub fn port(&self, port: &str) -> Vec<Vec<f64>> {
        if let Some(c) = self.column(port) {
            return vec![c];
        }
        let mut out = vec![];
        while let Some(c) = self.column(&format!("{port}[{}]", out.len())) {
            out.push(c);
        }
        out
    }
    /// The Euclidean norm of a port per row.
    pub fn norm(&self, port: &str) -> Option<Vec<f64>> {
        let comps = self.port(port);
        if comps.is_empty() {
            return None;
        }
        Some(
            (0..self.rows())
                .map(|r| comps.iter().map(|c| c[r] * c[r]).sum::<f64>().sqrt())
                .collect(),
        )
    }
}

/// Parses a `signals.csv` into column names and row-major data.
pub fn read_signals_csv(path: &Path) -> Result<(Vec<String>, Vec<f64>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let columns: Vec<String> = lines
        .next()
        .ok_or_else(|| format!("{}: empty file", path.display()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut data = Vec::new();
    for (i, l) in lines.enumerate() {
        let before = data.len();
        for x in l.split(',') {
            data.push(
                x.parse::<f64>()
                    .map_err(|_| format!("{}:{}: `{x}` is not a number", path.display(), i + 2))?,
            );
        }
        if data.len() - before != columns.len() {
            return Err(format!(
                "{}:{}: {} values for {} columns",
                path.display(),
                i + 2,
                data.len() - before,
                columns.len()
            ));
        }
    }
    Ok((columns, data))
}

/// The `[metrics]` of a resolved `pipeline.toml` (metric key → `block.port`): the preset keys,
/// and the `[metrics.NAME]` tables that plot as one: a table of the whole signal (no
/// `reference`, `components` or `rate`) as NAME → its signal (so `[metrics.error]` draws the
/// error-norm figures), and `[metrics.target_velocity_error]` (signal − reference) as the
/// `target_velocity_estimate` and `true_target_velocity` it compares.
pub fn metrics_of(pipeline_toml: &str) -> Vec<(String, String)> {
    let Some(m) = toml::from_str::<toml::Table>(pipeline_toml)
        .ok()
        .and_then(|t| t.get("metrics").and_then(|m| m.as_table()).cloned())
    else {
        return vec![];
    };
    let mut out = vec![];
    for (k, v) in &m {
        if let Some(p) = v.as_str() {
            out.push((k.clone(), p.to_string()));
            continue;
        }
        let Some(t) = v.as_table() else { continue };
        let (Some(signal), reference) = (
            t.get("signal").and_then(|s| s.as_str()),
            t.get("reference").and_then(|s| s.as_str()),
        ) else {
            continue;
        };
        let whole = !t.contains_key("components") && !t.contains_key("rate");
        match reference {
            None if whole => out.push((k.clone(), signal.to_string())),
            Some(r) if whole && k == "target_velocity_error" => {
                out.push(("target_velocity_estimate".into(), signal.to_string()));
                out.push(("true_target_velocity".into(), r.to_string()));
            }
            _ => {}
        }
    }
    out
}

fn metric<'a>(metrics: &'a [(String, String)], key: &str) -> Option<&'a str> {
    metrics
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

fn xy(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    t.iter().copied().zip(y.iter().copied()).collect()
}

/// Draws a run's figures into `dir` from its recording; returns the files written. A figure whose
/// signals the run did not record is skipped.
pub fn plot_run(
    dir: &Path,
    label: &str,
    table: &SignalTable,
    metrics: &[(String, String)],
) -> Result<Vec<PathBuf>, String> {
    let mut written = vec![];
    let Some(t) = table.column("t") else {
        return Err("the recording has no `t` column".into());
    };
    let label = if label.is_empty() { "run" } else { label };
    if let Some(e) = metric(metrics, "error").and_then(|p| table.norm(p)) {
        let p = dir.join("error_norm.png");
        line_figure(
            &p,
            &format!("Visual error norm ‖e‖ = ‖f_d − f‖ ({label})"),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: "‖e‖ [px]".into(),
                series: vec![Series {
                    label: label.to_string(),
                    points: xy(&t, &e),
                    color: 1,
                    dashed: false,
                }],
            }],
            true,
        )?;
        written.push(p);
    }
    let z = metric(metrics, "true_depth").and_then(|p| table.port(p).into_iter().next());
    let zh = metric(metrics, "depth_estimate").and_then(|p| table.port(p).into_iter().next());
    if z.is_some() || zh.is_some() {
        let mut series = vec![];
        if let Some(zh) = &zh {
            series.push(Series {
                label: "estimated depth".into(),
                points: xy(&t, zh),
                color: 1,
                dashed: false,
            });
        }
        if let Some(z) = &z {
            series.push(Series {
                label: "true depth Z".into(),
                points: xy(&t, z),
                color: 6,
                dashed: true,
            });
        }
        let p = dir.join("depth.png");
        line_figure(
            &p,
            &format!("True vs estimated depth of the target point ({label})"),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: "depth [m]".into(),
                series,
            }],
            false,
        )?;
        written.push(p);
    }
    let v = metric(metrics, "true_target_velocity").map(|p| table.port(p));
    let vh = metric(metrics, "target_velocity_estimate").map(|p| table.port(p));
    let (v, vh) = (v.unwrap_or_default(), vh.unwrap_or_default());
    if v.len() == 3 || vh.len() == 3 {
        let mut panels = vec![];
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let mut series = vec![];
            if let Some(c) = vh.get(i) {
                series.push(Series {
                    label: format!("estimate of v_P,{axis}"),
                    points: xy(&t, c),
                    color: 1,
                    dashed: false,
                });
            }
            if let Some(c) = v.get(i) {
                series.push(Series {
                    label: format!("true v_P,{axis}"),
                    points: xy(&t, c),
                    color: 6,
                    dashed: true,
                });
            }
            panels.push(Panel {
                title: String::new(),
                y_desc: format!("v_P,{axis} [m/s]"),
                series,
            });
        }
        let p = dir.join("target_velocity.png");
        line_figure(
            &p,
            &format!("True vs estimated target velocity, camera frame ({label})"),
            "time t [s]",
            &panels,
            false,
        )?;
        written.push(p);
    }
    let pos = |suffix: &str| -> Option<Vec<[f64; 3]>> {
        let name = table
            .columns
            .iter()
            .find(|c| c.ends_with(&format!(".{suffix}[0]")))?;
        let port = name.trim_end_matches("[0]");
        let c = table.port(port);
        (c.len() >= 3).then(|| (0..t.len()).map(|r| [c[0][r], c[1][r], c[2][r]]).collect())
    };
    if let (Some(cam), Some(tgt)) = (pos("camera_pose"), pos("target_pose")) {
        let p = dir.join("paths.png");
        paths_figure(
            &p,
            &format!("Camera and target paths, world frame ({label})"),
            &cam,
            &tgt,
        )?;
        written.push(p);
    }
    Ok(written)
}

/// The 3-D paths of the camera and the target (world frame = initial camera frame; drawn with
/// X right, Z forward and −Y up, so "up" on the page is up in the scene).
pub fn paths_figure(
    path: &Path,
    title: &str,
    cam: &[[f64; 3]],
    tgt: &[[f64; 3]],
) -> Result<(), String> {
    // Display axes: (X, Z, −Y) → plotters' (x, z, y) with y vertical.
    let map = |p: &[f64; 3]| (p[0], -p[1], p[2]);
    let all: Vec<(f64, f64, f64)> = cam.iter().chain(tgt).map(map).collect();
    let rx = range(all.iter().map(|p| p.0), false);
    let ry = range(all.iter().map(|p| p.1), false);
    let rz = range(all.iter().map(|p| p.2), false);
    draw_png(path, (W, 900), |root| {
        let body = root.titled(title, (FONT, 30)).map_err(e2s)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(30)
            .build_cartesian_3d(rx.0..rx.1, ry.0..ry.1, rz.0..rz.1)
            .map_err(e2s)?;
        chart.with_projection(|mut pb| {
            pb.yaw = 0.75;
            pb.pitch = 0.35;
            pb.scale = 0.8;
            pb.into_matrix()
        });
        chart
            .configure_axes()
            .x_formatter(&|x| tick(*x))
            .y_formatter(&|y| tick(*y))
            .z_formatter(&|z| tick(*z))
            .light_grid_style(BLACK.mix(0.1))
            .max_light_lines(4)
            .label_style((FONT, 15))
            .draw()
            .map_err(e2s)?;
        let cstyle = color(1).stroke_width(3);
        let tstyle = color(0).stroke_width(3);
        chart
            .draw_series(LineSeries::new(thin(cam, 700).iter().map(map), cstyle))
            .map_err(e2s)?
            .label("camera (origin of the camera frame)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], cstyle));
        chart
            .draw_series(LineSeries::new(thin(tgt, 700).iter().map(map), tstyle))
            .map_err(e2s)?
            .label("target point P")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], tstyle));
        let starts = [cam.first().map(map), tgt.first().map(map)];
        chart
            .draw_series(
                starts
                    .into_iter()
                    .flatten()
                    .map(|p| Circle::new(p, 6, BLACK.filled())),
            )
            .map_err(e2s)?
            .label("start (t = 0)")
            .legend(|(x, y)| Circle::new((x + 12, y), 5, BLACK.filled()));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 18))
            .draw()
            .map_err(e2s)?;
        let (w, h) = body.dim_in_pixel();
        body.draw(&Text::new(
            "axes in m: X right, Z forward (optical axis at t = 0), −Y up",
            (w as i32 / 2, h as i32 - 24),
            (FONT, 18)
                .into_font()
                .color(&BLACK.mix(0.7))
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(e2s)?;
        Ok(())
    })
}

/// Box plots of per-seed values: one panel per metric, one box per variant (whiskers at the
/// minimum and maximum, box from the first to the third quartile, line at the median, dot at the
/// mean).
pub fn box_figure(
    path: &Path,
    title: &str,
    names: &[String],
    panels: &[(String, Vec<Vec<f64>>)],
) -> Result<(), String> {
    let w = (W).max(180 * names.len() as u32);
    draw_png(path, (w, 90 + 420 * panels.len() as u32), |root| {
        let body = root
            .titled(title, (FONT, 28))
            .map_err(e2s)?
            .margin(0, 0, 10, 10);
        let areas = body.split_evenly((panels.len(), 1));
        for (area, (y_desc, groups)) in areas.iter().zip(panels) {
            let (y0, y1) = range(groups.iter().flatten().copied(), true);
            let n = names.len() as f64;
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(80)
                .build_cartesian_2d(0.0..n, y0..y1)
                .map_err(e2s)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .x_label_formatter(&|_| String::new())
                .y_desc(y_desc)
                .y_label_formatter(&|y| tick(*y))
                .label_style((FONT, 16))
                .axis_desc_style((FONT, 19))
                .light_line_style(BLACK.mix(0.06))
                .bold_line_style(BLACK.mix(0.15))
                .draw()
                .map_err(e2s)?;
            for (i, g) in groups.iter().enumerate() {
                let mut v: Vec<f64> = g.iter().copied().filter(|x| x.is_finite()).collect();
                if v.is_empty() {
                    continue;
                }
                v.sort_by(f64::total_cmp);
                let q = |p: f64| {
                    let pos = p * (v.len() - 1) as f64;
                    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
                    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
                };
                let (x, c) = (i as f64 + 0.5, color(i));
                let (l, r) = (x - 0.3, x + 0.3);
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                chart
                    .draw_series([
                        Rectangle::new([(l, q(0.25)), (r, q(0.75))], c.mix(0.35).filled()),
                        Rectangle::new([(l, q(0.25)), (r, q(0.75))], c.stroke_width(2)),
                    ])
                    .map_err(e2s)?;
                chart
                    .draw_series([
                        PathElement::new(vec![(l, q(0.5)), (r, q(0.5))], c.stroke_width(3)),
                        PathElement::new(vec![(x, v[0]), (x, q(0.25))], c.stroke_width(2)),
                        PathElement::new(
                            vec![(x, q(0.75)), (x, v[v.len() - 1])],
                            c.stroke_width(2),
                        ),
                        PathElement::new(
                            vec![(x - 0.12, v[0]), (x + 0.12, v[0])],
                            c.stroke_width(2),
                        ),
                        PathElement::new(
                            vec![(x - 0.12, v[v.len() - 1]), (x + 0.12, v[v.len() - 1])],
                            c.stroke_width(2),
                        ),
                    ])
                    .map_err(e2s)?;
                chart
                    .draw_series([Circle::new((x, mean), 4, BLACK.filled())])
                    .map_err(e2s)?;
                let (px, py) = chart.backend_coord(&(x, y0));
                let (ox, oy) = area.get_base_pixel();
                area.draw(&Text::new(
                    names[i].clone(),
                    (px - ox, py - oy + 10),
                    TextStyle::from((FONT, 17).into_font()).pos(Pos::new(HPos::Center, VPos::Top)),
                ))
                .map_err(e2s)?;
            }
        }
        Ok(())
    })
}
