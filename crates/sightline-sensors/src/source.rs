//! Sources: serial devices, a session log and the simulated rig behind one interface that
//! yields time-ordered samples — what the fusion worker drains.
//!
//! Every source answers by a deadline ([`Source::next_sample`]): a sample, nothing yet
//! (idle), the end, or an error naming where. So a consumer is never stuck on a silent
//! device or a paused log: the fusion worker stops within one wait whatever its source
//! is doing. A log or the simulator can run as fast as possible (replay, evaluation) or
//! paced to the wall clock (the viewer), with pause, seek and speed.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::Timed;
use super::codec::{self, PayloadError};
use super::log::{LogError, LogReader};
use super::serial::{DeviceConfig, DeviceKind, DeviceStatus, RawLine, SessionClock};

/// How long a device line may wait for earlier-stamped lines from other devices, seconds:
/// each reader thread stamps its own lines at reception, so lines reach the consumer
/// slightly out of order; held this long, they are handed out in time order.
pub const REORDER_S: f64 = 0.05;

/// A record a source could not decode; the source goes on after it.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// A log's line (the error names the file and line).
    #[error(transparent)]
    Log(#[from] LogError),
    /// A device's line that passed its reader but did not decode.
    #[error("{device}: {reason}")]
    Device {
        /// The device's kind (`gps`, `compass`, `imu`).
        device: &'static str,
        /// What is wrong.
        reason: PayloadError,
    },
}

/// What a source gave by the deadline.
#[derive(Debug)]
pub enum Next {
    /// The next sample in time order.
    Sample(Timed),
    /// Nothing by the deadline: a paced source waiting for its time, a paused one, a
    /// silent device. Ask again.
    Idle,
    /// The source has ended; nothing more will come.
    Ended,
    /// A record that did not decode; the source goes on after it.
    Error(SourceError),
}

/// Something that yields samples in time order.
pub trait Source: Send {
    /// The next sample, waiting at most until about `deadline`.
    fn next_sample(&mut self, deadline: Instant) -> Next;

    /// What it is, for the status panel.
    fn describe(&self) -> String;

    /// The last sample handed out as it was received — its stream and payload — where
    /// the source has it (devices: the line as read), for a recording to keep.
    fn last_raw(&self) -> Option<(&str, &str)> {
        None
    }

    /// The next sample however long it takes, `None` once the source has ended: for
    /// consumers that run a recorded or simulated source as fast as it goes.
    fn next_blocking(&mut self) -> Option<Result<Timed, SourceError>> {
        loop {
            match self.next_sample(Instant::now() + Duration::from_millis(100)) {
                Next::Sample(s) => return Some(Ok(s)),
                Next::Error(e) => return Some(Err(e)),
                Next::Ended => return None,
                Next::Idle => {}
            }
        }
    }
}

/// Shared playback controls for a paced source (the panel holds a clone).
#[derive(Debug)]
pub struct Playback {
    paused: AtomicBool,
    speed_bits: AtomicU64,
    seek_s: Mutex<Option<f64>>,
    /// The source's current time, for the panel (f64 bits).
    position_bits: AtomicU64,
}

impl Default for Playback {
    fn default() -> Self {
        Self {
            paused: AtomicBool::new(false),
            speed_bits: AtomicU64::new(1f64.to_bits()),
            seek_s: Mutex::new(None),
            position_bits: AtomicU64::new(0f64.to_bits()),
        }
    }
}

impl Playback {
    /// Pause or resume.
    pub fn set_paused(&self, paused: bool) {
        self.paused.store(paused, Ordering::Relaxed);
    }

    /// Whether paused.
    #[must_use]
    pub fn paused(&self) -> bool {
        self.paused.load(Ordering::Relaxed)
    }

    /// Playback speed (1 = real time); clamped to 1/64..=64.
    pub fn set_speed(&self, speed: f64) {
        let s = if speed.is_finite() { speed.clamp(1.0 / 64.0, 64.0) } else { 1.0 };
        self.speed_bits.store(s.to_bits(), Ordering::Relaxed);
    }

    /// The playback speed.
    #[must_use]
    pub fn speed(&self) -> f64 {
        f64::from_bits(self.speed_bits.load(Ordering::Relaxed))
    }

    /// Jump to time `t_s` (forward or back).
    pub fn seek(&self, t_s: f64) {
        if let Ok(mut s) = self.seek_s.lock() {
            *s = Some(t_s);
        }
    }

    fn take_seek(&self) -> Option<f64> {
        self.seek_s.lock().ok().and_then(|mut s| s.take())
    }

    /// The time of the last sample handed out.
    #[must_use]
    pub fn position_s(&self) -> f64 {
        f64::from_bits(self.position_bits.load(Ordering::Relaxed))
    }
}

/// How fast a recorded or simulated source runs.
#[derive(Clone, Debug)]
pub enum Pace {
    /// As fast as the consumer takes samples.
    AsFastAsPossible,
    /// Paced to the wall clock, under these controls.
    RealTime(Arc<Playback>),
}

/// The longest silence in a recording that real-time playback waits out, s of source
/// time: past it (a device switched off, a clock that jumped, either way), the next
/// sample plays at once and the mapping starts again from it.
pub const MAX_PLAYBACK_GAP_S: f64 = 60.0;

/// Maps source time to wall time for [`Pace::RealTime`] (a log's source and the simulated
/// rig's share it).
pub struct Pacer {
    pace: Pace,
    /// (wall instant, source time, speed) the mapping started from.
    anchor: Option<(Instant, f64, f64)>,
    /// The source time of the last sample that was due.
    last_due_s: f64,
}

impl Pacer {
    /// A pacer for `pace`.
    #[must_use]
    pub fn new(pace: Pace) -> Self {
        Self { pace, anchor: None, last_due_s: f64::NAN }
    }

    /// A seek the controls asked for, source time, s.
    #[must_use]
    pub fn seek_request(&self) -> Option<f64> {
        match &self.pace {
            Pace::RealTime(p) => p.take_seek(),
            Pace::AsFastAsPossible => None,
        }
    }

    /// Wait until sample time `t_s` is due, but not past `deadline`: whether it is due
    /// (at once when not paced).
    pub fn due(&mut self, t_s: f64, deadline: Instant) -> bool {
        let Pace::RealTime(p) = &self.pace else {
            return true;
        };
        p.position_bits.store(t_s.to_bits(), Ordering::Relaxed);
        loop {
            let now = Instant::now();
            if p.paused() {
                self.anchor = None;
                if now >= deadline {
                    return false;
                }
                std::thread::sleep((deadline - now).min(Duration::from_millis(5)));
                continue;
            }
            let speed = p.speed();
            if (t_s - self.last_due_s).abs() > MAX_PLAYBACK_GAP_S {
                self.anchor = None;
            }
            let (wall, t0, s) = *self.anchor.get_or_insert((now, t_s, speed));
            if (s - speed).abs() > 1e-12 {
                self.anchor = None;
                continue;
            }
            // A time past what an Instant can hold is due at once, as after a gap.
            let ahead = ((t_s - t0) / speed).max(0.0);
            let due = Duration::try_from_secs_f64(ahead).ok().and_then(|d| wall.checked_add(d));
            let Some(due) = due.filter(|due| *due > now) else {
                self.last_due_s = t_s;
                return true;
            };
            if deadline <= now {
                return false;
            }
            // Sleep in short slices so pause and speed changes take effect promptly.
            std::thread::sleep((due.min(deadline) - now).min(Duration::from_millis(20)));
        }
    }

    /// Start the mapping again from the next sample (after a seek).
    pub fn reset(&mut self) {
        self.anchor = None;
        self.last_due_s = f64::NAN;
    }
}

/// Records skipped or simulator steps taken between looks at the clock while seeking.
pub const SEEK_SLICE: u32 = 4096;

/// A session log as a source.
pub struct LogSource {
    path: std::path::PathBuf,
    reader: LogReader,
    pacer: Pacer,
    last_t_s: f64,
    /// The next sample, read but not yet due.
    pending: Option<Timed>,
    /// A seek in progress: records before this time are skipped.
    skip_until: Option<f64>,
}

impl LogSource {
    /// Open a log.
    pub fn open(path: &std::path::Path, pace: Pace) -> Result<Self, LogError> {
        Ok(Self {
            path: path.to_owned(),
            reader: LogReader::open(path)?,
            pacer: Pacer::new(pace),
            last_t_s: f64::NEG_INFINITY,
            pending: None,
            skip_until: None,
        })
    }

    /// The log's header value for `key`.
    #[must_use]
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.reader.meta(key)
    }

    /// Read the next sample to hand out into `pending`; `Some` when there is something
    /// else to say (the end, an error, or the deadline passed while seeking).
    fn read(&mut self, deadline: Instant) -> Option<Next> {
        let mut skipped = 0u32;
        loop {
            let record = match self.reader.next_record() {
                None => return Some(Next::Ended),
                Some(Err(e)) => return Some(Next::Error(e.into())),
                Some(Ok(r)) => r,
            };
            if let Some(target) = self.skip_until {
                if record.t_s < target {
                    skipped += 1;
                    if skipped.is_multiple_of(SEEK_SLICE) && Instant::now() >= deadline {
                        return Some(Next::Idle);
                    }
                    continue;
                }
                self.skip_until = None;
            }
            let (t_s, line) = (record.t_s, record.line);
            let decoded = record.sample();
            self.last_t_s = t_s;
            return match decoded {
                Ok(sample) => {
                    self.pending = Some(Timed { t_s, sample });
                    None
                }
                Err(reason) => Some(Next::Error(SourceError::Log(LogError::Line {
                    path: self.path.display().to_string(),
                    line,
                    reason: reason.into(),
                }))),
            };
        }
    }
}

impl Source for LogSource {
    fn next_sample(&mut self, deadline: Instant) -> Next {
        if let Some(target) = self.pacer.seek_request() {
            if target < self.last_t_s {
                // Back: read again from the start (logs stream; there is no index).
                match LogReader::open(&self.path) {
                    Ok(r) => self.reader = r,
                    Err(e) => return Next::Error(e.into()),
                }
                self.last_t_s = f64::NEG_INFINITY;
            }
            self.pending = None;
            self.skip_until = Some(target);
            self.pacer.reset();
        }
        if self.pending.is_none()
            && let Some(next) = self.read(deadline)
        {
            return next;
        }
        let Some(t_s) = self.pending.as_ref().map(|p| p.t_s) else {
            return Next::Idle;
        };
        if !self.pacer.due(t_s, deadline) {
            return Next::Idle;
        }
        self.pending.take().map_or(Next::Idle, Next::Sample)
    }

    fn describe(&self) -> String {
        format!("log {}", self.path.display())
    }
}

/// A running device reader.
pub struct DeviceReader {
    /// The device.
    pub config: DeviceConfig,
    /// Its status, updated by the reader thread.
    pub status: Arc<Mutex<DeviceStatus>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl DeviceReader {
    /// Start a named reader thread (`sightline-gps`, ...) that sends lines to `tx`.
    pub fn spawn(
        config: DeviceConfig,
        clock: SessionClock,
        tx: SyncSender<RawLine>,
    ) -> std::io::Result<Self> {
        let status = Arc::new(Mutex::new(DeviceStatus::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = std::thread::Builder::new()
            .name(format!("sightline-{}", config.kind.name()))
            .spawn({
                let (config, status, stop) = (config.clone(), status.clone(), stop.clone());
                move || {
                    if config.kind == DeviceKind::Mavlink {
                        super::mavlink_link::run(&config, clock, &tx, &status, &stop);
                    } else {
                        super::serial::run(&config, clock, &tx, &status, &stop);
                    }
                }
            })?;
        Ok(Self { config, status, stop, thread: Some(thread) })
    }

    /// A copy of the current status.
    #[must_use]
    pub fn status(&self) -> DeviceStatus {
        self.status.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Stop the thread and wait for it.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for DeviceReader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// Serial devices as a source: lines in reception order across devices (held for
/// [`REORDER_S`] so a slower thread's earlier line is not overtaken).
pub struct DeviceSource {
    readers: Vec<DeviceReader>,
    rx: Receiver<RawLine>,
    clock: SessionClock,
    /// Lines received and not yet handed out, in the order they arrived.
    pending: Vec<RawLine>,
    /// The line last handed out as a sample.
    last: Option<RawLine>,
}

impl DeviceSource {
    /// Start a reader per device.
    pub fn start(devices: &[DeviceConfig]) -> std::io::Result<Self> {
        let clock = SessionClock::start();
        let (tx, rx) = super::serial::channel(4096);
        let readers = devices
            .iter()
            .map(|d| DeviceReader::spawn(d.clone(), clock, tx.clone()))
            .collect::<Result<_, _>>()?;
        Ok(Self { readers, rx, clock, pending: Vec::new(), last: None })
    }

    /// Each device's status.
    #[must_use]
    pub fn status(&self) -> Vec<(DeviceConfig, DeviceStatus)> {
        self.readers.iter().map(|r| (r.config.clone(), r.status())).collect()
    }

    /// Each device's status as its reader thread keeps it: handles that stay valid
    /// after the source has moved to the fusion worker (the panel reads them).
    #[must_use]
    pub fn status_handles(&self) -> Vec<(DeviceConfig, Arc<Mutex<DeviceStatus>>)> {
        self.readers.iter().map(|r| (r.config.clone(), Arc::clone(&r.status))).collect()
    }

    /// Seconds on the session clock the samples are stamped with.
    #[must_use]
    pub fn now_s(&self) -> f64 {
        self.clock.now_s()
    }
}

/// What waiting for a device line gave.
#[derive(Clone, Debug, PartialEq)]
pub enum LineWait {
    /// The next line in time order.
    Line(RawLine),
    /// Nothing is due yet.
    Idle,
    /// Every reader has stopped and nothing is left.
    Ended,
}

impl DeviceSource {
    /// The next line in time order, waiting until about `deadline`. A line is handed out
    /// once [`REORDER_S`] has passed since its reception, so that no other device's
    /// earlier line can still arrive after it; lines of one time keep their order.
    pub fn next_line(&mut self, deadline: Instant) -> LineWait {
        loop {
            let ready_before = self.clock.now_s() - REORDER_S;
            if let Some(k) = self
                .pending
                .iter()
                .enumerate()
                .filter(|(_, l)| l.t_s <= ready_before)
                .min_by(|a, b| a.1.t_s.total_cmp(&b.1.t_s))
                .map(|(k, _)| k)
            {
                return LineWait::Line(self.pending.remove(k));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return LineWait::Idle;
            }
            match self.rx.recv_timeout(left.min(Duration::from_millis(10))) {
                Ok(line) => self.pending.push(line),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    if self.pending.is_empty() {
                        return LineWait::Ended;
                    }
                }
            }
        }
    }

    /// Stop the readers and hand out every line still held, in time order.
    #[must_use]
    pub fn finish(mut self) -> Vec<RawLine> {
        for r in std::mem::take(&mut self.readers) {
            r.stop();
        }
        while let Ok(line) = self.rx.try_recv() {
            self.pending.push(line);
        }
        let mut rest = std::mem::take(&mut self.pending);
        rest.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        rest
    }
}

/// A device line decoded.
fn decode(line: &RawLine) -> Result<Timed, SourceError> {
    codec::decode(line.t_s, line.stream, &line.payload)
        .map(|sample| Timed { t_s: line.t_s, sample })
        .map_err(|reason| SourceError::Device { device: DeviceKind::name(line.kind), reason })
}

impl Source for DeviceSource {
    fn next_sample(&mut self, deadline: Instant) -> Next {
        match self.next_line(deadline) {
            LineWait::Line(line) => {
                let decoded = decode(&line);
                self.last = Some(line);
                match decoded {
                    Ok(t) => Next::Sample(t),
                    Err(e) => Next::Error(e),
                }
            }
            LineWait::Idle => Next::Idle,
            LineWait::Ended => Next::Ended,
        }
    }

    fn last_raw(&self) -> Option<(&str, &str)> {
        self.last.as_ref().map(|l| (l.stream, l.payload.as_str()))
    }

    fn describe(&self) -> String {
        let ports: Vec<String> = self
            .readers
            .iter()
            .map(|r| format!("{} {}", r.config.kind.name(), r.config.port))
            .collect();
        format!("devices {}", ports.join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real_time_playback_waits_out_a_short_silence_and_skips_a_long_one() {
        let mut pacer = Pacer::new(Pace::RealTime(Arc::new(Playback::default())));
        let soon = || Instant::now() + Duration::from_millis(2);
        assert!(pacer.due(0.0, soon()));
        // 0.5 s on: not due within 2 ms.
        assert!(!pacer.due(0.5, soon()));
        // A clock that jumped (logs that panicked the playback: 0 then 1e19 s, or 1e300,
        // past what an Instant holds): played at once.
        for jump in [1e19, 1e300, 1e12] {
            assert!(pacer.due(jump, soon()), "{jump}");
        }
        // The mapping starts again from the jump: half a second on is not due at once.
        assert!(!pacer.due(1e12 + 0.5, soon()));
        // A minute's silence or less is waited out.
        let mut pacer = Pacer::new(Pace::RealTime(Arc::new(Playback::default())));
        assert!(pacer.due(100.0, soon()));
        assert!(!pacer.due(100.0 + MAX_PLAYBACK_GAP_S, soon()));
    }
}
