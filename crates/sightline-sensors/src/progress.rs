//! Whoever watches long work — a log walked, hours simulated — is told of each bad line
//! and of the progress (the binary prints them and draws a terminal bar); the core only
//! tells.

use crate::log::LogError;

/// What long work tells whoever watches it.
pub trait Watch {
    /// A line of the log that did not read; the work goes on past it.
    fn bad_line(&mut self, _error: &LogError) {}

    /// The work is `done` of `total` (bytes of a log read, seconds simulated).
    fn progress(&mut self, _done: f64, _total: f64) {}
}

/// Nobody watching.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl Watch for Quiet {}

/// A closure watches the bad lines (tests: `&mut |e: &LogError| panic!("{e}")`).
impl<F: FnMut(&LogError)> Watch for F {
    fn bad_line(&mut self, error: &LogError) {
        self(error);
    }
}
