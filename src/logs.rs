//! The commands over a session log: `replay`, `eval`, `calibrate`.

use std::path::PathBuf;

use anyhow::{Context as _, Result, bail};
use sightline_calib::eval::{self, EvalReport, EvalSetup, FrameModel};
use sightline_calib::{self as calib, calibrate_log};
use sightline_core::attitude::TiltConvention;
use sightline_core::camera::Camera;
use sightline_core::profile::Profile;
use sightline_tracker::replay::{self, ReplayOptions, ReplayReport};
use sightline_tracker::{PaperGains, TrackerConfig, robust::RobustParams};
use sightline_viewer::display::{DisplayConfig, DisplayKind};
use sightline_viewer::frames::{LogFrames, write_log_frames};

use crate::{Terminal, TrackArgs, choice, parse_size, within, within_below, within_range};

#[derive(clap::Args)]
pub struct ReplayArgs {
    #[arg(help = "The session log (`.gz` for gzip) or a MAVLink telemetry log (`.tlog`)")]
    log: PathBuf,
    #[arg(long, help = "Truth and events from this log (for a .tlog that has none)")]
    truth: Option<PathBuf>,
    #[command(flatten)]
    track: TrackArgs,
    #[arg(long = "robust", value_name = "NAME=VALUE", help = "A robust-filter parameter")]
    robust: Vec<String>,
    /// Override the compass latency, ms (0: no latency compensation).
    #[arg(long, value_parser = within_below(&sightline_core::profile::Latency::RANGE_MS))]
    compass_latency_ms: Option<f64>,
    /// Override the declination, degrees east (default: the profile's, else WMM at the
    /// first GPS fix, else 0).
    #[arg(long, allow_negative_numbers = true, value_parser = within(-180.0, 180.0))]
    declination_deg: Option<f64>,
    /// Rows at display frames of this rate, Hz, instead of at every gyro sample.
    #[arg(long, value_parser = within(1e-3, 1e4))]
    frame_rate: Option<f64>,
    /// With --frame-rate: from rendering to display, ms (default: one frame).
    #[arg(long, requires = "frame_rate", value_parser = within_range(&sightline_sensors::drive::DISPLAY_LATENCY_RANGE_MS))]
    display_latency_ms: Option<f64>,
    #[arg(long, help = "The CSV to write (`-`: standard output); none: only the summary")]
    out: Option<PathBuf>,
    #[arg(long, help = "Print the summary as JSON on standard output")]
    json: bool,
    /// Render the view into this folder as PNGs at the display rate (default 60 Hz): the
    /// labels with the tracked pose over the world drawn with the log's truth.
    #[arg(long, alias = "frames")]
    headless: Option<PathBuf>,
    /// Render the same view into this video instead of (or beside) --headless's PNGs
    /// (VP8 in Matroska; the `camera` feature).
    #[arg(long)]
    video: Option<PathBuf>,
    #[arg(long, help = "With --headless: the landmarks (default: the bundled HRL site)")]
    landmarks: Option<PathBuf>,
    #[arg(long, value_parser = choice::<DisplayKind>(), default_value_t = DisplayKind::Monitor)]
    display: DisplayKind,
    #[arg(long, default_value = "1280x720", value_parser = parse_size, help = "Image size, WxH")]
    size: (u32, u32),
    /// With --headless: start this far into the log, s.
    #[arg(long, default_value_t = 0.0, value_parser = within(0.0, f64::MAX))]
    start_s: f64,
    #[arg(long, default_value_t = 600, help = "With --headless: at most this many frames")]
    max_frames: u64,
}

/// The tracker `replay` runs: the profile with the overrides.
fn tracker(args: &ReplayArgs) -> Result<TrackerConfig> {
    let mut config = args.track.tracker(args.track.profile()?.unwrap_or_default());
    if let Some(ms) = args.compass_latency_ms {
        config.profile.latency.compass_ms = ms;
    }
    if let Some(deg) = args.declination_deg {
        config = config.with_declination_deg(deg);
    }
    config.robust = RobustParams::default().with_overrides(&args.robust).context("--robust")?;
    Ok(config)
}

pub fn replay(args: &ReplayArgs) -> Result<()> {
    let (config, mode, log) = (tracker(args)?, args.track.mode, args.log.as_path());
    let rate = args.frame_rate;
    // By default a frame's period, within what may be asked.
    let latency_ms = args
        .display_latency_ms
        .unwrap_or(rate.map_or(0.0, sightline_sensors::drive::default_display_latency_ms));
    if args.headless.is_some() || args.video.is_some() {
        let (site, mut display) =
            (crate::site_with(args.landmarks.as_deref(), None)?, DisplayConfig::new(args.display));
        display.hfov_deg = config.profile.display.hfov_deg.unwrap_or(display.hfov_deg);
        let dir = args.headless.as_deref();
        let job = from_flags!(args => LogFrames { start_s, max_frames; log, dir, tracker: config, mode,
            site: &site, display: &display, width_px: args.size.0, height_px: args.size.1,
            rate_hz: rate.unwrap_or(60.0) });
        let mut video = args
            .video
            .as_ref()
            .map(|v| {
                crate::camera::video_maker(&format!("--video {}", v.display())).map(|m| (v, m))
            })
            .transpose()?
            .map(|(v, m)| sightline_viewer::ui::VideoRecording::new(v.clone(), m));
        let summary = write_log_frames(&job, video.as_mut(), &mut Terminal::new(Terminal::LOG));
        if let Some(v) = video.as_mut() {
            eprintln!("sightline: video {}", v.finish());
        }
        let summary = summary?;
        eprintln!("{summary}");
        if summary.frames == 0 && args.start_s > 0.0 {
            eprintln!("sightline: no frame: --start-s {} s is past the log's end", args.start_s);
        }
        return Ok(());
    }
    let started = std::time::Instant::now();
    let mut out = replay::open_output(args.out.as_deref())
        .with_context(|| format!("--out {:?}", args.out))?;
    let truth = args.truth.as_deref();
    let options =
        ReplayOptions { frame_rate_hz: rate, display_latency_s: latency_ms / 1000.0, truth };
    let out = out.as_mut().map(|w| w as &mut dyn std::io::Write);
    let watch = &mut Terminal::new(Terminal::LOG);
    let summary = replay::replay(log, config.clone(), mode, &options, out, watch)?;
    let report = ReplayReport::new(log, &config, mode, &summary, started.elapsed().as_secs_f64());
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    eprintln!("{report}");
    Ok(())
}

#[derive(clap::Args)]
pub struct EvalArgs {
    #[arg(help = "The session log, with truth (`.gz` for gzip), or a MAVLink `.tlog`")]
    log: PathBuf,
    #[arg(long, help = "Truth and events from this log (for a .tlog that has none)")]
    truth: Option<PathBuf>,
    #[arg(long, help = "A calibration profile (TOML)")]
    calibration: Option<PathBuf>,
    #[arg(long, help = "The landmarks (default: the bundled HRL Bldg. 254 site)")]
    landmarks: Option<PathBuf>,
    /// Display frames per second.
    #[arg(long, default_value_t = 60.0, value_parser = within(1e-3, 1000.0))]
    frame_rate: f64,
    /// From rendering to display, ms (default: one frame).
    #[arg(long, value_parser = within_range(&sightline_sensors::drive::DISPLAY_LATENCY_RANGE_MS))]
    display_latency_ms: Option<f64>,
    /// The field of view the labels are drawn with, degrees (default: the profile's
    /// `[display] hfov_deg`, else 40); the display seen through is the log's rig's where
    /// its header gives one, else this.
    #[arg(long, value_parser = within_range(&sightline_core::profile::DisplayCal::HFOV_RANGE_DEG))]
    hfov_deg: Option<f64>,
    /// Not scored (but plotted): the first this many seconds of estimates, s.
    #[arg(long, default_value_t = 2.0, value_parser = within(0.0, f64::MAX))]
    warmup_s: f64,
    #[arg(long, help = "Print the results as JSON (schema in docs/contracts.md)")]
    json: bool,
    #[arg(long, help = "Write the plots (PNG) into this folder")]
    plots: Option<PathBuf>,
    /// How the compass reports its tilt (default: the profile's, else the paper's).
    #[arg(long, value_parser = choice::<TiltConvention>())]
    compass_convention: Option<TiltConvention>,
    #[arg(long = "robust", value_name = "NAME=VALUE", help = "A robust-filter parameter")]
    robust: Vec<String>,
    /// The paper filter's compass gain g_c.
    #[arg(long, default_value_t = PaperGains::default().compass, value_parser = within(0.0, 1.0))]
    gain_compass: f64,
    /// The paper filter's gyro gain g_g.
    #[arg(long, default_value_t = PaperGains::default().gyro, value_parser = within(0.0, 1.0))]
    gain_gyro: f64,
    /// Write every scored (frame, landmark) pair's error and 95 % bound here (CSV:
    /// mode,filter,t_s,range_m,error_deg,bound_deg)
    #[arg(long, value_name = "FILE")]
    bound_csv: Option<PathBuf>,
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let site = crate::site(args.landmarks.as_deref())?;
    let (rate_hz, warmup_s) = (args.frame_rate, args.warmup_s);
    // By default a frame's period, within what may be asked.
    let display_latency_s = args
        .display_latency_ms
        .unwrap_or_else(|| sightline_sensors::drive::default_display_latency_ms(rate_hz))
        / 1000.0;
    let mut profile =
        args.calibration.as_deref().map(Profile::load).transpose()?.unwrap_or_default();
    let hfov_deg = args.hfov_deg.or(profile.display.hfov_deg).unwrap_or(40.0);
    let camera = Camera { width_px: 1280, height_px: 720, hfov_rad: hfov_deg.to_radians() };
    let model = FrameModel { rate_hz, display_latency_s, camera, warmup_s };
    profile.compass.convention = args.compass_convention.unwrap_or(profile.compass.convention);
    let robust = RobustParams::default().with_overrides(&args.robust).context("--robust")?;
    let gains = PaperGains { compass: args.gain_compass, gyro: args.gain_gyro };
    let (config, runs) =
        (TrackerConfig { profile, robust, gains, ..TrackerConfig::default() }, eval::runs());
    let setup = EvalSetup {
        runs: &runs,
        config: &config,
        site: Some(&site),
        model: &model,
        collect_calibration: args.plots.is_some(),
        truth: args.truth.as_deref(),
        keep_bound_pairs: args.bound_csv.is_some(),
    };
    let evaluation = eval::evaluate(&args.log, &setup, &mut Terminal::new(Terminal::LOG))?;
    if evaluation.runs.iter().all(|r| r.registration.is_none() && r.broad.is_none()) {
        eprintln!(
            "sightline: {}: no frame was scored (no truth, or none after --warmup-s {} s)",
            args.log.display(),
            warmup_s
        );
    }
    if let Some(path) = &args.bound_csv {
        write_bound_csv(path, &evaluation).with_context(|| path.display().to_string())?;
    }
    let report = EvalReport::new(&args.log, &model, &evaluation);
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{report}");
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
        for path in eval::figures::write(dir, &evaluation, &site)? {
            eprintln!("{}", path.display());
        }
    }
    Ok(())
}

/// `eval --bound-csv`: every run's scored pairs.
fn write_bound_csv(path: &std::path::Path, evaluation: &eval::Evaluation) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "mode,filter,t_s,range_m,error_deg,bound_deg")?;
    for r in &evaluation.runs {
        for p in &r.bound_pairs {
            writeln!(
                out,
                "{},{},{:.4},{:.1},{:.5},{:.5}",
                r.mode.name(),
                r.filter.name(),
                p.t_s,
                p.range_m,
                p.error_deg,
                p.bound_deg
            )?;
        }
    }
    out.flush()
}

#[derive(clap::Args)]
pub struct CalibrateArgs {
    #[arg(help = "The calibration log (`.gz` for gzip)")]
    log: PathBuf,
    #[arg(long, help = "Truth and events (still, turntable, sighting) from this log too")]
    truth: Option<PathBuf>,
    #[arg(long, help = "The landmarks the sightings name (default: the bundled HRL site)")]
    landmarks: Option<PathBuf>,
    #[arg(long, help = "The profile to write (TOML)")]
    out: PathBuf,
    /// Gyro scale per axis, a datasheet value: X,Y,Z (default 1,1,1).
    #[arg(long, value_delimiter = ',', num_args = 3, allow_negative_numbers = true)]
    #[arg(value_parser = within(1e-6, 1e6))]
    gyro_scale: Option<Vec<f64>>,
    /// Use this declination instead of WMM's, degrees east.
    #[arg(long, allow_negative_numbers = true, value_parser = within(-180.0, 180.0))]
    declination_deg: Option<f64>,
    #[arg(long, help = "The latency curve as CSV (default: `<out>.latency.csv`)")]
    curve_csv: Option<PathBuf>,
    #[arg(long, help = "The latency curve as PNG, as the paper's Figure 7 (`<out>.latency.png`)")]
    curve_png: Option<PathBuf>,
    /// How the compass reports its tilt (written into the profile).
    #[arg(long, value_parser = choice::<TiltConvention>(), default_value_t = TiltConvention::Paper)]
    compass_convention: TiltConvention,
    #[arg(long, help = "Print what was found as JSON (schema in docs/contracts.md)")]
    json: bool,
    /// The field of view the display had when pixel sightings were clicked, degrees:
    /// where the alignment's fit starts, and what it holds where it cannot fit it.
    #[arg(long, default_value_t = 40.0, value_parser = within_range(&sightline_core::profile::DisplayCal::HFOV_RANGE_DEG))]
    hfov_deg: f64,
    /// A camera's video beside the log (file:VIDEO): its latency, `[latency] camera_ms`,
    /// from its image motion against the gyros. Needs the `camera` feature.
    #[arg(long, value_name = "file:VIDEO")]
    camera: Option<sightline_sensors::video::CameraSpec>,
    /// The session time of the video's first frame, s (default: the log's
    /// `camera-start` event).
    #[arg(long, allow_negative_numbers = true, value_parser = within(-1e9, 1e9))]
    camera_offset_s: Option<f64>,
}

pub fn calibrate(args: &CalibrateArgs) -> Result<()> {
    let site = crate::site(args.landmarks.as_deref())?;
    let (declination_deg, convention) = (args.declination_deg, args.compass_convention);
    let hfov_deg = args.hfov_deg;
    let mut options =
        calib::Options { declination_deg, convention, hfov_deg, ..Default::default() };
    if let Some(scale) = &args.gyro_scale {
        let Ok(xyz) = scale[..].try_into() else { bail!("--gyro-scale {scale:?}: three numbers") };
        options.gyro_scale = xyz;
    }
    if let Some(spec) = &args.camera {
        options.camera =
            Some(crate::camera::calibration_input(spec, &args.log, args.camera_offset_s)?);
    }
    let curves = (args.curve_csv.as_deref(), args.curve_png.as_deref());
    let done = calibrate_log(
        (&args.log, args.truth.as_deref()),
        &site,
        &options,
        &args.out,
        curves,
        &mut Terminal::new(Terminal::LOG),
    )?;
    let text =
        if args.json { serde_json::to_string(&done.summary)? + "\n" } else { done.to_string() };
    // A closed pipe (`| head`) ends the report quietly.
    let _ = std::io::Write::write_all(&mut std::io::stdout().lock(), text.as_bytes());
    Ok(())
}
