//! The live session behind the viewer: a source (the simulated rig, a log replayed in
//! real time, or serial devices) feeding the fusion worker; each display frame's pose
//! predicted to the moment it is seen; the truth at that moment where it is known (the
//! simulated world, the registration error); and what the panel shows and does — sensor
//! status, the plots of Figures 9–11, live calibration, and the team's policy (`team`).
//!
//! Knows sensors, fusion, calibration, evaluation and CoT; knows nothing of windows, GPUs
//! or egui (the viewer sits on top), so all of it is tested without a display.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, sync_channel};
use std::sync::{Arc, Mutex};

use glam::DQuat;

use sightline_calib::{self as calib, Collected};
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::Camera;
use sightline_core::geo::Geodetic;
use sightline_core::landmarks::LandmarkSet;
use sightline_core::profile::Profile;
use sightline_sensors::Sample;
use sightline_sensors::Timed;
use sightline_sensors::record::Recording;
use sightline_sensors::serial::{DeviceConfig, DeviceStatus};
use sightline_sensors::source::{DeviceSource, LogSource, Pace, Playback, Source};
use sightline_sim::source::SimSource;
use sightline_sim::{Rig, RigParams, Scenario};
use sightline_tracker::worker::{Command, Worker};
use sightline_tracker::{Estimate, FilterKind, Mode, PaperGains, TrackerConfig};

mod calibration;
mod status;
pub mod team;

pub use calibration::{
    BIAS_CAPTURE_S, CALIBRATION_WINDOW_S, Capture, LiveCalibration, REST_CAPTURE_S,
    STILL_SPREAD_DPS,
};
pub use status::{PlotPoint, Plots, RegistrationReadout, SensorStatus, StreamStatus};

/// Why a session could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The log could not be opened.
    #[error(transparent)]
    Log(#[from] sightline_sensors::log::LogError),
    /// A serial reader thread could not start.
    #[error("starting the serial readers: {0}")]
    Devices(std::io::Error),
    /// The fusion worker's thread could not start.
    #[error("starting the fusion worker: {0}")]
    Worker(std::io::Error),
}

/// Why something asked of a running session did not happen (the panel says it).
#[derive(Debug, thiserror::Error)]
pub enum ActionError {
    /// One capture at a time.
    #[error("a capture is already running")]
    CaptureRunning,
    /// A turntable reading that is not a number.
    #[error("the turntable reading is not a number")]
    TurntableReading,
    /// Nothing in view to take a sighting of.
    #[error("no landmark in view to sight")]
    NoLandmarkInView,
    /// A bias capture without its still period.
    #[error("no still period was recorded")]
    NoStillPeriod,
    /// The rig turned during a bias capture.
    #[error("the rig moved during the capture ({rms_dps:.2} °/s RMS; hold it still)")]
    Moved {
        /// How much it turned, °/s RMS about the mean.
        rms_dps: f64,
    },
    /// What was collected does not calibrate it.
    #[error(transparent)]
    NotCalibrated(#[from] calib::NotCalibrated),
    /// One background calibration at a time.
    #[error("a calibration is already running")]
    CalibrationRunning,
    /// The calibration's thread did not start.
    #[error("starting the calibration thread: {0}")]
    Thread(std::io::Error),
    /// The worker's command queue is full.
    #[error("the fusion worker is busy; try again")]
    Busy,
    /// A profile that could not be read, written or used.
    #[error(transparent)]
    Profile(#[from] sightline_core::profile::ProfileError),
    /// A profile value out of its range.
    #[error(transparent)]
    Value(#[from] sightline_core::profile::ValueError),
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

impl SourceSpec {
    /// The profile to track this source with: `given` where there is one; without one,
    /// a simulated rig is calibrated from its own calibration scenario (unless
    /// `uncalibrated`), with calibration's report, and other sources run uncalibrated.
    #[must_use]
    pub fn profile(
        &self,
        site: &LandmarkSet,
        given: Option<Profile>,
        uncalibrated: bool,
    ) -> (Profile, Option<calib::Report>) {
        match (given, self) {
            (Some(p), _) => (p, None),
            (None, Self::Sim { params, seed, .. }) if !uncalibrated => {
                let (p, report) = calibrate_simulated_rig(site, params, *seed);
                (p, Some(report))
            }
            (None, _) => (Profile::uncalibrated(), None),
        }
    }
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
            Truth::Sim(rig) => Some((rig.true_orientation_at(t_s), Some(rig.eye_at(t_s)))),
            Truth::Log { path, reader, ring, ended } => {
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
                        Some(Ok(Timed { t_s: t, sample: Sample::Truth(truth) })) => {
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

/// The fusion worker's counters, as the panel shows them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WorkerCounts {
    /// Samples taken from the source.
    pub samples: u64,
    /// Records the source could not decode.
    pub source_errors: u64,
    /// Samples the tap dropped because the panel fell behind.
    pub tap_dropped: u64,
    /// Whether the source has ended.
    pub ended: bool,
}

/// Everything one display frame needs from the session.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplayPose {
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

/// A frame's pose at its late latch ([`Live::latch_pose`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LatchedPose {
    /// When the frame will be seen, source time, s.
    pub t_display_s: f64,
    /// The newest estimate predicted to then.
    pub displayed: DQuat,
    /// The true orientation then, where known.
    pub truth: Option<DQuat>,
    /// Wall time since the newest sample in the estimate was taken, s.
    pub sample_age_s: f64,
}

/// A running session.
pub struct Live {
    worker: Worker,
    tap: Receiver<Timed>,
    playback: Option<Arc<Playback>>,
    truth: Truth,
    /// The display the eye sees through, where the source says (a simulated rig's own):
    /// its attitude in the sensors (the truth is turned by it) and its field of view,
    /// radians, where it gives one.
    seen: Option<(DQuat, Option<f64>)>,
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
        Self::start_recording(spec, site, tracker, mode, display_latency_s, None)
    }

    /// [`Live::start`], every sample the worker takes also written to the session log
    /// `record` (where given) with the panel's calibration captures as events.
    pub fn start_recording(
        spec: &SourceSpec,
        site: LandmarkSet,
        tracker: TrackerConfig,
        mode: Mode,
        display_latency_s: f64,
        record: Option<&Path>,
    ) -> Result<Self, LiveError> {
        let (source, playback, truth, devices): (Box<dyn Source>, _, _, _) = match spec {
            SourceSpec::Sim { scenario, seed, duration_s, params } => {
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
                (Box::new(source), Some(playback), Truth::log(path), Vec::new())
            }
            SourceSpec::Devices(devices) => {
                let source = DeviceSource::start(devices).map_err(LiveError::Devices)?;
                let handles = source.status_handles();
                (Box::new(source), None, Truth::None, handles)
            }
        };
        let (source, outbox): (Box<dyn Source>, _) = match record {
            Some(path) => {
                let (recording, events) = Recording::start(source, path)?;
                (Box::new(recording), Some(events))
            }
            None => (source, None),
        };
        let source_name = source.describe();
        let (tap_tx, tap) = sync_channel(TAP_DEPTH);
        let profile = tracker.profile.clone();
        let (filter, gains) = (tracker.filter, tracker.gains);
        let worker = Worker::spawn_with_tap(source, tracker, mode, Some(tap_tx))
            .map_err(LiveError::Worker)?;
        let landmark_positions = site.landmarks.iter().map(|l| l.position).collect();
        let seen = match (&truth, spec) {
            (Truth::Sim(rig), _) => {
                let p = rig.params();
                Some((p.sensor_from_display(), p.display_hfov_deg.map(f64::to_radians)))
            }
            (Truth::Log { .. }, SourceSpec::Log(path)) => {
                sightline_calib::eval::DisplayModel::rig_of_log(path)
            }
            _ => None,
        };
        Ok(Self {
            worker,
            tap,
            playback,
            truth,
            seen,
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
            calibration: LiveCalibration::recorded_to(outbox),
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

    /// The worker's counters now.
    #[must_use]
    pub fn worker_counts(&self) -> WorkerCounts {
        use std::sync::atomic::Ordering::Relaxed;
        let s = self.worker.stats();
        WorkerCounts {
            samples: s.samples.load(Relaxed),
            source_errors: s.source_errors.load(Relaxed),
            tap_dropped: s.tap_dropped.load(Relaxed),
            ended: s.ended.load(Relaxed),
        }
    }

    /// What the fusion worker died of, where it panicked (its estimate froze then).
    #[must_use]
    pub fn tracker_died(&self) -> Option<String> {
        self.worker.stats().died()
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
        let gains =
            PaperGains { compass: gains.compass.clamp(0.0, 1.0), gyro: gains.gyro.clamp(0.0, 1.0) };
        if self.worker.send(Command::SetGains(gains)) {
            self.gains = gains;
        }
    }

    /// Apply a profile (validated first).
    pub fn set_profile(&mut self, profile: Profile) -> Result<(), ActionError> {
        profile.validate()?;
        if !self.worker.send(Command::SetProfile(Box::new(profile.clone()))) {
            return Err(ActionError::Busy);
        }
        self.profile = profile;
        Ok(())
    }

    /// Save the profile in force.
    pub fn save_profile(&self, path: &Path) -> Result<(), ActionError> {
        Ok(self.profile.save(path)?)
    }

    /// Load and apply a profile.
    pub fn load_profile(&mut self, path: &Path) -> Result<(), ActionError> {
        self.set_profile(Profile::load(path)?)
    }

    /// Start a live-calibration capture now.
    pub fn start_capture(&mut self, capture: Capture) -> Result<(), ActionError> {
        let now = self.now_s;
        self.calibration.start(capture, now)
    }

    /// Estimate the latency from the last `seconds` and apply it.
    pub fn latency_from_last(&mut self, seconds: f64) -> Result<String, ActionError> {
        let l = self.calibration.latency(seconds, self.now_s, &self.profile)?;
        let mut p = self.profile.clone();
        p.latency.compass_ms = l.latency_s * 1000.0;
        p.compass.tilt_coupling = l.tilt_coupling;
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
        self.status.device_time_resets = health.device_time_resets;
    }

    fn take(&mut self, timed: &Timed) {
        let t = timed.t_s;
        if t < self.now_s - 1.0 {
            // A seek back: the plots start again.
            self.plots = Plots { window_s: self.plots.window_s, ..Plots::default() };
        }
        self.now_s = t;
        match &timed.sample {
            Sample::Gyro(_) => self.status.gyro.saw(t),
            Sample::Tcm2(w) => {
                self.status.compass.saw(t);
                if let (true, Some(h), Some(r)) = (w.usable, w.heading_rad, w.roll_rad) {
                    let declination_rad = self.worker_declination();
                    let heading = self.profile.heading(h, declination_rad);
                    let shown = if self.mode == Mode::Raw {
                        heading.raw_rad
                    } else {
                        heading.calibrated_rad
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
                        f.satellites.map_or_else(|| "?".to_owned(), |s| s.to_string()),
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

    /// Starts a frame to be shown `display_latency_s` from now (wall time): its pose,
    /// and, as a side effect, the frame's points on the plots and its registration error
    /// (in `registration`). Once per frame drawn.
    pub fn begin_frame(&mut self, camera: &Camera) -> DisplayPose {
        self.pose_for(camera, None)
    }

    /// A video frame's pose (video see-through, issue 16): the estimate at the moment
    /// the picture shows, `shown_s` (its arrival less the camera's latency), from the
    /// worker's history — neither predicted ahead nor late-latched, as late as the
    /// picture — and the truth then. Where the history does not reach (`shown_s` older
    /// than two seconds, or ahead of the newest sample) the newest estimate is
    /// extrapolated to it.
    /// Like [`Live::begin_frame`], it records the frame's plots and registration.
    pub fn begin_picture_frame(&mut self, camera: &Camera, shown_s: f64) -> DisplayPose {
        self.pose_for(camera, Some(shown_s))
    }

    fn pose_for(&mut self, camera: &Camera, shown_s: Option<f64>) -> DisplayPose {
        let (e, sample_age_s, newest_display_s) = self.newest();
        let (t_display_s, ned_from_sensor) = match shown_s {
            Some(t) => (t, self.worker.orientation_at(t).unwrap_or_else(|| e.predict(t))),
            None => (newest_display_s, e.predict(newest_display_s)),
        };
        let displayed = self.display_of(ned_from_sensor);
        let truth = self.truth_at(t_display_s);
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
        Plots::push(&mut self.plots.fused_roll, t_display_s, shown.roll_rad.to_degrees(), w);
        self.registration = None;
        if let Some((true_q, true_pos)) = truth {
            let t = EulerZyx::from_quat(true_q);
            Plots::push(
                &mut self.plots.true_heading,
                t_display_s,
                t.yaw_rad.to_degrees().rem_euclid(360.0),
                w,
            );
            Plots::push(&mut self.plots.true_roll, t_display_s, t.roll_rad.to_degrees(), w);
            // Both poses are the displays' already: the cameras are what differ.
            let drawn = sightline_calib::eval::DisplayModel {
                sensor_from_display: DQuat::IDENTITY,
                camera: *camera,
            };
            let seen = sightline_calib::eval::DisplayModel {
                camera: Camera {
                    hfov_rad: self.seen.and_then(|s| s.1).unwrap_or(camera.hfov_rad),
                    ..*camera
                },
                ..drawn
            };
            let mut errors = sightline_calib::eval::frame_errors(
                &self.landmark_positions,
                &drawn,
                &seen,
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
                while self.recent_errors.front().is_some_and(|f| f.0 < t_display_s - 10.0) {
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
        DisplayPose { t_display_s, displayed, position, truth, estimate: e, sample_age_s }
    }

    /// The newest published estimate, its sample's wall age, s, and the source time a
    /// frame submitted now is seen at (`display_latency_s` of wall time on).
    fn newest(&mut self) -> (Estimate, f64, f64) {
        let published = self.worker.latest_published();
        let sample_age_s = (self.worker.wall_now_s() - published.wall_s).max(0.0);
        let t_display_s =
            self.source_time(&published, published.wall_s + sample_age_s + self.display_latency_s);
        (published.estimate, sample_age_s, t_display_s)
    }

    /// The source time at wall time `wall_s` (s since the worker's epoch), from the
    /// estimate `published`: the source runs at its playback speed times the wall clock;
    /// a paused or ended one stays at its newest sample.
    fn source_time(&self, published: &sightline_tracker::worker::Published, wall_s: f64) -> f64 {
        let t = published.estimate.t_s;
        let (paused, speed) =
            self.playback.as_ref().map_or((false, 1.0), |p| (p.paused(), p.speed()));
        if !t.is_finite() {
            self.now_s
        } else if paused || self.worker.stats().ended.load(std::sync::atomic::Ordering::Relaxed) {
            t
        } else {
            t + (wall_s - published.wall_s) * speed
        }
    }

    /// The session (source) time of the wall-clock instant `at`: a live camera's frame
    /// is stamped on arrival with the wall clock, and shown against the source's time.
    pub fn session_time_at(&mut self, at: std::time::Instant) -> f64 {
        let published = self.worker.latest_published();
        let wall = at.saturating_duration_since(self.worker.epoch()).as_secs_f64();
        self.source_time(&published, wall)
    }

    /// Write an event into the session's recording at `t_s` (source time), where there is
    /// one (`camera-start`).
    pub fn record_event(&mut self, t_s: f64, kind: &str, args: &str) {
        if self.calibration.recording() {
            self.calibration.event(t_s, kind, args);
        }
    }

    /// The simulated camera of a simulated rig (`--camera sim`), its first frame arriving
    /// at `start_s`, with a copy of the rig for its truth (a camera thread of its own
    /// renders from it); `None` for other sources.
    #[must_use]
    pub fn sim_camera(&self, start_s: f64) -> Option<(sightline_sim::camera::SimCamera, Box<Rig>)> {
        let Truth::Sim(rig) = &self.truth else { return None };
        let camera = sightline_sim::camera::SimCamera::new(
            rig.params(),
            rig.eye(),
            &self.landmark_positions,
            start_s,
        );
        Some((camera, Box::new(rig.restarted())))
    }

    /// The pose for a frame's late latch (issue 19), taken after the frame's CPU work
    /// just before it is submitted: the newest estimate predicted over the display's own
    /// latency, and the truth then. No plots or readouts (the frame's
    /// [`Live::begin_frame`] made those).
    pub fn latch_pose(&mut self) -> LatchedPose {
        let (e, sample_age_s, t_display_s) = self.newest();
        LatchedPose {
            t_display_s,
            displayed: self.display_of(e.predict(t_display_s)),
            truth: self.truth_at(t_display_s).map(|(q, _)| q),
            sample_age_s,
        }
    }

    /// The display's pose for the sensors' `ned_from_sensor`: turned by the profile's
    /// alignment (`[alignment] display_from_sensor_deg`).
    fn display_of(&self, ned_from_sensor: DQuat) -> DQuat {
        ned_from_sensor * self.profile.alignment.sensor_from_display()
    }

    /// The true display's pose and the eye's position at `t_s`, where known: the truth
    /// turned by the rig's own display where the source says, else by the profile's
    /// alignment (taken as right, as `eval` takes it).
    fn truth_at(&mut self, t_s: f64) -> Option<(DQuat, Option<Geodetic>)> {
        let turn = self.seen.map_or_else(|| self.profile.alignment.sensor_from_display(), |s| s.0);
        self.truth.at(t_s).map(|(q, p)| (q * turn, p))
    }

    /// Stop the worker.
    ///
    /// # Errors
    /// What the fusion worker died of, where it panicked.
    pub fn stop(self) -> Result<(), String> {
        self.worker.stop().map(|_| ())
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
    let options = calib::Options {
        convention: params.compass_convention,
        hfov_deg: params.display_hfov_deg.unwrap_or(40.0),
        ..Default::default()
    };
    calib::calibrate(&collected, Some(site), &options)
}
