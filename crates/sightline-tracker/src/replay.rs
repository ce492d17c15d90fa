//! `sightline replay`: the tracker over a session log as fast as it can, writing the
//! estimate as CSV (DESIGN.md) and scoring it against the log's truth.
//!
//! Rows: one per gyro sample at its time, or with a frame rate one per display frame
//! ([`sightline_sensors::drive`]'s frames): its row is at the display time, with the estimate
//! predicted there.

use std::io::Write;
use std::path::Path;

use super::score::{BroadRmse, BroadScore, orientation_error};
use super::{Estimate, Health, Mode, Tracker, TrackerConfig};
use sightline_core::attitude::EulerZyx;
use sightline_sensors::Sample;
use sightline_sensors::drive::{
    self, Context, DisplayFrame, FrameOptions, FrameTime, Record, Visitor,
};
use sightline_sensors::log::LogError;
use sightline_sensors::progress::Watch;

/// The CSV header (DESIGN.md, `replay --out`): `bound_deg` is the tracker's 95 %
/// registration bound for the orientation alone (a landmark at infinity).
pub const CSV_HEADER: &str =
    "t_s,qw,qx,qy,qz,heading_deg,pitch_deg,roll_deg,lat_deg,lon_deg,height_m,bound_deg";

/// What rows to write.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReplayOptions<'a> {
    /// Display frames per second; `None`: one row per gyro sample.
    pub frame_rate_hz: Option<f64>,
    /// From rendering a frame to its being seen, s.
    pub display_latency_s: f64,
    /// A second log whose truth and events are merged in (`--truth LOG`).
    pub truth: Option<&'a Path>,
}

/// Why a replay stopped.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The CSV could not be written.
    #[error("writing the estimate: {0}")]
    Output(#[from] std::io::Error),
}

/// What a replay did.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplaySummary {
    /// Records read.
    pub records: u64,
    /// Lines that did not parse or decode (each reported).
    pub bad_lines: u64,
    /// CSV rows written.
    pub rows: u64,
    /// Time span of the log, s.
    pub duration_s: f64,
    /// BROAD's metric against the log's truth (over `movement 1`, or all truth samples
    /// when the log marks no movement), where the log has truth.
    pub broad: Option<BroadRmse>,
    /// Truth samples that could not be scored because the tracker had no orientation
    /// yet.
    pub unscored: u64,
    /// The tracker's health at the end.
    pub health: Health,
}

/// One CSV row for estimate `e` shown at `t_s`.
fn write_row(out: &mut dyn Write, t_s: f64, e: &Estimate) -> std::io::Result<()> {
    let q = e.predict(t_s);
    let a = EulerZyx::from_quat(q);
    write!(
        out,
        "{t_s:.6},{:.9},{:.9},{:.9},{:.9},{:.5},{:.5},{:.5},",
        q.w,
        q.x,
        q.y,
        q.z,
        a.yaw_rad.to_degrees(),
        a.pitch_rad.to_degrees(),
        a.roll_rad.to_degrees()
    )?;
    match e.position {
        Some(p) => write!(out, "{:.8},{:.8},{:.3},", p.lat_deg(), p.lon_deg(), p.height_m)?,
        None => write!(out, ",,,")?,
    }
    let bound = e.bound(t_s).orientation_deg();
    if bound.is_finite() { writeln!(out, "{bound:.4}") } else { writeln!(out) }
}

/// The replay as the walk's visitor.
struct Replay<'a> {
    tracker: Tracker,
    mode: Mode,
    out: Option<&'a mut dyn Write>,
    per_gyro: bool,
    rows: u64,
    score: BroadScore,
    unscored: u64,
}

impl Visitor for Replay<'_> {
    type Error = ReplayError;

    fn frame(
        &mut self,
        time: FrameTime,
        _: &Context,
        _: &mut Vec<DisplayFrame>,
    ) -> Result<(), ReplayError> {
        let e = self.tracker.estimate();
        if let Some(o) = self.out.as_deref_mut()
            && e.t_s.is_finite()
        {
            write_row(o, time.display_t_s, &e)?;
            self.rows += 1;
        }
        Ok(())
    }

    fn record(&mut self, r: &Record<'_>, context: &Context) -> Result<(), ReplayError> {
        if let Sample::Truth(truth) = r.sample
            && context.scored_phase()
        {
            let e = self.tracker.estimate();
            if e.t_s.is_finite() && (self.mode != Mode::Stabilized || e.health.initialized) {
                self.score.add(orientation_error(e.predict(r.t_s), truth.ned_from_sensor));
            } else {
                self.unscored += 1;
            }
        }
        let stepped = self.tracker.push(r.t_s, r.sample);
        if stepped
            && self.per_gyro
            && let Some(o) = self.out.as_deref_mut()
        {
            let e = self.tracker.estimate();
            if e.t_s.is_finite() {
                write_row(o, r.t_s, &e)?;
                self.rows += 1;
            }
        }
        Ok(())
    }
}

/// Where `replay --out` writes: a file, standard output for `-`, or nowhere.
pub fn open_output(path: Option<&Path>) -> std::io::Result<Option<Box<dyn Write>>> {
    Ok(match path {
        None => None,
        Some(p) if p.as_os_str() == "-" => {
            Some(Box::new(std::io::BufWriter::with_capacity(1 << 16, std::io::stdout().lock())))
        }
        Some(p) => {
            Some(Box::new(std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(p)?)))
        }
    })
}

/// Replay the log at `path` through a tracker in `mode`; rows go to `out` when given;
/// each bad line is told to `watch` and the replay goes on.
pub fn replay(
    path: &Path,
    config: TrackerConfig,
    mode: Mode,
    options: &ReplayOptions<'_>,
    mut out: Option<&mut dyn Write>,
    watch: &mut dyn Watch,
) -> Result<ReplaySummary, ReplayError> {
    if let Some(o) = out.as_deref_mut() {
        writeln!(o, "{CSV_HEADER}")?;
    }
    let mut tracker = Tracker::new(config);
    tracker.set_mode(mode);
    let frames = FrameOptions {
        rate_hz: options.frame_rate_hz,
        display_latency_s: options.display_latency_s,
    };
    let mut visitor = Replay {
        tracker,
        mode,
        per_gyro: options.frame_rate_hz.is_none_or(|r| !(r.is_finite() && r > 0.0)),
        out,
        rows: 0,
        score: BroadScore::default(),
        unscored: 0,
    };
    let walk = drive::walk_with_truth(path, options.truth, frames, &mut visitor, watch)?;
    if let Some(o) = visitor.out {
        o.flush()?;
    }
    Ok(ReplaySummary {
        records: walk.records,
        bad_lines: walk.bad_lines,
        rows: visitor.rows,
        duration_s: walk.duration_s(),
        broad: visitor.score.rmse(),
        unscored: visitor.unscored,
        health: visitor.tracker.estimate().health,
    })
}

/// `sightline replay --json` (docs/contracts.md): what a replay read and found.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    /// The log.
    pub log: String,
    /// The mode written.
    pub mode: Mode,
    /// The stabilizing filter.
    pub filter: super::FilterKind,
    /// Records read.
    pub records: u64,
    /// Lines that did not parse or decode.
    pub bad_lines: u64,
    /// CSV rows written.
    pub rows: u64,
    /// Time span of the log, s.
    pub duration_s: f64,
    /// Wall time the replay took, s.
    pub wall_s: f64,
    /// BROAD's metric against the log's truth, where it has truth.
    pub broad: Option<BroadRmse>,
    /// Truth samples before the tracker had an orientation.
    pub unscored: u64,
    /// Gyro samples taken.
    pub gyro_samples: u64,
    /// Compass words used.
    pub compass_used: u64,
    /// Compass words skipped (E002/E004, fields missing).
    pub compass_skipped: u64,
    /// The declination in force at the end, degrees.
    pub declination_deg: f64,
    /// The engine's gyro bias estimate at the end, °/s.
    pub bias_dps: [f64; 3],
}

impl ReplayReport {
    /// The report of `summary`, a replay of `log` that took `wall_s`.
    #[must_use]
    pub fn new(
        log: &Path,
        config: &TrackerConfig,
        mode: Mode,
        s: &ReplaySummary,
        wall_s: f64,
    ) -> Self {
        let h = &s.health;
        Self {
            log: log.display().to_string(),
            mode,
            filter: config.filter,
            records: s.records,
            bad_lines: s.bad_lines,
            rows: s.rows,
            duration_s: s.duration_s,
            wall_s,
            broad: s.broad,
            unscored: s.unscored,
            gyro_samples: h.gyro_samples,
            compass_used: h.compass_used,
            compass_skipped: h.compass_skipped,
            declination_deg: h.declination_rad.to_degrees(),
            bias_dps: h.bias_rps.to_array().map(f64::to_degrees),
        }
    }
}

impl std::fmt::Display for ReplayReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} mode, {} filter: {} records ({} bad) over {:.1} s of log in {:.2} s; {} rows; {} gyro samples, {} compass words used, {} skipped; declination {:.2}°",
            self.log,
            self.mode,
            self.filter,
            self.records,
            self.bad_lines,
            self.duration_s,
            self.wall_s,
            self.rows,
            self.gyro_samples,
            self.compass_used,
            self.compass_skipped,
            self.declination_deg,
        )?;
        if let Some(b) = self.broad {
            write!(
                f,
                "\nagainst truth (BROAD metric, {} samples): total {:.2}°, heading {:.2}°, inclination {:.2}° RMSE",
                b.samples, b.total_deg, b.heading_deg, b.inclination_deg
            )?;
        }
        Ok(())
    }
}
