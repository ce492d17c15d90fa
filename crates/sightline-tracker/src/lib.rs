//! The hybrid tracker: orientation from rate gyros fused with a slow, late, distorted
//! compass/tilt sensor (section 4.3 of the paper), in three modes, predicted to the
//! moment a frame is seen.
//!
//! - [`Tracker`] takes the time-ordered samples of any source (gyro, TCM2 words, accel,
//!   mag, GPS), applies the calibration [`Profile`], and keeps all three modes' estimates
//!   at once, so switching mode never resets or disturbs the filter.
//! - The stabilized mode runs one of three engines ([`FilterKind`]): the paper's filter
//!   ([`paper`]), our robust adaptive filter ([`robust`]) and VQF ([`vqf`]).
//! - [`Estimate::predict`] is the paper's one-frame-ahead predictor, for any horizon.
//! - [`worker`] runs a tracker on its own thread and publishes the latest estimate
//!   wait-free; [`replay`] runs one over a log as fast as it can; [`score`] measures
//!   orientation error against a log's truth with BROAD's metric.
//!
//! Knows attitude math, sensors and the profile; knows nothing of calibration's
//! internals, windows or GPUs.

pub mod bound;
mod config;
pub mod device;
mod engine;
mod estimate;
pub mod history;
pub mod notch;
mod obs;
pub mod paper;
pub mod position;
pub mod predict;
pub mod replay;
pub mod robust;
pub mod score;
pub mod vqf;
pub mod worker;

use glam::{DQuat, DVec3};

pub use config::{DeclinationSource, FilterKind, Mode, PaperGains, TrackerConfig};
pub use estimate::{Estimate, Health, rotate_by_rate};
pub use obs::CompassObs;

use sightline_core::attitude::{Tcm2Angles, wrap_pi};
use sightline_core::geo::CalendarDate;
use sightline_core::profile::Profile;
use sightline_sensors::Sample;
use sightline_sensors::clock::{SampleClock, StreamClock};

/// Which north a compass heading is referred to, and how it becomes true.
#[derive(Clone, Copy, Debug, PartialEq)]
enum North {
    /// Magnetic and distorted: the profile's map and declination apply (this declination
    /// where the profile has none).
    Magnetic(f64),
    /// True (a GNSS compass): neither applies.
    True,
}

/// A 9-axis IMU turned into a compass/tilt sensor: accel and mag averaged over one
/// output period (the TCM2's 16 Hz), for the raw and calibrated modes and the paper's
/// filter.
#[derive(Clone, Copy, Debug, Default)]
struct ImuCompass {
    accel_sum: DVec3,
    mag_sum: DVec3,
    accel_n: u32,
    mag_n: u32,
    window_start_s: Option<f64>,
}

/// The TCM2's tilt range, ±50° (its datasheet; beyond it the word carries E002).
pub const TCM2_TILT_RANGE_RAD: f64 = 50.0 * std::f64::consts::PI / 180.0;

/// The rate of the compass made from a 9-axis IMU, Hz (the TCM2's, as in the paper).
pub const IMU_COMPASS_RATE_HZ: f64 = 16.0;

/// `ned_from_sensor` from specific force (accelerometer) and magnetic field, both in the
/// sensor frame, with north along the field's horizontal part (magnetic north). `None`
/// when the two are parallel or either is zero.
#[must_use]
pub fn quat_from_accel_mag(specific_force: DVec3, field: DVec3) -> Option<DQuat> {
    let down = (-specific_force).try_normalize()?;
    let east = down.cross(field).try_normalize()?;
    let north = east.cross(down);
    // Rows of ned_from_sensor are the NED axes expressed in the sensor frame.
    let sensor_from_ned = glam::DMat3::from_cols(north, east, down);
    Some(DQuat::from_mat3(&sensor_from_ned.transpose()).normalize())
}

/// Longest a compass word waits for the gyro samples of its moment, s: past this the
/// gyro is taken to have stopped and the word goes to the engine at once.
const MAX_COMPASS_WAIT_S: f64 = 0.1;

/// Most compass words waiting at once.
const MAX_WAITING: usize = 8;

/// Body rates beyond this are refused as device faults, rad/s (about 5,700°/s; the
/// paper's gyros saturate at ±500°/s, MEMS gyros at ±2,000–4,000°/s).
pub const MAX_RATE_RPS: f64 = 100.0;
/// Specific forces beyond this are refused, m/s² (about 100 g).
pub const MAX_SPECIFIC_FORCE_MPS2: f64 = 1000.0;
/// Fields beyond this are refused, µT (the earth's is 25–65 µT).
pub const MAX_FIELD_UT: f64 = 10_000.0;

/// Finite, and no component beyond `limit`.
fn plausible(v: DVec3, limit: f64) -> bool {
    v.is_finite() && v.abs().max_element() <= limit
}

/// The hybrid tracker.
pub struct Tracker {
    config: TrackerConfig,
    mode: Mode,
    engine: Box<dyn engine::Engine>,
    /// (receive time, orientation) of the last raw and calibrated compass readings.
    raw: Option<(f64, DQuat)>,
    calibrated: Option<(f64, DQuat)>,
    declination_rad: f64,
    declination_fixed: bool,
    rmc_date: Option<CalendarDate>,
    /// The GPS fixes, filtered.
    position: position::PositionFilter,
    /// The last gyro rates, for the predictor's acceleration.
    rate_slope: predict::RateSlope,
    imu_compass: ImuCompass,
    /// Whether this input has a magnetometer stream (the 9-axis engines then work in
    /// the magnetic frame and the tracker turns their output by the declination).
    has_mag: bool,
    /// Whether TCM2 words arrive: then they are the compass, and a magnetometer
    /// stream beside them is not fed to the engines (the two would pull in different
    /// frames).
    has_tcm2: bool,
    health: Health,
    last_accel: Option<DVec3>,
    /// The profile's gyro bias (rad/s) and scale, kept converted for the hot path.
    gyro_bias_rps: DVec3,
    gyro_scale: DVec3,
    /// The gyro's sample times: the device's own where its lines carry them, else from
    /// the stream's rate where it arrives in bursts ([`SampleClock`]).
    gyro_clock: SampleClock,
    /// The accelerometer's and the magnetometer's.
    clocks: [StreamClock; 2],
    /// The last gyro sample's receive time, s.
    last_gyro_rx_s: f64,
    /// Compass observations waiting for the gyro samples of their moment (in bursts).
    waiting: std::collections::VecDeque<(CompassObs, bool)>,
    /// The profile's gyro notch, where it asks for one (made once the rate is known).
    notch: Option<notch::GyroNotch>,
    /// The compass's innovations against the stabilized estimate, for the bound.
    consistency: bound::Consistency,
    /// Receive time of the last compass word the engine trusted (weight at least
    /// [`bound::TRUSTED_WEIGHT`]), s.
    last_trusted_compass_s: f64,
    /// The rotation the gyros have measured since then, summed in the earth's frame
    /// (rad): what a scale error turns into an orientation error.
    turned_untrusted: DVec3,
    /// The body-frame turn since it was last added in (at the history's cadence, where
    /// the orientation is at hand: one rotation per 4 ms, not per gyro sample).
    turned_body: DVec3,
}

impl Tracker {
    /// A tracker; it has no orientation until its first compass word (or IMU window).
    #[must_use]
    pub fn new(config: TrackerConfig) -> Self {
        let (declination_rad, declination_fixed) =
            match (&config.profile.declination, config.declination) {
                (Some(d), _) => (d.deg.to_radians(), true),
                (None, DeclinationSource::Fixed(rad)) => (rad, true),
                (None, DeclinationSource::Wmm(_)) => (0.0, false),
            };
        let engine = engine::new(&config);
        let (gyro_bias_rps, gyro_scale) =
            (config.profile.gyro_bias_rps(), DVec3::from_array(config.profile.gyro.scale));
        let period = 1.0 / config.nominal_gyro_rate_hz.max(1.0);
        let (gyro_clock, clocks) =
            (SampleClock::new(period), [(); 2].map(|()| StreamClock::new(period)));
        Self {
            gyro_bias_rps,
            gyro_scale,
            gyro_clock,
            clocks,
            last_gyro_rx_s: f64::NEG_INFINITY,
            waiting: std::collections::VecDeque::new(),
            notch: None,
            consistency: bound::Consistency::default(),
            last_trusted_compass_s: f64::NAN,
            turned_untrusted: DVec3::ZERO,
            turned_body: DVec3::ZERO,
            config,
            mode: Mode::default(),
            engine,
            raw: None,
            calibrated: None,
            declination_rad,
            declination_fixed,
            rmc_date: None,
            position: position::PositionFilter::default(),
            rate_slope: predict::RateSlope::default(),
            imu_compass: ImuCompass::default(),
            has_mag: false,
            has_tcm2: false,
            health: Health { declination_rad, ..Health::default() },
            last_accel: None,
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// The mode reported. All modes are kept up to date all the time, so a switch is
    /// instant and never resets or disturbs the filter.
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
    }

    /// The mode reported.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Change the paper filter's gains while running (other engines ignore them).
    pub fn set_gains(&mut self, gains: PaperGains) {
        self.config.gains = gains;
        self.engine.set_gains(gains);
    }

    /// Apply a new calibration profile while running; the engines keep their state
    /// (a new latency resizes nothing: the ring spans it unless the latency grew past
    /// its sizing, which is then reported as `history_short`).
    pub fn set_profile(&mut self, profile: Profile) {
        if let Some(d) = &profile.declination {
            self.declination_rad = d.deg.to_radians();
            self.declination_fixed = true;
        }
        self.engine.set_timing(profile.compass_latency_s(), profile.compass.tilt_lag_ms / 1000.0);
        self.gyro_bias_rps = profile.gyro_bias_rps();
        self.gyro_scale = DVec3::from_array(profile.gyro.scale);
        if profile.gyro.notch_hz != self.config.profile.gyro.notch_hz
            || profile.gyro.notch_width_hz != self.config.profile.gyro.notch_width_hz
        {
            self.notch = None;
        }
        self.config.profile = profile;
        self.health.declination_rad = self.declination_rad;
    }

    /// Take one sample. Returns `true` when it was a gyro sample (the stabilized
    /// estimate moved on).
    pub fn push(&mut self, t_s: f64, sample: &Sample) -> bool {
        match sample {
            Sample::Gyro(g) => {
                if !(t_s.is_finite() && plausible(g.rate_rps, MAX_RATE_RPS)) {
                    self.health.rejected_samples += 1;
                    return false;
                }
                let (received, t_s) = (t_s, self.gyro_clock.time(t_s, g.device_t_s));
                let raw = self.notched(g.rate_rps);
                // Words received before this sample's moment go first (as they would
                // have, had the gyro not come in a burst).
                self.release_waiting(t_s, false);
                let rate = (raw - self.gyro_bias_rps) * self.gyro_scale;
                self.engine.gyro(t_s, rate);
                if t_s - self.health.last_gyro_s > 0.1 {
                    // A gap: the rates before it say nothing of the acceleration now.
                    self.rate_slope.clear();
                }
                self.rate_slope.push(t_s, rate);
                // The turn since the last trusted compass word, in the earth's frame: a
                // scale error s makes an orientation error of s times it (to first
                // order), and a turn back undoes what the turn out made.
                let dt = t_s - self.health.last_gyro_s;
                if (0.0..=0.1).contains(&dt) {
                    self.turned_body += rate * dt;
                }
                if self.consistency.due(t_s)
                    && let Some((q, _)) = self.stabilized()
                {
                    self.consistency.record(t_s, Tcm2Angles::from_quat(q));
                    self.turned_untrusted += q * std::mem::take(&mut self.turned_body);
                }
                self.health.gyro_samples += 1;
                self.health.last_gyro_s = t_s;
                self.last_gyro_rx_s = received;
                true
            }
            Sample::Tcm2(c) => {
                let (Some(h), Some(p), Some(r)) = (c.heading_rad, c.pitch_rad, c.roll_rad) else {
                    self.health.compass_skipped += 1;
                    return false;
                };
                if !(c.usable && h.is_finite() && p.is_finite() && r.is_finite() && t_s.is_finite())
                {
                    self.health.compass_skipped += 1;
                    return false;
                }
                let magnetic = self.config.profile.compass.convention.angles(h, p, r);
                self.has_tcm2 = true;
                let field = c.field_ut.filter(|f| f.is_finite());
                let seen = t_s - self.config.profile.compass_latency_s();
                let north = North::Magnetic(self.declination_rad);
                self.compass(t_s, seen, magnetic, north, field, true, true);
                false
            }
            Sample::Accel(a) => {
                if !(t_s.is_finite() && plausible(a.specific_force_mps2, MAX_SPECIFIC_FORCE_MPS2)) {
                    self.health.rejected_samples += 1;
                    return false;
                }
                let (t_s, f) = (self.clocks[0].time(t_s), a.specific_force_mps2);
                self.last_accel = Some(f);
                self.engine.accel(t_s, f, self.has_tcm2);
                self.imu_window(t_s, Some(f), None);
                false
            }
            Sample::Mag(m) => {
                if !(t_s.is_finite() && plausible(m.field_ut, MAX_FIELD_UT)) {
                    self.health.rejected_samples += 1;
                    return false;
                }
                self.has_mag = true;
                let (t_s, accel) = (self.clocks[1].time(t_s), self.last_accel);
                self.engine.mag(t_s, m.field_ut, accel, self.has_tcm2);
                self.imu_window(t_s, None, Some(m.field_ut));
                false
            }
            Sample::Nmea(sentence, fix) => {
                if let Some(c) = sentence.compass() {
                    self.nmea_compass(t_s, &c);
                }
                if let Some(date) = sentence.rmc_date() {
                    self.rmc_date = Some(date);
                }
                if let Some((speed, track)) = sentence.ground_velocity() {
                    self.position.velocity(t_s, speed, track);
                }
                if let Some(fix) = fix
                    && self.position.fix(fix, sentence.kind())
                    && !self.declination_fixed
                    && let DeclinationSource::Wmm(date) = self.config.declination
                {
                    let date = self.rmc_date.unwrap_or(date);
                    let mut at = fix.position;
                    if !at.height_m.is_finite() {
                        at.height_m = 0.0;
                    }
                    if let Ok(d) = sightline_core::geo::declination_rad(&at, date) {
                        self.declination_rad = d;
                        self.declination_fixed = true;
                        self.health.declination_rad = d;
                    }
                }
                false
            }
            Sample::Unknown { stream, payload } if stream == "mavlink" => {
                if self.engine.mavlink(payload) {
                    self.health.last_gyro_s = t_s;
                    return true;
                }
                false
            }
            Sample::Truth(_) | Sample::Event(_) | Sample::Unknown { .. } => false,
        }
    }

    /// The gyro rates through the profile's notch, once the stream's rate is measured
    /// (the notch is made for it, and made again if it changes by more than 1 %).
    fn notched(&mut self, rate: DVec3) -> DVec3 {
        let Some(f0) = self.config.profile.gyro.notch_hz else {
            return rate;
        };
        let Some(period) = self.gyro_clock.stream.period_s() else {
            return rate;
        };
        let fs = 1.0 / period;
        if self.notch.as_ref().is_none_or(|n| (n.rate_hz() / fs - 1.0).abs() > 0.01) {
            let width = self.config.profile.gyro.notch_width_hz.unwrap_or(notch::DEFAULT_WIDTH_HZ);
            self.notch = notch::GyroNotch::new(f0, width, fs);
        }
        self.notch.as_mut().map_or(rate, |n| n.apply(rate))
    }

    /// Accumulate the 9-axis IMU into 16 Hz compass windows.
    fn imu_window(&mut self, t_s: f64, accel: Option<DVec3>, mag: Option<DVec3>) {
        let w = &mut self.imu_compass;
        let start = *w.window_start_s.get_or_insert(t_s);
        if let Some(a) = accel {
            w.accel_sum += a;
            w.accel_n += 1;
        }
        if let Some(m) = mag {
            w.mag_sum += m;
            w.mag_n += 1;
        }
        if t_s - start < 1.0 / IMU_COMPASS_RATE_HZ || w.accel_n == 0 || w.mag_n == 0 {
            return;
        }
        let a = w.accel_sum / f64::from(w.accel_n);
        let m = w.mag_sum / f64::from(w.mag_n);
        *w = ImuCompass { window_start_s: Some(t_s), ..ImuCompass::default() };
        // A compass of its own (TCM2 or NMEA) is the compass; the IMU's windows are not.
        if let Some(q) = quat_from_accel_mag(a, m).filter(|_| !self.has_tcm2) {
            let magnetic = Tcm2Angles::from_quat(q);
            // The window's average describes its middle.
            let north = North::Magnetic(self.declination_rad);
            self.compass(t_s, 0.5 * (start + t_s), magnetic, north, Some(m), true, false);
        }
    }

    /// A usable compass reading (magnetic heading): the raw and calibrated modes, and
    /// the stabilized engine when it takes compass words.
    #[allow(clippy::too_many_arguments)]
    fn compass(
        &mut self,
        t_rx: f64,
        t_seen: f64,
        measured: Tcm2Angles,
        north: North,
        field: Option<DVec3>,
        tilt: bool,
        from_tcm2: bool,
    ) {
        let (raw_rad, calibrated_rad) = match north {
            North::Magnetic(declination_rad) => {
                let profile = &self.config.profile;
                let h = profile.heading(measured.heading_rad, declination_rad);
                // The map's change with tilt, at the compass's own tilt.
                let tilted = if tilt {
                    profile.compass_map.tilt_correction_rad(
                        h.raw_rad,
                        measured.pitch_rad,
                        measured.roll_rad,
                    )
                } else {
                    0.0
                };
                (h.raw_rad, h.calibrated_rad + tilted)
            }
            North::True => (measured.heading_rad, measured.heading_rad),
        };
        let raw = Tcm2Angles { heading_rad: raw_rad.rem_euclid(std::f64::consts::TAU), ..measured };
        let cal = Tcm2Angles {
            heading_rad: calibrated_rad.rem_euclid(std::f64::consts::TAU),
            ..measured
        };
        self.raw = Some((t_rx, raw.to_quat()));
        self.calibrated = Some((t_rx, cal.to_quat()));
        self.health.compass_used += 1;
        self.health.last_compass_s = t_rx;
        // The tilt leak is a compass's that levels its field with its own tilt sensor:
        // a TCM2 word's or `$PTNTHPR`'s (not an IMU window's, levelled by the
        // accelerometer, nor a GNSS compass's).
        let tilt_coupling = match north {
            North::Magnetic(_) if from_tcm2 && tilt => self.config.profile.compass.tilt_coupling,
            _ => 0.0,
        };
        // A 9-axis IMU's window: what the engine made of its samples, as they came.
        let engine_weight = if from_tcm2 { None } else { self.engine.take_window_weight() };
        let obs = CompassObs {
            t_rx_s: t_rx,
            t_seen_s: t_seen,
            angles: cal,
            field_ut: field,
            tilt,
            tilt_coupling,
            magnetic_rad: measured.heading_rad,
            engine_weight,
        };
        // A word received while the gyro's samples of the same moments are still on
        // their way (a burst stamped later than the word) waits for them, so the engine
        // takes it after the same gyro samples whether they came in bursts or not.
        let gyro_behind = self.health.last_gyro_s < t_rx
            && t_rx - self.last_gyro_rx_s < MAX_COMPASS_WAIT_S
            && self.waiting.len() < MAX_WAITING;
        if gyro_behind {
            self.waiting.push_back((obs, from_tcm2));
        } else {
            self.release_waiting(f64::INFINITY, true);
            self.feed(&obs, from_tcm2);
        }
    }

    /// An NMEA compass' reading: `$PTNTHPR` as a TCM2 word (heading, pitch and roll in the
    /// profile's convention); HDM, HDG and HDT heading only, with the tilt of the estimate
    /// (level before there is one). HDG's own variation is the declination only where the
    /// profile has none; HDT is true already. The latency is the profile's.
    fn nmea_compass(&mut self, t_s: f64, c: &sightline_sensors::nmea::NmeaCompass) {
        if !(c.usable && c.heading_rad.is_finite() && t_s.is_finite()) {
            self.health.compass_skipped += 1;
            return;
        }
        let h = c.heading_rad.rem_euclid(std::f64::consts::TAU);
        let (angles, tilt) = match (c.pitch_rad, c.roll_rad) {
            (Some(p), Some(r)) if p.is_finite() && r.is_finite() => {
                (self.config.profile.compass.convention.angles(h, p, r), true)
            }
            _ => {
                let (pitch_rad, roll_rad) = self.stabilized().map_or((0.0, 0.0), |(q, _)| {
                    let a = Tcm2Angles::from_quat(q);
                    (a.pitch_rad, a.roll_rad)
                });
                (Tcm2Angles { heading_rad: h, pitch_rad, roll_rad }, false)
            }
        };
        let north = match c.north {
            sightline_sensors::nmea::HeadingRef::True => North::True,
            sightline_sensors::nmea::HeadingRef::Magnetic => North::Magnetic(
                c.variation_rad
                    .filter(|v| v.is_finite() && self.config.profile.declination.is_none())
                    .unwrap_or(self.declination_rad),
            ),
        };
        self.has_tcm2 = true;
        let seen = t_s - self.config.profile.compass_latency_s();
        self.compass(t_s, seen, angles, north, None, tilt, true);
    }

    /// Feed the engine the waiting compass words received before `t_s` (or at it, with
    /// `at_too`). Times within half a gyro period are the same: a word received at a
    /// sample's moment goes after that sample, as it does when nothing comes in bursts,
    /// though a device clock's mapping (its least lag holding a little jitter and drift)
    /// puts the sample a fraction of a millisecond late.
    fn release_waiting(&mut self, t_s: f64, at_too: bool) {
        let period = self
            .gyro_clock
            .stream
            .period_s()
            .unwrap_or(1.0 / self.config.nominal_gyro_rate_hz.max(1.0));
        let same = (0.5 * period).max(1e-6);
        let due = |o: &CompassObs| o.t_rx_s < t_s - same || (at_too && o.t_rx_s <= t_s + same);
        while self.waiting.front().is_some_and(|(o, _)| due(o)) {
            if let Some((obs, from_tcm2)) = self.waiting.pop_front() {
                self.feed(&obs, from_tcm2);
            }
        }
    }

    /// The stabilized engine takes a compass observation.
    fn feed(&mut self, obs: &CompassObs, from_tcm2: bool) {
        // What the engine made of it (the robust filter weighs each correction; the
        // others take every word they take), for the bound: the estimate follows a word
        // as far as the engine took it, and a word it took and trusted checks the bias
        // it carries again.
        let weight = self.engine.compass(obs, from_tcm2, self.has_mag);
        // Ours and VQF level a 9-axis IMU's magnetometer with their own tilt.
        let levelled = !from_tcm2 && self.engine.nine_axis();
        self.consistency.word(obs, weight, levelled);
        if weight >= bound::TRUSTED_WEIGHT {
            self.last_trusted_compass_s = obs.t_rx_s;
            self.turned_untrusted = DVec3::ZERO;
            self.turned_body = DVec3::ZERO;
        }
    }

    /// The stabilized engine's orientation and body rate, in the true frame.
    fn stabilized(&self) -> Option<(DQuat, DVec3)> {
        let (q, rate) = self.engine.orientation()?;
        // The 9-axis engines work in the magnetic frame on a 9-axis IMU's own field.
        let magnetic_frame = self.engine.nine_axis() && self.has_mag && !self.has_tcm2;
        let q = if magnetic_frame { DQuat::from_rotation_z(self.declination_rad) * q } else { q };
        Some((q, rate))
    }

    /// The latest estimate in mode `mode` (any mode, whatever the reported one).
    #[must_use]
    pub fn estimate_in(&self, mode: Mode) -> Estimate {
        let mut health = self.health;
        health.bias_rps = self.engine.bias_rps();
        health.compass_weight = self.engine.compass_weight();
        health.history_short = self.engine.history_short();
        health.device_time_resets = self.gyro_clock.device.resets();
        health.innovation_rad = self.consistency.rms_rad();
        let stabilized = self.stabilized();
        health.initialized = stabilized.is_some();
        let t_now = self.health.last_gyro_s;
        let position_m = self.position.sigma_at(t_now);
        let base = Estimate {
            mode,
            filter: self.config.filter,
            position: self.position.position(),
            health,
            uncertainty: bound::Uncertainty { position_m, ..bound::Uncertainty::default() },
            ..Estimate::default()
        };
        // The head's rate, whatever the mode shows: the gyros'.
        let turning = stabilized.map_or(0.0, |(_, r)| r.length());
        let inputs = &self.config.profile.bound;
        // The compass's own error, as its disagreement with the fused estimate shows it
        // (the compass modes show the compass: all of it is theirs).
        let compass_rad = self.consistency.shown_rms_rad();
        let held = |x: Option<(f64, DQuat)>, map_deg: f64| match x {
            Some((t, q)) => {
                // Shown until the next word, late by its latency and its age.
                let age = self.config.profile.compass_latency_s() + (t_now - t).max(0.0);
                let (orientation_rad, dominant) =
                    bound::compass_only(map_deg, compass_rad, age, turning);
                let uncertainty =
                    bound::Uncertainty { orientation_rad, dominant, ..base.uncertainty };
                Estimate { t_s: t, ned_from_sensor: q, uncertainty, ..base }
            }
            None => base,
        };
        // The raw compass is off by the map's correction at its heading (where there is
        // a map; the uncalibrated default where there is none).
        let raw_map_deg = || match (self.raw, self.calibrated) {
            (Some((_, r)), Some((_, c)))
                if !self.config.profile.compass_map.correction_deg.is_empty() =>
            {
                let d = wrap_pi(
                    Tcm2Angles::from_quat(c).heading_rad - Tcm2Angles::from_quat(r).heading_rad,
                );
                d.to_degrees().hypot(inputs.map_residual_deg)
            }
            _ => sightline_core::profile::BoundInputs::default().map_residual_deg,
        };
        match mode {
            Mode::Raw => held(self.raw, raw_map_deg()),
            Mode::Calibrated => held(self.calibrated, inputs.map_residual_deg),
            Mode::Stabilized => match stabilized {
                Some((q, rate)) => {
                    let accel_rps2 = if self.engine.own_fusion() {
                        DVec3::ZERO
                    } else {
                        self.rate_slope.slope()
                    };
                    let (orientation_rad, dominant) = bound::stabilized(
                        inputs,
                        self.config.filter,
                        health.innovation_rad,
                        rate,
                        t_now - self.last_trusted_compass_s,
                        self.turned_untrusted.length() + self.turned_body.length(),
                        self.has_tcm2,
                    );
                    let uncertainty = bound::Uncertainty {
                        orientation_rad,
                        accel_rps2: accel_rps2.length(),
                        position_m,
                        dominant,
                    };
                    Estimate {
                        t_s: t_now,
                        ned_from_sensor: q,
                        rate_rps: rate,
                        accel_rps2,
                        uncertainty,
                        ..base
                    }
                }
                None => base,
            },
        }
    }

    /// The latest estimate in the reported mode.
    #[must_use]
    pub fn estimate(&self) -> Estimate {
        self.estimate_in(self.mode)
    }
}

/// Interpolate TCM2 angle vectors (roll, pitch, heading), the wrapping ones the short
/// way round.
#[must_use]
pub fn lerp_rph(a: DVec3, b: DVec3, f: f64) -> DVec3 {
    DVec3::new(a.x + f * wrap_pi(b.x - a.x), a.y + f * (b.y - a.y), a.z + f * wrap_pi(b.z - a.z))
}
