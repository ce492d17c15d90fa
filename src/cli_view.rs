//! `sightline` / `sightline view`: the viewer's command line.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};

use sightline_core::fusion::{DeclinationSource, FilterKind, Mode, PaperGains, TrackerConfig};
use sightline_core::geo::CalendarDate;
use sightline_core::live::{self, Live, SourceSpec};
use sightline_core::profile::Profile;
use sightline_core::sensors::serial::{DeviceConfig, DeviceKind};
use sightline_core::sensors::simulate::{RigParams, Scenario};
use sightline_render::world::ModelLibrary;
use sightline_viewer::display::{DisplayConfig, DisplayKind};
use sightline_viewer::pacing::PaceMode;
use sightline_viewer::ui::{HeadlessViewer, Viewer, raw_input};
use sightline_viewer::window::{self, WindowOptions};

/// Serial devices, as `record` and `view` take them.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct DeviceArgs {
    /// The GPS receiver's port (NMEA 0183).
    #[arg(long)]
    pub gps: Option<String>,
    /// GPS baud rate (4800, 9600, 38400, ...).
    #[arg(long, default_value_t = DeviceKind::Gps.default_baud())]
    pub gps_baud: u32,
    /// The TCM2 compass/tilt sensor's port.
    #[arg(long)]
    pub compass: Option<String>,
    /// Compass baud rate (the TCM2 runs at 9600 8N1).
    #[arg(long, default_value_t = DeviceKind::Compass.default_baud())]
    pub compass_baud: u32,
    /// The gyro/IMU's port (lines `gyro gx gy gz`, `accel …`, `mag …`).
    #[arg(long)]
    pub imu: Option<String>,
    /// IMU baud rate (up to 921600).
    #[arg(long, default_value_t = DeviceKind::Imu.default_baud())]
    pub imu_baud: u32,
}

impl DeviceArgs {
    /// The devices given (none: an empty list).
    pub fn devices(&self) -> Result<Vec<DeviceConfig>> {
        let mut devices = Vec::new();
        for (kind, port, baud) in [
            (DeviceKind::Gps, &self.gps, self.gps_baud),
            (DeviceKind::Compass, &self.compass, self.compass_baud),
            (DeviceKind::Imu, &self.imu, self.imu_baud),
        ] {
            if let Some(port) = port {
                if baud == 0 || baud > 4_000_000 {
                    bail!("--{}-baud {baud}: not a serial baud rate", kind.name());
                }
                devices.push(DeviceConfig {
                    kind,
                    port: port.clone(),
                    baud,
                });
            }
        }
        Ok(devices)
    }
}

/// The viewer's arguments.
#[derive(clap::Args, Clone, Debug)]
pub struct ViewArgs {
    /// Landmark file (GeoJSON); default: the bundled HRL Bldg. 254 site.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Replay a session log in real time (pause, seek and speed in the panel).
    #[arg(long, conflicts_with_all = ["gps", "compass", "imu"])]
    pub log: Option<PathBuf>,
    /// Serial devices (any of them; without `--log` or devices: the simulated rig).
    #[command(flatten)]
    pub devices: DeviceArgs,
    /// The simulated rig's scenario.
    #[arg(long, value_parser = crate::choice::<Scenario>(), default_value_t = Scenario::Session)]
    pub scenario: Scenario,
    /// The simulated rig's seed (its hardware and motion).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The simulated rig's run, s (default: an hour of the session scenario).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Simulated rig parameters, NAME=VALUE (as `simulate --rig`).
    #[arg(long = "rig", value_name = "NAME=VALUE")]
    pub rig: Vec<String>,
    /// Calibration profile (TOML). Without one, a simulated rig is first calibrated
    /// from its own calibration scenario; other sources run uncalibrated.
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Do not calibrate the simulated rig first.
    #[arg(long)]
    pub uncalibrated: bool,
    /// The mode shown at start (keys 1, 2, 3 switch).
    #[arg(long, value_parser = crate::choice::<Mode>(), default_value_t = Mode::Stabilized)]
    pub mode: Mode,
    /// The stabilizing filter.
    #[arg(long, value_parser = crate::choice::<FilterKind>(), default_value_t = FilterKind::Robust)]
    pub filter: FilterKind,
    /// The paper filter's compass gain g_c.
    #[arg(long, default_value_t = PaperGains::default().compass)]
    pub gain_compass: f64,
    /// The paper filter's gyro gain g_g.
    #[arg(long, default_value_t = PaperGains::default().gyro)]
    pub gain_gyro: f64,
    /// The display: an optical see-through HMD, a handheld camera, or a monitor.
    #[arg(long, value_parser = crate::choice::<DisplayKind>(), default_value_t = DisplayKind::Monitor)]
    pub display: DisplayKind,
    /// Horizontal field of view, degrees (default: the display's).
    #[arg(long)]
    pub hfov_deg: Option<f64>,
    /// Window size, WIDTHxHEIGHT pixels.
    #[arg(long, default_value = "1280x720", value_parser = crate::parse_size)]
    pub size: (u32, u32),
    /// Start fullscreen (F11 toggles); the HMD display always does.
    #[arg(long)]
    pub fullscreen: bool,
    /// Which monitor (0, 1, ...; default: the primary).
    #[arg(long)]
    pub monitor: Option<usize>,
    /// Who paces frames: vsync, our own clock, or decided from the first frames.
    #[arg(long, value_parser = crate::choice::<PaceMode>(), default_value_t = PaceMode::Auto)]
    pub pace: PaceMode,
    /// The display's rate, Hz (default: the monitor's, else 60).
    #[arg(long)]
    pub fps: Option<f64>,
    /// From a frame's render to its being seen, ms (default: one frame).
    #[arg(long)]
    pub display_latency_ms: Option<f64>,
    /// Leave after this many frames.
    #[arg(long)]
    pub frames: Option<u64>,
    /// Write the frame statistics here on exit (JSON).
    #[arg(long)]
    pub stats_out: Option<PathBuf>,
    /// Where screenshots (F12) go.
    #[arg(long, default_value = ".")]
    pub screenshot_dir: PathBuf,
    /// No window: render `--frames` frames off-screen, at the display rate, into this
    /// folder as PNGs (the same view, panel included).
    #[arg(long)]
    pub headless: Option<PathBuf>,
    /// A folder of glTF models (`.glb`) to use instead of the bundled ones, by name.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Scale the models (1: true size).
    #[arg(long, default_value_t = 1.0)]
    pub model_scale: f64,
    /// The handheld camera as an image-sequence folder (PNGs in name order, looped):
    /// shown behind the labels instead of the simulated world.
    #[arg(long)]
    pub camera_dir: Option<PathBuf>,
    /// The camera folder's frame rate, frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub camera_fps: f64,
}

fn source_and_profile(
    args: &ViewArgs,
    site: &sightline_core::landmarks::LandmarkSet,
) -> Result<(SourceSpec, Profile)> {
    let devices = args.devices.devices()?;
    let given = match &args.profile {
        Some(p) => Some(Profile::load(p)?),
        None => None,
    };
    if let Some(log) = &args.log {
        return Ok((
            SourceSpec::Log(log.clone()),
            given.unwrap_or_else(Profile::uncalibrated),
        ));
    }
    if !devices.is_empty() {
        return Ok((
            SourceSpec::Devices(devices),
            given.unwrap_or_else(Profile::uncalibrated),
        ));
    }
    let params = RigParams::default()
        .with_overrides(&args.rig)
        .map_err(|e| anyhow::anyhow!("--rig: {e}"))?;
    if let Some(d) = args.duration_s
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration-s {d}: must be a positive number of seconds");
    }
    let profile = match given {
        Some(p) => p,
        None if args.uncalibrated => Profile::uncalibrated(),
        None => {
            let started = std::time::Instant::now();
            let (p, report) = live::calibrate_simulated_rig(site, &params, args.seed);
            eprintln!(
                "sightline: calibrated the simulated rig (seed {}) from its calibration scenario in {:.1} s",
                args.seed,
                started.elapsed().as_secs_f64()
            );
            for n in &report.notes {
                eprintln!("sightline: calibration note: {n}");
            }
            p
        }
    };
    let duration_s = args
        .duration_s
        .or((args.scenario == Scenario::Session).then_some(3600.0));
    Ok((
        SourceSpec::Sim {
            scenario: args.scenario,
            seed: args.seed,
            duration_s,
            params: Box::new(params),
        },
        profile,
    ))
}

/// Run the viewer.
pub fn view(args: &ViewArgs) -> Result<()> {
    let site = crate::load_landmarks(args.landmarks.as_deref())?;
    let (spec, profile) = source_and_profile(args, &site)?;
    let mut display = DisplayConfig::new(args.display);
    if let Some(h) = args.hfov_deg {
        if !(h.is_finite() && h > 1.0 && h < 170.0) {
            bail!("--hfov-deg {h}: must lie between 1 and 170");
        }
        display.hfov_deg = h;
    }
    let gains = PaperGains {
        compass: args.gain_compass,
        gyro: args.gain_gyro,
    };
    if !(0.0..=1.0).contains(&gains.compass) || !(0.0..=1.0).contains(&gains.gyro) {
        bail!("--gain-compass and --gain-gyro must lie in 0..=1");
    }
    let rate_hz = args.fps.unwrap_or(60.0);
    if !(rate_hz.is_finite() && (1.0..=1000.0).contains(&rate_hz)) {
        bail!("--fps {rate_hz}: must lie in 1..=1000");
    }
    let display_latency_s = match args.display_latency_ms {
        Some(ms) if ms.is_finite() && (0.0..1000.0).contains(&ms) => ms / 1000.0,
        Some(ms) => bail!("--display-latency-ms {ms}: must lie in [0, 1000)"),
        None => 1.0 / rate_hz,
    };
    let tracker = TrackerConfig {
        filter: args.filter,
        gains,
        profile,
        declination: DeclinationSource::Wmm(CalendarDate::today()),
        ..TrackerConfig::default()
    };
    let mut models = ModelLibrary::bundled()?;
    if let Some(dir) = &args.models {
        models = models.with_dir(dir)?;
    }
    if !(args.model_scale.is_finite() && args.model_scale > 0.0) {
        bail!("--model-scale {}: must be positive", args.model_scale);
    }
    let live = Live::start(&spec, site, tracker, args.mode, display_latency_s)?;
    let mut viewer = Viewer::new(live, display.clone(), models, rate_hz);
    viewer.set_model_scale(args.model_scale);
    if let Some(dir) = &args.camera_dir {
        let feed = sightline_viewer::display::ImageSequence::start(dir, args.camera_fps)
            .map_err(|e| anyhow::anyhow!("--camera-dir: {e}"))?;
        viewer.set_camera(feed);
    }
    if let Some(p) = &args.profile {
        viewer.panel.profile_path = p.display().to_string();
    }
    if let Some(dir) = &args.headless {
        return headless(
            viewer,
            dir,
            args.size,
            rate_hz,
            args.frames.unwrap_or(60),
            args.stats_out.as_ref(),
        );
    }
    let has_display = ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|d| !d.is_empty()));
    if !has_display {
        // A machine without a display (a server, CI) still runs the main job: the same
        // view, headless, to files.
        let dir = PathBuf::from("sightline-frames");
        let frames = args.frames.unwrap_or(120);
        eprintln!(
            "sightline: no display (DISPLAY and WAYLAND_DISPLAY are unset): rendering {frames} frames of the view headless into {}/ (on a desktop, or under `xvfb-run`, the window opens)",
            dir.display()
        );
        return headless(
            viewer,
            &dir,
            args.size,
            rate_hz,
            frames,
            args.stats_out.as_ref(),
        );
    }
    let options = WindowOptions {
        size: args.size,
        fullscreen: args.fullscreen || display.fullscreen,
        monitor: args.monitor,
        pace: args.pace,
        rate_hz: args.fps,
        max_frames: args.frames,
        stats_out: args.stats_out.clone(),
        screenshot_dir: args.screenshot_dir.clone(),
    };
    let stats = window::run(viewer, options)?;
    if stats.frames == 0 {
        bail!("the window showed no frame");
    }
    Ok(())
}

fn headless(
    mut viewer: Viewer,
    dir: &std::path::Path,
    (w, h): (u32, u32),
    rate_hz: f64,
    frames: u64,
    stats_out: Option<&PathBuf>,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut gpu = HeadlessViewer::new(&mut viewer)?;
    let period = std::time::Duration::from_secs_f64(1.0 / rate_hz);
    let start = std::time::Instant::now();
    for k in 0..frames {
        // Real time: the session runs on the wall clock, so frames are paced to it.
        let due = start + period * (k as u32);
        std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
        let t = start.elapsed().as_secs_f64();
        let (_, rgba) = gpu.frame(
            &mut viewer,
            raw_input(w, h, t, Vec::new()),
            w,
            h,
            (1.0 / rate_hz) as f32,
        )?;
        let path = dir.join(format!("frame-{k:05}.png"));
        sightline_render::write_png(&path, w, h, &rgba)?;
    }
    let json = serde_json::to_string_pretty(&viewer.stats)?;
    eprintln!(
        "sightline: {frames} frames in {} ; frame statistics: {json}",
        dir.display()
    );
    if let Some(p) = stats_out {
        std::fs::write(p, json + "\n").with_context(|| format!("writing {}", p.display()))?;
    }
    viewer.live.stop();
    Ok(())
}
