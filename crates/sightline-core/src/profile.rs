//! The calibration profile (DESIGN.md, "The calibration profile"): plain data that
//! `calib` writes and `fusion` applies, so neither knows the other's internals.
//!
//! ```toml
//! version = 1
//! [declination]
//! deg = 11.4                     # true heading = magnetic heading + declination
//! [gyro]
//! bias_dps = [0.0, 0.0, 0.0]     # subtracted from the gyro rates
//! scale = [1.0, 1.0, 1.0]        # multiplies the rates after the bias
//! notch_hz = 322.0               # optional: a noise spike notched out (notch_width_hz, 30)
//! [latency]
//! compass_ms = 92.0              # the compass word describes the moment this long before its receipt
//! camera_ms = 0.0                # a camera frame's arrival minus its mid-exposure
//! [compass_map]
//! step_deg = 5.0
//! correction_deg = [ ... ]       # true minus measured (after declination), at measured 0, 5, ..., 355
//! tilt_terms = [0.0, 0.0, 0.0, 0.0]  # optional: its change with tilt (degrees per degree)
//! [compass]
//! convention = "paper"           # or "axis": how the compass reports its tilt (DESIGN.md)
//! tilt_coupling = 1.6            # its tilt error leaks into its heading × this (tan dip)
//! tilt_lag_ms = 150.0            # its tilt sensor's first-order lag
//! [alignment]
//! display_from_sensor_deg = [0.0, 0.0, 0.0]   # ZYX yaw, pitch, roll of the display's frame in the sensor's
//! [display]
//! hfov_deg = 40.0                # optional: the display's (camera's) calibrated field of view
//! ```
//!
//! A missing section takes its default: no declination (`deg = 0`), no bias, unit scale,
//! the paper's 92 ms, and an empty (all-zero) map.

use std::path::Path;

use glam::DVec3;

/// What a written profile starts with: its keys explained (comments; readers skip them).
const PROFILE_HEADER: &str = "\
# Sightline calibration profile (docs/contracts.md, \"The calibration profile\").
# declination.deg           true heading = magnetic heading + this, degrees east
# gyro.bias_dps             subtracted from the gyro rates, deg/s, per axis (x fwd, y right, z down)
# gyro.scale                multiplies the rates after the bias, per axis
# gyro.notch_hz, notch_width_hz  (optional) a noise spike notched out of the rates, Hz
# latency.compass_ms        a compass word describes the moment this long before its receipt
# latency.camera_ms         a camera frame's arrival minus its mid-exposure, ms (video see-through)
# compass_map.step_deg      spacing of the map's samples, degrees
# compass_map.correction_deg  true minus measured heading (after declination), degrees, at
#                           measured headings 0, step, 2 step, ...; linear between, periodic
# compass.convention        how the compass reports tilt: \"paper\" (pitch = elevation, tan roll =
#                           tan phi / cos theta) or \"axis\" (per-axis liquid angles)
# compass_map.tilt_terms    (optional) the correction's change with tilt, degrees per degree:
#                           pitch sin h, pitch cos h, roll sin h, roll cos h (h: measured heading)
# compass.tilt_coupling     the compass's tilt error leaks into its heading times this
#                           (tan dip for a tilt-compensated magnetometer; 0: no leak)
# compass.tilt_lag_ms       the tilt sensor settles as a first-order lag of this time constant
# bound.map_residual_deg    what the compass map leaves, 1 sigma, degrees (the registration bound)
# bound.latency_sigma_ms    the compass latency's standard error, ms
# bound.bias_sigma_dps      the gyro bias's standard error, deg/s
# bound.gyro_scale_sigma    the gyro scale's standard error, a fraction (0.005: half a percent)
# alignment.display_from_sensor_deg  ZYX yaw, pitch, roll of the display's (camera's) frame in
#                           the sensor's, degrees: ned_from_display = ned_from_sensor R(yaw, pitch, roll)
# display.hfov_deg          (optional) the display's horizontal field of view as calibrated, degrees
";

/// The largest profile file read, bytes (a compass map of 1° steps is about 4 KB).
pub const MAX_PROFILE_BYTES: u64 = 1 << 20;

/// The largest gyro bias a profile may carry, °/s: the tracker refuses rates past
/// `fusion::MAX_RATE_RPS` (about 5 700 °/s) as device faults.
pub const MAX_GYRO_BIAS_DPS: f64 = 6000.0;
/// The gyro scales a profile may carry (`calibrate --gyro-scale`'s range).
pub const MIN_GYRO_SCALE: f64 = 1e-6;
/// See [`MIN_GYRO_SCALE`].
pub const MAX_GYRO_SCALE: f64 = 1e6;

/// The largest tilt coupling a profile may carry (tan 84°: a field that steep leaves a
/// compass no heading worth the name).
pub const MAX_TILT_COUPLING: f64 = 10.0;

/// The longest tilt-sensor lag a profile may carry, ms.
pub const MAX_TILT_LAG_MS: f64 = 2000.0;

/// The paper's measured compass latency, ms (section 4.2, Figure 7).
pub const PAPER_COMPASS_LATENCY_MS: f64 = 92.0;

/// Why a profile could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// What the system said (in the message, not a source: printed once).
        error: std::io::Error,
    },
    /// A file too large to be a profile.
    #[error("{path}: {bytes} bytes: a profile is at most {MAX_PROFILE_BYTES} bytes")]
    TooLarge {
        /// The file.
        path: String,
        /// Its size.
        bytes: u64,
    },
    /// The TOML does not parse, or names a key the profile does not have.
    #[error("{path}: {reason}")]
    Toml {
        /// The file.
        path: String,
        /// What the TOML reader said (it names the line and key).
        reason: String,
    },
    /// A value out of its range.
    #[error("{path}: {error}")]
    Value {
        /// The file.
        path: String,
        /// Which value, and why (in the message, not a source: printed once).
        error: ValueError,
    },
}

/// A profile value out of its range, named by its key.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValueError {
    /// An unknown format version.
    #[error("version = {0}: only version 1 is known")]
    Version(u32),
    /// A declination beyond ±180°.
    #[error("declination.deg = {0}: must lie in ±180")]
    Declination(f64),
    /// A bias that is not a number, or past any gyro's range.
    #[error("gyro.bias_dps[{axis}] = {value}: must lie in ±{MAX_GYRO_BIAS_DPS}")]
    GyroBias {
        /// The axis, 0..3.
        axis: usize,
        /// Its value.
        value: f64,
    },
    /// A scale that is not positive, or past its range.
    #[error("gyro.scale[{axis}] = {value}: must lie in [{MIN_GYRO_SCALE}, {MAX_GYRO_SCALE}]")]
    GyroScale {
        /// The axis, 0..3.
        axis: usize,
        /// Its value.
        value: f64,
    },
    /// A notch that is not a positive frequency, or a width that is not positive.
    #[error("gyro.{key} = {value}: must be a positive frequency, Hz")]
    Notch {
        /// `notch_hz` or `notch_width_hz`.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// A latency out of range.
    #[error(
        "latency.compass_ms = {0}: must lie in [{lo}, {hi})",
        lo = Latency::RANGE_MS.start,
        hi = Latency::RANGE_MS.end
    )]
    Latency(f64),
    /// The camera's latency out of range.
    #[error(
        "latency.camera_ms = {0}: must lie in [{lo}, {hi})",
        lo = Latency::RANGE_MS.start,
        hi = Latency::RANGE_MS.end
    )]
    CameraLatency(f64),
    /// A tilt coupling that no compass has.
    #[error("compass.tilt_coupling = {0}: must lie in ±10 (tan of the dip: 5.7 at 80°)")]
    TiltCoupling(f64),
    /// A boresight angle out of range.
    #[error("alignment.display_from_sensor_deg[{axis}] = {value}: must lie in ±45 degrees")]
    Alignment {
        /// 0 yaw, 1 pitch, 2 roll.
        axis: usize,
        /// Its value.
        value: f64,
    },
    /// A field of view out of range.
    #[error(
        "display.hfov_deg = {0}: must lie in [{lo}, {hi}] degrees",
        lo = DisplayCal::HFOV_RANGE_DEG.start(),
        hi = DisplayCal::HFOV_RANGE_DEG.end()
    )]
    Hfov(f64),
    /// A bound input out of range.
    #[error("bound.{key} = {value}: must lie in [0, {max}]")]
    Bound {
        /// The key.
        key: &'static str,
        /// Its value.
        value: f64,
        /// The most it may be.
        max: f64,
    },
    /// A tilt lag out of range.
    #[error("compass.tilt_lag_ms = {0}: must lie in [0, 2000]")]
    TiltLag(f64),
    /// A tilt term no compass has (a degree of heading per degree of tilt is iron as
    /// strong as the earth's field).
    #[error("compass_map.tilt_terms has {0}: each must lie in ±1 (degrees per degree)")]
    TiltTerm(f64),
    /// A map step that does not divide a turn.
    #[error("compass_map.step_deg = {0}: must divide 360")]
    MapStep(f64),
    /// A map of the wrong length.
    #[error("compass_map.correction_deg has {found} values; step_deg = {step} needs {needed}")]
    MapLength {
        /// Values given.
        found: usize,
        /// The step.
        step: f64,
        /// Values the step needs.
        needed: usize,
    },
    /// A correction beyond ±180°.
    #[error("compass_map.correction_deg[{index}] = {value}: must lie in ±180")]
    MapValue {
        /// Which.
        index: usize,
        /// Its value.
        value: f64,
    },
}

/// `[declination]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Declination {
    /// True heading = magnetic heading + `deg`, degrees east.
    pub deg: f64,
}

/// `[gyro]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Gyro {
    /// Bias per axis, °/s, subtracted from the rates.
    pub bias_dps: [f64; 3],
    /// Scale per axis (a datasheet value), multiplying the rates after the bias.
    pub scale: [f64; 3],
    /// A noise spike to notch out of the rates, Hz (the paper's GyroChips: about 322;
    /// `None`: no notch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notch_hz: Option<f64>,
    /// The notch's stop band, Hz (default 30: the paper's 310–340 Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notch_width_hz: Option<f64>,
}

impl Default for Gyro {
    fn default() -> Self {
        Self { bias_dps: [0.0; 3], scale: [1.0; 3], notch_hz: None, notch_width_hz: None }
    }
}

/// `[latency]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Latency {
    /// How long before its receipt the moment a compass word describes lies, ms.
    pub compass_ms: f64,
    /// A camera frame's arrival minus its mid-exposure, ms (video see-through: its
    /// labels are drawn with the pose this long before the frame arrived).
    pub camera_ms: f64,
}

impl Latency {
    /// The latencies a profile, and the command line's overrides, take, ms.
    pub const RANGE_MS: std::ops::Range<f64> = 0.0..1000.0;
}

impl Default for Latency {
    fn default() -> Self {
        Self { compass_ms: PAPER_COMPASS_LATENCY_MS, camera_ms: 0.0 }
    }
}

/// `[compass_map]`: the heading correction, true minus measured (after declination),
/// sampled at measured headings 0, step, 2·step, … and linearly interpolated, periodic.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct CompassMap {
    /// Spacing of the samples, degrees (5, as the paper's turntable maps).
    pub step_deg: f64,
    /// Corrections, degrees, at measured headings 0, step, …, 360 − step. Empty: none.
    pub correction_deg: Vec<f64>,
    /// How the distortion changes with tilt, to first order: the correction grows by
    /// t₀ θ sin ψ + t₁ θ cos ψ + t₂ φ sin ψ + t₃ φ cos ψ (degrees per degree), θ and φ the
    /// compass's pitch and roll, ψ the measured heading after declination. Iron on the
    /// rig is seen tilted with it: a vertical hard-iron part b_z turns the heading by
    /// about (b_z / B_h)(φ cos ψ − θ sin ψ). `None`: level distortion only.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tilt_terms: Option<[f64; 4]>,
}

impl Default for CompassMap {
    fn default() -> Self {
        Self { step_deg: Self::STEP_DEG, correction_deg: Vec::new(), tilt_terms: None }
    }
}

impl CompassMap {
    /// The spacing calibration writes its maps at, degrees (the paper's 5°).
    pub const STEP_DEG: f64 = 5.0;

    /// The correction at measured heading `heading_rad` (after declination), radians:
    /// linear between samples, periodic (no step at 0°/360°).
    #[must_use]
    pub fn correction_rad(&self, heading_rad: f64) -> f64 {
        let n = self.correction_deg.len();
        if n == 0 {
            return 0.0;
        }
        let x = heading_rad.to_degrees().rem_euclid(360.0) / self.step_deg;
        let i = (x.floor() as usize) % n;
        let f = x - x.floor();
        let a = self.correction_deg[i];
        let b = self.correction_deg[(i + 1) % n];
        (a + f * (b - a)).to_radians()
    }

    /// What tilt adds to the correction ([`Self::tilt_terms`]) at measured heading
    /// `heading_rad` (after declination) and the compass's `pitch_rad`, `roll_rad`,
    /// radians.
    #[must_use]
    pub fn tilt_correction_rad(&self, heading_rad: f64, pitch_rad: f64, roll_rad: f64) -> f64 {
        let Some([t0, t1, t2, t3]) = self.tilt_terms else {
            return 0.0;
        };
        let (s, c) = heading_rad.sin_cos();
        pitch_rad * (t0 * s + t1 * c) + roll_rad * (t2 * s + t3 * c)
    }
}

/// A compass heading as the raw and calibrated modes take it, radians, true (not
/// wrapped to a turn).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heading {
    /// The magnetic heading plus the declination: the raw mode's.
    pub raw_rad: f64,
    /// And corrected by the compass map: the calibrated mode's.
    pub calibrated_rad: f64,
}

/// `[compass]`: how the compass reports its tilt.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Compass {
    /// The paper's angles (the default) or per-axis liquid angles (DESIGN.md, "TCM2
    /// angles").
    pub convention: crate::attitude::TiltConvention,
    /// How far the compass's tilt error leaks into its heading: a tilt-compensated
    /// magnetometer levels its field with the tilt it measures, so a tilt error δ turns
    /// its heading by k (δφ cos ψ − δθ sin ψ), ψ the magnetic heading, k = tan(dip)
    /// (`calib::latency` fits it; 0, the default: no leak). The tracker takes it back
    /// out against its own tilt (the tracker's `CompassObs::heading_unleaked`).
    pub tilt_coupling: f64,
    /// The tilt sensor's lag, ms: a fluid inclinometer settles to the apparent vertical
    /// as a first-order lag of this time constant (0, the default: none). The robust
    /// filter compares a word's tilt with its own passed through the same lag.
    pub tilt_lag_ms: f64,
}

/// A calibration profile; its default is [`Profile::uncalibrated`]. Keys it does not
/// know are ignored (DESIGN.md), so a newer profile still reads.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Profile {
    /// Format version (1).
    pub version: u32,
    /// Magnetic declination; `None` when the profile does not say (the tracker then
    /// takes WMM's at the GPS position, or 0 without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub declination: Option<Declination>,
    /// Gyro bias and scale.
    #[serde(default)]
    pub gyro: Gyro,
    /// Compass latency.
    #[serde(default)]
    pub latency: Latency,
    /// Compass distortion map.
    #[serde(default)]
    pub compass_map: CompassMap,
    /// How the compass reports its tilt.
    #[serde(default)]
    pub compass: Compass,
    /// What the registration-error bound needs from calibration (issue 15).
    #[serde(default)]
    pub bound: BoundInputs,
    /// The display's (or camera's) frame in the sensor's: the boresight.
    #[serde(default)]
    pub alignment: Alignment,
    /// The display's field of view, where calibrated.
    #[serde(default)]
    pub display: DisplayCal,
}

/// `[alignment]`: how the display's (or camera's) line of sight sits on the sensors. Its
/// angles are the ZYX yaw, pitch and roll of the display's frame in the sensor's, so
/// `ned_from_display = ned_from_sensor · R(yaw, pitch, roll)`: a display pitched up by
/// 1.5° against the sensors shows a level landmark 1.5° below its centre when the sensors
/// read level. A yaw cannot be told from the compass map's constant (the sightings that
/// set one set the other), so `calibrate` leaves it 0 and the map holds it.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct Alignment {
    /// Yaw, pitch, roll, degrees.
    pub display_from_sensor_deg: [f64; 3],
}

impl Alignment {
    /// The largest angle a profile may carry, degrees: a display further off its sensors
    /// than this is mounted wrong, not misaligned.
    pub const MAX_DEG: f64 = 45.0;

    /// The rotation `sensor_from_display`: the display's attitude in the sensor's frame.
    #[must_use]
    pub fn sensor_from_display(&self) -> glam::DQuat {
        let [y, p, r] = self.display_from_sensor_deg.map(f64::to_radians);
        crate::attitude::EulerZyx { yaw_rad: y, pitch_rad: p, roll_rad: r }.to_quat()
    }

    /// Whether it is the identity (no boresight correction).
    #[must_use]
    pub fn is_identity(&self) -> bool {
        self.display_from_sensor_deg.iter().all(|a| *a == 0.0)
    }
}

/// `[display]`: what calibration found of the display's projection.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct DisplayCal {
    /// The horizontal field of view, degrees (`None`: not calibrated; the display's own
    /// or `--hfov-deg` holds). `--hfov-deg` given on the command line wins.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hfov_deg: Option<f64>,
}

impl DisplayCal {
    /// The fields of view a profile may carry, degrees.
    pub const HFOV_RANGE_DEG: std::ops::RangeInclusive<f64> = 1.0..=170.0;
}

/// `[bound]`: calibration's own uncertainties, for the registration-error bound
/// (the tracker's `bound`). The defaults are an uncalibrated rig's: a compass map not
/// measured (what 20–30° of distortion peak to peak leaves after a constant: 8° RMS), the
/// paper's latency known to 20 ms, a bias known to 0.1 °/s, a scale known to half a
/// percent (an assumption: a factory-trimmed MEMS gyro; an untrimmed part is specified
/// to ±3 %, the MPU-6000's datasheet, so a rig whose scale is the datasheet's says so).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct BoundInputs {
    /// The compass map's residual, 1σ, degrees: the sightings' RMS residual after the
    /// map (with the sweep's fit where there was one).
    pub map_residual_deg: f64,
    /// The compass latency's standard error, ms.
    pub latency_sigma_ms: f64,
    /// The gyro bias's standard error (the largest axis), °/s.
    pub bias_sigma_dps: f64,
    /// The gyro scale's standard error, a fraction: `calibrate` does not measure the
    /// scale (`--gyro-scale` gives it, from a datasheet), so it writes the default.
    pub gyro_scale_sigma: f64,
}

impl Default for BoundInputs {
    fn default() -> Self {
        Self {
            map_residual_deg: 8.0,
            latency_sigma_ms: 20.0,
            bias_sigma_dps: 0.1,
            gyro_scale_sigma: 0.005,
        }
    }
}

impl Default for Profile {
    fn default() -> Self {
        Self::uncalibrated()
    }
}

impl Profile {
    /// No calibration: version 1, every section at its default.
    #[must_use]
    pub fn uncalibrated() -> Self {
        Self {
            version: 1,
            declination: None,
            gyro: Gyro::default(),
            latency: Latency::default(),
            compass_map: CompassMap::default(),
            compass: Compass::default(),
            bound: BoundInputs::default(),
            alignment: Alignment::default(),
            display: DisplayCal::default(),
        }
    }

    /// Parse TOML text; `name` names the source in errors.
    pub fn from_toml(text: &str, name: &str) -> Result<Self, ProfileError> {
        let p: Self = toml::from_str(text)
            .map_err(|e| ProfileError::Toml { path: name.to_owned(), reason: e.to_string() })?;
        p.validate().map_err(|error| ProfileError::Value { path: name.to_owned(), error })?;
        Ok(p)
    }

    /// Read a profile file.
    pub fn load(path: &Path) -> Result<Self, ProfileError> {
        use std::io::Read as _;
        let name = || path.display().to_string();
        let file =
            std::fs::File::open(path).map_err(|error| ProfileError::Io { path: name(), error })?;
        // Read one byte past the limit to know it was passed (the TOML reader holds about
        // 48 bytes per line: 200 MB of newlines asked for 5 GB).
        let mut bytes = Vec::new();
        file.take(MAX_PROFILE_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|error| ProfileError::Io { path: name(), error })?;
        if bytes.len() as u64 > MAX_PROFILE_BYTES {
            let size = std::fs::metadata(path).map_or(0, |m| m.len()).max(bytes.len() as u64);
            return Err(ProfileError::TooLarge { path: name(), bytes: size });
        }
        let text = String::from_utf8(bytes).map_err(|e| ProfileError::Io {
            path: name(),
            error: std::io::Error::new(std::io::ErrorKind::InvalidData, e.utf8_error()),
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The profile as TOML, with a comment saying what each key means.
    #[must_use]
    pub fn to_toml(&self) -> String {
        let mut out = String::from(PROFILE_HEADER);
        out.push_str(&toml::to_string(self).unwrap_or_default());
        out
    }

    /// Write the profile.
    pub fn save(&self, path: &Path) -> Result<(), ProfileError> {
        std::fs::write(path, self.to_toml())
            .map_err(|error| ProfileError::Io { path: path.display().to_string(), error })
    }

    /// Check the values are usable; the error names the key.
    pub fn validate(&self) -> Result<(), ValueError> {
        if self.version != 1 {
            return Err(ValueError::Version(self.version));
        }
        if let Some(d) = &self.declination
            && !(d.deg.is_finite() && d.deg.abs() <= 180.0)
        {
            return Err(ValueError::Declination(d.deg));
        }
        for (axis, &value) in self.gyro.bias_dps.iter().enumerate() {
            if !(value.is_finite() && value.abs() <= MAX_GYRO_BIAS_DPS) {
                return Err(ValueError::GyroBias { axis, value });
            }
        }
        for (axis, &value) in self.gyro.scale.iter().enumerate() {
            if !(value.is_finite() && (MIN_GYRO_SCALE..=MAX_GYRO_SCALE).contains(&value)) {
                return Err(ValueError::GyroScale { axis, value });
            }
        }
        for (key, v) in
            [("notch_hz", self.gyro.notch_hz), ("notch_width_hz", self.gyro.notch_width_hz)]
        {
            if let Some(value) = v
                && !(value.is_finite() && value > 0.0)
            {
                return Err(ValueError::Notch { key, value });
            }
        }
        let l = self.latency.compass_ms;
        if !(l.is_finite() && Latency::RANGE_MS.contains(&l)) {
            return Err(ValueError::Latency(l));
        }
        let l = self.latency.camera_ms;
        if !(l.is_finite() && Latency::RANGE_MS.contains(&l)) {
            return Err(ValueError::CameraLatency(l));
        }
        let k = self.compass.tilt_coupling;
        if !(k.is_finite() && k.abs() <= MAX_TILT_COUPLING) {
            return Err(ValueError::TiltCoupling(k));
        }
        let b = &self.bound;
        for (key, value, max) in [
            ("map_residual_deg", b.map_residual_deg, 90.0),
            ("latency_sigma_ms", b.latency_sigma_ms, 1000.0),
            ("bias_sigma_dps", b.bias_sigma_dps, 100.0),
            ("gyro_scale_sigma", b.gyro_scale_sigma, 1.0),
        ] {
            if !(value.is_finite() && (0.0..=max).contains(&value)) {
                return Err(ValueError::Bound { key, value, max });
            }
        }
        for (axis, &value) in self.alignment.display_from_sensor_deg.iter().enumerate() {
            if !(value.is_finite() && value.abs() <= Alignment::MAX_DEG) {
                return Err(ValueError::Alignment { axis, value });
            }
        }
        if let Some(h) = self.display.hfov_deg
            && !(h.is_finite() && DisplayCal::HFOV_RANGE_DEG.contains(&h))
        {
            return Err(ValueError::Hfov(h));
        }
        let lag = self.compass.tilt_lag_ms;
        if !(lag.is_finite() && (0.0..=MAX_TILT_LAG_MS).contains(&lag)) {
            return Err(ValueError::TiltLag(lag));
        }
        if let Some(t) = self.compass_map.tilt_terms
            && let Some(&value) = t.iter().find(|v| !(v.is_finite() && v.abs() <= 1.0))
        {
            return Err(ValueError::TiltTerm(value));
        }
        let m = &self.compass_map;
        if !m.step_deg.is_finite() {
            return Err(ValueError::MapStep(m.step_deg));
        }
        if !m.correction_deg.is_empty() {
            let step = m.step_deg;
            let n = 360.0 / step;
            if !(step > 0.0 && (n - n.round()).abs() < 1e-9) {
                return Err(ValueError::MapStep(step));
            }
            let needed = n.round() as usize;
            if m.correction_deg.len() != needed {
                return Err(ValueError::MapLength { found: m.correction_deg.len(), step, needed });
            }
            let out_of_range = |(_, c): &(usize, &f64)| !(c.is_finite() && c.abs() <= 180.0);
            if let Some((index, &value)) = m.correction_deg.iter().enumerate().find(out_of_range) {
                return Err(ValueError::MapValue { index, value });
            }
        }
        Ok(())
    }

    /// The one calibrated heading, which the tracker, calibration and the viewer all
    /// take: a compass word's magnetic heading made true by the declination — the
    /// profile's own, or `declination_rad` where it has none (WMM's at the GPS fix, or
    /// 0) — then corrected by the compass map.
    #[must_use]
    pub fn heading(&self, magnetic_rad: f64, declination_rad: f64) -> Heading {
        let decl = self.declination.as_ref().map_or(declination_rad, |d| d.deg.to_radians());
        let raw_rad = magnetic_rad + decl;
        Heading { raw_rad, calibrated_rad: raw_rad + self.compass_map.correction_rad(raw_rad) }
    }

    /// Gyro bias, rad/s.
    #[must_use]
    pub fn gyro_bias_rps(&self) -> DVec3 {
        DVec3::from_array(self.gyro.bias_dps).map(f64::to_radians)
    }

    /// Compass latency, s.
    #[must_use]
    pub fn compass_latency_s(&self) -> f64 {
        self.latency.compass_ms / 1000.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::TiltConvention;

    #[test]
    fn round_trips_through_toml() {
        let mut p = Profile::uncalibrated();
        p.declination = Some(Declination { deg: 11.4 });
        p.gyro.bias_dps = [0.3, -0.2, 0.15];
        p.latency.compass_ms = 91.5;
        p.compass_map.correction_deg = (0..72).map(|k| (f64::from(k) * 0.1).sin()).collect();
        let text = p.to_toml();
        assert!(text.contains("[declination]") && text.contains("correction_deg"));
        assert!(text.starts_with("# Sightline calibration profile"), "{text}");
        let back = Profile::from_toml(&text, "t").expect("parses");
        assert_eq!(back, p);
    }

    #[test]
    fn the_compass_tilt_keys_round_trip_and_are_checked() {
        let mut p = Profile::uncalibrated();
        p.compass.tilt_coupling = 1.3;
        p.compass.tilt_lag_ms = 180.0;
        p.compass_map.correction_deg = vec![0.0; 72];
        p.compass_map.tilt_terms = Some([0.08, -0.02, 0.01, -0.12]);
        let text = p.to_toml();
        assert!(text.contains("tilt_terms") && text.contains("tilt_lag_ms"), "{text}");
        assert_eq!(Profile::from_toml(&text, "t").expect("parses"), p);
        // At measured heading 90° (sin 1, cos 0), 10° of pitch and 5° of roll: 0.08 × 10
        // + 0.01 × 5 = 0.85°.
        let c = p.compass_map.tilt_correction_rad(
            90f64.to_radians(),
            10f64.to_radians(),
            5f64.to_radians(),
        );
        assert!((c.to_degrees() - 0.85).abs() < 1e-9, "{}", c.to_degrees());
        for (key, bad) in [
            ("tilt_coupling = 11.0", "compass.tilt_coupling"),
            ("tilt_lag_ms = -1.0", "compass.tilt_lag_ms"),
        ] {
            let text = format!("version = 1\n[compass]\n{key}\n");
            let e = Profile::from_toml(&text, "p.toml").expect_err(key).to_string();
            assert!(e.contains(bad) && e.contains("p.toml"), "{e}");
        }
        let text = "version = 1\n[compass_map]\nstep_deg = nan\n";
        let e = Profile::from_toml(text, "p.toml").expect_err("a NaN step").to_string();
        assert!(e.contains("step_deg"), "{e}");
        let text = "version = 1\n[compass_map]\ntilt_terms = [0.0, 2.0, 0.0, 0.0]\n";
        let e = Profile::from_toml(text, "p.toml").expect_err("a term of 2").to_string();
        assert!(e.contains("tilt_terms"), "{e}");
    }

    #[test]
    fn the_bound_keys_round_trip_and_are_checked() {
        let mut p = Profile::uncalibrated();
        p.bound = BoundInputs {
            map_residual_deg: 0.12,
            latency_sigma_ms: 0.4,
            bias_sigma_dps: 0.02,
            gyro_scale_sigma: 0.01,
        };
        assert_eq!(Profile::from_toml(&p.to_toml(), "t").expect("parses"), p);
        for (key, value) in [
            ("map_residual_deg", "-0.1"),
            ("latency_sigma_ms", "nan"),
            ("bias_sigma_dps", "1000.0"),
            ("gyro_scale_sigma", "-0.01"),
        ] {
            let text = format!("version = 1\n[bound]\n{key} = {value}\n");
            let e = Profile::from_toml(&text, "p.toml").expect_err(key).to_string();
            assert!(e.contains(&format!("bound.{key}")) && e.contains("p.toml"), "{e}");
        }
    }

    #[test]
    fn missing_sections_take_defaults() {
        let p = Profile::from_toml("version = 1\n", "t").expect("parses");
        assert_eq!(p, Profile::uncalibrated());
        assert!((p.compass_latency_s() - 0.092).abs() < 1e-12);
    }

    #[test]
    fn the_alignment_keys_round_trip_and_are_checked() {
        let mut p = Profile::uncalibrated();
        p.alignment.display_from_sensor_deg = [0.0, 1.5, -1.5];
        p.display.hfov_deg = Some(42.0);
        let text = p.to_toml();
        assert!(text.contains("[alignment]") && text.contains("hfov_deg = 42"), "{text}");
        assert_eq!(Profile::from_toml(&text, "t").expect("parses"), p);
        // The display pitched up 1.5° against the sensors: its line of sight, in the
        // sensor's frame, rises 1.5° (x forward, z down).
        let sight = p.alignment.sensor_from_display() * glam::DVec3::X;
        assert!(((-sight.z).asin().to_degrees() - 1.5).abs() < 1e-9, "{sight}");
        // Without the sections: the identity and no field of view.
        let bare = Profile::from_toml("version = 1\n", "t").expect("parses");
        assert!(bare.alignment.is_identity() && bare.display.hfov_deg.is_none());
        for (text, key) in [
            ("[alignment]\ndisplay_from_sensor_deg = [0, 50, 0]", "display_from_sensor_deg[1]"),
            ("[alignment]\ndisplay_from_sensor_deg = [0, 0, nan]", "display_from_sensor_deg[2]"),
            ("[display]\nhfov_deg = 0.5", "display.hfov_deg"),
        ] {
            let e = Profile::from_toml(&format!("version = 1\n{text}\n"), "p.toml")
                .expect_err(text)
                .to_string();
            assert!(e.contains(key) && e.contains("p.toml"), "{e}");
        }
    }

    #[test]
    fn errors_name_the_key() {
        let e = Profile::from_toml("version = 1\n[gyro]\nscale = [1, 0, 1]\n", "p.toml")
            .expect_err("zero scale");
        assert!(e.to_string().contains("gyro.scale[1]"), "{e}");
        let e =
            Profile::from_toml("version = 1\n[compass_map]\ncorrection_deg = [1, 2]\n", "p.toml")
                .expect_err("wrong length");
        assert!(e.to_string().contains("needs 72"), "{e}");
        let e =
            Profile::from_toml("version = 1\n[gyro]\nbias_dps = 3\n", "p.toml").expect_err("type");
        assert!(e.to_string().contains("bias_dps"), "{e}");
        // Finite but past any gyro (1e160 °/s made every estimate NaN), and a scale of
        // 1e160: refused, each named.
        for (text, key) in [
            ("bias_dps = [1e160, 0, 0]", "gyro.bias_dps[0]"),
            ("scale = [1, 1, 1e160]", "gyro.scale[2]"),
        ] {
            let e = Profile::from_toml(&format!("version = 1\n[gyro]\n{text}\n"), "p.toml")
                .expect_err(text);
            assert!(e.to_string().contains(key), "{e}");
            // Said once: the message holds the value's error, and no source repeats it.
            assert!(std::error::Error::source(&e).is_none(), "{e:?}");
        }
    }

    #[test]
    fn a_file_too_large_to_be_a_profile_is_refused_before_it_is_parsed() {
        let dir = std::env::temp_dir().join(format!("sightline-profile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("newlines.toml");
        // 2 MB of newlines and a version: the TOML reader would hold ~100 MB of it.
        let mut text = "\n".repeat(2 << 20);
        text.push_str("version = 1\n");
        std::fs::write(&path, &text).expect("write");
        let e = Profile::load(&path).expect_err("too large");
        let said = e.to_string();
        assert!(said.contains("newlines.toml") && said.contains("at most 1048576 bytes"), "{said}");
        // One within the limit still loads.
        std::fs::write(&path, "\n".repeat(1000) + "version = 1\n").expect("write");
        assert_eq!(Profile::load(&path).expect("loads"), Profile::uncalibrated());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn keys_it_does_not_know_are_ignored() {
        // DESIGN.md: "readers ignore keys they do not know" (a newer profile still reads).
        let text = "version = 1\n[gyro]\nbias_dps = [0.1, 0, 0]\nnotch_q = 3\n[alignment]\nx = 1\n";
        let p = Profile::from_toml(text, "p.toml").expect("reads");
        assert!((p.gyro.bias_dps[0] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn the_compass_convention_is_the_papers_unless_the_profile_says_axis() {
        assert_eq!(Profile::uncalibrated().compass.convention, TiltConvention::Paper);
        let p = Profile::from_toml("version = 1\n[compass]\nconvention = \"axis\"\n", "p.toml")
            .expect("reads");
        assert_eq!(p.compass.convention, TiltConvention::Axis);
        assert!(p.to_toml().contains("convention = \"axis\""));
        let e = Profile::from_toml("version = 1\n[compass]\nconvention = \"liquid\"\n", "p.toml")
            .expect_err("unknown convention");
        assert!(e.to_string().contains("convention"), "{e}");
    }

    #[test]
    fn map_interpolates_periodically() {
        let mut m = CompassMap {
            step_deg: 90.0,
            correction_deg: vec![0.0, 4.0, 0.0, -4.0],
            tilt_terms: None,
        };
        assert!((m.correction_rad(45f64.to_radians()).to_degrees() - 2.0).abs() < 1e-12);
        // Between 270° and 360° (= 0°) it interpolates back to the first sample.
        assert!((m.correction_rad(315f64.to_radians()).to_degrees() + 2.0).abs() < 1e-12);
        assert!((m.correction_rad(-45f64.to_radians()).to_degrees() + 2.0).abs() < 1e-12);
        m.correction_deg.clear();
        assert!(m.correction_rad(1.0) == 0.0);
    }
}
