//! The plots of `asg bench`, drawn with plotters; text in DejaVu Sans, bundled by the `dejavu`
//! crate and rendered through plotters' `ab_glyph` feature (no system fonts, nothing loaded at
//! run time). The caption is the run's provenance.
//!
//! - `bench.png` ([`plot`], [`replot`] from a saved `bench.csv`): small multiples, one log-log
//!   panel of median error against time per element per operator, the backend as the mark, the
//!   method as the colour (listed beside the panel), and the panel's accuracy–cost frontier (the
//!   points no other point beats in both) as a grey staircase.
//! - `shading-grid.png` ([`plot_labelled`]): one log-log plane, colour = the row's `op`.

use std::path::Path;

use anyhow::{anyhow, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

use super::harness::{Backend, Row};
use super::output::Provenance;
use super::timing::Throughput;

const W: u32 = 1200;
const H: u32 = 800;
/// Exact answers (error 0, e.g. the f64 eval against its own definition) sit on this floor.
const FLOOR: f64 = 1e-17;
pub(super) const FONT: &str = "sans-serif";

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

/// Registers the bundled DejaVu Sans as [`FONT`] (every plot's text).
pub(super) fn register_dejavu() -> Result<()> {
    register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| anyhow!("plot: the bundled DejaVu Sans does not load"))
}

pub(super) fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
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

/// One mark of a plot: a row's error at one of its times.
struct Pt {
    op: String,
    method: String,
    mark: Mark,
    /// Nanoseconds per element (best run).
    ns: f64,
    /// Median error (0 for an exact answer).
    err: f64,
}

/// The marks of `rows`: each row at its device time (else wall time), a GPU row also at its
/// wall time (end to end); rows without a finite error or time are left out.
fn points(rows: &[Row]) -> Vec<Pt> {
    let ns = |t: Option<Throughput>| {
        t.map(|t| 1e9 / t.best)
            .filter(|x| x.is_finite() && *x > 0.0)
    };
    let mut pts = Vec::new();
    for r in rows.iter().filter(|r| r.median_err.is_finite()) {
        let pt = |mark, ns| Pt {
            op: r.op.clone(),
            method: r.method.clone(),
            mark,
            ns,
            err: r.median_err.max(0.0),
        };
        if let Some(t) = ns(r.device.or(r.wall)) {
            pts.push(pt(Mark::Row(r.backend), t));
        }
        if r.backend == Backend::Gpu && r.device.is_some() {
            if let Some(t) = ns(r.wall) {
                pts.push(pt(Mark::GpuEndToEnd, t));
            }
        }
    }
    pts
}

/// Every backend, for reading a backend's name back.
const BACKENDS: [Backend; 5] = [
    Backend::CpuF64,
    Backend::CpuF32,
    Backend::Plain,
    Backend::CpuBulk,
    Backend::Gpu,
];

/// The provenance and rows of a `bench.csv` (as [`super::output::csv`] writes it).
fn read_csv(text: &str) -> Result<(Provenance, Vec<Row>)> {
    let field = |key: &str| {
        text.lines()
            .filter_map(|l| l.strip_prefix("# "))
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(": "))
            .unwrap_or("unknown")
            .to_string()
    };
    let prov = Provenance {
        commit: field("commit"),
        device: field("device"),
        cpu: field("cpu"),
        command: field("command"),
        date: field("date"),
        isa: Some(field("bulk isa")).filter(|i| i != "unknown"),
    };
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| anyhow!("no header line"))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| anyhow!("no column {name:?} in the header"))
    };
    let [op, method, backend, samples, failed, median, max, batch, wb, wm, db, dm, _] =
        super::output::CSV_HEADER.map(col);
    let (op, method, backend) = (op?, method?, backend?);
    let (samples, failed, median, max, batch) = (samples?, failed?, median?, max?, batch?);
    let (wb, wm, db, dm) = (wb?, wm?, db?, dm?);
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != header.len() {
            return Err(anyhow!(
                "row {}: {} cells, the header has {}",
                k + 1,
                cells.len(),
                header.len()
            ));
        }
        let num = |i: usize| {
            cells[i]
                .parse::<f64>()
                .map_err(|e| anyhow!("row {}: column {:?}: {e}", k + 1, header[i]))
        };
        let count = |i: usize| {
            cells[i]
                .parse::<usize>()
                .map_err(|e| anyhow!("row {}: column {:?}: {e}", k + 1, header[i]))
        };
        let rate = |b: usize, m: usize| -> Result<Option<Throughput>> {
            if cells[b].is_empty() {
                return Ok(None);
            }
            Ok(Some(Throughput {
                best: num(b)?,
                median: num(m)?,
            }))
        };
        rows.push(Row {
            op: cells[op].to_string(),
            method: cells[method].to_string(),
            backend: BACKENDS
                .into_iter()
                .find(|b| b.name() == cells[backend])
                .ok_or_else(|| anyhow!("row {}: unknown backend {:?}", k + 1, cells[backend]))?,
            samples: count(samples)?,
            failed: count(failed)?,
            median_err: num(median)?,
            max_err: num(max)?,
            batch: count(batch)?,
            wall: rate(wb, wm)?,
            device: rate(db, dm)?,
        });
    }
    Ok((prov, rows))
}

/// Redraws `bench.png` at `png` from a saved `bench.csv`, without measuring anything; the
/// caption keeps the provenance the CSV records.
pub fn replot(csv: &Path, png: &Path) -> Result<()> {
    let text =
        std::fs::read_to_string(csv).map_err(|e| anyhow!("cannot read {}: {e}", csv.display()))?;
    let (prov, rows) = read_csv(&text).map_err(|e| anyhow!("{}: {e}", csv.display()))?;
    plot(&rows, &prov, png)
}

/// Colours of the methods within a panel as `0xRRGGBB` (matplotlib's tab10): a panel has at
/// most 7 methods (the integral's six and its plain loop).
pub(super) const METHOD_COLOURS: [u32; 8] = [
    0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x17becf,
];

pub(super) fn rgb(c: u32) -> RGBColor {
    RGBColor((c >> 16) as u8, (c >> 8) as u8, c as u8)
}

/// Panels per row of `bench.png`, and one panel's size in pixels (plot and method list).
const COLS: usize = 4;
const PANEL_W: u32 = 470;
const PANEL_H: u32 = 330;
/// The method list on the right of each panel.
const LIST_W: u32 = 118;

/// The colour of the marks without a method name (an operator's only method, the plain loop).
const UNNAMED: RGBColor = RGBColor(40, 40, 40);

/// Log axis limits at whole decades around `values` (positive, finite), at least two decades
/// wide: a narrow range grows on the side nearer to the data, so the labels stay at decades.
pub(super) fn span(values: &[f64]) -> (f64, f64) {
    let lo = values.iter().copied().fold(f64::MAX, f64::min);
    let hi = values.iter().copied().fold(0.0, f64::max);
    let (mut a, mut b) = (lo.log10().floor(), hi.log10().ceil());
    if b <= a {
        b = a + 1.0;
    }
    while b - a < 2.0 {
        if lo.log10() - a < b - hi.log10() {
            a -= 1.0;
        } else {
            b += 1.0;
        }
    }
    (10f64.powf(a), 10f64.powf(b))
}

/// The points of `pts` that no other point beats in both time and error, by increasing time.
fn frontier(pts: &[&Pt]) -> Vec<(f64, f64)> {
    let mut by_time: Vec<(f64, f64)> = pts.iter().map(|p| (p.ns, p.err)).collect();
    by_time.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut front: Vec<(f64, f64)> = Vec::new();
    for p in by_time {
        if front.last().is_none_or(|l| p.1 < l.1) {
            front.push(p);
        }
    }
    front
}

/// A method's name in a panel's list: the operator's only method and the plain loop (its mark
/// says it) have none.
fn method_name(m: &str) -> Option<&str> {
    (m != "-" && m != "plain loop").then_some(m)
}

/// Writes `bench.png`: one log-log panel per operator (median error against ns per element),
/// mark = backend, colour = method, the panel's accuracy–cost frontier as a grey staircase, a
/// legend of the marks, the run's provenance as the caption.
pub fn plot(rows: &[Row], prov: &Provenance, path: &Path) -> Result<()> {
    register_dejavu()?;
    let pts = points(rows);
    let mut ops: Vec<&str> = Vec::new();
    for p in &pts {
        if !ops.contains(&p.op.as_str()) {
            ops.push(&p.op);
        }
    }
    // The mark legend takes the cell after the last panel.
    let grid_rows = (ops.len() + 1).div_ceil(COLS);
    let (w, h) = (PANEL_W * COLS as u32, 56 + PANEL_H * grid_rows as u32 + 70);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let ink = RGBColor(30, 30, 30);
    let (title, rest) = root.split_vertically(56);
    let (grid, caption) = rest.split_vertically(PANEL_H * grid_rows as u32);
    title
        .draw(&Text::new(
            "asg bench: median error against the f64 reference vs ns per element (best run), per operator",
            (14, 16),
            (FONT, 22).into_font().color(&ink),
        ))
        .map_err(err)?;
    let cells = grid.split_evenly((grid_rows, COLS));
    let small = (FONT, 15).into_font();
    for (op, cell) in ops.iter().zip(&cells) {
        let mine: Vec<&Pt> = pts.iter().filter(|p| p.op == *op).collect();
        panel(cell, op, &mine)?;
    }

    // Legend: the marks, then how to read a panel.
    let legend = &cells[ops.len()];
    let text = (FONT, 17).into_font();
    let (lx, mut ly) = (24, 20);
    let mut marks: Vec<Mark> = Vec::new();
    for p in &pts {
        if !marks.contains(&p.mark) {
            marks.push(p.mark);
        }
    }
    for m in marks {
        draw_mark(legend, m, (lx + 6, ly + 8), ink)?;
        legend
            .draw(&Text::new(m.label(), (lx + 22, ly), text.clone()))
            .map_err(err)?;
        ly += 24;
    }
    ly += 8;
    legend
        .draw(&PathElement::new(
            vec![(lx - 2, ly + 8), (lx + 14, ly + 8)],
            RGBColor(120, 120, 120).stroke_width(2),
        ))
        .map_err(err)?;
    legend
        .draw(&Text::new(
            "frontier: nothing is both",
            (lx + 22, ly),
            text.clone(),
        ))
        .map_err(err)?;
    ly += 19;
    legend
        .draw(&Text::new(
            "faster and more accurate",
            (lx + 22, ly),
            text.clone(),
        ))
        .map_err(err)?;
    ly += 28;
    for line in [
        "x: ns per element, best run",
        "y: median error against the f64 reference",
        "colour: the method, listed right of each panel",
        "(black: the operator's only method, the plain loop)",
        "error 0 (f64 against its own definition) is",
        "drawn on the bottom axis",
    ] {
        legend
            .draw(&Text::new(line, (lx, ly), small.clone()))
            .map_err(err)?;
        ly += 20;
    }
    draw_caption(&caption, prov)?;
    root.present().map_err(err)?;
    Ok(())
}

/// One operator's panel: its log-log chart on the left, its methods' colours on the right.
fn panel(cell: &DrawingArea<BitMapBackend<'_>, Shift>, op: &str, pts: &[&Pt]) -> Result<()> {
    let (left, list) = cell.split_horizontally(PANEL_W - LIST_W);
    let nonzero: Vec<f64> = pts.iter().map(|p| p.err).filter(|e| *e > 0.0).collect();
    let (mut y0, y1) = if nonzero.is_empty() {
        (1e-8, 1.0)
    } else {
        span(&nonzero)
    };
    if pts.iter().any(|p| p.err == 0.0) {
        y0 /= 10.0;
    }
    let (x0, x1) = span(&pts.iter().map(|p| p.ns).collect::<Vec<_>>());
    let mut chart = ChartBuilder::on(&left)
        .caption(op, (FONT, 19))
        .margin(8)
        .margin_top(4)
        .x_label_area_size(28)
        .y_label_area_size(52)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .x_labels(4)
        .y_labels(6)
        .label_style((FONT, 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    let on_chart = |p: &Pt| (p.ns, if p.err > 0.0 { p.err } else { y0 });
    // The frontier: right from each frontier point at its error, then down to the next one's.
    let front: Vec<(f64, f64)> = frontier(pts)
        .into_iter()
        .map(|(t, e)| (t, if e > 0.0 { e } else { y0 }))
        .collect();
    let mut stairs = Vec::new();
    for (k, &(t, e)) in front.iter().enumerate() {
        stairs.push((t, e));
        stairs.push((front.get(k + 1).map_or(x1, |n| n.0), e));
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            stairs,
            RGBColor(150, 150, 150).stroke_width(2),
        )))
        .map_err(err)?;
    let mut methods: Vec<&str> = Vec::new();
    for p in pts {
        if let Some(m) = method_name(&p.method) {
            if !methods.contains(&m) {
                methods.push(m);
            }
        }
    }
    let colour = |m: &str| {
        method_name(m)
            .and_then(|m| methods.iter().position(|x| *x == m))
            .map_or(UNNAMED, |k| rgb(METHOD_COLOURS[k % METHOD_COLOURS.len()]))
    };
    for p in pts {
        let xy = chart.backend_coord(&on_chart(p));
        // Marks are drawn in the bitmap's coordinates: translate into the cell's.
        let (cx, cy) = cell.get_base_pixel();
        draw_mark(cell, p.mark, (xy.0 - cx, xy.1 - cy), colour(&p.method))?;
    }
    let small = (FONT, 15).into_font();
    for (k, m) in methods.iter().enumerate() {
        let y = 36 + 22 * k as i32;
        list.draw(&Rectangle::new(
            [(4, y + 1), (16, y + 13)],
            colour(m).filled(),
        ))
        .map_err(err)?;
        list.draw(&Text::new(m.to_string(), (20, y - 1), small.clone()))
            .map_err(err)?;
    }
    Ok(())
}

/// The provenance, three lines, into `area`.
pub(super) fn draw_caption(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    prov: &Provenance,
) -> Result<()> {
    let cap = (FONT, 13).into_font();
    let ink = RGBColor(30, 30, 30);
    let lines = [
        format!("commit {} · {}", prov.commit, prov.date),
        format!("device: {} · CPU: {}", prov.device, prov.cpu),
        format!("command: {}", prov.command),
    ];
    for (k, l) in lines.iter().enumerate() {
        area.draw(&Text::new(
            l.clone(),
            (12, 6 + 18 * k as i32),
            cap.clone().color(&ink),
        ))
        .map_err(err)?;
    }
    Ok(())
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

/// One log-log plane of each row's `median_err` against its time per element, colour = `op`,
/// mark = backend, labelled with `method` (`shading-grid.png`).
pub fn plot_labelled(rows: &[Row], prov: &Provenance, path: &Path, labels: &Labels) -> Result<()> {
    register_dejavu()?;
    let mut pts = points(rows);
    for p in &mut pts {
        p.err = p.err.max(FLOOR);
    }
    let decade = |v: f64, up: bool| {
        let l = v.log10();
        10f64.powf(if up { l.ceil() } else { l.floor() })
    };
    let (mut x0, mut x1, mut y0, mut y1) = (1.0, 1e3, 1e-8, 1.0);
    if !pts.is_empty() {
        x0 = decade(pts.iter().map(|p| p.ns).fold(f64::MAX, f64::min), false);
        x1 = decade(pts.iter().map(|p| p.ns).fold(0.0, f64::max), true).max(x0 * 10.0);
        y0 = decade(pts.iter().map(|p| p.err).fold(f64::MAX, f64::min), false);
        y1 = decade(pts.iter().map(|p| p.err).fold(0.0, f64::max), true).max(y0 * 10.0);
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
    for p in &pts {
        if !ops.contains(&p.op.as_str()) {
            ops.push(&p.op);
        }
    }
    let color =
        |op: &str| rgb(PALETTE[ops.iter().position(|o| *o == op).unwrap_or(0) % PALETTE.len()]);
    let pixel: Vec<(i32, i32)> = pts
        .iter()
        .map(|p| chart.backend_coord(&(p.ns, p.err)))
        .collect();
    for (p, &xy) in pts.iter().zip(&pixel) {
        draw_mark(&root, p.mark, xy, color(&p.op))?;
    }
    // Method labels where they do not overlap one already written (tried at the mark and a few
    // rows below).
    let small = (FONT, 12).into_font();
    let mut taken: Vec<(i32, i32, i32, i32)> = Vec::new();
    for (r, &(px, py)) in pts.iter().zip(&pixel) {
        if r.method == "-" || r.mark == Mark::GpuEndToEnd {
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
    for p in &pts {
        if !marks.contains(&p.mark) {
            marks.push(p.mark);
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

    draw_caption(&caption, prov)?;
    root.present().map_err(err)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(ns: f64, err: f64) -> Pt {
        Pt {
            op: "op".into(),
            method: "-".into(),
            mark: Mark::Row(Backend::CpuF32),
            ns,
            err,
        }
    }

    #[test]
    fn the_frontier_keeps_only_the_points_nothing_beats_in_both() {
        let pts = [
            pt(10.0, 1e-3),
            pt(1.0, 1e-2),
            pt(5.0, 1e-2),
            pt(100.0, 1e-6),
            pt(50.0, 1e-3),
            pt(20.0, 0.0),
        ];
        let refs: Vec<&Pt> = pts.iter().collect();
        assert_eq!(
            frontier(&refs),
            vec![(1.0, 1e-2), (10.0, 1e-3), (20.0, 0.0)]
        );
    }

    #[test]
    fn spans_are_whole_decades_at_least_two_wide() {
        let decades = |v: &[f64]| {
            let (a, b) = span(v);
            (a.log10(), b.log10())
        };
        let near =
            |(a, b): (f64, f64), (x, y): (f64, f64)| (a - x).abs() < 1e-12 && (b - y).abs() < 1e-12;
        // One decade of data near its top grows upwards, near its bottom downwards.
        assert!(near(decades(&[120.0, 940.0]), (2.0, 4.0)));
        assert!(near(decades(&[0.13, 0.14]), (-2.0, 0.0)));
        assert!(near(decades(&[2.0, 3000.0]), (0.0, 4.0)));
        assert!(near(decades(&[10.0]), (0.0, 2.0)));
    }

    #[test]
    fn a_saved_csv_reads_back_as_its_rows_and_provenance() {
        let prov = Provenance {
            commit: "abc".into(),
            device: "dev".into(),
            cpu: "cpu".into(),
            command: "asg bench --quick".into(),
            date: "2026-01-01T00:00:00Z".into(),
            isa: Some("avx2+fma (best this CPU has)".into()),
        };
        let row = |backend, device| Row {
            op: "integral 1048576 lobes".into(),
            method: "exact".into(),
            backend,
            samples: 48,
            failed: 1,
            median_err: 4.5e-8,
            max_err: 8.0e-6,
            batch: 32768,
            wall: Some(Throughput {
                best: 1.25e7,
                median: 1.0e7,
            }),
            device,
        };
        let rows = [
            row(Backend::CpuF32, None),
            row(
                Backend::Gpu,
                Some(Throughput {
                    best: 2.0e7,
                    median: 1.5e7,
                }),
            ),
        ];
        let (p, back) = read_csv(&super::super::output::csv(&prov, &rows)).unwrap();
        assert_eq!(p.fields(), prov.fields());
        assert_eq!(back.len(), 2);
        for (a, b) in rows.iter().zip(&back) {
            assert_eq!((&a.op, &a.method, a.backend), (&b.op, &b.method, b.backend));
            assert_eq!(
                (a.samples, a.failed, a.batch),
                (b.samples, b.failed, b.batch)
            );
            assert_eq!((a.median_err, a.max_err), (b.median_err, b.max_err));
            assert_eq!(
                a.wall.map(|t| (t.best, t.median)),
                b.wall.map(|t| (t.best, t.median))
            );
            assert_eq!(
                a.device.map(|t| (t.best, t.median)),
                b.device.map(|t| (t.best, t.median))
            );
        }
        assert!(
            read_csv("op,method\nx,y\n").is_err(),
            "missing columns are an error"
        );
    }
}
