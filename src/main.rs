//! The `sightline` command line (DESIGN.md, "Command line").

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};

mod cli_view;

use sightline_core::attitude::EulerZyx;
use sightline_core::camera::{Camera, View};
use sightline_core::fusion::replay::ReplayOptions;
use sightline_core::fusion::{
    self, DeclinationSource, FilterKind, Mode, PaperGains, TrackerConfig,
};
use sightline_core::geo::{CalendarDate, Geodetic};
use sightline_core::landmarks::{self, LandmarkSet};
use sightline_core::params::Choice;
use sightline_core::profile::Profile;
use sightline_core::sensors::decode::{self, StreamKind};
use sightline_core::sensors::log::LogError;
use sightline_core::sensors::serial::{DeviceConfig, DeviceStatus};
use sightline_core::sensors::simulate::{RigParams, Scenario};
use sightline_render::headless::{self, RendererKind};
use sightline_render::overlay::{FrameStyle, HudText};
use sightline_render::scene::BackgroundKind;

#[derive(Parser)]
#[command(
    name = "sightline",
    version,
    about = "A motion-stabilized outdoor AR viewer (Azuma et al. 1999)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// The viewer (what `sightline` alone runs): the labels over the world, stable as
    /// the head moves, with the panel (Tab), the modes (1, 2, 3) and live calibration.
    View(Box<cli_view::ViewArgs>),
    /// Render one frame headless: a PNG and, if asked, the labels as JSON.
    Render(RenderArgs),
    /// Decoded records of a raw NMEA/TCM2 capture or a session log, as JSON lines.
    Decode(DecodeArgs),
    /// Serial devices to a session log.
    Record(RecordArgs),
    /// A simulated rig at a site to a session log with truth.
    Simulate(SimulateArgs),
    /// A calibration profile from a log's still periods, turntable steps, sightings and
    /// motion, with a readable report.
    Calibrate(CalibrateArgs),
    /// Registration error per mode and filter against the log's truth, with plots.
    Eval(EvalArgs),
    /// The tracker over a session log as fast as it can: the estimate as CSV, and its
    /// error against the log's truth.
    Replay(ReplayArgs),
}

#[derive(clap::Args)]
struct CalibrateArgs {
    /// The calibration log (`.gz` for gzip).
    log: PathBuf,
    /// The landmarks the sightings name (default: the bundled HRL Bldg. 254 site).
    #[arg(long)]
    landmarks: Option<PathBuf>,
    /// The profile to write (TOML).
    #[arg(long)]
    out: PathBuf,
    /// Gyro scale per axis, a datasheet value: X,Y,Z (default 1,1,1).
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 3,
        allow_negative_numbers = true
    )]
    gyro_scale: Option<Vec<f64>>,
    /// Use this declination instead of WMM's, degrees east.
    #[arg(long, allow_negative_numbers = true)]
    declination_deg: Option<f64>,
    /// The latency curve as CSV (default: beside the profile, `<out>.latency.csv`).
    #[arg(long)]
    curve_csv: Option<PathBuf>,
    /// The latency curve as PNG, as the paper's Figure 7 (default: `<out>.latency.png`).
    #[arg(long)]
    curve_png: Option<PathBuf>,
}

fn calibrate(args: &CalibrateArgs) -> Result<()> {
    let site = load_landmarks(args.landmarks.as_deref())?;
    let mut options = sightline_core::calib::Options::default();
    if let Some(s) = &args.gyro_scale {
        if s.len() != 3 || s.iter().any(|x| !(x.is_finite() && *x > 0.0)) {
            bail!("--gyro-scale {s:?}: three positive numbers X,Y,Z");
        }
        options.gyro_scale = [s[0], s[1], s[2]];
    }
    if let Some(d) = args.declination_deg {
        if !(d.is_finite() && d.abs() <= 180.0) {
            bail!("--declination-deg {d}: must lie in ±180");
        }
        options.declination_deg = Some(d);
    }
    let mut shown = 0u32;
    let collected = sightline_core::calib::Collected::from_log(&args.log, &mut |e| {
        shown += 1;
        if shown <= 20 {
            eprintln!("{e}");
        }
    })?;
    let (profile, report) = sightline_core::calib::calibrate(&collected, Some(&site), &options);
    profile.save(&args.out)?;
    // A closed pipe (`| head`) ends the report quietly.
    let mut stdout = std::io::stdout().lock();
    let _ = write!(stdout, "{report}");
    let _ = writeln!(stdout, "  profile written to {}", args.out.display());
    if let Some(l) = &report.latency {
        let with_ext = |ext: &str| {
            let mut name = args.out.clone().into_os_string();
            name.push(ext);
            PathBuf::from(name)
        };
        let csv = args
            .curve_csv
            .clone()
            .unwrap_or_else(|| with_ext(".latency.csv"));
        std::fs::write(&csv, sightline_core::calib::latency::curve_csv(&l.curve))
            .with_context(|| csv.display().to_string())?;
        let png = args
            .curve_png
            .clone()
            .unwrap_or_else(|| with_ext(".latency.png"));
        write_latency_png(&png, l)?;
        let _ = writeln!(
            stdout,
            "  latency curve: {} and {}",
            csv.display(),
            png.display()
        );
    }
    Ok(())
}

/// The latency curve as a PNG, as the paper's Figure 7.
fn write_latency_png(
    path: &Path,
    l: &sightline_core::calib::latency::LatencyEstimate,
) -> Result<()> {
    let curve: Vec<(f64, f64)> = l.curve.iter().map(|(s, c)| (s * 1000.0, *c)).collect();
    let chart = sightline_core::plot::Chart {
        title: "Compass latency against the gyros (Azuma et al. 1999, Figure 7)",
        x_label: "shift of the gyro heading, ms",
        y_label: "mean squared difference, deg²",
        lines: vec![sightline_core::plot::Line {
            label: "compass vs gyro heading",
            points: &curve,
            color: (30, 90, 200),
            dots: false,
        }],
        marker: Some((
            l.latency_s * 1000.0,
            format!("minimum {:.1} ms", l.latency_s * 1000.0),
        )),
    };
    sightline_core::plot::write_png(path, &chart, 900, 560).map_err(anyhow::Error::msg)
}

#[derive(clap::Args)]
struct EvalArgs {
    /// The session log, with truth (`.gz` for gzip).
    log: PathBuf,
    /// A calibration profile (TOML).
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// The landmarks (default: the bundled HRL Bldg. 254 site).
    #[arg(long)]
    landmarks: Option<PathBuf>,
    /// Display frames per second.
    #[arg(long, default_value_t = 60.0)]
    frame_rate: f64,
    /// From rendering to display, ms (default: one frame).
    #[arg(long)]
    display_latency_ms: Option<f64>,
    /// The display's horizontal field of view, degrees (which landmarks are in view).
    #[arg(long, default_value_t = 40.0)]
    hfov_deg: f64,
    /// Frames in the first this many seconds after the tracker's first estimate are
    /// plotted but not scored (the filter's start-up).
    #[arg(long, default_value_t = 2.0)]
    warmup_s: f64,
    /// Print the results as JSON (schema in docs/contracts.md).
    #[arg(long)]
    json: bool,
    /// Write the plots (PNG) into this folder.
    #[arg(long)]
    plots: Option<PathBuf>,
}

fn eval(args: &EvalArgs) -> Result<()> {
    use sightline_core::eval::{FrameModel, runs};
    let site = load_landmarks(args.landmarks.as_deref())?;
    let profile = match &args.calibration {
        Some(p) => Profile::load(p)?,
        None => Profile::uncalibrated(),
    };
    if !(args.frame_rate.is_finite() && args.frame_rate > 0.0 && args.frame_rate <= 1000.0) {
        bail!("--frame-rate {}: must lie in (0, 1000]", args.frame_rate);
    }
    if !(args.hfov_deg > 1.0 && args.hfov_deg < 179.0) {
        bail!("--hfov-deg {}: must lie in (1, 179)", args.hfov_deg);
    }
    let latency_ms = args.display_latency_ms.unwrap_or(1000.0 / args.frame_rate);
    if !(latency_ms.is_finite() && (0.0..10_000.0).contains(&latency_ms)) {
        bail!("--display-latency-ms {latency_ms}: must lie in [0, 10000)");
    }
    let frames = FrameModel {
        rate_hz: args.frame_rate,
        display_latency_s: latency_ms / 1000.0,
        camera: sightline_core::camera::Camera {
            width_px: 1280,
            height_px: 720,
            hfov_rad: args.hfov_deg.to_radians(),
        },
        warmup_s: args.warmup_s,
    };
    if !(args.warmup_s.is_finite() && args.warmup_s >= 0.0) {
        bail!("--warmup-s {}: must be 0 or more", args.warmup_s);
    }
    let mut bad = 0u64;
    let mut results = Vec::new();
    for (mode, filter) in runs() {
        let config = TrackerConfig {
            filter,
            profile: profile.clone(),
            ..TrackerConfig::default()
        };
        let first = results.is_empty();
        let r =
            sightline_core::eval::run(&args.log, config, mode, Some(&site), &frames, &mut |e| {
                if first {
                    bad += 1;
                    if bad <= 20 {
                        eprintln!("{e}");
                    }
                }
            })?;
        results.push(r);
    }
    if args.json {
        let json = serde_json::json!({
            "log": args.log.display().to_string(),
            "frame_rate_hz": args.frame_rate,
            "display_latency_ms": latency_ms,
            "hfov_deg": args.hfov_deg,
            "warmup_s": args.warmup_s,
            "bad_lines": bad,
            "runs": results,
        });
        println!("{json}");
    } else {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(
            out,
            "{}: registration error at {} Hz frames seen {latency_ms:.1} ms after rendering",
            args.log.display(),
            args.frame_rate
        );
        let _ = writeln!(
            out,
            "{:<11} {:<7} {:>8} {:>7} {:>7} {:>7} {:>7} {:>8} | BROAD total / heading / inclination RMSE",
            "mode", "filter", "typical", "p95", "p99", "peak", "RMS", "frames"
        );
        for r in &results {
            let reg = r.registration.map_or_else(
                || {
                    format!(
                        "{:>8} {:>7} {:>7} {:>7} {:>7} {:>8}",
                        "-", "-", "-", "-", "-", 0
                    )
                },
                |s| {
                    format!(
                        "{:>7.3}° {:>6.3}° {:>6.3}° {:>6.3}° {:>6.3}° {:>8}",
                        s.typical_deg, s.p95_deg, s.p99_deg, s.peak_deg, s.rms_deg, s.frames
                    )
                },
            );
            let broad = r.broad.map_or_else(
                || "-".to_owned(),
                |b| {
                    format!(
                        "{:.2}° / {:.2}° / {:.2}°",
                        b.total_deg, b.heading_deg, b.inclination_deg
                    )
                },
            );
            let filter = if r.mode == Mode::Stabilized {
                r.filter.name()
            } else {
                "-"
            };
            let _ = writeln!(out, "{:<11} {:<7} {reg} | {broad}", r.mode.name(), filter);
        }
    }
    if let Some(dir) = &args.plots {
        std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
        let written = eval_plots(dir, &args.log, &results, &site)?;
        for w in written {
            eprintln!("{}", w.display());
        }
    }
    Ok(())
}

/// The evaluation's plots: Figures 9–11 (heading and roll, fused against the compass),
/// registration error over time per mode, and, where the log supports them, the latency
/// curve (Figure 7) and the compass map with the sightings.
fn eval_plots(
    dir: &Path,
    log: &Path,
    results: &[sightline_core::eval::RunResult],
    site: &LandmarkSet,
) -> Result<Vec<PathBuf>> {
    use sightline_core::plot::{Chart, Line, write_png};
    let mut written = Vec::new();
    let find = |mode: Mode, filter: FilterKind| {
        results
            .iter()
            .find(|r| r.mode == mode && (mode != Mode::Stabilized || r.filter == filter))
    };
    let (Some(raw), Some(fused)) = (
        find(Mode::Raw, FilterKind::Paper),
        find(Mode::Stabilized, FilterKind::Paper),
    ) else {
        return Ok(written);
    };
    // At most the first 60 s: the paper's figures show seconds, not hours.
    let t0 = fused.frames.first().map_or(0.0, |f| f.t_s);
    let span = |r: &sightline_core::eval::RunResult,
                f: &dyn Fn(&sightline_core::eval::FrameRecord) -> f64|
     -> Vec<(f64, f64)> {
        r.frames
            .iter()
            .take_while(|x| x.t_s - t0 <= 60.0)
            .map(|x| (x.t_s, f(x)))
            .collect()
    };
    let unwrap = |mut v: Vec<(f64, f64)>| {
        for k in 1..v.len() {
            let d = (v[k].1 - v[k - 1].1 + 180.0).rem_euclid(360.0) - 180.0;
            v[k].1 = v[k - 1].1 + d;
        }
        v
    };
    for (name, title, truth, shown) in [
        (
            "heading.png",
            "Heading: fused (paper filter) against the raw compass (Figures 10–11)",
            (|x: &sightline_core::eval::FrameRecord| x.true_heading_deg)
                as fn(&sightline_core::eval::FrameRecord) -> f64,
            (|x: &sightline_core::eval::FrameRecord| x.heading_deg)
                as fn(&sightline_core::eval::FrameRecord) -> f64,
        ),
        (
            "roll.png",
            "Roll: fused (paper filter) against the raw compass (Figure 9)",
            |x| x.true_roll_deg,
            |x| x.roll_deg,
        ),
    ] {
        let (tr, cr, fr) = (
            unwrap(span(fused, &truth)),
            unwrap(span(raw, &shown)),
            unwrap(span(fused, &shown)),
        );
        let path = dir.join(name);
        write_png(
            &path,
            &Chart {
                title,
                x_label: "time, s",
                y_label: "degrees",
                lines: vec![
                    Line {
                        label: "truth",
                        points: &tr,
                        color: (40, 40, 40),
                        dots: false,
                    },
                    Line {
                        label: "raw compass (as displayed)",
                        points: &cr,
                        color: (220, 60, 40),
                        dots: false,
                    },
                    Line {
                        label: "fused, predicted to display",
                        points: &fr,
                        color: (30, 90, 200),
                        dots: false,
                    },
                ],
                marker: None,
            },
            1000,
            560,
        )
        .map_err(anyhow::Error::msg)?;
        written.push(path);
    }
    let series: Vec<(String, Vec<(f64, f64)>)> = results
        .iter()
        .map(|r| {
            let label = if r.mode == Mode::Stabilized {
                format!("stabilized ({})", r.filter.name())
            } else {
                r.mode.name().to_owned()
            };
            (
                label,
                r.frames
                    .iter()
                    .filter(|f| f.median_error_deg.is_finite())
                    .map(|f| (f.t_s, f.median_error_deg))
                    .collect(),
            )
        })
        .collect();
    if series.iter().any(|s| !s.1.is_empty()) {
        let colors = [
            (220, 60, 40),
            (230, 150, 20),
            (30, 90, 200),
            (40, 160, 80),
            (140, 60, 170),
        ];
        let lines = series
            .iter()
            .zip(colors)
            .map(|((l, p), c)| Line {
                label: l,
                points: p,
                color: c,
                dots: false,
            })
            .collect();
        let path = dir.join("registration.png");
        write_png(
            &path,
            &Chart {
                title: "Registration error per frame (median over landmarks in view)",
                x_label: "time, s",
                y_label: "degrees",
                lines,
                marker: None,
            },
            1000,
            560,
        )
        .map_err(anyhow::Error::msg)?;
        written.push(path);
    }
    // What calibration can say about this log.
    let collected = sightline_core::calib::Collected::from_log(log, &mut |_| {})?;
    let (_, report) = sightline_core::calib::calibrate(
        &collected,
        Some(site),
        &sightline_core::calib::Options::default(),
    );
    if let Some(l) = &report.latency {
        let path = dir.join("latency.png");
        write_latency_png(&path, l)?;
        written.push(path);
    }
    if let Some(m) = &report.map {
        let map: Vec<(f64, f64)> = m
            .map
            .correction_deg
            .iter()
            .enumerate()
            .map(|(k, c)| (k as f64 * m.map.step_deg, *c))
            .collect();
        let sightings: Vec<(f64, f64)> = m
            .sightings
            .iter()
            .map(|s| {
                (
                    s.measured_rad.to_degrees().rem_euclid(360.0),
                    (s.true_bearing_rad - s.measured_rad + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        .to_degrees()
                        - 180.0,
                )
            })
            .collect();
        let path = dir.join("compass-map.png");
        write_png(
            &path,
            &Chart {
                title: "Compass map: correction against measured heading, with the sightings",
                x_label: "measured heading (after declination), degrees",
                y_label: "true − measured, degrees",
                lines: vec![
                    Line {
                        label: "map",
                        points: &map,
                        color: (30, 90, 200),
                        dots: false,
                    },
                    Line {
                        label: "sightings",
                        points: &sightings,
                        color: (220, 60, 40),
                        dots: true,
                    },
                ],
                marker: None,
            },
            1000,
            560,
        )
        .map_err(anyhow::Error::msg)?;
        written.push(path);
    }
    Ok(written)
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// The session log (`.gz` for gzip).
    log: PathBuf,
    /// A calibration profile (TOML), as `sightline calibrate` writes.
    #[arg(long)]
    calibration: Option<PathBuf>,
    /// Which estimate to write.
    #[arg(long, value_parser = crate::choice::<Mode>(), default_value_t = Mode::Stabilized)]
    mode: Mode,
    /// The stabilized engine.
    #[arg(long, value_parser = crate::choice::<FilterKind>(), default_value_t = FilterKind::Robust)]
    filter: FilterKind,
    /// The paper filter's compass gain g_c.
    #[arg(long, default_value_t = PaperGains::default().compass)]
    gain_compass: f64,
    /// The paper filter's gyro gain g_g.
    #[arg(long, default_value_t = PaperGains::default().gyro)]
    gain_gyro: f64,
    /// Override a robust-filter parameter, NAME=VALUE (repeatable).
    #[arg(long = "robust", value_name = "NAME=VALUE")]
    robust: Vec<String>,
    /// Override the compass latency, ms (0: compare words against the present, i.e.
    /// no latency compensation).
    #[arg(long)]
    compass_latency_ms: Option<f64>,
    /// Override the declination, degrees east (default: the profile's, else WMM at the
    /// first GPS fix, else 0).
    #[arg(long, allow_negative_numbers = true)]
    declination_deg: Option<f64>,
    /// Rows at display frames of this rate instead of at every gyro sample, Hz.
    #[arg(long)]
    frame_rate: Option<f64>,
    /// With --frame-rate: from rendering to display, ms (default: one frame).
    #[arg(long)]
    display_latency_ms: Option<f64>,
    /// The CSV to write (`-`: standard output); none: only the summary.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON on standard output.
    #[arg(long)]
    json: bool,
    /// Render the view headless at the display rate (--frame-rate, default 60 Hz) into
    /// this folder as PNGs: labels with the tracked pose over the world drawn with the
    /// log's truth. Instead of the CSV.
    #[arg(long)]
    frames: Option<PathBuf>,
    /// With --frames: the landmarks (default: the bundled HRL Bldg. 254 site).
    #[arg(long)]
    landmarks: Option<PathBuf>,
    /// With --frames: the display.
    #[arg(long, value_parser = crate::choice::<sightline_viewer::display::DisplayKind>(), default_value_t = sightline_viewer::display::DisplayKind::Monitor)]
    display: sightline_viewer::display::DisplayKind,
    /// With --frames: image size, WIDTHxHEIGHT pixels.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    size: (u32, u32),
    /// With --frames: start this many seconds into the log.
    #[arg(long, default_value_t = 0.0)]
    start_s: f64,
    /// With --frames: at most this many frames.
    #[arg(long, default_value_t = 600)]
    max_frames: u64,
}

fn replay(args: &ReplayArgs) -> Result<()> {
    let mut profile = match &args.calibration {
        Some(p) => Profile::load(p)?,
        None => Profile::uncalibrated(),
    };
    if let Some(ms) = args.compass_latency_ms {
        if !(ms.is_finite() && (0.0..1000.0).contains(&ms)) {
            bail!("--compass-latency-ms {ms}: must lie in [0, 1000)");
        }
        profile.latency.compass_ms = ms;
    }
    for (name, g) in [
        ("--gain-compass", args.gain_compass),
        ("--gain-gyro", args.gain_gyro),
    ] {
        if !(0.0..=1.0).contains(&g) {
            bail!("{name} {g}: a gain lies in [0, 1]");
        }
    }
    let declination = match args.declination_deg {
        Some(d) if d.is_finite() && d.abs() <= 180.0 => {
            profile.declination = Some(sightline_core::profile::Declination { deg: d });
            DeclinationSource::Fixed(d.to_radians())
        }
        Some(d) => bail!("--declination-deg {d}: must lie in ±180"),
        None => DeclinationSource::Wmm(CalendarDate::today()),
    };
    let frame_rate = match args.frame_rate {
        Some(r) if r.is_finite() && r > 0.0 && r <= 10_000.0 => Some(r),
        Some(r) => bail!("--frame-rate {r}: must be a positive rate up to 10 kHz"),
        None => None,
    };
    let display_latency_ms = match (args.display_latency_ms, frame_rate) {
        (Some(ms), Some(_)) if ms.is_finite() && (0.0..10_000.0).contains(&ms) => ms,
        (Some(ms), Some(_)) => bail!("--display-latency-ms {ms}: must lie in [0, 10000)"),
        (Some(_), None) => bail!("--display-latency-ms needs --frame-rate"),
        (None, Some(r)) => 1000.0 / r,
        (None, None) => 0.0,
    };
    let config = TrackerConfig {
        filter: args.filter,
        gains: PaperGains {
            compass: args.gain_compass,
            gyro: args.gain_gyro,
        },
        robust: fusion::robust::RobustParams::default()
            .with_overrides(&args.robust)
            .map_err(|e| anyhow::anyhow!("--robust: {e}"))?,
        profile,
        declination,
        nominal_gyro_rate_hz: 1000.0,
    };
    let options = ReplayOptions {
        frame_rate_hz: frame_rate,
        display_latency_s: display_latency_ms / 1000.0,
    };
    let started = std::time::Instant::now();
    let mut reported = 0u64;
    let mut on_error = |e: &LogError| {
        reported += 1;
        if reported <= 20 {
            eprintln!("{e}");
        } else if reported == 21 {
            eprintln!("(further bad lines counted, not shown)");
        }
    };
    if let Some(dir) = &args.frames {
        let site = load_landmarks(args.landmarks.as_deref())?;
        let display = sightline_viewer::display::DisplayConfig::new(args.display);
        if !(args.start_s.is_finite() && args.start_s >= 0.0) {
            bail!(
                "--start-s {}: must be a non-negative number of seconds",
                args.start_s
            );
        }
        let s = sightline_viewer::display::write_log_frames(
            &args.log,
            dir,
            config,
            args.mode,
            &site,
            &display,
            args.size,
            options.frame_rate_hz.unwrap_or(60.0),
            args.start_s,
            args.max_frames,
            &mut on_error,
        )?;
        eprintln!(
            "{}: {} frames ({} with the truth's world) into {} on {}; {} bad lines",
            args.log.display(),
            s.frames,
            s.with_truth,
            dir.display(),
            s.adapter,
            s.bad_lines
        );
        return Ok(());
    }
    let mut sink: Option<Box<dyn std::io::Write>> = match args.out.as_deref() {
        Some(p) if p == Path::new("-") => Some(Box::new(std::io::BufWriter::with_capacity(
            1 << 16,
            std::io::stdout().lock(),
        ))),
        Some(p) => {
            let file = std::fs::File::create(p).with_context(|| format!("{}", p.display()))?;
            Some(Box::new(std::io::BufWriter::with_capacity(1 << 16, file)))
        }
        None => None,
    };
    let summary = fusion::replay::replay(
        &args.log,
        config,
        args.mode,
        &options,
        sink.as_mut().map(|w| w as &mut dyn std::io::Write),
        &mut on_error,
    )?;
    let wall = started.elapsed().as_secs_f64();
    let h = &summary.health;
    if args.json {
        let json = serde_json::json!({
            "log": args.log.display().to_string(),
            "mode": args.mode,
            "filter": args.filter,
            "records": summary.records,
            "bad_lines": summary.bad_lines,
            "rows": summary.rows,
            "duration_s": summary.duration_s,
            "wall_s": wall,
            "broad": summary.broad,
            "unscored": summary.unscored,
            "gyro_samples": h.gyro_samples,
            "compass_used": h.compass_used,
            "compass_skipped": h.compass_skipped,
            "declination_deg": h.declination_rad.to_degrees(),
            "bias_dps": h.bias_rps.to_array().map(f64::to_degrees),
        });
        println!("{json}");
    }
    eprintln!(
        "{}: {} mode, {} filter: {} records ({} bad) over {:.1} s of log in {:.2} s; {} rows; {} gyro samples, {} compass words used, {} skipped; declination {:.2}°",
        args.log.display(),
        args.mode.name(),
        args.filter.name(),
        summary.records,
        summary.bad_lines,
        summary.duration_s,
        wall,
        summary.rows,
        h.gyro_samples,
        h.compass_used,
        h.compass_skipped,
        h.declination_rad.to_degrees(),
    );
    if let Some(b) = summary.broad {
        eprintln!(
            "against truth (BROAD metric, {} samples): total {:.2}°, heading {:.2}°, inclination {:.2}° RMSE",
            b.samples, b.total_deg, b.heading_deg, b.inclination_deg
        );
    }
    Ok(())
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// What the rig does.
    #[arg(long, value_parser = crate::choice::<Scenario>(), default_value_t = Scenario::Session)]
    scenario: Scenario,
    /// The site (landmark file); default: the bundled HRL Bldg. 254 site.
    #[arg(long)]
    site: Option<PathBuf>,
    /// Random seed: the same seed gives the same log.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Length, seconds (default: the scenario's own; `long` is 5 hours).
    #[arg(long)]
    duration: Option<f64>,
    /// Override a rig parameter, NAME=VALUE (repeatable; see `--list-params`).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Print the rig parameters with their values and exit.
    #[arg(long)]
    list_params: bool,
    /// The session log to write (`.gz` for gzip).
    #[arg(long, required_unless_present = "list_params")]
    out: Option<PathBuf>,
    /// Also write the calibration a perfect calibration would find for this rig
    /// (TOML), to separate tracking from calibration error.
    #[arg(long)]
    ideal_profile: Option<PathBuf>,
}

fn simulate(args: &SimulateArgs) -> Result<()> {
    let params = RigParams::default()
        .with_overrides(&args.params)
        .map_err(|e| anyhow::anyhow!("--param: {e}"))?;
    if args.list_params {
        println!("{}", serde_json::to_string_pretty(&params)?);
        return Ok(());
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration {d}: must be a positive number of seconds");
    }
    let site = load_landmarks(args.site.as_deref())?;
    let out = args.out.as_deref().context("--out is required")?;
    let summary = sightline_core::sensors::simulate::simulate(
        args.scenario,
        &site,
        &params,
        args.seed,
        args.duration,
        out,
        &mut sightline_core::progress::Quiet,
    )?;
    if let Some(path) = &args.ideal_profile {
        // The same seed builds the same rig.
        let rig = sightline_core::sensors::simulate::Rig::new(
            args.scenario,
            &site,
            &params,
            args.seed,
            args.duration,
        );
        rig.ideal_profile().save(path)?;
        eprintln!("{}: the rig's ideal calibration", path.display());
    }
    eprintln!(
        "{}: {:.0} s simulated: {} gyro samples, {} compass words ({} out of tilt range), {} GPS sentences",
        out.display(),
        summary.duration_s,
        summary.gyro,
        summary.compass,
        summary.compass_unusable,
        summary.gps
    );
    Ok(())
}

#[derive(clap::Args)]
struct RecordArgs {
    #[command(flatten)]
    devices: cli_view::DeviceArgs,
    /// The session log to write (`.gz` for gzip).
    #[arg(long)]
    out: PathBuf,
    /// Stop after this many seconds (default: run until interrupted by closing stdin).
    #[arg(long)]
    duration: Option<f64>,
}

fn record(args: &RecordArgs) -> Result<()> {
    let devices = args.devices.devices()?;
    if devices.is_empty() {
        bail!("give at least one of --gps, --compass, --imu");
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration {d}: must be a positive number of seconds");
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    if args.duration.is_none() {
        // Without a duration, recording ends when stdin closes (Ctrl-D, or the parent
        // process going away).
        let stop = stop.clone();
        std::thread::Builder::new()
            .name("sightline-stdin".into())
            .spawn(move || {
                let mut sink = Vec::new();
                let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut sink);
                stop.store(true, std::sync::atomic::Ordering::Relaxed);
            })?;
    }
    let summary = sightline_core::sensors::record::record(
        &devices,
        &args.out,
        args.duration,
        &stop,
        |status, now| {
            for (device, s) in status {
                eprintln!("{}", status_line(device, s, now));
            }
        },
    )?;
    for (device, s) in &summary.devices {
        eprintln!("{}", status_line(device, s, summary.duration_s));
    }
    eprintln!(
        "{}: {} records in {:.1} s",
        args.out.display(),
        summary.records,
        summary.duration_s
    );
    Ok(())
}

fn status_line(device: &DeviceConfig, s: &DeviceStatus, now_s: f64) -> String {
    let age = s
        .age_s(now_s)
        .map_or_else(|| "never".to_owned(), |a| format!("{a:.2} s ago"));
    let error = s.last_error.as_ref().map_or_else(String::new, |e| {
        format!(", last error at {:.1} s: {}", e.t_s, e.message)
    });
    format!(
        "{:>7} {}: {}, {:.1} lines/s, {} lines, last {age}, {} bad, {} dropped, {} reconnects{error}",
        device.kind.name(),
        device.port,
        if s.connected {
            "connected"
        } else {
            "DISCONNECTED"
        },
        s.rate_hz,
        s.lines,
        s.bad_lines,
        s.dropped,
        s.reconnects
    )
}

#[derive(clap::Args)]
struct DecodeArgs {
    /// The capture or session log (`.gz` for gzip).
    file: PathBuf,
    /// What the file holds; default: a session log if it starts like one, else raw
    /// NMEA sentences with TCM2 words recognised by their look.
    #[arg(long, value_parser = crate::choice::<StreamKind>())]
    stream: Option<StreamKind>,
}

fn decode(args: &DecodeArgs) -> Result<()> {
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let (records, errors) = match decode::decode_file(&args.file, args.stream, &mut out) {
        Ok(counts) => counts,
        // `sightline decode … | head` closes the pipe: not an error.
        Err(LogError::Io { source, .. }) if source.kind() == std::io::ErrorKind::BrokenPipe => {
            return Ok(());
        }
        Err(e) => return Err(e.into()),
    };
    if let Err(e) = out.flush()
        && e.kind() != std::io::ErrorKind::BrokenPipe
    {
        return Err(e.into());
    }
    eprintln!(
        "{}: {records} records, {errors} not decoded",
        args.file.display()
    );
    Ok(())
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Landmark file (GeoJSON); default: the bundled HRL Bldg. 254 site.
    #[arg(long)]
    landmarks: Option<PathBuf>,
    /// A gazetteer CSV (`lat,lon,name,...`, optionally .gz) to label as well.
    #[arg(long)]
    gazetteer: Option<PathBuf>,
    /// Eye latitude, degrees; default: the landmark file's standpoint.
    #[arg(long, allow_hyphen_values = true)]
    lat: Option<f64>,
    /// Eye longitude, degrees; default: the standpoint.
    #[arg(long, allow_hyphen_values = true)]
    lon: Option<f64>,
    /// Eye height, metres above sea level; default: the standpoint.
    #[arg(long, allow_hyphen_values = true)]
    height: Option<f64>,
    /// Yaw of ned_from_sensor (true heading of the line of sight), degrees.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
    heading: f64,
    /// Pitch (ZYX Euler), degrees, nose up positive.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
    pitch: f64,
    /// Roll (ZYX Euler), degrees, right side down positive.
    #[arg(long, allow_hyphen_values = true, default_value_t = 0.0)]
    roll: f64,
    /// Horizontal field of view, degrees.
    #[arg(long, default_value_t = 40.0)]
    hfov_deg: f64,
    /// Image size, WIDTHxHEIGHT pixels.
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    size: (u32, u32),
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// Where to write the labels JSON.
    #[arg(long)]
    labels_out: Option<PathBuf>,
    /// Background: sky (plain sky and ground) or black (optical see-through).
    #[arg(long, value_parser = crate::choice::<BackgroundKind>(), default_value_t = BackgroundKind::Sky)]
    background: BackgroundKind,
    /// Most labels to show.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u16).range(1..=1000))]
    max_labels: u16,
    /// Farthest landmark to label, metres.
    #[arg(long, default_value_t = 100_000.0)]
    max_range_m: f64,
    /// Atmospheric refraction coefficient (0 for bare geometry).
    #[arg(long, default_value_t = sightline_core::geo::STANDARD_REFRACTION_K)]
    refraction_k: f64,
    /// Which renderer: gpu (wgpu; Mesa's software rasterizer without a GPU) or cpu.
    #[arg(long, value_parser = crate::choice::<RendererKind>(), default_value_t = RendererKind::Gpu)]
    renderer: RendererKind,
    /// Leave out the heading tape and status line.
    #[arg(long)]
    no_hud: bool,
}

pub(crate) fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|n| (16..=8192).contains(n))
            .ok_or_else(|| format!("{s:?}: sizes are whole pixels from 16 to 8192"))
    };
    Ok((parse(w)?, parse(h)?))
}

pub(crate) fn load_landmarks(path: Option<&Path>) -> Result<LandmarkSet> {
    match path {
        Some(p) => Ok(landmarks::load_geojson(p)?),
        None => landmarks::bundled_site("hrl-254")
            .context("the bundled HRL site")?
            .context("the bundled HRL site"),
    }
}

fn render(args: &RenderArgs) -> Result<()> {
    let mut set = load_landmarks(args.landmarks.as_deref())?;
    if let Some(gz) = &args.gazetteer {
        let (places, skipped) = landmarks::load_gazetteer_csv(gz)?;
        for row in skipped.iter().take(10) {
            eprintln!("sightline: skipped {row}");
        }
        if skipped.len() > 10 {
            eprintln!(
                "sightline: ... and {} more rows skipped",
                skipped.len() - 10
            );
        }
        set.landmarks.extend(places.landmarks);
    }
    let standpoint = set.default_standpoint().map(|s| s.position);
    let pick = |given: Option<f64>, from: Option<f64>, what: &str| -> Result<f64> {
        match given.or(from) {
            Some(v) if v.is_finite() => Ok(v),
            Some(v) => bail!("--{what} {v} is not a finite number"),
            None => bail!(
                "{}: no standpoint in the file: give --lat, --lon and --height",
                set.source
            ),
        }
    };
    let lat = pick(args.lat, standpoint.map(|s| s.lat_deg()), "lat")?;
    let lon = pick(args.lon, standpoint.map(|s| s.lon_deg()), "lon")?;
    let height = pick(args.height, standpoint.map(|s| s.height_m), "height")?;
    if !(-90.0..=90.0).contains(&lat) || !(-180.0..=180.0).contains(&lon) {
        bail!("--lat {lat} --lon {lon}: outside [-90, 90] × [-180, 180]");
    }
    for (v, name) in [
        (args.heading, "heading"),
        (args.pitch, "pitch"),
        (args.roll, "roll"),
    ] {
        if !v.is_finite() {
            bail!("--{name} {v} is not a finite number");
        }
    }
    if !(args.hfov_deg > 1.0 && args.hfov_deg < 170.0) {
        bail!("--hfov-deg {}: must lie between 1 and 170", args.hfov_deg);
    }
    // The eye: from the Dead Sea shore to an aircraft's height.
    if !(-1000.0..=50_000.0).contains(&height) {
        bail!("--height {height}: must lie between -1000 and 50000 m above sea level");
    }
    if !(args.max_range_m.is_finite() && args.max_range_m > 0.0) {
        bail!(
            "--max-range-m {}: must be a positive number of metres",
            args.max_range_m
        );
    }
    // k = 1 would make light follow the earth's curve (no horizon at all).
    if !(0.0..1.0).contains(&args.refraction_k) {
        bail!(
            "--refraction-k {}: must lie in [0, 1) (0.13 is standard)",
            args.refraction_k
        );
    }
    let camera = Camera {
        width_px: args.size.0,
        height_px: args.size.1,
        hfov_rad: args.hfov_deg.to_radians(),
    };
    let view = View::new(
        Geodetic::from_degrees(lat, lon, height),
        EulerZyx::from_degrees(args.heading, args.pitch, args.roll).to_quat(),
        camera,
    );
    let mut style = FrameStyle {
        background: args.background,
        max_range_m: args.max_range_m,
        refraction_k: args.refraction_k,
        hud: !args.no_hud,
        ..FrameStyle::default()
    };
    style.layout.max_labels = usize::from(args.max_labels);
    let hud = HudText {
        mode: "STATIC POSE".into(),
        status: set.title.clone().unwrap_or_else(|| set.source.clone()),
    };
    let frame = headless::render_view(&set, &view, style, &hud, args.renderer)?;
    sightline_render::write_png(&args.out, frame.width_px, frame.height_px, &frame.rgba)?;
    if let Some(path) = &args.labels_out {
        let doc = headless::labels_json(&view, args.refraction_k, &frame.labels);
        let text = serde_json::to_string_pretty(&doc)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    let shown = frame.labels.iter().filter(|l| l.shown).count();
    eprintln!(
        "{}: {} of {} landmarks in view labelled ({})",
        args.out.display(),
        shown,
        frame.labels.len(),
        frame.renderer
    );
    Ok(())
}

/// The main job: the viewer with its defaults (the HRL site, the simulated rig,
/// stabilized).
fn default_view() -> Result<()> {
    let cli = Cli::parse_from(["sightline", "view"]);
    match cli.command {
        Some(Command::View(args)) => cli_view::view(&args),
        _ => unreachable!("`view` parses as the view command"),
    }
}

/// A clap parser for a core type picked by name ([`Choice`]): the names it offers are
/// the type's own.
pub(crate) fn choice<T: Choice + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(T::CHOICES.iter().map(|c| c.name()))
        .map(|name| T::from_name(&name).expect("clap offers only the type's names"))
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        None => default_view(),
        Some(Command::View(args)) => cli_view::view(args),
        Some(Command::Render(args)) => render(args),
        Some(Command::Decode(args)) => decode(args),
        Some(Command::Record(args)) => record(args),
        Some(Command::Simulate(args)) => simulate(args),
        Some(Command::Replay(args)) => replay(args),
        Some(Command::Calibrate(args)) => calibrate(args),
        Some(Command::Eval(args)) => eval(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sightline: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
