//! The position the view is drawn from: GPS fixes weighted by how good each says it is.
//!
//! A receiver's fixes are not equally good: one that loses its differential corrections
//! is several times farther off than before (and a landmark 900 m away moves 0.5° for
//! 7.5 m), and its speed over ground (Doppler, a tenth of a metre per second) is far
//! better than its position. So the position is a Kalman filter per local NED axis —
//! position and velocity, the velocity a random walk of a walker's accelerations —
//! that takes each fix with the variance its quality and HDOP give it
//! ([`fix_sigma_m`]), and RMC's or VTG's speed and track as a velocity. A user who
//! stands still (speed 0) then averages the fixes, a degraded stretch counting for a
//! ninth of a differential one; a user who walks is followed at once, his velocity
//! known. No receiver reports its climb, and the height is a fix's worst part: the
//! vertical velocity is taken as 0 within what a steep path allows at that speed. Fixes of GGA carry the quality and the height; an RMC or GLL position is
//! taken only where no GGA has come for [`GGA_HOLD_S`] (the same fix twice would count
//! twice).

use glam::DVec3;

use sightline_core::geo::{Geodetic, LocalNed};
use sightline_sensors::{FixQuality, GpsFix};

/// A walker's accelerations, the velocity's random walk, m/s² per horizontal axis (1σ).
pub const ACCEL_SIGMA_MPS2: f64 = 0.5;
/// Vertically, m/s².
pub const VERTICAL_ACCEL_SIGMA_MPS2: f64 = 0.2;
/// A receiver's speed over ground, 1σ per axis, m/s (Doppler velocity: GNSS receiver
/// datasheets give 0.05–0.1 m/s).
pub const VELOCITY_SIGMA_MPS: f64 = 0.05;
/// The steepest climb taken for a walker's speed (the vertical velocity's 1σ is this
/// times the speed over ground, plus [`VELOCITY_SIGMA_MPS`]).
pub const MAX_GRADE: f64 = 0.15;
/// The vertical error of a fix as a multiple of its horizontal one (GNSS vertical
/// dilution is about 1.5 times the horizontal).
pub const VERTICAL_FACTOR: f64 = 1.5;
/// An RMC or GLL position is taken only where no GGA has come for this long, s.
pub const GGA_HOLD_S: f64 = 5.0;
/// A fix this far (in σ) from the estimate starts the filter again from it: the user was
/// moved, or the filter's model broke.
pub const RESTART_SIGMAS: f64 = 20.0;

/// A fix's error, 1σ per horizontal axis, m: its quality's user-equivalent range error
/// times its HDOP (1 where it gives none; at least 0.5). Per quality: RTK 0.02, float
/// RTK 0.3, differential 1, autonomous 3 (datasheets' CEPs of 2.5 m against 0.8–1 m with
/// SBAS/DGPS), dead reckoning 10, manual and simulated 1.
#[must_use]
pub fn fix_sigma_m(quality: FixQuality, hdop: Option<f64>) -> Option<f64> {
    let uere = match quality {
        FixQuality::None => return None,
        FixQuality::Rtk => 0.02,
        FixQuality::FloatRtk => 0.3,
        FixQuality::Dgps | FixQuality::Manual | FixQuality::Simulated => 1.0,
        FixQuality::Gps => 3.0,
        FixQuality::Estimated => 10.0,
    };
    let hdop = hdop.filter(|h| h.is_finite() && *h > 0.0).unwrap_or(1.0).max(0.5);
    Some(uere * hdop)
}

/// One axis: position and velocity, and their covariance.
#[derive(Clone, Copy, Debug, Default)]
struct Axis {
    x: [f64; 2],
    p: [[f64; 2]; 2],
}

impl Axis {
    fn start(position: f64, sigma: f64) -> Self {
        // The velocity unknown: a walker's few metres a second.
        Self { x: [position, 0.0], p: [[sigma * sigma, 0.0], [0.0, 4.0]] }
    }

    /// Constant velocity over `dt`, white acceleration of `q` (m/s²)².
    fn predict(&mut self, dt: f64, q: f64) {
        let [[a, b], [_, d]] = self.p;
        self.x[0] += dt * self.x[1];
        let (dt2, dt3, dt4) = (dt * dt, dt * dt * dt, dt * dt * dt * dt);
        let p00 = a + 2.0 * dt * b + dt2 * d + q * dt4 / 4.0;
        let p01 = b + dt * d + q * dt3 / 2.0;
        let p11 = d + q * dt2;
        self.p = [[p00, p01], [p01, p11]];
    }

    /// A measurement of state `k` (0 position, 1 velocity) with variance `r`; the
    /// innovation's squared Mahalanobis distance.
    fn update(&mut self, k: usize, z: f64, r: f64) -> f64 {
        let s = self.p[k][k] + r;
        let e = z - self.x[k];
        let g = [self.p[0][k] / s, self.p[1][k] / s];
        self.x[0] += g[0] * e;
        self.x[1] += g[1] * e;
        let pk = [self.p[k][0], self.p[k][1]];
        for (i, gi) in g.iter().enumerate() {
            for (j, pkj) in pk.iter().enumerate() {
                self.p[i][j] -= gi * pkj;
            }
        }
        e * e / s
    }
}

/// The filtered position.
#[derive(Clone, Debug, Default)]
pub struct PositionFilter {
    frame: Option<LocalNed>,
    axes: [Axis; 3],
    /// Whether the height is known (a fix with one has come).
    height: bool,
    last_t_s: Option<f64>,
    last_gga_s: Option<f64>,
}

impl PositionFilter {
    /// The estimate, once a fix has come (height `NaN` until one carries it).
    #[must_use]
    pub fn position(&self) -> Option<Geodetic> {
        let frame = self.frame.as_ref()?;
        let ned = DVec3::new(self.axes[0].x[0], self.axes[1].x[0], self.axes[2].x[0]);
        let mut p = frame.to_geodetic(ned);
        if !self.height {
            p.height_m = f64::NAN;
        }
        Some(p)
    }

    /// The estimate's horizontal 1σ, m (per axis, the larger).
    #[must_use]
    pub fn horizontal_sigma_m(&self) -> Option<f64> {
        self.frame.as_ref()?;
        Some(self.axes[0].p[0][0].max(self.axes[1].p[0][0]).max(0.0).sqrt())
    }

    /// The estimate's standard error at `t_s`, horizontal (per axis, the larger) and
    /// vertical, m: the last fix's, grown by the motion model over the time since
    /// (a receiver under trees says nothing, and the error grows).
    #[must_use]
    pub fn sigma_at(&self, t_s: f64) -> Option<(f64, f64)> {
        self.frame.as_ref()?;
        // (No time to grow to, before the first sample: the last fix's.)
        let dt = match self.last_t_s {
            Some(t0) if t_s.is_finite() => (t_s - t0).clamp(0.0, 3600.0),
            _ => 0.0,
        };
        let grown = |axis: &Axis, q: f64| {
            let mut a = *axis;
            a.predict(dt, q);
            a.p[0][0].max(0.0).sqrt()
        };
        let h = ACCEL_SIGMA_MPS2.powi(2);
        let horizontal = grown(&self.axes[0], h).max(grown(&self.axes[1], h));
        let vertical = if self.height {
            grown(&self.axes[2], VERTICAL_ACCEL_SIGMA_MPS2.powi(2))
        } else {
            // No height yet: the eye's is taken from the ground, uncertain by metres.
            10.0
        };
        Some((horizontal, vertical))
    }

    fn predict(&mut self, t_s: f64) {
        let dt = self.last_t_s.map_or(0.0, |t0| (t_s - t0).clamp(0.0, 60.0));
        self.last_t_s = Some(self.last_t_s.map_or(t_s, |t0| t0.max(t_s)));
        if dt > 0.0 {
            let (h, v) = (ACCEL_SIGMA_MPS2.powi(2), VERTICAL_ACCEL_SIGMA_MPS2.powi(2));
            self.axes[0].predict(dt, h);
            self.axes[1].predict(dt, h);
            self.axes[2].predict(dt, v);
        }
    }

    /// A fix from `sentence` ("GGA", "RMC", "GLL", …). Returns whether it was taken.
    pub fn fix(&mut self, fix: &GpsFix, sentence: &str) -> bool {
        let gga = sentence == "GGA";
        let t = fix.t_s;
        let p = fix.position;
        let horizontal = p.lat_rad.is_finite()
            && p.lon_rad.is_finite()
            && p.lat_rad.abs() <= std::f64::consts::FRAC_PI_2;
        if !t.is_finite() || !horizontal || p.height_m.is_infinite() {
            return false;
        }
        if gga {
            self.last_gga_s = Some(t);
        } else if self.last_gga_s.is_some_and(|g| t - g < GGA_HOLD_S && t >= g) {
            return false;
        }
        let Some(sigma) = fix_sigma_m(fix.quality, fix.hdop) else {
            return false;
        };
        let has_height = fix.position.height_m.is_finite();
        let Some(frame) = self.frame.as_ref() else {
            self.restart(fix, sigma);
            return true;
        };
        let mut at = fix.position;
        if !has_height {
            // A fix without a height measures the horizontal only.
            at.height_m = frame.origin.height_m - self.axes[2].x[0];
        }
        let ned = frame.to_ned(&at);
        self.predict(t);
        let r = sigma * sigma;
        let far = (0..2).any(|k| {
            let e = ned[k] - self.axes[k].x[0];
            e * e > RESTART_SIGMAS * RESTART_SIGMAS * (self.axes[k].p[0][0] + r)
        });
        if far {
            self.restart(fix, sigma);
            return true;
        }
        self.axes[0].update(0, ned.x, r);
        self.axes[1].update(0, ned.y, r);
        if has_height {
            let rv = (VERTICAL_FACTOR * sigma).powi(2);
            if self.height {
                self.axes[2].update(0, ned.z, rv);
            } else {
                self.axes[2] = Axis::start(ned.z, VERTICAL_FACTOR * sigma);
                self.height = true;
            }
        }
        true
    }

    /// Speed over ground (m/s) and track (radians from true north) at `t_s`.
    pub fn velocity(&mut self, t_s: f64, speed_mps: f64, track_rad: f64) {
        if self.frame.is_none() || !(t_s.is_finite() && speed_mps.is_finite()) {
            return;
        }
        // A receiver at rest may leave the track empty: no direction, no speed.
        let track = if track_rad.is_finite() { track_rad } else { 0.0 };
        if !track_rad.is_finite() && speed_mps > 0.5 {
            return;
        }
        self.predict(t_s);
        let r = VELOCITY_SIGMA_MPS * VELOCITY_SIGMA_MPS;
        self.axes[0].update(1, speed_mps * track.cos(), r);
        self.axes[1].update(1, speed_mps * track.sin(), r);
        // No receiver says how fast it climbs; a walker climbs little for his speed (a
        // steep path, 15 %). So the vertical velocity is 0 within what that allows —
        // else the height, the worst part of a fix, would follow every fix.
        if self.height {
            let rv = VELOCITY_SIGMA_MPS + MAX_GRADE * speed_mps;
            self.axes[2].update(1, 0.0, rv * rv);
        }
    }

    fn restart(&mut self, fix: &GpsFix, sigma: f64) {
        let has_height = fix.position.height_m.is_finite();
        let mut origin = fix.position;
        if !has_height {
            origin.height_m = 0.0;
        }
        self.frame = Some(LocalNed::new(origin));
        self.axes = [
            Axis::start(0.0, sigma),
            Axis::start(0.0, sigma),
            Axis::start(0.0, VERTICAL_FACTOR * sigma),
        ];
        self.height = has_height;
        self.last_t_s = Some(fix.t_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fix `ned` metres from `origin` (height included) at `t_s`.
    fn fix(origin: &LocalNed, t_s: f64, ned: DVec3, quality: FixQuality) -> GpsFix {
        GpsFix {
            t_s,
            position: origin.to_geodetic(ned),
            quality,
            satellites: Some(8),
            hdop: Some(1.0),
            utc_time_s: None,
        }
    }

    fn error_m(f: &PositionFilter, origin: &LocalNed, truth: DVec3) -> DVec3 {
        origin.to_ned(&f.position().expect("a position")) - truth
    }

    #[test]
    fn a_user_standing_still_keeps_his_differential_position_through_an_autonomous_stretch() {
        let origin = LocalNed::new(Geodetic::from_degrees(34.0452, -118.6938, 161.7));
        let mut f = PositionFilter::default();
        // A minute of differential fixes within a metre, then a minute of autonomous ones
        // 8 m north and 20 m low (a receiver that lost its corrections), the receiver
        // saying speed 0 throughout (RMC).
        for k in 0..120 {
            let t = f64::from(k);
            let (offset, quality) = if k < 60 {
                (DVec3::new(0.5 * (t * 0.7).sin(), 0.5 * (t * 1.3).cos(), 0.3), FixQuality::Dgps)
            } else {
                (DVec3::new(8.0, 1.0, 20.0), FixQuality::Gps)
            };
            assert!(f.fix(&fix(&origin, t, offset, quality), "GGA"));
            f.velocity(t, 0.0, 0.0);
        }
        let e = error_m(&f, &origin, DVec3::ZERO);
        // Less than half of the way after a minute (each autonomous fix weighs a ninth of
        // a differential one against the still user's average), where the raw fixes would
        // have drawn the view from 8 m north and 20 m low.
        assert!(e.x.abs() < 4.0 && e.z.abs() < 8.0, "{e:?}");
    }

    #[test]
    fn a_walking_user_is_followed_by_his_speed_over_ground() {
        let origin = LocalNed::new(Geodetic::from_degrees(34.0452, -118.6938, 161.7));
        let mut f = PositionFilter::default();
        // Walking east at 1.4 m/s, differential fixes with a metre of noise.
        for k in 0..60 {
            let t = f64::from(k);
            let truth = DVec3::new(0.0, 1.4 * t, 0.0);
            let noise = DVec3::new((t * 2.1).sin(), (t * 1.7).cos(), 0.5 * (t * 0.9).sin());
            f.fix(&fix(&origin, t, truth + noise, FixQuality::Dgps), "GGA");
            f.velocity(t, 1.4, std::f64::consts::FRAC_PI_2);
        }
        let e = error_m(&f, &origin, DVec3::new(0.0, 1.4 * 59.0, 0.0));
        assert!(e.x.hypot(e.y) < 1.0, "{e:?}");
    }

    #[test]
    fn an_rmc_beside_a_gga_is_not_taken_twice_and_a_fix_without_height_keeps_the_height() {
        let origin = LocalNed::new(Geodetic::from_degrees(34.0, -118.0, 100.0));
        let mut f = PositionFilter::default();
        assert!(f.fix(&fix(&origin, 0.0, DVec3::ZERO, FixQuality::Dgps), "GGA"));
        let rmc = fix(&origin, 0.5, DVec3::new(3.0, 0.0, 0.0), FixQuality::Dgps);
        assert!(!f.fix(&rmc, "RMC"), "an RMC within 5 s of a GGA is the same fix");
        // Long after the last GGA, an RMC (no height) is taken, the height kept.
        let mut no_height = fix(&origin, 10.0, DVec3::new(1.0, 0.0, 0.0), FixQuality::Dgps);
        no_height.position.height_m = f64::NAN;
        assert!(f.fix(&no_height, "RMC"));
        let p = f.position().expect("position");
        assert!((p.height_m - 100.0).abs() < 0.5, "{}", p.height_m);
        // No fix, a NaN, an unusable quality: nothing taken, nothing lost.
        let mut bad = fix(&origin, 11.0, DVec3::ZERO, FixQuality::None);
        assert!(!f.fix(&bad, "GGA"));
        bad.quality = FixQuality::Dgps;
        bad.t_s = f64::NAN;
        assert!(!f.fix(&bad, "GGA"));
        f.velocity(f64::NAN, 1.0, 0.0);
        assert!(f.position().is_some_and(|p| p.lat_deg().is_finite()));
    }

    #[test]
    fn a_fix_far_from_the_estimate_starts_again_from_it() {
        let origin = LocalNed::new(Geodetic::from_degrees(34.0, -118.0, 100.0));
        let mut f = PositionFilter::default();
        for k in 0..30 {
            f.fix(&fix(&origin, f64::from(k), DVec3::ZERO, FixQuality::Rtk), "GGA");
            f.velocity(f64::from(k), 0.0, 0.0);
        }
        // Carried 2 km in a car with the viewer off: the next fix is where the user is.
        let there = DVec3::new(2000.0, 0.0, 0.0);
        assert!(f.fix(&fix(&origin, 31.0, there, FixQuality::Rtk), "GGA"));
        assert!(error_m(&f, &origin, there).length() < 0.1);
    }

    #[test]
    fn each_quality_has_its_sigma_and_hdop_scales_it() {
        assert_eq!(fix_sigma_m(FixQuality::None, None), None);
        assert_eq!(fix_sigma_m(FixQuality::Dgps, None), Some(1.0));
        assert_eq!(fix_sigma_m(FixQuality::Gps, Some(2.0)), Some(6.0));
        assert_eq!(fix_sigma_m(FixQuality::Rtk, Some(0.1)), Some(0.01));
        assert_eq!(fix_sigma_m(FixQuality::Gps, Some(f64::NAN)), Some(3.0));
    }
}
