//! The camera's latency, calibrated as the compass's is (issue 16): the image motion
//! between successive frames ([`crate::motion`]) against the gyros' rotation over
//! the same interval, for each candidate latency.
//!
//! Frame k arrived at `aₖ` (the session clock) and shows the moment `aₖ − L`. Between
//! frames k−1 and k the camera turned by `Δ = ∫ ω dt` over `[aₖ₋₁ − L, aₖ − L]`, ω the
//! gyro rate (bias taken out) turned into the camera's frame (x forward, y right, z
//! down). A small turn moves the distant picture by `du = −f Δz` (yaw right: the picture
//! goes left) and `dv = f Δy` (pitch up: it goes down), f the focal length in pixels.
//! For each L on a 0.5 ms grid over [0, 400] ms, one scale s (the focal length off
//! centre, a field of view not quite right) is fitted by least squares and the RMS of
//! `(du, dv) − s·f·(−Δz, Δy)` is the curve; its minimum, refined by a parabola, is the
//! latency. Pairs whose residual exceeds 4× the RMS at the minimum (a frame the
//! correlation lost) are dropped and the fit made again. The standard error is that of
//! a one-parameter least-squares fit: σ_L = √(s² / Σ (∂r/∂L)²), where ∂Δ/∂L is the rate
//! at the interval's start less the rate at its end.
//!
//! Rolling shutters, roll (which turns the picture rather than moving it) and close
//! objects' parallax are not modelled: they add to the residual, not to the latency.

use std::fmt::Write as _;

use glam::{DQuat, DVec3};

use crate::motion::Shift;
use sightline_sensors::GyroSample;

/// The latencies searched, s.
pub const MAX_LATENCY_S: f64 = 0.4;
/// The grid step, s.
pub const STEP_S: f64 = 0.0005;
/// A pair takes part only if its correlation peak is at least this (`Shift::peak`).
pub const MIN_PEAK: f64 = 0.1;
/// Pairs needed.
pub const MIN_PAIRS: usize = 30;
/// Refuse when the standard error would exceed this, s.
pub const MAX_SIGMA_S: f64 = 0.010;

/// The image motion between two frames and their arrivals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// The earlier frame's arrival, session s.
    pub t0_s: f64,
    /// The later frame's arrival, session s.
    pub t1_s: f64,
    /// The shift from the one to the other.
    pub shift: Shift,
}

/// What the gyros are to the camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraRig {
    /// The camera's attitude in the sensors' frame (the profile's alignment).
    pub sensor_from_camera: DQuat,
    /// Its focal length, pixels of the frames the motions were measured on.
    pub focal_px: f64,
    /// The gyro bias, rad/s, and scale (the profile's), taken out of the rates.
    pub bias_rps: DVec3,
    /// Per-axis scale the rates are multiplied by after the bias (the profile's).
    pub scale: DVec3,
}

/// The estimate.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraLatency {
    /// Arrival minus mid-exposure, s.
    pub latency_s: f64,
    /// Its standard error, s.
    pub sigma_s: f64,
    /// RMS residual at the minimum, pixels.
    pub residual_px: f64,
    /// The scale fitted at the minimum (1: the focal length as given).
    pub scale: f64,
    /// Pairs of frames used (after outliers).
    pub pairs: usize,
    /// Pairs given.
    pub pairs_given: usize,
    /// The curve: (latency s, RMS residual px).
    pub curve: Vec<(f64, f64)>,
}

/// Why no camera latency.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraLatencyError {
    /// Too few usable pairs.
    #[error(
        "{usable} of {given} frame pairs are usable (the gyros cover them and the picture has texture); at least {MIN_PAIRS} are needed"
    )]
    TooFewPairs {
        /// Usable pairs.
        usable: usize,
        /// Given.
        given: usize,
    },
    /// The camera did not turn enough to tell.
    #[error(
        "the standard error is {sigma_ms:.1} ms (more than 10 ms): turn the camera more while it records"
    )]
    TooUncertain {
        /// The standard error, ms.
        sigma_ms: f64,
    },
}

/// The gyros' rotation angle integrated over time in the camera's frame: a running
/// integral at the samples' times, linear between.
struct Integral {
    t: Vec<f64>,
    angle: Vec<DVec3>,
    rate: Vec<DVec3>,
}

impl Integral {
    fn new(gyro: &[GyroSample], rig: &CameraRig) -> Self {
        let camera_from_sensor = rig.sensor_from_camera.inverse();
        let mut t = Vec::with_capacity(gyro.len());
        let mut angle = Vec::with_capacity(gyro.len());
        let mut rate = Vec::with_capacity(gyro.len());
        let mut sum = DVec3::ZERO;
        for g in gyro {
            let w = camera_from_sensor * ((g.rate_rps - rig.bias_rps) * rig.scale);
            if let (Some(&t0), Some(&w0)) = (t.last(), rate.last()) {
                let dt: f64 = g.t_s - t0;
                if dt.is_nan() || dt <= 0.0 {
                    continue;
                }
                sum += 0.5 * (w + w0) * dt;
            }
            t.push(g.t_s);
            angle.push(sum);
            rate.push(w);
        }
        Self { t, angle, rate }
    }

    /// The integral and the rate at `t_s`, where the samples cover it.
    fn at(&self, t_s: f64) -> Option<(DVec3, DVec3)> {
        let k = self.t.partition_point(|&x| x <= t_s);
        if k == 0 || k >= self.t.len() {
            return None;
        }
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let f = (t_s - t0) / (t1 - t0);
        let rate = self.rate[k - 1].lerp(self.rate[k], f);
        let angle = self.angle[k - 1] + 0.5 * (self.rate[k - 1] + rate) * (t_s - t0);
        Some((angle, rate))
    }
}

/// One pair's residual at latency `l`: the measured shift less the scaled prediction,
/// the prediction, and its derivative in `l`.
fn predicted(m: &Motion, l: f64, g: &Integral, f: f64) -> Option<([f64; 2], [f64; 2])> {
    let (a0, w0) = g.at(m.t0_s - l)?;
    let (a1, w1) = g.at(m.t1_s - l)?;
    let d = a1 - a0;
    // d/dl of ∫ over [t0 − l, t1 − l] is ω(t0 − l) − ω(t1 − l).
    let dd = w0 - w1;
    Some(([-f * d.z, f * d.y], [-f * dd.z, f * dd.y]))
}

/// The fit at latency `l` over `pairs`: (RMS residual, scale, residuals per pair).
fn fit_at(pairs: &[Motion], l: f64, g: &Integral, f: f64) -> Option<(f64, f64, Vec<f64>)> {
    let (mut sxy, mut sxx) = (0.0, 0.0);
    let mut preds = Vec::with_capacity(pairs.len());
    for m in pairs {
        let (p, _) = predicted(m, l, g, f)?;
        sxy += p[0] * m.shift.du + p[1] * m.shift.dv;
        sxx += p[0] * p[0] + p[1] * p[1];
        preds.push(p);
    }
    if sxx <= 0.0 {
        return None;
    }
    let s = sxy / sxx;
    let residuals: Vec<f64> = pairs
        .iter()
        .zip(&preds)
        .map(|(m, p)| (m.shift.du - s * p[0]).hypot(m.shift.dv - s * p[1]))
        .collect();
    let rms = (residuals.iter().map(|r| r * r).sum::<f64>() / residuals.len() as f64).sqrt();
    Some((rms, s, residuals))
}

/// The curve over the grid and its refined minimum.
struct Found {
    curve: Vec<(f64, f64)>,
    latency_s: f64,
    rms: f64,
    scale: f64,
}

fn search(pairs: &[Motion], g: &Integral, f: f64) -> Option<Found> {
    let steps = (MAX_LATENCY_S / STEP_S).round() as usize;
    let curve: Vec<(f64, f64)> = (0..=steps)
        .filter_map(|k| {
            let l = k as f64 * STEP_S;
            fit_at(pairs, l, g, f).map(|(rms, _, _)| (l, rms))
        })
        .collect();
    let best = (0..curve.len()).min_by(|&a, &b| curve[a].1.total_cmp(&curve[b].1))?;
    let mut l = curve[best].0;
    if best > 0 && best + 1 < curve.len() {
        let (m, c, p) =
            (curve[best - 1].1.powi(2), curve[best].1.powi(2), curve[best + 1].1.powi(2));
        let d = m - 2.0 * c + p;
        if d > 0.0 {
            l += (0.5 * (m - p) / d).clamp(-0.5, 0.5) * STEP_S;
        }
    }
    let (rms, scale, _) = fit_at(pairs, l, g, f)?;
    Some(Found { curve, latency_s: l, rms, scale })
}

/// The camera's latency from `motions` against `gyro`.
pub fn estimate(
    motions: &[Motion],
    gyro: &[GyroSample],
    rig: &CameraRig,
) -> Result<CameraLatency, CameraLatencyError> {
    let g = Integral::new(gyro, rig);
    let f = rig.focal_px;
    // Pairs the gyros cover at every latency searched, with texture enough.
    let mut pairs: Vec<Motion> = motions
        .iter()
        .filter(|m| {
            m.shift.peak >= MIN_PEAK
                && m.t1_s > m.t0_s
                && m.shift.du.is_finite()
                && m.shift.dv.is_finite()
                && g.at(m.t0_s - MAX_LATENCY_S).is_some()
                && g.at(m.t1_s).is_some()
        })
        .copied()
        .collect();
    let too_few = |usable| CameraLatencyError::TooFewPairs { usable, given: motions.len() };
    if pairs.len() < MIN_PAIRS {
        return Err(too_few(pairs.len()));
    }
    let first = search(&pairs, &g, f).ok_or_else(|| too_few(0))?;
    let (l0, rms0) = (first.latency_s, first.rms);
    if let Some((_, _, residuals)) = fit_at(&pairs, l0, &g, f) {
        let keep: Vec<bool> = residuals.iter().map(|r| *r <= 4.0 * rms0.max(0.05)).collect();
        let mut k = keep.iter();
        pairs.retain(|_| *k.next().unwrap_or(&true));
    }
    if pairs.len() < MIN_PAIRS {
        return Err(too_few(pairs.len()));
    }
    let Found { curve, latency_s, rms: residual_px, scale } =
        search(&pairs, &g, f).ok_or_else(|| too_few(0))?;
    let mut sum_d2 = 0.0;
    for m in &pairs {
        if let Some((_, d)) = predicted(m, latency_s, &g, f) {
            sum_d2 += scale * scale * (d[0] * d[0] + d[1] * d[1]);
        }
    }
    // Two residual components per pair; the scale and the latency fitted.
    let dof = (2 * pairs.len()).saturating_sub(2).max(1) as f64;
    let s2 = residual_px * residual_px * pairs.len() as f64 / dof;
    let sigma_s = if sum_d2 > 0.0 { (s2 / sum_d2).sqrt() } else { f64::INFINITY };
    if sigma_s.is_nan() || sigma_s > MAX_SIGMA_S {
        return Err(CameraLatencyError::TooUncertain { sigma_ms: sigma_s * 1000.0 });
    }
    Ok(CameraLatency {
        latency_s,
        sigma_s,
        residual_px,
        scale,
        pairs: pairs.len(),
        pairs_given: motions.len(),
        curve,
    })
}

/// The curve as CSV: `latency_ms,rms_residual_px`.
#[must_use]
pub fn curve_csv(curve: &[(f64, f64)]) -> String {
    let mut s = String::from("latency_ms,rms_residual_px\n");
    for (l, r) in curve {
        let _ = writeln!(s, "{:.1},{r:.4}", l * 1000.0);
    }
    s
}

/// The curve as a PNG, its minimum marked.
pub fn write_curve_png(
    path: &std::path::Path,
    l: &CameraLatency,
) -> Result<(), sightline_core::plot::PlotError> {
    let curve: Vec<(f64, f64)> = l.curve.iter().map(|(t, r)| (t * 1000.0, *r)).collect();
    let chart = sightline_core::plot::Chart {
        title: "Camera latency: image motion against the gyros",
        x_label: "latency (arrival minus mid-exposure), ms",
        y_label: "RMS residual of the image motion, px",
        lines: vec![sightline_core::plot::Line {
            label: "image motion vs gyro rotation",
            points: &curve,
            color: (200, 90, 30),
            dots: false,
        }],
        marker: Some((l.latency_s * 1000.0, format!("minimum {:.1} ms", l.latency_s * 1000.0))),
    };
    sightline_core::plot::write_png(path, &chart, 900, 560)
}

/// The motions of a sequence of frames (`(arrival s, RGBA, width, height)`), each brought
/// to at most 320 samples across first.
pub struct MotionTracker {
    correlator: Option<crate::motion::PhaseCorrelator>,
    last_t_s: Option<f64>,
    /// The motions so far.
    pub motions: Vec<Motion>,
    /// The frames' size, pixels, once seen.
    pub size: Option<(u32, u32)>,
}

impl Default for MotionTracker {
    fn default() -> Self {
        Self::new()
    }
}

impl MotionTracker {
    /// Samples across that the correlation works on.
    pub const WIDTH: usize = 320;

    /// Nothing seen yet.
    #[must_use]
    pub fn new() -> Self {
        Self { correlator: None, last_t_s: None, motions: Vec::new(), size: None }
    }

    /// The next frame.
    pub fn push(&mut self, t_s: f64, rgba: &[u8], width: u32, height: u32) {
        use crate::motion::{Gray, PhaseCorrelator};
        let factor = Gray::factor_for(width, Self::WIDTH);
        let gray = Gray::from_rgba(rgba, width, height, factor);
        if gray.width < 8 || gray.height < 8 {
            return;
        }
        if self.size != Some((width, height)) {
            self.correlator = Some(PhaseCorrelator::new(gray.width, gray.height));
            self.size = Some((width, height));
            self.last_t_s = None;
        }
        let Some(c) = &mut self.correlator else { return };
        if let (Some(shift), Some(t0_s)) = (c.push(&gray), self.last_t_s) {
            self.motions.push(Motion { t0_s, t1_s: t_s, shift });
        }
        self.last_t_s = Some(t_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::landmarks::bundled_site;
    use sightline_sensors::Sample;
    use sightline_sim::Rig;
    use sightline_sim::{RigParams, Scenario};

    /// The simulated camera at 50 ms (the case): its frames' motion against the
    /// rig's gyros gives the latency within ±2 ms.
    #[test]
    fn the_simulated_cameras_latency_is_found() {
        let site = bundled_site("hrl-254").expect("bundled").expect("loads");
        let params = RigParams { camera_size_px: [320, 180], ..RigParams::default() };
        let mut rig = Rig::new(Scenario::Session, &site, &params, 3, Some(12.0));
        let mut truth = rig.restarted();
        let mut gyro = Vec::new();
        let mut out = Vec::new();
        while rig.step(&mut out) {
            for s in out.drain(..) {
                if let Sample::Gyro(g) = s.sample {
                    gyro.push(g);
                }
            }
        }
        let landmarks: Vec<_> = site.landmarks.iter().map(|l| l.position).collect();
        let cam = sightline_sim::camera::SimCamera::new(&params, truth.eye(), &landmarks, 1.0);
        let mut tracker = MotionTracker::new();
        for k in 0..300 {
            let f = cam.frame(k, |t| truth.true_orientation_at(t));
            tracker.push(cam.arrival_s(k), &f.rgba, f.width, f.height);
        }
        let bias = DVec3::from_array(params.gyro_bias_dps).map(f64::to_radians);
        let rig = CameraRig {
            sensor_from_camera: DQuat::IDENTITY,
            focal_px: cam.camera.focal_px(),
            bias_rps: bias,
            scale: DVec3::ONE,
        };
        let l = estimate(&tracker.motions, &gyro, &rig).expect("a latency");
        assert!((l.latency_s - 0.05).abs() < 0.002, "{l:?}");
        assert!(l.sigma_s < 0.002 && l.pairs > 200, "{l:?}");
        assert!((l.scale - 1.0).abs() < 0.1, "{l:?}");
    }

    #[test]
    fn too_few_pairs_is_said() {
        let rig = CameraRig {
            sensor_from_camera: DQuat::IDENTITY,
            focal_px: 400.0,
            bias_rps: DVec3::ZERO,
            scale: DVec3::ONE,
        };
        let e = estimate(&[], &[], &rig).expect_err("none");
        assert_eq!(e, CameraLatencyError::TooFewPairs { usable: 0, given: 0 });
        assert!(e.to_string().contains("at least 30"));
    }
}
