//! The `sightline` command line (DESIGN.md, "Command line"): clap types and thin
//! handlers over the library crates; errors with `anyhow`.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::{Parser, Subcommand};
use sightline_core::fusion::{DeclinationSource, FilterKind, Mode, PaperGains, TrackerConfig};
use sightline_core::geo::CalendarDate;
use sightline_core::landmarks::{self, LandmarkSet};
use sightline_core::params::Choice;
use sightline_core::profile::Profile;
use sightline_core::sensors::log::LogError;

mod capture;
mod logs;
mod view;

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
    /// The viewer (what `sightline` alone runs): labels over the world, stable as the head
    /// moves, with the panel (Tab), the modes (1, 2, 3) and live calibration.
    View(Box<view::ViewArgs>),
    /// Render one frame headless: a PNG and, if asked, the labels as JSON.
    Render(Box<capture::RenderArgs>),
    /// Decoded records of a raw NMEA/TCM2 capture or a session log, as JSON lines.
    Decode(capture::DecodeArgs),
    /// Serial devices to a session log.
    Record(capture::RecordArgs),
    /// A simulated rig at a site to a session log with truth.
    Simulate(capture::SimulateArgs),
    /// A calibration profile from a log's still periods, turntable steps, sightings and
    /// motion, with a readable report.
    Calibrate(logs::CalibrateArgs),
    /// Registration error per mode and filter against the log's truth, with plots.
    Eval(logs::EvalArgs),
    /// The tracker over a session log as fast as it can: the estimate as CSV, and its
    /// error against the log's truth.
    Replay(Box<logs::ReplayArgs>),
}

/// The tracker's options, as `view` and `replay` take them.
#[derive(clap::Args, Clone, Debug)]
struct TrackArgs {
    /// A calibration profile (TOML); without one a simulated rig in the viewer is
    /// calibrated from its own calibration run, and anything else runs uncalibrated.
    #[arg(long, alias = "profile")]
    calibration: Option<PathBuf>,
    /// The mode: raw compass, calibrated compass, or stabilized (in the viewer, keys 1-3).
    #[arg(long, value_parser = choice::<Mode>(), default_value_t = Mode::Stabilized)]
    mode: Mode,
    #[arg(long, value_parser = choice::<FilterKind>(), default_value_t = FilterKind::Robust)]
    filter: FilterKind,
    #[arg(long, default_value_t = PaperGains::default().compass, help = "The paper's g_c")]
    gain_compass: f64,
    #[arg(long, default_value_t = PaperGains::default().gyro, help = "The paper's g_g")]
    gain_gyro: f64,
}

impl TrackArgs {
    /// The tracker with `profile`.
    fn tracker(&self, profile: Profile) -> Result<TrackerConfig> {
        let compass = within("gain-compass", self.gain_compass, 0.0, 1.0)?;
        let gains = PaperGains { compass, gyro: within("gain-gyro", self.gain_gyro, 0.0, 1.0)? };
        let declination = DeclinationSource::Wmm(CalendarDate::today());
        Ok(TrackerConfig {
            filter: self.filter,
            gains,
            profile,
            declination,
            ..TrackerConfig::default()
        })
    }

    /// The profile given, if any.
    fn profile(&self) -> Result<Option<Profile>> {
        load_profile(self.calibration.as_deref())
    }
}

/// The profile at `path`, if one is given.
fn load_profile(path: Option<&Path>) -> Result<Option<Profile>> {
    Ok(path.map(Profile::load).transpose()?)
}

/// A clap parser for a core type picked by name ([`Choice`]): the type's own names.
fn choice<T: Choice + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(T::CHOICES.iter().map(|c| c.name()))
        .map(|name| T::from_name(&name).expect("clap offers only the type's names"))
}

/// `WIDTHxHEIGHT` pixels.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let parse = |v: &str| {
        let n = v.trim().parse::<u32>().ok().filter(|n| (16..=8192).contains(n));
        n.ok_or_else(|| format!("{s:?}: sizes are whole pixels from 16 to 8192"))
    };
    Ok((parse(w)?, parse(h)?))
}

/// `value` of option `--flag` when finite and in `lo..=hi`, else an error naming both.
fn within(flag: &str, value: f64, lo: f64, hi: f64) -> Result<f64> {
    if !(value.is_finite() && (lo..=hi).contains(&value)) {
        bail!("--{flag} {value}: must lie in [{lo}, {hi}]");
    }
    Ok(value)
}

/// The landmarks of `--landmarks`, or the bundled HRL Bldg. 254 site.
fn site(path: Option<&Path>) -> Result<LandmarkSet> {
    Ok(landmarks::load_or_default(path)?)
}

/// Prints a log's first 20 bad lines (the walk counts them all).
fn bad_lines() -> impl FnMut(&LogError) {
    let mut shown = 0u32;
    move |e| {
        shown += 1;
        match shown {
            ..=20 => eprintln!("{e}"),
            21 => eprintln!("(further bad lines counted, not shown)"),
            _ => {}
        }
    }
}

/// A progress bar on stderr where stderr is a terminal; the core reports only long work
/// (logs past their first minute, simulations of more than a minute).
struct Bar(Option<indicatif::ProgressBar>, &'static str);

impl Bar {
    /// Over bytes of a log.
    fn bytes() -> Self {
        Self(
            None,
            "{wide_bar} {binary_bytes}/{binary_total_bytes} {binary_bytes_per_sec}, {eta} left",
        )
    }

    /// Over seconds simulated.
    fn seconds() -> Self {
        Self(None, "{wide_bar} {pos}/{len} s simulated, {per_sec}, {eta} left")
    }
}

impl sightline_core::progress::Progress for Bar {
    fn report(&mut self, done: f64, total: f64) {
        if !std::io::stderr().is_terminal() {
            return;
        }
        let template = self.1;
        let bar = self.0.get_or_insert_with(|| {
            let style = indicatif::ProgressStyle::with_template(template);
            indicatif::ProgressBar::new(total as u64)
                .with_style(style.unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()))
        });
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        if done >= total {
            bar.finish_and_clear();
        }
    }
}

fn main() -> std::process::ExitCode {
    // Without a command, the main job: the viewer with its defaults.
    let command = Cli::parse().command.or_else(|| Cli::parse_from(["sightline", "view"]).command);
    let result = match command {
        Some(Command::View(args)) => view::view(&args),
        Some(Command::Render(args)) => capture::render(&args),
        Some(Command::Decode(args)) => capture::decode(&args),
        Some(Command::Record(args)) => capture::record(&args),
        Some(Command::Simulate(args)) => capture::simulate(&args),
        Some(Command::Replay(args)) => logs::replay(&args),
        Some(Command::Calibrate(args)) => logs::calibrate(&args),
        Some(Command::Eval(args)) => logs::eval(&args),
        None => unreachable!("`view` parses as the view command"),
    };
    if let Err(e) = result {
        eprintln!("sightline: {e:#}");
        return std::process::ExitCode::FAILURE;
    }
    std::process::ExitCode::SUCCESS
}
