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

use std::collections::VecDeque;
use std::path::Path;

use glam::DQuat;

use crate::camera::Camera;
use crate::fusion::replay::FrameClock;
use crate::fusion::score::{BroadRmse, BroadScore, orientation_error};
use crate::fusion::{FilterKind, Mode, Tracker, TrackerConfig};
use crate::geo::{Geodetic, LocalFrame, STANDARD_REFRACTION_K};
use crate::landmarks::LandmarkSet;
use crate::sensors::Sample;
use crate::sensors::log::{LogError, LogReader};

/// How frames are made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameModel {
    /// Display frames per second (the paper's 60 Hz).
    pub rate_hz: f64,
    /// From rendering a frame to its being seen, s (one frame: the paper's
    /// one-frame-ahead prediction).
    pub display_latency_s: f64,
    /// The display's camera: which landmarks are in view.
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
            camera: Camera {
                width_px: 1280,
                height_px: 720,
                hfov_rad: 40f64.to_radians(),
            },
            warmup_s: 2.0,
        }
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
    for (r, &(_, p)) in records
        .iter()
        .filter(|r| r.median_error_deg.is_finite())
        .zip(peaks)
    {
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

/// A display frame: when it is seen, the pose it is drawn with and the position the
/// system uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplayFrame {
    /// Display time, s.
    pub t_display_s: f64,
    /// The drawn `ned_from_sensor` (predicted to the display time).
    pub q: DQuat,
    /// The position used, if any.
    pub position: Option<Geodetic>,
}

/// A display frame with the truth of its moment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchedFrame {
    /// The frame.
    pub frame: DisplayFrame,
    /// The true orientation at its display time (slerped between truth samples).
    pub true_q: DQuat,
    /// The true position (the later sample's, else the earlier's).
    pub true_position: Option<Geodetic>,
}

/// Display frames waiting for the truth of their display time: a log's truth comes
/// after the frames it describes are made, so each frame waits for the first truth
/// sample at or after its display time and is slerped from the one before. Frames
/// before the first truth sample are dropped. What `eval` scores and
/// `replay --frames` draws.
#[derive(Clone, Debug, Default)]
pub struct TruthMatcher {
    pending: VecDeque<DisplayFrame>,
    prev: Option<(f64, DQuat, Option<Geodetic>)>,
}

impl TruthMatcher {
    /// A frame made, to be matched.
    pub fn frame(&mut self, frame: DisplayFrame) {
        self.pending.push_back(frame);
    }

    /// A truth sample at `t_s`: the frames it completes, in order, appended to `out`.
    pub fn truth(
        &mut self,
        t_s: f64,
        q: DQuat,
        position: Option<Geodetic>,
        out: &mut Vec<MatchedFrame>,
    ) {
        if let Some((tp, qp, pp)) = self.prev {
            while let Some(f) = self.pending.front().copied() {
                if f.t_display_s > t_s {
                    break;
                }
                self.pending.pop_front();
                if f.t_display_s < tp || t_s <= tp {
                    continue;
                }
                let a = (f.t_display_s - tp) / (t_s - tp);
                out.push(MatchedFrame {
                    frame: f,
                    true_q: qp.slerp(q, a),
                    true_position: position.or(pp),
                });
            }
        } else {
            // Frames shown before the first truth sample cannot be matched.
            while self.pending.front().is_some_and(|f| f.t_display_s <= t_s) {
                self.pending.pop_front();
            }
        }
        self.prev = Some((t_s, q, position));
    }

    /// Whether a truth sample has been seen.
    #[must_use]
    pub fn has_truth(&self) -> bool {
        self.prev.is_some()
    }
}

/// The landmarks' positions, in the order of the set.
fn landmark_positions(site: &LandmarkSet) -> Vec<Geodetic> {
    site.landmarks.iter().map(|l| l.position).collect()
}

/// Registration errors of one frame, degrees: each landmark in the true view.
#[must_use]
pub fn frame_errors(
    landmarks: &[Geodetic],
    camera: &Camera,
    true_q: DQuat,
    true_position: &Geodetic,
    q: DQuat,
    position: &Geodetic,
) -> Vec<f64> {
    let true_frame = LocalFrame::new(*true_position);
    let est_frame = LocalFrame::new(*position);
    let (w, h) = (f64::from(camera.width_px), f64::from(camera.height_px));
    let mut out = Vec::new();
    for l in landmarks {
        let d_true = true_frame
            .observe(l, STANDARD_REFRACTION_K)
            .apparent_direction_ned;
        let Some(px) = camera.project(true_q.inverse() * d_true) else {
            continue;
        };
        if !(0.0..=w).contains(&px.x) || !(0.0..=h).contains(&px.y) {
            continue;
        }
        let d_est = est_frame
            .observe(l, STANDARD_REFRACTION_K)
            .apparent_direction_ned;
        let seen = true_q * (q.inverse() * d_est);
        out.push(seen.angle_between(d_true).to_degrees());
    }
    out
}

/// Evaluate one mode with one filter over the log.
pub fn run(
    path: &Path,
    config: TrackerConfig,
    mode: Mode,
    site: Option<&LandmarkSet>,
    frames: &FrameModel,
    on_error: &mut dyn FnMut(&LogError),
) -> Result<RunResult, LogError> {
    let filter = config.filter;
    let mut reader = LogReader::open(path)?;
    let mut tracker = Tracker::new(config);
    tracker.set_mode(mode);
    let landmarks = site.map(landmark_positions).unwrap_or_default();
    let mut clock = FrameClock::new(frames.rate_hz);
    let mut matcher = TruthMatcher::default();
    let mut matched = Vec::new();
    let mut movement: Option<bool> = None;
    let (mut errors, mut frames_with_view) = (Vec::new(), 0u64);
    let mut broad = BroadScore::default();
    let mut records = Vec::new();
    let mut scored_from: Option<f64> = None;
    let mut frame_peaks: Vec<(f64, f64)> = Vec::new();
    while let Some(item) = reader.next_sample() {
        let (t, sample) = match item {
            Ok((_, t, s)) => (t, s),
            Err(e) => {
                on_error(&e);
                continue;
            }
        };
        // Frames rendered before this sample: predicted to their display time.
        while let Some(render_t) = clock.next_before(t) {
            let e = tracker.estimate();
            if e.t_s.is_finite() && (mode != Mode::Stabilized || e.health.initialized) {
                let t_display_s = render_t + frames.display_latency_s;
                scored_from.get_or_insert(t_display_s + frames.warmup_s);
                matcher.frame(DisplayFrame {
                    t_display_s,
                    q: e.predict(t_display_s),
                    position: e.position,
                });
            }
        }
        match &sample {
            Sample::Event(ev) if ev.kind == "movement" => movement = Some(ev.args.trim() == "1"),
            Sample::Truth(truth) => {
                // Score the frames whose display time this truth sample passes.
                matched.clear();
                matcher.truth(t, truth.ned_from_sensor, truth.position, &mut matched);
                for m in &matched {
                    let (f, true_q) = (m.frame, m.true_q);
                    let scored =
                        movement.unwrap_or(true) && scored_from.is_some_and(|t| f.t_display_s >= t);
                    if scored {
                        broad.add(orientation_error(f.q, true_q));
                    }
                    let mut median = f64::NAN;
                    if let (Some(tpos), Some(pos)) = (m.true_position, f.position)
                        && !landmarks.is_empty()
                    {
                        let mut e =
                            frame_errors(&landmarks, &frames.camera, true_q, &tpos, f.q, &pos);
                        if !e.is_empty() && scored {
                            frames_with_view += 1;
                            e.sort_by(f64::total_cmp);
                            median = percentile(&e, 0.5);
                            frame_peaks.push((f.t_display_s, e[e.len() - 1]));
                            errors.extend_from_slice(&e);
                        }
                    }
                    let (te, ee) = (
                        crate::attitude::EulerZyx::from_quat(true_q),
                        crate::attitude::EulerZyx::from_quat(f.q),
                    );
                    records.push(FrameRecord {
                        t_s: f.t_display_s,
                        median_error_deg: median,
                        true_heading_deg: te.yaw_rad.to_degrees(),
                        heading_deg: ee.yaw_rad.to_degrees(),
                        true_roll_deg: te.roll_rad.to_degrees(),
                        roll_deg: ee.roll_rad.to_degrees(),
                    });
                }
            }
            _ => {}
        }
        tracker.push(t, &sample);
    }
    Ok(RunResult {
        mode,
        filter,
        registration: ErrorStats::from_errors(errors, frames_with_view),
        broad: broad.rmse(),
        intervals: intervals(&records, &frame_peaks),
        frames: records,
    })
}

/// The runs `eval` makes: raw, calibrated, and stabilized with each filter.
#[must_use]
pub fn runs() -> Vec<(Mode, FilterKind)> {
    let mut v = vec![
        (Mode::Raw, FilterKind::Paper),
        (Mode::Calibrated, FilterKind::Paper),
    ];
    v.extend(FilterKind::ALL.iter().map(|f| (Mode::Stabilized, *f)));
    v
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::EulerZyx;
    use glam::DVec3;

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
        let frame = LocalFrame::new(eye);
        let l = frame.to_geodetic(DVec3::new(0.0, 10_000.0, 0.0));
        let truth = EulerZyx::from_degrees(90.0, 0.0, 0.0).to_quat();
        let est = EulerZyx::from_degrees(92.0, 0.0, 0.0).to_quat();
        let cam = FrameModel::default().camera;
        let e = frame_errors(&[l], &cam, truth, &eye, est, &eye);
        assert_eq!(e.len(), 1);
        assert!((e[0] - 2.0).abs() < 1e-6, "{e:?}");
        // Out of the true view: not counted.
        let away = EulerZyx::from_degrees(270.0, 0.0, 0.0).to_quat();
        assert!(frame_errors(&[l], &cam, away, &eye, away, &eye).is_empty());
    }
}
