//! The gyros: bias from still periods, the heading trajectory they integrate to, and
//! the paper's open-loop check of bias and scale over turntable steps ("after 10–20
//! seconds of integration, the error was on the order of 0.1 degrees").

use glam::DVec3;

use super::NotCalibrated;
use super::{StillPeriod, TurntableStep, Word};
use crate::attitude::a12;
use crate::sensors::GyroSample;

/// Time trimmed from each end of a still period, s: the rig settles after `still` and
/// may start to move before `moving`.
pub const STILL_TRIM_S: f64 = 0.5;

/// The gyro bias found over still periods.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BiasEstimate {
    /// Mean rate while still, rad/s.
    pub bias_rps: DVec3,
    /// Standard error of that mean per axis, rad/s.
    pub sigma_rps: DVec3,
    /// Samples averaged.
    pub samples: u64,
    /// Time averaged, s.
    pub duration_s: f64,
}

/// The mean gyro rate over the still periods (each trimmed by [`STILL_TRIM_S`]).
pub fn bias_from_still(
    gyro: &[GyroSample],
    still: &[StillPeriod],
) -> Result<BiasEstimate, NotCalibrated> {
    if still.is_empty() {
        return Err(NotCalibrated::NoStill);
    }
    let (mut sum, mut sq, mut n, mut duration) = (DVec3::ZERO, DVec3::ZERO, 0u64, 0.0);
    for p in still {
        let (a, b) = (p.start_s + STILL_TRIM_S, p.end_s - STILL_TRIM_S);
        if b <= a {
            continue;
        }
        duration += b - a;
        let start = gyro.partition_point(|g| g.t_s < a);
        for w in gyro[start..].iter().take_while(|g| g.t_s <= b).map(|g| g.rate_rps) {
            sum += w;
            sq += w * w;
            n += 1;
        }
    }
    bias_from_sums(sum, sq, n, duration)
}

/// The bias from the sums of `n` samples (the viewer's "hold still" capture uses it too).
pub fn bias_from_sums(
    sum: DVec3,
    sum_sq: DVec3,
    n: u64,
    duration_s: f64,
) -> Result<BiasEstimate, NotCalibrated> {
    if n < 100 {
        return Err(NotCalibrated::TooFewStillSamples { samples: n, trim_s: STILL_TRIM_S });
    }
    let nf = n as f64;
    let mean = sum / nf;
    let var = (sum_sq / nf - mean * mean).max(DVec3::ZERO) * (nf / (nf - 1.0));
    Ok(BiasEstimate {
        bias_rps: mean,
        sigma_rps: (var / nf).map(f64::sqrt),
        samples: n,
        duration_s,
    })
}

/// The heading the gyros integrate to: at every gyro sample, ḣ from A₁₂'s heading row
/// (the rates turned into a heading rate with the compass's latest tilt), integrated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Heading, radians, unwrapped, from 0 at the first sample.
    pub heading: Vec<f64>,
    /// Heading rate, rad/s.
    pub rate: Vec<f64>,
}

impl Trajectory {
    /// Linear interpolation of the heading at `t_s`; `None` outside the samples.
    #[must_use]
    pub fn heading_at(&self, t_s: f64) -> Option<f64> {
        interpolate(&self.t, &self.heading, t_s)
    }

    /// The heading rate at `t_s`.
    #[must_use]
    pub fn rate_at(&self, t_s: f64) -> Option<f64> {
        interpolate(&self.t, &self.rate, t_s)
    }

    /// The first time in [t0, t1] at which |rate| exceeds `max_rate_rps` (t1 if none).
    #[must_use]
    pub fn still_until(&self, t0: f64, t1: f64, max_rate_rps: f64) -> f64 {
        let start = self.t.partition_point(|t| *t < t0);
        self.t[start..]
            .iter()
            .zip(&self.rate[start..])
            .take_while(|(t, _)| **t <= t1)
            .find(|(_, r)| r.abs() > max_rate_rps)
            .map_or(t1, |(t, _)| *t)
    }
}

fn interpolate(t: &[f64], v: &[f64], at: f64) -> Option<f64> {
    let (first, last) = (*t.first()?, *t.last()?);
    if at < first || at > last {
        return None;
    }
    let i = t.partition_point(|x| *x <= at).clamp(1, t.len() - 1);
    let (t0, t1) = (t[i - 1], t[i]);
    let f = if t1 > t0 { (at - t0) / (t1 - t0) } else { 0.0 };
    Some(v[i - 1] + f * (v[i] - v[i - 1]))
}

/// The compass latency assumed where one is needed before it is known: for the tilt
/// that turns body rates into heading rates, s (the paper's 92 ms; an error of tens of
/// milliseconds there changes the heading rate only to second order).
pub const PRIOR_LATENCY_S: f64 = 0.092;

/// Integrate the gyros (bias subtracted, scale applied) into a heading trajectory,
/// turning body rates into heading rates with the compass tilt of the same moment (the
/// word received [`PRIOR_LATENCY_S`] later; level before the first).
#[must_use]
pub fn heading_trajectory(
    gyro: &[GyroSample],
    words: &[Word],
    bias_rps: DVec3,
    scale: DVec3,
) -> Trajectory {
    let mut out = Trajectory {
        t: Vec::with_capacity(gyro.len()),
        heading: Vec::with_capacity(gyro.len()),
        rate: Vec::with_capacity(gyro.len()),
    };
    let mut w = 0usize;
    let (mut roll, mut pitch) = (0.0, 0.0);
    let mut h = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for &GyroSample { t_s: t, rate_rps: raw } in gyro {
        while w < words.len() && words[w].t_s <= t + PRIOR_LATENCY_S {
            roll = words[w].roll_rad;
            pitch = words[w].pitch_rad;
            w += 1;
        }
        let omega = (raw - bias_rps) * scale;
        let rate = a12(roll, pitch).row(2).dot(omega);
        if let Some((t0, r0)) = prev {
            let dt = (t - t0).clamp(0.0, 0.1);
            h += 0.5 * (r0 + rate) * dt;
        }
        prev = Some((t, rate));
        out.t.push(t);
        out.heading.push(h);
        out.rate.push(rate);
    }
    out
}

/// Which way the turntable's readings run: +1 clockwise (with heading), −1 against.
#[must_use]
pub fn turntable_sign(heading: &Trajectory, turntable: &[TurntableStep]) -> f64 {
    let mut dot = 0.0;
    for pair in turntable.windows(2) {
        let (p, q) = (&pair[0], &pair[1]);
        if let (Some(a), Some(b)) = (heading.heading_at(p.t_s), heading.heading_at(q.t_s)) {
            dot += (b - a) * (q.reading_deg - p.reading_deg);
        }
    }
    if dot < 0.0 { -1.0 } else { 1.0 }
}

/// The open-loop check over turntable steps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleCheck {
    /// Spans compared.
    pub spans: usize,
    /// Shortest and longest span, s.
    pub min_span_s: f64,
    /// Longest span, s.
    pub max_span_s: f64,
    /// Mean |integrated − table| over the spans, degrees.
    pub mean_abs_error_deg: f64,
    /// Worst |integrated − table|, degrees.
    pub max_abs_error_deg: f64,
    /// What the z scale in force would have to be multiplied by for the whole sweep's
    /// integral to match the table (table ÷ integral).
    pub z_scale_factor: f64,
}

/// Integrate over spans of 10–20 s of turntable steps (the paper's check) and compare
/// with the table's readings.
pub fn scale_check(
    heading: &Trajectory,
    turntable: &[TurntableStep],
) -> Result<ScaleCheck, NotCalibrated> {
    if turntable.len() < 2 {
        return Err(NotCalibrated::TooFewTurntableSteps(turntable.len()));
    }
    let sign = turntable_sign(heading, turntable);
    let mut errors = Vec::new();
    let (mut min_span, mut max_span) = (f64::MAX, 0.0f64);
    for (k, a) in turntable.iter().enumerate() {
        let Some(b) = turntable[k + 1..].iter().find(|b| b.t_s - a.t_s >= 10.0) else {
            break;
        };
        let span = b.t_s - a.t_s;
        if span > 20.0 {
            continue;
        }
        let (Some(ha), Some(hb)) = (heading.heading_at(a.t_s), heading.heading_at(b.t_s)) else {
            continue;
        };
        let table = sign * (b.reading_deg - a.reading_deg);
        errors.push((hb - ha).to_degrees() - table);
        min_span = min_span.min(span);
        max_span = max_span.max(span);
    }
    if errors.is_empty() {
        return Err(NotCalibrated::NoTurntableSpan);
    }
    let (first, last) = (turntable[0], turntable[turntable.len() - 1]);
    let whole_table = sign * (last.reading_deg - first.reading_deg);
    let whole_gyro = match (heading.heading_at(first.t_s), heading.heading_at(last.t_s)) {
        (Some(a), Some(b)) => (b - a).to_degrees(),
        _ => f64::NAN,
    };
    Ok(ScaleCheck {
        spans: errors.len(),
        min_span_s: min_span,
        max_span_s: max_span,
        mean_abs_error_deg: errors.iter().map(|e| e.abs()).sum::<f64>() / errors.len() as f64,
        max_abs_error_deg: errors.iter().fold(0.0, |m, e| m.max(e.abs())),
        z_scale_factor: whole_table / whole_gyro,
    })
}
