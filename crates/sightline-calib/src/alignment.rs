//! The display's alignment to the sensors (the boresight) and its field of view, from
//! sightings — a SPAAM-style calibration (Tuceryan and Navab 2000: the user puts a
//! cursor on known landmarks at several places in the view, and the projection is
//! solved from the pairs).
//!
//! Each sighting says a landmark was seen at a place in the view: the centre
//! (`sighting <id>`) or a clicked pixel (`sighting <id> <u> <v> <w> <h>`). The sensors'
//! tilt at that moment is the gyros' trajectory held to the compass words' tilt over the
//! still moments around it (each word taken at the moment its fluid describes, and only
//! once the fluid has settled: [`tilt_at`]). The display's ray through the pixel,
//! `R(0, pitch, roll) · (1, (u − W/2)/f, (v − H/2)/f)` with `f = (W/2)/tan(hfov/2)`,
//! turned by the sensors' tilt, must rise at the landmark's apparent elevation — which no
//! heading error touches, so neither the compass map nor the gyros' heading drift plays
//! a part. A ray's azimuth is not used: between clicks it would lean on the gyros'
//! heading, whose wandering bias (a few hundredths of a degree per second) passes for a
//! roll.
//!
//! The pitch comes from all sightings; the roll — the
//! elevation changing across the view — and the field of view — the elevation changing
//! down it — need pixel sightings spread across the view (corners and edges). Each
//! landmark clicked more than once gets its own elevation constant, held to 0 by the
//! uncertainty of its survey (a prior of that σ), so a loosely surveyed landmark's
//! error, common to its clicks, bends neither; a centre sighting's σ counts it.
//! A display's yaw against the sensors cannot be told from the compass map's constant
//! (the sightings that would show it set the map), so it stays 0 and the map absorbs
//! it: the report says so. Residuals beyond [`HUBER_SIGMAS`] σ get Huber's falling
//! weight; beyond [`OUTLIER_SIGMAS`], they are left out and named.

use glam::DVec3;

use super::collect::{Pixel, Sighting, Word};
use super::compass::SIGHTING_THRESHOLD_DPS;
use super::gyro::Trajectory;
use super::sightings::{HUBER_SIGMAS, OUTLIER_SIGMAS};
use sightline_core::attitude::{EulerZyx, Tcm2Angles, wrap_pi};
use sightline_core::geo::{Geodetic, LocalNed, STANDARD_REFRACTION_K};
use sightline_core::landmarks::{DEFAULT_UNCERTAINTY_M, LandmarkClass, LandmarkSet};

/// What a fit of the display must pass before it is written, degrees: the tilt at the
/// sightings carries systematic errors its σ does not show (the gyros' x and y biases
/// wander after the still period) — on the hard preset's seeds 1–20 the fits missed by
/// up to 0.30° in pitch, 0.35° in roll and 0.56° in field of view (README), and a square
/// display's centre sightings gave a pitch of −0.30° ± 0.05° (seed 3) — so a smaller
/// pitch, roll or field-of-view change is told but not written (the display is taken
/// as square on its sensors, its field of view as drawn). It must also lie beyond three
/// of its σ.
pub const SYSTEMATIC_DEG: f64 = 0.6;

/// Whether a fitted value `value` (degrees, against what it would otherwise be) with
/// standard error `sigma_deg` is worth writing: beyond [`SYSTEMATIC_DEG`] and three σ.
#[must_use]
pub fn worth_writing(value_deg: f64, sigma_deg: f64) -> bool {
    value_deg.abs() > SYSTEMATIC_DEG.max(3.0 * sigma_deg)
}

/// A click's error, pixels (1σ): a cursor put on a distant landmark by hand.
pub const CLICK_SIGMA_PX: f64 = 2.0;
/// The tilt sensor's own error left after averaging a hold, degrees (1σ): the floor of
/// an elevation residual's uncertainty.
pub const TILT_FLOOR_DEG: f64 = 0.03;
/// The still moments around a sighting are looked for this far either side of it, s.
pub const HOLD_S: f64 = 2.0;
/// A word whose fluid moment lies this close before the motion after a still span is not
/// taken, s (the motion's first accelerations come before the gyros' rate shows it).
pub const END_MARGIN_S: f64 = 0.1;
/// Fewest compass words a sighting's tilt is taken from.
pub const MIN_WORDS: usize = 3;
/// Pixel sightings needed to fit the roll or the field of view.
pub const MIN_PIXEL_SIGHTINGS: usize = 6;
/// The roll is fitted only where the clicks span at least this much of the image's half
/// width across (from the leftmost to the rightmost), the field of view only where they
/// span this much of its half height down.
pub const MIN_SPREAD: f64 = 0.4;

/// One sighting as the fit takes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Aim {
    /// Landmark id.
    pub id: String,
    /// The event's line in the log.
    pub line: u64,
    /// Where it was clicked (`None`: the centre).
    pub pixel: Option<Pixel>,
    /// The landmark's apparent elevation from the standpoint, radians.
    pub elevation_rad: f64,
    /// The sensors' ZYX pitch and roll at the sighting, radians.
    pub pitch_rad: f64,
    /// Likewise.
    pub roll_rad: f64,
    /// The elevation residual's uncertainty from the tilt and the click, radians (1σ).
    pub sigma_el_rad: f64,
    /// … and from the landmark's position (its uncertainty taken as large in height as
    /// across, at its range), radians (1σ): common to its clicks.
    pub landmark_sigma_rad: f64,
}

/// One sighting's residual after the fit.
#[derive(Clone, Debug, PartialEq)]
pub struct Residual {
    /// The sighting.
    pub aim: Aim,
    /// True minus fitted elevation of its ray, radians.
    pub elevation_rad: f64,
    /// The residual as a distance in the image, pixels (at the fitted field of view).
    pub px: f64,
    /// Left out: too far from the fit for its uncertainty.
    pub outlier: bool,
}

/// What a profile takes of a fit (`None`: not written, the display taken as square on
/// its sensors in that angle, its field of view as drawn).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Written {
    /// The display's pitch, degrees.
    pub pitch_deg: Option<f64>,
    /// Its roll, degrees.
    pub roll_deg: Option<f64>,
    /// Its field of view, degrees.
    pub hfov_deg: Option<f64>,
}

/// What the fit found.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignmentFit {
    /// The display's pitch against the sensors, radians.
    pub pitch_rad: f64,
    /// Its standard error.
    pub pitch_sigma_rad: f64,
    /// The display's roll, where fitted (pixel sightings spread across the view).
    pub roll_rad: Option<f64>,
    /// Its standard error.
    pub roll_sigma_rad: Option<f64>,
    /// The horizontal field of view, where fitted.
    pub hfov_rad: Option<f64>,
    /// Its standard error.
    pub hfov_sigma_rad: Option<f64>,
    /// Each sighting's residual.
    pub residuals: Vec<Residual>,
    /// RMS of the residuals kept, pixels.
    pub rms_px: f64,
    /// What of it a profile takes ([`AlignmentFit::decide`]).
    pub written: Written,
}

impl AlignmentFit {
    /// Decide what a profile takes of the fit (into [`AlignmentFit::written`]): each
    /// value beyond [`SYSTEMATIC_DEG`] and three σ (the field of view's change from
    /// `nominal_hfov_deg`, what the clicks were made through), each smaller one named in
    /// `notes`; nothing where the fit lies beyond what a profile may hold (±45°,
    /// 1–170°), with a note.
    pub fn decide(&mut self, nominal_hfov_deg: f64, notes: &mut Vec<String>) {
        let deg = f64::to_degrees;
        let (pitch, roll) = (deg(self.pitch_rad), self.roll_rad.map(deg));
        let hfov = self.hfov_rad.map(deg);
        let max = sightline_core::profile::Alignment::MAX_DEG;
        self.written = Written::default();
        if pitch.abs() > max
            || roll.is_some_and(|r| r.abs() > max)
            || hfov
                .is_some_and(|h| !sightline_core::profile::DisplayCal::HFOV_RANGE_DEG.contains(&h))
        {
            notes.push(format!(
                "display alignment not written: the fit (pitch {pitch:.1}°, roll {}, field of view {}) lies beyond what a profile may hold (±{max}°, 1–170°) — sightings of the wrong landmark?",
                roll.map_or_else(|| "not fitted".to_owned(), |r| format!("{r:.1}°")),
                hfov.map_or_else(|| "not fitted".to_owned(), |h| format!("{h:.1}°"))
            ));
            return;
        }
        let mut keep = |what: &str, v: f64, sigma: f64| {
            let worth = worth_writing(v, sigma);
            if !worth {
                notes.push(format!(
                    "display {what} {v:+.2}° ± {sigma:.2}° not written: within {SYSTEMATIC_DEG}° or 3σ, what the tilt's systematic errors could make of a square display"
                ));
            }
            worth
        };
        let written = Written {
            pitch_deg: keep("pitch", pitch, deg(self.pitch_sigma_rad)).then_some(pitch),
            roll_deg: roll
                .zip(self.roll_sigma_rad)
                .and_then(|(r, s)| keep("roll", r, deg(s)).then_some(r)),
            hfov_deg: hfov.zip(self.hfov_sigma_rad).and_then(|(h, s)| {
                keep("field of view change", h - nominal_hfov_deg, deg(s)).then_some(h)
            }),
        };
        self.written = written;
    }
}

/// Where the still moments around `t` begin and end: the gyros' trajectory turning
/// (heading, pitch or roll) slower than `threshold_rps` over each 50 ms, at most
/// [`HOLD_S`] either side.
fn still_around(traj: &Trajectory, t: f64, threshold_rps: f64) -> (f64, f64) {
    let step = 0.05;
    let at = |t: f64| -> Option<DVec3> {
        let (r, p) = traj.tilt_at(t)?;
        Some(DVec3::new(traj.heading_at(t)?, p, r))
    };
    let moving = |a: f64, b: f64| match (at(a), at(b)) {
        (Some(x), Some(y)) => (y - x).length() / (b - a).abs() > threshold_rps,
        _ => true,
    };
    let (mut t0, mut t1) = (t, t);
    // (At times too large to step by `step`, the hold is the moment itself.)
    while t - t0 < HOLD_S && t0 - step < t0 && !moving(t0 - step, t0) {
        t0 -= step;
    }
    while t1 - t < HOLD_S && t1 + step > t1 && !moving(t1, t1 + step) {
        t1 += step;
    }
    (t0, t1)
}

/// The sensors' (pitch, roll), paper convention, at `t`: the trajectory there, held to
/// the mean offset of the words whose moments lie in the still `span`; with the offsets'
/// standard error (with the gyros' angle random walk, `gyro_density_rps_rthz`, over the
/// time between the words and `t`). A word describes the fluid as it was `latency_s`
/// before its receipt, and the fluid follows the tilt `lag_s` behind: so a word is taken
/// against the trajectory `lag_s` earlier still, and only where its fluid has settled
/// from the motion before the span (three lags in) and not yet felt the motion after it
/// ([`END_MARGIN_S`]).
fn tilt_at(
    traj: &Trajectory,
    words: &[Word],
    t: f64,
    span: (f64, f64),
    latency_s: f64,
    lag_s: f64,
    gyro_density_rps_rthz: f64,
) -> Option<((f64, f64), f64)> {
    let (from, to) = (span.0 + 3.0 * lag_s, span.1 - END_MARGIN_S);
    let start = words.partition_point(|w| w.t_s - latency_s < from);
    let offsets: Vec<(f64, f64, f64)> = words[start..]
        .iter()
        .take_while(|w| w.t_s - latency_s <= to)
        .filter(|w| w.tilt)
        .filter_map(|w| {
            let at = w.t_s - latency_s - lag_s;
            let (r, p) = traj.tilt_at(at)?;
            Some((w.pitch_rad - p, wrap_pi(w.roll_rad - r), (at - t).abs()))
        })
        .collect();
    let n = offsets.len();
    if n < MIN_WORDS {
        return None;
    }
    let mean =
        |k: usize| offsets.iter().map(|o| if k == 0 { o.0 } else { o.1 }).sum::<f64>() / n as f64;
    let (dp, dr) = (mean(0), mean(1));
    let spread = offsets.iter().map(|o| (o.0 - dp).powi(2) + (o.1 - dr).powi(2)).sum::<f64>()
        / (2.0 * (n as f64 - 1.0)).max(1.0);
    // The gyros' angle random walk between the words' moments and `t`.
    let walk = gyro_density_rps_rthz * (offsets.iter().map(|o| o.2).sum::<f64>() / n as f64).sqrt();
    let (r, p) = traj.tilt_at(t)?;
    Some(((p + dp, r + dr), (spread / n as f64).sqrt().hypot(walk)))
}

/// The sightings as the fit takes them; those it cannot take, each with its reason in
/// `notes`.
#[allow(clippy::too_many_arguments)] // Each is one thing the measurement needs.
pub fn aims(
    sightings: &[Sighting],
    words: &[Word],
    traj: &Trajectory,
    site: &LandmarkSet,
    standpoint: Geodetic,
    latency_s: f64,
    lag_s: f64,
    gyro_density_rps_rthz: f64,
    nominal_hfov_rad: f64,
    notes: &mut Vec<String>,
) -> Vec<Aim> {
    let frame = LocalNed::new(standpoint);
    let threshold = SIGHTING_THRESHOLD_DPS.to_radians();
    let mut out = Vec::new();
    for s in sightings {
        let Some(l) = site.get(&s.id).filter(|l| l.class != LandmarkClass::Standpoint) else {
            // A sighting of the sun sets the compass map; the alignment takes landmarks.
            if s.id.eq_ignore_ascii_case(super::compass::SUN) {
                continue;
            }
            notes.push(format!(
                "alignment: sighting of {:?} (line {}) skipped: no such landmark in {}",
                s.id, s.line, site.source
            ));
            continue;
        };
        let seen = frame.observe(&l.position, STANDARD_REFRACTION_K);
        let span = still_around(traj, s.t_s, threshold);
        let Some(((p, r), tilt_se)) =
            tilt_at(traj, words, s.t_s, span, latency_s, lag_s, gyro_density_rps_rthz)
        else {
            notes.push(format!(
                "alignment: sighting of {:?} (line {}) skipped: fewer than {MIN_WORDS} compass words with tilt describe its {:.2} s of stillness",
                s.id,
                s.line,
                span.1 - span.0
            ));
            continue;
        };
        let e = Tcm2Angles { heading_rad: 0.0, pitch_rad: p, roll_rad: r }.to_euler();
        let width = s.pixel.map_or(1280.0, |px| px.width_px);
        let focal = 0.5 * width / (0.5 * nominal_hfov_rad).tan();
        // A click is where the landmark was seen; a centre sighting is a line of sight
        // held on it, within the aim's error.
        let click = if s.pixel.is_some() {
            CLICK_SIGMA_PX / focal
        } else {
            super::sightings::AIM_SIGMA_DEG.to_radians()
        };
        let position =
            (l.uncertainty_m.unwrap_or(DEFAULT_UNCERTAINTY_M) / seen.range_m.max(1.0)).atan();
        let sigma_el_rad = tilt_se.hypot(TILT_FLOOR_DEG.to_radians()).hypot(click);
        out.push(Aim {
            id: s.id.clone(),
            line: s.line,
            pixel: s.pixel,
            elevation_rad: seen.elevation_rad,
            pitch_rad: e.pitch_rad,
            roll_rad: e.roll_rad,
            sigma_el_rad,
            landmark_sigma_rad: position,
        });
    }
    out
}

/// The display's ray through a sighting's pixel in the level frame (heading removed):
/// the display at `pitch`, `roll` in the sensors, its field of view `hfov`.
fn level_ray(a: &Aim, pitch: f64, roll: f64, hfov: f64) -> DVec3 {
    let ray = match a.pixel {
        None => DVec3::X,
        Some(px) => {
            let f = 0.5 * px.width_px / (0.5 * hfov).tan();
            DVec3::new(1.0, (px.u_px - 0.5 * px.width_px) / f, (px.v_px - 0.5 * px.height_px) / f)
        }
    };
    let display = EulerZyx { yaw_rad: 0.0, pitch_rad: pitch, roll_rad: roll }.to_quat();
    let tilt = EulerZyx { yaw_rad: 0.0, pitch_rad: a.pitch_rad, roll_rad: a.roll_rad }.to_quat();
    (tilt * (display * ray)).normalize_or_zero()
}

/// What the parameters are: pitch always (index 0); roll and field of view where fitted
/// (their indices); an elevation constant for each landmark with more than one pixel
/// sighting (its survey's error, common to its clicks, held to 0 by a prior of the
/// survey's σ).
struct Model {
    roll_at: Option<usize>,
    hfov_at: Option<usize>,
    nominal_hfov: f64,
    /// Each aim's landmark constant's index among the parameters, if it has one.
    group: Vec<Option<usize>>,
    params: usize,
}

impl Model {
    fn unpack(&self, x: &[f64]) -> (f64, f64, f64) {
        let roll = self.roll_at.map_or(0.0, |k| x[k]);
        (x[0], roll, self.hfov_at.map_or(self.nominal_hfov, |k| x[k]))
    }

    /// Each aim's elevation residual (true minus fitted), in σ and in radians.
    fn residuals(&self, aims: &[Aim], x: &[f64]) -> Vec<(f64, f64)> {
        let (pitch, roll, hfov) = self.unpack(x);
        aims.iter()
            .zip(&self.group)
            .map(|(a, g)| {
                let w = level_ray(a, pitch, roll, hfov);
                let e = a.elevation_rad - (-w.z).atan2(w.x.hypot(w.y)) - g.map_or(0.0, |k| x[k]);
                // A landmark's own error is in its constant, where it has one.
                let sigma = if g.is_some() {
                    a.sigma_el_rad
                } else {
                    a.sigma_el_rad.hypot(a.landmark_sigma_rad)
                };
                (e / sigma, e)
            })
            .collect()
    }
}

/// The model the sightings can fit: the pitch always; the roll and the field of view where
/// the pixel sightings spread far enough across and down the view (else a note why); an
/// elevation constant for each landmark clicked more than once, with its prior weight
/// (held to 0 by its survey's uncertainty).
fn model_for(aims: &[Aim], nominal_hfov_rad: f64, notes: &mut Vec<String>) -> (Model, Vec<f64>) {
    let pixels: Vec<&Pixel> = aims.iter().filter_map(|a| a.pixel.as_ref()).collect();
    // How far the clicks spread, as fractions of the half width and half height.
    let span = |at: fn(&Pixel) -> f64| {
        let (lo, hi) = pixels
            .iter()
            .map(|p| at(p))
            .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)));
        if pixels.is_empty() { 0.0 } else { 2.0 * (hi - lo) }
    };
    let enough = pixels.len() >= MIN_PIXEL_SIGHTINGS;
    let fit_roll = enough && span(|p| p.u_px / p.width_px) >= MIN_SPREAD;
    let fit_hfov = enough && span(|p| p.v_px / p.height_px) >= MIN_SPREAD;
    for (fitted, what, how) in [(fit_roll, "roll", "across"), (fit_hfov, "field of view", "down")] {
        if !fitted {
            notes.push(format!(
                "alignment: the display's {what} not fitted: it needs at least {MIN_PIXEL_SIGHTINGS} pixel sightings (`sighting <id> <u> <v> <w> <h>`) spread {how} the view over {MIN_SPREAD} of its half size ({} in the log)",
                pixels.len()
            ));
        }
    }
    // An elevation constant for each landmark clicked more than once, held to 0 by its
    // survey's uncertainty (a prior of that σ).
    let roll_at = fit_roll.then_some(1);
    let hfov_at = fit_hfov.then_some(1 + usize::from(fit_roll));
    let base = 1 + usize::from(fit_roll) + usize::from(fit_hfov);
    let mut names: Vec<&str> = Vec::new();
    let mut prior = Vec::new();
    let mut group = Vec::with_capacity(aims.len());
    for a in aims {
        let repeated = aims.iter().filter(|b| b.id == a.id && b.pixel.is_some()).count() > 1;
        group.push((a.pixel.is_some() && repeated).then(|| {
            base + names.iter().position(|n| *n == a.id).unwrap_or_else(|| {
                names.push(&a.id);
                prior.push(1.0 / a.landmark_sigma_rad.max(1e-6).powi(2));
                names.len() - 1
            })
        }));
    }
    let model = Model {
        roll_at,
        hfov_at,
        nominal_hfov: nominal_hfov_rad,
        group,
        params: base + names.len(),
    };
    (model, prior)
}

/// Fit the display's pitch (and, with pixel sightings spread across the view, its roll
/// and field of view) to `aims`, starting from `nominal_hfov_rad`; what it could not
/// fit, with why, in `notes`. `None` with fewer than two sightings.
#[must_use]
pub fn fit(aims: &[Aim], nominal_hfov_rad: f64, notes: &mut Vec<String>) -> Option<AlignmentFit> {
    if aims.len() < 2 {
        if !aims.is_empty() {
            notes.push("alignment not fitted: one usable sighting (two are needed)".to_owned());
        }
        return None;
    }
    let (model, prior) = model_for(aims, nominal_hfov_rad, notes);
    let (roll_at, hfov_at) = (model.roll_at, model.hfov_at);
    let base = model.params - prior.len();
    let mut x = vec![0.0; model.params];
    if let Some(k) = hfov_at {
        x[k] = nominal_hfov_rad;
    }
    // Gauss–Newton, reweighted (Huber), with outliers left out.
    let n_res = model.residuals(aims, &x).len();
    let mut weight = vec![1.0; n_res];
    let mut out = vec![false; n_res];
    let mut normal = vec![vec![0.0; model.params]; model.params];
    for _ in 0..30 {
        let r0 = model.residuals(aims, &x);
        let mut jac = vec![vec![0.0; model.params]; n_res];
        for k in 0..model.params {
            let h = 1e-6;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let (rp, rm) = (model.residuals(aims, &xp), model.residuals(aims, &xm));
            for i in 0..n_res {
                jac[i][k] = (rp[i].0 - rm[i].0) / (2.0 * h);
            }
        }
        normal = vec![vec![0.0; model.params]; model.params];
        let mut rhs = vec![0.0; model.params];
        for (k, w) in prior.iter().enumerate() {
            normal[base + k][base + k] += w;
            rhs[base + k] -= w * x[base + k];
        }
        for i in 0..n_res {
            let w = if out[i] { 0.0 } else { weight[i] };
            for a in 0..model.params {
                rhs[a] -= w * jac[i][a] * r0[i].0;
                for b in 0..model.params {
                    normal[a][b] += w * jac[i][a] * jac[i][b];
                }
            }
        }
        let Some(step) = super::solve_dyn(normal.clone(), rhs) else {
            notes.push("alignment not fitted: the sightings do not determine it".to_owned());
            return None;
        };
        for (v, s) in x.iter_mut().zip(&step) {
            *v += s;
        }
        let r = model.residuals(aims, &x);
        weight = r
            .iter()
            .map(|(z, _)| if z.abs() <= HUBER_SIGMAS { 1.0 } else { HUBER_SIGMAS / z.abs() })
            .collect();
        let next: Vec<bool> = r.iter().map(|(z, _)| z.abs() > OUTLIER_SIGMAS).collect();
        if next.iter().filter(|o| **o).count() * 2 <= n_res {
            out = next;
        }
        if step.iter().take(base).all(|s| s.abs() < 1e-10) {
            break;
        }
    }
    // Standard errors: the inverse normal matrix, grown where the residuals spread more
    // than their σ say.
    let r = model.residuals(aims, &x);
    let kept: Vec<f64> = r.iter().zip(&out).filter(|(_, o)| !**o).map(|((z, _), _)| *z).collect();
    let dof = kept.len().saturating_sub(model.params).max(1);
    let chi2 = kept.iter().map(|z| z * z).sum::<f64>() / dof as f64;
    let grow = chi2.max(1.0).sqrt();
    let sigma = |k: usize| -> f64 {
        let mut e = vec![0.0; model.params];
        e[k] = 1.0;
        super::solve_dyn(normal.clone(), e)
            .map_or(f64::INFINITY, |col| col[k].max(0.0).sqrt() * grow)
    };
    let (pitch, roll, hfov) = model.unpack(&x);
    let mut residuals = Vec::with_capacity(aims.len());
    let mut sq = (0.0, 0usize);
    for ((a, &(_, el)), &outlier) in aims.iter().zip(&r).zip(&out) {
        let width = a.pixel.map_or(1280.0, |p| p.width_px);
        let px = (0.5 * width / (0.5 * hfov).tan()) * el.abs();
        if !outlier {
            sq = (sq.0 + px * px, sq.1 + 1);
        }
        residuals.push(Residual { aim: a.clone(), elevation_rad: el, px, outlier });
    }
    for res in residuals.iter().filter(|r| r.outlier) {
        notes.push(format!(
            "alignment: sighting of {:?} (line {}) left out: its elevation residual {:+.2}° lies over {OUTLIER_SIGMAS}σ from the fit",
            res.aim.id,
            res.aim.line,
            res.elevation_rad.to_degrees(),
        ));
    }
    notes.push(
        "alignment: a yaw of the display against the sensors cannot be told from the compass map's constant (the same sightings set both): it stays 0 and the map holds it"
            .to_owned(),
    );
    Some(AlignmentFit {
        pitch_rad: pitch,
        pitch_sigma_rad: sigma(0),
        roll_rad: roll_at.map(|_| roll),
        roll_sigma_rad: roll_at.map(sigma),
        hfov_rad: hfov_at.map(|_| hfov),
        hfov_sigma_rad: hfov_at.map(sigma),
        residuals,
        rms_px: if sq.1 > 0 { (sq.0 / sq.1 as f64).sqrt() } else { 0.0 },
        written: Written::default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::camera::ALIGNMENT_PLACES as PLACES;

    fn aim(pixel: Option<Pixel>, pitch: f64, roll: f64, el: f64) -> Aim {
        Aim {
            id: "a".into(),
            line: 1,
            pixel,
            elevation_rad: el,
            pitch_rad: pitch,
            roll_rad: roll,
            sigma_el_rad: 0.03f64.to_radians(),
            landmark_sigma_rad: 0.0,
        }
    }

    /// Exact pixel sightings at `places` through a display pitched `pitch`, rolled `roll`,
    /// of field of view `hfov`, the sensors at several tilts and headings.
    fn exact(places: &[(f64, f64)], pitch: f64, roll: f64, hfov: f64) -> Vec<Aim> {
        let display = EulerZyx { yaw_rad: 0.0, pitch_rad: pitch, roll_rad: roll }.to_quat();
        let f = 640.0 / (0.5 * hfov).tan();
        (0u8..)
            .zip(places)
            .map(|(k, &(fu, fv))| {
                // The sensors at some tilt and heading; the landmark where that ray meets.
                let k = f64::from(k);
                let (sp, sr, h) = (0.02 * (k % 3.0), -0.01 * (k % 2.0), 0.3 * fu);
                let ray = DVec3::new(1.0, fu * 640.0 / f, fv * 360.0 / f);
                let sensor = EulerZyx { yaw_rad: h, pitch_rad: sp, roll_rad: sr }.to_quat();
                let w = (sensor * (display * ray)).normalize_or_zero();
                let (u_px, v_px) = (640.0 + fu * 640.0, 360.0 + fv * 360.0);
                let px = Pixel { u_px, v_px, width_px: 1280.0, height_px: 720.0 };
                aim(Some(px), sp, sr, (-w.z).atan2(w.x.hypot(w.y)))
            })
            .collect()
    }

    /// Exact sightings through a display pitched 1.5°, rolled −1.2°, of 42° field of
    /// view: the fit finds all three.
    #[test]
    fn exact_pixel_sightings_give_the_display_back() {
        let (pitch, roll, hfov) = (1.5f64.to_radians(), (-1.2f64).to_radians(), 42f64.to_radians());
        let aims = exact(&PLACES, pitch, roll, hfov);
        let mut notes = Vec::new();
        let fit = fit(&aims, 40f64.to_radians(), &mut notes).expect("fits");
        assert!((fit.pitch_rad - pitch).abs() < 1e-6, "{}", fit.pitch_rad.to_degrees());
        assert!((fit.roll_rad.expect("roll") - roll).abs() < 1e-6, "{:?}", fit.roll_rad);
        assert!((fit.hfov_rad.expect("hfov") - hfov).abs() < 1e-6, "{:?}", fit.hfov_rad);
        assert!(fit.rms_px < 1e-3 && fit.residuals.iter().all(|r| !r.outlier), "{}", fit.rms_px);
        // Clicks along a row, none down the view, cannot show the field of view; clicks
        // down a column, none across, cannot show the roll. Each is said, and what the
        // clicks can show is still fitted.
        let row = [(-0.6, 0.0), (-0.3, 0.0), (0.0, 0.0), (0.3, 0.0), (0.6, 0.0), (-0.45, 0.05)];
        let column = row.map(|(u, v)| (v, u));
        for (places, fits_roll) in [(row, true), (column, false)] {
            let mut notes = Vec::new();
            let fit =
                super::fit(&exact(&places, pitch, roll, hfov), 40f64.to_radians(), &mut notes)
                    .expect("the pitch fits");
            assert!((fit.pitch_rad - pitch).abs() < 1e-3, "{fit:?}");
            assert_eq!(fit.roll_rad.is_some(), fits_roll, "{fit:?}");
            assert_eq!(fit.hfov_rad.is_some(), !fits_roll, "{fit:?}");
            let missing = if fits_roll { "field of view not fitted" } else { "roll not fitted" };
            assert!(notes.iter().any(|n| n.contains(missing)), "{notes:?}");
        }
    }

    /// Centre sightings alone give the pitch, and say the roll and field of view need
    /// pixel sightings; one far off is left out and named.
    #[test]
    fn centre_sightings_give_the_pitch_alone() {
        let mut aims: Vec<Aim> = (0..6)
            .map(|k| {
                let sp = 0.01 * f64::from(k);
                // A display pitched 1° up on the sensors: its line of sight rises 1° more.
                aim(None, sp, 0.0, sp + 1f64.to_radians())
            })
            .collect();
        aims[3].elevation_rad += 1f64.to_radians();
        let mut notes = Vec::new();
        let fit = fit(&aims, 40f64.to_radians(), &mut notes).expect("fits");
        assert!((fit.pitch_rad.to_degrees() - 1.0).abs() < 1e-6, "{}", fit.pitch_rad.to_degrees());
        assert!(fit.roll_rad.is_none() && fit.hfov_rad.is_none());
        assert!(
            fit.residuals[3].outlier && fit.residuals.iter().filter(|r| r.outlier).count() == 1
        );
        for what in ["roll not fitted", "field of view not fitted"] {
            assert!(notes.iter().any(|n| n.contains(what)), "{notes:?}");
        }
        assert!(notes.iter().any(|n| n.contains("left out")), "{notes:?}");
    }
}
