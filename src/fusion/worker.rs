//! The fusion worker: a named thread that drains a source, steps the tracker at the gyro
//! rate and publishes the latest estimate wait-free (a triple buffer) to the render
//! thread. Commands (mode, gains, profile) arrive through a bounded queue and take
//! effect between samples. Per sample it neither allocates nor locks: the tracker works
//! in place and publishing copies one `Estimate` into the buffer.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use super::{Estimate, Mode, PaperGains, Tracker, TrackerConfig};
use crate::profile::Profile;
use crate::sensors::source::Source;

/// What the render thread (or the panel) may ask of the worker.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Report another mode (instant; the filter is not disturbed).
    SetMode(Mode),
    /// New paper-filter gains.
    SetGains(PaperGains),
    /// A new calibration profile.
    SetProfile(Box<Profile>),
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
}

/// How the worker ended.
#[derive(Clone, Debug, PartialEq)]
pub struct WorkerReport {
    /// Samples taken.
    pub samples: u64,
    /// Records that did not decode.
    pub source_errors: u64,
    /// The last of those errors.
    pub last_error: Option<String>,
    /// The last estimate.
    pub last: Estimate,
}

/// A running fusion worker.
pub struct Worker {
    estimates: triple_buffer::Output<Estimate>,
    commands: SyncSender<Command>,
    stop: Arc<AtomicBool>,
    stats: Arc<WorkerStats>,
    thread: Option<JoinHandle<WorkerReport>>,
}

/// Depth of the command queue: commands beyond it are refused, not queued.
pub const COMMAND_QUEUE: usize = 16;

impl Worker {
    /// Start a worker named `fusion` over `source`, reporting `mode`.
    pub fn spawn(
        source: Box<dyn Source>,
        config: TrackerConfig,
        mode: Mode,
    ) -> std::io::Result<Self> {
        let mut tracker = Tracker::new(config);
        tracker.set_mode(mode);
        let (input, estimates) = triple_buffer::triple_buffer(&tracker.estimate());
        let (commands, inbox) = sync_channel(COMMAND_QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(WorkerStats::default());
        let thread = std::thread::Builder::new().name("fusion".into()).spawn({
            let stop = Arc::clone(&stop);
            let stats = Arc::clone(&stats);
            move || run(source, tracker, input, &inbox, &stop, &stats)
        })?;
        Ok(Self {
            estimates,
            commands,
            stop,
            stats,
            thread: Some(thread),
        })
    }

    /// The newest published estimate (wait-free).
    pub fn latest(&mut self) -> Estimate {
        *self.estimates.read()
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

    /// Stop and wait for the thread (it stops at its next sample, or at once when the
    /// source has ended).
    #[must_use]
    pub fn stop(mut self) -> Option<WorkerReport> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take().and_then(|t| t.join().ok())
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

fn run(
    mut source: Box<dyn Source>,
    mut tracker: Tracker,
    mut out: triple_buffer::Input<Estimate>,
    inbox: &Receiver<Command>,
    stop: &AtomicBool,
    stats: &WorkerStats,
) -> WorkerReport {
    let mut last_error = None;
    let (mut samples, mut errors) = (0u64, 0u64);
    while !stop.load(Ordering::Relaxed) {
        loop {
            match inbox.try_recv() {
                Ok(Command::SetMode(m)) => {
                    tracker.set_mode(m);
                    out.write(tracker.estimate());
                }
                Ok(Command::SetGains(g)) => tracker.set_gains(g),
                Ok(Command::SetProfile(p)) => tracker.set_profile(*p),
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => break,
            }
        }
        match source.next_sample() {
            Some(Ok(timed)) => {
                samples += 1;
                stats.samples.store(samples, Ordering::Relaxed);
                tracker.push(timed.t_s, &timed.sample);
                out.write(tracker.estimate());
            }
            Some(Err(e)) => {
                errors += 1;
                stats.source_errors.store(errors, Ordering::Relaxed);
                last_error = Some(e);
            }
            None => {
                stats.ended.store(true, Ordering::Relaxed);
                // Keep answering commands (a mode switch still changes what is shown).
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    }
    WorkerReport {
        samples,
        source_errors: errors,
        last_error,
        last: tracker.estimate(),
    }
}
