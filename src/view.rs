//! `sightline` / `sightline view`: the viewer's command line.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use sightline_live::SourceSpec;
use sightline_sim::{RigParams, Scenario};
use sightline_viewer::display::DisplayKind;
use sightline_viewer::pacing::PaceMode;
use sightline_viewer::session::{ViewRequest, view as run};
use sightline_viewer::window::WindowOptions;

use crate::capture::DeviceArgs;
use crate::{TrackArgs, choice, parse_size, within, within_range};

/// The viewer's arguments.
#[derive(clap::Args, Clone, Debug)]
pub struct ViewArgs {
    #[arg(long, help = "Landmark file (GeoJSON); default: the bundled HRL Bldg. 254 site")]
    landmarks: Option<PathBuf>,
    /// Replay a session log in real time (pause, seek and speed in the panel).
    #[arg(long, conflicts_with_all = ["gps", "compass", "imu", "mavlink"])]
    log: Option<PathBuf>,
    /// Serial devices (any of them; without `--log` or devices: the simulated rig).
    #[command(flatten)]
    devices: DeviceArgs,
    #[arg(long, value_parser = choice::<Scenario>(), default_value_t = Scenario::Session)]
    scenario: Scenario,
    #[arg(long, default_value_t = 1, help = "The simulated rig's seed (its hardware and motion)")]
    seed: u64,
    /// The simulated rig's run, s (default: an hour).
    #[arg(long, alias = "duration", value_parser = within(1e-3, sightline_sim::MAX_DURATION_S))]
    duration_s: Option<f64>,
    #[arg(long = "param", alias = "rig", value_name = "NAME=VALUE", help = "A rig parameter")]
    params: Vec<String>,
    #[command(flatten)]
    track: TrackArgs,
    #[arg(long, help = "Do not calibrate the simulated rig first")]
    uncalibrated: bool,
    #[arg(long, value_parser = choice::<DisplayKind>(), default_value_t = DisplayKind::Monitor)]
    display: DisplayKind,
    /// Horizontal field of view, degrees (default: the display's).
    #[arg(long, value_parser = within_range(&sightline_core::profile::DisplayCal::HFOV_RANGE_DEG))]
    hfov_deg: Option<f64>,
    #[arg(long, default_value = "1280x720", value_parser = parse_size, help = "Window size, WxH")]
    size: (u32, u32),
    #[arg(long, help = "Start fullscreen (F11 toggles); the HMD display always does")]
    fullscreen: bool,
    #[arg(long, help = "Which monitor (0, 1, ...; default: the primary)")]
    monitor: Option<usize>,
    #[arg(long, value_parser = choice::<PaceMode>(), default_value_t = PaceMode::Auto)]
    pace: PaceMode,
    /// The display's frame rate, Hz (default: the monitor's).
    #[arg(long, alias = "fps", value_parser = within_range(&sightline_viewer::session::FRAME_RATE_RANGE_HZ))]
    frame_rate: Option<f64>,
    /// From a frame's render to its being seen, ms (default: one frame).
    #[arg(long, value_parser = within_range(&sightline_sensors::drive::DISPLAY_LATENCY_RANGE_MS))]
    display_latency_ms: Option<f64>,
    #[arg(long, alias = "frames", help = "Leave after this many frames")]
    max_frames: Option<u64>,
    #[arg(long, help = "Write the frame statistics here on exit (JSON)")]
    stats_out: Option<PathBuf>,
    #[arg(long, default_value = ".", help = "Where screenshots (F12) go")]
    screenshot_dir: PathBuf,
    #[arg(long, help = "No window: frames (--max-frames, default 60) into this folder")]
    headless: Option<PathBuf>,
    #[arg(long, help = "A folder of glTF models (`.glb`) to use instead of the bundled ones")]
    models: Option<PathBuf>,
    /// Scale the models (1: true size).
    #[arg(long, default_value_t = 1.0, value_parser = within_range(&sightline_viewer::session::MODEL_SCALE_RANGE))]
    model_scale: f64,
    /// The handheld camera behind the labels: v4l2:/dev/videoN, file:VIDEO (played in
    /// the --log's time), gst:PIPELINE (a GStreamer source), dir:FOLDER (PNGs, looped) or
    /// sim (the simulated rig's camera). v4l2:, file: and gst: need the `camera` feature.
    #[arg(long, value_name = "SOURCE")]
    camera: Option<sightline_sensors::video::CameraSpec>,
    #[arg(long, hide = true, conflicts_with = "camera", help = "= --camera dir:FOLDER")]
    camera_dir: Option<PathBuf>,
    #[arg(long, default_value_t = 30.0, help = "A camera folder's (dir:) frames per second")]
    camera_fps: f64,
    /// The session time of a recorded video's (file:) first frame, s (default: the log's
    /// `camera-start` event).
    #[arg(long, allow_negative_numbers = true, value_parser = within(-1e9, 1e9))]
    camera_offset_s: Option<f64>,
    /// Record every sample and the panel's calibration captures to this session log
    /// (with a camera and the `camera` feature, its pictures beside it as
    /// `<record>.camera.mkv`).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Write the composed view (labels over the camera or the world) as video (VP8 in
    /// Matroska; the `camera` feature).
    #[arg(long)]
    record_video: Option<PathBuf>,
    #[command(flatten)]
    terrain: crate::TerrainArgs,
    #[command(flatten)]
    cot: crate::team::CotArgs,
    /// The range a mark (M) is put at, m, at start (the panel's Team section changes it;
    /// without it, or terrain, a mark is a bearing line)
    #[arg(long, value_parser = within(1.0, 1e6))]
    mark_range: Option<f64>,
    /// With --headless: press KEY at frame FRAME (repeatable; `40:M` marks at frame 40)
    #[arg(long, value_name = "FRAME:KEY")]
    press: Vec<sightline_viewer::window::Press>,
}

/// Run the viewer.
pub fn view(args: &ViewArgs) -> Result<()> {
    let devices = args.devices.devices();
    let source = match &args.log {
        Some(log) => SourceSpec::Log(log.clone()),
        None if !devices.is_empty() => SourceSpec::Devices(devices),
        None => SourceSpec::Sim {
            scenario: args.scenario,
            seed: args.seed,
            // An hour of the session scenario; the others their own length.
            duration_s: args.duration_s.or((args.scenario == Scenario::Session).then_some(3600.0)),
            params: Box::new(RigParams::default().with_overrides(&args.params).context("--param")?),
        },
    };
    let profile = args.track.profile()?.zip(args.track.calibration.clone());
    let window = from_flags!(args => WindowOptions {
        size, fullscreen, monitor, pace, max_frames, stats_out, screenshot_dir;
        rate_hz: args.frame_rate, presses: args.press.clone()
    });
    anyhow::ensure!(
        args.press.is_empty() || args.headless.is_some(),
        "--press: only with --headless (in a window, press the key)"
    );
    let dem = args.terrain.dem()?;
    let (site, mode) =
        (crate::site_with(args.landmarks.as_deref(), dem.as_ref())?, args.track.mode);
    let tracker = args.track.tracker(sightline_core::profile::Profile::default());
    let spec = args
        .camera
        .clone()
        .or_else(|| args.camera_dir.clone().map(sightline_sensors::video::CameraSpec::Dir));
    let camera = spec
        .map(|s| {
            crate::camera::request(&s, args.camera_fps, args.log.as_deref(), args.camera_offset_s)
        })
        .transpose()?;
    run(
        from_flags!(args => ViewRequest { display, hfov_deg, display_latency_ms, models, model_scale, headless, record, record_video;
            video: crate::camera::writer(),
            site, source, tracker, profile, calibrate_rig: !args.uncalibrated, mode, camera, window,
            compass_convention: args.track.compass_convention, dem,
            occluded: args.terrain.occluded, skyline: !args.terrain.no_skyline,
            cot: args.cot.cot.clone(), callsign: args.cot.callsign.clone(), cot_tls: args.cot.tls()?,
            mark_range_m: args.mark_range
        }),
    )?;
    Ok(())
}
