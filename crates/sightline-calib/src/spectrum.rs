//! The gyros' spectrum at rest, for a noise spike such as the paper's GyroChips had near
//! 322 Hz (section 4.2; they removed it with an analog notch): Welch's averaged
//! periodogram of the still periods (1024-sample Hann-windowed segments, half
//! overlapping, the three axes summed), and the strongest line against the spectrum's
//! median floor.

use super::StillPeriod;
use super::gyro::STILL_TRIM_S;
use sightline_sensors::GyroSample;

/// Samples per segment.
pub const SEGMENT: usize = 1024;
/// A line this far over the floor is a spike, dB.
pub const SPIKE_DB: f64 = 15.0;
/// Lines below this are motion and bias, not noise, Hz.
const LOWEST_HZ: f64 = 20.0;

/// The strongest line of the gyros' spectrum at rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    /// Its frequency, Hz.
    pub hz: f64,
    /// How far over the median floor, dB.
    pub over_floor_db: f64,
    /// The gyro rate, Hz.
    pub rate_hz: f64,
    /// Segments averaged.
    pub segments: usize,
}

impl Line {
    /// Whether it is a spike worth a notch ([`SPIKE_DB`] over the floor).
    #[must_use]
    pub fn is_spike(&self) -> bool {
        self.over_floor_db >= SPIKE_DB
    }
}

/// An in-place radix-2 FFT of `re`, `im` (length a power of two).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -std::f64::consts::TAU / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let (xr, xi) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                re[b] = re[a] - xr;
                im[b] = im[a] - xi;
                re[a] += xr;
                im[a] += xi;
            }
        }
        len <<= 1;
    }
}

/// The strongest line in the still periods' spectrum; `None` without a segment's worth
/// of still samples.
#[must_use]
pub fn strongest_line(gyro: &[GyroSample], still: &[StillPeriod]) -> Option<Line> {
    let mut power = vec![0.0; SEGMENT / 2];
    let (mut segments, mut samples, mut span) = (0usize, 0usize, 0.0);
    let hann: Vec<f64> = (0..SEGMENT)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / SEGMENT as f64).cos())
        .collect();
    for p in still {
        let (a, b) = (p.start_s + STILL_TRIM_S, p.end_s - STILL_TRIM_S);
        let start = gyro.partition_point(|g| g.t_s < a);
        let end = gyro.partition_point(|g| g.t_s <= b);
        // (A still period shorter than its trims has none.)
        let run = gyro.get(start..end).unwrap_or_default();
        if run.len() < SEGMENT {
            continue;
        }
        samples += run.len();
        span += run[run.len() - 1].t_s - run[0].t_s;
        for seg in (0..=run.len() - SEGMENT).step_by(SEGMENT / 2).map(|s| &run[s..s + SEGMENT]) {
            for axis in 0..3 {
                let mean = seg.iter().map(|g| g.rate_rps[axis]).sum::<f64>() / SEGMENT as f64;
                let mut re: Vec<f64> =
                    seg.iter().zip(&hann).map(|(g, w)| (g.rate_rps[axis] - mean) * w).collect();
                let mut im = vec![0.0; SEGMENT];
                fft(&mut re, &mut im);
                for (p, (r, i)) in power.iter_mut().zip(re.iter().zip(&im)) {
                    *p += r * r + i * i;
                }
            }
            segments += 1;
        }
    }
    if segments == 0 || span <= 0.0 {
        return None;
    }
    let rate_hz = (samples - 1) as f64 / span;
    let bin_hz = rate_hz / SEGMENT as f64;
    let first = (LOWEST_HZ / bin_hz).ceil() as usize;
    if first + 2 >= power.len() {
        return None;
    }
    let band = &power[first..];
    let mut sorted = band.to_vec();
    sorted.sort_by(f64::total_cmp);
    let floor = sorted[sorted.len() / 2].max(f64::MIN_POSITIVE);
    let (k, peak) = band
        .iter()
        .enumerate()
        .fold((0, 0.0), |(bk, bp), (k, &p)| if p > bp { (k, p) } else { (bk, bp) });
    // A parabola through the peak and its neighbours (in dB) places it between bins.
    let i = first + k;
    let db = |p: f64| 10.0 * p.max(f64::MIN_POSITIVE).log10();
    let offset = if i > 0 && i + 1 < power.len() {
        let (l, c, r) = (db(power[i - 1]), db(power[i]), db(power[i + 1]));
        let d = l - 2.0 * c + r;
        if d < 0.0 { (0.5 * (l - r) / d).clamp(-0.5, 0.5) } else { 0.0 }
    } else {
        0.0
    };
    Some(Line {
        hz: (i as f64 + offset) * bin_hz,
        over_floor_db: db(peak) - db(floor),
        rate_hz,
        segments,
    })
}
