//! The angular acceleration the predictor takes: the slope of the gyros' last few
//! milliseconds.
//!
//! The paper's predictor turns the estimate on by its rate for the time to the display.
//! A head that starts or stops a pan accelerates by thousands of degrees a second
//! squared, and gyros that arrive in bursts of 16 leave the newest sample up to 16 ms
//! older than its receipt: over 33 ms of horizon a constant rate misses by ½ α t², a
//! degree at 2,000 °/s². The slope of a straight line through the last [`WINDOW_S`] of
//! rates (least squares) gives α; the prediction turns by ω t + ½ α t², the α term
//! limited to [`MAX_HORIZON_S`] (beyond it, a rate's change is no longer a guess worth
//! extrapolating). A MEMS gyro's noise (3 °/s per sample at 0.1 °/s/√Hz, 1 kHz) leaves
//! α uncertain by about 60 °/s² over 32 samples: 0.03° at 33 ms.

use glam::DVec3;

/// The span the slope is fitted over, s.
pub const WINDOW_S: f64 = 0.032;
/// Longest horizon the acceleration term extrapolates over, s.
pub const MAX_HORIZON_S: f64 = 0.05;
/// Samples kept at most (the window at 1 kHz, with room for jitter; at higher rates the
/// window holds the newest this many).
const CAPACITY: usize = 64;
/// The sums' time origin moves up to the newest sample this often, s (and the sums are
/// summed afresh, so what subtracting evicted samples leaves of rounding never grows).
const REBASE_S: f64 = 1.0;

/// The gyro rates of the last [`WINDOW_S`] and the running sums of their least-squares
/// line: a sample in, the samples that fell out of the window out, the slope read in
/// constant time (it is asked for with every estimate, at the gyro rate).
#[derive(Clone, Debug)]
pub struct RateSlope {
    buf: [(f64, DVec3); CAPACITY],
    /// Index of the next write.
    head: usize,
    /// Samples in the window.
    len: usize,
    /// The time the sums' τ = t − origin count from, s.
    origin: f64,
    /// Σ1, Στ, Στ².
    n: f64,
    st: f64,
    stt: f64,
    /// Σω, Σ τ ω.
    sw: DVec3,
    stw: DVec3,
}

impl Default for RateSlope {
    fn default() -> Self {
        Self {
            buf: [(0.0, DVec3::ZERO); CAPACITY],
            head: 0,
            len: 0,
            origin: 0.0,
            n: 0.0,
            st: 0.0,
            stt: 0.0,
            sw: DVec3::ZERO,
            stw: DVec3::ZERO,
        }
    }
}

impl RateSlope {
    /// A rate (rad/s) at `t_s` (times must not decrease).
    pub fn push(&mut self, t_s: f64, rate_rps: DVec3) {
        if self.len == CAPACITY {
            self.evict_oldest();
        }
        if self.len == 0 {
            self.origin = t_s;
        }
        self.buf[self.head] = (t_s, rate_rps);
        self.head = (self.head + 1) % CAPACITY;
        self.len += 1;
        self.add(t_s, rate_rps, 1.0);
        while self.len > 1 && t_s - self.buf[self.oldest()].0 > WINDOW_S + 1e-9 {
            self.evict_oldest();
        }
        if t_s - self.origin > REBASE_S {
            self.rebase(t_s);
        }
    }

    /// Forget (a gap in the stream: the rates before it say nothing of now).
    pub fn clear(&mut self) {
        self.len = 0;
        self.rebase(self.origin);
    }

    /// The slope of the rates over the last [`WINDOW_S`] before the newest, rad/s²;
    /// zero with fewer than 4 samples in it or a span under half the window.
    #[must_use]
    pub fn slope(&self) -> DVec3 {
        if self.len < 4 {
            return DVec3::ZERO;
        }
        let newest = self.buf[(self.head + CAPACITY - 1) % CAPACITY].0;
        let denom = self.n * self.stt - self.st * self.st;
        if newest - self.buf[self.oldest()].0 < 0.5 * WINDOW_S || denom <= 0.0 {
            return DVec3::ZERO;
        }
        (self.stw * self.n - self.sw * self.st) / denom
    }

    fn oldest(&self) -> usize {
        (self.head + CAPACITY - self.len) % CAPACITY
    }

    /// Add (`sign` 1) or take out (−1) a sample's terms.
    fn add(&mut self, t_s: f64, w: DVec3, sign: f64) {
        let x = t_s - self.origin;
        self.n += sign;
        self.st += sign * x;
        self.stt += sign * x * x;
        self.sw += sign * w;
        self.stw += (sign * x) * w;
    }

    fn evict_oldest(&mut self) {
        let (t, w) = self.buf[self.oldest()];
        self.add(t, w, -1.0);
        self.len -= 1;
    }

    /// Count τ from `origin` and sum the window afresh.
    fn rebase(&mut self, origin: f64) {
        self.origin = origin;
        (self.n, self.st, self.stt, self.sw, self.stw) = (0.0, 0.0, 0.0, DVec3::ZERO, DVec3::ZERO);
        for k in 0..self.len {
            let (t, w) = self.buf[(self.oldest() + k) % CAPACITY];
            self.add(t, w, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_of_a_ramp_is_its_acceleration_and_a_steady_rate_has_none() {
        let mut s = RateSlope::default();
        for k in 0..100 {
            let t = f64::from(k) * 0.001;
            s.push(t, DVec3::new(2.0 + 30.0 * t, -1.0, 0.5 - 10.0 * t));
        }
        let a = s.slope();
        assert!((a - DVec3::new(30.0, 0.0, -10.0)).length() < 1e-9, "{a:?}");
        // Too few samples, or too short a span: no acceleration.
        let mut short = RateSlope::default();
        for k in 0..3 {
            short.push(f64::from(k) * 0.001, DVec3::splat(f64::from(k)));
        }
        assert_eq!(short.slope(), DVec3::ZERO);
        short.clear();
        assert_eq!(short.slope(), DVec3::ZERO);
    }

    #[test]
    fn the_running_sums_give_the_fit_of_the_window_after_hours() {
        // An hour at 1 kHz (the sums are taken out as samples leave and rebased every
        // second): the slope still equals a fresh least-squares fit of the last 32 ms.
        let mut s = RateSlope::default();
        let rate = |t: f64| DVec3::new((3.0 * t).sin(), (0.7 * t).cos(), 0.01 * t);
        let mut t = 0.0f64;
        for k in 0..3_600_000u64 {
            t = k as f64 * 0.001;
            s.push(t, rate(t));
        }
        let window: Vec<(f64, DVec3)> =
            (0..=32).map(|k| t - 0.001 * f64::from(k)).map(|u| (u, rate(u))).collect();
        let n = window.len() as f64;
        let (st, stt) =
            window.iter().fold((0.0, 0.0), |a, (u, _)| (a.0 + u - t, a.1 + (u - t) * (u - t)));
        let (sw, stw) = window
            .iter()
            .fold((DVec3::ZERO, DVec3::ZERO), |a, (u, w)| (a.0 + *w, a.1 + *w * (u - t)));
        let fresh = (stw * n - sw * st) / (n * stt - st * st);
        assert!((s.slope() - fresh).length() < 1e-6, "{:?} vs {fresh:?}", s.slope());
    }
}
