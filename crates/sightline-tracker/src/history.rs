//! A ring of past estimates, for comparing a late measurement against the estimate of
//! the moment it describes (the paper's x_{i−92}, but by time: the gyro rate and the
//! latency are parameters).

/// Past values of `T` with their times, oldest overwritten first. Allocated once.
#[derive(Clone, Debug)]
pub struct History<T: Copy> {
    buf: Vec<(f64, T)>,
    /// Index of the oldest entry.
    start: usize,
    len: usize,
}

/// What [`History::at`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lookup<T> {
    /// Two entries around the time, and the fraction of the way from the first to the
    /// second (0 at an exact hit).
    Between(T, T, f64),
    /// The time is older than anything kept: the oldest entry.
    TooOld(T),
    /// The time is newer than the newest entry: the newest.
    Newest(T),
    /// Nothing kept yet.
    Empty,
}

impl<T: Copy> History<T> {
    /// A ring that holds `capacity` entries (at least 2).
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        Self { buf: Vec::with_capacity(capacity.max(2)), start: 0, len: 0 }
    }

    /// Capacity for `span_s` seconds at `rate_hz`, with a quarter to spare for jitter.
    #[must_use]
    pub fn for_span(span_s: f64, rate_hz: f64) -> Self {
        let n = (span_s.max(0.0) * rate_hz.max(1.0) * 1.25).ceil() as usize + 8;
        Self::with_capacity(n.min(1 << 20))
    }

    /// Forget everything (the capacity stays).
    pub fn clear(&mut self) {
        self.buf.clear();
        self.start = 0;
        self.len = 0;
    }

    /// Entries kept.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is kept.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Index `i` (below twice the capacity) into the ring: a subtraction, not a
    /// division (this runs for every gyro sample).
    fn wrap(&self, i: usize) -> usize {
        let cap = self.buf.capacity();
        if i >= cap { i - cap } else { i }
    }

    fn get(&self, k: usize) -> (f64, T) {
        self.buf[self.wrap(self.start + k)]
    }

    /// Append the value at time `t_s` (times must not decrease).
    pub fn push(&mut self, t_s: f64, value: T) {
        let cap = self.buf.capacity();
        if self.buf.len() < cap {
            self.buf.push((t_s, value));
            self.len += 1;
        } else {
            let end = self.wrap(self.start + self.len);
            self.buf[end] = (t_s, value);
            if self.len == cap {
                self.start = self.wrap(self.start + 1);
            } else {
                self.len += 1;
            }
        }
    }

    /// The entries around time `t_s`.
    #[must_use]
    pub fn at(&self, t_s: f64) -> Lookup<T> {
        if self.len == 0 {
            return Lookup::Empty;
        }
        let (t0, v0) = self.get(0);
        if t_s < t0 {
            return Lookup::TooOld(v0);
        }
        let (tn, vn) = self.get(self.len - 1);
        if t_s >= tn {
            return Lookup::Newest(vn);
        }
        // Binary search for the last entry at or before t_s.
        let (mut lo, mut hi) = (0, self.len - 1);
        while hi - lo > 1 {
            let mid = usize::midpoint(lo, hi);
            if self.get(mid).0 <= t_s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (ta, a) = self.get(lo);
        let (tb, b) = self.get(hi);
        let f = if tb > ta { (t_s - ta) / (tb - ta) } else { 0.0 };
        Lookup::Between(a, b, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_by_time_across_the_wrap() {
        let mut h = History::with_capacity(10);
        for k in 0..25 {
            h.push(f64::from(k) * 0.001, k);
        }
        assert_eq!(h.len(), 10);
        // Kept: 15..=24.
        assert_eq!(h.at(0.0), Lookup::TooOld(15));
        assert_eq!(h.at(0.0175), Lookup::Between(17, 18, 0.5));
        assert_eq!(h.at(0.020), Lookup::Between(20, 21, 0.0));
        assert_eq!(h.at(0.5), Lookup::Newest(24));
        let empty: History<u8> = History::with_capacity(4);
        assert_eq!(empty.at(1.0), Lookup::Empty);
    }

    #[test]
    fn span_sizing_covers_the_latency() {
        // 92 ms at 1 kHz is 92 samples; the ring keeps more than that.
        let h: History<f64> = History::for_span(0.092, 1000.0);
        assert!(h.buf.capacity() >= 115);
    }
}
