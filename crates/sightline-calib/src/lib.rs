//! Calibration (section 4.2 of the paper): gyro bias from still periods and a check of
//! the gyro scale by open-loop integration over turntable steps; the compass latency by
//! the paper's method (Figure 7); the compass distortion map from a turntable sweep,
//! refined by landmark sightings; the declination from WMM at the site and date.
//!
//! [`calibrate`] reads a log once, computes what the log supports and returns a
//! [`Profile`] with a [`Report`]: what was found, and for everything that could not be
//! calibrated, why. What could be calibrated is always in the profile.
//!
//! Knows attitude math, geodesy, landmarks, sensors and the profile; knows nothing of
//! the tracker's internals, windows or GPUs.

pub mod alignment;
pub mod camera;
mod collect;
pub mod compass;
pub mod eval;
pub mod gyro;
pub mod latency;
pub mod motion;
mod report;
pub mod sightings;
pub mod spectrum;
pub mod tilt;

use collect::paper_words;
pub use collect::{Collected, Pixel, Sighting, StillPeriod, TurntableStep, Word};
pub use report::{DeclinationFound, Report, Summary};

use std::path::Path;

use glam::DVec3;
use sightline_core::linalg::{solve, solve_dyn};

use sightline_core::attitude::{TiltConvention, wrap_pi};
use sightline_core::geo::CalendarDate;
use sightline_core::landmarks::LandmarkSet;
use sightline_core::profile::{Declination, Gyro, Profile};
use sightline_sensors::GyroSample;
use sightline_sensors::log::LogError;
use sightline_sensors::progress::Watch;

/// The most a calibrated gyro scale may differ from the one given (a datasheet's
/// tolerance is a few per cent): beyond it the log is not believed.
pub const MAX_SCALE_CHANGE: f64 = 0.1;

/// Most gyro samples kept for one calibration (an hour at 1 kHz); a longer log is
/// calibrated from its first hour.
pub const MAX_GYRO_SAMPLES: usize = 3_600_000;

/// Why something could not be calibrated from what was collected (the report's notes
/// say it after what it is).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NotCalibrated {
    /// No still period.
    #[error("the log has no `still` … `moving` period")]
    NoStill,
    /// Still periods too short.
    #[error(
        "the still periods hold {samples} gyro samples after trimming {trim_s} s from each end; at least 100 are needed"
    )]
    TooFewStillSamples {
        /// Samples left.
        samples: u64,
        /// Trimmed from each end, s.
        trim_s: f64,
    },
    /// Too few turntable steps.
    #[error("the log has {0} turntable steps; at least 2 are needed")]
    TooFewTurntableSteps(usize),
    /// No span for the open-loop check.
    #[error("no two turntable steps lie 10–20 s apart")]
    NoTurntableSpan,
    /// Too few compass words.
    #[error("the log has {0} usable compass words")]
    TooFewWords(usize),
    /// No window turns far enough.
    #[error(
        "too little heading motion: no {window_s} s window of compass words turns {turn_deg}° or more (head swings or a turntable sweep give it)"
    )]
    TooLittleMotion {
        /// The window, s.
        window_s: f64,
        /// The turn it needs, degrees.
        turn_deg: f64,
    },
    /// No window moves in tilt.
    #[error(
        "too little tilt motion: no {window_s} s window of compass words tilts {tilt_deg}° or more (nod and roll the head)"
    )]
    TooLittleTilt {
        /// The window, s.
        window_s: f64,
        /// The tilt it needs, degrees.
        tilt_deg: f64,
    },
    /// The best shift lies at the edge of the search.
    #[error(
        "the squared difference is least at the edge of the search ({at_ms:.0} ms): no latency within 0–{max_ms:.0} ms explains the log"
    )]
    EdgeOfSearch {
        /// Where, ms.
        at_ms: f64,
        /// The search's end, ms.
        max_ms: f64,
    },
    /// The estimate would be too uncertain.
    #[error(
        "too little heading motion for the compass noise: the estimate ({latency_ms:.0} ms) would be uncertain by ±{sigma_ms:.0} ms"
    )]
    Uncertain {
        /// The estimate, ms.
        latency_ms: f64,
        /// Its standard error, ms.
        sigma_ms: f64,
    },
}

/// The circular mean of angles, radians; `None` for none.
#[must_use]
pub fn circular_mean(angles: impl Iterator<Item = f64>) -> Option<f64> {
    let (mut s, mut c, mut n) = (0.0, 0.0, 0u32);
    for a in angles {
        s += a.sin();
        c += a.cos();
        n += 1;
    }
    (n > 0).then(|| s.atan2(c))
}

/// What calibration may be told instead of finding it.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Gyro scale per axis (a datasheet value; 1.0 when not given).
    pub gyro_scale: [f64; 3],
    /// A declination to use instead of WMM's, degrees.
    pub declination_deg: Option<f64>,
    /// The date for WMM when the log has no RMC date.
    pub date: CalendarDate,
    /// How the compass reports its tilt (written into the profile).
    pub convention: TiltConvention,
    /// The display's field of view when pixel sightings were clicked, degrees: where
    /// their fit starts (the viewer's 40).
    pub hfov_deg: f64,
    /// The image motion of a camera's video beside the log (`calibrate --camera`), for
    /// its latency ([`camera`]).
    pub camera: Option<CameraInput>,
}

/// A camera's video as the latency calibration takes it: the motion between successive
/// frames on the session clock, and the frames' width.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInput {
    /// The motions.
    pub motions: Vec<camera::Motion>,
    /// The frames' width, pixels (with the field of view, the focal length).
    pub width_px: u32,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            gyro_scale: [1.0; 3],
            declination_deg: None,
            date: CalendarDate::today(),
            convention: TiltConvention::Paper,
            hfov_deg: 40.0,
            camera: None,
        }
    }
}

/// Calibrate from what `collected` holds, with landmarks `site` for the sightings.
#[must_use]
pub fn calibrate(
    collected: &Collected,
    site: Option<&LandmarkSet>,
    options: &Options,
) -> (Profile, Report) {
    let mut report = Report { bad_lines: collected.bad_lines, ..Report::default() };
    let mut profile = Profile::uncalibrated();
    profile.gyro = Gyro { scale: options.gyro_scale, ..Gyro::default() };
    profile.compass.convention = options.convention;
    let words = paper_words(&collected.words, options.convention);
    // A GNSS compass (HDT) alone: its latency, and no map or declination to fit.
    let true_only = collected.words.is_empty() && !collected.true_words.is_empty();
    if !collected.true_words.is_empty() {
        let how = if true_only {
            "the latency measured from them"
        } else {
            "not used beside the magnetic compass"
        };
        report.notes.push(format!(
            "{} true headings (HDT, a GNSS compass): they need no map or declination; {how}",
            collected.true_words.len()
        ));
    }
    if collected.gyro_truncated {
        report.notes.push(format!(
            "the log has more than {MAX_GYRO_SAMPLES} gyro samples: calibrated from the first ones only"
        ));
    }
    // Gyro bias.
    match gyro::bias_from_still(&collected.gyro, &collected.still) {
        Ok(b) => {
            profile.gyro.bias_dps = b.bias_rps.to_array().map(f64::to_degrees);
            report.bias = Some(b);
        }
        Err(why) => report.notes.push(format!("gyro bias not calibrated: {why}")),
    }
    // A noise spike in the gyros at rest: notched where it lies below Nyquist.
    report.gyro_line = spectrum::strongest_line(&collected.gyro, &collected.still);
    if let Some(line) = report.gyro_line.filter(spectrum::Line::is_spike) {
        profile.gyro.notch_hz = Some((line.hz * 10.0).round() / 10.0);
    }
    let bias = DVec3::from_array(profile.gyro.bias_dps).map(f64::to_radians);
    let scale = DVec3::from_array(profile.gyro.scale);
    // Declination.
    let position = collected.position();
    let decl = find_declination(collected, position, site, options, &mut report.notes);
    let decl_rad = decl.as_ref().map_or(0.0, |d| d.rad);
    if let Some(d) = &decl {
        profile.declination = Some(Declination { deg: d.rad.to_degrees() });
    }
    report.declination = decl;
    // The gyro heading trajectory (bias and scale applied), for the map's rests, the
    // scale check and the latency.
    let mut heading = gyro::heading_trajectory(&collected.gyro, &words, bias, scale);
    let noise = gyro::rest_noise(&heading, &collected.still);
    report.rest_noise = noise;
    // The z scale from the turntable's moves, then the trajectory again with it.
    if !collected.turntable.is_empty() {
        let threshold =
            noise.map_or(gyro::DEFAULT_REST_THRESHOLD_DPS.to_radians(), |n| n.threshold_rps());
        match gyro::step_scale(&heading, &collected.turntable, threshold) {
            Ok(z) if (z.z_factor - 1.0).abs() <= MAX_SCALE_CHANGE => {
                profile.gyro.scale[2] *= z.z_factor;
                let scale = DVec3::from_array(profile.gyro.scale);
                heading = gyro::heading_trajectory(&collected.gyro, &words, bias, scale);
                report.step_scale = Some(z);
            }
            Ok(z) => report.notes.push(format!(
                "gyro z scale not calibrated: the turntable's steps ask for × {:.4}, beyond ±{:.0} % (a table reading that is not the table's angle?)",
                z.z_factor,
                MAX_SCALE_CHANGE * 100.0
            )),
            Err(why) => report.notes.push(format!("gyro z scale not calibrated: {why}")),
        }
    }
    // Compass map: turntable, then sightings.
    let standpoint = position.or_else(|| {
        let s = site.and_then(|s| s.default_standpoint()).map(|s| s.position);
        if s.is_some() && !collected.sightings.is_empty() {
            report.notes.push(
                "no GPS fix: the sightings' bearings are taken from the landmark file's standpoint"
                    .to_owned(),
            );
        }
        s
    });
    let map = if true_only {
        None
    } else {
        compass::estimate_map(
            collected,
            &heading,
            noise,
            decl_rad,
            site,
            standpoint,
            &mut report.notes,
        )
    };
    if let Some(m) = &map {
        profile.compass_map = m.map.clone();
    }
    report.map = map;
    // Open-loop check over the turntable.
    match gyro::scale_check(&heading, &collected.turntable) {
        Ok(c) => report.scale_check = Some(c),
        Err(why) => report.notes.push(format!("gyro scale not checked: {why}")),
    }
    // Latency, against the calibrated compass (or the true headings as they are); the
    // tilt fit below takes the same calibrated words.
    let calibrated =
        if true_only { Vec::new() } else { calibrated_words(&words, decl_rad, &profile) };
    let latency = if true_only {
        let heading = gyro::heading_trajectory(&collected.gyro, &collected.true_words, bias, scale);
        latency::estimate(&heading, &as_latency_words(&collected.true_words, |w| w.heading_rad))
    } else {
        latency::estimate(&heading, &calibrated)
    };
    match latency {
        Ok(l) => {
            profile.latency.compass_ms = l.latency_s * 1000.0;
            profile.compass.tilt_coupling = coupling_in_range(l.tilt_coupling);
            report.latency = Some(l);
        }
        Err(why) => report.notes.push(format!(
            "compass latency not calibrated (the profile keeps {} ms): {why}",
            profile.latency.compass_ms
        )),
    }
    // The tilt sensor's lag, the leak and the map's tilt terms, at that latency.
    if !true_only {
        match tilt::estimate(&heading, &calibrated, profile.compass_latency_s(), decl_rad) {
            Ok(t) => {
                profile.compass.tilt_lag_ms = t.lag_s * 1000.0;
                profile.compass.tilt_coupling = coupling_in_range(t.coupling);
                profile.compass_map.tilt_terms = t.terms.map(|v| v.map(|x| x.clamp(-1.0, 1.0)));
                if t.terms.is_none() {
                    report.notes.push(format!(
                        "the map's tilt terms not calibrated: the log tilts less than {}° (RMS) at too few headings (nod and roll the head at four headings 90° apart)",
                        tilt::MIN_TERM_SPREAD_DEG
                    ));
                }
                report.tilt = Some(t);
            }
            Err(why) => report.notes.push(format!(
                "the tilt sensor's lag and the map's tilt terms not calibrated: {why}"
            )),
        }
    }
    calibrate_alignment(
        collected,
        site,
        standpoint,
        options,
        (&words, &heading, noise),
        &mut profile,
        &mut report,
    );
    calibrate_camera(collected, options, &mut profile, &mut report);
    profile.bound = bound_inputs(&report);
    (profile, report)
}

/// The declination: given, else WMM's on the log's date at the mean GPS fix, or without
/// one at the landmark file's standpoint; `None` (and a note why) where neither is known.
fn find_declination(
    collected: &Collected,
    position: Option<sightline_core::geo::Geodetic>,
    site: Option<&LandmarkSet>,
    options: &Options,
    notes: &mut Vec<String>,
) -> Option<DeclinationFound> {
    if let Some(d) = options.declination_deg {
        Some(DeclinationFound { rad: d.to_radians(), source: "given".to_owned() })
    } else if let Some((p, at)) =
        position.map(|p| (p, format!("the mean of {} GPS fixes", collected.fixes))).or_else(|| {
            // Without GPS, WMM at the landmark file's standpoint: the map is fitted after
            // the declination either way, so a profile is the same however it was made.
            site.and_then(|s| s.default_standpoint())
                .map(|s| (s.position, format!("the landmark file's standpoint {:?}", s.name)))
        })
    {
        let date = collected.date.unwrap_or(options.date);
        let no_fix = if position.is_some() { "" } else { ": the log has no GPS fix" };
        match sightline_core::geo::declination_rad(&p, date) {
            Ok(rad) => Some(DeclinationFound {
                rad,
                source: format!(
                    "WMM at {at} ({:.5}°, {:.5}°), {}-{:03}{no_fix}",
                    p.lat_deg(),
                    p.lon_deg(),
                    date.year,
                    date.ordinal_day
                ),
            }),
            Err(e) => {
                notes.push(format!("declination not calibrated: {e}"));
                None
            }
        }
    } else {
        notes.push(
            "declination not calibrated: the log has no GPS fix and there is no standpoint to take WMM's at (give --declination-deg); sightings then absorb it into the map"
                .to_owned(),
        );
        None
    }
}

/// The display's alignment and field of view from the sightings, with the tilt at the
/// moments the words describe (the latency and the tilt lag found before): written to
/// `profile` only where it stands out of what the tilt's systematic errors could make of
/// a square display.
fn calibrate_alignment(
    collected: &Collected,
    site: Option<&LandmarkSet>,
    standpoint: Option<sightline_core::geo::Geodetic>,
    options: &Options,
    (words, heading, noise): (&[Word], &gyro::Trajectory, Option<gyro::RestNoise>),
    profile: &mut Profile,
    report: &mut Report,
) {
    // The display's alignment and field of view, with the tilt at the moments the words
    // describe (the latency and the tilt lag just found).
    if let (Some(site), Some(eye), false) = (site, standpoint, collected.sightings.is_empty()) {
        let (latency, lag) = (profile.compass_latency_s(), profile.compass.tilt_lag_ms / 1000.0);
        let hfov = options.hfov_deg.to_radians();
        let aims = alignment::aims(
            &collected.sightings,
            words,
            heading,
            site,
            eye,
            latency,
            lag,
            noise.map_or(0.0, |n| n.density_rps_rthz()),
            hfov,
            &mut report.notes,
        );
        if let Some(mut fit) = alignment::fit(&aims, hfov, &mut report.notes) {
            // Written only where it stands out of what the tilt's systematic errors
            // could make of a square display.
            fit.decide(options.hfov_deg, &mut report.notes);
            let w = fit.written;
            profile.alignment.display_from_sensor_deg =
                [0.0, w.pitch_deg.unwrap_or(0.0), w.roll_deg.unwrap_or(0.0)];
            profile.display.hfov_deg = w.hfov_deg;
            report.alignment = Some(fit);
        }
    }
}

/// The camera's latency from its video's motion against the gyros, through the display's
/// alignment and field of view found.
fn calibrate_camera(
    collected: &Collected,
    options: &Options,
    profile: &mut Profile,
    report: &mut Report,
) {
    // The camera's latency, through the display's alignment and field of view found.
    if let Some(input) = &options.camera {
        let hfov = profile.display.hfov_deg.unwrap_or(options.hfov_deg).to_radians();
        let rig = camera::CameraRig {
            sensor_from_camera: profile.alignment.sensor_from_display(),
            focal_px: sightline_core::camera::Camera {
                width_px: input.width_px,
                height_px: 1,
                hfov_rad: hfov,
            }
            .focal_px(),
            bias_rps: DVec3::from_array(profile.gyro.bias_dps).map(f64::to_radians),
            scale: DVec3::from_array(profile.gyro.scale),
        };
        match camera::estimate(&input.motions, &collected.gyro, &rig) {
            Ok(c) => {
                profile.latency.camera_ms = c.latency_s * 1000.0;
                report.camera_latency = Some(c);
            }
            Err(why) => report.notes.push(format!("camera latency not calibrated: {why}")),
        }
    }
}

/// What the registration-error bound needs from a calibration: the map's error where the
/// compass cannot show it — its constant, common to the compass and the fused estimate —
/// as the standard error of the sightings' weighted mean residual after the map
/// (√(1/Σ σᵢ⁻²), each sighting's σ its landmark's uncertainty at its range and the aim's;
/// grown by √(χ²/ν) where the residuals spread more than their σ say), at least the
/// map's sampling's 0.05°, 1° where a map has no sighting and the uncalibrated default
/// where there is no map, with the display alignment's standard errors in quadrature
/// for what the profile takes of it; the latency's and the bias's standard errors (the defaults
/// where they were not measured).
fn bound_inputs(report: &Report) -> sightline_core::profile::BoundInputs {
    let defaults = sightline_core::profile::BoundInputs::default();
    let used: Vec<(f64, f64)> = report
        .map
        .iter()
        .flat_map(|m| &m.sightings)
        .filter(|s| !s.outlier && s.sigma_rad > 0.0)
        .map(|s| (wrap_pi(s.residual_after_rad), s.sigma_rad))
        .collect();
    let map_residual_deg = if used.is_empty() {
        if report.map.is_some() { 1.0 } else { defaults.map_residual_deg }
    } else {
        let info: f64 = used.iter().map(|(_, s)| 1.0 / (s * s)).sum();
        let chi2: f64 = used.iter().map(|(r, s)| (r / s).powi(2)).sum();
        let spread =
            if used.len() > 1 { (chi2 / (used.len() - 1) as f64).sqrt().max(1.0) } else { 1.0 };
        ((1.0 / info).sqrt() * spread).to_degrees().max(0.05)
    };
    // The display's alignment, what the profile takes of it, is a constant error of the
    // same kind: its pitch, its roll at the view's edge (about 20° out: × sin 20°) and
    // half its field of view's error.
    let map_residual_deg = report.alignment.as_ref().map_or(map_residual_deg, |a| {
        let w = &a.written;
        let taken = |v: Option<f64>, sigma: Option<f64>| v.and(sigma).map_or(0.0, f64::to_degrees);
        map_residual_deg
            .hypot(taken(w.pitch_deg, Some(a.pitch_sigma_rad)))
            .hypot(taken(w.roll_deg, a.roll_sigma_rad) * 20f64.to_radians().sin())
            .hypot(0.5 * taken(w.hfov_deg, a.hfov_sigma_rad))
    });
    // Within the profile's ranges, or the default where a fit gave nothing usable.
    let usable = |v: f64, max: f64, default: f64| {
        if v.is_finite() && v >= 0.0 { v.min(max) } else { default }
    };
    sightline_core::profile::BoundInputs {
        map_residual_deg: usable(map_residual_deg, 90.0, defaults.map_residual_deg),
        latency_sigma_ms: usable(
            report.latency.as_ref().map_or(defaults.latency_sigma_ms, |l| l.sigma_s * 1000.0),
            1000.0,
            defaults.latency_sigma_ms,
        ),
        bias_sigma_dps: usable(
            report
                .bias
                .as_ref()
                .map_or(defaults.bias_sigma_dps, |b| b.sigma_rps.max_element().to_degrees()),
            100.0,
            defaults.bias_sigma_dps,
        ),
        gyro_scale_sigma: defaults.gyro_scale_sigma,
    }
}

/// The tilt coupling a profile takes from a fit: the fitted k within the profile's range
/// (a fit gives k ≈ 0 for a compass whose heading does not see its tilt), 0 if not finite.
fn coupling_in_range(k: f64) -> f64 {
    let max = sightline_core::profile::MAX_TILT_COUPLING;
    if k.is_finite() { k.clamp(-max, max) } else { 0.0 }
}

/// `words` (tilted less than [`latency::MAX_TILT_DEG`]) as the latency and tilt fits take
/// them, their headings calibrated by `profile` ([`Profile::heading`]; `decl_rad` where
/// it has no declination).
fn calibrated_words(words: &[Word], decl_rad: f64, profile: &Profile) -> Vec<latency::LatencyWord> {
    as_latency_words(words, |w| profile.heading(w.heading_rad, decl_rad).calibrated_rad)
}

/// The words tilted less than [`latency::MAX_TILT_DEG`] as the latency fit takes them,
/// each with its true heading by `true_heading`.
fn as_latency_words(
    words: &[Word],
    true_heading: impl Fn(&Word) -> f64,
) -> Vec<latency::LatencyWord> {
    words
        .iter()
        .filter(|w| w.pitch_rad.abs().max(w.roll_rad.abs()) <= latency::MAX_TILT_DEG.to_radians())
        .map(|w| latency::LatencyWord {
            t_s: w.t_s,
            heading_rad: true_heading(w),
            magnetic_rad: w.heading_rad,
            roll_rad: w.roll_rad,
            pitch_rad: w.pitch_rad,
            tilt: w.tilt,
        })
        .collect()
}

/// The compass latency from `gyro` samples and `words` alone (the viewer's "latency
/// from the last N seconds"), with `profile`'s bias, scale, declination and map.
pub fn latency_from(
    gyro: &[GyroSample],
    words: &[Word],
    profile: &Profile,
) -> Result<latency::LatencyEstimate, NotCalibrated> {
    let bias = profile.gyro_bias_rps();
    let scale = DVec3::from_array(profile.gyro.scale);
    let words = paper_words(words, profile.compass.convention);
    let heading = gyro::heading_trajectory(gyro, &words, bias, scale);
    // Without a declination in the profile, none.
    latency::estimate(&heading, &calibrated_words(&words, 0.0, profile))
}

/// Why the latency curve's files could not be written.
#[derive(Debug, thiserror::Error)]
pub enum CurveError {
    /// The CSV could not be written.
    #[error("{path}: {source}")]
    Csv {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The plot could not be made.
    #[error(transparent)]
    Plot(#[from] sightline_core::plot::PlotError),
}

/// Write the latency curve of `report`, if it has one, as CSV and as the paper's
/// Figure 7; by default beside the profile (`<profile>.latency.csv`, `.latency.png`).
/// The two paths, where written.
pub fn write_curves(
    report: &Report,
    profile: &Path,
    csv: Option<&Path>,
    png: Option<&Path>,
) -> Result<Option<(std::path::PathBuf, std::path::PathBuf)>, CurveError> {
    let Some(l) = &report.latency else {
        return Ok(None);
    };
    let csv = csv.map_or_else(|| beside(profile, ".latency.csv"), Path::to_path_buf);
    let png = png.map_or_else(|| beside(profile, ".latency.png"), Path::to_path_buf);
    std::fs::write(&csv, latency::curve_csv(&l.curve))
        .map_err(|source| CurveError::Csv { path: csv.display().to_string(), source })?;
    latency::write_curve_png(&png, l)?;
    Ok(Some((csv, png)))
}

/// `profile`'s path with `ext` appended: what is written beside it.
fn beside(profile: &Path, ext: &str) -> std::path::PathBuf {
    let mut name = profile.as_os_str().to_owned();
    name.push(ext);
    std::path::PathBuf::from(name)
}

/// Write the camera's latency curve of `report`, if it has one, beside the profile:
/// `<profile>.camera-latency.csv` and `.png`. The two paths, where written.
pub fn write_camera_curves(
    report: &Report,
    profile: &Path,
) -> Result<Option<(std::path::PathBuf, std::path::PathBuf)>, CurveError> {
    let Some(c) = &report.camera_latency else {
        return Ok(None);
    };
    let (csv, png) =
        (beside(profile, ".camera-latency.csv"), beside(profile, ".camera-latency.png"));
    std::fs::write(&csv, camera::curve_csv(&c.curve))
        .map_err(|source| CurveError::Csv { path: csv.display().to_string(), source })?;
    camera::write_curve_png(&png, c)?;
    Ok(Some((csv, png)))
}

/// Why `sightline calibrate` stopped.
#[derive(Debug, thiserror::Error)]
pub enum CalibrateError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The profile could not be written.
    #[error(transparent)]
    Profile(#[from] sightline_core::profile::ProfileError),
    /// The latency curve's files could not be written.
    #[error(transparent)]
    Curve(#[from] CurveError),
    /// What the log gave makes a profile no reader would take (nothing is written).
    #[error(
        "{log}: the profile calibrated from it is out of range ({error}); nothing written to {out}"
    )]
    OutOfRange {
        /// The log.
        log: String,
        /// The profile it would have written.
        out: String,
        /// Which value.
        error: sightline_core::profile::ValueError,
    },
}

/// What `sightline calibrate` did: the report, where the profile and the curve went.
#[derive(Clone, Debug)]
pub struct Calibrated {
    /// What calibration found, and why not the rest.
    pub report: Report,
    /// The same in numbers.
    pub summary: Summary,
    /// The profile written.
    pub profile: std::path::PathBuf,
    /// The latency curve's CSV and PNG, where the log gave one.
    pub curves: Option<(std::path::PathBuf, std::path::PathBuf)>,
    /// The camera latency's curve, CSV and PNG, where a video gave one.
    pub camera_curves: Option<(std::path::PathBuf, std::path::PathBuf)>,
}

impl std::fmt::Display for Calibrated {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.report)?;
        writeln!(f, "  profile written to {}", self.profile.display())?;
        if let Some((csv, png)) = &self.curves {
            writeln!(f, "  latency curve: {} and {}", csv.display(), png.display())?;
        }
        if let Some((csv, png)) = &self.camera_curves {
            writeln!(f, "  camera latency curve: {} and {}", csv.display(), png.display())?;
        }
        Ok(())
    }
}

/// `sightline calibrate`: calibrate from the log at `log` with `site`'s landmarks, save
/// the profile to `out` and the latency curve to `csv` and `png` (by default beside the
/// profile).
pub fn calibrate_log(
    (log, truth): (&Path, Option<&Path>),
    site: &LandmarkSet,
    options: &Options,
    out: &Path,
    (csv, png): (Option<&Path>, Option<&Path>),
    watch: &mut dyn Watch,
) -> Result<Calibrated, CalibrateError> {
    let collected = Collected::from_log_with_truth(log, truth, watch)?;
    let (profile, report) = calibrate(&collected, Some(site), options);
    // Write only what every reader takes: a log whose turntable readings are all one
    // value fits a compass map past ±180°.
    profile.validate().map_err(|error| CalibrateError::OutOfRange {
        log: log.display().to_string(),
        out: out.display().to_string(),
        error,
    })?;
    profile.save(out)?;
    let curves = write_curves(&report, out, csv, png)?;
    let camera_curves = write_camera_curves(&report, out)?;
    let summary = Summary::new(&report, collected.turntable.len(), collected.sightings.len());
    Ok(Calibrated { report, summary, profile: out.to_path_buf(), curves, camera_curves })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_display_alignments_errors_join_the_bounds_constant() {
        // One sighting known to 0.1° (the map's constant's standard error, 0.1°) and an
        // alignment of pitch σ 0.2°, roll σ 0.3°, field of view σ 0.4°: in quadrature,
        // the roll at the view's edge (× sin 20°) and half the field of view's.
        let sighting = super::compass::SightingResult {
            id: "a".into(),
            line: 1,
            true_bearing_rad: 0.0,
            measured_rad: 0.0,
            residual_before_rad: 0.0,
            residual_after_rad: 0.0,
            sigma_rad: 0.1f64.to_radians(),
            range_m: 5000.0,
            outlier: false,
        };
        let map = super::compass::MapEstimate {
            map: sightline_core::profile::CompassMap::default(),
            source: String::new(),
            turntable_steps: 0,
            sightings: vec![sighting],
        };
        let mut report = super::Report { map: Some(map), ..super::Report::default() };
        assert!((super::bound_inputs(&report).map_residual_deg - 0.1).abs() < 1e-9);
        report.alignment = Some(super::alignment::AlignmentFit {
            pitch_rad: 0.0,
            pitch_sigma_rad: 0.2f64.to_radians(),
            roll_rad: Some(0.0),
            roll_sigma_rad: Some(0.3f64.to_radians()),
            hfov_rad: Some(0.7),
            hfov_sigma_rad: Some(0.4f64.to_radians()),
            residuals: Vec::new(),
            rms_px: 1.0,
            written: super::alignment::Written::default(),
        });
        // Not taken by the profile (a fit too small to write): nothing added.
        assert!((super::bound_inputs(&report).map_residual_deg - 0.1).abs() < 1e-9);
        if let Some(a) = report.alignment.as_mut() {
            let (pitch_deg, roll_deg, hfov_deg) = (Some(1.5), Some(1.5), Some(42.0));
            a.written = super::alignment::Written { pitch_deg, roll_deg, hfov_deg };
        }
        let want = 0.1f64.hypot(0.2).hypot(0.3 * 20f64.to_radians().sin()).hypot(0.2);
        assert!((super::bound_inputs(&report).map_residual_deg - want).abs() < 1e-9);
    }
}
