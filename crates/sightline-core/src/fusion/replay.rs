//! `sightline replay`: the tracker over a session log as fast as it can, writing the
//! estimate as CSV (DESIGN.md) and scoring it against the log's truth.
//!
//! Rows: one per gyro sample at its time, or with a frame rate one per display frame:
//! frame k is rendered at t₀ + k/rate (t₀ the log's first record) from the data received
//! by then, and shown `display_latency_s` later; its row is at the display time, with
//! the estimate predicted there.

use std::io::Write;
use std::path::Path;

use super::score::{BroadRmse, BroadScore, orientation_error};
use super::{Estimate, Health, Mode, Tracker, TrackerConfig};
use crate::attitude::EulerZyx;
use crate::sensors::Sample;
use crate::sensors::log::{LogError, LogReader};

/// The CSV header (DESIGN.md, `replay --out`).
pub const CSV_HEADER: &str =
    "t_s,qw,qx,qy,qz,heading_deg,pitch_deg,roll_deg,lat_deg,lon_deg,height_m";

/// What rows to write.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReplayOptions {
    /// Display frames per second; `None`: one row per gyro sample.
    pub frame_rate_hz: Option<f64>,
    /// From rendering a frame to its being seen, s.
    pub display_latency_s: f64,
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

/// Display frames: frame k is rendered at t₀ + k/rate, t₀ the time of the first sample.
/// `replay --frame-rate` and `eval` share it, so their frames are the same frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameClock {
    period_s: f64,
    t0_s: Option<f64>,
    next: u64,
}

impl FrameClock {
    /// Frames at `rate_hz`.
    #[must_use]
    pub fn new(rate_hz: f64) -> Self {
        Self {
            period_s: 1.0 / rate_hz,
            t0_s: None,
            next: 0,
        }
    }

    /// The render time of the next frame rendered before a sample received at `t_s`
    /// (the frame sees only what came earlier); `None` when there is none. Call until
    /// `None` before taking each sample, in time order.
    pub fn next_before(&mut self, t_s: f64) -> Option<f64> {
        let t0 = *self.t0_s.get_or_insert(t_s);
        let render_t = t0 + self.next as f64 * self.period_s;
        (render_t < t_s).then(|| {
            self.next += 1;
            render_t
        })
    }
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
        Some(p) => writeln!(
            out,
            "{:.8},{:.8},{:.3}",
            p.lat_deg(),
            p.lon_deg(),
            p.height_m
        ),
        None => writeln!(out, ",,"),
    }
}

/// Replay the log at `path` through a tracker in `mode`; rows go to `out` when given;
/// each bad line is handed to `on_error` and the replay goes on.
pub fn replay(
    path: &Path,
    config: TrackerConfig,
    mode: Mode,
    options: &ReplayOptions,
    mut out: Option<&mut dyn Write>,
    on_error: &mut dyn FnMut(&LogError),
) -> Result<ReplaySummary, LogError> {
    let io_err = |source: std::io::Error| LogError::Io {
        path: "replay output".into(),
        source,
    };
    let mut reader = LogReader::open(path)?;
    let mut tracker = Tracker::new(config);
    tracker.set_mode(mode);
    if let Some(o) = out.as_deref_mut() {
        writeln!(o, "{CSV_HEADER}").map_err(io_err)?;
    }
    let mut summary = ReplaySummary {
        records: 0,
        bad_lines: 0,
        rows: 0,
        duration_s: 0.0,
        broad: None,
        unscored: 0,
        health: Health::default(),
    };
    let mut score = BroadScore::default();
    // `movement` events: None until the first; then whether in a scored phase.
    let mut movement: Option<bool> = None;
    let mut first_t: Option<f64> = None;
    let mut last_t = 0.0;
    let mut frames = options
        .frame_rate_hz
        .filter(|r| r.is_finite() && *r > 0.0)
        .map(FrameClock::new);
    while let Some(item) = reader.next_sample() {
        let (t, sample) = match item {
            Ok((_, t, s)) => (t, s),
            Err(e) => {
                summary.bad_lines += 1;
                on_error(&e);
                continue;
            }
        };
        summary.records += 1;
        first_t.get_or_insert(t);
        last_t = t;
        // Frames rendered before this sample arrived see only the data before it.
        if let (Some(clock), Some(o)) = (frames.as_mut(), out.as_deref_mut()) {
            while let Some(render_t) = clock.next_before(t) {
                let e = tracker.estimate();
                if e.t_s.is_finite() {
                    write_row(o, render_t + options.display_latency_s, &e).map_err(io_err)?;
                    summary.rows += 1;
                }
            }
        }
        match &sample {
            Sample::Event(ev) if ev.kind == "movement" => {
                movement = Some(ev.args.trim() == "1");
            }
            Sample::Truth(truth) if movement.unwrap_or(true) => {
                let e = tracker.estimate();
                if e.t_s.is_finite() && (mode != Mode::Stabilized || e.health.initialized) {
                    score.add(orientation_error(e.predict(t), truth.ned_from_sensor));
                } else {
                    summary.unscored += 1;
                }
            }
            _ => {}
        }
        let stepped = tracker.push(t, &sample);
        if stepped
            && frames.is_none()
            && let Some(o) = out.as_deref_mut()
        {
            let e = tracker.estimate();
            if e.t_s.is_finite() {
                write_row(o, t, &e).map_err(io_err)?;
                summary.rows += 1;
            }
        }
    }
    if let Some(o) = out {
        o.flush().map_err(io_err)?;
    }
    summary.duration_s = last_t - first_t.unwrap_or(last_t);
    summary.broad = score.rmse();
    summary.health = tracker.estimate().health;
    Ok(summary)
}
