//! Small multiples of lines on log–log axes: one panel per group, one line per series, the
//! provenance under them (`lobe-curve.png`: image error against lobe count, a panel per
//! material, a line per map).

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::output::Provenance;
use super::plot::{draw_caption, err, register_dejavu, rgb, span, Labels, FONT, METHOD_COLOURS};

/// One line: its name and its `(x, y)` points (positive, finite; others are left out).
pub struct Series {
    /// The legend's text.
    pub name: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// A panel: its title and its lines (the same names in the same order in every panel, so a
/// colour means the same series everywhere).
pub struct Panel {
    /// The panel's title.
    pub title: String,
    /// The lines.
    pub series: Vec<Series>,
}

/// Whole-decade limits around the positive finite `values` ([`span`]; `[0.1, 10]` for none).
fn decades(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let v: Vec<f64> = values.filter(|v| v.is_finite() && *v > 0.0).collect();
    if v.is_empty() {
        (0.1, 10.0)
    } else {
        span(&v)
    }
}

/// Draws `panels` side by side into the PNG `path` (log x, log y, shared ranges), the legend of
/// the first panel's series in the last, the provenance under them.
pub fn plot_lines(panels: &[Panel], prov: &Provenance, path: &Path, labels: &Labels) -> Result<()> {
    register_dejavu()?;
    let all = || {
        panels
            .iter()
            .flat_map(|p| &p.series)
            .flat_map(|s| &s.points)
    };
    let xs = decades(all().map(|p| p.0));
    let ys = decades(all().map(|p| p.1));
    let (pw, ph) = (460u32, 380u32);
    let root =
        BitMapBackend::new(path, (pw * panels.len() as u32, 50 + ph + 64)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let ink = RGBColor(30, 30, 30);
    let (title, rest) = root.split_vertically(50);
    let (grid, caption) = rest.split_vertically(ph);
    title
        .draw(&Text::new(
            labels.title.to_string(),
            (14, 14),
            (FONT, 20).into_font().color(&ink),
        ))
        .map_err(err)?;
    let colour = |k: usize| rgb(METHOD_COLOURS[k % METHOD_COLOURS.len()]);
    for (k, (panel, cell)) in panels
        .iter()
        .zip(grid.split_evenly((1, panels.len())))
        .enumerate()
    {
        let mut chart = ChartBuilder::on(&cell)
            .caption(&panel.title, (FONT, 17))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d((xs.0..xs.1).log_scale(), (ys.0..ys.1).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(labels.x)
            .y_desc(labels.y)
            .label_style((FONT, 13))
            .draw()
            .map_err(err)?;
        for (j, s) in panel.series.iter().enumerate() {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite())
                .collect();
            let c = colour(j);
            let line = chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(err)?;
            if k + 1 == panels.len() {
                line.label(s.name.clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            }
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
                .map_err(err)?;
        }
        if k + 1 == panels.len() {
            chart
                .configure_series_labels()
                .label_font((FONT, 13))
                .background_style(WHITE.mix(0.85))
                .border_style(ink)
                .draw()
                .map_err(err)?;
        }
    }
    draw_caption(&caption, prov)?;
    root.present().map_err(err)?;
    Ok(())
}
