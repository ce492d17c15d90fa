//! The paper's gyro notch (section 4.2: the GyroChips' noise spike near 322 Hz, over
//! 20 dB of attenuation between 310 and 340 Hz, done in analog before the A/D), digital,
//! for sampled gyros whose spike lies below Nyquist: a band-stop of [`STAGES`] notch
//! biquads (RBJ's cookbook) spread across the stop band, per axis. Off unless the
//! profile asks (`[gyro] notch_hz`, `notch_width_hz`).

use glam::DVec3;

/// Notches the stop band is made of.
pub const STAGES: usize = 3;
/// The stop band where the profile gives none, Hz (the paper's 310–340 Hz).
pub const DEFAULT_WIDTH_HZ: f64 = 30.0;

/// One biquad's coefficients (normalized: a0 = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
}

impl Biquad {
    /// A notch at `f0_hz` with −3 dB bandwidth `bw_hz`, sampled at `fs_hz`.
    fn notch(f0_hz: f64, bw_hz: f64, fs_hz: f64) -> Self {
        let w0 = std::f64::consts::TAU * f0_hz / fs_hz;
        let (s, c) = w0.sin_cos();
        // RBJ: alpha = sin(w0) sinh(ln 2 / 2 · BW · w0 / sin w0), BW in octaves (exact in
        // the digital domain, where Q = f0 / BW narrows the notch near Nyquist).
        let octaves = ((f0_hz + bw_hz / 2.0) / (f0_hz - bw_hz / 2.0).max(1e-9)).log2();
        let alpha = s * (std::f64::consts::LN_2 / 2.0 * octaves * w0 / s).sinh();
        let a0 = 1.0 + alpha;
        Self { b: [1.0 / a0, -2.0 * c / a0, 1.0 / a0], a: [-2.0 * c / a0, (1.0 - alpha) / a0] }
    }

    /// The gain at `f_hz`.
    fn gain(&self, f_hz: f64, fs_hz: f64) -> f64 {
        let w = std::f64::consts::TAU * f_hz / fs_hz;
        let z1 = (w.cos(), -w.sin());
        let z2 = ((2.0 * w).cos(), -(2.0 * w).sin());
        let num =
            (self.b[0] + self.b[1] * z1.0 + self.b[2] * z2.0, self.b[1] * z1.1 + self.b[2] * z2.1);
        let den = (1.0 + self.a[0] * z1.0 + self.a[1] * z2.0, self.a[0] * z1.1 + self.a[1] * z2.1);
        num.0.hypot(num.1) / den.0.hypot(den.1)
    }
}

/// The gyro notch, per axis.
#[derive(Clone, Debug, PartialEq)]
pub struct GyroNotch {
    stages: [Biquad; STAGES],
    /// Direct form II transposed state per stage: (s1, s2) per axis.
    state: [[DVec3; 2]; STAGES],
    fs_hz: f64,
    primed: bool,
}

impl GyroNotch {
    /// A stop band `width_hz` wide about `f0_hz` for samples at `fs_hz`; `None` where the
    /// band does not lie below Nyquist.
    #[must_use]
    pub fn new(f0_hz: f64, width_hz: f64, fs_hz: f64) -> Option<Self> {
        let (lo, hi) = (f0_hz - width_hz / 2.0, f0_hz + width_hz / 2.0);
        if !(lo > 0.0 && hi < fs_hz / 2.0 && width_hz > 0.0) {
            return None;
        }
        // Notches at the middles of the band's thirds, each twice as wide as the band:
        // 26 dB and more across it, −0.1 dB at 100 Hz (at 1 kHz and the paper's band).
        let stages = std::array::from_fn(|k| {
            let f = lo + width_hz * (0.5 + k as f64) / STAGES as f64;
            Biquad::notch(f, (2.0 * width_hz).min(1.9 * f), fs_hz)
        });
        Some(Self { stages, state: [[DVec3::ZERO; 2]; STAGES], fs_hz, primed: false })
    }

    /// The sample rate it was made for, Hz.
    #[must_use]
    pub fn rate_hz(&self) -> f64 {
        self.fs_hz
    }

    /// The band-stop's gain at `f_hz`.
    #[must_use]
    pub fn gain(&self, f_hz: f64) -> f64 {
        self.stages.iter().map(|b| b.gain(f_hz, self.fs_hz)).product()
    }

    /// Filter one sample (rad/s, any unit).
    pub fn apply(&mut self, x: DVec3) -> DVec3 {
        if !self.primed {
            // Start as if the input had always been x: no step response.
            for (b, st) in self.stages.iter().zip(&mut self.state) {
                let dc = (b.b[0] + b.b[1] + b.b[2]) / (1.0 + b.a[0] + b.a[1]);
                st[1] = x * (b.b[2] - b.a[1] * dc);
                st[0] = x * (b.b[1] - b.a[0] * dc) + st[1];
            }
            self.primed = true;
        }
        let mut y = x;
        for (b, st) in self.stages.iter().zip(&mut self.state) {
            let out = y * b.b[0] + st[0];
            st[0] = y * b.b[1] - out * b.a[0] + st[1];
            st[1] = y * b.b[2] - out * b.a[1];
            y = out;
        }
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn db(g: f64) -> f64 {
        20.0 * g.log10()
    }

    #[test]
    fn the_papers_band_is_stopped_by_20_db_and_head_motion_passes() {
        // Section 4.2: over 20 dB of attenuation between 310 and 340 Hz; at 1 kHz.
        let n = GyroNotch::new(325.0, 30.0, 1000.0).expect("below Nyquist");
        for f in (310..=340).map(f64::from) {
            assert!(db(n.gain(f)) < -20.0, "{f} Hz: {:.1} dB", db(n.gain(f)));
        }
        // Head motion lives below 20 Hz; the display's prediction cares to 100.
        for f in [0.0, 1.0, 5.0, 20.0, 100.0] {
            assert!(db(n.gain(f)).abs() < 0.5, "{f} Hz: {:.2} dB", db(n.gain(f)));
        }
        assert!(GyroNotch::new(322.0, 30.0, 500.0).is_none(), "above Nyquist at 500 Hz");
    }

    #[test]
    fn a_322_hz_spike_is_taken_out_of_a_sampled_rate() {
        let mut n = GyroNotch::new(325.0, 30.0, 1000.0).expect("below Nyquist");
        let (mut before, mut after) = (0.0, 0.0);
        for k in 0..5000 {
            let t = f64::from(k) / 1000.0;
            let motion = 0.3 * (std::f64::consts::TAU * 2.0 * t).sin();
            let spike = 5.0 * (std::f64::consts::TAU * 322.0 * t).sin();
            let y = n.apply(DVec3::splat(motion + spike));
            if k > 500 {
                before += spike * spike;
                after += (y.x - motion).powi(2);
            }
        }
        assert!(db((after / before).sqrt()) < -20.0, "{:.1} dB", db((after / before).sqrt()));
    }
}
