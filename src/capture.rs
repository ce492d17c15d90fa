//! The commands that make data or a frame: `record`, `simulate`, `decode`, `render`.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context as _, Result, bail};
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::{Camera, View};
use sightline_core::geo::{Geodetic, STANDARD_REFRACTION_K};
use sightline_core::landmarks;
use sightline_core::sensors::decode::{self, StreamKind};
use sightline_core::sensors::log::LogError;
use sightline_core::sensors::record;
use sightline_core::sensors::serial::{DeviceConfig, DeviceKind, DeviceStatus};
use sightline_core::sensors::simulate::{self, Rig, RigParams, Scenario};
use sightline_render::headless::{self, LabelsDoc, RendererKind};
use sightline_render::overlay::{HudText, OverlayStyle};
use sightline_render::scene::BackgroundKind;

use crate::{Bar, choice, parse_size, within};

/// Serial devices, as `record` and `view` take them: `PORT` or `PORT@BAUD`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct DeviceArgs {
    #[arg(long, help = "The GPS receiver (NMEA 0183), PORT[@BAUD] (4800 baud by default)")]
    gps: Option<String>,
    #[arg(long, help = "The TCM2 compass/tilt sensor, PORT[@BAUD] (9600 8N1 by default)")]
    compass: Option<String>,
    #[arg(long, help = "The gyro/IMU (lines `gyro gx gy gz`, `accel …`, `mag …`), PORT[@BAUD]")]
    imu: Option<String>,
    #[arg(long, hide = true)]
    gps_baud: Option<u32>,
    #[arg(long, hide = true)]
    compass_baud: Option<u32>,
    #[arg(long, hide = true)]
    imu_baud: Option<u32>,
}

impl DeviceArgs {
    /// The devices given (none: an empty list); the old `--gps-baud` and its kind still
    /// set the rate of a port given without one.
    pub fn devices(&self) -> Result<Vec<DeviceConfig>> {
        let given = [
            (DeviceKind::Gps, &self.gps, self.gps_baud),
            (DeviceKind::Compass, &self.compass, self.compass_baud),
            (DeviceKind::Imu, &self.imu, self.imu_baud),
        ];
        let spec = |spec: &String, baud: Option<u32>| match baud {
            Some(b) if !spec.contains('@') => format!("{spec}@{b}"),
            _ => spec.clone(),
        };
        let parse = |(kind, port, baud): (DeviceKind, &Option<String>, _)| {
            let port = port.as_ref()?;
            Some(
                DeviceConfig::parse(kind, &spec(port, baud))
                    .with_context(|| format!("--{}", kind.name())),
            )
        };
        given.into_iter().filter_map(parse).collect()
    }
}

#[derive(clap::Args)]
pub struct RecordArgs {
    #[command(flatten)]
    devices: DeviceArgs,
    #[arg(long, help = "The session log to write (`.gz` for gzip)")]
    out: PathBuf,
    #[arg(
        long,
        alias = "duration",
        help = "Stop after this many seconds (default: at stdin's end)"
    )]
    duration_s: Option<f64>,
}

pub fn record(args: &RecordArgs) -> Result<()> {
    let devices = args.devices.devices()?;
    if devices.is_empty() {
        bail!("give at least one of --gps, --compass, --imu");
    }
    let duration_s =
        args.duration_s.map(|d| within("duration-s", d, 1e-3, f64::MAX)).transpose()?;
    // Without a duration, recording ends when stdin closes (Ctrl-D, or the parent going).
    let stop = Arc::new(AtomicBool::new(false));
    if duration_s.is_none() {
        let stop = Arc::clone(&stop);
        std::thread::Builder::new().name("sightline-stdin".into()).spawn(move || {
            let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut Vec::new());
            stop.store(true, Ordering::Relaxed);
        })?;
    }
    let print = |all: &[(DeviceConfig, DeviceStatus)], now| {
        for (d, s) in all {
            eprintln!("{}", s.line(d, now));
        }
    };
    let summary = record::record(&devices, &args.out, duration_s, &stop, print)?;
    print(&summary.devices, summary.duration_s);
    eprintln!("{}: {} records in {:.1} s", args.out.display(), summary.records, summary.duration_s);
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
    #[arg(long, alias = "duration", help = "Length, s (default: the scenario's; `long` is 5 h)")]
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
}

pub fn simulate(args: &SimulateArgs) -> Result<()> {
    let params = RigParams::default().with_overrides(&args.params).context("--param")?;
    if args.list_params {
        println!("{}", serde_json::to_string_pretty(&params)?);
        return Ok(());
    }
    let duration = args.duration_s.map(|d| within("duration-s", d, 1e-3, f64::MAX)).transpose()?;
    let (site, out) =
        (crate::site(args.landmarks.as_deref())?, args.out.as_deref().context("--out")?);
    let (scenario, seed) = (args.scenario, args.seed);
    let s = simulate::simulate(scenario, &site, &params, seed, duration, out, &mut Bar::seconds())?;
    if let Some(path) = &args.ideal_profile {
        // The same seed builds the same rig.
        Rig::new(scenario, &site, &params, seed, duration).ideal_profile().save(path)?;
        eprintln!("{}: the rig's ideal calibration", path.display());
    }
    let (d, g, c, u, n) = (s.duration_s, s.gyro, s.compass, s.compass_unusable, s.gps);
    let what =
        format!("{g} gyro samples, {c} compass words ({u} out of tilt range), {n} GPS sentences");
    eprintln!("{}: {d:.0} s simulated: {what}", out.display());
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
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    // `sightline decode … | head` closes the pipe: not an error.
    let broken_pipe = |e: &std::io::Error| e.kind() == std::io::ErrorKind::BrokenPipe;
    let (records, errors) = match decode::decode_file(&args.file, args.stream, &mut out) {
        Err(LogError::Io { source, .. }) if broken_pipe(&source) => return Ok(()),
        counts => counts?,
    };
    match std::io::Write::flush(&mut out) {
        Err(e) if !broken_pipe(&e) => return Err(e.into()),
        _ => eprintln!("{}: {records} records, {errors} not decoded", args.file.display()),
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct RenderArgs {
    #[arg(long, help = "Landmark file (GeoJSON); default: the bundled HRL Bldg. 254 site")]
    landmarks: Option<PathBuf>,
    #[arg(long, help = "A gazetteer CSV (`lat,lon,name,...`, optionally .gz) to label as well")]
    gazetteer: Option<PathBuf>,
    #[arg(
        long,
        allow_hyphen_values = true,
        help = "Eye latitude, degrees (default: the standpoint)"
    )]
    lat: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = "Eye longitude, degrees")]
    lon: Option<f64>,
    #[arg(long, allow_hyphen_values = true, help = "Eye height, metres above sea level")]
    height: Option<f64>,
    /// Yaw of ned_from_sensor (true heading of the line of sight), degrees.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
    heading: f64,
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0, help = "Pitch (ZYX), degrees")]
    pitch: f64,
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0, help = "Roll (ZYX), degrees")]
    roll: f64,
    #[arg(long, default_value_t = 40.0, help = "Horizontal field of view, degrees")]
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
    #[arg(long, default_value_t = 100_000.0, help = "Farthest landmark to label, metres")]
    max_range_m: f64,
    #[arg(long, default_value_t = STANDARD_REFRACTION_K, help = "Refraction coefficient, 0 to 1")]
    refraction_k: f64,
    /// Which renderer: gpu (wgpu; Mesa's software rasterizer without a GPU) or cpu.
    #[arg(long, value_parser = choice::<RendererKind>(), default_value_t = RendererKind::Gpu)]
    renderer: RendererKind,
    #[arg(long, help = "Leave out the heading tape and status line")]
    no_hud: bool,
}

pub fn render(args: &RenderArgs) -> Result<()> {
    let mut set = crate::site(args.landmarks.as_deref())?;
    if let Some(gz) = &args.gazetteer {
        let (places, skipped) = landmarks::load_gazetteer_csv(gz)?;
        skipped.iter().take(10).for_each(|row| eprintln!("sightline: skipped {row}"));
        if skipped.len() > 10 {
            eprintln!("sightline: ... and {} more rows skipped", skipped.len() - 10);
        }
        set.landmarks.extend(places.landmarks);
    }
    let at = set.default_standpoint().map(|s| s.position);
    let pick = |given: Option<f64>, standpoint: Option<f64>, flag, lo, hi| match given
        .or(standpoint)
    {
        Some(v) => within(flag, v, lo, hi),
        None => bail!("{}: no standpoint in the file: give --lat, --lon and --height", set.source),
    };
    let lat = pick(args.lat, at.map(|s| s.lat_deg()), "lat", -90.0, 90.0)?;
    let lon = pick(args.lon, at.map(|s| s.lon_deg()), "lon", -180.0, 180.0)?;
    // From the Dead Sea shore to an aircraft's height.
    let height = pick(args.height, at.map(|s| s.height_m), "height", -1000.0, 50_000.0)?;
    let hfov_rad = within("hfov-deg", args.hfov_deg, 1.0, 170.0)?.to_radians();
    let camera = Camera { width_px: args.size.0, height_px: args.size.1, hfov_rad };
    let angle = |flag, v| within(flag, v, -1e6, 1e6);
    let pose = EulerZyx::from_degrees(
        angle("heading", args.heading)?,
        angle("pitch", args.pitch)?,
        angle("roll", args.roll)?,
    );
    let view = View::new(Geodetic::from_degrees(lat, lon, height), pose.to_quat(), camera);
    let mut style = OverlayStyle {
        background: args.background,
        max_range_m: within("max-range-m", args.max_range_m, 1e-3, f64::MAX)?,
        // k = 1 would make light follow the earth's curve (no horizon at all).
        refraction_k: within("refraction-k", args.refraction_k, 0.0, 0.999)?,
        hud: !args.no_hud,
        ..OverlayStyle::default()
    };
    style.layout.max_labels = usize::from(args.max_labels);
    let status = set.title.clone().unwrap_or_else(|| set.source.clone());
    let frame = headless::render_view(
        &set,
        &view,
        style,
        &HudText { mode: "STATIC POSE".into(), status },
        args.renderer,
    )?;
    sightline_render::write_png(&args.out, frame.width_px, frame.height_px, &frame.rgba)?;
    if let Some(path) = &args.labels_out {
        let text =
            serde_json::to_string_pretty(&LabelsDoc::new(&view, args.refraction_k, &frame.labels))?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    let shown = frame.labels.iter().filter(|l| l.shown).count();
    let (out, all, by) = (args.out.display(), frame.labels.len(), &frame.renderer);
    eprintln!("{out}: {shown} of {all} landmarks in view labelled ({by})");
    Ok(())
}
