//! The commands over a session log: `replay`, `eval`, `calibrate`.

use std::path::PathBuf;

use anyhow::{Context as _, Result, bail};
use sightline_core::calib::{self, calibrate_log};
use sightline_core::camera::Camera;
use sightline_core::eval::{self, EvalReport, FrameModel};
use sightline_core::fusion::replay::{self, ReplayOptions, ReplayReport};
use sightline_core::fusion::{DeclinationSource, TrackerConfig, robust::RobustParams};
use sightline_core::profile::Declination;
use sightline_viewer::display::{DisplayConfig, DisplayKind};
use sightline_viewer::frames::{LogFrames, write_log_frames};

use crate::{Bar, TrackArgs, bad_lines, choice, parse_size, within};

#[derive(clap::Args)]
pub struct ReplayArgs {
    #[arg(help = "The session log (`.gz` for gzip)")]
    log: PathBuf,
    #[command(flatten)]
    track: TrackArgs,
    #[arg(long = "robust", value_name = "NAME=VALUE", help = "A robust-filter parameter")]
    robust: Vec<String>,
    #[arg(long, help = "Override the compass latency, ms (0: no latency compensation)")]
    compass_latency_ms: Option<f64>,
    /// Override the declination, degrees east (default: the profile's, else WMM at the
    /// first GPS fix, else 0).
    #[arg(long, allow_negative_numbers = true)]
    declination_deg: Option<f64>,
    #[arg(long, help = "Rows at display frames of this rate, Hz, not at every gyro sample")]
    frame_rate: Option<f64>,
    #[arg(long, help = "With --frame-rate: from rendering to display, ms (default: one frame)")]
    display_latency_ms: Option<f64>,
    #[arg(long, help = "The CSV to write (`-`: standard output); none: only the summary")]
    out: Option<PathBuf>,
    #[arg(long, help = "Print the summary as JSON on standard output")]
    json: bool,
    /// Render the view into this folder as PNGs at the display rate (default 60 Hz): the
    /// labels with the tracked pose over the world drawn with the log's truth.
    #[arg(long, alias = "frames")]
    headless: Option<PathBuf>,
    #[arg(long, help = "With --headless: the landmarks (default: the bundled HRL site)")]
    landmarks: Option<PathBuf>,
    #[arg(long, value_parser = choice::<DisplayKind>(), default_value_t = DisplayKind::Monitor)]
    display: DisplayKind,
    #[arg(long, default_value = "1280x720", value_parser = parse_size, help = "Image size, WxH")]
    size: (u32, u32),
    #[arg(long, default_value_t = 0.0, help = "With --headless: start this far into the log, s")]
    start_s: f64,
    #[arg(long, default_value_t = 600, help = "With --headless: at most this many frames")]
    max_frames: u64,
}

/// The tracker `replay` runs: the profile with the overrides.
fn tracker(args: &ReplayArgs) -> Result<TrackerConfig> {
    let mut profile = args.track.profile()?.unwrap_or_default();
    if let Some(ms) = args.compass_latency_ms {
        profile.latency.compass_ms = within("compass-latency-ms", ms, 0.0, 999.0)?;
    }
    if let Some(d) = args.declination_deg {
        profile.declination =
            Some(Declination { deg: within("declination-deg", d, -180.0, 180.0)? });
    }
    let mut config = args.track.tracker(profile)?;
    if let Some(d) = &config.profile.declination {
        config.declination = DeclinationSource::Fixed(d.deg.to_radians());
    }
    config.robust = RobustParams::default().with_overrides(&args.robust).context("--robust")?;
    Ok(config)
}

pub fn replay(args: &ReplayArgs) -> Result<()> {
    let (config, mode) = (tracker(args)?, args.track.mode);
    let rate = args.frame_rate.map(|r| within("frame-rate", r, 1e-3, 1e4)).transpose()?;
    let latency_ms = match (args.display_latency_ms, rate) {
        (Some(_), None) => bail!("--display-latency-ms needs --frame-rate"),
        (ms, rate) => ms.unwrap_or(rate.map_or(0.0, |r| 1000.0 / r)),
    };
    let display_latency_s = within("display-latency-ms", latency_ms, 0.0, 9_999.0)? / 1000.0;
    if let Some(dir) = &args.headless {
        let (site, display) =
            (crate::site(args.landmarks.as_deref())?, DisplayConfig::new(args.display));
        let (width_px, height_px) = args.size;
        let start_s = within("start-s", args.start_s, 0.0, f64::MAX)?;
        let (log, tracker, rate_hz) = (&args.log, config, rate.unwrap_or(60.0));
        let job = LogFrames {
            log,
            dir,
            tracker,
            mode,
            site: &site,
            display: &display,
            width_px,
            height_px,
            rate_hz,
            start_s,
            max_frames: args.max_frames,
        };
        let s = write_log_frames(&job, &mut bad_lines(), &mut Bar::bytes())?;
        let (frames, truth, bad, on) = (s.frames, s.with_truth, s.bad_lines, &s.adapter);
        eprintln!(
            "{}: {frames} frames ({truth} with the truth's world) into {} on {on}; {bad} bad lines",
            log.display(),
            dir.display()
        );
        return Ok(());
    }
    let started = std::time::Instant::now();
    let mut out = replay::open_output(args.out.as_deref())
        .with_context(|| format!("--out {:?}", args.out))?;
    let options = ReplayOptions { frame_rate_hz: rate, display_latency_s };
    let out = out.as_mut().map(|w| w as &mut dyn std::io::Write);
    let summary = replay::replay(
        &args.log,
        config.clone(),
        mode,
        &options,
        out,
        &mut bad_lines(),
        &mut Bar::bytes(),
    )?;
    let report =
        ReplayReport::new(&args.log, &config, mode, &summary, started.elapsed().as_secs_f64());
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    eprintln!("{report}");
    Ok(())
}

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(help = "The session log, with truth (`.gz` for gzip)")]
    log: PathBuf,
    #[arg(long, help = "A calibration profile (TOML)")]
    calibration: Option<PathBuf>,
    #[arg(long, help = "The landmarks (default: the bundled HRL Bldg. 254 site)")]
    landmarks: Option<PathBuf>,
    #[arg(long, default_value_t = 60.0, help = "Display frames per second")]
    frame_rate: f64,
    #[arg(long, help = "From rendering to display, ms (default: one frame)")]
    display_latency_ms: Option<f64>,
    #[arg(long, default_value_t = 40.0, help = "The display's horizontal field of view, degrees")]
    hfov_deg: f64,
    #[arg(long, default_value_t = 2.0, help = "Not scored (but plotted): the first seconds, s")]
    warmup_s: f64,
    #[arg(long, help = "Print the results as JSON (schema in docs/contracts.md)")]
    json: bool,
    #[arg(long, help = "Write the plots (PNG) into this folder")]
    plots: Option<PathBuf>,
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let site = crate::site(args.landmarks.as_deref())?;
    let rate_hz = within("frame-rate", args.frame_rate, 1e-3, 1000.0)?;
    let latency_ms = within(
        "display-latency-ms",
        args.display_latency_ms.unwrap_or(1000.0 / rate_hz),
        0.0,
        9_999.0,
    )?;
    let hfov_rad = within("hfov-deg", args.hfov_deg, 1.0, 179.0)?.to_radians();
    let camera = Camera { width_px: 1280, height_px: 720, hfov_rad };
    let warmup_s = within("warmup-s", args.warmup_s, 0.0, f64::MAX)?;
    let model = FrameModel { rate_hz, display_latency_s: latency_ms / 1000.0, camera, warmup_s };
    let profile = crate::load_profile(args.calibration.as_deref())?.unwrap_or_default();
    let config = TrackerConfig { profile, ..TrackerConfig::default() };
    let runs = eval::runs();
    let setup = eval::EvalSetup {
        runs: &runs,
        config: &config,
        site: Some(&site),
        model: &model,
        collect_calibration: args.plots.is_some(),
    };
    let evaluation = eval::evaluate(&args.log, &setup, &mut bad_lines(), &mut Bar::bytes())?;
    let report = EvalReport::new(&args.log, &model, &evaluation);
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{report}");
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
        eval::figures::write(dir, &evaluation, &site)?
            .iter()
            .for_each(|p| eprintln!("{}", p.display()));
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct CalibrateArgs {
    #[arg(help = "The calibration log (`.gz` for gzip)")]
    log: PathBuf,
    #[arg(long, help = "The landmarks the sightings name (default: the bundled HRL site)")]
    landmarks: Option<PathBuf>,
    #[arg(long, help = "The profile to write (TOML)")]
    out: PathBuf,
    /// Gyro scale per axis, a datasheet value: X,Y,Z (default 1,1,1).
    #[arg(long, value_delimiter = ',', num_args = 3, allow_negative_numbers = true)]
    gyro_scale: Option<Vec<f64>>,
    #[arg(long, allow_negative_numbers = true, help = "This declination, not WMM's, degrees east")]
    declination_deg: Option<f64>,
    #[arg(long, help = "The latency curve as CSV (default: `<out>.latency.csv`)")]
    curve_csv: Option<PathBuf>,
    #[arg(long, help = "The latency curve as PNG, as the paper's Figure 7 (`<out>.latency.png`)")]
    curve_png: Option<PathBuf>,
}

pub fn calibrate(args: &CalibrateArgs) -> Result<()> {
    let site = crate::site(args.landmarks.as_deref())?;
    let mut options = calib::Options::default();
    for (slot, &x) in options.gyro_scale.iter_mut().zip(args.gyro_scale.iter().flatten()) {
        *slot = within("gyro-scale", x, 1e-6, 1e6)?;
    }
    if let Some(d) = args.declination_deg {
        options.declination_deg = Some(within("declination-deg", d, -180.0, 180.0)?);
    }
    let curves = (args.curve_csv.as_deref(), args.curve_png.as_deref());
    let done = calibrate_log(
        &args.log,
        &site,
        &options,
        &args.out,
        curves,
        &mut bad_lines(),
        &mut Bar::bytes(),
    )?;
    // A closed pipe (`| head`) ends the report quietly.
    let _ = std::io::Write::write_all(&mut std::io::stdout().lock(), done.to_string().as_bytes());
    Ok(())
}
