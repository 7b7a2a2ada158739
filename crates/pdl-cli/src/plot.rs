//! `--plot`: pictures as PNG: the paper's Figures 14-16 style panels of a braking run, a
//! sweep's KPIs against its parameter (or a heat map of a 2-D grid), a Monte Carlo study's
//! histograms with their percentiles and spec limits.
//!
//! The font is embedded (DejaVu Sans, `assets/`), so a plot looks the same on a machine without
//! system fonts.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::CliError;

/// How a series is drawn.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A line through the points.
    Line,
    /// A line with a dot at each point (a sweep's runs).
    Dots,
    /// Bars from 0 to each point, `width` wide in x (a histogram's bins).
    Bars {
        /// Bar width in x units, as millionths of the x range.
        width_ppm: u32,
    },
}

/// One curve: name, colour, samples `(x, y)` and how to draw them.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Colour.
    pub color: RGBColor,
    /// Samples.
    pub points: Vec<(f64, f64)>,
    /// Line, dots or bars.
    pub style: Style,
}

/// A vertical line across a panel at `x` (a percentile, a spec limit), in the legend as `name`.
pub struct Mark {
    /// Where.
    pub x: f64,
    /// Legend text.
    pub name: String,
    /// Colour.
    pub color: RGBColor,
}

/// Cells of a heat map: `z[j][i]` at `(xs[i], ys[j])`.
pub struct Heat {
    /// Column centres.
    pub xs: Vec<f64>,
    /// Row centres.
    pub ys: Vec<f64>,
    /// Values; NaN (a failed run) is drawn grey.
    pub z: Vec<Vec<f64>>,
}

/// One panel: title, axis labels, its curves and marks, or a heat map.
pub struct Panel {
    /// Title.
    pub title: String,
    /// X-axis label with unit.
    pub x_label: String,
    /// Y-axis label with unit.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
    /// Vertical lines.
    pub marks: Vec<Mark>,
    /// A heat map instead of curves.
    pub heat: Option<Heat>,
}

impl Panel {
    /// A panel of curves only.
    pub fn curves(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
        series: Vec<Series>,
    ) -> Panel {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series,
            marks: Vec::new(),
            heat: None,
        }
    }
}

/// The colours of the pictures, in the order series take them.
pub const PALETTE: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(230, 120, 20),
    RGBColor(40, 150, 60),
    RGBColor(200, 40, 40),
    RGBColor(120, 80, 170),
];

/// A blue-white-red colour for `u` in [0, 1] (NaN grey).
fn heat_color(u: f64) -> RGBColor {
    if !u.is_finite() {
        return RGBColor(190, 190, 190);
    }
    let u = u.clamp(0.0, 1.0);
    let mix = |a: f64, b: f64, w: f64| (a + (b - a) * w).round() as u8;
    if u < 0.5 {
        let w = u / 0.5;
        RGBColor(mix(40.0, 255.0, w), mix(90.0, 255.0, w), mix(200.0, 255.0, w))
    } else {
        let w = (u - 0.5) / 0.5;
        RGBColor(mix(255.0, 200.0, w), mix(255.0, 40.0, w), mix(255.0, 40.0, w))
    }
}

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn font_error<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> CliError + '_ {
    move |e| CliError::Input(format!("--plot {}: {e}", path.display()))
}

/// Refuse, before any run, a `--plot` path that is not a PNG.
pub fn check_png(path: &Path) -> Result<(), CliError> {
    if path.extension().and_then(|e| e.to_str()) == Some("png") {
        Ok(())
    } else {
        Err(CliError::Input(format!("--plot {}: must end in .png", path.display())))
    }
}

/// Draw `panels` in a 2-column grid into a PNG at `path` (written to a temporary file first).
pub fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<(), CliError> {
    let _ = register_font("sans-serif", FontStyle::Normal, FONT);
    let file = crate::atomic_file::AtomicPath::create(path, "--plot", ".png")?;
    let tmp = file.path().to_path_buf();
    let rows = panels.len().div_ceil(2);
    let size = (1800u32, 520 * rows as u32 + 80);
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(font_error(path))?;
        let (head, body) = root.split_vertically(70);
        // A long heading (a study's case and yield) in a smaller size, so it fits the width.
        let size = if title.chars().count() > 90 { 26 } else { 34 };
        head.draw(&Text::new(
            title.to_string(),
            (30, 20),
            ("sans-serif", size).into_font(),
        ))
        .map_err(font_error(path))?;
        let cells = body.split_evenly((rows, 2));
        for (panel, area) in panels.iter().zip(cells.iter()) {
            draw_panel(panel, area, path)?;
        }
        root.present().map_err(font_error(path))?;
    }
    file.commit()
}

/// The x and y ranges of a panel's curves, marks and cells.
fn bounds(panel: &Panel) -> Option<(f64, f64, f64, f64)> {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut see = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    };
    for s in &panel.series {
        for &(x, y) in &s.points {
            see(x, y);
            if matches!(s.style, Style::Bars { .. }) {
                see(x, 0.0);
            }
        }
    }
    if let Some(h) = &panel.heat {
        for &x in &h.xs {
            for &y in &h.ys {
                see(x, y);
            }
        }
    }
    for m in panel.marks.iter().filter(|m| m.x.is_finite()) {
        x0 = x0.min(m.x);
        x1 = x1.max(m.x);
    }
    (x0.is_finite() && y0.is_finite()).then_some((x0, x1, y0, y1))
}

fn draw_panel<DB: DrawingBackend>(
    panel: &Panel,
    area: &DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
) -> Result<(), CliError>
where
    DB::ErrorType: 'static,
{
    let Some((mut x0, mut x1, mut y0, mut y1)) = bounds(panel) else {
        return Ok(());
    };
    if let Some(h) = &panel.heat {
        // Cells centred on the grid points: half a spacing beyond the outer ones.
        let half = |v: &[f64]| {
            if v.len() > 1 {
                0.5 * (v[1] - v[0]).abs()
            } else {
                0.5 * v[0].abs().max(1e-12)
            }
        };
        (x0, x1) = (x0 - half(&h.xs), x1 + half(&h.xs));
        (y0, y1) = (y0 - half(&h.ys), y1 + half(&h.ys));
    } else {
        // A flat curve (a count that never changes) gets ±5 % of its value, not a sliver whose
        // tick labels all read the same.
        let flat = y1 - y0 <= 1e-6 * y1.abs().max(y0.abs());
        let pad = if flat {
            0.05 * y1.abs().max(1.0)
        } else {
            0.06 * (y1 - y0)
        };
        (y0, y1) = (y0 - pad, y1 + pad);
        if x1 <= x0 {
            (x0, x1) = (x0 - 0.5, x1 + 0.5);
        }
    }
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 28))
        .margin(18)
        .x_label_area_size(55)
        .y_label_area_size(110)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(font_error(path))?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .label_style(("sans-serif", 20))
        .axis_desc_style(("sans-serif", 22))
        .draw()
        .map_err(font_error(path))?;
    if let Some(h) = &panel.heat {
        let finite = h.z.iter().flatten().copied().filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let edges = |v: &[f64], i: usize, lo: f64, hi: f64| {
            let a = if i == 0 { lo } else { 0.5 * (v[i - 1] + v[i]) };
            let b = if i + 1 == v.len() { hi } else { 0.5 * (v[i] + v[i + 1]) };
            (a, b)
        };
        for (j, row) in h.z.iter().enumerate() {
            for (i, &z) in row.iter().enumerate() {
                let (xa, xb) = edges(&h.xs, i, x0, x1);
                let (ya, yb) = edges(&h.ys, j, y0, y1);
                let c = heat_color((z - lo) / span);
                chart
                    .draw_series(std::iter::once(Rectangle::new([(xa, ya), (xb, yb)], c.filled())))
                    .map_err(font_error(path))?;
            }
        }
        // The range of the colours, as the legend.
        for (u, name) in [(0.0, format!("low {lo:.4}")), (1.0, format!("high {hi:.4}"))] {
            let c = heat_color(u);
            chart
                .draw_series(std::iter::once(Circle::new((x0, y0), 0, c.filled())))
                .map_err(font_error(path))?
                .label(name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 8), (x + 24, y + 8)], c.filled()));
        }
    }
    for s in &panel.series {
        let color = s.color;
        let drawn = match s.style {
            Style::Line => chart.draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(3))),
            Style::Dots => {
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 5, color.filled())))
                    .map_err(font_error(path))?;
                chart.draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))
            }
            Style::Bars { width_ppm } => {
                let w = (x1 - x0) * f64::from(width_ppm) * 1e-6;
                chart.draw_series(
                    s.points
                        .iter()
                        .map(|&(x, y)| Rectangle::new([(x - 0.5 * w, 0.0), (x + 0.5 * w, y)], color.mix(0.7).filled())),
                )
            }
        };
        drawn
            .map_err(font_error(path))?
            .label(s.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3)));
    }
    for m in &panel.marks {
        let color = m.color;
        chart
            .draw_series(LineSeries::new([(m.x, y0), (m.x, y1)], color.stroke_width(2)))
            .map_err(font_error(path))?
            .label(m.name.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2)));
    }
    // A legend only where there is more than one thing to tell apart.
    if panel.series.len() + panel.marks.len() + 2 * usize::from(panel.heat.is_some()) > 1 {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 20))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(font_error(path))?;
    }
    Ok(())
}
