//! The one loop that walks a session log: what `replay`, `eval`, `replay --headless` and
//! `calibrate` all run. It reads the log once, names and counts its bad lines in one
//! place, keeps the display frames' clock, matches frames with the truth of their
//! display time, and follows the log's movement phases; what to do with each sample and
//! frame is the [`Visitor`]'s.
//!
//! Display frames (`--frame-rate`): frame k is rendered at t₀ + k/rate, t₀ the time of
//! the log's first record, from the samples received before it, and shown the display
//! latency later. A log's truth comes after the frames it describes are made, so a
//! frame that asks for its truth waits for the first truth sample at or after its
//! display time and is slerped from the one before; frames shown before the first truth
//! sample cannot be matched and are dropped.
//!
//! Per record, in this order: the frames rendered before it, the frames its truth
//! completes, then the record itself.

use std::collections::VecDeque;
use std::path::Path;

use glam::DQuat;

use crate::Sample;
use crate::log::{DecodeAhead, LogError, LogReader};
use crate::progress::Watch;
use sightline_core::geo::Geodetic;

/// Display frames: frame k is rendered at t₀ + k/rate, t₀ the time of the first sample.
/// A silence in the log longer than [`crate::source::MAX_PLAYBACK_GAP_S`] (a
/// device switched off, a clock that jumped, either way) is not filled with frames:
/// they start again, k = 0, from the first sample after it, as real-time playback does.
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
        Self { period_s: 1.0 / rate_hz, t0_s: None, next: 0 }
    }

    /// The render time of the next frame rendered before a sample received at `t_s`
    /// (the frame sees only what came earlier); `None` when there is none. Call until
    /// `None` before taking each sample, in time order.
    pub fn next_before(&mut self, t_s: f64) -> Option<f64> {
        let t0 = *self.t0_s.get_or_insert(t_s);
        let render_t = t0 + self.next as f64 * self.period_s;
        // The next frame is due within a period after the last sample: further from it
        // than a gap, either way, the log went silent or its clock jumped.
        let gap = crate::source::MAX_PLAYBACK_GAP_S;
        if t_s - render_t > gap || render_t - t_s > gap + self.period_s {
            (self.t0_s, self.next) = (Some(t_s), 0);
            return None;
        }
        (render_t < t_s).then(|| {
            self.next += 1;
            render_t
        })
    }
}

/// When a frame is made and seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameTime {
    /// Rendered at, s (it sees only the samples received before).
    pub render_t_s: f64,
    /// Seen at: the render time plus the display latency, s.
    pub display_t_s: f64,
}

/// A display frame as drawn: when it is seen, the pose it is drawn with and the position
/// the system uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplayFrame {
    /// Which of the visitor's runs drew it (eval runs several trackers in one pass).
    pub run: usize,
    /// Display time, s.
    pub t_display_s: f64,
    /// The drawn `ned_from_sensor` (predicted to the display time).
    pub q: DQuat,
    /// The position used, if any.
    pub position: Option<Geodetic>,
    /// The tracker's registration-error bound for it, where it is measured.
    pub bound: Option<sightline_core::bound::Bound>,
}

/// A display frame with the truth of its moment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatchedFrame {
    /// The frame.
    pub frame: DisplayFrame,
    /// The true orientation at its display time (slerped between truth samples).
    pub true_q: DQuat,
    /// The true position (the later sample's, else the earlier's).
    pub true_position: Option<Geodetic>,
}

/// A truth sample as the matcher keeps it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct TruthPoint {
    t_s: f64,
    q: DQuat,
    position: Option<Geodetic>,
}

/// Display frames waiting for the truth of their display time (the module docs).
#[derive(Clone, Debug, Default)]
pub struct TruthMatcher {
    pending: VecDeque<DisplayFrame>,
    prev: Option<TruthPoint>,
}

impl TruthMatcher {
    /// A frame made, to be matched.
    pub fn frame(&mut self, frame: DisplayFrame) {
        self.pending.push_back(frame);
    }

    /// A truth sample at `t_s`: the frames it completes, in order, appended to `out`.
    pub fn truth(
        &mut self,
        t_s: f64,
        q: DQuat,
        position: Option<Geodetic>,
        out: &mut Vec<MatchedFrame>,
    ) {
        if let Some(prev) = self.prev {
            while let Some(f) = self.pending.front().copied() {
                if f.t_display_s > t_s {
                    break;
                }
                self.pending.pop_front();
                if f.t_display_s < prev.t_s || t_s <= prev.t_s {
                    continue;
                }
                let a = (f.t_display_s - prev.t_s) / (t_s - prev.t_s);
                out.push(MatchedFrame {
                    frame: f,
                    true_q: prev.q.slerp(q, a),
                    true_position: position.or(prev.position),
                });
            }
        } else {
            // Frames shown before the first truth sample cannot be matched.
            while self.pending.front().is_some_and(|f| f.t_display_s <= t_s) {
                self.pending.pop_front();
            }
        }
        self.prev = Some(TruthPoint { t_s, q, position });
    }

    /// Whether a truth sample has been seen.
    #[must_use]
    pub fn has_truth(&self) -> bool {
        self.prev.is_some()
    }
}

/// Where the walk is, for the visitor.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Context {
    /// The last `movement 0|1` event's phase; `None` before the first (BROAD marks its
    /// scored phases so; other logs have none and are scored whole).
    pub movement: Option<bool>,
    /// Whether a truth sample has been read.
    pub has_truth: bool,
}

impl Context {
    /// Whether this moment is scored: in a `movement 1` phase, or anywhere in a log that
    /// marks none.
    #[must_use]
    pub fn scored_phase(&self) -> bool {
        self.movement.unwrap_or(true)
    }
}

/// One record of the log.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record<'a> {
    /// Its line in the file, from 1.
    pub line: u64,
    /// Its time, s.
    pub t_s: f64,
    /// What it holds.
    pub sample: &'a Sample,
}

/// What to do with a log, record by record.
pub trait Visitor {
    /// What can stop the walk.
    type Error: From<LogError>;

    /// A display frame is rendered now (before the record at hand). Frames to be matched
    /// with the truth of their display time go into `to_match`.
    fn frame(
        &mut self,
        _time: FrameTime,
        _context: &Context,
        _to_match: &mut Vec<DisplayFrame>,
    ) -> Result<(), Self::Error> {
        Ok(())
    }

    /// A frame with the truth of its display time.
    fn matched(&mut self, _frame: &MatchedFrame, _context: &Context) -> Result<(), Self::Error> {
        Ok(())
    }

    /// A record, after the frames rendered before it and the frames its truth completes.
    fn record(&mut self, record: &Record<'_>, context: &Context) -> Result<(), Self::Error>;

    /// Whether the visitor has all it wants (the walk then stops).
    fn done(&self) -> bool {
        false
    }
}

/// What a display's latency may be, from a frame's render to its being seen, ms
/// (`--display-latency-ms` of `view`, `replay` and `eval`).
pub const DISPLAY_LATENCY_RANGE_MS: std::ops::RangeInclusive<f64> = 0.0..=9_999.0;

/// A display's latency where none is given: one frame's period at `rate_hz`, within
/// [`DISPLAY_LATENCY_RANGE_MS`], ms.
#[must_use]
pub fn default_display_latency_ms(rate_hz: f64) -> f64 {
    (1000.0 / rate_hz).clamp(*DISPLAY_LATENCY_RANGE_MS.start(), *DISPLAY_LATENCY_RANGE_MS.end())
}

/// How the walk makes display frames.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FrameOptions {
    /// Display frames per second; `None`: no frames.
    pub rate_hz: Option<f64>,
    /// From rendering a frame to its being seen, s.
    pub display_latency_s: f64,
}

/// What a walk read.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Walk {
    /// Records read and decoded.
    pub records: u64,
    /// Lines that did not parse or decode (each handed to the bad-line callback).
    pub bad_lines: u64,
    /// Time of the first record, s (NaN: none).
    pub first_t_s: f64,
    /// Time of the last record, s.
    pub last_t_s: f64,
    /// The log ended in a cut-off line or a gzip stream without its end.
    pub truncated: bool,
}

impl Walk {
    /// The time the log spans, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        if self.first_t_s.is_finite() { self.last_t_s - self.first_t_s } else { 0.0 }
    }
}

/// Records between reports of progress.
const PROGRESS_EVERY: u64 = 1 << 16;

/// Logs shorter than this are not worth a progress report, s of log time.
pub const PROGRESS_AFTER_S: f64 = 60.0;

/// A log and, where given, the truth and events of a second one, merged by time.
struct Merged {
    main: DecodeAhead,
    side: Option<LogReader>,
    main_next: Option<Result<(u64, f64, Sample), LogError>>,
    side_next: Option<(u64, f64, Sample)>,
}

impl Merged {
    /// The next item in time: the main log's, or the second log's truth or event where
    /// it comes first (the second log's bad lines go to `watch`).
    fn next(&mut self, watch: &mut dyn Watch) -> Option<Result<(u64, f64, Sample), LogError>> {
        if self.main_next.is_none() {
            self.main_next = self.main.next_sample();
        }
        if let Some(side) = self.side.as_mut()
            && self.side_next.is_none()
        {
            self.side_next = loop {
                match side.next_sample() {
                    Some(Ok(item @ (_, _, Sample::Truth(_) | Sample::Event(_)))) => {
                        break Some(item);
                    }
                    Some(Ok(_)) => {}
                    Some(Err(e)) => watch.bad_line(&e),
                    None => break None,
                }
            };
        }
        let side_first = match (&self.main_next, &self.side_next) {
            (Some(Ok((_, t, _))), Some((_, side_t, _))) => side_t <= t,
            (None, Some(_)) => true,
            _ => false,
        };
        if side_first { self.side_next.take().map(Ok) } else { self.main_next.take() }
    }
}

/// Walk the log at `path` once with `visitor`. Each bad line is told to `watch` and the
/// walk goes on; progress (bytes of the file read) is told once the log has passed
/// [`PROGRESS_AFTER_S`].
pub fn walk<V: Visitor>(
    path: &Path,
    frames: FrameOptions,
    visitor: &mut V,
    watch: &mut dyn Watch,
) -> Result<Walk, V::Error> {
    walk_with_truth(path, None, frames, visitor, watch)
}

/// [`walk`], with the truth and events of a second log (`--truth LOG`: a test rig's, or
/// a trial's own log, beside a MAVLink `.tlog` that has none) merged in by time; its
/// other records are not read.
pub fn walk_with_truth<V: Visitor>(
    path: &Path,
    truth: Option<&Path>,
    frames: FrameOptions,
    visitor: &mut V,
    watch: &mut dyn Watch,
) -> Result<Walk, V::Error> {
    let mut reader = Merged {
        main: LogReader::open(path)?.decode_ahead()?,
        side: truth.map(LogReader::open).transpose()?,
        main_next: None,
        side_next: None,
    };
    let mut walk = Walk { first_t_s: f64::NAN, ..Walk::default() };
    let mut clock = frames.rate_hz.filter(|r| r.is_finite() && *r > 0.0).map(FrameClock::new);
    let mut context = Context::default();
    let mut matcher = TruthMatcher::default();
    let (mut to_match, mut matched) = (Vec::new(), Vec::new());
    let report = |reader: &Merged, watch: &mut dyn Watch| {
        if let (done, Some(size)) = reader.main.position() {
            watch.progress(done as f64, size as f64);
        }
    };
    while !visitor.done() {
        let Some(item) = reader.next(watch) else {
            break;
        };
        let (line, t_s, sample) = match item {
            Ok(r) => r,
            Err(e) => {
                walk.bad_lines += 1;
                watch.bad_line(&e);
                continue;
            }
        };
        walk.records += 1;
        if !walk.first_t_s.is_finite() {
            walk.first_t_s = t_s;
        }
        walk.last_t_s = t_s;
        if walk.records.is_multiple_of(PROGRESS_EVERY) && walk.duration_s() > PROGRESS_AFTER_S {
            report(&reader, watch);
        }
        if let Some(clock) = clock.as_mut() {
            while let Some(render_t_s) = clock.next_before(t_s) {
                let time =
                    FrameTime { render_t_s, display_t_s: render_t_s + frames.display_latency_s };
                to_match.clear();
                visitor.frame(time, &context, &mut to_match)?;
                for f in &to_match {
                    matcher.frame(*f);
                }
            }
        }
        match &sample {
            Sample::Event(e) if e.kind == "movement" => {
                context.movement = Some(e.args.trim() == "1");
            }
            Sample::Truth(truth) => {
                context.has_truth = true;
                matched.clear();
                matcher.truth(t_s, truth.ned_from_sensor, truth.position, &mut matched);
                for m in &matched {
                    visitor.matched(m, &context)?;
                }
            }
            _ => {}
        }
        visitor.record(&Record { line, t_s, sample: &sample }, &context)?;
    }
    walk.truncated = reader.main.truncated();
    if walk.duration_s() > PROGRESS_AFTER_S {
        report(&reader, watch);
    }
    Ok(walk)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames_before(clock: &mut FrameClock, t_s: f64) -> Vec<f64> {
        std::iter::from_fn(|| clock.next_before(t_s)).take(1000).collect()
    }

    #[test]
    fn frames_fill_the_log_but_not_a_silence_past_a_minute() {
        let mut clock = FrameClock::new(10.0);
        assert!(frames_before(&mut clock, 0.0).is_empty());
        assert_eq!(frames_before(&mut clock, 0.25).len(), 3);
        // 30 s without a sample: its 300 frames are made (each sees the last estimate).
        assert_eq!(frames_before(&mut clock, 30.25).len(), 300);
        // A clock that jumped (1e12 s: 6·10¹³ frames at 60 Hz, a replay that never ended):
        // none for the gap, and they start again from the first sample after it.
        assert!(frames_before(&mut clock, 1e12).is_empty());
        let after = frames_before(&mut clock, 1e12 + 0.15);
        assert_eq!(after, vec![1e12, 1e12 + 0.1]);
        // Past what a frame index holds, and back again.
        assert!(frames_before(&mut clock, 1e308).is_empty());
        assert!(frames_before(&mut clock, 5.0).is_empty());
        assert_eq!(frames_before(&mut clock, 5.25).len(), 3);
        // A frame every 100 s (slower than a gap): one per 100 s, whatever the samples.
        let mut slow = FrameClock::new(0.01);
        let made: usize = (0..=1000).map(|k| frames_before(&mut slow, f64::from(k)).len()).sum();
        assert_eq!(made, 10);
    }
}
