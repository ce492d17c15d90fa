//! The live session behind the viewer: a source (the simulated rig, a log replayed in
//! real time, or serial devices) feeding the fusion worker; each display frame's pose
//! predicted to the moment it is seen; the truth at that moment where it is known (the
//! simulated world, the registration error); and what the panel shows and does — sensor
//! status, the plots of Figures 9–11, and live calibration.
//!
//! Knows sensors, fusion, calibration and evaluation; knows nothing of windows, GPUs or
//! egui (the `app` and `ui` modules sit on top), so all of it is tested without a
//! display.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, TryRecvError, sync_channel};
use std::sync::{Arc, Mutex};

use glam::DQuat;

use crate::attitude::EulerZyx;
use crate::calib::{self, Collected};
use crate::camera::Camera;
use crate::fusion::worker::{Command, Worker};
use crate::fusion::{Estimate, FilterKind, Mode, PaperGains, TrackerConfig};
use crate::geo::Geodetic;
use crate::landmarks::LandmarkSet;
use crate::profile::Profile;
use crate::sensors::Sample;
use crate::sensors::Timed;
use crate::sensors::serial::{DeviceConfig, DeviceStatus};
use crate::sensors::simulate::{Rig, RigParams, Scenario};
use crate::sensors::source::{DeviceSource, LogSource, Pace, Playback, SimSource, Source};

/// Why a session could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The log could not be opened.
    #[error(transparent)]
    Log(#[from] crate::sensors::log::LogError),
    /// A serial reader thread could not start.
    #[error("starting the serial readers: {0}")]
    Devices(std::io::Error),
    /// The fusion worker's thread could not start.
    #[error("starting the fusion worker: {0}")]
    Worker(std::io::Error),
}

/// Where samples come from.
#[derive(Clone, Debug, PartialEq)]
pub enum SourceSpec {
    /// The simulated rig at the site (its truth draws the world).
    Sim {
        /// What it does.
        scenario: Scenario,
        /// Its seed (the rig's hardware and motion).
        seed: u64,
        /// Its length, s (`None`: the scenario's own).
        duration_s: Option<f64>,
        /// Its physical parameters.
        params: Box<RigParams>,
    },
    /// A session log replayed in real time (its truth, if any, draws the world).
    Log(PathBuf),
    /// Serial devices.
    Devices(Vec<DeviceConfig>),
}

/// The tap's depth: a second of 1 kHz samples and then some; the render thread drains
/// it every frame.
pub const TAP_DEPTH: usize = 4096;

/// The truth at any time, where the source knows it: the simulated rig itself (exact at
/// any time), or a second reader of the log running ahead of the display (slerped
/// between the log's truth samples).
enum Truth {
    None,
    Sim(Box<Rig>),
    Log {
        path: PathBuf,
        reader: Box<LogSource>,
        ring: VecDeque<(f64, DQuat, Option<Geodetic>)>,
        ended: bool,
    },
}

impl Truth {
    fn log(path: &Path) -> Self {
        match LogSource::open(path, Pace::AsFastAsPossible) {
            Ok(reader) => Truth::Log {
                path: path.to_owned(),
                reader: Box::new(reader),
                ring: VecDeque::new(),
                ended: false,
            },
            Err(_) => Truth::None,
        }
    }

    /// True orientation and position at `t_s`.
    fn at(&mut self, t_s: f64) -> Option<(DQuat, Option<Geodetic>)> {
        match self {
            Truth::None => None,
            Truth::Sim(rig) => Some((rig.true_orientation_at(t_s), Some(rig.eye()))),
            Truth::Log {
                path,
                reader,
                ring,
                ended,
            } => {
                if ring.front().is_some_and(|f| f.0 > t_s) {
                    // Seeked back past what is kept: read again from the start.
                    if let Ok(r) = LogSource::open(path, Pace::AsFastAsPossible) {
                        **reader = r;
                        ring.clear();
                        *ended = false;
                    }
                }
                while !*ended && ring.back().is_none_or(|b| b.0 < t_s) {
                    match reader.next_blocking() {
                        Some(Ok(Timed {
                            t_s: t,
                            sample: Sample::Truth(truth),
                        })) => {
                            ring.push_back((t, truth.ned_from_sensor, truth.position));
                        }
                        Some(_) => {}
                        None => *ended = true,
                    }
                }
                while ring.len() > 2 && ring[1].0 <= t_s {
                    ring.pop_front();
                }
                match (ring.front(), ring.get(1)) {
                    (Some(a), Some(b)) if a.0 <= t_s && b.0 > a.0 => {
                        let f = ((t_s - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
                        Some((a.1.slerp(b.1, f), b.2.or(a.2)))
                    }
                    (Some(a), _) if (t_s - a.0).abs() < 0.1 => Some((a.1, a.2)),
                    _ => None,
                }
            }
        }
    }
}

/// Counts and rates of one stream, for the status panel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamStatus {
    /// Samples seen.
    pub count: u64,
    /// Samples per second over the last whole second of source time.
    pub rate_hz: f64,
    /// Source time of the last one, s.
    pub last_s: Option<f64>,
    window_start_s: f64,
    window_count: u64,
}

impl StreamStatus {
    fn saw(&mut self, t_s: f64) {
        self.count += 1;
        self.last_s = Some(t_s);
        if t_s - self.window_start_s >= 1.0 || t_s < self.window_start_s {
            let span = t_s - self.window_start_s;
            self.rate_hz = if span > 0.0 && span < 2.0 {
                self.window_count as f64 / span
            } else {
                0.0
            };
            self.window_start_s = t_s;
            self.window_count = 0;
        }
        self.window_count += 1;
    }

    /// Seconds since the last one, at source time `now_s`.
    #[must_use]
    pub fn age_s(&self, now_s: f64) -> Option<f64> {
        self.last_s.map(|t| (now_s - t).max(0.0))
    }
}

/// Per-stream status of the samples the viewer has seen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorStatus {
    /// Gyro samples.
    pub gyro: StreamStatus,
    /// TCM2 words.
    pub compass: StreamStatus,
    /// NMEA sentences.
    pub gps: StreamStatus,
    /// Accelerometer and magnetometer samples.
    pub imu: StreamStatus,
    /// Truth samples.
    pub truth: StreamStatus,
    /// The last GPS fix's quality and satellites, as text.
    pub last_fix: Option<String>,
    /// TCM2 words marked unusable (E002/E004) or missing fields.
    pub compass_unusable: u64,
    /// Samples the tracker refused as not finite or physically impossible.
    pub rejected: u64,
    /// The serial devices, where the source is devices.
    pub devices: Vec<(DeviceConfig, DeviceStatus)>,
}

/// One point of the live plots: time and degrees.
pub type PlotPoint = [f64; 2];

/// The series of the live plots (Figures 9–11: the compass against the fused
/// estimate), over the last [`Plots::window_s`] seconds of source time.
#[derive(Clone, Debug, PartialEq)]
pub struct Plots {
    /// How much is kept, s.
    pub window_s: f64,
    /// The calibrated compass heading at each word's receipt, degrees (true).
    pub compass_heading: VecDeque<PlotPoint>,
    /// The displayed heading at each frame's display time, degrees.
    pub fused_heading: VecDeque<PlotPoint>,
    /// The true heading at each frame's display time, degrees.
    pub true_heading: VecDeque<PlotPoint>,
    /// The compass roll at each word's receipt, degrees.
    pub compass_roll: VecDeque<PlotPoint>,
    /// The displayed roll per frame, degrees.
    pub fused_roll: VecDeque<PlotPoint>,
    /// The true roll per frame, degrees.
    pub true_roll: VecDeque<PlotPoint>,
    /// The frame's largest registration error, degrees.
    pub error: VecDeque<PlotPoint>,
}

impl Default for Plots {
    fn default() -> Self {
        Self {
            window_s: 20.0,
            compass_heading: VecDeque::new(),
            fused_heading: VecDeque::new(),
            true_heading: VecDeque::new(),
            compass_roll: VecDeque::new(),
            fused_roll: VecDeque::new(),
            true_roll: VecDeque::new(),
            error: VecDeque::new(),
        }
    }
}

impl Plots {
    fn push(series: &mut VecDeque<PlotPoint>, t_s: f64, value: f64, window_s: f64) {
        if series.back().is_some_and(|b| b[0] > t_s) {
            series.clear(); // seeked back
        }
        series.push_back([t_s, value]);
        while series.front().is_some_and(|f| f[0] < t_s - window_s) {
            series.pop_front();
        }
    }

    /// Headings unwrapped to lie within 180° of `reference_deg` (so a plot across north
    /// is one line).
    #[must_use]
    pub fn near(value_deg: f64, reference_deg: f64) -> f64 {
        reference_deg + (value_deg - reference_deg + 540.0).rem_euclid(360.0) - 180.0
    }
}

/// The registration error readout.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RegistrationReadout {
    /// This frame's median over the landmarks in the true view, degrees.
    pub frame_typical_deg: f64,
    /// This frame's largest, degrees.
    pub frame_peak_deg: f64,
    /// Landmarks in the true view.
    pub in_view: usize,
    /// Median of the frame medians over the last 10 s, degrees.
    pub recent_typical_deg: f64,
    /// Largest over the last 10 s, degrees.
    pub recent_peak_deg: f64,
}

/// A capture the operator started and the calibration waits on.
#[derive(Clone, Debug, PartialEq)]
pub enum Capture {
    /// Hold still until `until_s`: the gyro bias.
    Bias {
        /// Source time it ends, s.
        until_s: f64,
    },
    /// The rig rests on the turntable at a reading until `until_s`.
    Turntable {
        /// The turntable's reading, degrees.
        reading_deg: f64,
        /// Source time it ends, s.
        until_s: f64,
    },
    /// The line of sight rests on a landmark until `until_s`.
    Sighting {
        /// The landmark's id.
        id: String,
        /// Source time it ends, s.
        until_s: f64,
    },
}

/// How long the rig must rest for each capture, s (the bias average; a turntable step
/// or sighting is averaged by calibration over its rest).
pub const BIAS_CAPTURE_S: f64 = 5.0;
/// See [`BIAS_CAPTURE_S`].
pub const REST_CAPTURE_S: f64 = 2.0;
/// How much gyro and compass data live calibration keeps, s.
pub const CALIBRATION_WINDOW_S: f64 = 900.0;
/// A bias capture is refused when the rig turned more than this during it, °/s RMS
/// about the mean: a held rig is under 0.3 °/s (the sim's jitter, the paper's wind).
pub const STILL_SPREAD_DPS: f64 = 1.0;

/// Live calibration: every sample the viewer sees, windowed, as calibration collects
/// it from a log, with the operator's captures as events; the computations are
/// `calib`'s own.
#[derive(Debug, Default)]
pub struct LiveCalibration {
    /// What calibration would read from a log of the last [`CALIBRATION_WINDOW_S`].
    pub collected: Collected,
    /// The capture in progress.
    pub capture: Option<Capture>,
    /// What happened, newest last (for the panel).
    pub messages: VecDeque<String>,
    events: u64,
    running: Option<Receiver<(Profile, calib::Report)>>,
}

impl LiveCalibration {
    fn say(&mut self, text: String) {
        self.messages.push_back(text);
        while self.messages.len() > 8 {
            self.messages.pop_front();
        }
    }

    fn event(&mut self, t_s: f64, kind: &str, args: &str) {
        self.events += 1;
        let sample = Sample::Event(crate::sensors::Event {
            t_s,
            kind: kind.to_owned(),
            args: args.to_owned(),
        });
        self.collected
            .push("live", self.events, t_s, &sample, &mut |_| {});
    }

    fn push(&mut self, t_s: f64, sample: &Sample) {
        self.collected.push("live", 0, t_s, sample, &mut |_| {});
        if self
            .collected
            .gyro
            .first()
            .is_some_and(|g| g.0 < t_s - CALIBRATION_WINDOW_S - 60.0)
        {
            self.collected.forget_before(t_s - CALIBRATION_WINDOW_S);
        }
    }

    /// Start a capture at source time `now_s` (one at a time).
    pub fn start(&mut self, capture: Capture, now_s: f64) -> Result<(), String> {
        if self.capture.is_some() {
            return Err("a capture is already running".into());
        }
        match &capture {
            Capture::Bias { .. } => self.event(now_s, "still", ""),
            Capture::Turntable { reading_deg, .. } => {
                if !reading_deg.is_finite() {
                    return Err("the turntable reading is not a number".into());
                }
                self.event(now_s, "turntable", &format!("{reading_deg}"));
            }
            Capture::Sighting { id, .. } => self.event(now_s, "sighting", id),
        }
        self.capture = Some(capture);
        Ok(())
    }

    /// Advance to source time `now_s`: end a capture that is due. A bias capture
    /// yields its bias (the profile with it), or why not.
    fn tick(&mut self, now_s: f64, profile: &Profile) -> Option<Result<Profile, String>> {
        let until = match &self.capture {
            Some(
                Capture::Bias { until_s }
                | Capture::Turntable { until_s, .. }
                | Capture::Sighting { until_s, .. },
            ) => *until_s,
            None => return None,
        };
        if now_s < until {
            return None;
        }
        let capture = self.capture.take()?;
        self.event(now_s, "moving", "");
        match capture {
            Capture::Bias { .. } => {
                let Some(&(t0, t1)) = self.collected.still.last() else {
                    return Some(Err("no still period was recorded".into()));
                };
                let result = calib::gyro::bias_from_still(&self.collected.gyro, &[(t0, t1)]);
                Some(match result {
                    Ok(b) => {
                        let spread = b.sigma_rps * (b.samples as f64).sqrt();
                        if spread.max_element().to_degrees() > STILL_SPREAD_DPS {
                            Err(format!(
                                "the rig moved during the capture ({:.2} °/s RMS; hold it still)",
                                spread.max_element().to_degrees()
                            ))
                        } else {
                            let mut p = profile.clone();
                            p.gyro.bias_dps = b.bias_rps.to_array().map(f64::to_degrees);
                            self.say(format!(
                                "gyro bias [{:+.3}, {:+.3}, {:+.3}] °/s over {:.1} s",
                                p.gyro.bias_dps[0],
                                p.gyro.bias_dps[1],
                                p.gyro.bias_dps[2],
                                b.duration_s
                            ));
                            Ok(p)
                        }
                    }
                    Err(e) => Err(e),
                })
            }
            Capture::Turntable { reading_deg, .. } => {
                self.say(format!("turntable step at {reading_deg:.1}° recorded"));
                None
            }
            Capture::Sighting { id, .. } => {
                self.say(format!("sighting of {id} recorded"));
                None
            }
        }
    }

    /// The compass latency from the last `seconds` of motion (the paper's method).
    pub fn latency(
        &self,
        seconds: f64,
        now_s: f64,
        profile: &Profile,
    ) -> Result<calib::latency::LatencyEstimate, String> {
        let c = &self.collected;
        let from = now_s - seconds;
        let g = c.gyro.partition_point(|s| s.0 < from);
        let w = c.words.partition_point(|s| s.t_s < from);
        calib::latency_from(&c.gyro[g..], &c.words[w..], profile)
    }

    /// Calibrate from everything collected, on a thread of its own (it may take a
    /// second); [`LiveCalibration::poll_result`] picks the result up.
    pub fn calibrate_in_background(&mut self, site: &LandmarkSet) -> Result<(), String> {
        if self.running.is_some() {
            return Err("a calibration is already running".into());
        }
        let mut collected = self.collected.clone();
        collected.finish();
        let site = site.clone();
        let (tx, rx) = sync_channel(1);
        std::thread::Builder::new()
            .name("calibrate".into())
            .spawn(move || {
                let result = calib::calibrate(&collected, Some(&site), &calib::Options::default());
                let _ = tx.send(result);
            })
            .map_err(|e| e.to_string())?;
        self.running = Some(rx);
        Ok(())
    }

    /// Whether a background calibration is running.
    #[must_use]
    pub fn calibrating(&self) -> bool {
        self.running.is_some()
    }

    /// A finished background calibration merged into `current`: what the data
    /// calibrated replaces, the rest is kept. With its report.
    pub fn poll_result(&mut self, current: &Profile) -> Option<(Profile, calib::Report)> {
        let rx = self.running.as_ref()?;
        match rx.try_recv() {
            Ok((found, report)) => {
                self.running = None;
                let mut merged = current.clone();
                if report.bias.is_some() {
                    merged.gyro.bias_dps = found.gyro.bias_dps;
                }
                if report.declination.is_some() {
                    merged.declination = found.declination;
                }
                if report.latency.is_some() {
                    merged.latency = found.latency;
                }
                if report.map.is_some() {
                    merged.compass_map = found.compass_map;
                }
                let done: Vec<&str> = [
                    report.bias.is_some().then_some("bias"),
                    report.declination.is_some().then_some("declination"),
                    report.latency.is_some().then_some("latency"),
                    report.map.is_some().then_some("compass map"),
                ]
                .into_iter()
                .flatten()
                .collect();
                self.say(if done.is_empty() {
                    "calibration found nothing to calibrate (see the report)".into()
                } else {
                    format!("calibrated: {}", done.join(", "))
                });
                Some((merged, report))
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.running = None;
                self.say("the calibration thread failed".into());
                None
            }
        }
    }
}

/// Everything one display frame needs from the session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FramePose {
    /// When the frame will be seen, source time, s.
    pub t_display_s: f64,
    /// The pose the labels are drawn with: the estimate predicted to display time.
    pub displayed: DQuat,
    /// Where the system thinks the eye is (GPS, else the site's standpoint).
    pub position: Geodetic,
    /// The truth at display time, where known: orientation and position.
    pub truth: Option<(DQuat, Geodetic)>,
    /// The estimate it came from.
    pub estimate: Estimate,
    /// Wall time since the newest sample in the estimate was taken, s.
    pub sample_age_s: f64,
}

/// A running session.
pub struct Live {
    worker: Worker,
    tap: Receiver<Timed>,
    playback: Option<Arc<Playback>>,
    truth: Truth,
    devices: Vec<(DeviceConfig, Arc<Mutex<DeviceStatus>>)>,
    /// What the source is.
    pub source_name: String,
    /// The landmarks.
    pub site: LandmarkSet,
    landmark_positions: Vec<Geodetic>,
    /// The profile in force.
    pub profile: Profile,
    /// The mode shown.
    pub mode: Mode,
    /// The stabilizing filter.
    pub filter: FilterKind,
    /// The paper filter's gains.
    pub gains: PaperGains,
    /// From the frame's render to its being seen, wall s.
    pub display_latency_s: f64,
    /// Sensor status.
    pub status: SensorStatus,
    /// Live plots.
    pub plots: Plots,
    /// Live calibration.
    pub calibration: LiveCalibration,
    /// The registration error, when the truth is known.
    pub registration: Option<RegistrationReadout>,
    recent_errors: VecDeque<(f64, f64, f64)>,
    /// The last calibration report, for the panel.
    pub last_report: Option<String>,
    /// Source time of the newest sample seen, s.
    pub now_s: f64,
}

impl Live {
    /// Start the source and the worker.
    pub fn start(
        spec: &SourceSpec,
        site: LandmarkSet,
        tracker: TrackerConfig,
        mode: Mode,
        display_latency_s: f64,
    ) -> Result<Self, LiveError> {
        let (source, playback, truth, devices): (Box<dyn Source>, _, _, _) = match spec {
            SourceSpec::Sim {
                scenario,
                seed,
                duration_s,
                params,
            } => {
                let playback = Arc::new(Playback::default());
                let rig = Rig::new(*scenario, &site, params, *seed, *duration_s);
                let shadow = Rig::new(*scenario, &site, params, *seed, *duration_s);
                (
                    Box::new(SimSource::new(rig, Pace::RealTime(Arc::clone(&playback)))),
                    Some(playback),
                    Truth::Sim(Box::new(shadow)),
                    Vec::new(),
                )
            }
            SourceSpec::Log(path) => {
                let playback = Arc::new(Playback::default());
                let source = LogSource::open(path, Pace::RealTime(Arc::clone(&playback)))?;
                (
                    Box::new(source),
                    Some(playback),
                    Truth::log(path),
                    Vec::new(),
                )
            }
            SourceSpec::Devices(devices) => {
                let source = DeviceSource::start(devices).map_err(LiveError::Devices)?;
                let handles = source.status_handles();
                (Box::new(source), None, Truth::None, handles)
            }
        };
        let source_name = source.describe();
        let (tap_tx, tap) = sync_channel(TAP_DEPTH);
        let profile = tracker.profile.clone();
        let (filter, gains) = (tracker.filter, tracker.gains);
        let worker = Worker::spawn_with_tap(source, tracker, mode, Some(tap_tx))
            .map_err(LiveError::Worker)?;
        let landmark_positions = site.landmarks.iter().map(|l| l.position).collect();
        Ok(Self {
            worker,
            tap,
            playback,
            truth,
            devices,
            source_name,
            site,
            landmark_positions,
            profile,
            mode,
            filter,
            gains,
            display_latency_s,
            status: SensorStatus::default(),
            plots: Plots::default(),
            calibration: LiveCalibration::default(),
            registration: None,
            recent_errors: VecDeque::new(),
            last_report: None,
            now_s: 0.0,
        })
    }

    /// Playback controls, for a log or the simulated rig.
    #[must_use]
    pub fn playback(&self) -> Option<&Arc<Playback>> {
        self.playback.as_ref()
    }

    /// Whether the truth is known (the world can be drawn, the error measured).
    #[must_use]
    pub fn has_truth(&self) -> bool {
        !matches!(self.truth, Truth::None)
    }

    /// The worker's counters: samples, source errors, tap drops, and whether it ended.
    #[must_use]
    pub fn worker_counts(&self) -> (u64, u64, u64, bool) {
        use std::sync::atomic::Ordering::Relaxed;
        let s = self.worker.stats();
        (
            s.samples.load(Relaxed),
            s.source_errors.load(Relaxed),
            s.tap_dropped.load(Relaxed),
            s.ended.load(Relaxed),
        )
    }

    /// Show another mode.
    pub fn set_mode(&mut self, mode: Mode) {
        if self.worker.send(Command::SetMode(mode)) {
            self.mode = mode;
        }
    }

    /// Stabilize with another filter (it starts again).
    pub fn set_filter(&mut self, filter: FilterKind) {
        if filter != self.filter && self.worker.send(Command::SetFilter(filter)) {
            self.filter = filter;
        }
    }

    /// New paper-filter gains, each clamped to 0..=1.
    pub fn set_gains(&mut self, gains: PaperGains) {
        let gains = PaperGains {
            compass: gains.compass.clamp(0.0, 1.0),
            gyro: gains.gyro.clamp(0.0, 1.0),
        };
        if self.worker.send(Command::SetGains(gains)) {
            self.gains = gains;
        }
    }

    /// Apply a profile (validated first).
    pub fn set_profile(&mut self, profile: Profile) -> Result<(), String> {
        profile.validate()?;
        if self
            .worker
            .send(Command::SetProfile(Box::new(profile.clone())))
        {
            self.profile = profile;
            Ok(())
        } else {
            Err("the fusion worker is busy; try again".into())
        }
    }

    /// Save the profile in force.
    pub fn save_profile(&self, path: &Path) -> Result<(), String> {
        self.profile.save(path).map_err(|e| e.to_string())
    }

    /// Load and apply a profile.
    pub fn load_profile(&mut self, path: &Path) -> Result<(), String> {
        let p = Profile::load(path).map_err(|e| e.to_string())?;
        self.set_profile(p)
    }

    /// Start a live-calibration capture now.
    pub fn start_capture(&mut self, capture: Capture) -> Result<(), String> {
        let now = self.now_s;
        self.calibration.start(capture, now)
    }

    /// Estimate the latency from the last `seconds` and apply it.
    pub fn latency_from_last(&mut self, seconds: f64) -> Result<String, String> {
        let l = self
            .calibration
            .latency(seconds, self.now_s, &self.profile)?;
        let mut p = self.profile.clone();
        p.latency.compass_ms = l.latency_s * 1000.0;
        self.set_profile(p)?;
        let text = format!(
            "compass latency {:.1} ms ± {:.1} ms from {} words in {} windows",
            l.latency_s * 1000.0,
            l.sigma_s * 1000.0,
            l.words,
            l.windows
        );
        self.calibration.say(text.clone());
        Ok(text)
    }

    /// Take what the worker has tapped since the last call: status, plots,
    /// calibration. Call once per frame.
    pub fn poll(&mut self) {
        while let Ok(timed) = self.tap.try_recv() {
            self.take(&timed);
        }
        self.status.devices = self
            .devices
            .iter()
            .map(|(c, s)| (c.clone(), s.lock().map(|s| s.clone()).unwrap_or_default()))
            .collect();
        if let Some(result) = self.calibration.tick(self.now_s, &self.profile) {
            match result.and_then(|p| self.set_profile(p)) {
                Ok(()) => {}
                Err(e) => self.calibration.say(format!("bias not captured: {e}")),
            }
        }
        if let Some((profile, report)) = self.calibration.poll_result(&self.profile) {
            self.last_report = Some(report.to_string());
            if let Err(e) = self.set_profile(profile) {
                self.calibration.say(format!("profile not applied: {e}"));
            }
        }
        let health = self.worker.latest().health;
        self.status.compass_unusable = health.compass_skipped;
        self.status.rejected = health.rejected_samples;
    }

    fn take(&mut self, timed: &Timed) {
        let t = timed.t_s;
        if t < self.now_s - 1.0 {
            // A seek back: the plots start again.
            self.plots = Plots {
                window_s: self.plots.window_s,
                ..Plots::default()
            };
        }
        self.now_s = t;
        match &timed.sample {
            Sample::Gyro(_) => self.status.gyro.saw(t),
            Sample::Tcm2(w) => {
                self.status.compass.saw(t);
                if let (true, Some(h), Some(r)) = (w.usable, w.heading_rad, w.roll_rad) {
                    let decl = self.worker_declination();
                    let true_h = h + decl;
                    let calibrated = true_h + self.profile.compass_map.correction_rad(true_h);
                    let shown = if self.mode == Mode::Raw {
                        true_h
                    } else {
                        calibrated
                    };
                    let w = self.plots.window_s;
                    Plots::push(
                        &mut self.plots.compass_heading,
                        t,
                        shown.to_degrees().rem_euclid(360.0),
                        w,
                    );
                    Plots::push(&mut self.plots.compass_roll, t, r.to_degrees(), w);
                }
            }
            Sample::Nmea(_, fix) => {
                self.status.gps.saw(t);
                if let Some(f) = fix {
                    self.status.last_fix = Some(format!(
                        "{:?}, {} satellites, {:.5}° {:.5}° {:.1} m",
                        f.quality,
                        f.satellites
                            .map_or_else(|| "?".to_owned(), |s| s.to_string()),
                        f.position.lat_deg(),
                        f.position.lon_deg(),
                        f.position.height_m
                    ));
                }
            }
            Sample::Accel(_) | Sample::Mag(_) => self.status.imu.saw(t),
            Sample::Truth(_) => self.status.truth.saw(t),
            Sample::Event(_) | Sample::Unknown { .. } => {}
        }
        self.calibration.push(t, &timed.sample);
    }

    fn worker_declination(&mut self) -> f64 {
        self.worker.latest().health.declination_rad
    }

    /// The pose for a frame to be shown `display_latency_s` from now (wall time).
    pub fn frame(&mut self, camera: &Camera) -> FramePose {
        let published = self.worker.latest_published();
        let e = published.estimate;
        let wall_now = self.worker.wall_now_s();
        let sample_age_s = (wall_now - published.wall_s).max(0.0);
        let (paused, speed) = self
            .playback
            .as_ref()
            .map_or((false, 1.0), |p| (p.paused(), p.speed()));
        let ended = self.worker_counts().3;
        let t_display_s = if !e.t_s.is_finite() {
            self.now_s
        } else if paused || ended {
            e.t_s
        } else {
            // The source runs at `speed` times the wall clock.
            e.t_s + (sample_age_s + self.display_latency_s) * speed
        };
        let displayed = e.predict(t_display_s);
        let truth = self.truth.at(t_display_s);
        let fallback = self
            .site
            .default_standpoint()
            .map_or_else(|| Geodetic::from_degrees(0.0, 0.0, 0.0), |s| s.position);
        let position = e.position.unwrap_or(fallback);
        let truth = truth.map(|(q, p)| (q, p.unwrap_or(position)));
        // Plots and the registration error.
        let w = self.plots.window_s;
        let shown = EulerZyx::from_quat(displayed);
        Plots::push(
            &mut self.plots.fused_heading,
            t_display_s,
            shown.yaw_rad.to_degrees().rem_euclid(360.0),
            w,
        );
        Plots::push(
            &mut self.plots.fused_roll,
            t_display_s,
            shown.roll_rad.to_degrees(),
            w,
        );
        self.registration = None;
        if let Some((true_q, true_pos)) = truth {
            let t = EulerZyx::from_quat(true_q);
            Plots::push(
                &mut self.plots.true_heading,
                t_display_s,
                t.yaw_rad.to_degrees().rem_euclid(360.0),
                w,
            );
            Plots::push(
                &mut self.plots.true_roll,
                t_display_s,
                t.roll_rad.to_degrees(),
                w,
            );
            let mut errors = crate::eval::frame_errors(
                &self.landmark_positions,
                camera,
                true_q,
                &true_pos,
                displayed,
                &position,
            );
            if !errors.is_empty() {
                errors.sort_by(f64::total_cmp);
                let typical = errors[errors.len() / 2];
                let peak = errors[errors.len() - 1];
                Plots::push(&mut self.plots.error, t_display_s, peak, w);
                if self.recent_errors.back().is_some_and(|b| b.0 > t_display_s) {
                    self.recent_errors.clear();
                }
                self.recent_errors.push_back((t_display_s, typical, peak));
                while self
                    .recent_errors
                    .front()
                    .is_some_and(|f| f.0 < t_display_s - 10.0)
                {
                    self.recent_errors.pop_front();
                }
                let mut typicals: Vec<f64> = self.recent_errors.iter().map(|r| r.1).collect();
                typicals.sort_by(f64::total_cmp);
                self.registration = Some(RegistrationReadout {
                    frame_typical_deg: typical,
                    frame_peak_deg: peak,
                    in_view: errors.len(),
                    recent_typical_deg: typicals[typicals.len() / 2],
                    recent_peak_deg: self.recent_errors.iter().map(|r| r.2).fold(0.0, f64::max),
                });
            }
        }
        FramePose {
            t_display_s,
            displayed,
            position,
            truth,
            estimate: e,
            sample_age_s,
        }
    }

    /// Stop the worker.
    pub fn stop(self) {
        let _ = self.worker.stop();
    }
}

/// Calibrate a simulated rig the way its owner would: run its `calibration` scenario
/// (the same seed is the same hardware) and calibrate from that, as `sightline
/// calibrate` would from the log. What the viewer does before showing a simulated rig
/// without a profile.
#[must_use]
pub fn calibrate_simulated_rig(
    site: &LandmarkSet,
    params: &RigParams,
    seed: u64,
) -> (Profile, calib::Report) {
    let mut rig = Rig::new(Scenario::Calibration, site, params, seed, None);
    let mut collected = Collected::default();
    let mut samples = Vec::new();
    let mut line = 0;
    loop {
        samples.clear();
        let more = rig.step(&mut samples);
        for s in &samples {
            line += 1;
            collected.push("simulated calibration", line, s.t_s, &s.sample, &mut |_| {});
        }
        if !more {
            break;
        }
    }
    collected.finish();
    calib::calibrate(&collected, Some(site), &calib::Options::default())
}
