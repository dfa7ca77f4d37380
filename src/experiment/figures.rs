//! Figures drawn from stored results only (summary.parquet, per-job series and snapshots):
//! time histories with reference data, convergence (metric vs s, log–log), error vs CPU
//! time (log–log) and particle snapshots coloured by pressure. PNG and SVG, DejaVu Sans
//! embedded, so no system font library is needed. Imports plotters and the store.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, Context, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use serde_yaml::{Mapping, Value};

use super::registry;
use super::spec::{CrossingAxis, FigureSpec};
use super::store::{self, JobRecord};
use crate::cases::error_measures::pressure_error;
use crate::core::probes::Series;

/// Register the embedded font once.
fn ensure_font() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| ())
            .expect("the embedded DejaVu Sans font loads");
    });
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
];

/// How a curve is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Solid line.
    Line,
    /// Markers only (reference data).
    Markers,
    /// Line with markers.
    LineMarkers,
}

/// One curve of a line plot.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
    /// Vertical bars (x, low, high) drawn in the curve's colour (the spread over seeds).
    pub bars: Vec<(f64, f64, f64)>,
}

/// A line plot.
#[derive(Debug, Clone)]
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x axis label with units.
    pub x_label: String,
    /// y axis label with units.
    pub y_label: String,
    /// Logarithmic x.
    pub log_x: bool,
    /// Logarithmic y.
    pub log_y: bool,
    /// Curves.
    pub curves: Vec<Curve>,
    /// y axis limits (None: the range of every point); lines are clipped to them.
    pub y_range: Option<[f64; 2]>,
}

/// Axis tick text with at most three significant digits (scientific outside 1e-3..1e5).
fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        let s = format!("{v:.1e}");
        return s.replace(".0e", "e");
    }
    let digits = (2 - a.log10().floor() as i32).max(0) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Ticks of a log axis over [lo, hi]: the powers of ten inside, with 2× and 5× between them when the axis
/// spans fewer than four decades, and every integer multiple when it spans less than one, so that a
/// narrow log axis (a sweep over M within one decade of s) still has labelled ticks. Plotters' own
/// key points on a log axis are the powers of ten only.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return Vec::new();
    }
    let decades = (hi / lo).log10();
    let mults: &[f64] = if decades < 1.0 {
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    } else if decades < 4.0 {
        &[1.0, 2.0, 5.0]
    } else {
        &[1.0]
    };
    let (k0, k1) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mut out = Vec::new();
    for k in k0..=k1 {
        for &m in mults {
            // m·10^k formatted and parsed back, so that 3·10^−3 is the double nearest 0.003
            let v: f64 = format!("{m}e{k}").parse().expect("a number");
            if v >= lo && v <= hi {
                out.push(v);
            }
        }
    }
    out
}

/// A linear axis' tick that is zero up to rounding (e.g. −1.1e−16 from stepping across 0) as 0.
fn snap_zero(v: f64, span: f64, log: bool) -> f64 {
    if !log && v.abs() < 1e-9 * span.abs() {
        0.0
    } else {
        v
    }
}

fn range(values: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values {
        if v.is_finite() && (!log || v > 0.0) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return None;
    }
    if log {
        if hi / lo < 1.5 {
            return Some((lo / 1.5, hi * 1.5));
        }
        return Some((lo / 1.2, hi * 1.2));
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 * lo.abs().max(1e-12) };
    Some((lo - pad, hi + pad))
}

fn draw_line_plot<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &LinePlot) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing failed: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    let xs = plot.curves.iter().flat_map(|c| c.points.iter().map(|p| p.0));
    let ys = plot
        .curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.1).chain(c.bars.iter().flat_map(|b| [b.1, b.2])));
    let (x0, x1) = range(xs, plot.log_x).unwrap_or((0.0, 1.0));
    let (y0, y1) = match plot.y_range {
        Some([lo, hi]) => (lo, hi),
        None => range(ys, plot.log_y).unwrap_or((0.0, 1.0)),
    };
    let mut builder = ChartBuilder::on(root);
    builder.caption(&plot.title, ("sans-serif", 22)).margin(14).x_label_area_size(50).y_label_area_size(80);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(plot.x_label.as_str())
                .y_desc(plot.y_label.as_str())
                .x_labels(8)
                .y_labels(8)
                .x_label_formatter(&|v| tick(snap_zero(*v, x1 - x0, plot.log_x)))
                .y_label_formatter(&|v| tick(snap_zero(*v, y1 - y0, plot.log_y)))
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .map_err(err)?;
            for (k, c) in plot.curves.iter().enumerate() {
                let color = PALETTE[k % PALETTE.len()];
                let pts: Vec<(f64, f64)> = c
                    .points
                    .iter()
                    .copied()
                    .filter(|p| {
                        p.0.is_finite()
                            && p.1.is_finite()
                            && (!plot.log_x || p.0 > 0.0)
                            && (!plot.log_y || p.1 > 0.0)
                    })
                    .collect();
                let style = ShapeStyle::from(&color).stroke_width(2);
                for &(x, lo, hi) in &c.bars {
                    let ok = x.is_finite()
                        && lo.is_finite()
                        && hi.is_finite()
                        && (!plot.log_x || x > 0.0)
                        && (!plot.log_y || lo > 0.0);
                    if ok {
                        chart
                            .draw_series(std::iter::once(PathElement::new(vec![(x, lo), (x, hi)], style)))
                            .map_err(err)?;
                    }
                }
                match c.style {
                    Style::Line => {
                        chart
                            .draw_series(LineSeries::new(pts, style))
                            .map_err(err)?
                            .label(c.label.as_str())
                            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                    }
                    Style::Markers => {
                        chart
                            .draw_series(
                                pts.iter()
                                    .map(|&p| Circle::new(p, 4, ShapeStyle::from(&color).stroke_width(2))),
                            )
                            .map_err(err)?
                            .label(c.label.as_str())
                            .legend(move |(x, y)| {
                                Circle::new((x + 10, y), 4, ShapeStyle::from(&color).stroke_width(2))
                            });
                    }
                    Style::LineMarkers => {
                        chart.draw_series(LineSeries::new(pts.clone(), style)).map_err(err)?;
                        chart
                            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))
                            .map_err(err)?
                            .label(c.label.as_str())
                            .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
                    }
                }
            }
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 14))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(err)?;
        }};
    }
    let (lx, ly) = (
        (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
        (y0..y1).log_scale().with_key_points(log_ticks(y0, y1)),
    );
    match (plot.log_x, plot.log_y) {
        (false, false) => body!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?),
        (true, false) => body!(builder.build_cartesian_2d(lx, y0..y1).map_err(err)?),
        (false, true) => body!(builder.build_cartesian_2d(x0..x1, ly).map_err(err)?),
        (true, true) => body!(builder.build_cartesian_2d(lx, ly).map_err(err)?),
    }
    root.present().map_err(err)?;
    Ok(())
}

/// A particle scatter panel.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title.
    pub label: String,
    /// (x, y, value) per particle; value None draws a wall particle in grey.
    pub points: Vec<(f64, f64, Option<f64>)>,
}

/// Particle snapshots, one panel per job, coloured by a shared value range.
#[derive(Debug, Clone)]
pub struct ScatterPlot {
    /// Title.
    pub title: String,
    /// What the colour means, with units.
    pub value_label: String,
    /// Panels.
    pub panels: Vec<Panel>,
}

/// Perceptually ordered colour map (viridis, 5 anchors, linear in between).
fn viridis(t: f64) -> RGBColor {
    const A: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * 4.0;
    let k = (t.floor() as usize).min(3);
    let f = t - k as f64;
    let (a, b) = (A[k], A[k + 1]);
    RGBColor((a.0 + f * (b.0 - a.0)) as u8, (a.1 + f * (b.1 - a.1)) as u8, (a.2 + f * (b.2 - a.2)) as u8)
}

fn draw_scatter<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &ScatterPlot) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing failed: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    // colour range: the 2nd to 98th percentile, so that a few noisy particles do not wash out
    // the field (WCSPH pressure spikes at walls)
    let mut values: Vec<f64> = plot
        .panels
        .iter()
        .flat_map(|p| p.points.iter().filter_map(|q| q.2))
        .filter(|v| v.is_finite())
        .collect();
    values.sort_by(f64::total_cmp);
    let (vmin, vmax) = if values.is_empty() {
        (0.0, 1.0)
    } else {
        let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
        let (a, b) = (at(0.02), at(0.98));
        if b > a {
            (a, b)
        } else {
            (a - 0.5, a + 0.5)
        }
    };
    let titled = root.titled(&plot.title, ("sans-serif", 22)).map_err(err)?;
    let (main, bar) = titled.split_horizontally(titled.dim_in_pixel().0 as i32 - 110);
    let n = plot.panels.len().max(1);
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let areas = main.split_evenly((rows, cols));
    for (panel, area) in plot.panels.iter().zip(areas.iter()) {
        let xs = panel.points.iter().map(|p| p.0);
        let ys = panel.points.iter().map(|p| p.1);
        let (mut x0, mut x1) = range(xs, false).unwrap_or((0.0, 1.0));
        let (mut y0, mut y1) = range(ys, false).unwrap_or((0.0, 1.0));
        // equal scales on both axes: widen the shorter range to the panel's aspect
        let (w, hpx) = area.dim_in_pixel();
        let aspect = (w.saturating_sub(60).max(1)) as f64 / (hpx.saturating_sub(50).max(1)) as f64;
        if (x1 - x0) / (y1 - y0) < aspect {
            let c = 0.5 * (x0 + x1);
            let half = 0.5 * (y1 - y0) * aspect;
            (x0, x1) = (c - half, c + half);
        } else {
            let c = 0.5 * (y0 + y1);
            let half = 0.5 * (x1 - x0) / aspect;
            (y0, y1) = (c - half, c + half);
        }
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.label, ("sans-serif", 15))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(err)?;
        chart
            .draw_series(panel.points.iter().map(|&(x, y, v)| {
                let c = match v {
                    Some(v) => viridis((v - vmin) / (vmax - vmin).max(1e-300)).filled(),
                    None => RGBColor(150, 150, 150).filled(),
                };
                Circle::new((x, y), 2, c)
            }))
            .map_err(err)?;
    }
    // colour bar
    let (bw, bh) = bar.dim_in_pixel();
    let top = 40i32;
    let bottom = bh as i32 - 60;
    for k in 0..(bottom - top) {
        let t = 1.0 - k as f64 / (bottom - top) as f64;
        bar.draw(&Rectangle::new([(15, top + k), (40, top + k + 1)], viridis(t).filled())).map_err(err)?;
    }
    let font = ("sans-serif", 13).into_font();
    bar.draw(&Text::new(format!("{vmax:.3}"), (44, top - 6), font.clone())).map_err(err)?;
    bar.draw(&Text::new(format!("{vmin:.3}"), (44, bottom - 6), font.clone())).map_err(err)?;
    bar.draw(&Text::new(plot.value_label.clone(), (5, bottom + 15), font)).map_err(err)?;
    let _ = bw;
    root.present().map_err(err)?;
    Ok(())
}

enum Figure {
    Lines(LinePlot),
    Scatter(ScatterPlot),
    Bars(BarPlot),
    /// Markdown and CSV text of a table.
    Table {
        markdown: String,
        csv: String,
        rows: usize,
    },
}

/// Where a metric falls to a level as the particle count grows (one method's row of a
/// `level_crossing` table).
#[derive(Debug, Clone, PartialEq)]
pub enum Crossing {
    /// Interpolated between the particle counts `m` (last above the level) and `m_next` (first at
    /// or below it): log10 x there.
    Between {
        /// Particle count before the crossing.
        m: usize,
        /// Particle count after it.
        m_next: usize,
        /// Interpolated log10 x.
        log10_x: f64,
    },
    /// Already at or below the level at the smallest particle count `m`: x is bounded by its value.
    AtFirst {
        /// The smallest particle count.
        m: usize,
        /// log10 x there.
        log10_x: f64,
    },
    /// Never at or below the level; the smallest log10 metric reached.
    NotReached {
        /// Smallest log10 metric over the points.
        min_log10_metric: f64,
    },
    /// No usable point.
    NoData,
}

/// The first crossing of `log10_level` by a metric, walking `points` = (M, x, metric) in
/// increasing M (ties and non-positive values are the caller's business: points with metric
/// ≤ 0, x ≤ 0 or non-finite values are skipped). Between the last M above the level and the first
/// at or below it, log10 x is interpolated linearly in log10 metric.
pub fn level_crossing(points: &[(usize, f64, f64)], log10_level: f64) -> Crossing {
    let mut pts: Vec<(usize, f64, f64)> = points
        .iter()
        .copied()
        .filter(|p| p.1.is_finite() && p.2.is_finite() && p.1 > 0.0 && p.2 > 0.0)
        .map(|(m, x, e)| (m, x.log10(), e.log10()))
        .collect();
    pts.sort_by_key(|p| p.0);
    let Some(first) = pts.first() else { return Crossing::NoData };
    if first.2 <= log10_level {
        return Crossing::AtFirst { m: first.0, log10_x: first.1 };
    }
    for w in pts.windows(2) {
        let ((m0, x0, e0), (m1, x1, e1)) = (w[0], w[1]);
        if e1 <= log10_level {
            let f = (log10_level - e0) / (e1 - e0);
            return Crossing::Between { m: m0, m_next: m1, log10_x: x0 + f * (x1 - x0) };
        }
    }
    Crossing::NotReached { min_log10_metric: pts.iter().map(|p| p.2).fold(f64::INFINITY, f64::min) }
}

/// Points sorted by x, as one curve.
fn sorted_curve(label: &str, mut pts: Vec<(f64, f64)>) -> Option<Curve> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    (!pts.is_empty()).then(|| Curve {
        label: label.into(),
        points: pts,
        style: Style::LineMarkers,
        bars: Vec::new(),
    })
}

/// Points with equal x averaged (the spread over seeds as min–max bars), sorted by x.
fn averaged_curve(label: &str, mut pts: Vec<(f64, f64)>) -> Option<Curve> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut points = Vec::new();
    let mut bars = Vec::new();
    let mut k = 0;
    while k < pts.len() {
        let x = pts[k].0;
        let group: Vec<f64> = pts[k..]
            .iter()
            .take_while(|p| (p.0 - x).abs() <= 1e-12 * x.abs().max(1e-300))
            .map(|p| p.1)
            .collect();
        k += group.len();
        let mean = group.iter().sum::<f64>() / group.len() as f64;
        points.push((x, mean));
        if group.len() > 1 {
            bars.push((x, group[0], group[group.len() - 1]));
        }
    }
    (!points.is_empty()).then(|| Curve { label: label.into(), points, style: Style::LineMarkers, bars })
}

/// Grouped bars: for each set (method) the per-job bin counts.
#[derive(Debug, Clone)]
pub struct BarPlot {
    /// Title.
    pub title: String,
    /// x label.
    pub x_label: String,
    /// y label.
    pub y_label: String,
    /// Bin width.
    pub bin_width: f64,
    /// (label, counts per job per bin).
    pub sets: Vec<(String, Vec<Vec<f64>>)>,
}

fn draw_bars<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, plot: &BarPlot) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("drawing failed: {e:?}");
    root.fill(&WHITE).map_err(err)?;
    let bins = plot.sets.iter().map(|s| s.1.first().map_or(0, |c| c.len())).max().unwrap_or(0);
    let ymax = plot.sets.iter().flat_map(|s| s.1.iter().flatten().copied()).fold(1.0, f64::max) * 1.08;
    let x1 = bins as f64 * plot.bin_width;
    let mut chart = ChartBuilder::on(root)
        .caption(&plot.title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..x1, 0.0..ymax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(plot.x_label.as_str())
        .y_desc(plot.y_label.as_str())
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    let nsets = plot.sets.len().max(1) as f64;
    let width = plot.bin_width * 0.8 / nsets;
    for (k, (label, jobs)) in plot.sets.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        let mut rects = Vec::new();
        let mut whiskers = Vec::new();
        for b in 0..bins {
            let vals: Vec<f64> = jobs.iter().map(|c| c[b]).collect();
            let mean = vals.iter().sum::<f64>() / vals.len() as f64;
            let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let x0 = b as f64 * plot.bin_width + 0.1 * plot.bin_width + k as f64 * width;
            rects.push(Rectangle::new([(x0, 0.0), (x0 + width, mean)], color.filled()));
            if jobs.len() > 1 {
                let xm = x0 + 0.5 * width;
                whiskers.push(PathElement::new(vec![(xm, lo), (xm, hi)], BLACK.stroke_width(1)));
            }
        }
        chart
            .draw_series(rects)
            .map_err(err)?
            .label(format!("{label} ({} jobs)", jobs.len()))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled()));
        chart.draw_series(whiskers).map_err(err)?;
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

fn save(fig: &Figure, stem: &Path) -> Result<Vec<PathBuf>> {
    if let Figure::Table { markdown, csv, .. } = fig {
        let md = PathBuf::from(format!("{}.md", stem.display()));
        let cs = PathBuf::from(format!("{}.csv", stem.display()));
        std::fs::write(&md, markdown).with_context(|| format!("cannot write {}", md.display()))?;
        std::fs::write(&cs, csv).with_context(|| format!("cannot write {}", cs.display()))?;
        return Ok(vec![md, cs]);
    }
    ensure_font();
    let png = PathBuf::from(format!("{}.png", stem.display()));
    let svg = PathBuf::from(format!("{}.svg", stem.display()));
    let size = match fig {
        Figure::Lines(_) | Figure::Bars(_) | Figure::Table { .. } => (900, 600),
        Figure::Scatter(p) => {
            let n = p.panels.len().max(1);
            let cols = (n as f64).sqrt().ceil() as u32;
            let rows = (n as u32).div_ceil(cols);
            (560 * cols + 110, 420 * rows + 40)
        }
    };
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        match fig {
            Figure::Lines(p) => draw_line_plot(&root, p)?,
            Figure::Scatter(p) => draw_scatter(&root, p)?,
            Figure::Bars(p) => draw_bars(&root, p)?,
            Figure::Table { .. } => unreachable!("tables are written above"),
        }
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        match fig {
            Figure::Lines(p) => draw_line_plot(&root, p)?,
            Figure::Scatter(p) => draw_scatter(&root, p)?,
            Figure::Bars(p) => draw_bars(&root, p)?,
            Figure::Table { .. } => unreachable!("tables are written above"),
        }
    }
    Ok(vec![png, svg])
}

/// Human label of a probe or metric column, with its scaling.
pub fn describe(column: &str) -> String {
    match column {
        "x_front_over_l" => "surge front X_f / L".into(),
        "y_top_over_h" => "column height Y_t / H".into(),
        "front_error_martin_moyce" => "mean relative front error vs Martin & Moyce".into(),
        "e_ave" => "average relative error E_r,ave".into(),
        "e_max" => "maximum relative error E_r,max".into(),
        "e_rms" => "RMS relative error".into(),
        "error" => "relative error |∇²f_c − ∇²f_a| / (80π²)".into(),
        "k" => "disorder k".into(),
        "cells" => "cells per side n (s = 1/n)".into(),
        "eta_over_d" => "left-wall elevation η / d".into(),
        "eta_analytic_over_d" => "linear-theory left-wall elevation η_a / d".into(),
        "eta_quarter_over_d" => "elevation η / d at the quarter column".into(),
        "e_r_eta_quarter" => "elevation error at the quarter column".into(),
        "e_r_eta" => "elevation error E_rη (mean |η − η_a| / d)".into(),
        "runup_left_over_d" => "left-wall run-up / d".into(),
        c if c.starts_with("p_left_") => format!("{} / (ρ g d)", c.replace('_', " ")),
        c if c.starts_with('p') && c.len() <= 3 => format!("{c} / (ρ g H)"),
        c => c.replace('_', " "),
    }
}

/// A job's parameter value by key: method, dt, particles, or a case or method parameter.
fn param<'a>(r: &'a JobRecord, key: &str) -> Option<Value> {
    match key {
        "method" => Some(Value::from(r.method.clone())),
        "dt" | "dt_tilde" => Some(Value::from(r.dt_tilde)),
        "particles" | "M" => Some(Value::from(r.fluid_particles as u64)),
        _ => r.case_params.get(key).or_else(|| r.method_params.get(key)).cloned(),
    }
}

fn value_text(v: &Value) -> String {
    match v {
        Value::String(s) => s.clone(),
        Value::Number(n) => n.to_string(),
        Value::Bool(b) => b.to_string(),
        other => serde_json::to_string(other).unwrap_or_default(),
    }
}

fn matches(r: &JobRecord, filter: &Mapping) -> bool {
    filter.iter().all(|(k, want)| {
        let key = k.as_str().unwrap_or("");
        match (param(r, key), want) {
            (Some(got), Value::Sequence(options)) => options.iter().any(|w| same(&got, w)),
            (Some(got), w) => same(&got, w),
            (None, _) => false,
        }
    })
}

fn same(a: &Value, b: &Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
        _ => value_text(a) == value_text(b),
    }
}

fn job_label(r: &JobRecord) -> String {
    let mut s = format!("{} M={}", r.method, r.fluid_particles);
    for (k, v) in &r.axis_values {
        if k != "particles" {
            s.push_str(&format!(" {k}={}", value_text(v)));
        }
    }
    s
}

/// Cut each failed run's curve where its final departure from the y range of the other curves and the
/// references (widened by that range's height on each side) begins, so that the last steps of a
/// divergence do not squash the figure. A departure is final unless the curve comes back and stays in
/// the range for at least `max(10, 1 %)` of its points in a row: a spike in mid-run (an impact) after
/// which the run goes on is kept. With only failed runs and no reference, nothing is cut.
fn cut_where_failed_runs_leave_the_range(curves: &mut [Curve], failed: &[bool], references: &[Curve]) {
    let ys = curves
        .iter()
        .zip(failed)
        .filter(|(_, &f)| !f)
        .map(|(c, _)| c)
        .chain(references)
        .flat_map(|c| c.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    if !(lo <= hi) {
        return;
    }
    let span = (hi - lo).max(1e-12 * hi.abs().max(lo.abs()).max(1e-300));
    let (lo, hi) = (lo - span, hi + span);
    for (c, _) in curves.iter_mut().zip(failed).filter(|(_, &f)| f) {
        let back_for = (c.points.len() / 100).max(10);
        // first point of the current departure, and how many points in a row are back inside since
        let (mut departure, mut back) = (None, 0);
        for (k, p) in c.points.iter().enumerate() {
            if p.1 >= lo && p.1 <= hi {
                back += 1;
                if back >= back_for {
                    departure = None;
                }
            } else {
                departure.get_or_insert(k);
                back = 0;
            }
        }
        if let Some(k) = departure {
            c.points.truncate(k);
        }
    }
}

/// Render every figure of an experiment from the results directory `out`; returns the files.
pub fn render_all(figures: &[FigureSpec], records: &[JobRecord], out: &Path) -> Result<Vec<PathBuf>> {
    let dir = out.join("figures");
    std::fs::create_dir_all(&dir)?;
    let ok: Vec<&JobRecord> = records.iter().filter(|r| r.status == "ok").collect();
    let mut files = Vec::new();
    for (k, spec) in figures.iter().enumerate() {
        let (fig, stem) = match spec {
            FigureSpec::TimeHistory { probe, group_by, filter, name, y_range } => {
                let mut curves = Vec::new();
                let mut failed_curve = Vec::new();
                let mut references = Vec::new();
                let mut overlays_done = false;
                // failed jobs too, up to their failure: a run that diverged at t~ = 5 is a result of a
                // time-history figure (labelled so), cut where its final departure from the others' range
                // begins
                let mut sel: Vec<&JobRecord> = records
                    .iter()
                    .filter(|r| {
                        matches(r, filter)
                            && (r.status == "ok"
                                || store::job_dir(out, &r.id).join("series.parquet").exists())
                    })
                    .collect();
                sel.sort_by_key(|r| r.index);
                for r in &sel {
                    let series = store::read_series(&store::job_dir(out, &r.id))
                        .with_context(|| format!("figure {k}: job {}", r.id))?;
                    let Some(col) = series.column(probe) else { continue };
                    let mut label = match group_by {
                        Some(g) => {
                            format!("{g} = {}", param(r, g).map(|v| value_text(&v)).unwrap_or_default())
                        }
                        None => job_label(r),
                    };
                    let failed = r.status != "ok";
                    if failed {
                        let t = series.t_tilde.last().copied().unwrap_or(0.0);
                        label.push_str(&format!(" (failed at t~ = {})", tick(t)));
                    }
                    failed_curve.push(failed);
                    curves.push(Curve {
                        label,
                        points: series.t_tilde.iter().copied().zip(col.iter().copied()).collect(),
                        style: Style::Line,
                        bars: Vec::new(),
                    });
                    if !overlays_done {
                        if let Ok(case) = registry::make_case(&r.case, &r.case_params) {
                            for o in case.overlays().into_iter().filter(|o| &o.probe == probe) {
                                references.push(Curve {
                                    label: o.label,
                                    points: o.points,
                                    style: if o.line { Style::Line } else { Style::Markers },
                                    bars: Vec::new(),
                                });
                            }
                        }
                        overlays_done = true;
                    }
                }
                cut_where_failed_runs_leave_the_range(&mut curves, &failed_curve, &references);
                curves.extend(references);
                let time_label = sel
                    .first()
                    .and_then(|r| registry::make_case(&r.case, &r.case_params).ok())
                    .map(|c| c.time_label())
                    .unwrap_or("t~");
                let plot = LinePlot {
                    title: format!("{} against time", describe(probe)),
                    x_label: time_label.into(),
                    y_label: describe(probe),
                    log_x: false,
                    log_y: false,
                    curves,
                    y_range: *y_range,
                };
                (Figure::Lines(plot), name.clone().unwrap_or_else(|| format!("time_history_{probe}")))
            }
            FigureSpec::Convergence { metric, filter, name }
            | FigureSpec::ErrorVsCpu { metric, filter, name } => {
                let cpu = matches!(spec, FigureSpec::ErrorVsCpu { .. });
                let mut methods: Vec<&str> = ok.iter().map(|r| r.method.as_str()).collect();
                methods.dedup();
                methods.sort();
                methods.dedup();
                let mut curves = Vec::new();
                for m in methods {
                    let pts: Vec<(f64, f64)> = ok
                        .iter()
                        .filter(|r| r.method == m && matches(r, filter))
                        .filter_map(|r| {
                            let y = r.metrics.get(metric).copied().flatten()?;
                            Some((if cpu { r.cpu_s } else { r.s }, y))
                        })
                        .collect();
                    // CPU times differ between repeats, so only spacing groups average
                    if let Some(c) = if cpu { sorted_curve(m, pts) } else { averaged_curve(m, pts) } {
                        curves.push(c);
                    }
                }
                let plot = LinePlot {
                    title: if cpu {
                        format!("{} against CPU time", describe(metric))
                    } else {
                        format!("convergence of {}", describe(metric))
                    },
                    x_label: if cpu { "CPU time (s)".into() } else { "particle spacing s (m)".into() },
                    y_label: describe(metric),
                    log_x: true,
                    log_y: true,
                    curves,
                    y_range: None,
                };
                let default = if cpu { format!("cpu_{metric}") } else { format!("convergence_{metric}") };
                (Figure::Lines(plot), name.clone().unwrap_or(default))
            }
            FigureSpec::MetricVsParameter { metric, x, log_x, log_y, filter, name } => {
                let mut methods: Vec<&str> = ok.iter().map(|r| r.method.as_str()).collect();
                methods.sort();
                methods.dedup();
                let mut curves = Vec::new();
                for m in methods {
                    let pts: Vec<(f64, f64)> = ok
                        .iter()
                        .filter(|r| r.method == m && matches(r, filter))
                        .filter_map(|r| {
                            Some((param(r, x)?.as_f64()?, r.metrics.get(metric).copied().flatten()?))
                        })
                        .collect();
                    if let Some(c) = averaged_curve(m, pts) {
                        curves.push(c);
                    }
                }
                let plot = LinePlot {
                    title: format!("{} against {x}", describe(metric)),
                    x_label: describe(x),
                    y_label: describe(metric),
                    log_x: *log_x,
                    log_y: *log_y,
                    curves,
                    y_range: None,
                };
                (Figure::Lines(plot), name.clone().unwrap_or_else(|| format!("{metric}_vs_{x}")))
            }
            FigureSpec::Histogram { column, bin_width, bins, filter, name } => {
                let mut methods: Vec<&str> = ok.iter().map(|r| r.method.as_str()).collect();
                methods.sort();
                methods.dedup();
                let mut sets = Vec::new();
                for m in methods {
                    let mut per_job: Vec<Vec<f64>> = Vec::new();
                    for r in ok.iter().filter(|r| r.method == m && matches(r, filter)) {
                        let df = store::read_parquet(&store::job_dir(out, &r.id).join("values.parquet"))?;
                        let v: Vec<f64> = df.column(column)?.f64()?.no_null_iter().collect();
                        let mut counts = vec![0.0; *bins];
                        for e in v {
                            let b = ((e / bin_width).floor().max(0.0) as usize).min(bins - 1);
                            counts[b] += 1.0;
                        }
                        per_job.push(counts);
                    }
                    if !per_job.is_empty() {
                        sets.push((m.to_string(), per_job));
                    }
                }
                let plot = BarPlot {
                    title: format!("histogram of {}", describe(column)),
                    x_label: format!("{} (bins of {})", describe(column), bin_width),
                    y_label: "particles (mean over jobs; whiskers: min–max)".into(),
                    bin_width: *bin_width,
                    sets,
                };
                (Figure::Bars(plot), name.clone().unwrap_or_else(|| format!("histogram_{column}")))
            }
            FigureSpec::LevelCrossing {
                metric,
                log10_level,
                x,
                reference,
                reference_label,
                filter,
                name,
            } => {
                let (table, rows) =
                    crossing_table(&ok, metric, *log10_level, *x, reference, reference_label, filter);
                let default = format!("{}_{metric}", if *x == CrossingAxis::Cpu { "cpu_at" } else { "s_at" });
                (table_figure(table, rows), name.clone().unwrap_or(default))
            }
            FigureSpec::CpuTable { relative_to, reference, reference_label, filter, name } => {
                let all: Vec<&JobRecord> = records.iter().collect();
                let (table, rows) = cpu_table(&all, relative_to, reference, reference_label, filter);
                (table_figure(table, rows), name.clone().unwrap_or_else(|| "cpu_table".into()))
            }
            FigureSpec::PressureConvergence { probe, filter, name } => {
                let sel: Vec<&JobRecord> = ok.iter().copied().filter(|r| matches(r, filter)).collect();
                let rows = pressure_convergence(&sel, probe, |r| {
                    store::read_series(&store::job_dir(out, &r.id))
                        .with_context(|| format!("figure {k}: job {}", r.id))
                })?;
                let stem = name.clone().unwrap_or_else(|| format!("convergence_{probe}"));
                let table = convergence_table(probe, &rows);
                if !rows.is_empty() {
                    files.extend(save(&table_figure(table, rows.len()), &dir.join(format!("{stem}_table")))?);
                }
                let mut curves = Vec::new();
                let mut groups: Vec<(String, f64)> =
                    rows.iter().map(|r| (r.method.clone(), r.dt_tilde)).collect();
                groups.dedup();
                for (m, dt) in groups {
                    let pts: Vec<(f64, f64)> = rows
                        .iter()
                        .filter(|r| r.method == m && r.dt_tilde == dt && r.e_rp > 0.0)
                        .map(|r| (r.s, r.e_rp))
                        .collect();
                    if let Some(c) = sorted_curve(&format!("{m}, dt~ = {dt}"), pts) {
                        curves.push(c);
                    }
                }
                let plot = LinePlot {
                    title: format!("E_rp of {} against the finest run of each method", describe(probe)),
                    x_label: "particle spacing s (m)".into(),
                    y_label: format!("E_rp of {probe}"),
                    log_x: true,
                    log_y: true,
                    curves,
                    y_range: None,
                };
                (Figure::Lines(plot), stem)
            }
            FigureSpec::Snapshot { time, filter, name } => {
                let mut panels = Vec::new();
                let mut sel: Vec<&&JobRecord> = ok.iter().filter(|r| matches(r, filter)).collect();
                sel.sort_by_key(|r| r.index);
                let mut actual_t = f64::NAN;
                let mut value_label = String::from("p (kPa)");
                for r in sel {
                    let df = store::read_parquet(&store::job_dir(out, &r.id).join("snapshots.parquet"))?;
                    if df.height() == 0 {
                        continue;
                    }
                    let t = df.column("t_tilde")?.f64()?.no_null_iter().collect::<Vec<f64>>();
                    let best = t
                        .iter()
                        .copied()
                        .min_by(|a, b| (a - time).abs().total_cmp(&(b - time).abs()))
                        .unwrap();
                    actual_t = best;
                    let x = df.column("x")?.f64()?.no_null_iter().collect::<Vec<f64>>();
                    let y = df.column("y")?.f64()?.no_null_iter().collect::<Vec<f64>>();
                    let p = df.column("p")?.f64()?.no_null_iter().collect::<Vec<f64>>();
                    let kind: Vec<String> =
                        df.column("kind")?.str()?.no_null_iter().map(String::from).collect();
                    let (scale, label) = registry::make_case(&r.case, &r.case_params)
                        .map(|c| c.pressure_scale())
                        .unwrap_or((1000.0, "p (kPa)"));
                    value_label = label.to_string();
                    let points = (0..t.len())
                        .filter(|&i| t[i] == best)
                        .map(|i| (x[i], y[i], (kind[i] == "fluid").then_some(p[i] / scale)))
                        .collect();
                    panels.push(Panel { label: format!("{} (t~ = {best:.3})", job_label(r)), points });
                }
                let plot = ScatterPlot {
                    title: format!("particles at t~ ≈ {actual_t:.3}, coloured by pressure (2–98 % range)"),
                    value_label,
                    panels,
                };
                (Figure::Scatter(plot), name.clone().unwrap_or_else(|| format!("snapshot_t{time}")))
            }
        };
        let empty = match &fig {
            Figure::Lines(p) => p.curves.is_empty(),
            Figure::Scatter(p) => p.panels.is_empty(),
            Figure::Bars(p) => p.sets.is_empty(),
            Figure::Table { rows, .. } => *rows == 0,
        };
        if empty {
            eprintln!("figure {stem}: no data (no finished job matches), skipped");
            continue;
        }
        files.extend(save(&fig, &dir.join(&stem)).with_context(|| format!("figure {stem}"))?);
    }
    Ok(files)
}

/// One row of a [`FigureSpec::PressureConvergence`] table.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvergenceRow {
    /// Method.
    pub method: String,
    /// Time step (t~).
    pub dt_tilde: f64,
    /// Particles of this job.
    pub particles: usize,
    /// Its spacing s (m).
    pub s: f64,
    /// Particles of the reference job.
    pub reference_particles: usize,
    /// E_rp against the reference.
    pub e_rp: f64,
    /// Reference sample times used.
    pub samples: usize,
}

/// E_rp of every job against the finest finished job of its method and time step (see
/// [`FigureSpec::PressureConvergence`]); `series` reads a job's history. Jobs whose history lacks the
/// probe, or that share no sample time with the reference, are left out. Rows in method, dt, M order.
pub fn pressure_convergence(
    jobs: &[&JobRecord],
    probe: &str,
    series: impl Fn(&JobRecord) -> Result<Series>,
) -> Result<Vec<ConvergenceRow>> {
    let mut groups: Vec<(String, f64)> = jobs.iter().map(|r| (r.method.clone(), r.dt_tilde)).collect();
    groups.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    groups.dedup();
    let mut rows = Vec::new();
    for (m, dt) in groups {
        let mut members: Vec<&&JobRecord> =
            jobs.iter().filter(|r| r.method == m && r.dt_tilde == dt).collect();
        members.sort_by_key(|r| r.fluid_particles);
        let Some(reference) = members.last() else { continue };
        let rs = series(reference)?;
        let Some(p_ref) = rs.column(probe) else { continue };
        for r in &members[..members.len() - 1] {
            let js = series(r)?;
            let Some(p) = js.column(probe) else { continue };
            let (t, t_ref) = (&js.t_tilde, &rs.t_tilde);
            if t.len() < 2 {
                continue;
            }
            let (mut a, mut b) = (Vec::new(), Vec::new());
            let mut k = 0;
            for (i, &tr) in t_ref.iter().enumerate() {
                if tr < t[0] || tr > t[t.len() - 1] {
                    continue;
                }
                while k + 2 < t.len() && t[k + 1] < tr {
                    k += 1;
                }
                let w = if t[k + 1] > t[k] { ((tr - t[k]) / (t[k + 1] - t[k])).clamp(0.0, 1.0) } else { 0.0 };
                a.push(p[k] + w * (p[k + 1] - p[k]));
                b.push(p_ref[i]);
            }
            if a.is_empty() || b.iter().all(|v| *v == 0.0) {
                continue;
            }
            rows.push(ConvergenceRow {
                method: m.clone(),
                dt_tilde: dt,
                particles: r.fluid_particles,
                s: r.s,
                reference_particles: reference.fluid_particles,
                e_rp: pressure_error(&a, &b),
                samples: a.len(),
            });
        }
    }
    Ok(rows)
}

fn convergence_table(probe: &str, rows: &[ConvergenceRow]) -> (String, String) {
    let mut md = format!(
        "E_rp of `{probe}` against the finest finished run of the same method and time step \
         (docs/method.md §13): mean |p − p_ref| over max |p_ref|, on the reference's sample times.\n\n\
         | method | dt~ | M | s (m) | reference M | E_rp | samples |\n|---|---|---|---|---|---|---|\n"
    );
    let mut csv = String::from("method,dt_tilde,particles,s,reference_particles,e_rp,samples\n");
    for r in rows {
        md.push_str(&format!(
            "| {} | {} | {} | {:.5} | {} | {:.4} | {} |\n",
            r.method, r.dt_tilde, r.particles, r.s, r.reference_particles, r.e_rp, r.samples
        ));
        csv.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.method, r.dt_tilde, r.particles, r.s, r.reference_particles, r.e_rp, r.samples
        ));
    }
    (md, csv)
}

/// A table's text as a figure: (markdown, csv) and its row count.
fn table_figure(table: (String, String), rows: usize) -> Figure {
    Figure::Table { markdown: table.0, csv: table.1, rows }
}

/// The `cpu_table`: one row per job (failed ones too, their wall time also projected to the planned
/// steps at the measured seconds per step), in experiment order, with the ratio of wall times to
/// the first `relative_to` job of the same case and particle count (their wall layouts may differ),
/// and the reference seconds beside.
/// Returns ((markdown, csv), rows).
fn cpu_table(
    records: &[&JobRecord],
    relative_to: &Option<String>,
    reference: &std::collections::BTreeMap<String, f64>,
    reference_label: &Option<String>,
    filter: &Mapping,
) -> ((String, String), usize) {
    let mut sel: Vec<&&JobRecord> = records.iter().filter(|r| matches(r, filter)).collect();
    sel.sort_by_key(|r| r.index);
    let per_step = |r: &JobRecord| if r.steps > 0 { r.wall_s / r.steps as f64 } else { f64::NAN };
    let projected = |r: &JobRecord| per_step(r) * r.n_steps as f64;
    let rel = relative_to.as_deref().unwrap_or("");
    // the swept values other than M, so that the jobs of a sweep can be told apart
    let axes = |r: &JobRecord| {
        let v: Vec<String> = r
            .axis_values
            .iter()
            .filter(|(k, _)| k != "particles")
            .map(|(k, v)| format!("{k}={}", value_text(v)))
            .collect();
        v.join(" ")
    };
    let with_axes = sel.iter().any(|r| !axes(r).is_empty());
    // the base job: `rel` at the same M, with the same swept values if there is one
    let base = |r: &JobRecord| {
        let same_m =
            |b: &JobRecord| b.method == rel && b.case == r.case && b.fluid_particles == r.fluid_particles;
        sel.iter()
            .filter(|b| same_m(b))
            .find(|b| axes(b) == axes(r))
            .or_else(|| sel.iter().find(|b| same_m(b)))
            .map(|b| projected(b))
    };
    let ref_base = reference.get(rel).copied();
    let f = |v: Option<f64>, d: usize| match v {
        Some(v) if v.is_finite() => format!("{v:.d$}"),
        _ => "–".to_string(),
    };
    let mut md = String::from("Cost per job: wall seconds of the time loop (CPU seconds of its threads)");
    if !rel.is_empty() {
        md.push_str(&format!(
            "; ratio = wall time projected to the planned steps over that of `{rel}` at the same M"
        ));
        if with_axes {
            md.push_str(" (and the same swept values, where there is such a job)");
        }
    }
    if let Some(l) = reference_label {
        md.push_str(&format!("; reference: {l}"));
    }
    md.push_str(".\n\n");
    md.push_str(&format!(
        "| method | M | dt~ |{swept} threads | status | steps | wall (s) | CPU (s) | ms/step | wall for all steps (s) | ratio to {rel_name} | reference (s) | reference ratio to {rel_name} |\n|---|---|---|{swept_rule}---|---|---|---|---|---|---|---|---|---|\n",
        swept = if with_axes { " swept |" } else { "" },
        rel_name = if rel.is_empty() { "–" } else { rel },
        swept_rule = if with_axes { "---|" } else { "" },
    ));
    let mut csv = String::from(
        "method,particles,dt_tilde,threads,status,steps,n_steps,wall_s,cpu_s,ms_per_step,projected_wall_s,ratio,reference_s,reference_ratio",
    );
    csv.push_str(if with_axes { ",swept\n" } else { "\n" });
    for r in &sel {
        let ratio = base(r).map(|b| projected(r) / b);
        let rs = reference.get(&r.method).copied();
        let rr = match (rs, ref_base) {
            (Some(a), Some(b)) => Some(a / b),
            _ => None,
        };
        let status = if r.status == "ok" {
            "ok".to_string()
        } else {
            // the reason's first clause: what, where and when are in the job's record
            let short: String = r.reason.chars().take(60).collect();
            format!("{} ({short}{})", r.status, if r.reason.chars().count() > 60 { "…" } else { "" })
        };
        let swept = if with_axes { format!(" {} |", axes(r).replace('|', "/")) } else { String::new() };
        md.push_str(&format!(
            "| {} | {} | {} |{swept} {} | {} | {}/{} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.method,
            r.fluid_particles,
            r.dt_tilde,
            r.threads,
            status.replace('|', "/"),
            r.steps,
            r.n_steps,
            f(Some(r.wall_s), 1),
            f(Some(r.cpu_s), 1),
            f(Some(per_step(r) * 1e3), 2),
            f(Some(projected(r)), 1),
            f(ratio, 2),
            f(rs, 0),
            f(rr, 2),
        ));
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.method,
            r.fluid_particles,
            r.dt_tilde,
            r.threads,
            r.status,
            r.steps,
            r.n_steps,
            r.wall_s,
            r.cpu_s,
            per_step(r) * 1e3,
            projected(r),
            ratio.map_or(String::new(), |v| v.to_string()),
            rs.map_or(String::new(), |v| v.to_string()),
            rr.map_or(String::new(), |v| v.to_string()),
        ));
        if with_axes {
            // quoted: a value may hold a comma
            csv.push_str(&format!(",\"{}\"", axes(r).replace('"', "'")));
        }
        csv.push('\n');
    }
    ((md, csv), sel.len())
}

/// The `level_crossing` table: per method, jobs grouped by particle count (metric and x averaged
/// over the jobs of one count), then [`level_crossing`]. Returns ((markdown, csv), the number of
/// methods with data); methods with only a reference value get a row too.
fn crossing_table(
    ok: &[&JobRecord],
    metric: &str,
    log10_level: f64,
    axis: CrossingAxis,
    reference: &std::collections::BTreeMap<String, f64>,
    reference_label: &Option<String>,
    filter: &Mapping,
) -> ((String, String), usize) {
    let mut methods: Vec<&str> = ok.iter().map(|r| r.method.as_str()).collect();
    methods.extend(reference.keys().map(String::as_str));
    methods.sort();
    methods.dedup();
    let (what, unit) = match axis {
        CrossingAxis::S => ("s", "m"),
        CrossingAxis::Cpu => ("CPU", "s"),
    };
    let fmt = |v: Option<f64>, digits: usize| v.map_or("–".to_string(), |v| format!("{v:.digits$}"));
    let mut md = format!(
        "{what} at which {metric} first falls to 10^{log10_level} (= {:.3e}) as M grows\n\n",
        10f64.powf(log10_level)
    );
    md.push_str(&format!(
        "Interpolated linearly in log10 {what} against log10 {metric} between the two particle counts that \
         bracket the level (jobs of one particle count averaged){}.\n\n",
        reference_label.as_ref().map(|l| format!("; reference: {l}")).unwrap_or_default()
    ));
    md.push_str(&format!(
        "| method | log10 {what} | {what} ({unit}) | reference log10 {what} | reference {what} ({unit}) | between M | note |\n|---|---|---|---|---|---|---|\n"
    ));
    let mut csv = format!("method,log10_{what},{what}_{unit},reference_log10_{what},between_m,next_m,note\n");
    let mut rows = 0;
    for m in methods {
        let mut by_m: std::collections::BTreeMap<usize, (f64, f64, usize)> = Default::default();
        for r in ok.iter().filter(|r| r.method == m && matches(r, filter)) {
            let Some(e) = r.metrics.get(metric).copied().flatten() else { continue };
            let x = match axis {
                CrossingAxis::S => r.s,
                CrossingAxis::Cpu => r.cpu_s,
            };
            let g = by_m.entry(r.fluid_particles).or_insert((0.0, 0.0, 0));
            *g = (g.0 + x, g.1 + e, g.2 + 1);
        }
        let pts: Vec<(usize, f64, f64)> =
            by_m.iter().map(|(&k, &(x, e, n))| (k, x / n as f64, e / n as f64)).collect();
        let (log_x, bracket, note) = match level_crossing(&pts, log10_level) {
            Crossing::Between { m, m_next, log10_x } => (Some(log10_x), Some((m, m_next)), String::new()),
            Crossing::AtFirst { m, log10_x } => (
                Some(log10_x),
                Some((m, m)),
                format!("already at or below the level at the smallest M = {m}: a bound"),
            ),
            Crossing::NotReached { min_log10_metric } => {
                (None, None, format!("not reached; smallest log10 {metric} = {min_log10_metric:.3}"))
            }
            Crossing::NoData => (None, None, "no finished job".to_string()),
        };
        if !pts.is_empty() {
            rows += 1;
        }
        let refv = reference.get(m).copied();
        let bracket_text = bracket.map_or("–".to_string(), |(a, b)| format!("{a}–{b}"));
        let lin = |v: Option<f64>| match axis {
            CrossingAxis::S => fmt(v.map(|v| 10f64.powf(v)), 4),
            CrossingAxis::Cpu => fmt(v.map(|v| 10f64.powf(v)), 0),
        };
        md.push_str(&format!(
            "| {m} | {} | {} | {} | {} | {bracket_text} | {note} |\n",
            fmt(log_x, 2),
            lin(log_x),
            fmt(refv, 2),
            lin(refv)
        ));
        csv.push_str(&format!(
            "{m},{},{},{},{},{},\"{note}\"\n",
            log_x.map_or(String::new(), |v| format!("{v}")),
            log_x.map_or(String::new(), |v| format!("{}", 10f64.powf(v))),
            refv.map_or(String::new(), |v| format!("{v}")),
            bracket.map_or(String::new(), |b| b.0.to_string()),
            bracket.map_or(String::new(), |b| b.1.to_string()),
        ));
    }
    ((md, csv), rows)
}

/// Read the summary table's records back (for `plot` and `status`): from the job directories
/// listed in summary.parquet.
pub fn records_from_summary(out: &Path) -> Result<Vec<JobRecord>> {
    let df = store::read_parquet(&out.join("summary.parquet"))?;
    let ids: Vec<String> = df.column("id")?.str()?.no_null_iter().map(String::from).collect();
    ids.iter().map(|id| store::read_job(out, id)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_runs_are_cut_where_they_leave_the_others_range() {
        let line = |pts: &[(f64, f64)]| Curve {
            label: String::new(),
            points: pts.to_vec(),
            style: Style::Line,
            bars: Vec::new(),
        };
        // the finished run spans [0, 1]: the failed one may go to [−1, 2], then stops at its first point out
        let mut curves = vec![
            line(&[(0.0, 0.0), (1.0, 1.0)]),
            line(&[(0.0, 0.5), (1.0, 1.9), (2.0, 2.5), (3.0, 1e9), (4.0, 0.0)]),
        ];
        cut_where_failed_runs_leave_the_range(&mut curves, &[false, true], &[]);
        assert_eq!(curves[1].points, [(0.0, 0.5), (1.0, 1.9)]);
        assert_eq!(curves[0].points.len(), 2);
        // a reference counts like a finished run; with neither, nothing is cut
        let mut alone = vec![line(&[(0.0, 0.0), (1.0, 1e9)])];
        cut_where_failed_runs_leave_the_range(&mut alone, &[true], &[]);
        assert_eq!(alone[0].points.len(), 2);
        cut_where_failed_runs_leave_the_range(&mut alone, &[true], &[line(&[(0.0, -1.0), (1.0, 1.0)])]);
        assert_eq!(alone[0].points, [(0.0, 0.0)]);
        // a mid-run spike after which the run goes on inside the range for 10 points is kept; the final
        // departure is cut, also when fewer than 10 points come back inside after it
        let mut pts: Vec<(f64, f64)> = vec![(0.0, 0.5), (1.0, 5.0)];
        pts.extend((2..12).map(|k| (k as f64, 0.5)));
        pts.extend([(12.0, 1e9), (13.0, 0.5), (14.0, 1e12)]);
        let mut spiky = vec![line(&[(0.0, 0.0), (1.0, 1.0)]), line(&pts)];
        cut_where_failed_runs_leave_the_range(&mut spiky, &[false, true], &[]);
        assert_eq!(spiky[1].points, pts[..12]);
    }

    #[test]
    fn log_axes_get_ticks_inside_one_decade() {
        // s of a sloshing sweep, M = 288 … 3200 with padding: no power of ten inside, so 1…9 × 10^k
        assert_eq!(log_ticks(0.0098, 0.05), [0.01, 0.02, 0.03, 0.04, 0.05]);
        // two decades: 1, 2, 5
        assert_eq!(log_ticks(0.004, 0.6), [0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5]);
        // five decades: powers of ten only
        assert_eq!(log_ticks(1e-6, 0.5), [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1]);
        assert!(log_ticks(0.0, 1.0).is_empty() && log_ticks(2.0, 1.0).is_empty());
    }

    #[test]
    fn ticks_at_rounding_zero_read_zero_on_linear_axes_only() {
        assert_eq!(tick(snap_zero(-1.1e-16, 1.2e-2, false)), "0");
        assert_eq!(tick(snap_zero(1.7e-18, 1.5e-2, false)), "0");
        assert_eq!(tick(snap_zero(2e-3, 1.5e-2, false)), "0.002");
        // a log axis never holds 0: small ticks stay
        assert_eq!(tick(snap_zero(1e-15, 1.0, true)), "1e-15");
    }

    fn record(id: &str, method: &str, dt: f64, m: usize, s: f64) -> JobRecord {
        serde_json::from_value(serde_json::json!({
            "id": id, "index": 0, "method": method, "case": "dam_break", "dt_tilde": dt, "t_end": 1.0,
            "case_params": {}, "method_params": {}, "axis_values": [], "status": "ok", "reason": "",
            "wall_s": 1.0, "cpu_s": 1.0, "steps": 1, "n_steps": 1, "fluid_particles": m,
            "total_particles": m, "s": s, "threads": 1, "mipps": 0.0, "neighbour_pairs_per_s_millions": 0.0,
            "t_neighbours": 0.0, "t_assembly": 0.0, "t_solve": 0.0, "t_rest": 0.0, "solver_iterations": 0,
            "max_residual": 0.0, "metrics": {}, "finished": ""
        }))
        .unwrap()
    }

    /// A sweep's `cpu_table` names each job's swept values (M aside) in a `swept` column, and takes the
    /// ratio against the base method's job with the same values; without axes the table is as before.
    #[test]
    fn cpu_table_names_the_swept_values() {
        let swept = |id: &str, method: &str, strength: f64, wall: f64| {
            let mut r = record(id, method, 0.002, 7200, 0.01);
            r.axis_values = vec![
                ("particles".into(), serde_yaml::Value::from(7200)),
                ("coarse_strength".into(), serde_yaml::Value::from(strength)),
            ];
            r.wall_s = wall;
            r
        };
        let jobs = [
            swept("a", "isph_r", 0.1, 10.0),
            swept("b", "isph_r", 0.5, 20.0),
            swept("c", "isph", 0.1, 30.0),
            swept("d", "isph", 0.5, 80.0),
        ];
        let all: Vec<&JobRecord> = jobs.iter().collect();
        let none = Default::default();
        let ((md, csv), rows) = cpu_table(&all, &Some("isph_r".into()), &none, &None, &Mapping::new());
        assert_eq!(rows, 4);
        assert!(md.contains("| dt~ | swept | threads |"), "{md}");
        assert!(md.contains("| isph | 7200 | 0.002 | coarse_strength=0.1 | 1 |"), "{md}");
        // isph at 0.1 against isph_r at 0.1 (30 / 10), at 0.5 against isph_r at 0.5 (80 / 20)
        assert!(md.contains("| 3.00 |") && md.contains("| 4.00 |"), "{md}");
        assert!(csv.lines().next().unwrap().ends_with(",swept"), "{csv}");
        assert!(csv.lines().nth(3).unwrap().ends_with(",\"coarse_strength=0.1\""), "{csv}");
        let plain = [record("e", "isph", 0.002, 7200, 0.01)];
        let all: Vec<&JobRecord> = plain.iter().collect();
        let ((md, csv), _) = cpu_table(&all, &None, &none, &None, &Mapping::new());
        assert!(md.contains("| method | M | dt~ | threads |") && !csv.contains("swept"), "{md}");
        // the rule under the header has as many columns as the header, with and without the column
        for md in [md, cpu_table(&jobs.iter().collect::<Vec<_>>(), &None, &none, &None, &Mapping::new()).0 .0]
        {
            let lines: Vec<&str> = md.lines().filter(|l| l.starts_with('|')).collect();
            assert_eq!(lines[0].matches('|').count(), lines[1].matches('|').count(), "{md}");
        }
    }

    fn history(name: &str, t: Vec<f64>, f: impl Fn(f64) -> f64) -> Series {
        let v = t.iter().map(|&t| f(t)).collect();
        Series { names: vec![name.into()], step: (0..t.len() as u64).collect(), t_tilde: t, values: vec![v] }
    }

    /// Piecewise-linear histories, so the interpolation onto the reference's times is exact: the finest
    /// job p = 1 + t on t = 0, 0.1, …, 1; a coarse one p = 1 + 1.2 t on t = 0, 0.05, …, 0.8 (it stopped
    /// early). Over the 9 shared times E_rp = mean(0.2 t) / max(1 + t) = 0.08 / 1.8. A group with one
    /// job and a job without the probe give no row.
    #[test]
    fn pressure_convergence_against_the_finest_run() {
        let jobs = [
            record("a-fine", "isph", 0.002, 800, 0.05),
            record("a-coarse", "isph", 0.002, 200, 0.1),
            record("a-other-dt", "isph", 0.004, 200, 0.1),
            record("b-fine", "cisph2", 0.002, 800, 0.05),
            record("b-none", "cisph2", 0.002, 200, 0.1),
        ];
        let refs: Vec<&JobRecord> = jobs.iter().collect();
        let rows = pressure_convergence(&refs, "p2", |r| {
            Ok(match r.id.as_str() {
                "a-coarse" => history("p2", (0..=16).map(|k| k as f64 * 0.05).collect(), |t| 1.0 + 1.2 * t),
                "b-none" => history("p1", (0..=10).map(|k| k as f64 * 0.1).collect(), |t| t),
                _ => history("p2", (0..=10).map(|k| k as f64 * 0.1).collect(), |t| 1.0 + t),
            })
        })
        .unwrap();
        assert_eq!(rows.len(), 1, "{rows:?}");
        let r = &rows[0];
        assert_eq!((r.method.as_str(), r.particles, r.reference_particles, r.samples), ("isph", 200, 800, 9));
        assert!((r.e_rp - 0.08 / 1.8).abs() < 1e-14, "{}", r.e_rp);
    }
}
