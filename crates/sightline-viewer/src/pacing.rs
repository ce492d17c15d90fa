//! Frame pacing and frame statistics for the window.
//!
//! With `Fifo` presentation a real display blocks the render thread until its vertical
//! blank, so frames follow the display. Some presenters do not block (Xvfb, some
//! compositors): then the pacer sleeps to its own 60 Hz (or the monitor's rate)
//! deadlines. `Auto` watches the frames after the first few (start-up is slow: shaders,
//! glyphs): whenever the last [`AUTO_FRAMES`] came much faster than the display's
//! period, presenting does not block, and the pacer's clock takes over for good.
//!
//! Knows nothing of windows; time is passed in, so it is tested without one.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// Who paces frames.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PaceMode {
    /// Decide from the first frames.
    #[default]
    Auto,
    /// Presenting blocks (vsync): never sleep.
    Vsync,
    /// Sleep to our own deadlines.
    Timer,
}

sightline_core::choices!(PaceMode {
    Auto => "auto",
    Vsync => "vsync",
    Timer => "timer",
});

/// Frames watched before `Auto` decides (and the window it keeps watching).
pub const AUTO_FRAMES: u32 = 30;
/// Start-up frames `Auto` ignores.
pub const AUTO_SKIP: u32 = 10;

/// The pacer.
#[derive(Clone, Debug)]
pub struct Pacer {
    /// The display's period, s.
    pub period_s: f64,
    mode: PaceMode,
    decided: Option<bool>,
    watched: u32,
    recent_s: VecDeque<f64>,
    last: Option<Instant>,
    next_deadline: Option<Instant>,
}

impl Pacer {
    /// A pacer for a display refreshing at `rate_hz`.
    #[must_use]
    pub fn new(rate_hz: f64, mode: PaceMode) -> Self {
        let rate = if rate_hz.is_finite() && rate_hz >= 1.0 { rate_hz } else { 60.0 };
        Self {
            period_s: 1.0 / rate,
            mode,
            decided: match mode {
                PaceMode::Auto => None,
                PaceMode::Vsync => Some(false),
                PaceMode::Timer => Some(true),
            },
            watched: 0,
            recent_s: VecDeque::with_capacity(AUTO_FRAMES as usize),
            last: None,
            next_deadline: None,
        }
    }

    /// How it was asked to pace.
    #[must_use]
    pub fn mode(&self) -> PaceMode {
        self.mode
    }

    /// Whether the pacer sleeps to its own deadlines (`None`: not decided yet).
    #[must_use]
    pub fn self_paced(&self) -> Option<bool> {
        self.decided
    }

    /// A frame was presented at `now`.
    pub fn presented(&mut self, now: Instant) {
        if let Some(last) = self.last
            && self.mode == PaceMode::Auto
            && self.decided != Some(true)
        {
            self.watched += 1;
            if self.watched > AUTO_SKIP {
                if self.recent_s.len() == AUTO_FRAMES as usize {
                    self.recent_s.pop_front();
                }
                self.recent_s.push_back((now - last).as_secs_f64());
            }
            if self.recent_s.len() == AUTO_FRAMES as usize {
                let mean = self.recent_s.iter().sum::<f64>() / f64::from(AUTO_FRAMES);
                // A display that blocks never shows frames this much faster than its
                // rate; one that does not, does as soon as a frame is quick.
                self.decided = Some(mean < 0.75 * self.period_s);
            }
        }
        self.last = Some(now);
    }

    /// How long to wait before starting the next frame, from `now` (zero when vsync
    /// paces, or when the deadline has passed). Deadlines keep a fixed cadence; after a
    /// frame slower than a whole period the cadence restarts from it rather than
    /// rushing to catch up.
    pub fn wait(&mut self, now: Instant) -> Duration {
        if self.decided != Some(true) {
            return Duration::ZERO;
        }
        let period = Duration::from_secs_f64(self.period_s);
        let deadline = match self.next_deadline {
            Some(d) if d + period > now => d,
            _ => now,
        };
        self.next_deadline = Some(deadline + period);
        deadline.saturating_duration_since(now)
    }
}

/// Frame timing, as the panel shows it and the viewer writes it on exit.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FrameStats {
    /// The display's period, s.
    pub period_s: f64,
    /// Frames presented.
    pub frames: u64,
    /// Intervals longer than 1.5 periods: a frame the display showed twice.
    pub missed: u64,
    /// Mean interval over the kept window, s.
    pub mean_interval_s: f64,
    /// Largest interval over the kept window, s.
    pub max_interval_s: f64,
    /// 99th percentile of the interval over the kept window, s.
    pub p99_interval_s: f64,
    /// Mean time from the newest sample to the frame's present, s.
    pub mean_latency_s: f64,
    /// Largest of that, s.
    pub max_latency_s: f64,
    /// Mean time to build and submit a frame (CPU side), s.
    pub mean_work_s: f64,
    /// Mean age of the newest sample when the frame was submitted (its late latch), s.
    pub mean_submit_age_s: f64,
    /// Largest of that, s.
    pub max_submit_age_s: f64,
    #[serde(skip)]
    submit_age_sum_s: f64,
    #[serde(skip)]
    submitted: u64,
    #[serde(skip)]
    last_submit_age_s: f64,
    #[serde(skip)]
    intervals: VecDeque<f64>,
    #[serde(skip)]
    latency_sum_s: f64,
    #[serde(skip)]
    work_sum_s: f64,
    #[serde(skip)]
    last: Option<Instant>,
}

/// Intervals kept for the window statistics (10 s at 60 Hz).
pub const STATS_WINDOW: usize = 600;

impl FrameStats {
    /// Empty statistics for a display of period `period_s`.
    #[must_use]
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            frames: 0,
            missed: 0,
            mean_interval_s: 0.0,
            max_interval_s: 0.0,
            p99_interval_s: 0.0,
            mean_latency_s: 0.0,
            max_latency_s: 0.0,
            mean_work_s: 0.0,
            mean_submit_age_s: 0.0,
            max_submit_age_s: 0.0,
            submit_age_sum_s: 0.0,
            submitted: 0,
            last_submit_age_s: 0.0,
            intervals: VecDeque::with_capacity(STATS_WINDOW),
            latency_sum_s: 0.0,
            work_sum_s: 0.0,
            last: None,
        }
    }

    /// A frame was submitted with its newest sample `age_s` old.
    pub fn submitted(&mut self, age_s: f64) {
        self.submitted += 1;
        self.submit_age_sum_s += age_s;
        self.mean_submit_age_s = self.submit_age_sum_s / self.submitted as f64;
        self.max_submit_age_s = self.max_submit_age_s.max(age_s);
        self.last_submit_age_s = age_s;
    }

    /// The newest sample's age at the last submission, s.
    #[must_use]
    pub fn last_submit_age_s(&self) -> f64 {
        self.last_submit_age_s
    }

    /// A frame was presented at `now`, `latency_s` after its newest sample, having
    /// taken `work_s` to build and submit.
    pub fn presented(&mut self, now: Instant, latency_s: f64, work_s: f64) {
        self.frames += 1;
        self.latency_sum_s += latency_s;
        self.work_sum_s += work_s;
        self.max_latency_s = self.max_latency_s.max(latency_s);
        self.mean_latency_s = self.latency_sum_s / self.frames as f64;
        self.mean_work_s = self.work_sum_s / self.frames as f64;
        if let Some(last) = self.last {
            let dt = (now - last).as_secs_f64();
            if dt > 1.5 * self.period_s {
                self.missed += 1;
            }
            if self.intervals.len() == STATS_WINDOW {
                self.intervals.pop_front();
            }
            self.intervals.push_back(dt);
            let n = self.intervals.len() as f64;
            self.mean_interval_s = self.intervals.iter().sum::<f64>() / n;
            self.max_interval_s = self.intervals.iter().copied().fold(0.0, f64::max);
            if self.frames.is_multiple_of(30) || self.intervals.len() < 30 {
                let mut v: Vec<f64> = self.intervals.iter().copied().collect();
                v.sort_by(f64::total_cmp);
                self.p99_interval_s = v[((v.len() - 1) as f64 * 0.99).round() as usize];
            }
        }
        self.last = Some(now);
    }

    /// The kept intervals, oldest first, s (the panel's frame-time plot).
    pub fn intervals(&self) -> impl Iterator<Item = f64> + '_ {
        self.intervals.iter().copied()
    }

    /// Frames per second over the kept window.
    #[must_use]
    pub fn rate_hz(&self) -> f64 {
        if self.mean_interval_s > 0.0 { 1.0 / self.mean_interval_s } else { 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_takes_over_when_presenting_does_not_block() {
        let mut p = Pacer::new(60.0, PaceMode::Auto);
        let t0 = Instant::now();
        // Frames every 2 ms: presenting clearly does not wait for a 16.7 ms vblank.
        for k in 0..=AUTO_SKIP + AUTO_FRAMES {
            assert_eq!(p.wait(t0), Duration::ZERO, "no sleeping before deciding");
            p.presented(t0 + Duration::from_millis(2 * u64::from(k)));
        }
        assert_eq!(p.self_paced(), Some(true));
        // Then deadlines one period apart.
        let now = t0 + Duration::from_millis(100);
        assert_eq!(p.wait(now), Duration::ZERO);
        let w = p.wait(now + Duration::from_millis(5));
        assert!((w.as_secs_f64() - (1.0 / 60.0 - 0.005)).abs() < 1e-6, "{w:?}");
    }

    #[test]
    fn auto_leaves_a_blocking_display_alone() {
        let mut p = Pacer::new(60.0, PaceMode::Auto);
        let t0 = Instant::now();
        for k in 0..=AUTO_SKIP + AUTO_FRAMES + 100 {
            p.presented(t0 + Duration::from_micros(16_667 * u64::from(k)));
        }
        assert_eq!(p.self_paced(), Some(false));
        assert_eq!(p.wait(t0), Duration::ZERO);
    }

    #[test]
    fn auto_takes_over_after_a_slow_start() {
        // Xvfb with a slow start-up: 40 frames of 30 ms (shaders, glyphs, a loaded
        // machine) look like a blocking display at first; then frames of 3 ms show that
        // presenting does not block.
        let mut p = Pacer::new(60.0, PaceMode::Auto);
        let mut t = Instant::now();
        for _ in 0..=AUTO_SKIP + AUTO_FRAMES {
            t += Duration::from_millis(30);
            p.presented(t);
        }
        assert_eq!(p.self_paced(), Some(false));
        for _ in 0..AUTO_FRAMES {
            t += Duration::from_millis(3);
            p.presented(t);
        }
        assert_eq!(p.self_paced(), Some(true));
    }

    #[test]
    fn a_slow_frame_restarts_the_cadence() {
        let mut p = Pacer::new(60.0, PaceMode::Timer);
        let t0 = Instant::now();
        assert_eq!(p.wait(t0), Duration::ZERO);
        // 50 ms later (three periods lost): start now, not three frames in a burst.
        let late = t0 + Duration::from_millis(50);
        assert_eq!(p.wait(late), Duration::ZERO);
        let next = p.wait(late + Duration::from_millis(1));
        assert!(next > Duration::from_millis(14), "{next:?}");
    }

    #[test]
    fn stats_count_missed_frames_and_latency() {
        let mut s = FrameStats::new(1.0 / 60.0);
        let t0 = Instant::now();
        let mut t = t0;
        for k in 0..100 {
            // Frame 50 comes two periods late: one missed frame.
            let dt = if k == 50 { 50_000 } else { 16_667 };
            t += Duration::from_micros(dt);
            s.presented(t, 0.004, 0.002);
        }
        assert_eq!(s.frames, 100);
        assert_eq!(s.missed, 1);
        assert!((s.max_interval_s - 0.05).abs() < 1e-9);
        assert!((s.mean_latency_s - 0.004).abs() < 1e-12);
        assert!((s.rate_hz() - 60.0).abs() < 2.0, "{}", s.rate_hz());
    }
}
