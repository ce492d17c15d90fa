//! The `sightline` command line (DESIGN.md, "Command line"): clap types and thin
//! handlers over the library crates; errors with `anyhow`.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Result;
use clap::{Parser, Subcommand};
use sightline_core::attitude::TiltConvention;
use sightline_core::geo::CalendarDate;
use sightline_core::landmarks::{self, LandmarkSet};
use sightline_core::params::Choice;
use sightline_core::profile::Profile;
use sightline_core::terrain::{Dem, Horizon};
use sightline_render::overlay::Occluded;
use sightline_sensors::log::LogError;
use sightline_tracker::{DeclinationSource, FilterKind, Mode, PaperGains, TrackerConfig};

/// A library struct from the flags that name its fields alike — `Type { field:
/// args.field.clone(), … }` — and the rest given after the `;`.
macro_rules! from_flags {
    ($args:expr => $ty:ident { $($same:ident),* ; $($rest:tt)* }) => {
        $ty { $($same: $args.$same.clone(),)* $($rest)* }
    };
}

mod camera;
mod capture;
mod logs;
mod sites;
mod team;
mod view;

#[derive(Parser)]
#[command(name = "sightline", version, about = "A motion-stabilized outdoor AR viewer")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// The viewer (what `sightline` alone runs): labels over the world, held as the head moves.
    View(Box<view::ViewArgs>),
    /// Render one frame headless: a PNG and, if asked, the labels as JSON.
    Render(Box<capture::RenderArgs>),
    /// Decoded records of a raw NMEA/TCM2 capture or a session log, as JSON lines.
    Decode(capture::DecodeArgs),
    /// Serial devices to a session log.
    Record(capture::RecordArgs),
    /// The serial ports and what each speaks (NMEA, TCM2, MAVLink, IMU lines).
    Devices(capture::DevicesArgs),
    /// A simulated rig at a site to a session log with truth.
    Simulate(capture::SimulateArgs),
    /// A calibration profile from a log's still periods, turntable steps, sightings, motion.
    Calibrate(logs::CalibrateArgs),
    /// Registration error per mode and filter against the log's truth, with plots.
    Eval(logs::EvalArgs),
    /// The tracker over a log as fast as it can: the estimate as CSV, its error to truth.
    Replay(Box<logs::ReplayArgs>),
    /// Landmarks from OpenStreetMap (Overpass JSON), GPX or KML into a landmark file.
    Import(sites::ImportArgs),
    /// A landmark file as GPX or KML, for other apps.
    Export(sites::ExportArgs),
    /// Mark a line of sight from a known position for a TAK team (Cursor-on-Target).
    Mark(team::MarkArgs),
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
    /// The paper filter's compass gain g_c.
    #[arg(long, default_value_t = PaperGains::default().compass, value_parser = within(0.0, 1.0))]
    gain_compass: f64,
    /// The paper filter's gyro gain g_g.
    #[arg(long, default_value_t = PaperGains::default().gyro, value_parser = within(0.0, 1.0))]
    gain_gyro: f64,
    /// How the compass reports its tilt (default: the profile's, else the paper's).
    #[arg(long, value_parser = choice::<TiltConvention>())]
    compass_convention: Option<TiltConvention>,
}

impl TrackArgs {
    /// The tracker with `profile` (and the compass convention given).
    fn tracker(&self, mut profile: Profile) -> TrackerConfig {
        profile.compass.convention = self.compass_convention.unwrap_or(profile.compass.convention);
        let gains = PaperGains { compass: self.gain_compass, gyro: self.gain_gyro };
        let declination = DeclinationSource::Wmm(CalendarDate::today());
        TrackerConfig { filter: self.filter, gains, profile, declination, ..Default::default() }
    }

    /// The profile given, if any, with the compass convention given.
    fn profile(&self) -> Result<Option<Profile>> {
        let mut profile = self.calibration.as_deref().map(Profile::load).transpose()?;
        if let (Some(p), Some(c)) = (&mut profile, self.compass_convention) {
            p.compass.convention = c;
        }
        Ok(profile)
    }
}

/// A clap parser for a core type picked by name ([`Choice`]): the type's own names.
fn choice<T: Choice + Send + Sync>() -> impl clap::builder::TypedValueParser<Value = T> {
    use clap::builder::TypedValueParser as _;
    clap::builder::PossibleValuesParser::new(T::CHOICES.iter().map(|c| c.name()))
        .map(|name| T::from_name(&name).expect("clap offers only the type's names"))
}

/// `WIDTHxHEIGHT` pixels.
fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?}: expected WIDTHxHEIGHT; sizes are whole pixels from 16 to 8192");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(bad)?;
    let parse = |v: &str| v.trim().parse::<u32>().ok().filter(|n| (16..=8192).contains(n));
    parse(w).zip(parse(h)).ok_or_else(bad)
}

/// A number that must lie in `lo..=hi`, checked as clap parses it (clap's error names
/// the option and the value).
/// [`within`] a range the libraries define (one definition per range).
fn within_range(
    range: &std::ops::RangeInclusive<f64>,
) -> impl clap::builder::TypedValueParser<Value = f64> + use<> {
    within(*range.start(), *range.end())
}

/// A parser for a value in `range`, open above.
fn within_below(
    range: &std::ops::Range<f64>,
) -> impl clap::builder::TypedValueParser<Value = f64> + use<> {
    use clap::builder::TypedValueParser as _;
    let range = range.clone();
    clap::builder::StringValueParser::new().try_map(move |s| {
        let v = s.parse::<f64>().ok().filter(|v| v.is_finite() && range.contains(v));
        v.ok_or_else(|| format!("must lie in [{}, {})", range.start, range.end))
    })
}

fn within(lo: f64, hi: f64) -> impl clap::builder::TypedValueParser<Value = f64> {
    use clap::builder::TypedValueParser as _;
    clap::builder::StringValueParser::new().try_map(move |s| {
        let v = s.parse::<f64>().ok().filter(|v| v.is_finite() && (lo..=hi).contains(v));
        // A range open above (f64::MAX) says so rather than print its 309 digits.
        v.ok_or_else(|| {
            if hi >= f64::MAX {
                format!("must be at least {lo}")
            } else {
                format!("must lie in [{lo}, {hi}]")
            }
        })
    })
}

/// The landmarks of `--landmarks`, or the bundled HRL Bldg. 254 site, as a list (a
/// packed database unpacked); its warnings (classes no style knows) on stderr.
fn site(path: Option<&Path>) -> Result<LandmarkSet> {
    let mut set = site_with(path, None)?;
    set.unpack();
    Ok(set)
}

/// The landmarks to draw, with a DEM for the heights of what stands on the ground: a
/// packed database (`.sldb`) stays as read, for [`LandmarkSet::db`].
fn site_with(path: Option<&Path>, dem: Option<&Arc<Dem>>) -> Result<LandmarkSet> {
    let options = landmarks::ImportOptions { dem: dem.cloned(), ..Default::default() };
    let set = landmarks::load_or_default_with(path, &options)?;
    for w in &set.warnings {
        eprintln!("sightline: {w}");
    }
    Ok(set)
}

/// The terrain options, as `render` and `view` take them (issue 17).
#[derive(clap::Args, Clone, Debug)]
struct TerrainArgs {
    /// A terrain model: an SRTM `.hgt` tile (1″ or 3″), a folder of them, or a GeoTIFF
    /// DEM in latitude and longitude (Copernicus GLO-30): what it hides is not labelled,
    /// its skyline is drawn, and landmarks without a height stand on its ground.
    #[arg(long)]
    dem: Option<PathBuf>,
    /// Landmarks the terrain hides: hide (not labelled) or dim (labelled, dimmed, marked).
    #[arg(long, value_parser = choice::<Occluded>(), default_value_t = Occluded::Hide)]
    occluded: Occluded,
    #[arg(long, help = "Do not draw the terrain's skyline")]
    no_skyline: bool,
}

impl TerrainArgs {
    /// The DEM given, opened (its warnings on stderr).
    fn dem(&self) -> Result<Option<Arc<Dem>>> {
        let Some(path) = &self.dem else { return Ok(None) };
        let dem = Dem::open(path)?;
        for w in &dem.warnings {
            eprintln!("sightline: {w}");
        }
        Ok(Some(Arc::new(dem)))
    }
}

/// What the horizon found, on stderr.
fn say_horizon(h: &Horizon) {
    if h.ground_m.is_none() {
        eprintln!(
            "sightline: the DEM has no ground at the standpoint (outside it, or its samples there are void): only the terrain it covers hides anything"
        );
    }
    if h.raised_m > 0.0 {
        eprintln!(
            "sightline: the eye was {:.1} m below the DEM's ground ({:.1} m): raised onto it for the terrain",
            h.raised_m,
            h.ground_m.unwrap_or(f64::NAN)
        );
    }
}

/// What the terminal shows of long work: the first 20 bad lines, and a progress bar on
/// stderr where stderr is a terminal (the core tells only of long work: logs past their
/// first minute, simulations of more than a minute).
struct Terminal(u32, Option<indicatif::ProgressBar>, &'static str);

impl Terminal {
    /// The bar over bytes of a log.
    const LOG: &str =
        "{wide_bar} {binary_bytes}/{binary_total_bytes} {binary_bytes_per_sec}, {eta}";
    /// The bar over seconds simulated.
    const SIMULATION: &str = "{wide_bar} {pos}/{len} s simulated, {per_sec}, {eta} left";

    fn new(template: &'static str) -> Self {
        Self(0, None, template)
    }
}

impl sightline_sensors::progress::Watch for Terminal {
    fn bad_line(&mut self, e: &LogError) {
        self.0 += 1;
        match self.0 {
            ..=20 => eprintln!("{e}"),
            21 => eprintln!("(further bad lines counted, not shown)"),
            _ => {}
        }
    }

    fn progress(&mut self, done: f64, total: f64) {
        if std::io::stderr().is_terminal() {
            let style = indicatif::ProgressStyle::with_template(self.2);
            let style = style.unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
            let bar =
                self.1.get_or_insert_with(|| indicatif::ProgressBar::new(0).with_style(style));
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            if done >= total {
                bar.finish_and_clear();
            }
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
        Some(Command::Devices(args)) => capture::devices(&args),
        Some(Command::Simulate(args)) => capture::simulate(&args),
        Some(Command::Replay(args)) => logs::replay(&args),
        Some(Command::Calibrate(args)) => logs::calibrate(&args),
        Some(Command::Eval(args)) => logs::eval(&args),
        Some(Command::Import(args)) => sites::import(&args),
        Some(Command::Export(args)) => sites::export(&args),
        Some(Command::Mark(args)) => team::mark(&args),
        None => unreachable!("`view` parses as the view command"),
    };
    if let Err(e) = result {
        eprintln!("sightline: {e:#}");
        return std::process::ExitCode::FAILURE;
    }
    std::process::ExitCode::SUCCESS
}
