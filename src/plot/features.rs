//! `features.png`: the N-point feature trajectories in the image plane (multipoint.md §1), for
//! runs whose pipeline has an `ibvs_law` with two or more points. Each point's path from its
//! start (circle) to the end of the run, its desired position f_d marked (a cross), the image
//! border drawn; centred pixel coordinates with v down, as in the camera.
//!
//! The features are the port wired to the law's `feature` input; f_d = f_0 + e_0 from the law's
//! recorded `error` (e = f_d − f), so the figure needs no geometry of its own.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::{color, draw_png, e2s, range, tick, SignalTable, FONT};

/// What the figure needs from a resolved pipeline: the law's name, the port feeding its
/// `feature` input, the number of points and the image size (px) of the camera feeding it.
struct Setup {
    law: String,
    feature: String,
    n: usize,
    size: (f64, f64),
}

fn setup(resolved_toml: &str) -> Option<Setup> {
    let doc: toml::Table = resolved_toml.parse().ok()?;
    let blocks = doc.get("blocks")?.as_table()?;
    let (law, def) = blocks
        .iter()
        .find(|(_, b)| b.get("type").and_then(|t| t.as_str()) == Some("ibvs_law"))?;
    let n = def
        .get("points")
        .and_then(|p| p.as_array())
        .map_or(0, |p| p.len());
    if n < 2 {
        return None;
    }
    let to = format!("{law}.feature");
    let feature = doc
        .get("wire")?
        .as_array()?
        .iter()
        .find(|w| w.get("to").and_then(|t| t.as_str()) == Some(to.as_str()))?
        .get("from")?
        .as_str()?
        .to_string();
    let camera = blocks.get(feature.split('.').next()?);
    let dim = |key: &str, default: f64| {
        camera
            .and_then(|c| c.get(key))
            .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)))
            .unwrap_or(default)
    };
    Some(Setup {
        law: law.clone(),
        feature,
        n,
        size: (dim("width", 640.0), dim("height", 480.0)),
    })
}

/// Draws `features.png` when the run's law has N ≥ 2 points and its features and error are
/// recorded; returns the file written, or `None` otherwise.
pub fn feature_figure(
    dir: &Path,
    label: &str,
    table: &SignalTable,
    resolved_toml: &str,
) -> Result<Option<PathBuf>, String> {
    let Some(s) = setup(resolved_toml) else {
        return Ok(None);
    };
    let Some(tr) = trajectories(&s, table) else {
        return Ok(None);
    };
    let p = dir.join("features.png");
    let label = if label.is_empty() { "run" } else { label };
    let title = format!(
        "Feature trajectories in the image, {} points ({label})",
        s.n
    );
    draw_features(&p, &title, &s, &tr)?;
    Ok(Some(p))
}

/// The points' recorded paths and desired positions, in px.
struct Trajectories {
    /// Each point's path as (f_u, −f_v): image v points down, so −v plots the figure the way the
    /// image looks.
    paths: Vec<Vec<(f64, f64)>>,
    /// Each point's desired position f_d = f_0 + e_0, as (f_u, f_v).
    desired: Vec<(f64, f64)>,
}

/// The trajectories from the recording; `None` when the features or the error are not recorded
/// with 2N components.
fn trajectories(s: &Setup, table: &SignalTable) -> Option<Trajectories> {
    let f = table.port(&s.feature);
    let e = table.port(&format!("{}.error", s.law));
    if f.len() != 2 * s.n || e.len() != 2 * s.n || f[0].is_empty() {
        return None;
    }
    let desired: Vec<(f64, f64)> = (0..s.n)
        .map(|i| (f[2 * i][0] + e[2 * i][0], f[2 * i + 1][0] + e[2 * i + 1][0]))
        .collect();
    let paths: Vec<Vec<(f64, f64)>> = (0..s.n)
        .map(|i| {
            f[2 * i]
                .iter()
                .zip(&f[2 * i + 1])
                .map(|(u, v)| (*u, -*v))
                .collect()
        })
        .collect();
    Some(Trajectories { paths, desired })
}

/// Draws the paths, their starts, the desired positions and the image border into `p`, with
/// equal scales on both axes.
fn draw_features(p: &Path, title: &str, s: &Setup, tr: &Trajectories) -> Result<(), String> {
    let (paths, desired) = (&tr.paths, &tr.desired);
    let (hw, hh) = (s.size.0 / 2.0, s.size.1 / 2.0);
    let us = paths.iter().flatten().map(|p| p.0).chain([-hw, hw]);
    let vs = paths.iter().flatten().map(|p| p.1).chain([-hh, hh]);
    let (ru, rv) = (range(us, false), range(vs, false));
    // Equal scales on both axes: widen the shorter range.
    let (w_px, h_px) = (1100.0, 800.0);
    let scale = ((ru.1 - ru.0) / w_px).max((rv.1 - rv.0) / h_px);
    let (cu, cv) = ((ru.0 + ru.1) / 2.0, (rv.0 + rv.1) / 2.0);
    let (du, dv) = (scale * w_px / 2.0, scale * h_px / 2.0);
    draw_png(p, (1200, 960), |root| {
        let body = root.titled(title, (FONT, 28)).map_err(e2s)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(20)
            .x_label_area_size(55)
            .y_label_area_size(75)
            .build_cartesian_2d((cu - du)..(cu + du), (cv - dv)..(cv + dv))
            .map_err(e2s)?;
        chart
            .configure_mesh()
            .x_desc("f_u [px] (centred)")
            .y_desc("−f_v [px] (image up)")
            .x_label_formatter(&|x| tick(*x))
            .y_label_formatter(&|y| tick(*y))
            .label_style((FONT, 17))
            .axis_desc_style((FONT, 20))
            .light_line_style(BLACK.mix(0.05))
            .draw()
            .map_err(e2s)?;
        let border = [(-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh), (-hw, -hh)];
        let grey = BLACK.mix(0.5).stroke_width(2);
        chart
            .draw_series(LineSeries::new(border, grey))
            .map_err(e2s)?
            .label(format!("image border ({} × {} px)", s.size.0, s.size.1))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], grey));
        for (i, path) in paths.iter().enumerate() {
            let style = color(i).stroke_width(3);
            chart
                .draw_series(LineSeries::new(path.iter().copied(), style))
                .map_err(e2s)?
                .label(format!("point {i}"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
        let starts: Vec<Circle<(f64, f64), i32>> = paths
            .iter()
            .enumerate()
            .map(|(i, path)| Circle::new(path[0], 7, color(i).filled()))
            .collect();
        chart
            .draw_series(starts)
            .map_err(e2s)?
            .label("start (t = 0)")
            .legend(|(x, y)| Circle::new((x + 12, y), 6, BLACK.filled()));
        let cross = BLACK.stroke_width(3);
        chart
            .draw_series(desired.iter().map(|d| Cross::new((d.0, -d.1), 10, cross)))
            .map_err(e2s)?
            .label("desired f_d")
            .legend(move |(x, y)| Cross::new((x + 12, y), 8, cross));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font((FONT, 18))
            .draw()
            .map_err(e2s)?;
        Ok(())
    })
}
