//! The rig's physical parameters (`--param NAME=VALUE`), their defaults and checks.

use glam::DQuat;

use sightline_core::attitude::TiltConvention;
use sightline_core::params::ParamError;
use sightline_sensors::log::DisplayHeader;

use super::{CompassModel, Preset};

/// The rig's physical parameters; every field states its unit and default.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigParams {
    /// Gyro sample rate, Hz (1000: the paper samples its gyros at 1 kHz).
    pub gyro_rate_hz: f64,
    /// Initial gyro bias per axis, °/s ([0.3, -0.2, 0.15]: a few tenths, typical of
    /// rate gyros of the GyroChip class after warm-up).
    pub gyro_bias_dps: [f64; 3],
    /// Bias random walk, °/s per √s (0.002).
    pub gyro_bias_walk_dps_per_sqrt_s: f64,
    /// White noise per sample, °/s RMS (0.05).
    pub gyro_noise_dps: f64,
    /// Scale-factor error per axis, fraction ([0.004, -0.003, 0.002]).
    pub gyro_scale_error: [f64; 3],
    /// Measurement range, ±°/s (500: GyroChip II QRS14-500).
    pub gyro_range_dps: f64,
    /// Quantization step, °/s (1000/65536: ±500°/s on a 16-bit A/D).
    pub gyro_lsb_dps: f64,
    /// Compass output rate, Hz (16: the TCM2's rate in the paper).
    pub compass_rate_hz: f64,
    /// Delay from the moment a word describes to its receipt, s (0.092: the paper's
    /// measured compass latency).
    pub compass_latency_s: f64,
    /// Heading distortion, peak to peak, degrees (25: the paper saw 20–30° near
    /// equipment).
    pub compass_distortion_pp_deg: f64,
    /// Drift of the distortion's phase, degrees per hour (0; the `long` scenario sets
    /// 6: a few degrees over hours, as the paper saw at Webster Field).
    pub compass_distortion_drift_deg_per_h: f64,
    /// Heading noise, degrees RMS (0.2).
    pub compass_noise_deg: f64,
    /// Tilt noise, degrees RMS (0.1).
    pub tilt_noise_deg: f64,
    /// The fluid tilt sensor's settling time constant, s (0.15).
    pub tilt_settle_s: f64,
    /// Tilt range beyond which the word carries E002, degrees (50: the TCM2's ±50°).
    pub tilt_range_deg: f64,
    /// Distance of the sensor in front of the neck's pivot, m (0.1).
    pub lever_arm_m: f64,
    /// GPS output rate, Hz (1: the paper's Omnistar DGPS).
    pub gps_rate_hz: f64,
    /// DGPS horizontal error, m RMS (2.5: the paper's 2–3 m).
    pub gps_error_m: f64,
    /// Correlation time of the GPS error, s (60).
    pub gps_error_tau_s: f64,
    /// Truth output rate, Hz (200).
    pub truth_rate_hz: f64,
    /// Magnetic declination at the site, degrees east (11.5: Malibu in 2026, WMM2025).
    pub declination_deg: f64,
    /// Fastest pan, °/s (100: the paper's "moderate head rotation rates").
    pub max_pan_dps: f64,
    /// Wind jitter of the head while dwelling, degrees RMS (0.15).
    pub jitter_deg: f64,
    /// How the compass reports its tilt ("paper", the default, or "axis"; DESIGN.md).
    pub compass_convention: TiltConvention,
    /// Spread of the head's nods while looking around, degrees RMS (4; clamped at three
    /// times this).
    pub nod_deg: f64,
    /// Spread of the head's roll while looking around, degrees RMS (2).
    pub head_roll_deg: f64,
    /// Gyro samples delivered together, with one receive time (1: each as it is taken;
    /// 16: a USB serial adapter's bursts).
    pub gyro_burst: u32,
    /// From a burst's last sample to its receipt, s (0).
    pub gyro_burst_delay_s: f64,
    /// More delay, drawn per burst from 0 to this, s (0: none; a busy host's scheduling).
    pub gyro_burst_jitter_s: f64,
    /// Whether each gyro line carries the device's own sample time (`gyro gx gy gz
    /// dev_t_s`, false): its clock started 100 s before the session's and runs
    /// `gyro_device_clock_drift_ppm` fast.
    pub gyro_device_clock: bool,
    /// The device clock's rate error, parts per million (50, a crystal's).
    pub gyro_device_clock_drift_ppm: f64,
    /// Gyro white noise as a density, °/s/√Hz (0; on top of `gyro_noise_dps`: at rate
    /// f a sample carries density × √f RMS, so 0.03 is about 1 °/s per sample at 1 kHz).
    pub gyro_noise_density_dps_rthz: f64,
    /// A noise spike on every gyro axis at this frequency, Hz (0: none; the paper's
    /// GyroChips had one near 322 Hz, removed by an analog notch).
    pub gyro_spike_hz: f64,
    /// The spike's amplitude, °/s (0).
    pub gyro_spike_dps: f64,
    /// How the compass makes its heading: "harmonic" (the default: `compass_distortion_pp_deg`
    /// as two harmonics of the heading) or "magnetometer" (the field through
    /// `soft_iron` and `hard_iron_ut`, levelled with the fluid tilt).
    pub compass_model: CompassModel,
    /// The earth's field strength at the site, µT (47: Malibu, WMM2025).
    pub field_ut: f64,
    /// Its dip below the horizontal, degrees (58.6: Malibu, WMM2025).
    pub dip_deg: f64,
    /// Hard iron in the sensor frame, µT ([3.9, -2.8, 0.4]: about 25° peak to peak).
    pub hard_iron_ut: [f64; 3],
    /// Soft iron, the matrix (row by row) the field is multiplied by in the sensor frame
    /// ([1.02, 0.015, 0, 0.015, 0.98, 0, 0, 0, 1]).
    pub soft_iron: [f64; 9],
    /// Landmark survey error, m (0): the simulated world's landmarks lie 1/5 to all of
    /// this from where the landmark file (what calibration and the viewer hold) puts them.
    pub survey_error_m: f64,
    /// GPS dropouts (no fix) per minute, on average (0).
    pub gps_dropouts_per_min: f64,
    /// A dropout's typical length, s (5; each lasts 0.5–1.5 times this).
    pub gps_dropout_s: f64,
    /// Changes between differential and autonomous fixes per minute, on average (0).
    pub gps_quality_changes_per_min: f64,
    /// The display's (or camera's) frame in the sensor's: ZYX yaw, pitch, roll, degrees
    /// ([0, 0, 0]; the profile's `[alignment] display_from_sensor_deg`, a boresight error
    /// for calibration to find).
    pub display_from_sensor_deg: [f64; 3],
    /// The display's true horizontal field of view, degrees (none: whatever the viewer
    /// draws with, so no error of it is simulated; pixel sightings are then clicked
    /// through the viewer's default 40°).
    pub display_hfov_deg: Option<f64>,
    /// Pixel sightings per landmark in the calibration scenario (0: none; at most 12): a
    /// SPAAM-style alignment, each landmark put at this many places across a 1280x720
    /// view and clicked there (`sighting <id> <u_px> <v_px> 1280 720`).
    pub spaam_points: u32,
    /// The click's error, pixels RMS (1).
    pub click_sigma_px: f64,
    /// The simulated camera's frame rate, Hz (`--camera sim`, `simulate --camera-video`):
    /// the camera of video see-through, where the display is (its attitude
    /// `display_from_sensor_deg`, its field of view `display_hfov_deg` or 40°).
    pub camera_fps: f64,
    /// Its latency: a frame's arrival minus its mid-exposure, s (what `[latency]
    /// camera_ms` calibrates).
    pub camera_latency_s: f64,
    /// Its exposure, s (the picture blurs over it).
    pub camera_exposure_s: f64,
    /// Its picture, pixels: width, height.
    pub camera_size_px: [u32; 2],
    /// Walking speed, m/s (1.4: an adult's preferred pace; the `walk` scenario).
    pub walk_speed_mps: f64,
    /// Steps per second while walking, Hz (1.8; adults walk at 1.7–2).
    pub walk_step_hz: f64,
    /// The head's turn with each stride, degrees (0.8: its yaw; the roll 0.6 and the pitch
    /// 0.4 of it).
    pub walk_sway_deg: f64,
    /// The head's fore-aft acceleration with each step, m/s² amplitude (0.75: 0.5–1 at the
    /// head while walking).
    pub walk_fore_aft_mps2: f64,
    /// Its sideways acceleration with each stride, m/s² amplitude (0.4).
    pub walk_sideways_mps2: f64,
    /// Local magnetic anomalies beside the walked path, per 100 m (0: none).
    pub anomalies_per_100m: f64,
    /// The largest heading offset an anomaly gives where the path passes nearest,
    /// degrees (0: none; each draws 0.3–1 times this, either sign).
    pub anomaly_max_deg: f64,
    /// Whether the compass's words carry the field it measures (`X Y Z`, µT, sensor
    /// frame: a TCM2's optional output; false).
    pub compass_reports_field: bool,
    /// A GPS outage (no fix: GGA quality 0 and no position, RMC status V) from this time,
    /// s (60).
    pub gps_outage_at_s: f64,
    /// Its length, s (0: none).
    pub gps_outage_s: f64,
    /// The GPS's time of day at the start of the run, s UTC (43200: noon; the date is
    /// 2026-12-13).
    pub utc_start_s: f64,
    /// Sightings of the sun (0: none; at most 12): in the calibration scenario after the
    /// landmarks', in the walk one at each of its first pauses; the display's centre held
    /// on the sun's (`sighting sun`) 2 s, where it stands 5° or more up at the GPS's time.
    pub sun_sightings: u32,
    /// A preset drawn per seed into every parameter not given by name ("hard"; none by
    /// default; see [`Preset`]).
    pub preset: Option<Preset>,
    /// Which preset the values were drawn from, where they were (written by the draw).
    pub preset_drawn: Option<String>,
    /// The parameters given by name (`with_overrides`), which a preset leaves alone.
    #[serde(skip)]
    pub given: Vec<String>,
}

impl Default for RigParams {
    fn default() -> Self {
        Self {
            gyro_rate_hz: 1000.0,
            gyro_bias_dps: [0.3, -0.2, 0.15],
            gyro_bias_walk_dps_per_sqrt_s: 0.002,
            gyro_noise_dps: 0.05,
            gyro_scale_error: [0.004, -0.003, 0.002],
            gyro_range_dps: 500.0,
            gyro_lsb_dps: 1000.0 / 65536.0,
            compass_rate_hz: 16.0,
            compass_latency_s: 0.092,
            compass_distortion_pp_deg: 25.0,
            compass_distortion_drift_deg_per_h: 0.0,
            compass_noise_deg: 0.2,
            tilt_noise_deg: 0.1,
            tilt_settle_s: 0.15,
            tilt_range_deg: 50.0,
            lever_arm_m: 0.1,
            gps_rate_hz: 1.0,
            gps_error_m: 2.5,
            gps_error_tau_s: 60.0,
            truth_rate_hz: 200.0,
            declination_deg: 11.5,
            max_pan_dps: 100.0,
            jitter_deg: 0.15,
            compass_convention: TiltConvention::Paper,
            nod_deg: 4.0,
            head_roll_deg: 2.0,
            gyro_burst: 1,
            gyro_burst_delay_s: 0.0,
            gyro_burst_jitter_s: 0.0,
            gyro_device_clock: false,
            gyro_device_clock_drift_ppm: 50.0,
            gyro_noise_density_dps_rthz: 0.0,
            gyro_spike_hz: 0.0,
            gyro_spike_dps: 0.0,
            compass_model: CompassModel::Harmonic,
            field_ut: 47.0,
            dip_deg: 58.6,
            hard_iron_ut: [3.9, -2.8, 0.4],
            soft_iron: [1.02, 0.015, 0.0, 0.015, 0.98, 0.0, 0.0, 0.0, 1.0],
            survey_error_m: 0.0,
            gps_dropouts_per_min: 0.0,
            gps_dropout_s: 5.0,
            gps_quality_changes_per_min: 0.0,
            display_from_sensor_deg: [0.0; 3],
            display_hfov_deg: None,
            spaam_points: 0,
            click_sigma_px: 1.0,
            camera_fps: 30.0,
            camera_latency_s: 0.05,
            camera_exposure_s: 0.01,
            camera_size_px: [640, 360],
            walk_speed_mps: 1.4,
            walk_step_hz: 1.8,
            walk_sway_deg: 0.8,
            walk_fore_aft_mps2: 0.75,
            walk_sideways_mps2: 0.4,
            anomalies_per_100m: 0.0,
            anomaly_max_deg: 0.0,
            compass_reports_field: false,
            gps_outage_at_s: 60.0,
            gps_outage_s: 0.0,
            utc_start_s: 43_200.0,
            sun_sightings: 0,
            preset: None,
            preset_drawn: None,
            given: Vec::new(),
        }
    }
}

impl RigParams {
    /// The display's true attitude in the sensor's frame (`sensor_from_display`).
    #[must_use]
    pub fn sensor_from_display(&self) -> DQuat {
        self.display_header().sensor_from_display()
    }

    /// What the rig's log says of its display (the `display` header).
    #[must_use]
    pub fn display_header(&self) -> DisplayHeader {
        DisplayHeader {
            display_from_sensor_deg: self.display_from_sensor_deg,
            display_hfov_deg: self.display_hfov_deg,
        }
    }

    /// The image a pixel sighting is clicked on: 1280x720 through the display's true
    /// field of view (40° where the rig does not say).
    #[must_use]
    pub fn display_camera(&self) -> sightline_core::camera::Camera {
        sightline_core::camera::Camera {
            width_px: 1280,
            height_px: 720,
            hfov_rad: self.display_hfov_deg.unwrap_or(40.0).to_radians(),
        }
    }

    /// Override parameters by name: `["gyro_noise_dps=0.05", "gyro_bias_dps=[0,0,0]"]`.
    /// Values are JSON (numbers, arrays); an unknown name is an error naming it.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, ParamError> {
        let mut params: Self =
            sightline_core::params::with_overrides(self, overrides, "rig parameter")?;
        params.given.clone_from(&self.given);
        let names = overrides.iter().filter_map(|o| o.split_once('=')).map(|(n, _)| n.trim());
        params.given.extend(names.map(str::to_owned));
        params.validate()?;
        Ok(params)
    }

    /// Check the values make a rig.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = [
            ("gyro_rate_hz", self.gyro_rate_hz),
            ("compass_rate_hz", self.compass_rate_hz),
            ("gps_rate_hz", self.gps_rate_hz),
            ("truth_rate_hz", self.truth_rate_hz),
            ("gyro_range_dps", self.gyro_range_dps),
            ("tilt_settle_s", self.tilt_settle_s),
            ("gps_error_tau_s", self.gps_error_tau_s),
            ("max_pan_dps", self.max_pan_dps),
            ("field_ut", self.field_ut),
            ("gps_dropout_s", self.gps_dropout_s),
            ("walk_speed_mps", self.walk_speed_mps),
            ("walk_step_hz", self.walk_step_hz),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::Range { name, value: v, reason: "must be positive" });
            }
        }
        if !(self.compass_latency_s >= 0.0 && self.compass_latency_s < 1.0) {
            return Err(ParamError::Range {
                name: "compass_latency_s",
                value: self.compass_latency_s,
                reason: "must lie in [0, 1)",
            });
        }
        let non_negative = [
            ("gyro_noise_density_dps_rthz", self.gyro_noise_density_dps_rthz),
            ("gyro_spike_hz", self.gyro_spike_hz),
            ("gyro_spike_dps", self.gyro_spike_dps),
            ("survey_error_m", self.survey_error_m),
            ("gps_dropouts_per_min", self.gps_dropouts_per_min),
            ("gps_quality_changes_per_min", self.gps_quality_changes_per_min),
            ("gyro_burst_delay_s", self.gyro_burst_delay_s),
            ("gyro_burst_jitter_s", self.gyro_burst_jitter_s),
            ("nod_deg", self.nod_deg),
            ("walk_sway_deg", self.walk_sway_deg),
            ("walk_fore_aft_mps2", self.walk_fore_aft_mps2),
            ("walk_sideways_mps2", self.walk_sideways_mps2),
            ("anomalies_per_100m", self.anomalies_per_100m),
            ("gps_outage_at_s", self.gps_outage_at_s),
            ("gps_outage_s", self.gps_outage_s),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::Range { name, value: v, reason: "must be 0 or more" });
            }
        }
        if !self.dip_deg.is_finite() || self.dip_deg.abs() >= 90.0 {
            return Err(ParamError::Range {
                name: "dip_deg",
                value: self.dip_deg,
                reason: "must lie in (-90, 90)",
            });
        }
        if let Some(&value) = self
            .display_from_sensor_deg
            .iter()
            .find(|a| !(a.is_finite() && a.abs() <= sightline_core::profile::Alignment::MAX_DEG))
        {
            return Err(ParamError::Range {
                name: "display_from_sensor_deg",
                value,
                reason: "each angle must lie in ±45 degrees",
            });
        }
        if let Some(h) = self.display_hfov_deg
            && !(h.is_finite() && sightline_core::profile::DisplayCal::HFOV_RANGE_DEG.contains(&h))
        {
            return Err(ParamError::Range {
                name: "display_hfov_deg",
                value: h,
                reason: "must lie in [1, 170] degrees",
            });
        }
        if self.spaam_points > sightline_core::camera::ALIGNMENT_PLACES.len() as u32 {
            return Err(ParamError::Range {
                name: "spaam_points",
                value: f64::from(self.spaam_points),
                reason: "must lie in [0, 12]",
            });
        }
        if !(self.click_sigma_px.is_finite() && self.click_sigma_px >= 0.0) {
            return Err(ParamError::Range {
                name: "click_sigma_px",
                value: self.click_sigma_px,
                reason: "must be 0 or more",
            });
        }
        for (name, value, range, reason) in [
            ("camera_fps", self.camera_fps, 1.0..=240.0, "must lie in [1, 240] Hz"),
            ("camera_latency_s", self.camera_latency_s, 0.0..=0.5, "must lie in [0, 0.5] s"),
        ] {
            if !(value.is_finite() && range.contains(&value)) {
                return Err(ParamError::Range { name, value, reason });
            }
        }
        if !(self.camera_exposure_s.is_finite()
            && self.camera_exposure_s >= 0.0
            && self.camera_exposure_s <= 1.0 / self.camera_fps)
        {
            return Err(ParamError::Range {
                name: "camera_exposure_s",
                value: self.camera_exposure_s,
                reason: "must lie in [0, 1 / camera_fps] s",
            });
        }
        if let Some(&v) = self.camera_size_px.iter().find(|v| !(16..=4096).contains(*v)) {
            return Err(ParamError::Range {
                name: "camera_size_px",
                value: f64::from(v),
                reason: "each side must lie in [16, 4096] pixels",
            });
        }
        self.validate_walk_and_sky()?;
        if self.gyro_rate_hz < self.compass_rate_hz || self.gyro_rate_hz > 10_000.0 {
            return Err(ParamError::Range {
                name: "gyro_rate_hz",
                value: self.gyro_rate_hz,
                reason: "must lie between the compass rate and 10 kHz",
            });
        }
        Ok(())
    }

    /// The walker's, the street's and the sky's parameters.
    fn validate_walk_and_sky(&self) -> Result<(), ParamError> {
        if !(self.anomaly_max_deg.is_finite() && (0.0..=45.0).contains(&self.anomaly_max_deg)) {
            return Err(ParamError::Range {
                name: "anomaly_max_deg",
                value: self.anomaly_max_deg,
                reason: "must lie in [0, 45] degrees",
            });
        }
        if self.walk_speed_mps > 3.0 || self.walk_step_hz > 4.0 {
            let (name, value) = if self.walk_speed_mps > 3.0 {
                ("walk_speed_mps", self.walk_speed_mps)
            } else {
                ("walk_step_hz", self.walk_step_hz)
            };
            return Err(ParamError::Range {
                name,
                value,
                reason: "is not walking (at most 3 m/s, 4 steps/s)",
            });
        }
        if !(self.utc_start_s.is_finite() && (0.0..86_400.0).contains(&self.utc_start_s)) {
            return Err(ParamError::Range {
                name: "utc_start_s",
                value: self.utc_start_s,
                reason: "must lie in [0, 86400) s",
            });
        }
        if self.sun_sightings > 12 {
            return Err(ParamError::Range {
                name: "sun_sightings",
                value: f64::from(self.sun_sightings),
                reason: "must lie in [0, 12]",
            });
        }
        Ok(())
    }
}
