//! Progress of long work — hours simulated, a long log read — told to whoever shows it
//! (the binary's terminal bar) or to no one. The core only counts.

/// Where progress goes.
pub trait Progress {
    /// The work is `done` of `total` (seconds simulated, bytes of a log read).
    fn report(&mut self, done: f64, total: f64);
}

/// Progress nobody shows.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Progress for Quiet {
    fn report(&mut self, _done: f64, _total: f64) {}
}
