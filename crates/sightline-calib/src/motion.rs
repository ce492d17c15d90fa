//! Image motion between successive camera frames: global phase correlation (Kuglin and
//! Hines 1975) of their luminance, a Hann window against the image's edges, the peak
//! refined to a fraction of a pixel by a parabola through its neighbours.
//!
//! A camera turning by a small angle moves the whole distant scene by about the focal
//! length times that angle: yaw right moves the picture left, pitch up moves it down
//! (`calib::camera`). Roll turns the picture about its centre, which no translation
//! describes; its share lowers the peak but does not move it.

use std::sync::Arc;

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

/// A frame's luminance, box-filtered down by a whole factor.
#[derive(Clone, Debug, PartialEq)]
pub struct Gray {
    /// Width, samples.
    pub width: usize,
    /// Height, samples.
    pub height: usize,
    /// Rows, top first, in [0, 1].
    pub data: Vec<f32>,
    /// How many source pixels one sample spans, each way.
    pub factor: usize,
}

impl Gray {
    /// The luminance (Rec. 709 weights on the sRGB values) of an RGBA8 image, averaged
    /// over `factor` × `factor` blocks (what does not fill a block at the edges is left
    /// out).
    #[must_use]
    pub fn from_rgba(rgba: &[u8], width: u32, height: u32, factor: usize) -> Self {
        let factor = factor.max(1);
        let (w, h) = (width as usize / factor, height as usize / factor);
        let mut data = vec![0.0f32; w * h];
        let norm = 1.0 / (255.0 * (factor * factor) as f32);
        for (y, row) in data.chunks_exact_mut(w.max(1)).enumerate().take(h) {
            for (x, out) in row.iter_mut().enumerate() {
                let mut sum = 0.0f32;
                for dy in 0..factor {
                    let line = (y * factor + dy) * width as usize;
                    for dx in 0..factor {
                        let p = 4 * (line + x * factor + dx);
                        if let Some(px) = rgba.get(p..p + 3) {
                            sum += 0.2126 * f32::from(px[0])
                                + 0.7152 * f32::from(px[1])
                                + 0.0722 * f32::from(px[2]);
                        }
                    }
                }
                *out = sum * norm;
            }
        }
        Self { width: w, height: h, data, factor }
    }

    /// The factor that brings a `width`-pixel image to at most `max` samples across.
    #[must_use]
    pub fn factor_for(width: u32, max: usize) -> usize {
        (width as usize).div_ceil(max.max(1)).max(1)
    }
}

/// The motion from one frame to the next: the later frame's content sits `du`, `dv`
/// source pixels right and down of where it was.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shift {
    /// Rightwards, pixels of the source image.
    pub du: f64,
    /// Downwards, pixels of the source image.
    pub dv: f64,
    /// The correlation peak's height over a pure translation's (1: the one picture is
    /// the other moved; near 0: nothing in common).
    pub peak: f64,
}

/// Phase correlation of images of one size, its FFT plans and window made once.
pub struct PhaseCorrelator {
    width: usize,
    height: usize,
    rows: Arc<dyn Fft<f32>>,
    cols: Arc<dyn Fft<f32>>,
    rows_inv: Arc<dyn Fft<f32>>,
    cols_inv: Arc<dyn Fft<f32>>,
    window: Vec<f32>,
    /// A Gaussian low-pass on the normalized cross-power spectrum (σ 0.15 cycles per
    /// sample): the peak becomes a Gaussian about 1 sample wide, which three samples
    /// locate to a small fraction of one, and noise at the finest scales weighs less.
    lowpass: Vec<f32>,
    previous: Option<(Vec<Complex32>, usize)>,
    scratch: Vec<Complex32>,
}

impl PhaseCorrelator {
    /// For images of `width` × `height` samples (each at least 8).
    #[must_use]
    pub fn new(width: usize, height: usize) -> Self {
        let mut planner = FftPlanner::<f32>::new();
        let hann = |n: usize| -> Vec<f32> {
            (0..n)
                .map(|i| {
                    let x = std::f32::consts::TAU * i as f32 / (n - 1).max(1) as f32;
                    0.5 - 0.5 * x.cos()
                })
                .collect()
        };
        let (wx, wy) = (hann(width), hann(height));
        let window = (0..width * height).map(|k| wx[k % width] * wy[k / width]).collect();
        let freq = |i: usize, n: usize| {
            let i = if i > n / 2 { i as f32 - n as f32 } else { i as f32 };
            i / n as f32
        };
        let sigma2 = 2.0 * 0.15f32 * 0.15;
        let lowpass = (0..width * height)
            .map(|k| {
                let (fx, fy) = (freq(k % width, width), freq(k / width, height));
                (-(fx * fx + fy * fy) / sigma2).exp()
            })
            .collect();
        Self {
            width,
            height,
            rows: planner.plan_fft_forward(width),
            cols: planner.plan_fft_forward(height),
            rows_inv: planner.plan_fft_inverse(width),
            cols_inv: planner.plan_fft_inverse(height),
            window,
            lowpass,
            previous: None,
            scratch: Vec::new(),
        }
    }

    /// The image's size this correlator takes.
    #[must_use]
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// 2-D FFT in place (rows, then columns through a transpose).
    fn fft2(&mut self, data: &mut [Complex32], inverse: bool) {
        let (w, h) = (self.width, self.height);
        let (rows, cols) =
            if inverse { (&self.rows_inv, &self.cols_inv) } else { (&self.rows, &self.cols) };
        rows.process(data);
        self.scratch.resize(w * h, Complex32::default());
        for y in 0..h {
            for x in 0..w {
                self.scratch[x * h + y] = data[y * w + x];
            }
        }
        cols.process(&mut self.scratch);
        for x in 0..w {
            for y in 0..h {
                data[y * w + x] = self.scratch[x * h + y];
            }
        }
    }

    /// The shift from the image given last to `image` (`None` for the first, or an
    /// image of another size, which starts again).
    pub fn push(&mut self, image: &Gray) -> Option<Shift> {
        if (image.width, image.height) != (self.width, self.height) {
            self.previous = None;
            return None;
        }
        let mean = image.data.iter().sum::<f32>() / image.data.len().max(1) as f32;
        let mut spectrum: Vec<Complex32> = image
            .data
            .iter()
            .zip(&self.window)
            .map(|(v, w)| Complex32::new((v - mean) * w, 0.0))
            .collect();
        self.fft2(&mut spectrum, false);
        let shift = self.previous.take().and_then(|(before, factor)| {
            let mut cross: Vec<Complex32> = spectrum
                .iter()
                .zip(&before)
                .zip(&self.lowpass)
                .map(|((b, a), g)| {
                    let c = b * a.conj();
                    let n = c.norm();
                    if n > 1e-12 { c * (g / n) } else { Complex32::default() }
                })
                .collect();
            self.fft2(&mut cross, true);
            self.peak(&cross, factor)
        });
        self.previous = Some((spectrum, image.factor));
        shift
    }

    /// The correlation surface's peak, refined, in source pixels.
    fn peak(&self, surface: &[Complex32], factor: usize) -> Option<Shift> {
        let (w, h) = (self.width, self.height);
        let (mut best, mut at) = (f32::MIN, 0);
        for (k, c) in surface.iter().enumerate() {
            if c.re > best {
                (best, at) = (c.re, k);
            }
        }
        // A pure translation's peak: every frequency in phase, each weighing its
        // low-pass.
        let total: f64 = self.lowpass.iter().map(|g| f64::from(*g)).sum();
        if !(best.is_finite() && best > 0.0 && total > 0.0) {
            return None;
        }
        let (px, py) = (at % w, at / w);
        let value = |x: isize, y: isize| {
            let x = x.rem_euclid(w as isize) as usize;
            let y = y.rem_euclid(h as isize) as usize;
            f64::from(surface[y * w + x].re)
        };
        // The low-passed peak is a Gaussian: a parabola through its logarithm is exact.
        let refine = |m: f64, c: f64, p: f64| {
            let (m, c, p) = if m > 0.0 && p > 0.0 { (m.ln(), c.ln(), p.ln()) } else { (m, c, p) };
            let d = m - 2.0 * c + p;
            if d < 0.0 { (0.5 * (m - p) / d).clamp(-0.5, 0.5) } else { 0.0 }
        };
        let (xi, yi) = (px as isize, py as isize);
        let c = value(xi, yi);
        let fx = refine(value(xi - 1, yi), c, value(xi + 1, yi));
        let fy = refine(value(xi, yi - 1), c, value(xi, yi + 1));
        // Wrap: a peak past the middle is a negative shift.
        let signed = |p: usize, n: usize| if p > n / 2 { p as f64 - n as f64 } else { p as f64 };
        let f = factor as f64;
        Some(Shift {
            du: (signed(px, w) + fx) * f,
            dv: (signed(py, h) + fy) * f,
            peak: f64::from(best) / total,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A broadband random texture (value noise in three octaves, a continuous function)
    /// sampled at `(x - dx, y - dy)`: the scene moved by `(dx, dy)`.
    fn texture(w: usize, h: usize, dx: f64, dy: f64) -> Gray {
        let mut rng = sightline_core::rng::Rng::new(7);
        let lattice: Vec<f64> = (0..64 * 64).map(|_| rng.uniform()).collect();
        let noise = |x: f64, y: f64| {
            let (fx, fy) = (x.floor(), y.floor());
            let (tx, ty) = (x - fx, y - fy);
            let at = |i: f64, j: f64| {
                lattice[(j.rem_euclid(64.0) as usize) * 64 + i.rem_euclid(64.0) as usize]
            };
            let top = at(fx, fy) * (1.0 - tx) + at(fx + 1.0, fy) * tx;
            let bottom = at(fx, fy + 1.0) * (1.0 - tx) + at(fx + 1.0, fy + 1.0) * tx;
            top * (1.0 - ty) + bottom * ty
        };
        let mut data = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                let (x, y) = (x as f64 - dx, y as f64 - dy);
                let v = 0.5 * noise(x / 9.0, y / 9.0)
                    + 0.3 * noise(x / 4.0 + 11.0, y / 4.0)
                    + 0.2 * noise(x / 2.0, y / 2.0 + 23.0);
                data.push(v as f32);
            }
        }
        Gray { width: w, height: h, data, factor: 1 }
    }

    #[test]
    fn a_known_shift_is_found_to_a_tenth_of_a_pixel() {
        for (dx, dy) in [(3.0, -2.0), (-7.4, 5.25), (0.3, 0.0), (18.6, -11.2)] {
            let mut pc = PhaseCorrelator::new(160, 90);
            assert!(pc.push(&texture(160, 90, 0.0, 0.0)).is_none());
            let s = pc.push(&texture(160, 90, dx, dy)).expect("a shift");
            assert!((s.du - dx).abs() < 0.1 && (s.dv - dy).abs() < 0.1, "{dx},{dy}: {s:?}");
            assert!(s.peak > 0.3, "{s:?}");
        }
    }

    #[test]
    fn the_shift_is_in_source_pixels_and_a_new_size_starts_again() {
        let mut rgba = Vec::new();
        let g = texture(160, 90, 0.0, 0.0);
        for v in &g.data {
            let b = (v * 255.0) as u8;
            rgba.extend_from_slice(&[b, b, b, 255]);
        }
        let half = Gray::from_rgba(&rgba, 160, 90, 2);
        assert_eq!((half.width, half.height, half.factor), (80, 45, 2));
        let mut pc = PhaseCorrelator::new(80, 45);
        pc.push(&half);
        let same = pc.push(&half).expect("a shift");
        assert!(same.du.abs() < 1e-3 && same.dv.abs() < 1e-3, "{same:?}");
        assert!(pc.push(&g).is_none(), "another size");
        assert_eq!(Gray::factor_for(640, 320), 2);
        assert_eq!(Gray::factor_for(1280, 320), 4);
    }
}
