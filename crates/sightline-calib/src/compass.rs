//! The compass distortion map (section 4.2): a gross map from a turntable sweep, sampled
//! every 5° and linearly interpolated, refined by sighting known landmarks — the true
//! bearing from the GPS position against the measured heading — with the corrections
//! blended smoothly into the map.
//!
//! - **Turntable.** At each `turntable <reading>` the rig rests level; the compass words
//!   of the rest give the measured heading m (after declination). The table's zero is
//!   unknown, so the corrections c = zero + reading − m are known up to a constant: the
//!   gross map is made zero-mean, and the sightings supply the constant.
//! - **Sightings.** At each `sighting <id>` the line of sight is on the landmark; the
//!   words of the hold that follows give the measured heading. Each counts by the angle
//!   its landmark's position uncertainty subtends ([`super::sightings`]). With a
//!   turntable map, their weighted, robust mean residual is the map's constant (a
//!   sighting too far from the others is reported and left out), and what remains is
//!   blended in with a periodic Gaussian kernel (σ = 20°), each sighting by its weight
//!   against the map's own ([`MAP_SIGMA_DEG`]): no step at 0°/360°, and a loosely known
//!   landmark barely bends it.
//! - **Sightings alone** fit a periodic function of the heading — a Fourier series of
//!   order up to 4, one harmonic per four sightings, with a ridge that grows with the
//!   order — by weighted least squares, refitted without what lies too far off.

use std::f64::consts::TAU;

use super::gyro::{
    DEFAULT_REST_THRESHOLD_DPS, REST_WINDOW_S, RestNoise, Trajectory, turntable_sign,
};
use super::sightings::{self, Sight};
use super::{Collected, circular_mean};
use super::{Sighting, TurntableStep};
use sightline_core::attitude::wrap_pi;
use sightline_core::geo::{Geodetic, LocalNed, Observation, STANDARD_REFRACTION_K};
use sightline_core::landmarks::{LandmarkClass, LandmarkSet};
use sightline_core::profile::CompassMap;

/// The map's spacing, degrees (the paper's 5°).
const STEP_DEG: f64 = CompassMap::STEP_DEG;
/// Words after an event are used from this long after it, s (past any plausible compass
/// latency, so they describe the rest).
pub const SETTLE_S: f64 = 0.35;
/// Fewest words that make a measurement.
pub const MIN_WORDS: usize = 3;
/// A sighting's hold ends where a window of the gyros turns faster than this, °/s (a
/// held head jitters by a few °/s; it turns away at tens).
pub const SIGHTING_THRESHOLD_DPS: f64 = 10.0;
/// Steps left out that the report names one by one.
const MAX_FAULTS_SHOWN: usize = 5;
/// A gap in the sweep wider than this is reported, degrees.
pub const GAP_REPORT_DEG: f64 = 15.0;
/// Width of the sighting blend, degrees.
pub const BLEND_SIGMA_DEG: f64 = 20.0;
/// The turntable map's own uncertainty, degrees (1σ): what a sighting's weight is set
/// against in the blend, so that a lone far landmark (±0.15°) moves the map by about
/// 4/5 of its residual there and a near, loosely surveyed one (±1.5°) by a few %.
pub const MAP_SIGMA_DEG: f64 = 0.3;

/// Highest harmonic a map from sightings alone may have (fewer with fewer sightings:
/// four sightings per harmonic).
pub const MAX_ORDER: usize = 4;
/// Ridge weight of the sightings-alone fit, per sighting and squared harmonic order.
pub const RIDGE: f64 = 0.002;

/// One sighting and what it did.
#[derive(Clone, Debug, PartialEq)]
pub struct SightingResult {
    /// Landmark id.
    pub id: String,
    /// The event's line in the log.
    pub line: u64,
    /// True bearing from the standpoint, radians.
    pub true_bearing_rad: f64,
    /// Measured heading after declination, radians.
    pub measured_rad: f64,
    /// True minus corrected heading with the map before the sightings, radians.
    pub residual_before_rad: f64,
    /// … and with the final map.
    pub residual_after_rad: f64,
    /// Its uncertainty as an angle: the landmark's position uncertainty at its range,
    /// with the aim's, radians (1σ).
    pub sigma_rad: f64,
    /// The landmark's range, m.
    pub range_m: f64,
    /// Left out of the map: too far from what the others say for its uncertainty.
    pub outlier: bool,
}

/// The map and how it was made.
#[derive(Clone, Debug, PartialEq)]
pub struct MapEstimate {
    /// The map.
    pub map: CompassMap,
    /// How it was made, in words.
    pub source: String,
    /// Turntable steps used.
    pub turntable_steps: usize,
    /// The sightings used.
    pub sightings: Vec<SightingResult>,
}

/// Why a rest after an event gave no heading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RestFault {
    /// The gyros say the rig moved before enough words were in.
    Moved {
        /// From the event to the window that moved, s.
        after_s: f64,
        /// That window's mean heading rate, °/s.
        rate_dps: f64,
        /// What a window may read at rest, °/s.
        threshold_dps: f64,
    },
    /// Too few usable compass words in the rest.
    FewWords {
        /// The words there were.
        words: usize,
        /// How long the rest was, s.
        rest_s: f64,
    },
}

impl std::fmt::Display for RestFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::Moved { after_s, rate_dps, threshold_dps } => write!(
                f,
                "the rig moved {after_s:.2} s after it (a {:.0} ms mean of {rate_dps:.2} °/s, where a rest reads under {threshold_dps:.2} °/s) with fewer than {MIN_WORDS} usable compass words in",
                REST_WINDOW_S * 1000.0
            ),
            Self::FewWords { words, rest_s } => write!(
                f,
                "{words} usable compass words in its {rest_s:.2} s rest ({MIN_WORDS} needed)"
            ),
        }
    }
}

/// The circular mean heading (after declination) of the words received from
/// [`SETTLE_S`] after an event at `t` until the rig moves (the gyros' first window of
/// [`REST_WINDOW_S`] over `threshold_rps`) or `t_limit`.
fn measured_heading(
    c: &Collected,
    heading: &Trajectory,
    t: f64,
    t_limit: f64,
    decl_rad: f64,
    threshold_rps: f64,
) -> Result<f64, RestFault> {
    let moved = heading.moves_in(t, t_limit, REST_WINDOW_S, threshold_rps);
    let t1 = moved.map_or(t_limit, |(at, _)| at);
    let t0 = t + SETTLE_S;
    let start = c.words.partition_point(|w| w.t_s < t0);
    let words: Vec<f64> = c.words[start..]
        .iter()
        .take_while(|w| w.t_s <= t1)
        .map(|w| w.heading_rad + decl_rad)
        .collect();
    if words.len() < MIN_WORDS {
        return Err(match moved {
            Some((at, rate)) => RestFault::Moved {
                after_s: at - t,
                rate_dps: rate.to_degrees(),
                threshold_dps: threshold_rps.to_degrees(),
            },
            None => RestFault::FewWords { words: words.len(), rest_s: (t1 - t0).max(0.0) },
        });
    }
    circular_mean(words.into_iter()).ok_or(RestFault::FewWords { words: 0, rest_s: t1 - t0 })
}

/// The end of the rest after an event at `t`: the next event, or `limit_s` later.
fn rest_end(c: &Collected, t: f64, limit_s: f64) -> f64 {
    c.next_event_after(t).map_or(t + limit_s, |n| n.min(t + limit_s))
}

/// Periodic linear interpolation of (heading, value) samples onto the 5° grid.
fn resample(mut points: Vec<(f64, f64)>) -> Vec<f64> {
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    let n = (360.0 / STEP_DEG).round() as usize;
    (0..n)
        .map(|k| {
            let g = (k as f64 * STEP_DEG).to_radians();
            let i = points.partition_point(|p| p.0 <= g);
            let (a, b) = if i == 0 || i == points.len() {
                (points[points.len() - 1], points[0])
            } else {
                (points[i - 1], points[i])
            };
            let span = (b.0 - a.0).rem_euclid(std::f64::consts::TAU);
            let into = (g - a.0).rem_euclid(std::f64::consts::TAU);
            let f = if span > 0.0 { into / span } else { 0.0 };
            (a.1 + f * (b.1 - a.1)).to_degrees()
        })
        .collect()
}

/// The widest gap between sorted headings, radians, and where it starts.
fn widest_gap(headings: &[f64]) -> (f64, f64) {
    let mut h: Vec<f64> = headings.iter().map(|x| x.rem_euclid(std::f64::consts::TAU)).collect();
    h.sort_by(f64::total_cmp);
    let mut best = (0.0, 0.0);
    for (k, &a) in h.iter().enumerate() {
        let b = h[(k + 1) % h.len()];
        let gap = (b - a).rem_euclid(std::f64::consts::TAU);
        let gap = if h.len() == 1 { std::f64::consts::TAU } else { gap };
        if gap > best.0 {
            best = (gap, a);
        }
    }
    best
}

/// Weighted least-squares periodic fit c(h) = a₀ + Σₖ aₖ cos kh + bₖ sin kh, order
/// `order`, each point with its weight.
fn fourier_fit(points: &[(f64, f64)], weights: &[f64], order: usize) -> Vec<f64> {
    let m = 1 + 2 * order;
    let basis = |h: f64| -> Vec<f64> {
        let mut v = vec![1.0];
        for k in 1..=order {
            v.push((k as f64 * h).cos());
            v.push((k as f64 * h).sin());
        }
        v
    };
    // Normal equations with a whisper of ridge, solved by Gaussian elimination.
    let mut a = vec![vec![0.0; m + 1]; m];
    for (&(h, y), &w) in points.iter().zip(weights) {
        let b = basis(h);
        for i in 0..m {
            for j in 0..m {
                a[i][j] += w * b[i] * b[j];
            }
            a[i][m] += w * b[i] * y;
        }
    }
    // Ridge on the harmonics, growing with their order: where sightings leave a gap,
    // the fit stays smooth instead of swinging.
    let total: f64 = weights.iter().sum();
    for (i, row) in a.iter_mut().enumerate().skip(1) {
        let k = i.div_ceil(2) as f64;
        row[i] += RIDGE * total * k * k;
    }
    for col in 0..m {
        let pivot =
            (col..m).max_by(|&x, &y| a[x][col].abs().total_cmp(&a[y][col].abs())).unwrap_or(col);
        a.swap(col, pivot);
        let p = a[col][col];
        if p.abs() < 1e-12 {
            continue;
        }
        for x in &mut a[col][col..] {
            *x /= p;
        }
        let pivot_row = a[col].clone();
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let f = row[col];
                for (x, pv) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * pv;
                }
            }
        }
    }
    let coef: Vec<f64> = (0..m).map(|i| a[i][m]).collect();
    let n = (360.0 / STEP_DEG).round() as usize;
    (0..n)
        .map(|k| {
            let b = basis((k as f64 * STEP_DEG).to_radians());
            b.iter().zip(&coef).map(|(x, c)| x * c).sum::<f64>().to_degrees()
        })
        .collect()
}

/// The turntable's gross map, zero-mean (its constant is the sightings'), and how many of
/// its steps were used. A rest is over where a window of the gyros reads more than
/// `threshold` allows (the still periods' noise).
fn turntable_map(
    c: &Collected,
    heading: &Trajectory,
    decl_rad: f64,
    threshold: f64,
    source: &mut Vec<String>,
    notes: &mut Vec<String>,
) -> (Option<Vec<f64>>, usize) {
    // The turntable's gross map. A rest is over where a window of the gyros reads more
    // than the still periods' noise allows.
    let sign = turntable_sign(heading, &c.turntable);
    let mut steps = Vec::new();
    let mut faults = Vec::new();
    for &TurntableStep { t_s: t, reading_deg: reading, line } in &c.turntable {
        match measured_heading(c, heading, t, rest_end(c, t, 10.0), decl_rad, threshold) {
            Ok(m) => steps.push((m, sign * reading.to_radians())),
            Err(why) => faults.push(format!("line {line} ({reading}°): {why}")),
        }
    }
    if !faults.is_empty() {
        let shown: Vec<&str> = faults.iter().take(MAX_FAULTS_SHOWN).map(String::as_str).collect();
        let more = faults.len().saturating_sub(MAX_FAULTS_SHOWN);
        notes.push(format!(
            "{} of {} turntable steps left out: {}{}",
            faults.len(),
            c.turntable.len(),
            shown.join("; "),
            if more > 0 { format!("; and {more} more") } else { String::new() }
        ));
    }
    let mut grid: Option<Vec<f64>> = None;
    if steps.len() >= 8 {
        // c = zero + reading − m, made zero-mean.
        let raw: Vec<f64> = steps.iter().map(|(m, r)| wrap_pi(r - m)).collect();
        let zero = -circular_mean(raw.iter().copied()).unwrap_or(0.0);
        let points: Vec<(f64, f64)> = steps
            .iter()
            .zip(&raw)
            .map(|(&(m, _), &c)| (m.rem_euclid(std::f64::consts::TAU), wrap_pi(c + zero)))
            .collect();
        let (gap, at) = widest_gap(&points.iter().map(|p| p.0).collect::<Vec<_>>());
        if gap.to_degrees() > GAP_REPORT_DEG {
            notes.push(format!(
                "the turntable sweep has a gap of {:.0}° from {:.0}° (measured): the map is interpolated across it",
                gap.to_degrees(),
                at.to_degrees()
            ));
        }
        grid = Some(resample(points));
        source.push(format!("{} turntable steps (zero-mean gross map)", steps.len()));
    } else if !c.turntable.is_empty() {
        notes.push(format!(
            "turntable map not made: {} usable steps, at least 8 are needed",
            steps.len()
        ));
    }
    (grid, steps.len())
}

/// Where a word counts for the map from natural motion: the gyros' heading rate below
/// this, °/s (the compass's latency, about 0.1 s, then shifts it by under 0.2°).
const MOTION_MAX_RATE_DPS: f64 = 2.0;
/// How far back from its receipt a word's rig must have held still, tenths of a second.
const MOTION_LOOK_BACK_STEPS: u8 = 3;
/// The least words and the least spread of headings the map from natural motion needs.
const MOTION_MIN_WORDS: usize = 200;
/// The widest gap of measured headings it bridges, degrees.
const MOTION_MAX_GAP_DEG: f64 = 90.0;
/// Harmonics of the map from natural motion (hard iron gives the first, soft iron the
/// second; a tilt-compensated compass's levelling a little of the third).
const MOTION_ORDER: usize = 3;
/// Its Huber threshold, degrees (a local disturbance, a word of a moving head).
const MOTION_HUBER_DEG: f64 = 1.0;

/// The map from natural motion, zero-mean (its constant is the sightings'): where there
/// is no turntable, the gyros' integrated heading stands in for the table's readings.
/// Each word taken while the head held still (the gyros' rate under
/// [`MOTION_MAX_RATE_DPS`]) says `gyro heading − measured heading = c(measured) + a +
/// b t`: the map `c` (harmonics up to [`MOTION_ORDER`]), the unknown start `a` and what
/// is left of the gyro bias `b`, fitted by least squares with Huber weights.
fn motion_map(
    c: &Collected,
    heading: &Trajectory,
    decl_rad: f64,
    source: &mut Vec<String>,
    notes: &mut Vec<String>,
) -> Option<Vec<f64>> {
    let max_rate = MOTION_MAX_RATE_DPS.to_radians();
    let mut points: Vec<(f64, f64, f64, f64)> = c
        .words
        .iter()
        .filter_map(|w| {
            // Still over the word's own moment too (it describes up to a few tenths of a
            // second before its receipt).
            let still = (0..=MOTION_LOOK_BACK_STEPS).all(|k| {
                let at = w.t_s - f64::from(k) * 0.1;
                heading.rate_at(at).is_some_and(|r| r.abs() < max_rate)
            });
            let h = heading.heading_at(w.t_s)?;
            still.then(|| (w.t_s, (w.heading_rad + decl_rad).rem_euclid(TAU), h, h))
        })
        .collect();
    if points.len() < MOTION_MIN_WORDS {
        notes.push(format!(
            "no map from natural motion: {} compass words while the head held still, at least {MOTION_MIN_WORDS} are needed",
            points.len()
        ));
        return None;
    }
    let (gap, at) = widest_gap(&points.iter().map(|p| p.1).collect::<Vec<_>>());
    if gap.to_degrees() > MOTION_MAX_GAP_DEG {
        notes.push(format!(
            "no map from natural motion: the rig did not turn through all headings (a gap of {:.0}° from {:.0}°, measured; at most {MOTION_MAX_GAP_DEG:.0}° is bridged)",
            gap.to_degrees(),
            at.to_degrees()
        ));
        return None;
    }
    // gyro − measured, wrapped about its circular mean; time from the first word.
    let t0 = points[0].0;
    let raw: Vec<f64> = points.iter().map(|&(_, m, h, _)| wrap_pi(h - m)).collect();
    let mean = circular_mean(raw.iter().copied()).unwrap_or(0.0);
    for (p, r) in points.iter_mut().zip(&raw) {
        p.2 = wrap_pi(r - mean);
    }
    // The regressors: the start, the bias left (per 100 s), the gyro's scale error (per
    // turn of its own integrated heading), the harmonics.
    let basis = |t: f64, m: f64, h: f64| {
        let mut v = vec![1.0, (t - t0) / 100.0, h / TAU];
        for k in 1..=MOTION_ORDER {
            let k = k as f64;
            v.push((k * m).cos());
            v.push((k * m).sin());
        }
        v
    };
    let n = 3 + 2 * MOTION_ORDER;
    let mut weights = vec![1.0; points.len()];
    let mut coef = vec![0.0; n];
    for _ in 0..5 {
        let (mut a, mut b) = (vec![vec![0.0; n]; n], vec![0.0; n]);
        for (&(t, m, y, h), &w) in points.iter().zip(&weights) {
            let x = basis(t, m, h);
            for i in 0..n {
                for j in 0..n {
                    a[i][j] += w * x[i] * x[j];
                }
                b[i] += w * x[i] * y;
            }
        }
        coef = sightline_core::linalg::solve_dyn(a, b)?;
        let k = MOTION_HUBER_DEG.to_radians();
        for (&(t, m, y, h), w) in points.iter().zip(weights.iter_mut()) {
            let fit: f64 = basis(t, m, h).iter().zip(&coef).map(|(x, c)| x * c).sum();
            let e = (y - fit).abs();
            *w = if e <= k { 1.0 } else { k / e };
        }
    }
    let grid: Vec<f64> = (0..(360.0 / STEP_DEG).round() as usize)
        .map(|k| {
            let m = (k as f64 * STEP_DEG).to_radians();
            // The harmonics alone: zero-mean, as the turntable's gross map.
            basis(t0, m, 0.0)[3..]
                .iter()
                .zip(&coef[3..])
                .map(|(x, c)| x * c)
                .sum::<f64>()
                .to_degrees()
        })
        .collect();
    source.push(format!(
        "natural motion: {} compass words while the head held still against the gyros' heading (zero-mean, harmonics to {MOTION_ORDER}; the gyros drifted {:+.3}°/s and read {:+.2} % of their turns off)",
        points.len(),
        (coef[1] / 100.0).to_degrees(),
        100.0 * coef[2] / TAU
    ));
    Some(grid)
}

/// The centre sightings in `c` of landmarks in `site`, seen from `standpoint`, each with
/// the uncertainty of its landmark's position as an angle. (Pixel sightings align the
/// display, `super::alignment`; the centre's set the map.)
fn sightings_of(
    c: &Collected,
    heading: &Trajectory,
    decl_rad: f64,
    threshold: f64,
    (site, standpoint): (Option<&LandmarkSet>, Option<Geodetic>),
    notes: &mut Vec<String>,
) -> Vec<Sight> {
    let mut sightings: Vec<Sight> = Vec::new();
    if c.sightings.iter().all(|s| s.pixel.is_some()) {
        return sightings;
    }
    let Some(eye) = standpoint else {
        notes.push(
            "sightings not used: no GPS fix and no standpoint in the landmark file".to_owned(),
        );
        return sightings;
    };
    let frame = LocalNed::new(eye);
    for Sighting { t_s: t, id, line, .. } in c.sightings.iter().filter(|s| s.pixel.is_none()) {
        let landmark =
            site.and_then(|s| s.get(id)).filter(|l| l.class != LandmarkClass::Standpoint);
        let (seen, uncertainty_m) = match landmark {
            Some(l) => (frame.observe(&l.position, STANDARD_REFRACTION_K), l.uncertainty_m),
            None if id.eq_ignore_ascii_case(SUN) => match sun_seen(c, &eye, *t) {
                Ok(seen) => (seen, None),
                Err(why) => {
                    notes.push(format!("sighting of the sun (line {line}) skipped: {why}"));
                    continue;
                }
            },
            None => {
                notes.push(match site {
                    Some(site) => format!(
                        "sighting of {id:?} (line {line}) skipped: no such landmark in {}",
                        site.source
                    ),
                    None => format!("sighting of {id:?} (line {line}) skipped: no landmark file"),
                });
                continue;
            }
        };
        // A hand or a head holds a landmark with jitter: a sighting's rest ends where
        // the head turns away.
        let held = threshold.max(SIGHTING_THRESHOLD_DPS.to_radians());
        match measured_heading(c, heading, *t, rest_end(c, *t, 3.0), decl_rad, held) {
            Ok(m) => sightings.push(Sight::new(id, *line, &seen, m, uncertainty_m)),
            Err(why) => notes.push(format!("sighting of {id:?} (line {line}) skipped: {why}")),
        }
    }
    sightings
}

/// The name a sighting of the sun goes by (`event sighting sun`): the crosshair on its
/// centre, its direction from the ephemeris at the GPS's time.
pub const SUN: &str = "sun";

/// The sun as seen from `eye` at the log's `t_s` (its centre, refraction applied), or
/// why not.
fn sun_seen(c: &Collected, eye: &Geodetic, t_s: f64) -> Result<Observation, String> {
    let unix = c
        .unix_s_at(t_s)
        .ok_or("the log gives no UTC time (no RMC sentence with a date and a time of day)")?;
    let sun = sightline_core::sun::position(eye, unix);
    let min = -sightline_core::sun::refraction_rad(0.0);
    if sun.elevation_rad < min {
        return Err(format!(
            "the sun was {:.1}° below the horizon then",
            -sun.elevation_rad.to_degrees()
        ));
    }
    let (a, e) = (sun.azimuth_rad, sun.apparent_elevation_rad);
    Ok(Observation {
        bearing_rad: a,
        geometric_elevation_rad: sun.elevation_rad,
        elevation_rad: e,
        range_m: f64::INFINITY,
        apparent_direction_ned: glam::DVec3::new(e.cos() * a.cos(), e.cos() * a.sin(), -e.sin()),
    })
}

/// Build the map from the turntable steps and the sightings in `c`.
pub fn estimate_map(
    c: &Collected,
    heading: &Trajectory,
    noise: Option<RestNoise>,
    decl_rad: f64,
    site: Option<&LandmarkSet>,
    standpoint: Option<Geodetic>,
    notes: &mut Vec<String>,
) -> Option<MapEstimate> {
    let threshold = noise.map_or(DEFAULT_REST_THRESHOLD_DPS.to_radians(), |n| n.threshold_rps());
    let mut source = Vec::new();
    let (mut grid, steps) = turntable_map(c, heading, decl_rad, threshold, &mut source, notes);
    if grid.is_none() && c.turntable.is_empty() {
        grid = motion_map(c, heading, decl_rad, &mut source, notes);
    }
    let mut sightings = sightings_of(c, heading, decl_rad, threshold, (site, standpoint), notes);
    if c.sightings.iter().all(|s| s.pixel.is_some()) {
        notes.push(
            "no sightings: the map has no absolute reference".to_owned()
                + if grid.is_some() {
                    " (the turntable map is zero-mean; its constant is unknown)"
                } else {
                    ""
                },
        );
    }
    let map_at = |grid: &[f64], h: f64| {
        CompassMap { step_deg: STEP_DEG, correction_deg: grid.to_vec(), tilt_terms: None }
            .correction_rad(h)
    };
    let before: Vec<f64> = sightings
        .iter()
        .map(|s| {
            wrap_pi(
                s.bearing_rad
                    - (s.measured_rad + grid.as_deref().map_or(0.0, |g| map_at(g, s.measured_rad))),
            )
        })
        .collect();
    let sigmas: Vec<f64> = sightings.iter().map(|s| s.sigma_rad).collect();
    let grid = match (grid, sightings.is_empty()) {
        (None, true) => return None,
        (Some(g), true) => g,
        (Some(mut g), false) => {
            // The constant from the sightings, weighted by their uncertainty and robust
            // to a bad landmark; then the rest blended in locally, each sighting by its
            // weight against the turntable map's own.
            let (offset, outliers) = sightings::robust_offset(&before, &sigmas);
            for v in &mut g {
                *v += offset.to_degrees();
            }
            let sigma = BLEND_SIGMA_DEG.to_radians();
            let prior = 1.0 / MAP_SIGMA_DEG.to_radians().powi(2);
            for (k, v) in g.iter_mut().enumerate() {
                let h = (k as f64 * STEP_DEG).to_radians();
                let (mut num, mut den) = (0.0, prior);
                for ((s, e), out) in sightings.iter().zip(&before).zip(&outliers) {
                    if *out {
                        continue;
                    }
                    let d = wrap_pi(h - s.measured_rad);
                    let w = (-0.5 * (d / sigma).powi(2)).exp() / s.sigma_rad.powi(2);
                    num += w * wrap_pi(e - offset);
                    den += w;
                }
                *v += (num / den).to_degrees();
            }
            for (s, out) in sightings.iter_mut().zip(&outliers) {
                s.outlier = *out;
            }
            source.push(format!(
                "{} sightings: their weighted mean residual {:+.2}° sets the constant, the rest blended in by weight",
                sightings.len(),
                offset.to_degrees()
            ));
            g
        }
        (None, false) => {
            let order = ((sightings.len() - 1) / 4).min(MAX_ORDER);
            let points: Vec<(f64, f64)> =
                sightings.iter().zip(&before).map(|(s, e)| (s.measured_rad, *e)).collect();
            let (fit, outliers) =
                sightings::robust_fit(&points, &sigmas, |p, w| fourier_fit(p, w, order));
            for (s, out) in sightings.iter_mut().zip(&outliers) {
                s.outlier = *out;
            }
            source.push(format!(
                "{} sightings alone: a periodic fit of order {order}, weighted by their uncertainty",
                sightings.len()
            ));
            fit
        }
    };
    let left_out: Vec<String> = sightings
        .iter()
        .zip(&before)
        .filter(|(s, _)| s.outlier)
        .map(|(s, e)| s.outlier_note(*e))
        .collect();
    notes.extend(left_out);
    let map = CompassMap { step_deg: STEP_DEG, correction_deg: grid, tilt_terms: None };
    let results = sightings
        .into_iter()
        .zip(before)
        .map(|(s, e)| SightingResult {
            residual_after_rad: wrap_pi(
                s.bearing_rad - (s.measured_rad + map.correction_rad(s.measured_rad)),
            ),
            id: s.id,
            line: s.line,
            true_bearing_rad: s.bearing_rad,
            measured_rad: s.measured_rad,
            residual_before_rad: e,
            sigma_rad: s.sigma_rad,
            range_m: s.range_m,
            outlier: s.outlier,
        })
        .collect();
    Some(MapEstimate { map, source: source.join("; "), turntable_steps: steps, sightings: results })
}
