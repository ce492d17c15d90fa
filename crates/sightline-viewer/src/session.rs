//! `sightline view` as a library call: a [`ViewRequest`] (plain data, filled from the
//! command line) becomes the session, the viewer over it and its window or headless
//! frames.

use std::ops::RangeInclusive;
use std::path::PathBuf;

use sightline_core::attitude::TiltConvention;
use sightline_core::landmarks::LandmarkSet;
use sightline_core::profile::{DisplayCal, Profile};
use sightline_live::{Live, LiveError, SourceSpec};
use sightline_render::world::{ModelLibrary, WorldError};
use sightline_sensors::drive::{DISPLAY_LATENCY_RANGE_MS, default_display_latency_ms};
use sightline_tracker::{Mode, TrackerConfig};

use crate::display::{CameraError, DisplayConfig, DisplayKind, ImageSequence};
use crate::pacing::FrameStats;
use crate::ui::Viewer;
use crate::window::{self, WindowError, WindowOptions};

/// Why the viewer did not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// An option out of its range.
    #[error("{name} {value}: must lie in [{lo}, {hi}]")]
    Range {
        /// The option.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Its least.
        lo: f64,
        /// Its most.
        hi: f64,
    },
    /// The session did not start.
    #[error(transparent)]
    Live(#[from] LiveError),
    /// The models did not load.
    #[error(transparent)]
    Models(#[from] WorldError),
    /// The camera folder cannot be shown.
    #[error("the camera folder: {0}")]
    Camera(#[from] CameraError),
    /// A video asked for with no writer in the build.
    #[error("{0}: this build writes no video (the binary's `camera` feature)")]
    NoVideo(&'static str),
    /// The simulated camera's thread would not start.
    #[error("--camera sim: its thread: {0}")]
    SimThread(std::io::Error),
    /// `--camera sim` on a source that is not the simulated rig.
    #[error("--camera sim: only with the simulated rig (no --log or devices)")]
    SimCamera,
    /// The window or the headless frames failed.
    #[error(transparent)]
    Window(#[from] WindowError),
    /// A Cursor-on-Target link could not be opened.
    #[error("--cot {0}")]
    Cot(String),
}

/// Everything `sightline view` is asked for.
pub struct ViewRequest {
    /// The landmarks.
    pub site: LandmarkSet,
    /// Where the samples come from.
    pub source: SourceSpec,
    /// The tracker (its profile is replaced by the one given or found).
    pub tracker: TrackerConfig,
    /// The profile given, and where it was read (the panel saves there).
    pub profile: Option<(Profile, PathBuf)>,
    /// Without a profile, calibrate a simulated rig from its own calibration run first.
    pub calibrate_rig: bool,
    /// How the compass reports its tilt, where given: it overrides the profile's.
    pub compass_convention: Option<TiltConvention>,
    /// The mode shown at start.
    pub mode: Mode,
    /// The display.
    pub display: DisplayKind,
    /// Its horizontal field of view, degrees (`None`: the display's).
    pub hfov_deg: Option<f64>,
    /// From a frame's render to its being seen, ms (`None`: one frame).
    pub display_latency_ms: Option<f64>,
    /// A folder of glTF models to use instead of the bundled ones, by name.
    pub models: Option<PathBuf>,
    /// Model scale (1: true size).
    pub model_scale: f64,
    /// The handheld camera (`--camera`).
    pub camera: Option<CameraRequest>,
    /// How the window runs (its rate and frame count serve headless frames too).
    pub window: WindowOptions,
    /// No window: frames into this folder.
    pub headless: Option<PathBuf>,
    /// Record every sample and the panel's calibration captures to this session log
    /// (and a camera's pictures beside it, `<record>.camera.mkv`, where `video` can).
    pub record: Option<PathBuf>,
    /// Write the composed view as video here (`--record-video`; needs `video`).
    pub record_video: Option<PathBuf>,
    /// What writes videos (the binary's `camera` feature), where there is one.
    pub video: Option<sightline_sensors::video::SinkMaker>,
    /// A terrain model: what it hides, its skyline (issue 17).
    pub dem: Option<std::sync::Arc<sightline_core::terrain::Dem>>,
    /// What becomes of landmarks the terrain hides, at start (the panel toggles it).
    pub occluded: sightline_render::overlay::Occluded,
    /// Draw the terrain's skyline, at start (the panel toggles it).
    pub skyline: bool,
    /// Cursor-on-Target links to the team (issue 18; none: nothing sent or received).
    pub cot: Vec<sightline_cot::net::Endpoint>,
    /// Our callsign on them (default `Sightline-<pid>`).
    pub callsign: Option<String>,
    /// Our certificate and the CAs trusted, for `tls://` links.
    pub cot_tls: Option<sightline_cot::tls::TlsClient>,
    /// The range a mark is put at, m, at start (`--mark-range`; the panel changes it).
    pub mark_range_m: Option<f64>,
}

/// The handheld camera a view is asked for.
pub enum CameraRequest {
    /// An image-sequence folder and its frames per second (`dir:`).
    Dir(PathBuf, f64),
    /// The simulated rig's camera (`sim`).
    Sim,
    /// A feed already running (a GStreamer pipeline of the binary's `camera` feature).
    Feed(Box<dyn crate::display::CameraFeed>),
}

impl std::fmt::Debug for CameraRequest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Dir(d, fps) => write!(f, "Dir({}, {fps})", d.display()),
            Self::Sim => f.write_str("Sim"),
            Self::Feed(feed) => write!(f, "Feed({})", feed.status()),
        }
    }
}

/// What a window's frame rate may be, Hz (`view --frame-rate`).
pub const FRAME_RATE_RANGE_HZ: RangeInclusive<f64> = 1.0..=1000.0;

/// What the models' scale may be (`view --model-scale`).
pub const MODEL_SCALE_RANGE: RangeInclusive<f64> = 1e-6..=1e6;

fn range(name: &'static str, value: f64, within: &RangeInclusive<f64>) -> Result<f64, ViewError> {
    let (lo, hi) = (*within.start(), *within.end());
    if value.is_finite() && within.contains(&value) {
        Ok(value)
    } else {
        Err(ViewError::Range { name, value, lo, hi })
    }
}

/// Run the viewer of `req` until its window closes or its frames are made.
pub fn view(mut req: ViewRequest) -> Result<FrameStats, ViewError> {
    let (given, path) = req.profile.take().unzip();
    let (profile, report) = req.source.profile(&req.site, given, !req.calibrate_rig);
    if let Some(report) = report {
        eprintln!("sightline: calibrated the simulated rig from its calibration run");
        for note in &report.notes {
            eprintln!("sightline: calibration note: {note}");
        }
    }
    req.tracker.profile = profile;
    if let Some(c) = req.compass_convention {
        req.tracker.profile.compass.convention = c;
    }
    let mut display = DisplayConfig::new(req.display);
    display.hfov_deg =
        range("hfov_deg", req.hfov_deg.unwrap_or(display.hfov_deg), &DisplayCal::HFOV_RANGE_DEG)?;
    let rate_hz = range("frame_rate", req.window.rate_hz.unwrap_or(60.0), &FRAME_RATE_RANGE_HZ)?;
    // By default a frame's period, within what may be asked.
    let latency_ms = req.display_latency_ms.unwrap_or_else(|| default_display_latency_ms(rate_hz));
    let latency_s = range("display_latency_ms", latency_ms, &DISPLAY_LATENCY_RANGE_MS)? / 1000.0;
    let mut models = ModelLibrary::bundled()?;
    if let Some(dir) = &req.models {
        models = models.with_dir(dir)?;
    }
    let record = req.record.as_deref();
    let live =
        Live::start_recording(&req.source, req.site, req.tracker, req.mode, latency_s, record)?;
    let mut viewer = Viewer::new(live, display.clone(), models, rate_hz);
    // Without --hfov-deg, the profile's calibrated field of view, else the display's own.
    viewer.hfov_from_profile = req.hfov_deg.is_none();
    viewer.set_model_scale(range("model_scale", req.model_scale, &MODEL_SCALE_RANGE)?);
    match req.camera.take() {
        Some(CameraRequest::Dir(dir, fps)) => {
            viewer.set_camera(Box::new(ImageSequence::start(&dir, fps)?));
        }
        Some(CameraRequest::Sim) => {
            // The first frame arrives half a second into the session.
            let (camera, rig) = viewer
                .live
                .sim_camera(sightline_sim::camera::CAMERA_START_S)
                .ok_or(ViewError::SimCamera)?;
            let feed = crate::display::SimFeed::start(camera, rig).map_err(ViewError::SimThread)?;
            viewer.set_camera(Box::new(feed));
        }
        Some(CameraRequest::Feed(feed)) => viewer.set_camera(feed),
        None => {}
    }
    if let Some(p) = path {
        viewer.panel.profile_path = p.display().to_string();
    }
    if let Some(out) = req.record_video.take() {
        let maker = req.video.clone().ok_or(ViewError::NoVideo("--record-video"))?;
        viewer.view_record = Some(crate::ui::VideoRecording::new(out, maker));
    }
    if let (Some(log), true) = (&req.record, viewer.camera.is_some()) {
        match req.video.clone() {
            Some(maker) => {
                let mut name = log.clone().into_os_string();
                name.push(".camera.mkv");
                viewer.camera_record = Some(crate::ui::VideoRecording::new(name.into(), maker));
            }
            None => eprintln!(
                "sightline: the camera's pictures are not recorded beside {}: no video writer in this build (the camera feature)",
                log.display()
            ),
        }
    }
    if let Some(dem) = req.dem {
        viewer.set_terrain(dem, req.headless.is_some());
    }
    if let Some(t) = &mut viewer.panel.terrain {
        (t.occluded, t.skyline) = (req.occluded, req.skyline);
    }
    if !req.cot.is_empty() {
        let me = sightline_cot::Identity::new(req.callsign.as_deref());
        eprintln!("sightline: cot: {} ({}) on {}", me.callsign, me.uid, {
            let names: Vec<String> = req.cot.iter().map(ToString::to_string).collect();
            names.join(", ")
        });
        viewer.set_team(
            sightline_cot::Team::open(&req.cot, req.cot_tls.as_ref(), me)
                .map_err(ViewError::Cot)?,
        );
        if let (Some(panel), Some(r)) = (&mut viewer.panel.team, req.mark_range_m) {
            panel.mark_range_m = format!("{r}");
        }
    }
    req.window.fullscreen |= display.fullscreen;
    Ok(window::show(viewer, req.window, req.headless.as_deref())?)
}
