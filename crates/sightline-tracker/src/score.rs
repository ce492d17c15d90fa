//! Orientation error against truth with BROAD's metric (Laidig et al., *Data* 2021,
//! `broad_utils.py`): the error quaternion in the earth frame, q_err = q_est ⊗ q_true⁻¹,
//! and from it
//!
//! - total error 2·acos(|w|): the whole rotation between estimate and truth;
//! - heading error 2·atan(|z| / |w|): its part about the vertical (NED's z is vertical
//!   as ENU's is, so the formula carries over);
//! - inclination error 2·acos(√(w² + z²)): the rest, the tilt;
//!
//! each as an RMSE over the samples in `movement 1` phases (all samples with truth,
//! when the log has no `movement` events), in degrees.

use glam::DQuat;

/// One sample's errors, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientationError {
    /// The whole angle between estimate and truth.
    pub total_rad: f64,
    /// About the vertical.
    pub heading_rad: f64,
    /// The tilt part.
    pub inclination_rad: f64,
}

/// BROAD's errors of `estimate` against `truth` (both `ned_from_sensor`).
#[must_use]
pub fn orientation_error(estimate: DQuat, truth: DQuat) -> OrientationError {
    let e = (estimate * truth.inverse()).normalize();
    let (w, z) = (e.w.abs(), e.z.abs());
    OrientationError {
        total_rad: 2.0 * w.clamp(0.0, 1.0).acos(),
        heading_rad: 2.0 * z.atan2(w),
        inclination_rad: 2.0 * (e.w * e.w + e.z * e.z).sqrt().clamp(0.0, 1.0).acos(),
    }
}

/// RMS errors, degrees.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BroadRmse {
    /// Total error RMSE, degrees.
    pub total_deg: f64,
    /// Heading error RMSE, degrees.
    pub heading_deg: f64,
    /// Inclination error RMSE, degrees.
    pub inclination_deg: f64,
    /// Samples scored.
    pub samples: u64,
}

/// Sums for the RMSEs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BroadScore {
    n: u64,
    total: f64,
    heading: f64,
    inclination: f64,
}

impl BroadScore {
    /// Add one sample.
    pub fn add(&mut self, e: OrientationError) {
        self.n += 1;
        self.total += e.total_rad * e.total_rad;
        self.heading += e.heading_rad * e.heading_rad;
        self.inclination += e.inclination_rad * e.inclination_rad;
    }

    /// The RMSEs so far; `None` before any sample.
    #[must_use]
    pub fn rmse(&self) -> Option<BroadRmse> {
        if self.n == 0 {
            return None;
        }
        let n = self.n as f64;
        Some(BroadRmse {
            total_deg: (self.total / n).sqrt().to_degrees(),
            heading_deg: (self.heading / n).sqrt().to_degrees(),
            inclination_deg: (self.inclination / n).sqrt().to_degrees(),
            samples: self.n,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::attitude::EulerZyx;

    #[test]
    fn splits_heading_from_inclination() {
        let truth = EulerZyx::from_degrees(30.0, 10.0, -5.0).to_quat();
        // A pure heading error: a turn about the vertical in the earth frame.
        let turned = DQuat::from_rotation_z(3f64.to_radians()) * truth;
        let e = orientation_error(turned, truth);
        assert!((e.total_rad.to_degrees() - 3.0).abs() < 1e-9);
        assert!((e.heading_rad.to_degrees() - 3.0).abs() < 1e-9);
        assert!(e.inclination_rad.to_degrees().abs() < 1e-6);
        // A pure tilt error: about a horizontal earth axis.
        let tilted = DQuat::from_rotation_x(2f64.to_radians()) * truth;
        let e = orientation_error(tilted, truth);
        assert!((e.inclination_rad.to_degrees() - 2.0).abs() < 1e-9);
        assert!(e.heading_rad.to_degrees().abs() < 1e-9);
        // The sign of the quaternion does not matter.
        let e = orientation_error(-turned, truth);
        assert!((e.total_rad.to_degrees() - 3.0).abs() < 1e-9);
    }

    #[test]
    fn rmse_of_constant_error_is_that_error() {
        let mut s = BroadScore::default();
        assert!(s.rmse().is_none());
        let truth = DQuat::IDENTITY;
        for _ in 0..10 {
            s.add(orientation_error(DQuat::from_rotation_z(0.1), truth));
        }
        let r = s.rmse().expect("scored");
        assert!((r.total_deg - 0.1f64.to_degrees()).abs() < 1e-9);
        assert_eq!(r.samples, 10);
    }
}
