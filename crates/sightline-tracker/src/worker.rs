//! The fusion worker: a named thread that drains a source, steps the tracker at the gyro
//! rate and publishes the latest estimate wait-free (a triple buffer) to the render
//! thread. Commands (mode, gains, profile) arrive through a bounded queue and take
//! effect between samples. Per sample it neither allocates nor waits on a lock: the tracker works
//! in place and publishing copies one `Estimate` into the buffer. Each estimate is
//! published with the wall time it was made, so the render thread knows how old the
//! newest sample is when its frame is shown.
//!
//! It also keeps the orientation of the last [`HISTORY_S`] seconds ([`History`], one
//! entry every [`HISTORY_STEP_S`]), for a picture that shows an earlier moment: a video
//! camera's frame is drawn with the pose at its exposure (issue 16). The worker never
//! waits for it: it hands its new entries over with `try_lock`, keeping them for the
//! next sample when the reader holds the lock.
//!
//! An optional tap hands a copy of every sample to the render thread (the panel's plots,
//! sensor status and live calibration) through a bounded queue; when the reader falls
//! behind, samples are dropped from the tap (counted), never from the tracker.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{Estimate, FilterKind, Mode, PaperGains, Tracker, TrackerConfig};
use sightline_core::profile::Profile;
use sightline_sensors::Timed;
use sightline_sensors::source::{Next, Source, SourceError};

/// What the render thread (or the panel) may ask of the worker.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Report another mode (instant; the filter is not disturbed).
    SetMode(Mode),
    /// New paper-filter gains.
    SetGains(PaperGains),
    /// A new calibration profile.
    SetProfile(Box<Profile>),
    /// Another stabilizing filter: the tracker starts again with it (same profile,
    /// gains and mode), initializing from the next compass word.
    SetFilter(FilterKind),
}

/// How far back the history reaches, s.
pub const HISTORY_S: f64 = 2.0;
/// Its spacing, s.
pub const HISTORY_STEP_S: f64 = 0.002;
const HISTORY_LEN: usize = (HISTORY_S / HISTORY_STEP_S) as usize + 1;

/// The estimated orientation (`ned_from_sensor`) of the last seconds, in time order.
#[derive(Debug, Default)]
pub struct History {
    ring: std::collections::VecDeque<(f64, glam::DQuat)>,
}

impl History {
    /// The estimate at `t_s`, slerped between its neighbours; `None` outside what is
    /// kept.
    #[must_use]
    pub fn at(&self, t_s: f64) -> Option<glam::DQuat> {
        let k = self.ring.partition_point(|e| e.0 <= t_s);
        if k == 0 {
            return None;
        }
        let a = self.ring[k - 1];
        let Some(&b) = self.ring.get(k) else {
            return (t_s - a.0 < HISTORY_STEP_S).then_some(a.1);
        };
        let f = (t_s - a.0) / (b.0 - a.0);
        Some(a.1.slerp(b.1, f))
    }

    /// The span kept, s.
    #[must_use]
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((self.ring.front()?.0, self.ring.back()?.0))
    }

    fn push(&mut self, t_s: f64, q: glam::DQuat) {
        if self.ring.back().is_some_and(|b| t_s < b.0) {
            // Time went back (a log seeked): start again.
            self.ring.clear();
        }
        if self.ring.len() == HISTORY_LEN {
            self.ring.pop_front();
        }
        self.ring.push_back((t_s, q));
    }
}

/// An estimate and when it was published.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Published {
    /// The estimate.
    pub estimate: Estimate,
    /// Wall time it was published, s since [`Worker::epoch`].
    pub wall_s: f64,
}

/// Counters the worker keeps, readable at any time.
#[derive(Debug, Default)]
pub struct WorkerStats {
    /// Samples taken from the source.
    pub samples: AtomicU64,
    /// Records the source could not decode.
    pub source_errors: AtomicU64,
    /// Whether the source has ended.
    pub ended: AtomicBool,
    /// Samples the tap dropped because its reader fell behind.
    pub tap_dropped: AtomicU64,
    /// What the worker died of, where it panicked (a bug: the estimate froze then).
    pub died: std::sync::Mutex<Option<String>>,
}

impl WorkerStats {
    /// What the worker died of, if it did.
    #[must_use]
    pub fn died(&self) -> Option<String> {
        self.died.lock().ok().and_then(|d| d.clone())
    }
}

/// A panic's message.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    format!("the fusion worker stopped: {}", sightline_core::panic_text(panic))
}

/// How the worker ended.
#[derive(Debug)]
pub struct WorkerReport {
    /// Samples taken.
    pub samples: u64,
    /// Records that did not decode.
    pub source_errors: u64,
    /// The last of those errors.
    pub last_error: Option<SourceError>,
    /// The last estimate.
    pub last: Estimate,
}

/// A running fusion worker.
pub struct Worker {
    estimates: triple_buffer::Output<Published>,
    history: Arc<std::sync::Mutex<History>>,
    epoch: std::time::Instant,
    commands: SyncSender<Command>,
    stop: Arc<AtomicBool>,
    stats: Arc<WorkerStats>,
    thread: Option<JoinHandle<WorkerReport>>,
}

/// The longest the worker waits on its source before it looks at its commands and its
/// stop flag again: a silent device or a paused log never holds it longer.
pub const SOURCE_WAIT: Duration = Duration::from_millis(20);

/// Depth of the command queue: commands beyond it are refused, not queued.
pub const COMMAND_QUEUE: usize = 16;

impl Worker {
    /// Start a worker named `fusion` over `source`, reporting `mode`.
    pub fn spawn(
        source: Box<dyn Source>,
        config: TrackerConfig,
        mode: Mode,
    ) -> std::io::Result<Self> {
        Self::spawn_with_tap(source, config, mode, None)
    }

    /// [`Worker::spawn`], also handing every sample to `tap` (dropped and counted when
    /// it is full).
    pub fn spawn_with_tap(
        source: Box<dyn Source>,
        config: TrackerConfig,
        mode: Mode,
        tap: Option<SyncSender<Timed>>,
    ) -> std::io::Result<Self> {
        let mut tracker = Tracker::new(config);
        tracker.set_mode(mode);
        let epoch = std::time::Instant::now();
        let (input, estimates) =
            triple_buffer::triple_buffer(&Published { estimate: tracker.estimate(), wall_s: 0.0 });
        let (commands, inbox) = sync_channel(COMMAND_QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(WorkerStats::default());
        let history = Arc::new(std::sync::Mutex::new(History {
            ring: std::collections::VecDeque::with_capacity(HISTORY_LEN),
        }));
        let thread = std::thread::Builder::new().name("fusion".into()).spawn({
            let stop = Arc::clone(&stop);
            let stats = Arc::clone(&stats);
            let history = Arc::clone(&history);
            move || {
                let mut out = Publisher {
                    input,
                    epoch,
                    history,
                    pending: std::collections::VecDeque::with_capacity(HISTORY_LEN),
                    last_s: f64::NEG_INFINITY,
                };
                let body = std::panic::AssertUnwindSafe(|| {
                    run(source, tracker, &mut out, &inbox, tap.as_ref(), &stop, &stats)
                });
                std::panic::catch_unwind(body).unwrap_or_else(|panic| {
                    if let Ok(mut died) = stats.died.lock() {
                        *died = Some(panic_message(&*panic));
                    }
                    std::panic::resume_unwind(panic)
                })
            }
        })?;
        Ok(Self { estimates, history, epoch, commands, stop, stats, thread: Some(thread) })
    }

    /// The estimated orientation at `t_s` from the history (`None` outside the last
    /// [`HISTORY_S`] s).
    #[must_use]
    pub fn orientation_at(&self, t_s: f64) -> Option<glam::DQuat> {
        self.history.lock().ok()?.at(t_s)
    }

    /// The newest published estimate (wait-free).
    pub fn latest(&mut self) -> Estimate {
        self.estimates.read().estimate
    }

    /// The newest published estimate with its publication time (wait-free).
    pub fn latest_published(&mut self) -> Published {
        *self.estimates.read()
    }

    /// The instant wall times are counted from.
    #[must_use]
    pub fn epoch(&self) -> std::time::Instant {
        self.epoch
    }

    /// Wall time now, s since [`Worker::epoch`].
    #[must_use]
    pub fn wall_now_s(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Ask for something; `false` when the queue is full or the worker has stopped.
    #[must_use]
    pub fn send(&self, command: Command) -> bool {
        match self.commands.try_send(command) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => false,
        }
    }

    /// The worker's counters.
    #[must_use]
    pub fn stats(&self) -> &WorkerStats {
        &self.stats
    }

    /// Stop and wait for the thread: it stops within [`SOURCE_WAIT`] and a sample,
    /// whatever its source is doing. Its report, or what it died of where it panicked
    /// (a bug: the labels froze from then on).
    ///
    /// # Errors
    /// The thread's panic message.
    pub fn stop(mut self) -> Result<WorkerReport, String> {
        self.stop.store(true, Ordering::Relaxed);
        let thread = self.thread.take().ok_or_else(|| "already stopped".to_owned())?;
        thread.join().map_err(|panic| panic_message(&*panic))
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Publisher {
    input: triple_buffer::Input<Published>,
    epoch: std::time::Instant,
    history: Arc<std::sync::Mutex<History>>,
    /// Entries not yet handed over (the reader held the lock).
    pending: std::collections::VecDeque<(f64, glam::DQuat)>,
    last_s: f64,
}

impl Publisher {
    fn write(&mut self, estimate: &Estimate) {
        let wall_s = self.epoch.elapsed().as_secs_f64();
        self.input.write(Published { estimate: *estimate, wall_s });
        let t = estimate.t_s;
        if t.is_finite() && (t >= self.last_s + HISTORY_STEP_S || t < self.last_s) {
            self.last_s = t;
            if self.pending.len() == HISTORY_LEN {
                self.pending.pop_front();
            }
            self.pending.push_back((t, estimate.ned_from_sensor));
            if let Ok(mut h) = self.history.try_lock() {
                for (t, q) in self.pending.drain(..) {
                    h.push(t, q);
                }
            }
        }
    }
}

fn run(
    mut source: Box<dyn Source>,
    mut tracker: Tracker,
    out: &mut Publisher,
    inbox: &Receiver<Command>,
    tap: Option<&SyncSender<Timed>>,
    stop: &AtomicBool,
    stats: &WorkerStats,
) -> WorkerReport {
    let mut tap_dropped = 0u64;
    let mut last_error = None;
    let (mut samples, mut errors) = (0u64, 0u64);
    while !stop.load(Ordering::Relaxed) {
        loop {
            match inbox.try_recv() {
                Ok(Command::SetMode(m)) => {
                    tracker.set_mode(m);
                    out.write(&tracker.estimate());
                }
                Ok(Command::SetGains(g)) => tracker.set_gains(g),
                Ok(Command::SetProfile(p)) => tracker.set_profile(*p),
                Ok(Command::SetFilter(f)) => {
                    let mode = tracker.mode();
                    let config = TrackerConfig { filter: f, ..tracker.config().clone() };
                    tracker = Tracker::new(config);
                    tracker.set_mode(mode);
                    out.write(&tracker.estimate());
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
            }
        }
        match source.next_sample(Instant::now() + SOURCE_WAIT) {
            Next::Sample(timed) => {
                samples += 1;
                stats.samples.store(samples, Ordering::Relaxed);
                tracker.push(timed.t_s, &timed.sample);
                out.write(&tracker.estimate());
                if let Some(tap) = tap
                    && tap.try_send(timed).is_err()
                {
                    tap_dropped += 1;
                    stats.tap_dropped.store(tap_dropped, Ordering::Relaxed);
                }
            }
            Next::Error(e) => {
                errors += 1;
                stats.source_errors.store(errors, Ordering::Relaxed);
                last_error = Some(e);
            }
            Next::Idle => {}
            Next::Ended => {
                stats.ended.store(true, Ordering::Relaxed);
                // Keep answering commands (a mode switch still changes what is shown).
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    }
    WorkerReport { samples, source_errors: errors, last_error, last: tracker.estimate() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    /// A source with a bug: it panics on its first sample.
    struct Broken;

    impl Source for Broken {
        fn next_sample(&mut self, _: std::time::Instant) -> sightline_sensors::source::Next {
            panic!("a bug in the source");
        }

        fn describe(&self) -> String {
            "broken".to_owned()
        }
    }

    #[test]
    fn a_worker_that_died_says_of_what_when_stopped() {
        let worker = Worker::spawn(Box::new(Broken), TrackerConfig::default(), Mode::Stabilized)
            .expect("spawns");
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
        while worker.stats().died().is_none() && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        // Known while it runs (the viewer's HUD says it), and when stopped.
        assert_eq!(
            worker.stats().died().as_deref(),
            Some("the fusion worker stopped: a bug in the source")
        );
        let e = worker.stop().expect_err("it panicked");
        assert_eq!(e, "the fusion worker stopped: a bug in the source");
    }

    #[test]
    fn the_history_slerps_forgets_and_starts_again_when_time_goes_back() {
        let mut h = History::default();
        assert_eq!(h.at(0.0), None);
        for k in 0..3000 {
            let t = f64::from(k) * HISTORY_STEP_S;
            h.push(t, DQuat::from_rotation_z(t));
        }
        let (first, last) = h.span().expect("kept");
        assert!((last - first - HISTORY_S).abs() < 1e-9, "{first} {last}");
        assert_eq!(h.at(first - 0.01), None);
        let q = h.at(last - 0.0371).expect("inside");
        assert!(q.angle_between(DQuat::from_rotation_z(last - 0.0371)) < 1e-6);
        assert!(h.at(last + 0.1).is_none(), "not ahead of the newest");
        h.push(1.0, DQuat::IDENTITY);
        assert_eq!(h.span(), Some((1.0, 1.0)));
    }
}
