//! The commands that make data or a frame: `record`, `simulate`, `decode`, `render`.

use std::path::PathBuf;

use anyhow::{Context as _, Result, bail};
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::{Camera, View};
use sightline_core::geo::STANDARD_REFRACTION_K;
use sightline_core::terrain::{Horizon, HorizonParams};
use sightline_render::headless::{RendererKind, Still};
use sightline_render::overlay::OverlayStyle;
use sightline_render::scene::BackgroundKind;
use sightline_sensors::decode::{self, StreamKind};
use sightline_sensors::record;
use sightline_sensors::serial::{DeviceConfig, DeviceKind, DeviceStatus};
use sightline_sim::{self as simulate, RigParams, Scenario};

use crate::{Terminal, choice, parse_size, within, within_range};

/// Serial devices, as `record` and `view` take them: `PORT` or `PORT@BAUD`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct DeviceArgs {
    /// The GPS receiver (NMEA 0183), PORT[@BAUD] (4800 baud by default).
    #[arg(long, value_parser = |s: &str| DeviceConfig::parse(DeviceKind::Gps, s))]
    gps: Option<DeviceConfig>,
    /// The TCM2 compass/tilt sensor, PORT[@BAUD] (9600 8N1 by default).
    #[arg(long, value_parser = |s: &str| DeviceConfig::parse(DeviceKind::Compass, s))]
    compass: Option<DeviceConfig>,
    /// The gyro/IMU (lines `gyro gx gy gz`, `accel …`, `mag …`), PORT[@BAUD].
    #[arg(long, value_parser = |s: &str| DeviceConfig::parse(DeviceKind::Imu, s))]
    imu: Option<DeviceConfig>,
    /// A flight controller as sensor head: serial:PATH[:BAUD], udpin:HOST:PORT,
    /// udpout:HOST:PORT or tcpout:HOST:PORT.
    #[arg(long, value_parser = |s: &str| DeviceConfig::parse(DeviceKind::Mavlink, s))]
    mavlink: Option<DeviceConfig>,
    #[arg(long, hide = true, value_parser = clap::value_parser!(u32).range(1..=4_000_000))]
    gps_baud: Option<u32>,
    #[arg(long, hide = true, value_parser = clap::value_parser!(u32).range(1..=4_000_000))]
    compass_baud: Option<u32>,
    #[arg(long, hide = true, value_parser = clap::value_parser!(u32).range(1..=4_000_000))]
    imu_baud: Option<u32>,
}

impl DeviceArgs {
    /// The devices given (none: an empty list), at the old `--gps-baud` (…) where given.
    pub fn devices(&self) -> Vec<DeviceConfig> {
        let at = |d: &Option<DeviceConfig>, baud: Option<u32>| {
            d.clone().map(|d| DeviceConfig { baud: baud.unwrap_or(d.baud), ..d })
        };
        let (gps, compass) = (at(&self.gps, self.gps_baud), at(&self.compass, self.compass_baud));
        [gps, compass, at(&self.imu, self.imu_baud), self.mavlink.clone()]
            .into_iter()
            .flatten()
            .collect()
    }
}

#[derive(clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    devices: DeviceArgs,
    #[arg(long, help = "The session log to write (`.gz` for gzip)")]
    out: PathBuf,
    /// Stop after this many seconds (default: when stdin closes).
    #[arg(long, alias = "duration", value_parser = within(1e-3, f64::MAX))]
    duration_s: Option<f64>,
}

pub fn record(args: &RecordArgs) -> Result<()> {
    let devices = args.devices.devices();
    if devices.is_empty() {
        bail!("give at least one of --gps, --compass, --imu, --mavlink");
    }
    // Events typed on stdin; without a duration, recording ends when stdin closes.
    let input = record::stdin_lines()?;
    eprintln!("record: {}", record::COMMANDS_HELP);
    let echo = |kind: &str, args: &str, t_s: f64| eprintln!("event {kind} {args} at {t_s:.3} s");
    let print = |all: &[(DeviceConfig, DeviceStatus)], now| {
        for (d, s) in all {
            eprintln!("{}", s.line(d, now));
        }
    };
    let summary = record::record(&devices, &args.out, args.duration_s, &input, echo, print)?;
    print(&summary.devices, summary.duration_s);
    eprintln!("{}: {summary}", args.out.display());
    Ok(())
}

#[derive(clap::Args)]
pub struct DevicesArgs {
    /// Ports to listen to (default: every serial port the system lists).
    ports: Vec<String>,
    #[arg(long, help = "A JSON object per port instead of a line")]
    json: bool,
}

pub fn devices(args: &DevicesArgs) -> Result<()> {
    use sightline_sensors::sniff;
    let ports = if args.ports.is_empty() {
        sniff::ports()
    } else {
        args.ports.iter().map(|p| (p.clone(), None)).collect()
    };
    if ports.is_empty() {
        eprintln!("no serial ports found");
    }
    for (port, usb) in ports {
        let report = sniff::sniff(&port, usb, &sniff::BAUDS, std::time::Duration::from_secs(2));
        if args.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            println!("{report}");
        }
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct SimulateArgs {
    #[arg(long, value_parser = choice::<Scenario>(), default_value_t = Scenario::Session)]
    scenario: Scenario,
    #[arg(long, alias = "site", help = "The site (default: the bundled HRL Bldg. 254 site)")]
    landmarks: Option<PathBuf>,
    #[arg(long, default_value_t = 1, help = "Random seed: the same seed gives the same log")]
    seed: u64,
    /// Length, s (default: the scenario's own; `long` is 5 hours, `walk` 4 minutes).
    #[arg(long, alias = "duration", value_parser = within(1e-3, sightline_sim::MAX_DURATION_S))]
    duration_s: Option<f64>,
    #[arg(long = "param", value_name = "NAME=VALUE", help = "A rig parameter (see --list-params)")]
    params: Vec<String>,
    #[arg(long, help = "Print the rig parameters with their values and exit")]
    list_params: bool,
    #[arg(long, required_unless_present = "list_params", help = "The session log to write")]
    out: Option<PathBuf>,
    /// Also write the calibration a perfect calibration would find for this rig (TOML),
    /// to separate tracking from calibration error.
    #[arg(long)]
    ideal_profile: Option<PathBuf>,
    /// Also write the simulated camera's video here (VP8 in Matroska; `camera_fps`,
    /// `camera_latency_s`, `camera_exposure_s`, `camera_size_px`), its first frame's
    /// arrival an `event camera-start` in the log. Needs the `camera` feature.
    #[arg(long)]
    camera_video: Option<PathBuf>,
}

pub fn simulate(args: &SimulateArgs) -> Result<()> {
    let params = RigParams::default().with_overrides(&args.params).context("--param")?;
    if args.list_params {
        println!("{}", serde_json::to_string_pretty(&params)?);
        return Ok(());
    }
    let (scenario, seed, duration) = (args.scenario, args.seed, args.duration_s);
    let (site, out) =
        (crate::site(args.landmarks.as_deref())?, args.out.as_deref().context("--out")?);
    let watch = &mut Terminal::new(Terminal::SIMULATION);
    let video = args.camera_video.as_deref();
    if let Some(v) = video {
        crate::camera::check_feature(&format!("--camera-video {}", v.display()))?;
    }
    let named = video.map(|v| v.to_string_lossy().into_owned());
    let camera = named.as_deref().map(|v| (v, sightline_sim::camera::CAMERA_START_S));
    let summary = simulate::simulate_with_camera(
        scenario, &site, &params, seed, duration, out, camera, watch,
    )?;
    if let Some(v) = video {
        let rig = simulate::Rig::new(scenario, &site, &params, seed, duration);
        let frames = crate::camera::write_sim_video(v, rig, &site)?;
        eprintln!("{}: the simulated camera, {frames} frames", v.display());
    }
    if let Some(path) = &args.ideal_profile {
        summary.ideal_profile.save(path)?;
        eprintln!("{}: the rig's ideal calibration", path.display());
    }
    eprintln!("{}: {summary}", out.display());
    Ok(())
}

#[derive(clap::Args)]
pub struct DecodeArgs {
    #[arg(help = "The capture or session log (`.gz` for gzip)")]
    file: PathBuf,
    /// What the file holds; default: a session log if it starts like one, else raw
    /// NMEA sentences with TCM2 words recognised by their look.
    #[arg(long, value_parser = choice::<StreamKind>())]
    stream: Option<StreamKind>,
}

pub fn decode(args: &DecodeArgs) -> Result<()> {
    let out = std::io::stdout().lock();
    if let Some(counts) = decode::decode_file(&args.file, args.stream, out)? {
        eprintln!("{}: {counts}", args.file.display());
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct RenderArgs {
    #[arg(long, help = "Landmark file (GeoJSON); default: the bundled HRL Bldg. 254 site")]
    landmarks: Option<PathBuf>,
    #[arg(long, help = "A gazetteer CSV (`lat,lon,name,...`, optionally .gz) to label as well")]
    gazetteer: Option<PathBuf>,
    /// Eye latitude, degrees (default: the file's standpoint).
    #[arg(long, allow_hyphen_values = true, value_parser = within(-90.0, 90.0))]
    lat: Option<f64>,
    #[arg(long, allow_hyphen_values = true, value_parser = within(-180.0, 180.0))]
    #[arg(help = "Eye longitude, degrees")]
    lon: Option<f64>,
    /// Eye height, metres above sea level: from the Dead Sea shore to an aircraft's.
    #[arg(long, allow_hyphen_values = true, value_parser = within(-1000.0, 50_000.0))]
    height: Option<f64>,
    /// Yaw of ned_from_sensor (true heading of the line of sight), degrees.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0, value_parser = within(-1e6, 1e6))]
    heading: f64,
    /// Pitch (ZYX Euler), degrees, nose up positive.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0, value_parser = within(-1e6, 1e6))]
    pitch: f64,
    /// Roll (ZYX Euler), degrees, right side down positive.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0, value_parser = within(-1e6, 1e6))]
    roll: f64,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = 40.0, value_parser = within_range(&sightline_core::profile::DisplayCal::HFOV_RANGE_DEG))]
    hfov_deg: f64,
    #[arg(long, default_value = "1280x720", value_parser = parse_size, help = "Image size, WxH")]
    size: (u32, u32),
    #[arg(long, help = "The PNG to write")]
    out: PathBuf,
    #[arg(long, help = "Where to write the labels JSON")]
    labels_out: Option<PathBuf>,
    /// Background: sky (plain sky and ground) or black (optical see-through).
    #[arg(long, value_parser = choice::<BackgroundKind>(), default_value_t = BackgroundKind::Sky)]
    background: BackgroundKind,
    /// Most labels to show.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u16).range(1..=1000))]
    max_labels: u16,
    /// Farthest landmark to label, metres.
    #[arg(long, default_value_t = 100_000.0, value_parser = within(1e-3, f64::MAX))]
    max_range_m: f64,
    /// Refraction coefficient (0.13 standard; 1 would bend light with the earth's curve).
    #[arg(long, default_value_t = STANDARD_REFRACTION_K, value_parser = within(0.0, 0.999))]
    refraction_k: f64,
    /// Which renderer: gpu (wgpu; Mesa's software rasterizer without a GPU) or cpu.
    #[arg(long, value_parser = choice::<RendererKind>(), default_value_t = RendererKind::Gpu)]
    renderer: RendererKind,
    #[arg(long, help = "Leave out the heading tape and status line")]
    no_hud: bool,
    #[command(flatten)]
    terrain: crate::TerrainArgs,
}

pub fn render(args: &RenderArgs) -> Result<()> {
    let dem = args.terrain.dem()?;
    let mut set = crate::site_with(args.landmarks.as_deref(), dem.as_ref())?;
    if let Some(gazetteer) = &args.gazetteer {
        set.add_gazetteer(gazetteer)?.to_string().lines().for_each(|l| eprintln!("sightline: {l}"));
    }
    let eye = set.eye(args.lat, args.lon, args.height).with_context(|| {
        format!("{}: no standpoint in the file: give --lat, --lon and --height", set.source)
    })?;
    let (width_px, height_px, hfov_rad) = (args.size.0, args.size.1, args.hfov_deg.to_radians());
    let pose = EulerZyx::from_degrees(args.heading, args.pitch, args.roll).to_quat();
    let view = View::new(eye, pose, Camera { width_px, height_px, hfov_rad });
    let mut style = from_flags!(args => OverlayStyle { background, max_range_m, refraction_k;
        hud: !args.no_hud, occluded: args.terrain.occluded, skyline: !args.terrain.no_skyline,
        ..Default::default() });
    style.layout.max_labels = usize::from(args.max_labels);
    let horizon = dem.map(|dem| {
        let params = HorizonParams {
            max_range_m: args.max_range_m,
            refraction_k: args.refraction_k,
            ..Default::default()
        };
        let h = Horizon::compute(&dem, eye, &params);
        crate::say_horizon(&h);
        std::sync::Arc::new(h)
    });
    let (png, labels, renderer) = (&args.out, args.labels_out.as_deref(), args.renderer);
    eprintln!("{}", Still { set: &set, view, style, renderer, png, labels, horizon }.write()?);
    Ok(())
}
