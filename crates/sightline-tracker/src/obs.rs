//! A compass/tilt observation as the engines take it.

use glam::DVec3;

use sightline_core::attitude::Tcm2Angles;

/// A compass/tilt observation as the engines take it: calibrated angles (true heading)
/// and the moment they describe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompassObs {
    /// When it was received, s.
    pub t_rx_s: f64,
    /// The moment it describes: receipt minus the compass latency, s.
    pub t_seen_s: f64,
    /// Heading (true), TCM2 pitch and roll.
    pub angles: Tcm2Angles,
    /// The magnetic field in the sensor frame, µT, where the word carries it.
    pub field_ut: Option<DVec3>,
    /// Whether the pitch and roll are measured (a TCM2 word, `$PTNTHPR`); a heading-only
    /// compass (HDM, HDG, HDT) carries the estimate's own tilt, which corrects nothing.
    pub tilt: bool,
    /// The profile's `[compass] tilt_coupling` where the word's heading was levelled by
    /// its own measured tilt (a TCM2 word or `$PTNTHPR`), else 0.
    pub tilt_coupling: f64,
    /// The word's magnetic heading, radians: the phase of its tilt leak.
    pub magnetic_rad: f64,
    /// Where the engine took the window's own samples one by one (ours on a 9-axis
    /// IMU's magnetometer), the mean weight it gave them, for the bound.
    pub engine_weight: Option<f64>,
}

impl CompassObs {
    /// The word's heading with its tilt sensor's error taken out, against `est`, the
    /// tracker's orientation at the word's moment. A tilt-compensated compass levels its
    /// field with the tilt it measures, and a fluid tilt sensor sloshes and lags while
    /// the head moves: a tilt error δ (the word's pitch and roll less the tracker's,
    /// whose tilt the gyros keep to a fraction of a degree through the motion) turns its
    /// heading by k (δφ cos ψ − δθ sin ψ), ψ the magnetic heading — the model
    /// `calib::latency` fits k with. Without a coupling, the heading as it came.
    #[must_use]
    pub fn heading_unleaked(&self, est: Tcm2Angles) -> f64 {
        let k = self.tilt_coupling;
        if k == 0.0 || !self.tilt {
            return self.angles.heading_rad;
        }
        let d_roll = sightline_core::attitude::wrap_pi(self.angles.roll_rad - est.roll_rad);
        let d_pitch = self.angles.pitch_rad - est.pitch_rad;
        let (s, c) = self.magnetic_rad.sin_cos();
        self.angles.heading_rad - k * (d_roll * c - d_pitch * s)
    }

    /// The word's heading with its field levelled by `est`'s tilt in place of its own:
    /// the heading an engine that levels the magnetometer with its own tilt compares
    /// (ours and VQF on a 9-axis IMU), free of the accelerometer's tilt error, which
    /// turns an accelerometer-levelled heading by up to tan(dip) times itself (2.5× at a
    /// dip of 68°). `None` without a field.
    #[must_use]
    pub fn heading_levelled(&self, est: Tcm2Angles) -> Option<f64> {
        let field = self.field_ut?;
        let heading_at = |pitch_rad: f64, roll_rad: f64| {
            let m = Tcm2Angles { heading_rad: 0.0, pitch_rad, roll_rad }.to_quat() * field;
            (-m.y).atan2(m.x)
        };
        let own = heading_at(self.angles.pitch_rad, self.angles.roll_rad);
        let d = sightline_core::attitude::wrap_pi(heading_at(est.pitch_rad, est.roll_rad) - own);
        let h = self.angles.heading_rad + d;
        h.is_finite().then_some(h)
    }
}
