//! Registration error as the paper's section 5 reports it, measured as DESIGN.md
//! defines it: at each display frame (60 Hz, each predicted to the moment it is seen),
//! for each landmark in the true field of view, the angle between the true line of
//! sight to it (true pose and position) and the line of sight at which the system draws
//! its anchor (the estimated pose and the GPS position). Typical (median), p95, p99,
//! peak (max) and RMS over all frames and landmarks (after a start-up of 2 s, see
//! [`FrameModel::warmup_s`]), per mode and filter. Logs without
//! a position in their truth (BROAD) get BROAD's metric instead.
//!
//! The anchor is drawn at sensor direction v = q_est⁻¹ d_est (d_est the landmark's
//! apparent direction from the GPS position); the eye sees that pixel along q_true v.
//! The error is the angle between q_true v and d_true. (The NED frames at the true and
//! the GPS position differ by the metres between them over the earth's radius, under
//! 1e-6 rad; they are taken as one.)

pub mod figures;

use std::path::Path;

use sightline_sensors::log::DisplayHeader;

use glam::{DQuat, DVec2, DVec3};

use crate::Collected;
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::Camera;
use sightline_core::geo::{Geodetic, LocalNed, STANDARD_REFRACTION_K};
use sightline_core::landmarks::LandmarkSet;
use sightline_sensors::drive::{
    self, Context, DisplayFrame, FrameOptions, FrameTime, MatchedFrame, Record, Visitor, Walk,
};
use sightline_sensors::log::LogError;
use sightline_sensors::progress::Watch;
use sightline_tracker::score::{BroadRmse, BroadScore, orientation_error};
use sightline_tracker::{FilterKind, Mode, Tracker, TrackerConfig};

/// How frames are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameModel {
    /// Display frames per second (the paper's 60 Hz).
    pub rate_hz: f64,
    /// From rendering a frame to its being seen, s (one frame: the paper's
    /// one-frame-ahead prediction).
    pub display_latency_s: f64,
    /// The display's camera as drawn (the profile's field of view): which landmarks are
    /// in view.
    pub camera: Camera,
    /// Frames shown in the first this many seconds after the tracker's first estimate
    /// are drawn in the plots but not scored: the start-up, while the filter settles
    /// from its first (late, noisy) compass word. The paper's system ran for hours.
    pub warmup_s: f64,
}

impl Default for FrameModel {
    fn default() -> Self {
        Self {
            rate_hz: 60.0,
            display_latency_s: 1.0 / 60.0,
            camera: Camera { width_px: 1280, height_px: 720, hfov_rad: 40f64.to_radians() },
            warmup_s: 2.0,
        }
    }
}

/// A display: its attitude in the sensor's frame and its projection. What the labels are
/// drawn through (the profile's `[alignment]` and field of view) and what the eye sees
/// through (the rig's own, where the log says: a simulated rig's `rig` header).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplayModel {
    /// `sensor_from_display`.
    pub sensor_from_display: DQuat,
    /// The pinhole.
    pub camera: Camera,
}

impl DisplayModel {
    /// The display as the profile `profile` has it, through `camera`.
    #[must_use]
    pub fn drawn(profile: &sightline_core::profile::Profile, camera: Camera) -> Self {
        Self { sensor_from_display: profile.alignment.sensor_from_display(), camera }
    }

    /// The display a log's header says its rig had (a simulated rig records its
    /// parameters as `rig`: its alignment, and its field of view where it gives one, else
    /// `camera`'s), at `camera`'s size; `None` where the log does not say.
    #[must_use]
    pub fn of_log(path: &Path, camera: Camera) -> Option<Self> {
        let (sensor_from_display, hfov) = Self::rig_of_log(path)?;
        let hfov_rad = hfov.unwrap_or(camera.hfov_rad);
        Some(Self { sensor_from_display, camera: Camera { hfov_rad, ..camera } })
    }

    /// What a log's header says of its display ([`DisplayHeader`]):
    /// `sensor_from_display`, and its field of view, radians, where it gives one.
    #[must_use]
    pub fn rig_of_log(path: &Path) -> Option<(DQuat, Option<f64>)> {
        let reader = sightline_sensors::log::LogReader::open(path).ok()?;
        let d = DisplayHeader::of(&reader)?;
        Some((d.sensor_from_display(), d.display_hfov_deg.map(f64::to_radians)))
    }
}

/// Summary statistics of registration errors, degrees.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ErrorStats {
    /// Median: the paper's "typical".
    pub typical_deg: f64,
    /// 95th percentile.
    pub p95_deg: f64,
    /// 99th percentile.
    pub p99_deg: f64,
    /// Maximum: the paper's "peak".
    pub peak_deg: f64,
    /// Root mean square.
    pub rms_deg: f64,
    /// (frame, landmark) pairs.
    pub samples: u64,
    /// Frames with at least one landmark in view.
    pub frames: u64,
}

/// Percentile `p` (0..=1) of sorted values, linearly interpolated.
fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let x = p * (sorted.len() - 1) as f64;
    let (i, f) = (x.floor() as usize, x - x.floor());
    let j = (i + 1).min(sorted.len() - 1);
    sorted[i] + f * (sorted[j] - sorted[i])
}

impl ErrorStats {
    /// From errors in degrees; `None` when there are none.
    #[must_use]
    pub fn from_errors(mut errors: Vec<f64>, frames: u64) -> Option<Self> {
        if errors.is_empty() {
            return None;
        }
        errors.sort_by(f64::total_cmp);
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        Some(Self {
            typical_deg: percentile(&errors, 0.5),
            p95_deg: percentile(&errors, 0.95),
            p99_deg: percentile(&errors, 0.99),
            peak_deg: errors[errors.len() - 1],
            rms_deg: rms,
            samples: errors.len() as u64,
            frames,
        })
    }
}

/// How the tracker's registration-error bound ([`sightline_tracker::bound`]) held: the
/// fraction of (frame, landmark) pairs whose error lay within their bound, and how wide
/// the bound was against the error.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BoundStats {
    /// Pairs whose error was within their bound (the goal: 93–98 % for a 95 % bound).
    pub coverage: f64,
    /// The median bound, degrees.
    pub median_bound_deg: f64,
    /// The median error, degrees.
    pub median_error_deg: f64,
    /// Their ratio (a constant bound on heavy-tailed errors measures about 4).
    pub width_ratio: f64,
    /// Pairs scored.
    pub samples: u64,
}

/// Pairs of (error, bound), degrees; and, where asked, each pair's display time and
/// range.
#[derive(Clone, Debug, Default)]
struct BoundScore {
    errors: Vec<f64>,
    bounds: Vec<f64>,
    kept: Option<Vec<BoundPair>>,
}

/// One scored (frame, landmark) pair and its bound (`eval --bound-csv`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundPair {
    /// Display time, s.
    pub t_s: f64,
    /// The landmark's range, m (infinite: the orientation alone).
    pub range_m: f64,
    /// The registration error, degrees.
    pub error_deg: f64,
    /// Its 95 % bound, degrees.
    pub bound_deg: f64,
}

impl BoundScore {
    fn add(&mut self, t_s: f64, range_m: f64, error_deg: f64, bound_deg: f64) {
        self.errors.push(error_deg);
        self.bounds.push(bound_deg);
        if let Some(k) = &mut self.kept {
            k.push(BoundPair { t_s, range_m, error_deg, bound_deg });
        }
    }

    fn stats(&mut self) -> Option<BoundStats> {
        if self.errors.is_empty() {
            return None;
        }
        let within = self.errors.iter().zip(&self.bounds).filter(|(e, b)| e <= b).count();
        let n = self.errors.len();
        self.errors.sort_by(f64::total_cmp);
        self.bounds.sort_by(f64::total_cmp);
        let (median_error_deg, median_bound_deg) =
            (percentile(&self.errors, 0.5), percentile(&self.bounds, 0.5));
        Some(BoundStats {
            coverage: within as f64 / n as f64,
            median_bound_deg,
            median_error_deg,
            width_ratio: median_bound_deg / median_error_deg,
            samples: n as u64,
        })
    }
}

/// One mode's (and filter's) result.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RunResult {
    /// The mode.
    pub mode: Mode,
    /// The stabilized engine (for raw and calibrated: the one that ran beside them).
    pub filter: FilterKind,
    /// Registration error over frames and landmarks in view, where the log's truth has a
    /// position and landmarks are in view.
    pub registration: Option<ErrorStats>,
    /// BROAD's metric at the display frames, over `movement 1` (all frames without
    /// movement events).
    pub broad: Option<BroadRmse>,
    /// How the registration-error bound held over the scored (frame, landmark) pairs:
    /// the bound at each landmark's range (the GPS position's share included; the
    /// landmark's own `uncertainty_m` not, since the truth here uses the same file).
    pub bound: Option<BoundStats>,
    /// How the orientation bound (a landmark at infinity) held against the registration
    /// error of landmarks at infinity at the image's centre and corners
    /// ([`view_errors_at_infinity`]), five per scored frame: the bound of logs without
    /// positions.
    pub orientation_bound: Option<BoundStats>,
    /// Every scored pair and its bound, where [`EvalSetup::keep_bound_pairs`] asked (the
    /// orientation's, range infinite, where the log has no positions).
    #[serde(skip)]
    pub bound_pairs: Vec<BoundPair>,
    /// Registration error per [`INTERVAL_S`] of display time (scored frames only):
    /// whether it stays bounded over hours.
    pub intervals: Vec<IntervalStats>,
    /// Per frame: display time, median error over the landmarks in view (degrees; NaN
    /// when none), true heading, estimated heading, true roll, estimated roll (degrees):
    /// the plots' series.
    #[serde(skip)]
    pub frames: Vec<FrameRecord>,
}

/// Length of the intervals of [`RunResult::intervals`], s.
pub const INTERVAL_S: f64 = 600.0;

/// Registration error over one interval.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct IntervalStats {
    /// Start of the interval, s.
    pub t0_s: f64,
    /// Median of the frames' median errors, degrees.
    pub typical_deg: f64,
    /// Largest error of any landmark in any frame, degrees.
    pub peak_deg: f64,
    /// Frames scored.
    pub frames: u64,
}

fn intervals(records: &[FrameRecord], peaks: &[(f64, f64)]) -> Vec<IntervalStats> {
    let mut out: Vec<IntervalStats> = Vec::new();
    let mut medians: Vec<f64> = Vec::new();
    let mut current: Option<f64> = None;
    let mut peak = 0.0f64;
    let flush = |t0: f64, medians: &mut Vec<f64>, peak: f64, out: &mut Vec<IntervalStats>| {
        if !medians.is_empty() {
            medians.sort_by(f64::total_cmp);
            out.push(IntervalStats {
                t0_s: t0,
                typical_deg: percentile(medians, 0.5),
                peak_deg: peak,
                frames: medians.len() as u64,
            });
        }
        medians.clear();
    };
    for (r, &(_, p)) in records.iter().filter(|r| r.median_error_deg.is_finite()).zip(peaks) {
        let t0 = (r.t_s / INTERVAL_S).floor() * INTERVAL_S;
        if current != Some(t0) {
            if let Some(c) = current {
                flush(c, &mut medians, peak, &mut out);
            }
            current = Some(t0);
            peak = 0.0;
        }
        medians.push(r.median_error_deg);
        peak = peak.max(p);
    }
    if let Some(c) = current {
        flush(c, &mut medians, peak, &mut out);
    }
    out
}

/// What one frame recorded, for plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameRecord {
    /// Display time, s.
    pub t_s: f64,
    /// Median registration error over the landmarks in view, degrees (NaN: none).
    pub median_error_deg: f64,
    /// True heading (ZYX yaw), degrees.
    pub true_heading_deg: f64,
    /// Displayed heading, degrees.
    pub heading_deg: f64,
    /// True roll, degrees.
    pub true_roll_deg: f64,
    /// Displayed roll, degrees.
    pub roll_deg: f64,
}

/// The landmarks' positions, in the order of the set.
fn landmark_positions(site: &LandmarkSet) -> Vec<Geodetic> {
    site.landmarks.iter().map(|l| l.position).collect()
}

/// Registration errors of one frame, degrees: each landmark in the true view.
#[must_use]
pub fn frame_errors(
    landmarks: &[Geodetic],
    drawn: &DisplayModel,
    seen: &DisplayModel,
    true_q: DQuat,
    true_position: &Geodetic,
    q: DQuat,
    position: &Geodetic,
) -> Vec<f64> {
    frame_errors_at(landmarks, drawn, seen, true_q, true_position, q, position)
        .into_iter()
        .map(|(e, _)| e)
        .collect()
}

/// [`frame_errors`] with each landmark's range from the position used, m. A label is
/// drawn where the `drawn` display (estimated pose, the profile's alignment and field
/// of view) projects the landmark; the eye sees that pixel through the `seen` display
/// (true pose, the rig's own alignment and field of view); the error is the angle from
/// that line of sight to the landmark's true one. With the two displays the same it is
/// the angle between the estimated and the true lines of sight in the sensor's frame.
#[must_use]
pub fn frame_errors_at(
    landmarks: &[Geodetic],
    drawn: &DisplayModel,
    seen: &DisplayModel,
    true_q: DQuat,
    true_position: &Geodetic,
    q: DQuat,
    position: &Geodetic,
) -> Vec<(f64, f64)> {
    let true_frame = LocalNed::new(*true_position);
    let est_frame = LocalNed::new(*position);
    let view = View::new(drawn, seen, true_q, q);
    let mut out = Vec::new();
    for l in landmarks {
        let d_true = true_frame.observe(l, STANDARD_REFRACTION_K).apparent_direction_ned;
        let Some(px) = seen.camera.project(view.true_display.inverse() * d_true) else {
            continue;
        };
        if !seen.camera.contains(px) {
            continue;
        }
        let est = est_frame.observe(l, STANDARD_REFRACTION_K);
        out.push((view.error(d_true, est.apparent_direction_ned).to_degrees(), est.range_m));
    }
    out
}

/// The registration error, degrees, of landmarks at infinity at the centre and the four
/// corners of the true display's image: what the orientation bound (a landmark at
/// infinity) is scored against where a log has no positions (BROAD). The rotation about
/// the line of sight, which BROAD's total counts, moves the centre's not at all and the
/// corners' by its sine of their angle off the centre (22.7° off in a 40° by 23° view).
#[must_use]
pub fn view_errors_at_infinity(
    drawn: &DisplayModel,
    seen: &DisplayModel,
    true_q: DQuat,
    q: DQuat,
) -> [f64; 5] {
    let view = View::new(drawn, seen, true_q, q);
    let (w, h) = (f64::from(seen.camera.width_px), f64::from(seen.camera.height_px));
    [(0.5, 0.5), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)].map(|(u, v)| {
        let ray = seen.camera.ray(DVec2::new(u * w, v * h)).normalize_or_zero();
        let d = view.true_display * ray;
        view.error(d, d).to_degrees()
    })
}

/// A frame's two displays in the world: the true one and the one labels are drawn
/// through.
struct View<'a> {
    drawn: &'a DisplayModel,
    seen: &'a DisplayModel,
    true_display: DQuat,
    display: DQuat,
    /// Whether the two are one display (the labels are then where the eye looks).
    same: bool,
}

impl<'a> View<'a> {
    fn new(drawn: &'a DisplayModel, seen: &'a DisplayModel, true_q: DQuat, q: DQuat) -> Self {
        let (true_display, display) =
            (true_q * seen.sensor_from_display, q * drawn.sensor_from_display);
        Self { drawn, seen, true_display, display, same: drawn == seen }
    }

    /// The angle, radians, between a landmark's true line of sight `d_true` and the one
    /// the eye sees at its label, drawn where the drawn display projects `d_est` (its line
    /// of sight from the position the system uses).
    fn error(&self, d_true: DVec3, d_est: DVec3) -> f64 {
        let in_display = self.display.inverse() * d_est;
        let looked = match self.drawn.camera.project(in_display).filter(|_| !self.same) {
            // The drawn pixel, seen through the true display.
            Some(px) => self.true_display * self.seen.camera.ray(px).normalize_or_zero(),
            // The same display (or a label behind it): the direction itself.
            None => self.true_display * in_display,
        };
        looked.angle_between(d_true)
    }
}

/// One mode and filter being evaluated: its tracker and what it has scored.
struct Run {
    mode: Mode,
    filter: FilterKind,
    tracker: Tracker,
    scored_from: Option<f64>,
    errors: Vec<f64>,
    frames_with_view: u64,
    broad: BroadScore,
    bound: BoundScore,
    orientation_bound: BoundScore,
    records: Vec<FrameRecord>,
    frame_peaks: Vec<(f64, f64)>,
}

impl Run {
    fn result(mut self) -> RunResult {
        let (bound, orientation_bound) = (self.bound.stats(), self.orientation_bound.stats());
        let bound_pairs = if bound.is_some() {
            self.bound.kept.take()
        } else {
            self.orientation_bound.kept.take()
        };
        RunResult {
            mode: self.mode,
            filter: self.filter,
            registration: ErrorStats::from_errors(self.errors, self.frames_with_view),
            broad: self.broad.rmse(),
            bound,
            orientation_bound,
            bound_pairs: bound_pairs.unwrap_or_default(),
            intervals: intervals(&self.records, &self.frame_peaks),
            frames: self.records,
        }
    }
}

/// Every run over one walk of the log.
struct Evaluator<'a> {
    runs: Vec<Run>,
    landmarks: Vec<Geodetic>,
    model: &'a FrameModel,
    /// The display as drawn, and as the eye sees through it.
    drawn: DisplayModel,
    seen: DisplayModel,
    calibration: Option<(&'a str, Collected)>,
}

impl Visitor for Evaluator<'_> {
    type Error = LogError;

    fn frame(
        &mut self,
        time: FrameTime,
        _: &Context,
        to_match: &mut Vec<DisplayFrame>,
    ) -> Result<(), LogError> {
        // Frames rendered before this sample: predicted to their display time.
        for (k, run) in self.runs.iter_mut().enumerate() {
            let e = run.tracker.estimate();
            if e.t_s.is_finite() && (run.mode != Mode::Stabilized || e.health.initialized) {
                let t_display_s = time.display_t_s;
                run.scored_from.get_or_insert(t_display_s + self.model.warmup_s);
                to_match.push(DisplayFrame {
                    run: k,
                    t_display_s,
                    q: e.predict(t_display_s),
                    position: e.position,
                    bound: Some(e.bound(t_display_s)),
                });
            }
        }
        Ok(())
    }

    fn matched(&mut self, m: &MatchedFrame, context: &Context) -> Result<(), LogError> {
        let Some(run) = self.runs.get_mut(m.frame.run) else {
            return Ok(());
        };
        let (f, true_q) = (m.frame, m.true_q);
        let scored = context.scored_phase() && run.scored_from.is_some_and(|t| f.t_display_s >= t);
        if scored {
            let o = orientation_error(f.q, true_q);
            run.broad.add(o);
            if let Some(b) = &f.bound {
                let bound = b.orientation_deg();
                for e in view_errors_at_infinity(&self.drawn, &self.seen, true_q, f.q) {
                    run.orientation_bound.add(f.t_display_s, f64::INFINITY, e, bound);
                }
            }
        }
        let mut median = f64::NAN;
        if let (Some(tpos), Some(pos)) = (m.true_position, f.position)
            && !self.landmarks.is_empty()
        {
            let (drawn, seen) = (&self.drawn, &self.seen);
            let ranged = frame_errors_at(&self.landmarks, drawn, seen, true_q, &tpos, f.q, &pos);
            if let (Some(b), true) = (&f.bound, scored) {
                for &(error, range) in &ranged {
                    run.bound.add(f.t_display_s, range, error, b.at(range, None).0);
                }
            }
            let mut e: Vec<f64> = ranged.into_iter().map(|(e, _)| e).collect();
            if !e.is_empty() && scored {
                run.frames_with_view += 1;
                e.sort_by(f64::total_cmp);
                median = percentile(&e, 0.5);
                run.frame_peaks.push((f.t_display_s, e[e.len() - 1]));
                run.errors.extend_from_slice(&e);
            }
        }
        let (te, ee) = (EulerZyx::from_quat(true_q), EulerZyx::from_quat(f.q));
        run.records.push(FrameRecord {
            t_s: f.t_display_s,
            median_error_deg: median,
            true_heading_deg: te.yaw_rad.to_degrees(),
            heading_deg: ee.yaw_rad.to_degrees(),
            true_roll_deg: te.roll_rad.to_degrees(),
            roll_deg: ee.roll_rad.to_degrees(),
        });
        Ok(())
    }

    fn record(&mut self, r: &Record<'_>, _: &Context) -> Result<(), LogError> {
        for run in &mut self.runs {
            run.tracker.push(r.t_s, r.sample);
        }
        if let Some((source, c)) = self.calibration.as_mut() {
            c.push(source, r.line, r.t_s, r.sample, &mut |_| {});
        }
        Ok(())
    }
}

/// What one evaluation found.
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// One result per mode and filter, in the order asked.
    pub runs: Vec<RunResult>,
    /// What the walk read.
    pub walk: Walk,
    /// What calibration collects from the same log, where asked (the plots of the
    /// latency curve and the compass map).
    pub collected: Option<Collected>,
}

/// What an evaluation runs.
#[derive(Clone, Copy, Debug)]
pub struct EvalSetup<'a> {
    /// Each mode with its stabilizing filter ([`runs`]).
    pub runs: &'a [(Mode, FilterKind)],
    /// Every tracker is set up as this one, but for its filter.
    pub config: &'a TrackerConfig,
    /// The landmarks the registration error is measured at.
    pub site: Option<&'a LandmarkSet>,
    /// How frames are made.
    pub model: &'a FrameModel,
    /// Also collect what calibration needs from the same walk (for the figures).
    pub collect_calibration: bool,
    /// A second log whose truth and events are merged in (`--truth LOG`).
    pub truth: Option<&'a Path>,
    /// Keep every scored pair and its bound ([`RunResult::bound_pairs`]).
    pub keep_bound_pairs: bool,
}

/// Evaluate `setup`'s runs over one walk of the log at `path`.
pub fn evaluate(
    path: &Path,
    setup: &EvalSetup<'_>,
    watch: &mut dyn Watch,
) -> Result<Evaluation, LogError> {
    let EvalSetup { runs, config, site, model, collect_calibration, truth, keep_bound_pairs } =
        *setup;
    let kept = || BoundScore { kept: keep_bound_pairs.then(Vec::new), ..BoundScore::default() };
    let source = path.display().to_string();
    let drawn = DisplayModel::drawn(&config.profile, model.camera);
    let seen = DisplayModel::of_log(path, model.camera)
        .or_else(|| truth.and_then(|t| DisplayModel::of_log(t, model.camera)))
        .unwrap_or(drawn);
    let mut evaluator = Evaluator {
        runs: runs
            .iter()
            .map(|&(mode, filter)| {
                let mut tracker = Tracker::new(TrackerConfig { filter, ..config.clone() });
                tracker.set_mode(mode);
                Run {
                    mode,
                    filter,
                    tracker,
                    scored_from: None,
                    errors: Vec::new(),
                    frames_with_view: 0,
                    broad: BroadScore::default(),
                    bound: kept(),
                    orientation_bound: kept(),
                    records: Vec::new(),
                    frame_peaks: Vec::new(),
                }
            })
            .collect(),
        landmarks: site.map(landmark_positions).unwrap_or_default(),
        model,
        drawn,
        seen,
        calibration: collect_calibration.then(|| (source.as_str(), Collected::default())),
    };
    let frames =
        FrameOptions { rate_hz: Some(model.rate_hz), display_latency_s: model.display_latency_s };
    let walk = drive::walk_with_truth(path, truth, frames, &mut evaluator, watch)?;
    let collected = evaluator.calibration.take().map(|(_, mut c)| {
        c.bad_lines = walk.bad_lines;
        c.finish();
        c
    });
    Ok(Evaluation { runs: evaluator.runs.into_iter().map(Run::result).collect(), walk, collected })
}

/// The runs `eval` makes: raw, calibrated, and stabilized with each filter.
#[must_use]
pub fn runs() -> Vec<(Mode, FilterKind)> {
    let mut v = vec![(Mode::Raw, FilterKind::Paper), (Mode::Calibrated, FilterKind::Paper)];
    v.extend(FilterKind::ALL.iter().map(|f| (Mode::Stabilized, *f)));
    v
}

/// `sightline eval --json` (docs/contracts.md): how the frames were made and each run's
/// result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EvalReport<'a> {
    /// The log.
    pub log: String,
    /// Display frames per second.
    pub frame_rate_hz: f64,
    /// From rendering to display, ms.
    pub display_latency_ms: f64,
    /// The display's horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// The start-up not scored, s.
    pub warmup_s: f64,
    /// Lines of the log that did not decode.
    pub bad_lines: u64,
    /// Per mode and filter.
    pub runs: &'a [RunResult],
}

impl<'a> EvalReport<'a> {
    /// The report of `evaluation` of `log` with frames made as `model` makes them.
    #[must_use]
    pub fn new(log: &Path, model: &FrameModel, evaluation: &'a Evaluation) -> Self {
        Self {
            log: log.display().to_string(),
            frame_rate_hz: model.rate_hz,
            display_latency_ms: model.display_latency_s * 1000.0,
            hfov_deg: model.camera.hfov_rad.to_degrees(),
            warmup_s: model.warmup_s,
            bad_lines: evaluation.walk.bad_lines,
            runs: &evaluation.runs,
        }
    }
}

/// The table `sightline eval` prints.
impl std::fmt::Display for EvalReport<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: registration error at {} Hz frames seen {:.1} ms after rendering",
            self.log, self.frame_rate_hz, self.display_latency_ms
        )?;
        writeln!(
            f,
            "{:<11} {:<7} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8} | BROAD total / heading / inclination RMSE",
            "mode", "filter", "typical", "p95", "p99", "peak", "RMS", "frames"
        )?;
        for r in self.runs {
            let reg = r.registration.map_or_else(
                || format!("{:>8} {:>7} {:>7} {:>7} {:>7} {:>8}", "-", "-", "-", "-", "-", 0),
                |s| {
                    format!(
                        "{:>7.3}° {:>6.3}° {:>6.3}° {:>6.3}° {:>6.3}° {:>8}",
                        s.typical_deg, s.p95_deg, s.p99_deg, s.peak_deg, s.rms_deg, s.frames
                    )
                },
            );
            let broad = r.broad.map_or_else(
                || "-".to_owned(),
                |b| {
                    format!(
                        "{:.2}° / {:.2}° / {:.2}°",
                        b.total_deg, b.heading_deg, b.inclination_deg
                    )
                },
            );
            let filter = if r.mode == Mode::Stabilized { r.filter.name() } else { "-" };
            writeln!(f, "{:<11} {:<7} {reg} | {broad}", r.mode.name(), filter)?;
        }
        writeln!(
            f,
            "the 95 % registration bound: pairs within it, its median (× the median error)"
        )?;
        for r in self.runs {
            let Some(b) = r.bound.or(r.orientation_bound) else { continue };
            let filter = if r.mode == Mode::Stabilized { r.filter.name() } else { "-" };
            writeln!(
                f,
                "{:<11} {:<7} {:>5.1} % within, median {:.2}° ({:.1}×){}",
                r.mode.name(),
                filter,
                100.0 * b.coverage,
                b.median_bound_deg,
                b.width_ratio,
                if r.bound.is_none() { " (orientation alone)" } else { "" }
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::attitude::EulerZyx;

    #[test]
    fn a_landmark_at_infinity_sees_a_turn_but_not_a_roll_about_its_line_of_sight() {
        let camera = Camera { width_px: 1280, height_px: 720, hfov_rad: 40f64.to_radians() };
        let display = DisplayModel { sensor_from_display: DQuat::IDENTITY, camera };
        let truth = EulerZyx { yaw_rad: 0.7, pitch_rad: 0.1, roll_rad: 0.05 }.to_quat();
        let at = |error: DQuat| view_errors_at_infinity(&display, &display, truth, truth * error);
        // 1° about the line of sight (the sensor's x): the centre does not move, the
        // corners, 22.7° off it (tan² 20° + tan² 11.6° = tan² 22.7°), by 1° × sin 22.7°.
        let rolled = at(DQuat::from_rotation_x(1f64.to_radians()));
        assert!(rolled[0] < 1e-9, "{rolled:?}");
        let off = (20f64.to_radians().tan().powi(2) + (0.5 * camera.vfov_rad()).tan().powi(2))
            .sqrt()
            .atan();
        for e in &rolled[1..] {
            assert!((e - off.sin()).abs() < 1e-3, "{e} against {}", off.sin());
        }
        // 1° of heading (about the sensor's z, level): all five by about 1°, the centre
        // exactly.
        let turned = at(DQuat::from_rotation_z(1f64.to_radians()));
        assert!((turned[0] - 1.0).abs() < 1e-9, "{turned:?}");
        assert!(turned.iter().all(|e| (e - 1.0).abs() < 0.1), "{turned:?}");
    }

    #[test]
    fn percentiles_interpolate() {
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        assert!((percentile(&v, 0.5) - 50.0).abs() < 1e-12);
        assert!((percentile(&v, 0.95) - 95.0).abs() < 1e-12);
        let s = ErrorStats::from_errors(vec![3.0, 4.0], 1).expect("stats");
        assert!((s.rms_deg - 12.5f64.sqrt()).abs() < 1e-12);
        assert!((s.peak_deg - 4.0).abs() < 1e-12);
        assert!(ErrorStats::from_errors(vec![], 0).is_none());
    }

    #[test]
    fn a_heading_error_is_the_registration_error_of_a_level_landmark() {
        // A landmark 10 km due east, at eye height; the estimate 2° off in heading:
        // the anchor is drawn 2° off.
        let eye = Geodetic::from_degrees(34.0, -118.0, 100.0);
        let frame = LocalNed::new(eye);
        let l = frame.to_geodetic(DVec3::new(0.0, 10_000.0, 0.0));
        let truth = EulerZyx::from_degrees(90.0, 0.0, 0.0).to_quat();
        let est = EulerZyx::from_degrees(92.0, 0.0, 0.0).to_quat();
        let cam = DisplayModel {
            sensor_from_display: DQuat::IDENTITY,
            camera: FrameModel::default().camera,
        };
        let e = frame_errors(&[l], &cam, &cam, truth, &eye, est, &eye);
        assert_eq!(e.len(), 1);
        assert!((e[0] - 2.0).abs() < 1e-6, "{e:?}");
        // Out of the true view: not counted.
        let away = EulerZyx::from_degrees(270.0, 0.0, 0.0).to_quat();
        assert!(frame_errors(&[l], &cam, &cam, away, &eye, away, &eye).is_empty());
    }

    #[test]
    fn the_display_the_eye_sees_through_is_what_is_scored() {
        // A landmark 10 km due east, 15° right of the line of sight; the pose exact.
        let eye = Geodetic::from_degrees(34.0, -118.0, 100.0);
        let frame = LocalNed::new(eye);
        let l = frame.to_geodetic(DVec3::new(0.0, 10_000.0, 0.0));
        let q = EulerZyx::from_degrees(75.0, 0.0, 0.0).to_quat();
        let camera = FrameModel::default().camera;
        let level = DisplayModel { sensor_from_display: DQuat::IDENTITY, camera };
        // The display pitched 1.5° up on the sensors: drawn as if level, a label 15° out
        // is off by the turn about the display's y axis, 1.5° × cos 15°; drawn with the
        // alignment, by nothing.
        let pitched = DisplayModel {
            sensor_from_display: EulerZyx::from_degrees(0.0, 1.5, 0.0).to_quat(),
            camera,
        };
        let e = frame_errors(&[l], &level, &pitched, q, &eye, q, &eye);
        assert!((e[0] - 1.5 * 15f64.to_radians().cos()).abs() < 0.005, "{e:?}");
        let e = frame_errors(&[l], &pitched, &pitched, q, &eye, q, &eye);
        assert!(e[0].abs() < 1e-9, "{e:?}");
        // A 42° display drawn as 40°: the label lands where a 40° pinhole puts 15°, which
        // the 42° display shows at atan(f40/f42 · tan 15°).
        let wide =
            DisplayModel { camera: Camera { hfov_rad: 42f64.to_radians(), ..camera }, ..level };
        let e = frame_errors(&[l], &level, &wide, q, &eye, q, &eye);
        // f40/f42 = tan 21° / tan 20°.
        let ratio = (21f64.to_radians().tan()) / (20f64.to_radians().tan());
        let expected = (15f64.to_radians().tan() * ratio).atan().to_degrees() - 15.0;
        assert!((e[0] - expected).abs() < 1e-6 && expected > 0.5, "{e:?} against {expected}");
    }
}
