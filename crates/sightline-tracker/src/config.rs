//! What a tracker is set up with: its mode, its engine, the paper's gains, where the
//! declination comes from.

use sightline_core::geo::CalendarDate;
use sightline_core::profile::Profile;

use crate::robust;

/// What the tracker reports (the paper's demonstration modes, section 5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The compass alone, declination applied (16 Hz, with its latency).
    Raw,
    /// The compass with the calibration profile's distortion map.
    Calibrated,
    /// Gyros fused with the calibrated compass, latency compensated, predicted.
    #[default]
    Stabilized,
}

impl Mode {
    /// All three, in the paper's order.
    pub const ALL: [Mode; 3] = [Mode::Raw, Mode::Calibrated, Mode::Stabilized];
}

sightline_core::choices!(Mode {
    Raw => "raw",
    Calibrated => "calibrated",
    Stabilized => "stabilized",
});

/// Which engine runs the stabilized mode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FilterKind {
    /// The paper's constant-gain filter over the TCM2 angles, equations (1) and (2).
    Paper,
    /// Ours: quaternion complementary filter with online gyro bias, motion-adaptive
    /// gains and rejection of magnetic and acceleration disturbances.
    #[default]
    Robust,
    /// VQF (Laidig & Seel 2023) through the `vqf-rs` crate; for 9-axis IMUs.
    Vqf,
    /// The autopilot's own estimate (MAVLink ATTITUDE / ATTITUDE_QUATERNION), to compare
    /// against; not among [`FilterKind::ALL`] (a log without it has none).
    Device,
}

impl FilterKind {
    /// All three.
    pub const ALL: [FilterKind; 3] = [FilterKind::Paper, FilterKind::Robust, FilterKind::Vqf];
}

sightline_core::choices!(FilterKind {
    Paper => "paper",
    Robust => "robust",
    Vqf => "vqf",
    Device => "device",
});

/// The paper's two gains (section 4.3): trust in the compass and in the gyros, 0..=1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperGains {
    /// g_c, applied to each compass word (the paper: 0.05).
    pub compass: f64,
    /// g_g, applied to each gyro sample (the paper: 1.0, "essentially integrating").
    pub gyro: f64,
}

impl Default for PaperGains {
    fn default() -> Self {
        Self { compass: 0.05, gyro: 1.0 }
    }
}

/// Where the magnetic declination comes from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DeclinationSource {
    /// A fixed value, radians (the profile's, or given).
    Fixed(f64),
    /// WMM at the first GPS fix and this date (RMC's date, when it gives one, wins);
    /// 0 until a fix arrives (BROAD's logs have no GPS and need none).
    Wmm(CalendarDate),
}

/// How a tracker is set up.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerConfig {
    /// The stabilized engine.
    pub filter: FilterKind,
    /// The paper filter's gains.
    pub gains: PaperGains,
    /// The robust filter's parameters.
    pub robust: robust::RobustParams,
    /// The calibration: gyro bias and scale, compass latency, compass map (and
    /// declination, when it has one).
    pub profile: Profile,
    /// Where the declination comes from when the profile has none.
    pub declination: DeclinationSource,
    /// The gyro rate the history ring is sized for, Hz (faster input still works; the
    /// ring then spans less time and lookups older than it use its oldest entry).
    pub nominal_gyro_rate_hz: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            filter: FilterKind::default(),
            gains: PaperGains::default(),
            robust: robust::RobustParams::default(),
            profile: Profile::uncalibrated(),
            declination: DeclinationSource::Wmm(CalendarDate::today()),
            nominal_gyro_rate_hz: 1000.0,
        }
    }
}

impl TrackerConfig {
    /// Use `deg` (east) as the declination, in place of the profile's and of WMM's.
    #[must_use]
    pub fn with_declination_deg(mut self, deg: f64) -> Self {
        self.profile.declination = Some(sightline_core::profile::Declination { deg });
        self.declination = DeclinationSource::Fixed(deg.to_radians());
        self
    }
}
