//! What the tracker reports: an estimate of one mode with its health and uncertainty,
//! predicted to a display's moment.

use glam::{DQuat, DVec3};

use sightline_core::geo::Geodetic;

use crate::bound;
use crate::{FilterKind, Mode, predict};

/// How the tracker is doing, for the status panel and logs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Health {
    /// Whether the stabilized engine has an orientation yet.
    pub initialized: bool,
    /// Gyro samples taken.
    pub gyro_samples: u64,
    /// Compass words (or IMU compass windows) used.
    pub compass_used: u64,
    /// Compass words skipped: E002/E004, fields missing, or not finite.
    pub compass_skipped: u64,
    /// Samples refused as not finite or physically impossible (a NaN or a wild value
    /// from a device).
    pub rejected_samples: u64,
    /// Receive time of the last gyro sample, s (NaN: none yet).
    pub last_gyro_s: f64,
    /// Receive time of the last usable compass word, s (NaN: none yet).
    pub last_compass_s: f64,
    /// The engine's gyro bias estimate (added to the profile's), rad/s.
    pub bias_rps: DVec3,
    /// The weight the engine gave the last compass or magnetometer correction (1: full
    /// trust; 0: rejected as a disturbance).
    pub compass_weight: f64,
    /// The declination in force, radians.
    pub declination_rad: f64,
    /// Compass words older than the history ring (compared against its oldest entry).
    pub history_short: u64,
    /// Times the gyro's device clock stalled, went back or jumped (each started its
    /// mapping onto the session clock again).
    pub device_time_resets: u64,
    /// The RMS of the compass words' heading innovations against the stabilized
    /// estimate lately ([`bound::Consistency`]), rad (NaN before the first).
    pub innovation_rad: f64,
}

impl Default for Health {
    fn default() -> Self {
        Self {
            initialized: false,
            gyro_samples: 0,
            compass_used: 0,
            compass_skipped: 0,
            rejected_samples: 0,
            last_gyro_s: f64::NAN,
            last_compass_s: f64::NAN,
            bias_rps: DVec3::ZERO,
            compass_weight: 1.0,
            declination_rad: 0.0,
            history_short: 0,
            device_time_resets: 0,
            innovation_rad: f64::NAN,
        }
    }
}

/// The tracker's latest estimate: what the worker publishes and the renderer predicts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// The time it describes: the newest sample it includes, s.
    pub t_s: f64,
    /// `ned_from_sensor` (identity before the first compass word).
    pub ned_from_sensor: DQuat,
    /// Body rate, rad/s, FRD (zero in the raw and calibrated modes, which do not
    /// predict).
    pub rate_rps: DVec3,
    /// Body angular acceleration, rad/s² (the slope of the last gyro rates:
    /// [`predict`]; zero in the raw and calibrated modes).
    pub accel_rps2: DVec3,
    /// The mode it comes from.
    pub mode: Mode,
    /// The stabilized engine.
    pub filter: FilterKind,
    /// The last GPS position, where there is one.
    pub position: Option<Geodetic>,
    /// Health.
    pub health: Health,
    /// What the registration-error bound needs ([`Self::bound`]).
    pub uncertainty: bound::Uncertainty,
}

impl Default for Estimate {
    fn default() -> Self {
        Self {
            t_s: f64::NAN,
            ned_from_sensor: DQuat::IDENTITY,
            rate_rps: DVec3::ZERO,
            accel_rps2: DVec3::ZERO,
            mode: Mode::default(),
            filter: FilterKind::default(),
            position: None,
            health: Health::default(),
            uncertainty: bound::Uncertainty::default(),
        }
    }
}

/// Turn `q` (`ned_from_sensor`) on by body rate `rate_rps` for `dt_s` seconds: the
/// paper's linear motion model, by quaternion multiplication.
#[must_use]
pub fn rotate_by_rate(q: DQuat, rate_rps: DVec3, dt_s: f64) -> DQuat {
    (q * DQuat::from_scaled_axis(rate_rps * dt_s)).normalize()
}

impl Estimate {
    /// The registration-error bound of this estimate predicted to `t_display_s`
    /// ([`bound`]).
    #[must_use]
    pub fn bound(&self, t_display_s: f64) -> sightline_core::bound::Bound {
        let h = t_display_s - self.t_s;
        self.uncertainty.bound(if h.is_finite() { h } else { 0.0 })
    }

    /// The orientation at display time `t_display_s`: the estimate turned on by its
    /// rate for the time between (the paper's one-frame-ahead predictor, for any
    /// horizon), and by half its angular acceleration times the time squared, up to
    /// [`predict::MAX_HORIZON_S`]. Raw and calibrated estimates have no rate and are
    /// returned as they are.
    #[must_use]
    pub fn predict(&self, t_display_s: f64) -> DQuat {
        let dt = t_display_s - self.t_s;
        if dt.is_finite() && self.rate_rps != DVec3::ZERO {
            let a = dt.clamp(-predict::MAX_HORIZON_S, predict::MAX_HORIZON_S);
            let turn = self.rate_rps * dt + self.accel_rps2 * (0.5 * a * a.abs());
            (self.ned_from_sensor * DQuat::from_scaled_axis(turn)).normalize()
        } else {
            self.ned_from_sensor
        }
    }
}
