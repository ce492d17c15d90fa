//! The compass's tilt, from head motion: how late its tilt sensor settles, how far its
//! tilt error leaks into its heading, and how its distortion changes with tilt.
//!
//! - **The tilt sensor's lag.** A fluid inclinometer settles to the apparent vertical
//!   as a first-order lag. For each time constant τ from 0 to [`MAX_LAG_S`], the gyros'
//!   tilt ([`Trajectory`], which holds no lag) is passed through that lag and compared,
//!   at each word's moment, with the word's own tilt, in windows of tilt motion 2 s long
//!   with each window's offset removed (as the latency's windows are); the τ with the
//!   least squared difference, refined by a parabola, is the lag.
//! - **The heading's tilt terms.** In the same kind of windows (heading or tilt
//!   motion), the compass's heading less the gyros' is fitted by least squares to five
//!   regressors, each about its window's mean: the tilt leak k (δφ cos ψ − δθ sin ψ) (δ
//!   the word's tilt less the gyros', ψ the magnetic heading: [`super::latency`] fits the
//!   same k) and the first-order change of the distortion with tilt, θ sin ψ, θ cos ψ,
//!   φ sin ψ, φ cos ψ (θ, φ the word's pitch and roll, ψ its heading after declination;
//!   a vertical hard-iron part seen tilted gives these). The last four need tilt at
//!   several headings: nods at four headings 90° apart give it.
//!
//! Both need the rig tilted and moving in tilt: head nods and rolls at a few headings
//! (the simulated calibration run ends with them).

use super::NotCalibrated;
use super::gyro::{Trajectory, interpolate};
use super::latency::{LatencyWord, MAX_TILT_DEG, MAX_WORD_GAP_S, WINDOW_S};
use sightline_core::attitude::wrap_pi;

/// The longest tilt-sensor lag searched, s.
pub const MAX_LAG_S: f64 = 0.6;
/// The lag's grid step, s.
pub const LAG_STEP_S: f64 = 0.005;
/// A window takes part in the lag fit only if the gyros' tilt spans this much in it,
/// degrees.
pub const MIN_WINDOW_TILT_DEG: f64 = 2.0;
/// The tilt terms are fitted only where each of their regressors spreads at least this
/// much about the windows' means over [`MIN_TERM_WORDS`] words (RMS), degrees: less,
/// and they would fit noise.
pub const MIN_TERM_SPREAD_DEG: f64 = 2.0;
/// Words of that spread.
pub const MIN_TERM_WORDS: f64 = 100.0;

/// What the fit found.
#[derive(Clone, Debug, PartialEq)]
pub struct TiltFit {
    /// The tilt sensor's first-order lag, s.
    pub lag_s: f64,
    /// The RMS tilt residual at that lag and without one, degrees.
    pub tilt_residual_deg: f64,
    /// Without a lag.
    pub tilt_residual_unlagged_deg: f64,
    /// Words and windows the lag was fitted on.
    pub lag_words: usize,
    /// What the gyros' x and y scales in force would be multiplied by (fitted with the
    /// lag: the tilt the gyros integrate against the tilt the compass settles to). A
    /// check: the head's accelerations move the fluid as well, which makes it uncertain
    /// by a per cent or more.
    pub gyro_x_factor: f64,
    /// The y scale's.
    pub gyro_y_factor: f64,
    /// Windows.
    pub lag_windows: usize,
    /// The tilt leak k.
    pub coupling: f64,
    /// The tilt terms (the profile's `[compass_map] tilt_terms`, corrections: true minus
    /// measured), or `None` where the log has too little tilt at too few headings.
    pub terms: Option<[f64; 4]>,
    /// RMS heading residual after the fit, and with the leak alone, degrees.
    pub heading_residual_deg: f64,
    /// With the leak alone.
    pub heading_residual_leak_only_deg: f64,
    /// Words the heading terms were fitted on.
    pub heading_words: usize,
}

/// Consecutive runs of words at most [`WINDOW_S`] long, broken at gaps, with at least
/// 8 words, tilted less than [`MAX_TILT_DEG`] and with their tilt measured.
fn windows(words: &[LatencyWord]) -> Vec<&[LatencyWord]> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=words.len() {
        let end = i == words.len()
            || words[i].t_s - words[start].t_s >= WINDOW_S
            || words[i].t_s - words[i - 1].t_s > MAX_WORD_GAP_S
            || !words[i].tilt;
        if !end {
            continue;
        }
        let w = &words[start..i];
        start = i;
        let level = |c: &LatencyWord| {
            c.tilt && c.pitch_rad.abs().max(c.roll_rad.abs()) <= MAX_TILT_DEG.to_radians()
        };
        if w.len() >= 8 && w.iter().all(level) {
            out.push(w);
        }
    }
    out
}

/// The gyros' roll and pitch through a first-order lag of `lag_s`, at every trajectory
/// sample.
fn lagged(traj: &Trajectory, lag_s: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut roll, mut pitch) =
        (Vec::with_capacity(traj.t.len()), Vec::with_capacity(traj.t.len()));
    let mut state: Option<(f64, f64)> = None;
    let mut prev_t = f64::NAN;
    for (k, &t) in traj.t.iter().enumerate() {
        let x = (traj.roll[k], traj.pitch[k]);
        let s = match state {
            Some((r, p)) if lag_s > 0.0 => {
                let a = 1.0 - (-((t - prev_t).max(0.0)) / lag_s).exp();
                (r + a * (x.0 - r), p + a * (x.1 - p))
            }
            _ => x,
        };
        state = Some(s);
        prev_t = t;
        roll.push(s.0);
        pitch.push(s.1);
    }
    (roll, pitch)
}

/// How the words in `windows` compare with the gyros' tilt through a lag of `lag_s`.
#[derive(Clone, Copy, Debug, Default)]
struct LagFit {
    /// Mean squared residual, radians², each window about its own mean, after the
    /// gyro scales below.
    cost: f64,
    /// Words compared.
    words: usize,
    /// What the x (roll) and y (pitch) gyro scales in force must be multiplied by.
    x_factor: f64,
    /// Pitch's.
    y_factor: f64,
}

/// The fit of a lag of `lag_s` over `windows`: each axis's residual (the word's tilt
/// less the lagged gyros') regressed on the lagged gyros' tilt, both less the window's
/// straight line in time — a gyro that reads 1 % fast moves the gyros' tilt 1 % too far
/// — so the lag's search and the x and y scales are fitted together.
fn lag_fit(traj: &Trajectory, windows: &[&[LatencyWord]], latency_s: f64, lag_s: f64) -> LagFit {
    let (roll, pitch) = lagged(traj, lag_s);
    let at = |t: f64| Some((interpolate(&traj.t, &roll, t)?, interpolate(&traj.t, &pitch, t)?));
    // Per axis (roll, pitch): Σ r², Σ r x, Σ x².
    let mut sums = [[0.0f64; 3]; 2];
    let (mut n, mut dof) = (0usize, 0usize);
    let mut rows: Vec<(f64, [(f64, f64); 2])> = Vec::with_capacity(64);
    for w in windows {
        rows.clear();
        rows.extend(w.iter().filter_map(|c| {
            let seen = c.t_s - latency_s;
            let (r, p) = at(seen)?;
            Some((seen, [(wrap_pi(c.roll_rad - r), r), (c.pitch_rad - p, p)]))
        }));
        if rows.len() < 4 {
            continue;
        }
        // Each variable less its window's straight line in time: the offset, and the
        // ramp a bias left over gives the gyros' tilt over two seconds.
        let m = rows.len() as f64;
        let t_mean = rows.iter().map(|r| r.0).sum::<f64>() / m;
        let stt: f64 = rows.iter().map(|r| (r.0 - t_mean).powi(2)).sum();
        let detrend = |values: &[f64]| -> Vec<f64> {
            let mean = values.iter().sum::<f64>() / m;
            let slope = if stt > 0.0 {
                rows.iter().zip(values).map(|(r, v)| (r.0 - t_mean) * (v - mean)).sum::<f64>() / stt
            } else {
                0.0
            };
            rows.iter().zip(values).map(|(r, v)| v - mean - slope * (r.0 - t_mean)).collect()
        };
        for (axis, s) in sums.iter_mut().enumerate() {
            let r = detrend(&rows.iter().map(|row| row.1[axis].0).collect::<Vec<_>>());
            let x = detrend(&rows.iter().map(|row| row.1[axis].1).collect::<Vec<_>>());
            for (r, x) in r.iter().zip(&x) {
                s[0] += r * r;
                s[1] += r * x;
                s[2] += x * x;
            }
        }
        n += rows.len();
        dof += rows.len() - 2;
    }
    if dof < 3 {
        return LagFit { cost: f64::INFINITY, ..LagFit::default() };
    }
    let slope = |s: &[f64; 3]| if s[2] > 0.0 { s[1] / s[2] } else { 0.0 };
    let (cx, cy) = (slope(&sums[0]), slope(&sums[1]));
    let left = sums[0][0] - cx * sums[0][1] + sums[1][0] - cy * sums[1][1];
    LagFit {
        cost: left.max(0.0) / (2 * dof - 2) as f64,
        words: n,
        x_factor: 1.0 + cx,
        y_factor: 1.0 + cy,
    }
}

/// The windows in which the gyros' tilt spans [`MIN_WINDOW_TILT_DEG`] or more.
fn tilt_windows<'a>(
    traj: &Trajectory,
    all: &[&'a [LatencyWord]],
    latency_s: f64,
) -> Vec<&'a [LatencyWord]> {
    all.iter()
        .copied()
        .filter(|w| {
            let (t0, t1) = (w[0].t_s - latency_s, w[w.len() - 1].t_s - latency_s);
            let a = traj.t.partition_point(|t| *t < t0);
            let b = traj.t.partition_point(|t| *t <= t1);
            let span = |v: &[f64]| {
                let s = &v[a..b];
                s.iter().fold(f64::MIN, |m, &x| m.max(x))
                    - s.iter().fold(f64::MAX, |m, &x| m.min(x))
            };
            b > a && span(&traj.pitch).max(span(&traj.roll)) >= MIN_WINDOW_TILT_DEG.to_radians()
        })
        .collect()
}

/// Fit the tilt sensor's lag and the heading's tilt terms of `words` (calibrated
/// headings, latency `latency_s`) against the gyro trajectory `traj`; `decl_rad` turns
/// a word's magnetic heading into the measured heading the map is indexed by.
pub fn estimate(
    traj: &Trajectory,
    words: &[LatencyWord],
    latency_s: f64,
    decl_rad: f64,
) -> Result<TiltFit, NotCalibrated> {
    let all = windows(words);
    let tilted = tilt_windows(traj, &all, latency_s);
    if tilted.is_empty() {
        return Err(NotCalibrated::TooLittleTilt {
            window_s: WINDOW_S,
            tilt_deg: MIN_WINDOW_TILT_DEG,
        });
    }
    // The lag: the grid, then a parabola through the least and its neighbours.
    let steps = (MAX_LAG_S / LAG_STEP_S).round() as usize;
    let curve: Vec<f64> = (0..=steps)
        .map(|k| lag_fit(traj, &tilted, latency_s, k as f64 * LAG_STEP_S).cost)
        .collect();
    let best = curve.iter().enumerate().fold(0, |b, (i, c)| if *c < curve[b] { i } else { b });
    if best == steps {
        return Err(NotCalibrated::EdgeOfSearch {
            at_ms: MAX_LAG_S * 1000.0,
            max_ms: MAX_LAG_S * 1000.0,
        });
    }
    let lag_s = if best == 0 {
        0.0
    } else {
        let (y0, y1, y2) = (curve[best - 1], curve[best], curve[best + 1]);
        let denom = y0 - 2.0 * y1 + y2;
        let offset = if denom > 0.0 { 0.5 * (y0 - y2) / denom } else { 0.0 };
        (best as f64 + offset.clamp(-1.0, 1.0)) * LAG_STEP_S
    };
    let fit = lag_fit(traj, &tilted, latency_s, lag_s);
    // The heading: five regressors about each window's mean, every window of motion.
    let mut ata = [[0.0f64; 5]; 5];
    let mut atb = [0.0f64; 5];
    let mut yy = 0.0;
    let mut heading_words = 0;
    let mut rows: Vec<(f64, [f64; 5])> = Vec::with_capacity(64);
    for w in &all {
        rows.clear();
        rows.extend(w.iter().filter_map(|c| {
            let seen = c.t_s - latency_s;
            let g = traj.heading_at(seen)?;
            let (roll, pitch) = traj.tilt_at(seen)?;
            let (sm, cm) = c.magnetic_rad.sin_cos();
            let (sr, cr) = (c.magnetic_rad + decl_rad).sin_cos();
            let leak = wrap_pi(c.roll_rad - roll) * cm - (c.pitch_rad - pitch) * sm;
            let x = [leak, c.pitch_rad * sr, c.pitch_rad * cr, c.roll_rad * sr, c.roll_rad * cr];
            Some((c.heading_rad - g, x))
        }));
        if rows.len() < 2 {
            continue;
        }
        let centre = super::circular_mean(rows.iter().map(|r| r.0)).unwrap_or(0.0);
        let m = rows.len() as f64;
        let y_mean = rows.iter().map(|r| wrap_pi(r.0 - centre)).sum::<f64>() / m;
        let mut x_mean = [0.0; 5];
        for r in &rows {
            for (i, v) in r.1.iter().enumerate() {
                x_mean[i] += v / m;
            }
        }
        for r in &rows {
            let y = wrap_pi(r.0 - centre) - y_mean;
            let x: [f64; 5] = std::array::from_fn(|i| r.1[i] - x_mean[i]);
            yy += y * y;
            for i in 0..5 {
                atb[i] += x[i] * y;
                for j in 0..5 {
                    ata[i][j] += x[i] * x[j];
                }
            }
        }
        heading_words += rows.len();
    }
    if heading_words < 10 {
        return Err(NotCalibrated::TooFewWords(heading_words));
    }
    let n = heading_words as f64;
    // The leak alone, and with the terms where the log tilts enough at enough headings.
    let k_only = if ata[0][0] > 0.0 { atb[0] / ata[0][0] } else { 0.0 };
    let leak_only = (yy - k_only * atb[0]).max(0.0) / n;
    let spread = MIN_TERM_SPREAD_DEG.to_radians();
    let enough = (1..5).all(|i| ata[i][i] >= MIN_TERM_WORDS * spread * spread);
    let full = enough.then(|| super::solve(ata, atb)).flatten();
    let (coupling, terms, residual) = match full {
        Some(c) => {
            let explained: f64 = (0..5).map(|i| c[i] * atb[i]).sum();
            // Corrections are true minus measured: the residual's terms, negated.
            (c[0], Some([-c[1], -c[2], -c[3], -c[4]]), (yy - explained).max(0.0) / n)
        }
        None => (k_only, None, leak_only),
    };
    Ok(TiltFit {
        lag_s,
        tilt_residual_deg: fit.cost.sqrt().to_degrees(),
        tilt_residual_unlagged_deg: curve[0].sqrt().to_degrees(),
        lag_words: fit.words,
        gyro_x_factor: fit.x_factor,
        gyro_y_factor: fit.y_factor,
        lag_windows: tilted.len(),
        coupling,
        terms,
        heading_residual_deg: residual.sqrt().to_degrees(),
        heading_residual_leak_only_deg: leak_only.sqrt().to_degrees(),
        heading_words,
    })
}
