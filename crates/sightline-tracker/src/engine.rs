//! The stabilizing engines behind one interface: the tracker drives whichever the
//! configuration names through [`Engine`], and [`new`] is the one place an engine is
//! chosen. Each engine does what its design takes of each call and leaves the rest (the
//! trait's defaults do nothing): the paper's filter takes compass words only, ours and
//! VQF fuse a 9-axis IMU's accelerometer and magnetometer themselves, a device reports
//! its own fused attitude over MAVLink.

use glam::{DQuat, DVec3};

use crate::{CompassObs, FilterKind, PaperGains, TCM2_TILT_RANGE_RAD, TrackerConfig};
use crate::{device, paper, robust, vqf};

/// One stabilizing engine, as the tracker drives it.
pub(crate) trait Engine: Send {
    /// A new compass latency and tilt-sensor lag, s (a profile applied while running).
    fn set_timing(&mut self, _latency_s: f64, _tilt_lag_s: f64) {}

    /// New gains (the paper's filter).
    fn set_gains(&mut self, _gains: PaperGains) {}

    /// A gyro sample at `t_s`, its bias and scale applied, rad/s.
    fn gyro(&mut self, _t_s: f64, _rate_rps: DVec3) {}

    /// An accelerometer sample, m/s²; `words`: compass words (a TCM2) come beside it.
    fn accel(&mut self, _t_s: f64, _specific_force: DVec3, _words: bool) {}

    /// A magnetometer sample, µT, with the last specific force; `words` as for `accel`.
    fn mag(&mut self, _t_s: f64, _field_ut: DVec3, _accel: Option<DVec3>, _words: bool) {}

    /// A MAVLink frame (hex): whether it moved the estimate (a device's own attitude).
    fn mavlink(&mut self, _payload: &str) -> bool {
        false
    }

    /// A 9-axis IMU's compass window closing: the mean weight the engine gave its
    /// magnetometer samples, where it took them one by one (ours).
    fn take_window_weight(&mut self) -> Option<f64> {
        None
    }

    /// A compass observation (`from_tcm2`: a compass word, not a 9-axis IMU's window;
    /// `has_mag`: magnetometer samples come): how far the engine took it, 0 (not at all)
    /// to 1.
    fn compass(&mut self, obs: &CompassObs, from_tcm2: bool, has_mag: bool) -> f64;

    /// Whether it fuses a 9-axis IMU's accelerometer and magnetometer itself (ours, VQF):
    /// it then levels the magnetometer with its own tilt, and works in the magnetic frame.
    fn nine_axis(&self) -> bool {
        false
    }

    /// Whether its estimate is a device's own fusion (nothing of ours predicts it).
    fn own_fusion(&self) -> bool {
        false
    }

    /// Its orientation (`ned_from_sensor`) and body rate, rad/s, once it has one.
    fn orientation(&self) -> Option<(DQuat, DVec3)>;

    /// Its gyro bias estimate, rad/s.
    fn bias_rps(&self) -> DVec3 {
        DVec3::ZERO
    }

    /// The weight it gives the compass now (1: fully).
    fn compass_weight(&self) -> f64 {
        1.0
    }

    /// Compass words older than its history could hold.
    fn history_short(&self) -> u64 {
        0
    }
}

/// The engine `config` names, set up from its profile.
pub(crate) fn new(config: &TrackerConfig) -> Box<dyn Engine> {
    let latency = config.profile.compass_latency_s();
    let tilt_lag = config.profile.compass.tilt_lag_ms / 1000.0;
    let rate = config.nominal_gyro_rate_hz;
    match config.filter {
        FilterKind::Paper => {
            let mut p = paper::PaperFilter::new(config.gains, latency, rate);
            p.set_tilt_lag(tilt_lag);
            Box::new(p)
        }
        FilterKind::Robust => {
            let mut r = robust::RobustFilter::new(config.robust, latency, rate);
            r.set_tilt_lag(tilt_lag);
            Box::new(r)
        }
        FilterKind::Vqf => Box::new(vqf::VqfFilter::new()),
        FilterKind::Device => Box::new(device::DeviceAttitude::default()),
    }
}

impl Engine for paper::PaperFilter {
    fn set_timing(&mut self, latency_s: f64, tilt_lag_s: f64) {
        self.set_latency(latency_s);
        self.set_tilt_lag(tilt_lag_s);
    }

    fn set_gains(&mut self, gains: PaperGains) {
        Self::set_gains(self, gains);
    }

    fn gyro(&mut self, t_s: f64, rate_rps: DVec3) {
        Self::gyro(self, t_s, rate_rps);
    }

    /// It takes an IMU's compass windows as TCM2 words, within the TCM2's ±50° tilt
    /// range (beyond it a TCM2 reports E002).
    fn compass(&mut self, obs: &CompassObs, from_tcm2: bool, _has_mag: bool) -> f64 {
        let within = obs.angles.pitch_rad.abs() <= TCM2_TILT_RANGE_RAD
            && obs.angles.roll_rad.abs() <= TCM2_TILT_RANGE_RAD;
        if !(from_tcm2 || within) {
            return 0.0;
        }
        Self::compass(self, obs);
        1.0
    }

    fn orientation(&self) -> Option<(DQuat, DVec3)> {
        Some((Self::orientation(self)?, self.rate()))
    }

    fn history_short(&self) -> u64 {
        Self::history_short(self)
    }
}

impl Engine for robust::RobustFilter {
    fn set_timing(&mut self, latency_s: f64, tilt_lag_s: f64) {
        self.set_latency(latency_s);
        self.set_tilt_lag(tilt_lag_s);
    }

    fn gyro(&mut self, t_s: f64, rate_rps: DVec3) {
        Self::gyro(self, t_s, rate_rps);
    }

    fn accel(&mut self, t_s: f64, specific_force: DVec3, _words: bool) {
        Self::accel(self, t_s, specific_force);
    }

    fn mag(&mut self, t_s: f64, field_ut: DVec3, accel: Option<DVec3>, words: bool) {
        if !words {
            Self::mag(self, t_s, field_ut, accel);
        }
    }

    fn take_window_weight(&mut self) -> Option<f64> {
        Self::take_window_weight(self)
    }

    /// It weighs each correction; a 9-axis IMU's window it took sample by sample, at
    /// the weights the window says.
    fn compass(&mut self, obs: &CompassObs, from_tcm2: bool, has_mag: bool) -> f64 {
        if from_tcm2 {
            Self::compass(self, obs);
            Self::compass_weight(self)
        } else if has_mag {
            obs.engine_weight.unwrap_or(0.0)
        } else {
            0.0
        }
    }

    fn nine_axis(&self) -> bool {
        true
    }

    fn orientation(&self) -> Option<(DQuat, DVec3)> {
        Some((Self::orientation(self)?, self.rate()))
    }

    fn bias_rps(&self) -> DVec3 {
        Self::bias_rps(self)
    }

    fn compass_weight(&self) -> f64 {
        Self::compass_weight(self)
    }

    fn history_short(&self) -> u64 {
        Self::history_short(self)
    }
}

impl Engine for vqf::VqfFilter {
    fn gyro(&mut self, t_s: f64, rate_rps: DVec3) {
        Self::gyro(self, t_s, rate_rps);
    }

    /// Fed by compass words, its accelerometer runs at their rate.
    fn accel(&mut self, _t_s: f64, specific_force: DVec3, words: bool) {
        if !words {
            Self::accel(self, specific_force);
        }
    }

    fn mag(&mut self, _t_s: f64, field_ut: DVec3, _accel: Option<DVec3>, words: bool) {
        if !words {
            Self::mag(self, field_ut);
        }
    }

    /// Its corrections are an accelerometer's and a magnetometer's: a heading without a
    /// tilt is neither; a 9-axis IMU's window it took sample by sample.
    fn compass(&mut self, obs: &CompassObs, from_tcm2: bool, has_mag: bool) -> f64 {
        if from_tcm2 && obs.tilt {
            Self::compass(self, obs);
            1.0
        } else if !from_tcm2 && has_mag {
            1.0
        } else {
            0.0
        }
    }

    fn nine_axis(&self) -> bool {
        true
    }

    fn orientation(&self) -> Option<(DQuat, DVec3)> {
        Some((Self::orientation(self)?, self.rate()))
    }

    fn bias_rps(&self) -> DVec3 {
        Self::bias_rps(self)
    }
}

impl Engine for device::DeviceAttitude {
    fn mavlink(&mut self, payload: &str) -> bool {
        self.frame(payload)
    }

    /// A device's own fusion takes its own compass.
    fn compass(&mut self, _obs: &CompassObs, _from_tcm2: bool, _has_mag: bool) -> f64 {
        1.0
    }

    fn own_fusion(&self) -> bool {
        true
    }

    fn orientation(&self) -> Option<(DQuat, DVec3)> {
        Self::orientation(self)
    }
}
