//! Sources: serial devices, a session log and the simulated rig behind one interface that
//! yields time-ordered samples — what the fusion worker drains.
//!
//! A log or the simulator can run as fast as possible (replay, evaluation) or paced to
//! the wall clock (the viewer), with pause, seek and speed.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::log::{LogReader, Record, Sample};
use super::serial::{DeviceConfig, DeviceReader, DeviceStatus, RawLine, SessionClock};
use super::simulate::{Rig, SimRecord};

/// A sample and its time, seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Timed {
    /// Time, seconds on the source's clock.
    pub t_s: f64,
    /// What was received.
    pub sample: Sample,
}

/// Something that yields samples in time order.
pub trait Source: Send {
    /// The next sample, or `None` when the source has ended. A record that does not
    /// decode is an `Err` naming where it was; the source goes on after it.
    fn next_sample(&mut self) -> Option<Result<Timed, String>>;

    /// What it is, for the status panel.
    fn describe(&self) -> String;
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
        let s = if speed.is_finite() {
            speed.clamp(1.0 / 64.0, 64.0)
        } else {
            1.0
        };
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

/// Maps source time to wall time for [`Pace::RealTime`].
struct Pacer {
    pace: Pace,
    anchor: Option<(Instant, f64, f64)>,
}

impl Pacer {
    fn new(pace: Pace) -> Self {
        Self { pace, anchor: None }
    }

    fn seek_request(&self) -> Option<f64> {
        match &self.pace {
            Pace::RealTime(p) => p.take_seek(),
            Pace::AsFastAsPossible => None,
        }
    }

    /// Wait until sample time `t_s` is due (returns at once when not paced).
    fn wait_for(&mut self, t_s: f64) {
        let Pace::RealTime(p) = &self.pace else {
            return;
        };
        p.position_bits.store(t_s.to_bits(), Ordering::Relaxed);
        loop {
            if p.paused() {
                self.anchor = None;
                std::thread::sleep(Duration::from_millis(5));
                continue;
            }
            let speed = p.speed();
            let (wall, t0, s) = *self.anchor.get_or_insert((Instant::now(), t_s, speed));
            if (s - speed).abs() > 1e-12 {
                self.anchor = None;
                continue;
            }
            let due = wall + Duration::from_secs_f64(((t_s - t0) / speed).max(0.0));
            let now = Instant::now();
            if due <= now {
                return;
            }
            // Sleep in short slices so pause and speed changes take effect promptly.
            std::thread::sleep((due - now).min(Duration::from_millis(20)));
        }
    }

    fn reset(&mut self) {
        self.anchor = None;
    }
}

/// A session log as a source.
pub struct LogSource {
    path: std::path::PathBuf,
    reader: LogReader,
    pacer: Pacer,
    last_t_s: f64,
}

impl LogSource {
    /// Open a log.
    pub fn open(path: &std::path::Path, pace: Pace) -> Result<Self, super::log::LogError> {
        Ok(Self {
            path: path.to_owned(),
            reader: LogReader::open(path)?,
            pacer: Pacer::new(pace),
            last_t_s: f64::NEG_INFINITY,
        })
    }

    /// The log's header value for `key`.
    #[must_use]
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.reader.meta(key)
    }
}

impl Source for LogSource {
    fn next_sample(&mut self) -> Option<Result<Timed, String>> {
        let mut skip_until = None;
        if let Some(target) = self.pacer.seek_request() {
            if target < self.last_t_s {
                // Back: read again from the start (logs stream; there is no index).
                match LogReader::open(&self.path) {
                    Ok(r) => self.reader = r,
                    Err(e) => return Some(Err(e.to_string())),
                }
            }
            skip_until = Some(target);
            self.pacer.reset();
        }
        loop {
            let record = match self.reader.next_record()? {
                Ok(r) => r,
                Err(e) => return Some(Err(e.to_string())),
            };
            if skip_until.is_some_and(|t| record.t_s < t) {
                continue;
            }
            let (t_s, line) = (record.t_s, record.line);
            let sample = record.sample();
            self.last_t_s = t_s;
            self.pacer.wait_for(t_s);
            return Some(
                sample
                    .map(|sample| Timed { t_s, sample })
                    .map_err(|e| format!("{}:{line}: {e}", self.path.display())),
            );
        }
    }

    fn describe(&self) -> String {
        format!("log {}", self.path.display())
    }
}

fn decode(t_s: f64, stream: &str, payload: &str) -> Result<Timed, String> {
    let record = Record {
        line: 0,
        t_s,
        stream,
        payload,
    };
    record.sample().map(|sample| Timed { t_s, sample })
}

/// The simulated rig as a source (the same samples `sightline simulate` writes).
pub struct SimSource {
    rig: Rig,
    buffer: std::collections::VecDeque<SimRecord>,
    scratch: Vec<SimRecord>,
    pacer: Pacer,
    done: bool,
}

impl SimSource {
    /// A source stepping `rig`.
    #[must_use]
    pub fn new(rig: Rig, pace: Pace) -> Self {
        Self {
            rig,
            buffer: std::collections::VecDeque::new(),
            scratch: Vec::with_capacity(8),
            pacer: Pacer::new(pace),
            done: false,
        }
    }
}

impl Source for SimSource {
    fn next_sample(&mut self) -> Option<Result<Timed, String>> {
        while self.buffer.is_empty() {
            if self.done {
                return None;
            }
            self.scratch.clear();
            self.done = !self.rig.step(&mut self.scratch);
            self.buffer.extend(self.scratch.drain(..));
        }
        let (t_s, stream, payload) = self.buffer.pop_front()?;
        self.pacer.wait_for(t_s);
        Some(decode(t_s, stream, &payload))
    }

    fn describe(&self) -> String {
        "simulated rig".to_owned()
    }
}

/// Serial devices as a source: lines in reception order across devices (held for
/// [`super::record::REORDER_S`] so a slower thread's earlier line is not overtaken).
pub struct DeviceSource {
    readers: Vec<DeviceReader>,
    rx: Receiver<RawLine>,
    clock: SessionClock,
    pending: Vec<RawLine>,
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
        Ok(Self {
            readers,
            rx,
            clock,
            pending: Vec::new(),
        })
    }

    /// Each device's status.
    #[must_use]
    pub fn status(&self) -> Vec<(DeviceConfig, DeviceStatus)> {
        self.readers
            .iter()
            .map(|r| (r.config.clone(), r.status()))
            .collect()
    }

    /// Each device's status as its reader thread keeps it: handles that stay valid
    /// after the source has moved to the fusion worker (the panel reads them).
    #[must_use]
    pub fn status_handles(&self) -> Vec<(DeviceConfig, Arc<Mutex<DeviceStatus>>)> {
        self.readers
            .iter()
            .map(|r| (r.config.clone(), Arc::clone(&r.status)))
            .collect()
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
    /// The next line in time order, waiting at most about `wait`. A line is handed out
    /// once [`super::record::REORDER_S`] has passed since its reception, so that no
    /// other device's earlier line can still arrive after it.
    pub fn next_line(&mut self, wait: Duration) -> LineWait {
        let until = std::time::Instant::now() + wait;
        loop {
            let ready_before = self.clock.now_s() - super::record::REORDER_S;
            if let Some(k) = self
                .pending
                .iter()
                .enumerate()
                .filter(|(_, l)| l.t_s <= ready_before)
                .min_by(|a, b| a.1.t_s.total_cmp(&b.1.t_s))
                .map(|(k, _)| k)
            {
                return LineWait::Line(self.pending.swap_remove(k));
            }
            let left = until.saturating_duration_since(std::time::Instant::now());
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

impl Source for DeviceSource {
    fn next_sample(&mut self) -> Option<Result<Timed, String>> {
        loop {
            match self.next_line(Duration::from_millis(100)) {
                LineWait::Line(line) => {
                    return Some(
                        decode(line.t_s, line.stream, &line.payload)
                            .map_err(|e| format!("{}: {e}", line.kind.name())),
                    );
                }
                LineWait::Idle => {}
                LineWait::Ended => return None,
            }
        }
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
