//! The compass latency by the paper's method (section 4.2, Figure 7): integrate the gyro
//! heading rate into a heading trajectory; for each temporal shift τ from 0 to 300 ms,
//! the squared difference between it and the compass' heading trajectory; the τ that
//! minimizes it is the latency.
//!
//! Three refinements. The comparison is made in windows of motion 2 s long, each with
//! its own offset removed, so the unknown start of the gyro integral, its slow drift and
//! what is left of the compass distortion do not pull on the answer. A tilt-compensated
//! compass's heading follows its tilt sensor's error (a head that swings accelerates the
//! fluid): to first order by k (δφ cos ψ − δθ sin ψ), k = tan(dip) for a magnetometer,
//! δ the compass's tilt less the gyros' and ψ the magnetic heading; at each shift that
//! term's k is fitted by least squares and its part taken out, so the leak, which moves
//! with the motion, does not pass for latency (k is reported; a compass that does not
//! leak fits k ≈ 0). The minimum is refined below the 1 ms grid by a parabola through
//! it and its neighbours, and its standard error is that of a one-parameter
//! least-squares fit: σ_τ = √(s² / Σ ḣᵢ²), s² the residual variance per word and ḣᵢ the
//! heading rate at each word.

use std::fmt::Write as _;

use super::NotCalibrated;
use super::gyro::Trajectory;
use sightline_core::attitude::wrap_pi;

/// The shifts searched, s (the paper's Figure 7 spans 0–300 ms).
pub const MAX_SHIFT_S: f64 = 0.3;
/// The grid step, s.
pub const STEP_S: f64 = 0.001;
/// Length of one comparison window, s.
pub const WINDOW_S: f64 = 2.0;
/// A window takes part only if the heading turns at least this much in it, degrees.
pub const MIN_WINDOW_TURN_DEG: f64 = 5.0;
/// Only words tilted less than this take part, degrees: a tilted compass's heading
/// leans on its tilt sensor, which motion corrupts (a head-worn rig is nearly level).
pub const MAX_TILT_DEG: f64 = 25.0;
/// A window ends where consecutive words are further apart than this, s.
pub const MAX_WORD_GAP_S: f64 = 0.25;
/// Refuse when the standard error would exceed this, s.
pub const MAX_SIGMA_S: f64 = 0.010;

/// The estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct LatencyEstimate {
    /// The latency, s.
    pub latency_s: f64,
    /// Its standard error, s.
    pub sigma_s: f64,
    /// RMS residual at the minimum, degrees.
    pub residual_deg: f64,
    /// Words compared.
    pub words: usize,
    /// Windows of motion used.
    pub windows: usize,
    /// The curve, as the paper's Figure 7.
    pub curve: Vec<CurvePoint>,
    /// The fitted tilt-to-heading coupling k at the minimum (tan(dip) for a
    /// tilt-compensated magnetometer; about 0 for a compass that does not leak).
    pub tilt_coupling: f64,
}

/// A compass word as the latency takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatencyWord {
    /// Receipt time, s.
    pub t_s: f64,
    /// Calibrated true heading, radians.
    pub heading_rad: f64,
    /// Magnetic heading as measured, radians (the tilt leak's phase).
    pub magnetic_rad: f64,
    /// The compass's roll and pitch (the paper's convention), radians.
    pub roll_rad: f64,
    /// Pitch.
    pub pitch_rad: f64,
    /// Whether the tilt is measured (not a heading-only compass): without it there is no
    /// tilt leak to fit.
    pub tilt: bool,
}

/// Estimate the latency of compass words `compass` against the gyro trajectory
/// `heading`.
pub fn estimate(
    heading: &Trajectory,
    compass: &[LatencyWord],
) -> Result<LatencyEstimate, NotCalibrated> {
    if compass.len() < 10 {
        return Err(NotCalibrated::TooFewWords(compass.len()));
    }
    // Cut the words into windows of motion: at most WINDOW_S long, broken where words
    // are missing (E002 stretches), each turning enough by the gyros.
    let mut windows: Vec<&[LatencyWord]> = Vec::new();
    let mut start = 0;
    for i in 1..=compass.len() {
        let end = i == compass.len()
            || compass[i].t_s - compass[start].t_s >= WINDOW_S
            || compass[i].t_s - compass[i - 1].t_s > MAX_WORD_GAP_S;
        if !end {
            continue;
        }
        let w = &compass[start..i];
        start = i;
        let (t0, t1) = (w[0].t_s, w[w.len() - 1].t_s);
        let a = heading.t.partition_point(|t| *t < t0 - MAX_SHIFT_S);
        let b = heading.t.partition_point(|t| *t <= t1);
        let span = &heading.heading[a..b];
        let turn = span.iter().fold(f64::MAX, |m, &h| m.min(h));
        let turn = span.iter().fold(f64::MIN, |m, &h| m.max(h)) - turn;
        if w.len() >= 8
            && turn.to_degrees() >= MIN_WINDOW_TURN_DEG
            && t0 - MAX_SHIFT_S >= heading.t[0]
        {
            windows.push(w);
        }
    }
    if windows.is_empty() {
        return Err(NotCalibrated::TooLittleMotion {
            window_s: WINDOW_S,
            turn_deg: MIN_WINDOW_TURN_DEG,
        });
    }
    // Per window: the compass minus the shifted gyro heading, about its circular mean
    // (no unwrapping needed), and the tilt leak's regressor, both about their means;
    // then the leak's k fitted over all windows and its part taken out.
    let fit = |shift: f64| -> (f64, f64) {
        let (mut srr, mut srx, mut sxx, mut n) = (0.0, 0.0, 0.0, 0);
        let mut rows: Vec<(f64, f64)> = Vec::with_capacity(64);
        for w in &windows {
            rows.clear();
            rows.extend(w.iter().filter_map(|c| {
                let g = heading.heading_at(c.t_s - shift)?;
                let (roll, pitch) = heading.tilt_at(c.t_s - shift)?;
                let (dr, dp) =
                    if c.tilt { (c.roll_rad - roll, c.pitch_rad - pitch) } else { (0.0, 0.0) };
                let (s, co) = c.magnetic_rad.sin_cos();
                Some((c.heading_rad - g, dr * co - dp * s))
            }));
            if rows.len() < 2 {
                continue;
            }
            let centre = super::circular_mean(rows.iter().map(|r| r.0)).unwrap_or(0.0);
            let m = rows.len() as f64;
            let r_mean = rows.iter().map(|r| wrap_pi(r.0 - centre)).sum::<f64>() / m;
            let x_mean = rows.iter().map(|r| r.1).sum::<f64>() / m;
            for &(r, x) in &rows {
                let (r, x) = (wrap_pi(r - centre) - r_mean, x - x_mean);
                srr += r * r;
                srx += r * x;
                sxx += x * x;
            }
            n += rows.len() - 1;
        }
        if n < 3 {
            return (f64::INFINITY, 0.0);
        }
        let k = if sxx > 0.0 { srx / sxx } else { 0.0 };
        ((srr - k * srx) / (n - 1) as f64, k)
    };
    let cost = |shift: f64| fit(shift).0;
    let steps = (MAX_SHIFT_S / STEP_S).round() as usize;
    let curve: Vec<CurvePoint> = (0..=steps)
        .map(|k| {
            let shift_s = k as f64 * STEP_S;
            CurvePoint { shift_s, mean_sq_deg2: cost(shift_s).to_degrees().to_degrees() }
        })
        .collect();
    let (best, _) = curve.iter().enumerate().fold((0, f64::INFINITY), |(bi, bv), (i, p)| {
        if p.mean_sq_deg2 < bv { (i, p.mean_sq_deg2) } else { (bi, bv) }
    });
    if best == 0 || best == steps {
        return Err(NotCalibrated::EdgeOfSearch {
            at_ms: curve[best].shift_s * 1000.0,
            max_ms: MAX_SHIFT_S * 1000.0,
        });
    }
    // A parabola through the minimum and its neighbours.
    let y = |k: usize| curve[k].mean_sq_deg2;
    let (y0, y1, y2) = (y(best - 1), y(best), y(best + 1));
    let denom = y0 - 2.0 * y1 + y2;
    let offset = if denom > 0.0 { 0.5 * (y0 - y2) / denom } else { 0.0 };
    let latency_s = curve[best].shift_s + offset.clamp(-1.0, 1.0) * STEP_S;
    let (residual_var, tilt_coupling) = fit(latency_s);
    // σ_τ from the heading rates at the compared words, about each window's mean (a
    // steady turn only moves the window's offset, which is removed).
    let mut sum_rate_sq = 0.0;
    let mut words = 0;
    for w in &windows {
        let rates: Vec<f64> = w.iter().filter_map(|c| heading.rate_at(c.t_s - latency_s)).collect();
        if rates.is_empty() {
            continue;
        }
        let mean = rates.iter().sum::<f64>() / rates.len() as f64;
        sum_rate_sq += rates.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>();
        words += rates.len();
    }
    let sigma_s =
        if sum_rate_sq > 0.0 { (residual_var / sum_rate_sq).sqrt() } else { f64::INFINITY };
    if sigma_s > MAX_SIGMA_S {
        return Err(NotCalibrated::Uncertain {
            latency_ms: latency_s * 1000.0,
            sigma_ms: sigma_s * 1000.0,
        });
    }
    Ok(LatencyEstimate {
        latency_s,
        sigma_s,
        residual_deg: residual_var.sqrt().to_degrees(),
        words,
        windows: windows.len(),
        curve,
        tilt_coupling,
    })
}

/// One point of the latency curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    /// The shift of the gyro heading, s.
    pub shift_s: f64,
    /// The mean squared difference of compass and shifted gyro heading, deg².
    pub mean_sq_deg2: f64,
}

/// The curve as a PNG, as the paper's Figure 7, its minimum marked.
pub fn write_curve_png(
    path: &std::path::Path,
    l: &LatencyEstimate,
) -> Result<(), sightline_core::plot::PlotError> {
    let curve: Vec<(f64, f64)> =
        l.curve.iter().map(|p| (p.shift_s * 1000.0, p.mean_sq_deg2)).collect();
    let chart = sightline_core::plot::Chart {
        title: "Compass latency against the gyros (Azuma et al. 1999, Figure 7)",
        x_label: "shift of the gyro heading, ms",
        y_label: "mean squared difference, deg²",
        lines: vec![sightline_core::plot::Line {
            label: "compass vs gyro heading",
            points: &curve,
            color: (30, 90, 200),
            dots: false,
        }],
        marker: Some((l.latency_s * 1000.0, format!("minimum {:.1} ms", l.latency_s * 1000.0))),
    };
    sightline_core::plot::write_png(path, &chart, 900, 560)
}

/// The curve as CSV: `shift_ms,mean_sq_diff_deg2`.
#[must_use]
pub fn curve_csv(curve: &[CurvePoint]) -> String {
    let mut s = String::from("shift_ms,mean_sq_diff_deg2\n");
    for p in curve {
        let _ = writeln!(s, "{:.1},{:.6}", p.shift_s * 1000.0, p.mean_sq_deg2);
    }
    s
}
