//! The box plots of an ablation with `--seeds` (`boxplot.png`).

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{color, draw_png, e2s, range, tick, FONT, W};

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
