//! `bench.png`: median error against time per element, log-log, drawn with plotters; text in
//! DejaVu Sans, bundled by the `dejavu` crate and rendered through plotters' `ab_glyph`
//! feature (no system fonts, nothing loaded at run time). The caption is the run's provenance.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

use super::harness::{Backend, Row};
use super::output::Provenance;

const W: u32 = 1200;
const H: u32 = 800;
/// Exact answers (error 0, e.g. the f64 eval against its own definition) sit on this floor.
const FLOOR: f64 = 1e-17;
const FONT: &str = "sans-serif";

/// Operator colours as `0xRRGGBB`: matplotlib's tab10 (its grey darker), then navy, gold, dark
/// red and jade (one per operator of `asg bench`: 14).
const PALETTE: [u32; 14] = [
    0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x505050, 0xbcbd22,
    0x17becf, 0x000080, 0xffd700, 0x8b0000, 0x00a86b,
];

/// Legend lines of at most this many characters (the legend is 250 pixels wide).
const LEGEND_CHARS: usize = 26;

/// `s` in lines of at most [`LEGEND_CHARS`] characters, broken at spaces.
fn wrap(s: &str) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in s.split(' ') {
        match lines.last_mut() {
            Some(l) if l.chars().count() + 1 + word.chars().count() <= LEGEND_CHARS => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
}

/// How a point is marked: the backend, and for GPU rows which of its two times.
#[derive(Clone, Copy, PartialEq)]
enum Mark {
    Row(Backend),
    GpuEndToEnd,
}

impl Mark {
    fn label(self) -> &'static str {
        match self {
            Mark::Row(Backend::Gpu) => "gpu-f32 (device time)",
            Mark::Row(b) => b.name(),
            Mark::GpuEndToEnd => "gpu-f32 (end to end)",
        }
    }
}

/// Draws `mark` centred at pixel `(x, y)` of `area`.
fn draw_mark(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    mark: Mark,
    (x, y): (i32, i32),
    c: RGBColor,
) -> Result<()> {
    let r = match mark {
        Mark::Row(Backend::CpuF64) => area.draw(&Circle::new((x, y), 5, c.filled())),
        Mark::Row(Backend::CpuF32) => area.draw(&Rectangle::new(
            [(x - 4, y - 4), (x + 4, y + 4)],
            c.filled(),
        )),
        Mark::Row(Backend::Plain) => area.draw(&Cross::new((x, y), 5, c.stroke_width(2))),
        Mark::Row(Backend::CpuBulk) => area.draw(&Rectangle::new(
            [(x - 5, y - 5), (x + 5, y + 5)],
            c.stroke_width(2),
        )),
        Mark::Row(Backend::Gpu) => area.draw(&TriangleMarker::new((x, y), 7, c.filled())),
        Mark::GpuEndToEnd => area.draw(&PathElement::new(
            vec![(x, y - 7), (x - 6, y + 4), (x + 6, y + 4), (x, y - 7)],
            c.stroke_width(2),
        )),
    };
    r.map_err(err)
}

/// The texts of a plot: title and axis descriptions.
pub struct Labels<'a> {
    /// The title.
    pub title: &'a str,
    /// The x axis.
    pub x: &'a str,
    /// The y axis.
    pub y: &'a str,
}

/// The labels of `bench.png`.
const BENCH: Labels<'static> = Labels {
    title: "asg bench: median error against time per element",
    x: "ns per element (best run)",
    y: "median error against the f64 reference",
};

/// Writes the log-log plot of median error against time per element.
pub fn plot(rows: &[Row], prov: &Provenance, path: &Path) -> Result<()> {
    plot_labelled(rows, prov, path, &BENCH)
}

/// [`plot`] with other texts: each row's `median_err` against its time per element, colour =
/// `op`, mark = backend, labelled with `method`.
pub fn plot_labelled(rows: &[Row], prov: &Provenance, path: &Path, labels: &Labels) -> Result<()> {
    register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| anyhow!("plot: the bundled DejaVu Sans does not load"))?;
    // (row, mark, ns per element, error)
    let mut pts: Vec<(&Row, Mark, f64, f64)> = Vec::new();
    for r in rows.iter().filter(|r| r.median_err.is_finite()) {
        let e = r.median_err.max(FLOOR);
        let ns = |t: Option<super::timing::Throughput>| {
            t.map(|t| 1e9 / t.best)
                .filter(|x| x.is_finite() && *x > 0.0)
        };
        if let Some(t) = ns(r.device.or(r.wall)) {
            pts.push((r, Mark::Row(r.backend), t, e));
        }
        if r.backend == Backend::Gpu && r.device.is_some() {
            if let Some(t) = ns(r.wall) {
                pts.push((r, Mark::GpuEndToEnd, t, e));
            }
        }
    }
    let decade = |v: f64, up: bool| {
        let l = v.log10();
        10f64.powf(if up { l.ceil() } else { l.floor() })
    };
    let (mut x0, mut x1, mut y0, mut y1) = (1.0, 1e3, 1e-8, 1.0);
    if !pts.is_empty() {
        x0 = decade(pts.iter().map(|p| p.2).fold(f64::MAX, f64::min), false);
        x1 = decade(pts.iter().map(|p| p.2).fold(0.0, f64::max), true).max(x0 * 10.0);
        y0 = decade(pts.iter().map(|p| p.3).fold(f64::MAX, f64::min), false);
        y1 = decade(pts.iter().map(|p| p.3).fold(0.0, f64::max), true).max(y0 * 10.0);
    }

    let root = BitMapBackend::new(path, (W, H)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (main, caption) = root.split_vertically(H - 64);
    let (left, legend) = main.split_horizontally(W - 250);
    let mut chart = ChartBuilder::on(&left)
        .caption(labels.title, (FONT, 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(labels.x)
        .y_desc(labels.y)
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()
        .map_err(err)?;

    let mut ops: Vec<&str> = Vec::new();
    for (r, ..) in &pts {
        if !ops.contains(&r.op.as_str()) {
            ops.push(&r.op);
        }
    }
    let color = |op: &str| {
        let c = PALETTE[ops.iter().position(|o| *o == op).unwrap_or(0) % PALETTE.len()];
        RGBColor((c >> 16) as u8, (c >> 8) as u8, c as u8)
    };
    let pixel: Vec<(i32, i32)> = pts
        .iter()
        .map(|p| chart.backend_coord(&(p.2, p.3)))
        .collect();
    for ((r, mark, ..), &xy) in pts.iter().zip(&pixel) {
        draw_mark(&root, *mark, xy, color(&r.op))?;
    }
    // Method labels where they do not overlap one already written (tried at the mark and a few
    // rows below).
    let small = (FONT, 12).into_font();
    let mut taken: Vec<(i32, i32, i32, i32)> = Vec::new();
    for ((r, mark, ..), &(px, py)) in pts.iter().zip(&pixel) {
        if r.method == "-" || *mark == Mark::GpuEndToEnd {
            continue;
        }
        let (w, h) = root
            .estimate_text_size(&r.method, &TextStyle::from(small.clone()))
            .map_err(err)?;
        let (w, h) = (w as i32, h as i32);
        let x = px + 8;
        let free = (0..4).map(|k| py - h / 2 + (h + 1) * k).find(|&y| {
            taken
                .iter()
                .all(|&(a, b, c, d)| x + w < a || x > c || y + h < b || y > d)
        });
        if let Some(y) = free {
            taken.push((x, y, x + w, y + h));
            root.draw(&Text::new(
                r.method.clone(),
                (x, y),
                small.clone().color(&color(&r.op)),
            ))
            .map_err(err)?;
        }
    }

    // Legend: operators by colour, backends by mark.
    let text = (FONT, 15).into_font();
    let ink = RGBColor(30, 30, 30);
    let (lx, mut ly) = (10, 50);
    for op in &ops {
        legend
            .draw(&Rectangle::new(
                [(lx, ly), (lx + 12, ly + 12)],
                color(op).filled(),
            ))
            .map_err(err)?;
        for line in wrap(op) {
            legend
                .draw(&Text::new(line, (lx + 20, ly - 2), text.clone()))
                .map_err(err)?;
            ly += 18;
        }
        ly += 4;
    }
    ly += 14;
    let mut marks: Vec<Mark> = Vec::new();
    for (_, m, ..) in &pts {
        if !marks.contains(m) {
            marks.push(*m);
        }
    }
    for m in marks {
        draw_mark(&legend, m, (lx + 6, ly + 6), ink)?;
        legend
            .draw(&Text::new(m.label(), (lx + 20, ly - 2), text.clone()))
            .map_err(err)?;
        ly += 22;
    }
    ly += 14;
    for line in [
        "error 0 plotted at 1e-17",
        "GPU: device time filled,",
        "end to end hollow",
    ] {
        legend
            .draw(&Text::new(line, (lx, ly), small.clone()))
            .map_err(err)?;
        ly += 16;
    }

    // Caption: the provenance.
    let cap = (FONT, 13).into_font();
    let lines = [
        format!("commit {} · {}", prov.commit, prov.date),
        format!("device: {} · CPU: {}", prov.device, prov.cpu),
        format!("command: {}", prov.command),
    ];
    for (k, l) in lines.iter().enumerate() {
        caption
            .draw(&Text::new(
                l.clone(),
                (12, 6 + 18 * k as i32),
                cap.clone().color(&ink),
            ))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}
