//! The live plots: strip charts of Figures 9–11 drawn with egui's painter.

use std::collections::VecDeque;

use egui::Color32;

use sightline_live::{Live, Plots};

/// One series of a strip chart: name, colour, points (time, value), drawn as a line
/// or as dots.
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Colour.
    pub color: Color32,
    /// (t, value) points, in time order.
    pub points: &'a [[f64; 2]],
    /// Dots (the 16 Hz compass) rather than a line.
    pub dots: bool,
}

/// A strip chart of the last `window_s` seconds ending at `t_end_s`: grid, axis
/// labels, the series and a legend, drawn with egui's painter. (egui_plot 0.38 is
/// built against egui 0.37, so using it would put two eguis in the binary.)
pub fn strip_chart_ui(
    ui: &mut egui::Ui,
    title: &str,
    height: f32,
    t_end_s: f64,
    window_s: f64,
    series: &[Series<'_>],
) {
    let (rect, _) =
        ui.allocate_exact_size(egui::vec2(ui.available_width(), height), egui::Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_stroke(
        rect,
        2.0,
        egui::Stroke::new(1.0, Color32::from_gray(60)),
        egui::StrokeKind::Inside,
    );
    let t0 = t_end_s - window_s;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for p in s.points.iter().filter(|p| p[0] >= t0) {
            lo = lo.min(p[1]);
            hi = hi.max(p[1]);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(0.5);
    let (lo, hi) = (lo - pad, hi + pad);
    let plot = rect.shrink2(egui::vec2(4.0, 4.0)).with_min_x(rect.min.x + 44.0);
    let x = |t: f64| plot.min.x + ((t - t0) / window_s) as f32 * plot.width();
    let y = |v: f64| plot.max.y - ((v - lo) / (hi - lo)) as f32 * plot.height();
    // Grid: about four horizontal lines at round values.
    let step = {
        let raw = (hi - lo) / 4.0;
        let mag = 10f64.powf(raw.log10().floor());
        [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(raw)
    };
    let grid = egui::Stroke::new(1.0, Color32::from_gray(45));
    let font = egui::FontId::proportional(10.0);
    let mut v = (lo / step).ceil() * step;
    while v <= hi {
        painter.line_segment([egui::pos2(plot.min.x, y(v)), egui::pos2(plot.max.x, y(v))], grid);
        painter.text(
            egui::pos2(rect.min.x + 2.0, y(v)),
            egui::Align2::LEFT_CENTER,
            format!("{v:.*}", usize::from(step < 1.0)),
            font.clone(),
            Color32::from_gray(150),
        );
        v += step;
    }
    for s in series {
        let visible = s.points.iter().filter(|p| p[0] >= t0 && p[0] <= t_end_s);
        if s.dots {
            // Two triangles a dot: a software rasterizer pays about 2 µs per triangle.
            for p in visible {
                let c = egui::pos2(x(p[0]), y(p[1]));
                painter.rect_filled(
                    egui::Rect::from_center_size(c, egui::vec2(3.0, 3.0)),
                    0.0,
                    s.color,
                );
            }
        } else {
            let pts = decimate(visible.map(|p| egui::pos2(x(p[0]), y(p[1]))));
            if pts.len() > 1 {
                painter.add(egui::Shape::line(pts, egui::Stroke::new(1.5, s.color)));
            }
        }
    }
    let mut lx = plot.min.x + 6.0;
    painter.text(
        egui::pos2(lx, rect.min.y + 4.0),
        egui::Align2::LEFT_TOP,
        title,
        egui::FontId::proportional(11.0),
        Color32::WHITE,
    );
    lx += 8.0 + 7.0 * title.len() as f32;
    for s in series {
        painter.text(
            egui::pos2(lx, rect.min.y + 4.0),
            egui::Align2::LEFT_TOP,
            s.name,
            font.clone(),
            s.color,
        );
        lx += 10.0 + 6.0 * s.name.len() as f32;
    }
}

/// At most two points per pixel column (its first and its extreme), so a line costs
/// what the chart is wide, not what the series is long, and keeps its spikes.
fn decimate(points: impl Iterator<Item = egui::Pos2>) -> Vec<egui::Pos2> {
    let mut out: Vec<egui::Pos2> = Vec::new();
    let mut column: Option<(i32, usize)> = None;
    for p in points {
        let c = p.x.floor() as i32;
        match column {
            Some((col, start)) if col == c => {
                // Keep the column's first point and the one farthest from it.
                let first = out[start];
                if out.len() == start + 1 {
                    out.push(p);
                } else if (p.y - first.y).abs() > (out[start + 1].y - first.y).abs() {
                    out[start + 1] = p;
                }
            }
            _ => {
                column = Some((c, out.len()));
                out.push(p);
            }
        }
    }
    out
}

/// The live plots: heading and roll, compass against the displayed estimate (and the
/// truth), as the paper's Figures 9–11; and the registration error.
pub fn plots_ui(ui: &mut egui::Ui, live: &Live) {
    let plots = &live.plots;
    let reference = plots.fused_heading.back().map_or(0.0, |p| p[1]);
    let unwrap = |s: &VecDeque<[f64; 2]>| -> Vec<[f64; 2]> {
        s.iter().map(|p| [p[0], Plots::near(p[1], reference)]).collect()
    };
    let v = |s: &VecDeque<[f64; 2]>| -> Vec<[f64; 2]> { s.iter().copied().collect() };
    let height = (ui.available_height() / 3.0 - 8.0).max(60.0);
    let compass = Color32::from_rgb(255, 150, 40);
    let fused = Color32::from_rgb(80, 170, 255);
    let truth = Color32::from_rgb(120, 220, 120);
    let t_end = plots.fused_heading.back().map_or(live.now_s, |p| p[0]);
    let w = plots.window_s;
    let (ch, fh, th) =
        (unwrap(&plots.compass_heading), unwrap(&plots.fused_heading), unwrap(&plots.true_heading));
    let heading = [
        Series { name: "compass", color: compass, points: &ch, dots: true },
        Series { name: "displayed", color: fused, points: &fh, dots: false },
        Series { name: "truth", color: truth, points: &th, dots: false },
    ];
    strip_chart_ui(ui, "heading °", height, t_end, w, &heading);
    ui.add_space(6.0);
    let (cr, fr, tr) = (v(&plots.compass_roll), v(&plots.fused_roll), v(&plots.true_roll));
    let roll = [
        Series { name: "compass", color: compass, points: &cr, dots: true },
        Series { name: "displayed", color: fused, points: &fr, dots: false },
        Series { name: "truth", color: truth, points: &tr, dots: false },
    ];
    strip_chart_ui(ui, "roll °", height, t_end, w, &roll);
    ui.add_space(6.0);
    let e = v(&plots.error);
    let error = [Series { name: "peak", color: Color32::WHITE, points: &e, dots: false }];
    strip_chart_ui(ui, "registration error °", height, t_end, w, &error);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_two_points_a_column_and_the_spikes() {
        // 1000 points over 100 pixels, a spike at x = 50.5.
        let pts = (0..1000).map(|k| {
            let x = k as f32 * 0.1;
            let y = if k == 505 { 90.0 } else { 10.0 };
            egui::pos2(x, y)
        });
        let out = decimate(pts);
        assert!(out.len() <= 200, "{}", out.len());
        assert!(out.iter().any(|p| (p.y - 90.0).abs() < 1e-6), "the spike survives");
        assert!(out.windows(2).all(|w| w[0].x <= w[1].x), "in order");
    }
}
