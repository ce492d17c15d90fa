//! Sample times for streams that arrive in bursts (DESIGN.md, "Time"): a USB serial
//! adapter hands over 16 gyro lines at once, all with one receive time. Integrated as
//! stamped, every sample after the first of a burst would turn the estimate over a zero
//! interval and the first over sixteen. [`StreamClock`] gives each sample of a stream a
//! time from the stream's own rate instead:
//!
//! - **The rate**, estimated online: at the start of each burst (a new receive time),
//!   the time since the previous burst began over the samples it held; the median of
//!   the last [`WINDOW`] such estimates is the period. A dropped line lengthens one
//!   burst's estimate, a stall one more: the median ignores both.
//! - **The time** of a sample: the previous sample's plus one period, but never later
//!   than its receipt (causality: nothing is integrated before it is received) and never
//!   earlier than the first sample of a burst can be: its receipt less the span of the
//!   longest recent burst and the delivery delay. The delay is the least lag, over the
//!   last [`WINDOW`] bursts, from a burst's last sample to its receipt. So a dropped
//!   line, or a stall, leaves the clock behind until the next burst at most, while a
//!   constant delivery delay stays in (it is latency, which calibration measures, not a
//!   stamp to undo).
//!
/// Burst estimates the period is the median of.
pub const WINDOW: usize = 33;

/// Bursts between refreshes of the window's statistics, once it is full.
const REFRESH: usize = 16;

/// Receive times closer than this are one burst, s (a log prints times to 1 µs).
const SAME_S: f64 = 2e-6;

/// One stream's sample clock.
#[derive(Clone, Debug)]
pub struct StreamClock {
    nominal_period_s: f64,
    /// The previous sample's receive time and given time.
    last_rx_s: Option<f64>,
    last_t_s: f64,
    /// The burst in progress: its receive time and its samples so far.
    burst_rx_s: f64,
    burst_len: u32,
    /// Recent bursts: (period estimate, samples, lag of the last sample to receipt).
    recent: [(f64, u32, f64); WINDOW],
    recent_n: usize,
    recent_next: usize,
    /// The median period, the longest recent burst and the least delivery delay,
    /// refreshed at each burst.
    period_s: Option<f64>,
    longest: u32,
    delay_s: f64,
}

impl Default for StreamClock {
    /// A clock for a nominally 1 kHz stream (the paper's gyros).
    fn default() -> Self {
        Self::new(0.001)
    }
}

impl StreamClock {
    /// A clock for a stream of nominally `nominal_period_s` between samples (used until
    /// the stream's own rate is measured).
    #[must_use]
    pub fn new(nominal_period_s: f64) -> Self {
        Self {
            nominal_period_s,
            last_rx_s: None,
            last_t_s: f64::NEG_INFINITY,
            burst_rx_s: 0.0,
            burst_len: 0,
            recent: [(0.0, 0, 0.0); WINDOW],
            recent_n: 0,
            recent_next: 0,
            period_s: None,
            longest: 1,
            delay_s: f64::INFINITY,
        }
    }

    /// The stream's period as measured, s (`None` before its second burst).
    #[must_use]
    pub fn period_s(&self) -> Option<f64> {
        self.period_s
    }

    /// The time of the next sample, received at `rx_s` (non-decreasing; a receive time
    /// that goes back is taken as the previous one).
    pub fn time(&mut self, rx_s: f64) -> f64 {
        let Some(last_rx) = self.last_rx_s else {
            self.last_rx_s = Some(rx_s);
            (self.burst_rx_s, self.burst_len) = (rx_s, 1);
            self.last_t_s = rx_s;
            return rx_s;
        };
        let rx = rx_s.max(last_rx);
        if rx - self.burst_rx_s > SAME_S {
            self.burst_ended(rx);
        } else {
            self.burst_len += 1;
        }
        self.last_rx_s = Some(rx);
        let period = self.period_s.unwrap_or(self.nominal_period_s);
        let earliest = rx - f64::from(self.longest - 1) * period - self.delay_s;
        let t = (self.last_t_s + period).clamp(earliest.max(self.last_t_s), rx);
        self.last_t_s = t;
        t
    }

    /// A burst ended where a sample arrives at `rx`: its period estimate and the lag of
    /// its last sample join the window (the first burst's lag, stamped before any rate
    /// was known, does not), and a new burst begins.
    fn burst_ended(&mut self, rx: f64) {
        let span = rx - self.burst_rx_s;
        let lag = if self.recent_n == 0 { f64::INFINITY } else { self.burst_rx_s - self.last_t_s };
        self.recent[self.recent_next] = (span / f64::from(self.burst_len), self.burst_len, lag);
        self.recent_next = (self.recent_next + 1) % WINDOW;
        self.recent_n = (self.recent_n + 1).min(WINDOW);
        (self.burst_rx_s, self.burst_len) = (rx, 1);
        // The window's statistics move slowly: refreshed every few bursts once it is full
        // (a stream stamped sample by sample ends a "burst" at every sample).
        if self.recent_n == WINDOW && !self.recent_next.is_multiple_of(REFRESH) {
            return;
        }
        let recent = &self.recent[..self.recent_n];
        let least_lag = recent.iter().map(|r| r.2).fold(f64::INFINITY, f64::min);
        self.delay_s = if least_lag.is_finite() { least_lag.max(0.0) } else { f64::INFINITY };
        self.longest = recent.iter().map(|r| r.1).max().unwrap_or(1);
        let mut periods = [0.0; WINDOW];
        for (p, r) in periods.iter_mut().zip(recent) {
            *p = r.0;
        }
        let periods = &mut periods[..self.recent_n];
        let mid = periods.len() / 2;
        let (_, median, _) = periods.select_nth_unstable_by(mid, f64::total_cmp);
        self.period_s = Some(*median);
    }
}

/// Device time over which the least lag is taken, s: long enough to hold a burst whose
/// delivery was quick, short enough that a clock's drift moves the lag by little (50 ppm:
/// 0.1 ms) within it.
pub const DEVICE_WINDOW_S: f64 = 2.0;

/// A device time this far past the previous one is a restart, not a gap, s.
const DEVICE_JUMP_S: f64 = 10.0;

/// A stream whose lines carry the device's own sample time, mapped onto the session
/// clock as ROS and PTP drivers do: the session time of a sample is its device time plus
/// the least lag (receipt minus device time) over the last [`DEVICE_WINDOW_S`] — the
/// lag of the sample delivered quickest, which holds the clocks' offset and the least
/// delivery delay (latency, as with [`StreamClock`]) and none of a burst's or a busy
/// host's jitter. Never later than its receipt, never before the previous sample. A
/// device time that stalls, goes back or jumps ahead (a restart) starts the estimate
/// again from that sample, counted in [`DeviceClock::resets`].
#[derive(Clone, Debug, Default)]
pub struct DeviceClock {
    /// (device time, lag) of recent samples, lags increasing from the front (the
    /// sliding window's minimum at the front).
    lags: std::collections::VecDeque<(f64, f64)>,
    last_device_s: Option<f64>,
    last_t_s: f64,
    resets: u64,
}

impl DeviceClock {
    /// The session time of a sample received at `rx_s` with device time `device_s`.
    pub fn time(&mut self, rx_s: f64, device_s: f64) -> f64 {
        if let Some(last) = self.last_device_s
            && !(device_s > last && device_s - last < DEVICE_JUMP_S)
        {
            self.lags.clear();
            self.resets += 1;
        }
        self.last_device_s = Some(device_s);
        let lag = rx_s - device_s;
        while self.lags.back().is_some_and(|b| b.1 >= lag) {
            self.lags.pop_back();
        }
        self.lags.push_back((device_s, lag));
        while self.lags.front().is_some_and(|f| f.0 < device_s - DEVICE_WINDOW_S) {
            self.lags.pop_front();
        }
        let offset = self.lags.front().map_or(lag, |f| f.1);
        let t = (device_s + offset).min(rx_s).max(self.last_t_s);
        self.last_t_s = t;
        t
    }

    /// Times the device's clock stalled, went back or jumped (each started the estimate
    /// again).
    #[must_use]
    pub fn resets(&self) -> u64 {
        self.resets
    }
}

/// A gyro stream's sample times: the device's own, mapped ([`DeviceClock`]), where its
/// lines carry them; else from the stream's rate ([`StreamClock`]).
#[derive(Clone, Debug, Default)]
pub struct SampleClock {
    /// From receive times alone.
    pub stream: StreamClock,
    /// From device times.
    pub device: DeviceClock,
    last_t_s: f64,
}

impl SampleClock {
    /// A clock for a nominally `nominal_period_s` stream.
    #[must_use]
    pub fn new(nominal_period_s: f64) -> Self {
        Self {
            stream: StreamClock::new(nominal_period_s),
            device: DeviceClock::default(),
            last_t_s: f64::NEG_INFINITY,
        }
    }

    /// The time of a sample received at `rx_s`, with its device time where it has one.
    pub fn time(&mut self, rx_s: f64, device_s: Option<f64>) -> f64 {
        // The stream clock follows every sample (its rate stays measured for the notch).
        let from_stream = self.stream.time(rx_s);
        let t = match device_s {
            Some(d) if d.is_finite() => self.device.time(rx_s, d),
            _ => from_stream,
        };
        self.last_t_s = t.max(self.last_t_s);
        self.last_t_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sample times of a 1 kHz stream delivered in bursts of `burst`, each burst stamped
    /// with its last sample's time plus `delay_s`; `dropped` lines left out.
    fn bursts(n: usize, burst: usize, delay_s: f64, dropped: &[usize]) -> Vec<(f64, f64)> {
        (0..n)
            .filter(|k| !dropped.contains(k))
            .map(|k| {
                let t = k as f64 * 0.001;
                let last = ((k / burst) * burst + burst - 1) as f64 * 0.001;
                (t, last + delay_s)
            })
            .collect()
    }

    #[test]
    fn bursts_of_sixteen_get_their_sample_times_back() {
        let mut clock = StreamClock::new(0.001);
        for (k, (truth, rx)) in bursts(16_000, 16, 0.0, &[]).into_iter().enumerate() {
            let t = clock.time(rx);
            assert!(t <= rx, "causal");
            // After the first burst (stamped before the rate is known) the times are
            // the samples' own.
            if k >= 32 {
                assert!((t - truth).abs() < 1e-9, "sample {k}: {t} for {truth}");
            }
        }
        assert!((clock.period_s().expect("measured") - 0.001).abs() < 1e-12);
    }

    #[test]
    fn a_stream_stamped_sample_by_sample_passes_through() {
        let mut clock = StreamClock::new(0.01);
        for k in 0..5000 {
            // 285.714 Hz (BROAD's rate), stamped to the microsecond.
            let rx = (f64::from(k) / 285.714_286 * 1e6).round() / 1e6;
            let t = clock.time(rx);
            assert!((t - rx).abs() < 2e-6, "sample {k}: {t} for {rx}");
        }
    }

    #[test]
    fn dropped_lines_and_a_stall_neither_change_the_rate_nor_leave_the_clock_behind() {
        // Every 50th line lost, 2 ms of delivery delay, and the device silent for 0.5 s.
        let dropped: Vec<usize> = (0..20_000).filter(|k| k % 50 == 7).collect();
        let mut samples = bursts(20_000, 16, 0.002, &dropped);
        for s in &mut samples {
            if s.0 > 10.0 {
                s.0 += 0.5;
                s.1 += 0.5;
            }
        }
        let mut clock = StreamClock::new(0.001);
        let mut worst = 0.0f64;
        for (k, (truth, rx)) in samples.iter().enumerate() {
            let t = clock.time(*rx);
            assert!(t <= *rx);
            // Once the window holds a full set of bursts (before, the median of a few
            // estimates may be a lost line's).
            if k >= 16 * WINDOW {
                worst = worst.max((t - truth).abs());
            }
        }
        assert!((clock.period_s().expect("measured") - 0.001).abs() < 1e-9);
        // A constant delivery delay cannot be told from the stamps (it is latency, which
        // calibration measures); beyond it, off by a lost line's period until the next
        // burst at most.
        assert!(worst < 0.002 + 0.001 + 1e-9, "worst {worst}");
    }

    /// A device clock 100 s ahead running 50 ppm fast, its lines delivered in bursts of
    /// 16 with 0–8 ms of jitter on top of 1 ms of delay.
    #[test]
    fn device_times_map_onto_the_session_through_bursts_and_jitter() {
        let mut clock = DeviceClock::default();
        let mut worst = 0.0f64;
        let mut jitter = 0.3f64;
        for k in 0..60_000usize {
            let t = k as f64 * 0.001;
            let device = 100.0 + t * (1.0 + 50e-6);
            let last = ((k / 16) * 16 + 15) as f64 * 0.001;
            if k % 16 == 0 {
                jitter = (jitter * 7.3 + 0.11).fract();
            }
            let rx = last + 0.001 + 0.008 * jitter;
            let mapped = clock.time(rx, device);
            assert!(mapped <= rx);
            if k > 2000 {
                // The least delay (1 ms) stays in; beyond it, within a drift's worth.
                worst = worst.max((mapped - (t + 0.001)).abs());
            }
        }
        assert!(worst < 0.5e-3, "worst {worst}");
        assert_eq!(clock.resets(), 0);
    }

    #[test]
    fn a_device_clock_that_goes_back_or_stalls_starts_again() {
        let mut clock = DeviceClock::default();
        let mut last = f64::NEG_INFINITY;
        for k in 0..3000 {
            let t = f64::from(k) * 0.001;
            // Restarted at sample 1000 (back to 0); stalled at 2000 (sample 1999's time
            // again).
            let device = match k {
                0..1000 => 50.0 + t,
                2000 => 0.999,
                _ => t - 1.0,
            };
            let mapped = clock.time(t, device);
            assert!(mapped >= last && mapped <= t, "sample {k}: {mapped}");
            last = mapped;
            if k > 1100 && k != 2000 && k < 1990 {
                assert!((mapped - t).abs() < 1e-9, "sample {k}: {mapped} for {t}");
            }
        }
        assert_eq!(clock.resets(), 2, "the restart and the stall");
    }
}
