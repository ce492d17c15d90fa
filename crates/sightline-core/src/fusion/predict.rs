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
/// Samples kept (enough for the window at 1 kHz, with room for jitter).
const CAPACITY: usize = 64;

/// The last gyro rates and their times.
#[derive(Clone, Debug)]
pub struct RateSlope {
    buf: [(f64, DVec3); CAPACITY],
    /// Index of the next write.
    head: usize,
    len: usize,
}

impl Default for RateSlope {
    fn default() -> Self {
        Self { buf: [(0.0, DVec3::ZERO); CAPACITY], head: 0, len: 0 }
    }
}

impl RateSlope {
    /// A rate (rad/s) at `t_s` (times must not decrease).
    pub fn push(&mut self, t_s: f64, rate_rps: DVec3) {
        self.buf[self.head] = (t_s, rate_rps);
        self.head = (self.head + 1) % CAPACITY;
        self.len = (self.len + 1).min(CAPACITY);
    }

    /// Forget (a gap in the stream: the rates before it say nothing of now).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// The slope of the rates over the last [`WINDOW_S`] before the newest, rad/s²;
    /// zero with fewer than 4 samples in it or a span under half the window.
    #[must_use]
    pub fn slope(&self) -> DVec3 {
        if self.len < 4 {
            return DVec3::ZERO;
        }
        let newest = self.buf[(self.head + CAPACITY - 1) % CAPACITY].0;
        let samples = (1..=self.len)
            .map(|k| self.buf[(self.head + CAPACITY - k) % CAPACITY])
            .take_while(|(t, _)| newest - t <= WINDOW_S + 1e-9);
        let (mut n, mut st, mut sw) = (0.0, 0.0, DVec3::ZERO);
        let (mut stt, mut stw) = (0.0, DVec3::ZERO);
        let mut oldest = newest;
        for (t, w) in samples {
            let x = t - newest;
            n += 1.0;
            st += x;
            sw += w;
            stt += x * x;
            stw += w * x;
            oldest = t;
        }
        let denom = n * stt - st * st;
        if n < 4.0 || newest - oldest < 0.5 * WINDOW_S || denom <= 0.0 {
            return DVec3::ZERO;
        }
        (stw * n - sw * st) / denom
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
}
