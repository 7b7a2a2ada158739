//! `--plot`: the paper's Figures 14-16 style panels of a braking run, as a PNG.
//!
//! The font is embedded (DejaVu Sans, `assets/`), so a plot looks the same on a machine without
//! system fonts.

use std::path::Path;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::CliError;

/// One curve: name, unit and samples `(t_s, value)`.
pub struct Series {
    /// Legend text.
    pub name: &'static str,
    /// Colour.
    pub color: RGBColor,
    /// Samples.
    pub points: Vec<(f64, f64)>,
}

/// One panel: title, y-axis label and its curves.
pub struct Panel {
    /// Title.
    pub title: String,
    /// Y-axis label with unit.
    pub y_label: &'static str,
    /// Curves.
    pub series: Vec<Series>,
}

const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn font_error<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> CliError + '_ {
    move |e| CliError::Input(format!("--plot {}: {e}", path.display()))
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
        head.draw(&Text::new(title.to_string(), (30, 20), ("sans-serif", 34).into_font()))
            .map_err(font_error(path))?;
        let cells = body.split_evenly((rows, 2));
        for (panel, area) in panels.iter().zip(cells.iter()) {
            let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
            for s in &panel.series {
                for &(x, y) in &s.points {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
            if !x0.is_finite() {
                continue;
            }
            let pad = 0.06 * (y1 - y0).max(1e-6);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 28))
                .margin(18)
                .x_label_area_size(55)
                .y_label_area_size(90)
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                .map_err(font_error(path))?;
            chart
                .configure_mesh()
                .x_desc("time (s)")
                .y_desc(panel.y_label)
                .label_style(("sans-serif", 20))
                .axis_desc_style(("sans-serif", 22))
                .draw()
                .map_err(font_error(path))?;
            for s in &panel.series {
                let color = s.color;
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(3)))
                    .map_err(font_error(path))?
                    .label(s.name)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3)));
            }
            if panel.series.len() > 1 {
                chart
                    .configure_series_labels()
                    .label_font(("sans-serif", 20))
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .draw()
                    .map_err(font_error(path))?;
            }
        }
        root.present().map_err(font_error(path))?;
    }
    file.commit()
}
