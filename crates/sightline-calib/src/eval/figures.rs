//! The evaluation's figures (`sightline eval --plots DIR`): the paper's Figures 9–11
//! (heading and roll, fused against the raw compass, with the truth), the registration
//! error over time per mode, and, where the log supports them, the latency curve
//! (Figure 7) and the compass map with the sightings — calibrated from the same walk.

use std::path::{Path, PathBuf};

use super::{Evaluation, FrameRecord, RunResult};
use crate as calib;
use sightline_core::landmarks::LandmarkSet;
use sightline_core::plot::{Chart, Line, PlotError, write_png};
use sightline_tracker::{FilterKind, Mode};

/// The paper's figures show seconds, not hours: at most this much is drawn, s.
const SPAN_S: f64 = 60.0;

/// One value of a frame, degrees.
type Series = fn(&FrameRecord) -> f64;

/// A figure's size, pixels.
const SIZE: (u32, u32) = (1000, 560);

fn chart<'a>(title: &'a str, x: &'a str, y: &'a str, lines: Vec<Line<'a>>) -> Chart<'a> {
    Chart { title, x_label: x, y_label: y, lines, marker: None }
}

fn line<'a>(label: &'a str, points: &'a [(f64, f64)], color: (u8, u8, u8)) -> Line<'a> {
    Line { label, points, color, dots: false }
}

/// Angles unwrapped so that a line across north stays one line.
fn unwrapped(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    for k in 1..v.len() {
        let d = (v[k].1 - v[k - 1].1 + 180.0).rem_euclid(360.0) - 180.0;
        v[k].1 = v[k - 1].1 + d;
    }
    v
}

/// Write the figures into `dir`; the paths written.
pub fn write(
    dir: &Path,
    evaluation: &Evaluation,
    site: &LandmarkSet,
) -> Result<Vec<PathBuf>, PlotError> {
    let mut written = Vec::new();
    let results = &evaluation.runs;
    let find = |mode: Mode| {
        results
            .iter()
            .find(|r| r.mode == mode && (mode != Mode::Stabilized || r.filter == FilterKind::Paper))
    };
    if let (Some(raw), Some(fused)) = (find(Mode::Raw), find(Mode::Stabilized)) {
        let t0 = fused.frames.first().map_or(0.0, |f| f.t_s);
        let span = |r: &RunResult, f: fn(&FrameRecord) -> f64| -> Vec<(f64, f64)> {
            let points = r.frames.iter().take_while(|x| x.t_s - t0 <= SPAN_S);
            unwrapped(points.map(|x| (x.t_s, f(x))).collect())
        };
        let figures: [(&str, &str, Series, Series); 2] = [
            (
                "heading.png",
                "Heading: fused (paper filter) against the raw compass (Figures 10–11)",
                |x| x.true_heading_deg,
                |x| x.heading_deg,
            ),
            (
                "roll.png",
                "Roll: fused (paper filter) against the raw compass (Figure 9)",
                |x| x.true_roll_deg,
                |x| x.roll_deg,
            ),
        ];
        for (name, title, truth, shown) in figures {
            let (tr, cr, fr) = (span(fused, truth), span(raw, shown), span(fused, shown));
            let path = dir.join(name);
            let lines = vec![
                line("truth", &tr, (40, 40, 40)),
                line("raw compass (as displayed)", &cr, (220, 60, 40)),
                line("fused, predicted to display", &fr, (30, 90, 200)),
            ];
            write_png(&path, &chart(title, "time, s", "degrees", lines), SIZE.0, SIZE.1)?;
            written.push(path);
        }
    }
    let series: Vec<(String, Vec<(f64, f64)>)> = results
        .iter()
        .map(|r| {
            let label = if r.mode == Mode::Stabilized {
                format!("stabilized ({})", r.filter)
            } else {
                r.mode.to_string()
            };
            let points = r.frames.iter().filter(|f| f.median_error_deg.is_finite());
            (label, points.map(|f| (f.t_s, f.median_error_deg)).collect())
        })
        .collect();
    if series.iter().any(|s| !s.1.is_empty()) {
        let colors = [(220, 60, 40), (230, 150, 20), (30, 90, 200), (40, 160, 80), (140, 60, 170)];
        let lines = series.iter().zip(colors).map(|((l, p), c)| line(l, p, c)).collect();
        let path = dir.join("registration.png");
        let title = "Registration error per frame (median over landmarks in view)";
        write_png(&path, &chart(title, "time, s", "degrees", lines), SIZE.0, SIZE.1)?;
        written.push(path);
    }
    // What calibration can say about this log.
    let Some(collected) = &evaluation.collected else {
        return Ok(written);
    };
    let (_, report) = calib::calibrate(collected, Some(site), &calib::Options::default());
    if let Some(l) = &report.latency {
        let path = dir.join("latency.png");
        calib::latency::write_curve_png(&path, l)?;
        written.push(path);
    }
    if let Some(m) = &report.map {
        let step = m.map.step_deg;
        let map: Vec<(f64, f64)> =
            (m.map.correction_deg.iter().enumerate()).map(|(k, c)| (k as f64 * step, *c)).collect();
        let sightings: Vec<(f64, f64)> = m
            .sightings
            .iter()
            .map(|s| {
                let residual =
                    sightline_core::attitude::wrap_pi(s.true_bearing_rad - s.measured_rad);
                (s.measured_rad.to_degrees().rem_euclid(360.0), residual.to_degrees())
            })
            .collect();
        let path = dir.join("compass-map.png");
        let lines = vec![
            line("map", &map, (30, 90, 200)),
            Line { dots: true, ..line("sightings", &sightings, (220, 60, 40)) },
        ];
        let title = "Compass map: correction against measured heading, with the sightings";
        let x = "measured heading (after declination), degrees";
        write_png(&path, &chart(title, x, "true − measured, degrees", lines), SIZE.0, SIZE.1)?;
        written.push(path);
    }
    Ok(written)
}
