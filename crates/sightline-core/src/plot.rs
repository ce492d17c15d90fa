//! Line plots to PNG (plotters, with the bundled DejaVu font so no system fonts are
//! needed): the latency curve (the paper's Figure 7) now, the evaluation's figures later.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

/// One curve.
#[derive(Clone, Debug)]
pub struct Line<'a> {
    /// Legend text.
    pub label: &'a str,
    /// (x, y) points, in order of x.
    pub points: &'a [(f64, f64)],
    /// Colour, RGB.
    pub color: (u8, u8, u8),
    /// Dots instead of a line (samples such as compass words).
    pub dots: bool,
}

/// A plot.
#[derive(Clone, Debug)]
pub struct Chart<'a> {
    /// Title.
    pub title: &'a str,
    /// X axis label.
    pub x_label: &'a str,
    /// Y axis label.
    pub y_label: &'a str,
    /// The curves.
    pub lines: Vec<Line<'a>>,
    /// A vertical marker (x, label), e.g. the minimum.
    pub marker: Option<(f64, String)>,
}

const FONT: &str = "dejavu";

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No finite point in any line.
    #[error("nothing to plot")]
    Empty,
    /// Plotters failed drawing.
    #[error("drawing the plot: {0}")]
    Draw(String),
    /// The PNG could not be written.
    #[error(transparent)]
    Image(#[from] crate::image::ImageError),
}

fn draw_err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Register the bundled DejaVu Sans with plotters under our name and the generic family
/// names (`sans-serif`, `serif`, `monospace`). Plotters is built without system fonts,
/// so anything else that draws with it in this process — criterion's benchmark reports —
/// needs this first.
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for name in [FONT, "sans-serif", "serif", "monospace"] {
            for style in [FontStyle::Normal, FontStyle::Bold, FontStyle::Italic, FontStyle::Oblique]
            {
                let _ = plotters::style::register_font(name, style, crate::fonts::REGULAR_TTF);
            }
        }
    });
}

fn bounds(lines: &[Line<'_>]) -> Option<(f64, f64, f64, f64)> {
    let mut b = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in lines.iter().flat_map(|l| l.points.iter()) {
        if p.0.is_finite() && p.1.is_finite() {
            b = (b.0.min(p.0), b.1.max(p.0), b.2.min(p.1), b.3.max(p.1));
        }
    }
    (b.0 <= b.1).then_some(b)
}

/// Draw `chart` into a `width`×`height` RGB image.
pub fn render(chart: &Chart<'_>, width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
    register_fonts();
    let (x0, x1, y0, y1) = bounds(&chart.lines).ok_or(PlotError::Empty)?;
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-9) * 0.05;
        (a - d, b + d)
    };
    let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut c = ChartBuilder::on(&root)
            .caption(chart.title, (FONT, 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err)?;
        c.configure_mesh()
            .x_desc(chart.x_label)
            .y_desc(chart.y_label)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(draw_err)?;
        for line in &chart.lines {
            let color = RGBColor(line.color.0, line.color.1, line.color.2);
            let points = line.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite());
            let series = if line.dots {
                c.draw_series(points.map(|p| Circle::new(p, 2, color.filled())))
            } else {
                c.draw_series(LineSeries::new(points, color.stroke_width(2)))
            }
            .map_err(draw_err)?;
            series.label(line.label).legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
        if let Some((x, label)) = &chart.marker {
            let grey = RGBColor(90, 90, 90);
            c.draw_series(LineSeries::new([(*x, y0), (*x, y1)], grey.stroke_width(1)))
                .map_err(draw_err)?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], grey.stroke_width(1))
                });
        }
        c.configure_series_labels()
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

/// Draw `chart` to a PNG file.
pub fn write_png(path: &Path, chart: &Chart<'_>, width: u32, height: u32) -> Result<(), PlotError> {
    let rgb = render(chart, width, height)?;
    Ok(crate::image::write_rgb_png(path, width, height, &rgb)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_lines_and_text_into_the_image() {
        let pts: Vec<(f64, f64)> = (0..50).map(|k| (f64::from(k), f64::from(k * k))).collect();
        let chart = Chart {
            title: "a parabola",
            x_label: "x",
            y_label: "y",
            lines: vec![Line { label: "x²", points: &pts, color: (200, 30, 30), dots: false }],
            marker: Some((10.0, "x = 10".into())),
        };
        let rgb = render(&chart, 400, 300).expect("renders");
        let red = rgb.chunks(3).filter(|p| p[0] > 150 && p[1] < 80 && p[2] < 80).count();
        let dark = rgb.chunks(3).filter(|p| p[0] < 60 && p[1] < 60 && p[2] < 60).count();
        assert!(red > 200, "the curve: {red} red pixels");
        assert!(dark > 500, "axes and text: {dark} dark pixels");
        assert!(render(&Chart { lines: vec![], ..chart }, 100, 100).is_err());
    }
}
