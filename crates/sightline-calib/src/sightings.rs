//! Sightings of imperfectly surveyed landmarks. A landmark placed from a map is off by
//! tens of metres: at 1 km that is a degree and more of bearing, at 30 km a few
//! hundredths. So each sighting is weighted by the angle its landmark's position
//! uncertainty subtends (`uncertainty_m`, or [`DEFAULT_UNCERTAINTY_M`]) together with the
//! aim's own ([`AIM_SIGMA_DEG`]); the map's constant is their weighted mean made robust
//! (Huber weights at [`HUBER_SIGMAS`] σ, iterated); a sighting further than
//! [`OUTLIER_SIGMAS`] σ from what the others say is reported and left out, so one bad
//! landmark never bends the map.

use super::circular_mean;
use sightline_core::attitude::wrap_pi;
use sightline_core::geo::Observation;
use sightline_core::landmarks::DEFAULT_UNCERTAINTY_M;

/// How well a held line of sight is on its landmark, and the compass words averaged
/// over the hold, degrees (1σ): a crosshair held by a head or a hand for a second or two.
pub const AIM_SIGMA_DEG: f64 = 0.15;
/// Residuals beyond this many σ get Huber's falling weight.
pub const HUBER_SIGMAS: f64 = 2.0;
/// A sighting this many σ from the weighted constant is left out.
pub const OUTLIER_SIGMAS: f64 = 3.0;

/// One sighting measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Sight {
    /// Landmark id.
    pub id: String,
    /// The event's line in the log.
    pub line: u64,
    /// The landmark's true bearing from the standpoint, radians.
    pub bearing_rad: f64,
    /// The measured heading (after declination), radians.
    pub measured_rad: f64,
    /// The landmark's range, m.
    pub range_m: f64,
    /// The uncertainty of the sighting as an angle, radians (1σ).
    pub sigma_rad: f64,
    /// Left out as too far from the others.
    pub outlier: bool,
}

impl Sight {
    /// A sighting of the landmark seen as `seen`, held at heading `measured_rad`, its
    /// position uncertain by `uncertainty_m` (the file's, if it says).
    #[must_use]
    pub fn new(
        id: &str,
        line: u64,
        seen: &Observation,
        measured_rad: f64,
        uncertainty_m: Option<f64>,
    ) -> Self {
        let u = uncertainty_m.unwrap_or(DEFAULT_UNCERTAINTY_M);
        let position = (u / seen.range_m.max(1.0)).atan();
        let sigma_rad = position.hypot(AIM_SIGMA_DEG.to_radians());
        Self {
            id: id.to_owned(),
            line,
            bearing_rad: seen.bearing_rad,
            measured_rad,
            range_m: seen.range_m,
            sigma_rad,
            outlier: false,
        }
    }

    /// The note saying why it was left out, with its residual before the map `e`.
    #[must_use]
    pub fn outlier_note(&self, e: f64) -> String {
        let what = if self.range_m.is_finite() {
            format!("a landmark {:.1} km away", self.range_m / 1000.0)
        } else {
            "a body in the sky".to_owned()
        };
        format!(
            "sighting of {:?} (line {}) left out: its residual {:+.2}° lies over {OUTLIER_SIGMAS}σ from what the other sightings say, for {what} known to ±{:.2}°",
            self.id,
            self.line,
            wrap_pi(e).to_degrees(),
            self.sigma_rad.to_degrees()
        )
    }
}

/// Huber's weight of a residual `z` σ out.
fn huber(z: f64) -> f64 {
    if z.abs() <= HUBER_SIGMAS { 1.0 } else { HUBER_SIGMAS / z.abs() }
}

/// The weighted, robust constant of residuals `e` (radians) with uncertainties `sigma`,
/// and which of them lie beyond [`OUTLIER_SIGMAS`] of it (left out of the constant).
#[must_use]
pub fn robust_offset(e: &[f64], sigma: &[f64]) -> (f64, Vec<bool>) {
    let mut offset = circular_mean(e.iter().copied()).unwrap_or(0.0);
    let mut out = vec![false; e.len()];
    for _ in 0..20 {
        let (mut num, mut den) = (0.0, 0.0);
        for ((&r, &s), &o) in e.iter().zip(sigma).zip(&out) {
            if o {
                continue;
            }
            let d = wrap_pi(r - offset);
            let w = huber(d / s) / (s * s);
            num += w * d;
            den += w;
        }
        if den <= 0.0 {
            break;
        }
        let step = num / den;
        offset = wrap_pi(offset + step);
        let next: Vec<bool> = e
            .iter()
            .zip(sigma)
            .map(|(&r, &s)| wrap_pi(r - offset).abs() > OUTLIER_SIGMAS * s)
            .collect();
        // Never leave out more than half: with that many disagreeing, the constant is
        // what they all say.
        if next.iter().filter(|o| **o).count() * 2 <= e.len() {
            out = next;
        }
        if step.abs() < 1e-9 {
            break;
        }
    }
    (offset, out)
}

/// A fit of `points` (heading, residual) with uncertainties `sigma` by `fit(points,
/// weights)`, refitted with Huber weights and without the points left beyond
/// [`OUTLIER_SIGMAS`] of it; the fit on the 5° grid (degrees) and the points left out.
pub fn robust_fit(
    points: &[(f64, f64)],
    sigma: &[f64],
    fit: impl Fn(&[(f64, f64)], &[f64]) -> Vec<f64>,
) -> (Vec<f64>, Vec<bool>) {
    let base: Vec<f64> = sigma.iter().map(|s| 1.0 / (s * s)).collect();
    let mut weights = base.clone();
    let mut out = vec![false; points.len()];
    let mut grid = fit(points, &weights);
    for _ in 0..10 {
        let map = sightline_core::profile::CompassMap {
            step_deg: sightline_core::profile::CompassMap::STEP_DEG,
            correction_deg: grid.clone(),
            tilt_terms: None,
        };
        let z: Vec<f64> = points
            .iter()
            .zip(sigma)
            .map(|(&(h, y), &s)| wrap_pi(y - map.correction_rad(h)) / s)
            .collect();
        let next: Vec<bool> = z.iter().map(|z| z.abs() > OUTLIER_SIGMAS).collect();
        if next.iter().filter(|o| **o).count() * 2 <= points.len() {
            out = next;
        }
        weights = base
            .iter()
            .zip(&z)
            .zip(&out)
            .map(|((w, z), o)| if *o { 0.0 } else { w * huber(*z) })
            .collect();
        let refit = fit(points, &weights);
        let moved = refit.iter().zip(&grid).fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        grid = refit;
        if moved < 1e-6 {
            break;
        }
    }
    (grid, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_bad_landmark_is_left_out_and_does_not_move_the_constant() {
        // Ten sightings agreeing on +0.5° (±0.2° each), one 6° off.
        let mut e: Vec<f64> =
            (0..10).map(|k| (0.5 + 0.05 * f64::from(k % 3) - 0.05).to_radians()).collect();
        let mut sigma = vec![0.2f64.to_radians(); 10];
        e.push(6.5f64.to_radians());
        sigma.push(0.3f64.to_radians());
        let (offset, out) = robust_offset(&e, &sigma);
        assert!((offset.to_degrees() - 0.5).abs() < 0.05, "{}", offset.to_degrees());
        assert_eq!(out.iter().filter(|o| **o).count(), 1);
        assert!(out[10]);
    }

    #[test]
    fn near_uncertain_landmarks_count_for_less() {
        // A near landmark (±2°) 3° off and a far one (±0.15°) at 0: the constant stays
        // near the far one.
        let (offset, out) =
            robust_offset(&[3f64.to_radians(), 0.0], &[2f64.to_radians(), 0.15f64.to_radians()]);
        assert!(offset.to_degrees().abs() < 0.1, "{}", offset.to_degrees());
        assert!(!out[0] && !out[1], "3° is within 3σ of a ±2° landmark");
    }
}
