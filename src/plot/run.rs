//! The figures of one run: `error_norm.png` (Fig. 6 for one scheme), `depth.png` (Fig. 7),
//! `target_velocity.png` (Fig. 8) and `paths.png` (Fig. 5).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{color, draw_png, e2s, line_figure, range, thin, tick, Panel, Series, SignalTable};
use super::{FONT, W};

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
    let Some(t) = table.column("t") else {
        return Err("the recording has no `t` column".into());
    };
    let label = if label.is_empty() { "run" } else { label };
    let run = RunFigure {
        dir,
        label,
        table,
        metrics,
        t: &t,
    };
    let figures = [
        run.error_norm()?,
        run.depth()?,
        run.target_velocity()?,
        run.paths()?,
    ];
    Ok(figures.into_iter().flatten().collect())
}

/// What every figure of one run draws from: its folder, label, recording and metric signals.
struct RunFigure<'a> {
    dir: &'a Path,
    label: &'a str,
    table: &'a SignalTable<'a>,
    metrics: &'a [(String, String)],
    /// The `t` column (s).
    t: &'a [f64],
}

impl RunFigure<'_> {
    /// A solid series `label` of `y` against `t`.
    fn estimate(&self, label: String, y: &[f64]) -> Series {
        Series {
            label,
            points: xy(self.t, y),
            color: 1,
            dashed: false,
        }
    }

    /// A dashed reference series `label` of `y` against `t`.
    fn truth(&self, label: String, y: &[f64]) -> Series {
        Series {
            label,
            points: xy(self.t, y),
            color: 6,
            dashed: true,
        }
    }

    /// `error_norm.png`: ‖e‖ of the `error` metric's signal (px), if recorded.
    fn error_norm(&self) -> Result<Option<PathBuf>, String> {
        let Some(e) = metric(self.metrics, "error").and_then(|p| self.table.norm(p)) else {
            return Ok(None);
        };
        let p = self.dir.join("error_norm.png");
        line_figure(
            &p,
            &format!("Visual error norm ‖e‖ = ‖f_d − f‖ ({})", self.label),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: "‖e‖ [px]".into(),
                series: vec![self.estimate(self.label.to_string(), &e)],
            }],
            true,
        )?;
        Ok(Some(p))
    }

    /// `depth.png`: the estimated and the true depth (m), if either is recorded.
    fn depth(&self) -> Result<Option<PathBuf>, String> {
        let first =
            |key| metric(self.metrics, key).and_then(|p| self.table.port(p).into_iter().next());
        let (z, zh) = (first("true_depth"), first("depth_estimate"));
        if z.is_none() && zh.is_none() {
            return Ok(None);
        }
        let mut series = vec![];
        if let Some(zh) = &zh {
            series.push(self.estimate("estimated depth".into(), zh));
        }
        if let Some(z) = &z {
            series.push(self.truth("true depth Z".into(), z));
        }
        let p = self.dir.join("depth.png");
        line_figure(
            &p,
            &format!(
                "True vs estimated depth of the target point ({})",
                self.label
            ),
            "time t [s]",
            &[Panel {
                title: String::new(),
                y_desc: "depth [m]".into(),
                series,
            }],
            false,
        )?;
        Ok(Some(p))
    }

    /// `target_velocity.png`: the estimated and the true target velocity (m/s), one panel per
    /// axis, if either is recorded with three components.
    fn target_velocity(&self) -> Result<Option<PathBuf>, String> {
        let port = |key| metric(self.metrics, key).map(|p| self.table.port(p));
        let v = port("true_target_velocity").unwrap_or_default();
        let vh = port("target_velocity_estimate").unwrap_or_default();
        if v.len() != 3 && vh.len() != 3 {
            return Ok(None);
        }
        let mut panels = vec![];
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let mut series = vec![];
            if let Some(c) = vh.get(i) {
                series.push(self.estimate(format!("estimate of v_P,{axis}"), c));
            }
            if let Some(c) = v.get(i) {
                series.push(self.truth(format!("true v_P,{axis}"), c));
            }
            panels.push(Panel {
                title: String::new(),
                y_desc: format!("v_P,{axis} [m/s]"),
                series,
            });
        }
        let p = self.dir.join("target_velocity.png");
        line_figure(
            &p,
            &format!(
                "True vs estimated target velocity, camera frame ({})",
                self.label
            ),
            "time t [s]",
            &panels,
            false,
        )?;
        Ok(Some(p))
    }

    /// The rows of the first recorded port named `*.suffix` with at least three components.
    fn position(&self, suffix: &str) -> Option<Vec<[f64; 3]>> {
        let name = self
            .table
            .columns
            .iter()
            .find(|c| c.ends_with(&format!(".{suffix}[0]")))?;
        let port = name.trim_end_matches("[0]");
        let c = self.table.port(port);
        (c.len() >= 3).then(|| {
            (0..self.t.len())
                .map(|r| [c[0][r], c[1][r], c[2][r]])
                .collect()
        })
    }

    /// `paths.png`: the camera and target paths, if both poses are recorded.
    fn paths(&self) -> Result<Option<PathBuf>, String> {
        let (Some(cam), Some(tgt)) = (self.position("camera_pose"), self.position("target_pose"))
        else {
            return Ok(None);
        };
        let p = self.dir.join("paths.png");
        paths_figure(
            &p,
            &format!("Camera and target paths, world frame ({})", self.label),
            &cam,
            &tgt,
        )?;
        Ok(Some(p))
    }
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
