//! The simulated rig as a source.

use std::time::Instant;

use sightline_sensors::Timed;
use sightline_sensors::source::{Next, Pace, Pacer, SEEK_SLICE, Source};

use crate::Rig;

/// The simulated rig as a source: its typed samples, what `sightline simulate` writes.
/// A seek rebuilds the rig (the same seed is the same run) when it goes back, and runs
/// it forward unpaced to the time asked for.
pub struct SimSource {
    rig: Rig,
    buffer: std::collections::VecDeque<Timed>,
    scratch: Vec<Timed>,
    pacer: Pacer,
    done: bool,
    /// A seek in progress: samples before this time are stepped over.
    fast_forward_to: Option<f64>,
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
            fast_forward_to: None,
        }
    }

    /// Step the rig once into the buffer; `false` once it has ended.
    fn step(&mut self) -> bool {
        if self.done {
            return false;
        }
        self.scratch.clear();
        self.done = !self.rig.step(&mut self.scratch);
        self.buffer.extend(self.scratch.drain(..));
        true
    }

    /// Go on with a seek: whether it is done (else the deadline passed first).
    fn fast_forward(&mut self, target: f64, deadline: Instant) -> bool {
        let mut steps = 0u32;
        loop {
            while self.buffer.front().is_some_and(|s| s.t_s < target) {
                self.buffer.pop_front();
            }
            if !self.buffer.is_empty() || !self.step() {
                return true;
            }
            steps += 1;
            if steps.is_multiple_of(SEEK_SLICE) && Instant::now() >= deadline {
                return false;
            }
        }
    }
}

impl Source for SimSource {
    fn next_sample(&mut self, deadline: Instant) -> Next {
        if let Some(target) = self.pacer.seek_request() {
            if target < self.rig.time_s() {
                self.rig = self.rig.restarted();
                self.done = false;
            }
            self.buffer.clear();
            self.fast_forward_to = Some(target);
            self.pacer.reset();
        }
        if let Some(target) = self.fast_forward_to {
            if !self.fast_forward(target, deadline) {
                return Next::Idle;
            }
            self.fast_forward_to = None;
        }
        while self.buffer.is_empty() {
            if !self.step() {
                return Next::Ended;
            }
        }
        let Some(t_s) = self.buffer.front().map(|s| s.t_s) else {
            return Next::Ended;
        };
        if !self.pacer.due(t_s, deadline) {
            return Next::Idle;
        }
        self.buffer.pop_front().map_or(Next::Ended, Next::Sample)
    }

    fn describe(&self) -> String {
        "simulated rig".to_owned()
    }
}
