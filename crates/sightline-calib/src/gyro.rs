//! The gyros: bias from still periods, the heading trajectory they integrate to, and
//! the paper's open-loop check of bias and scale over turntable steps ("after 10–20
//! seconds of integration, the error was on the order of 0.1 degrees").

use glam::DVec3;

use super::NotCalibrated;
use super::{StillPeriod, TurntableStep, Word};
use sightline_core::attitude::a12;
use sightline_sensors::GyroSample;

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
    /// TCM2 roll and pitch (the paper's convention), radians: the gyros' integral held to
    /// the compass words' tilt over 20 s, to set the words' own tilt against.
    pub roll: Vec<f64>,
    /// Pitch, likewise.
    pub pitch: Vec<f64>,
}

impl Trajectory {
    /// Linear interpolation of the heading at `t_s`; `None` outside the samples.
    #[must_use]
    pub fn heading_at(&self, t_s: f64) -> Option<f64> {
        interpolate(&self.t, &self.heading, t_s)
    }

    /// The integrated (roll, pitch) at `t_s`.
    #[must_use]
    pub fn tilt_at(&self, t_s: f64) -> Option<(f64, f64)> {
        Some((interpolate(&self.t, &self.roll, t_s)?, interpolate(&self.t, &self.pitch, t_s)?))
    }

    /// The heading rate at `t_s`.
    #[must_use]
    pub fn rate_at(&self, t_s: f64) -> Option<f64> {
        interpolate(&self.t, &self.rate, t_s)
    }

    /// The mean heading rate over [t0, t1] (the heading's change over the span), rad/s.
    #[must_use]
    pub fn mean_rate(&self, t0: f64, t1: f64) -> Option<f64> {
        let (a, b) = (self.heading_at(t0)?, self.heading_at(t1)?);
        (t1 > t0).then(|| (b - a) / (t1 - t0))
    }

    /// Where the rig starts to move in [t0, t1]: the first window of `rest.window_s`
    /// whose mean heading rate exceeds `threshold_rps`, with that rate; `None` if it rests
    /// throughout.
    #[must_use]
    pub fn moves_in(
        &self,
        t0: f64,
        t1: f64,
        window_s: f64,
        threshold_rps: f64,
    ) -> Option<(f64, f64)> {
        let mut a = t0;
        while a + window_s <= t1 + 1e-9 {
            let rate = self.mean_rate(a, a + window_s)?;
            if rate.abs() > threshold_rps {
                return Some((a, rate));
            }
            // (Times too large to step by a window end the scan.)
            if a + window_s <= a {
                break;
            }
            a += window_s;
        }
        None
    }
}

/// How still the gyros read at rest, from the still periods: the heading rate's spread
/// over windows of [`REST_WINDOW_S`] (what rest detection compares a window against) and
/// per sample (the noise density, for the report).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RestNoise {
    /// The standard deviation of the windows' mean heading rates, rad/s.
    pub window_sigma_rps: f64,
    /// The standard deviation of single samples' heading rates, rad/s.
    pub sample_sigma_rps: f64,
    /// The gyro rate, Hz (samples per second over the still periods).
    pub rate_hz: f64,
    /// Windows measured.
    pub windows: usize,
}

impl RestNoise {
    /// The heading rate's noise density, rad/s/√Hz (sample σ over √rate).
    #[must_use]
    pub fn density_rps_rthz(&self) -> f64 {
        self.sample_sigma_rps / self.rate_hz.max(1e-9).sqrt()
    }

    /// What a rest's window may read without the rig having moved: [`REST_SIGMAS`]
    /// times the windows' spread, and never less than [`MIN_REST_THRESHOLD_DPS`] (what is
    /// left of a bias that wanders after the still period).
    #[must_use]
    pub fn threshold_rps(&self) -> f64 {
        (REST_SIGMAS * self.window_sigma_rps).max(MIN_REST_THRESHOLD_DPS.to_radians())
    }
}

/// The window rest detection averages the gyros over, s: long enough that the noise of
/// an ordinary MEMS gyro (0.1 °/s/√Hz: 3 °/s per sample at 1 kHz) averages to 0.3 °/s,
/// short against a turntable step.
pub const REST_WINDOW_S: f64 = 0.1;
/// A window reading more than this many of the still periods' window σ has moved.
pub const REST_SIGMAS: f64 = 5.0;
/// The least rest threshold, °/s.
pub const MIN_REST_THRESHOLD_DPS: f64 = 1.0;
/// The rest threshold where the log has no still period to measure the noise in, °/s.
pub const DEFAULT_REST_THRESHOLD_DPS: f64 = 2.0;

/// The gyros' noise at rest over the still periods (each trimmed by [`STILL_TRIM_S`]);
/// `None` without two windows of still.
#[must_use]
pub fn rest_noise(heading: &Trajectory, still: &[StillPeriod]) -> Option<RestNoise> {
    let (mut means, mut sq, mut n, mut span) = (Vec::new(), 0.0, 0u64, 0.0);
    let (Some(&first), Some(&last)) = (heading.t.first(), heading.t.last()) else {
        return None;
    };
    for p in still {
        // Trimmed, and within the samples (a period that ends at 1e300 s has windows
        // only where there are samples).
        let (a, b) = ((p.start_s + STILL_TRIM_S).max(first), (p.end_s - STILL_TRIM_S).min(last));
        let mut w = a;
        while w + REST_WINDOW_S <= b {
            means.extend(heading.mean_rate(w, w + REST_WINDOW_S));
            if w + REST_WINDOW_S <= w {
                break;
            }
            w += REST_WINDOW_S;
        }
        let start = heading.t.partition_point(|t| *t < a);
        let end = heading.t.partition_point(|t| *t <= b);
        let rates = heading.rate.get(start..end).unwrap_or_default();
        if rates.len() > 1 {
            let mean = rates.iter().sum::<f64>() / rates.len() as f64;
            sq += rates.iter().map(|r| (r - mean) * (r - mean)).sum::<f64>();
            n += rates.len() as u64;
            span += b - a;
        }
    }
    if means.len() < 2 || n < 2 {
        return None;
    }
    let m = means.iter().sum::<f64>() / means.len() as f64;
    let var = means.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (means.len() - 1) as f64;
    Some(RestNoise {
        window_sigma_rps: var.sqrt(),
        sample_sigma_rps: (sq / (n - 1) as f64).sqrt(),
        rate_hz: n as f64 / span,
        windows: means.len(),
    })
}

/// Linear interpolation of `v` (sampled at times `t`) at `at`; `None` outside them.
pub(super) fn interpolate(t: &[f64], v: &[f64], at: f64) -> Option<f64> {
    let (first, last) = (*t.first()?, *t.last()?);
    if at < first || at > last {
        return None;
    }
    if t.len() < 2 {
        return v.first().copied();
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
        roll: Vec::with_capacity(gyro.len()),
        pitch: Vec::with_capacity(gyro.len()),
    };
    let mut w = 0usize;
    // The tilt (r, p): integrated from the gyros and pulled toward each compass word's
    // tilt over 20 s, so that neither a word's fluid error (which swings with the
    // motion) nor the gyros' drift turns the heading rate or passes for the tilt; the
    // heading from 0.
    let (mut tilt, mut started) = (glam::DVec2::ZERO, false);
    let mut h = 0.0;
    let mut prev: Option<(f64, f64)> = None;
    for &GyroSample { t_s: t, rate_rps: raw, .. } in gyro {
        while w < words.len() && words[w].t_s <= t + PRIOR_LATENCY_S {
            if !words[w].tilt {
                // A heading-only compass: the gyros' tilt from level, as it starts.
                started = true;
                w += 1;
                continue;
            }
            let seen = glam::DVec2::new(words[w].roll_rad, words[w].pitch_rad);
            // Far from the word (the integral lost, or a long E002 stretch behind): start
            // again from it.
            let far = (seen - tilt).abs().max_element() > TILT_RESET_RAD;
            tilt = if started && !far { tilt + (seen - tilt) * TILT_GAIN } else { seen };
            started = true;
            w += 1;
        }
        let omega = (raw - bias_rps) * scale;
        // (ṙ, ṗ, ḣ) from the printed A₁₂.
        let rates = a12(tilt.x, tilt.y) * omega;
        let rate = rates.z;
        if let Some((t0, r0)) = prev {
            let dt = (t - t0).clamp(0.0, 0.1);
            h += 0.5 * (r0 + rate) * dt;
            tilt += glam::DVec2::new(rates.x, rates.y) * dt;
        }
        prev = Some((t, rate));
        out.t.push(t);
        out.heading.push(h);
        out.rate.push(rate);
        out.roll.push(tilt.x);
        out.pitch.push(tilt.y);
    }
    out
}

/// How far each compass word pulls the gyros' tilt toward its own: one word of the
/// TCM2's 16 a second over a 20 s time constant (shorter ones follow the fluid's
/// errors, and the latency the tilt leak is fitted against comes out low).
const TILT_GAIN: f64 = 1.0 / (16.0 * 20.0);

/// Where the gyros' tilt lies this far from a word's, it starts again from the word,
/// radians (10°: beyond what a fluid tilt sensor's lag and the head's accelerations give).
const TILT_RESET_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;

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

/// The gyros' z scale from a turntable's steps: each step's move (between two events,
/// from the first window of [`REST_WINDOW_S`] whose mean rate passes `threshold_rps` to
/// the last, a window of rest added on either side) integrated, less the bias of the
/// rests on either side, and set against the table's reading. Only the moves are
/// integrated — a fraction of a second each — where a whole sweep's integral would hold
/// minutes of the bias's wander (and a one-way sweep cannot tell the bias from the
/// scale).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepScale {
    /// What the z scale in force must be multiplied by (table ÷ integral, least squares
    /// over the steps).
    pub z_factor: f64,
    /// Its standard error.
    pub sigma: f64,
    /// Steps used.
    pub steps: usize,
    /// RMS of the steps' integrals less the table (after the factor), degrees.
    pub residual_deg: f64,
}

/// The z scale from `turntable` steps against the gyro `heading` (bias and the scale in
/// force applied).
pub fn step_scale(
    heading: &Trajectory,
    turntable: &[TurntableStep],
    threshold_rps: f64,
) -> Result<StepScale, NotCalibrated> {
    if turntable.len() < 2 {
        return Err(NotCalibrated::TooFewTurntableSteps(turntable.len()));
    }
    let sign = turntable_sign(heading, turntable);
    let mut pairs: Vec<(f64, f64)> = Vec::new();
    for pair in turntable.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let table = sign * (b.reading_deg - a.reading_deg).to_radians();
        if table.abs() < 1e-6 {
            continue;
        }
        // The move's windows: where the mean rate passes the threshold.
        let (mut first, mut last) = (None, None);
        let mut w = a.t_s;
        let end = b.t_s.min(heading.t.last().copied().unwrap_or(f64::NEG_INFINITY));
        while w + REST_WINDOW_S <= end + 1e-9 {
            if heading.mean_rate(w, w + REST_WINDOW_S).is_some_and(|r| r.abs() > threshold_rps) {
                first.get_or_insert(w);
                last = Some(w + REST_WINDOW_S);
            }
            if w + REST_WINDOW_S <= w {
                break;
            }
            w += REST_WINDOW_S;
        }
        let (Some(t0), Some(t1)) = (first, last) else { continue };
        let (t0, t1) = ((t0 - REST_WINDOW_S).max(a.t_s), (t1 + REST_WINDOW_S).min(b.t_s));
        // The bias of the moment, from the rests on either side of the move (the still
        // period's has wandered since, and a tenth of a degree per second is 1 % of a
        // 5° step in half a second).
        let rest_s = (t0 - a.t_s) + (b.t_s - t1);
        let (Some(ha), Some(h0), Some(h1), Some(hb)) = (
            heading.heading_at(a.t_s),
            heading.heading_at(t0),
            heading.heading_at(t1),
            heading.heading_at(b.t_s),
        ) else {
            continue;
        };
        if rest_s < 4.0 * REST_WINDOW_S {
            continue;
        }
        let local_bias = ((h0 - ha) + (hb - h1)) / rest_s;
        pairs.push((h1 - h0 - local_bias * (t1 - t0), table));
    }
    if pairs.len() < 2 {
        return Err(NotCalibrated::TooFewTurntableSteps(pairs.len()));
    }
    let sxx: f64 = pairs.iter().map(|p| p.0 * p.0).sum();
    let sxy: f64 = pairs.iter().map(|p| p.0 * p.1).sum();
    if sxx <= 0.0 {
        return Err(NotCalibrated::TooFewTurntableSteps(0));
    }
    let z_factor = sxy / sxx;
    let n = pairs.len() as f64;
    let ss: f64 = pairs.iter().map(|p| (p.1 - z_factor * p.0).powi(2)).sum();
    let s2 = ss / (n - 1.0);
    Ok(StepScale {
        z_factor,
        sigma: (s2 / sxx).sqrt(),
        steps: pairs.len(),
        residual_deg: (ss / n).sqrt().to_degrees(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_z_scale_comes_from_the_turntable_moves_despite_a_wandering_bias() {
        // 40 steps of 5°, each a 0.3 s move and 2 s of rest, through a gyro reading 1 %
        // fast, its bias wandering from 0 to 0.1 °/s over the sweep (the still period's
        // long gone): the integral of the whole sweep is off by 4.6°; the moves give
        // the scale to a tenth of a per cent.
        let (rate, rest_s, move_s) = (1000.0, 2.0, 0.3);
        let mut traj = Trajectory {
            t: Vec::new(),
            heading: Vec::new(),
            rate: Vec::new(),
            roll: Vec::new(),
            pitch: Vec::new(),
        };
        let mut steps = Vec::new();
        let (mut t, mut h) = (0.0f64, 0.0f64);
        let span = 40.0 * (rest_s + move_s);
        for k in 0..=40 {
            let start = t;
            for (phase, is_move) in [(rest_s, false), (move_s, true)] {
                let moving = is_move && k < 40;
                let n = (phase * rate) as usize;
                for _ in 0..n {
                    let bias = 0.1f64.to_radians() * t / span;
                    let truth = if moving {
                        // A raised-cosine move of 5° over move_s.
                        let s = (t - start - rest_s) / move_s;
                        5f64.to_radians() / move_s * (1.0 - (std::f64::consts::TAU * s).cos())
                    } else {
                        0.0
                    };
                    let measured = 1.01 * truth + bias;
                    h += measured / rate;
                    traj.t.push(t);
                    traj.heading.push(h);
                    traj.rate.push(measured);
                    traj.roll.push(0.0);
                    traj.pitch.push(0.0);
                    t += 1.0 / rate;
                }
                if !is_move {
                    // The event halfway through the rest.
                    steps.push(TurntableStep {
                        t_s: start + 0.5 * rest_s,
                        reading_deg: 5.0 * f64::from(k),
                        line: 0,
                    });
                }
            }
        }
        let z = step_scale(&traj, &steps, 1f64.to_radians()).expect("scale");
        assert_eq!(z.steps, 40);
        assert!((z.z_factor - 1.0 / 1.01).abs() < 0.001, "{z:?}");
        // The whole sweep's integral (the open-loop check's factor) is off by the bias.
        let whole = (traj.heading[traj.heading.len() - 1] - traj.heading[0]).to_degrees();
        assert!((whole - 1.01 * 200.0).abs() > 4.0, "{whole}");
    }
}
