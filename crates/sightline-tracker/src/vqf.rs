//! VQF (Laidig & Seel, "VQF: Highly accurate IMU orientation estimation with bias
//! estimation and magnetic disturbance rejection", Information Fusion 2023) as an
//! engine, through `vqf-rs`, a port verified against the C++ original. Default
//! parameters.
//!
//! VQF works in an ENU earth frame and any right-handed sensor frame; its output is
//! turned into `ned_from_sensor`. It wants a fixed sample time: it is created at the
//! second gyro sample with the interval seen there. For TCM2-style input (no
//! accelerometer or magnetometer) each compass word is turned into the specific force
//! and field it implies and fed at the word's rate; VQF has no notion of their latency.

use glam::{DQuat, DVec3};
use vqf_rs::{Quaternion, VQF};

use super::CompassObs;

/// `ned_from_enu`: 180° about (1, 1, 0)/√2 (east ↔ north, up → down).
fn ned_from_enu() -> DQuat {
    DQuat::from_xyzw(std::f64::consts::FRAC_1_SQRT_2, std::f64::consts::FRAC_1_SQRT_2, 0.0, 0.0)
}

fn to_glam(q: Quaternion) -> DQuat {
    DQuat::from_xyzw(q.1, q.2, q.3, q.0)
}

/// The field assumed for compass words without one: 50 µT dipping 60° (mid-latitudes).
const NOMINAL_FIELD_NED_UT: DVec3 = DVec3::new(25.0, 0.0, 43.301_270_189_221_93);

/// The VQF engine.
pub struct VqfFilter {
    vqf: Option<VQF>,
    first_t_s: Option<f64>,
    last_t_s: Option<f64>,
    last_compass_s: Option<f64>,
    /// Whether input arrives as compass words (then accel and mag come at their rate).
    from_compass: bool,
    seen_accel: bool,
    rate_rps: DVec3,
    /// Samples that arrived before VQF could be created.
    pending_gyro: Option<DVec3>,
    gyr_ts: Option<f64>,
}

impl Default for VqfFilter {
    fn default() -> Self {
        Self::new()
    }
}

impl VqfFilter {
    /// An engine; VQF itself is created at the second gyro sample.
    #[must_use]
    pub fn new() -> Self {
        Self {
            vqf: None,
            first_t_s: None,
            last_t_s: None,
            last_compass_s: None,
            from_compass: false,
            seen_accel: false,
            rate_rps: DVec3::ZERO,
            pending_gyro: None,
            gyr_ts: None,
        }
    }

    fn create(&mut self) {
        if let Some(ts) = self.gyr_ts {
            let acc_ts = self.from_compass.then_some(1.0 / 16.0);
            self.vqf = Some(VQF::new(ts, acc_ts, acc_ts, None));
        }
    }

    /// A gyro sample, rad/s.
    pub fn gyro(&mut self, t_s: f64, rate_rps: DVec3) {
        let prev = self.last_t_s.replace(t_s);
        if self.vqf.is_none() {
            match prev {
                Some(t0) if t_s > t0 => {
                    self.gyr_ts = Some(t_s - t0);
                    self.create();
                }
                _ => {
                    self.first_t_s.get_or_insert(t_s);
                    self.pending_gyro = Some(rate_rps);
                    return;
                }
            }
        }
        if let Some(v) = self.vqf.as_mut() {
            if let Some(g) = self.pending_gyro.take() {
                v.update_gyr(g.to_array());
            }
            v.update_gyr(rate_rps.to_array());
            let (bias, _) = v.bias_estimate();
            self.rate_rps = rate_rps - DVec3::from_array(bias);
        }
    }

    /// An accelerometer sample, m/s².
    pub fn accel(&mut self, f: DVec3) {
        if let Some(v) = self.vqf.as_mut() {
            // VQF's convention: at rest the accelerometer reads +g along up; ours reads
            // the specific force, which is the same vector.
            v.update_acc(f.to_array());
            self.seen_accel = true;
        }
    }

    /// A magnetometer sample, µT.
    pub fn mag(&mut self, m: DVec3) {
        if let Some(v) = self.vqf.as_mut()
            && self.seen_accel
        {
            v.update_mag(m.to_array());
        }
    }

    /// A compass word: fed as the specific force and field it implies.
    pub fn compass(&mut self, obs: &CompassObs) {
        if !self.from_compass && !self.seen_accel {
            // Compass words, not an IMU: VQF's accelerometer and magnetometer run at
            // the word rate.
            self.from_compass = true;
            self.create();
        }
        self.last_compass_s = Some(obs.t_rx_s);
        let q = obs.angles.to_quat();
        let f = q.inverse() * DVec3::new(0.0, 0.0, -9.806_65);
        let m = q.inverse() * NOMINAL_FIELD_NED_UT;
        if let Some(v) = self.vqf.as_mut() {
            v.update_acc(f.to_array());
            v.update_mag(m.to_array());
            self.seen_accel = true;
        }
    }

    /// `ned_from_sensor`, once VQF has seen its first accelerometer sample.
    #[must_use]
    pub fn orientation(&self) -> Option<DQuat> {
        let v = self.vqf.as_ref()?;
        if !self.seen_accel {
            return None;
        }
        Some((ned_from_enu() * to_glam(v.quat_9d())).normalize())
    }

    /// The bias-corrected body rate, rad/s.
    #[must_use]
    pub fn rate(&self) -> DVec3 {
        self.rate_rps
    }

    /// VQF's gyro bias estimate, rad/s.
    #[must_use]
    pub fn bias_rps(&self) -> DVec3 {
        self.vqf.as_ref().map_or(DVec3::ZERO, |v| DVec3::from_array(v.bias_estimate().0))
    }
}
