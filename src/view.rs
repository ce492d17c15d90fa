//! `sightline` / `sightline view`: the viewer's command line.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use sightline_core::live::{Live, SourceSpec};
use sightline_core::sensors::simulate::{RigParams, Scenario};
use sightline_render::world::ModelLibrary;
use sightline_viewer::display::{DisplayConfig, DisplayKind, ImageSequence};
use sightline_viewer::pacing::PaceMode;
use sightline_viewer::ui::Viewer;
use sightline_viewer::window::{self, WindowOptions};

use crate::capture::DeviceArgs;
use crate::{TrackArgs, choice, parse_size, within};

/// The viewer's arguments.
#[derive(clap::Args, Clone, Debug)]
pub struct ViewArgs {
    #[arg(long, help = "Landmark file (GeoJSON); default: the bundled HRL Bldg. 254 site")]
    landmarks: Option<PathBuf>,
    /// Replay a session log in real time (pause, seek and speed in the panel).
    #[arg(long, conflicts_with_all = ["gps", "compass", "imu"])]
    log: Option<PathBuf>,
    /// Serial devices (any of them; without `--log` or devices: the simulated rig).
    #[command(flatten)]
    devices: DeviceArgs,
    #[arg(long, value_parser = choice::<Scenario>(), default_value_t = Scenario::Session)]
    scenario: Scenario,
    #[arg(long, default_value_t = 1, help = "The simulated rig's seed (its hardware and motion)")]
    seed: u64,
    #[arg(long, alias = "duration", help = "The simulated rig's run, s (default: an hour)")]
    duration_s: Option<f64>,
    #[arg(long = "param", alias = "rig", value_name = "NAME=VALUE", help = "A rig parameter")]
    params: Vec<String>,
    #[command(flatten)]
    track: TrackArgs,
    #[arg(long, help = "Do not calibrate the simulated rig first")]
    uncalibrated: bool,
    /// The display: an optical see-through HMD, a handheld camera, or a monitor.
    #[arg(long, value_parser = choice::<DisplayKind>(), default_value_t = DisplayKind::Monitor)]
    display: DisplayKind,
    #[arg(long, help = "Horizontal field of view, degrees (default: the display's)")]
    hfov_deg: Option<f64>,
    #[arg(long, default_value = "1280x720", value_parser = parse_size, help = "Window size, WxH")]
    size: (u32, u32),
    #[arg(long, help = "Start fullscreen (F11 toggles); the HMD display always does")]
    fullscreen: bool,
    #[arg(long, help = "Which monitor (0, 1, ...; default: the primary)")]
    monitor: Option<usize>,
    /// Who paces frames: vsync, our own clock, or decided from the first frames.
    #[arg(long, value_parser = choice::<PaceMode>(), default_value_t = PaceMode::Auto)]
    pace: PaceMode,
    #[arg(long, alias = "fps", help = "The display's frame rate, Hz (default: the monitor's)")]
    frame_rate: Option<f64>,
    #[arg(long, help = "From a frame's render to its being seen, ms (default: one frame)")]
    display_latency_ms: Option<f64>,
    #[arg(long, alias = "frames", help = "Leave after this many frames")]
    max_frames: Option<u64>,
    #[arg(long, help = "Write the frame statistics here on exit (JSON)")]
    stats_out: Option<PathBuf>,
    #[arg(long, default_value = ".", help = "Where screenshots (F12) go")]
    screenshot_dir: PathBuf,
    /// No window: render `--max-frames` frames (default 60) off-screen, at the display
    /// rate, into this folder as PNGs (the same view, panel included).
    #[arg(long)]
    headless: Option<PathBuf>,
    #[arg(long, help = "A folder of glTF models (`.glb`) to use instead of the bundled ones")]
    models: Option<PathBuf>,
    #[arg(long, default_value_t = 1.0, help = "Scale the models (1: true size)")]
    model_scale: f64,
    /// The handheld camera as an image-sequence folder (PNGs in name order, looped):
    /// shown behind the labels instead of the simulated world.
    #[arg(long)]
    camera_dir: Option<PathBuf>,
    #[arg(long, default_value_t = 30.0, help = "The camera folder's frames per second")]
    camera_fps: f64,
}

/// Where the samples come from: a log, the devices, else the simulated rig.
fn source(args: &ViewArgs) -> Result<SourceSpec> {
    let devices = args.devices.devices()?;
    Ok(match &args.log {
        Some(log) => SourceSpec::Log(log.clone()),
        None if !devices.is_empty() => SourceSpec::Devices(devices),
        None => {
            let duration =
                args.duration_s.map(|d| within("duration-s", d, 1e-3, f64::MAX)).transpose()?;
            // An hour of the session scenario; the others their own length.
            let duration_s = duration.or((args.scenario == Scenario::Session).then_some(3600.0));
            let params =
                Box::new(RigParams::default().with_overrides(&args.params).context("--param")?);
            SourceSpec::Sim { scenario: args.scenario, seed: args.seed, duration_s, params }
        }
    })
}

/// Run the viewer.
pub fn view(args: &ViewArgs) -> Result<()> {
    let site = crate::site(args.landmarks.as_deref())?;
    let spec = source(args)?;
    let (profile, report) = spec.profile(&site, args.track.profile()?, args.uncalibrated);
    if let Some(report) = report {
        eprintln!(
            "sightline: calibrated the simulated rig (seed {}) from its calibration run",
            args.seed
        );
        report.notes.iter().for_each(|n| eprintln!("sightline: calibration note: {n}"));
    }
    let mut display = DisplayConfig::new(args.display);
    display.hfov_deg = within("hfov-deg", args.hfov_deg.unwrap_or(display.hfov_deg), 1.0, 170.0)?;
    let rate_hz = within("frame-rate", args.frame_rate.unwrap_or(60.0), 1.0, 1000.0)?;
    let latency_ms = within(
        "display-latency-ms",
        args.display_latency_ms.unwrap_or(1000.0 / rate_hz),
        0.0,
        999.0,
    )?;
    let mut models = ModelLibrary::bundled()?;
    if let Some(dir) = &args.models {
        models = models.with_dir(dir)?;
    }
    let live = Live::start(
        &spec,
        site,
        args.track.tracker(profile)?,
        args.track.mode,
        latency_ms / 1000.0,
    )?;
    let mut viewer = Viewer::new(live, display.clone(), models, rate_hz);
    viewer.set_model_scale(within("model-scale", args.model_scale, 1e-6, 1e6)?);
    if let Some(dir) = &args.camera_dir {
        viewer.set_camera(ImageSequence::start(dir, args.camera_fps).context("--camera-dir")?);
    }
    if let Some(p) = &args.track.calibration {
        viewer.panel.profile_path = p.display().to_string();
    }
    let options = WindowOptions {
        size: args.size,
        fullscreen: args.fullscreen || display.fullscreen,
        monitor: args.monitor,
        pace: args.pace,
        rate_hz: args.frame_rate,
        max_frames: args.max_frames,
        stats_out: args.stats_out.clone(),
        screenshot_dir: args.screenshot_dir.clone(),
    };
    window::show(viewer, options, args.headless.as_deref())?;
    Ok(())
}
