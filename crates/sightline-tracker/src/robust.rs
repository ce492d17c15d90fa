//! Our filter: what the paper's section 4.3 names as future work ("a more complicated
//! filter would adaptively change the gain settings"), for TCM2-style input and for
//! 9-axis IMUs.
//!
//! - **Orientation as a quaternion**, integrated exactly from the bias-corrected gyro
//!   rates (no Euler singularity; tilt may go anywhere).
//! - **Late compass words** are compared against the orientation of the moment they
//!   describe (a ring of past quaternions, by time) and the correction, an earth-frame
//!   rotation, is applied to the present estimate.
//! - **Separate heading and tilt corrections.** Heading turns the estimate about the
//!   vertical only; tilt about a horizontal axis only. So a magnetic disturbance never
//!   tilts the estimate and an acceleration never turns its heading.
//! - **Motion-adaptive gains.** The compass is trusted when the rig is still (the
//!   paper's Figure 11: "estimation quickly reverts to match compass when gyro outputs
//!   are zero") and little while it moves, when the TCM2's fluid tilt sensor sloshes and
//!   its heading follows the tilt error.
//! - **Disturbance rejection.** A robust (Huber) weight on each innovation, so a burst
//!   from a passing car or a tap moves the estimate by a bounded step; the field's
//!   strength and dip checked against a slowly learned reference, with corrections
//!   refused while they are off and a fresh reference accepted after a long disturbance;
//!   accelerometer samples far from 1 g refused.
//! - **Online gyro bias**: learned while the rig rests (gyro steady and small) and, more
//!   slowly, from the compass words' corrections themselves (the integral term of a PI
//!   observer, 300 s).
//!
//! 9-axis input follows the same design with accelerometer and magnetometer at their
//! own rate instead of compass words: the tilt correction is linear in the specific
//! force (so linear accelerations average out over its time constant, as VQF's
//! inertial-frame low-pass does) and the heading correction uses the field's horizontal
//! part after tilt.

use glam::{DQuat, DVec3};

use super::CompassObs;
use super::history::{History, Lookup};
use sightline_core::attitude::Tcm2Angles;

/// Standard gravity, m/s² (the accelerometer's 1 g).
const G: f64 = 9.806_65;

/// The short average the gyro's unsteadiness is measured on, s.
const FAST_TAU_S: f64 = 0.05;

/// The robust filter's parameters; times in seconds.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobustParams {
    /// Heading time constant from compass words while still.
    pub compass_heading_tau_rest_s: f64,
    /// Heading time constant from compass words while moving.
    pub compass_heading_tau_moving_s: f64,
    /// Tilt time constant from compass words while still.
    pub compass_tilt_tau_rest_s: f64,
    /// Tilt time constant from compass words while moving.
    pub compass_tilt_tau_moving_s: f64,
    /// Body rate at which the gains are halfway between still and moving, °/s.
    pub motion_scale_dps: f64,
    /// Innovation beyond which the Huber weight falls off as 1/|e|, degrees.
    pub huber_deg: f64,
    /// Tilt time constant from the accelerometer (9-axis).
    pub accel_tau_s: f64,
    /// Heading time constant from the magnetometer (9-axis).
    pub mag_tau_s: f64,
    /// Field strength off its reference by more than this fraction: disturbed.
    pub field_norm_tolerance: f64,
    /// Field dip off its reference by more than this: disturbed, degrees.
    pub field_dip_tolerance_deg: f64,
    /// A disturbance lasting longer than this becomes the new reference.
    pub field_reaccept_s: f64,
    /// Time constant of the field reference.
    pub field_reference_tau_s: f64,
    /// Rest: filtered body rate below this, °/s …
    pub rest_rate_dps: f64,
    /// … and the gyro's unsteadiness (low-passed |rate − low-passed rate|) below this,
    /// °/s …
    pub rest_unsteady_dps: f64,
    /// … for at least this long.
    pub rest_time_s: f64,
    /// Time constant of the bias while resting.
    pub bias_rest_tau_s: f64,
    /// Integral time constant of the bias from the compass words' corrections; 0: off.
    /// (Not fed by a 9-axis IMU's accelerometer and magnetometer: on BROAD it mistook
    /// their disturbances for bias.) It is what keeps hours of bias random walk from
    /// pulling the estimate off the compass while the rig keeps moving.
    pub bias_integral_tau_s: f64,
    /// Longest integral time constant of the bias from the tilt corrections (gravity,
    /// which no magnetic distortion touches); 0: off.
    pub bias_tilt_integral_tau_s: f64,
    /// The tilt's integral time constant as a multiple of its proportional one (so fast
    /// at rest, slow in motion), up to `bias_tilt_integral_tau_s`.
    pub bias_tilt_integral_ratio: f64,
    /// At most this many times the nominal gains at the start: until a time constant has
    /// passed, the estimate is the running average of what it has been told since the
    /// start (gain dt / elapsed), so it meets its references fast without taking any one
    /// word's error whole.
    pub startup_boost: f64,
    /// A compass word's heading is taken as this noisy (1σ, degrees) where its tilt
    /// agrees with the estimate's; where it does not, its heading's variance grows by the
    /// leak that tilt error can cause, and its weight falls as a Kalman gain would.
    pub compass_noise_ref_deg: f64,
    /// A compass word's tilt is taken as this noisy (1σ, degrees, after its lag): one off
    /// the estimate's by more is weighted down as a Kalman gain of that variance would.
    pub tilt_noise_ref_deg: f64,
    /// The leak assumed for that where the profile has no tilt coupling (tan 63°: mid
    /// latitudes).
    pub assumed_tilt_coupling: f64,
    /// What is left of a calibrated coupling's leak after it is taken out, as a fraction
    /// of the coupling (the leak is first order in the tilt error).
    pub tilt_coupling_uncertainty: f64,
}

impl Default for RobustParams {
    fn default() -> Self {
        Self {
            compass_heading_tau_rest_s: 0.6,
            compass_heading_tau_moving_s: 6.0,
            compass_tilt_tau_rest_s: 0.6,
            compass_tilt_tau_moving_s: 3.0,
            motion_scale_dps: 20.0,
            huber_deg: 4.0,
            accel_tau_s: 6.0,
            mag_tau_s: 9.0,
            field_norm_tolerance: 0.1,
            field_dip_tolerance_deg: 10.0,
            field_reaccept_s: 30.0,
            field_reference_tau_s: 30.0,
            rest_rate_dps: 2.0,
            rest_unsteady_dps: 1.0,
            rest_time_s: 1.5,
            bias_rest_tau_s: 3.0,
            bias_integral_tau_s: 10.0,
            bias_tilt_integral_tau_s: 300.0,
            bias_tilt_integral_ratio: 10.0,
            startup_boost: 10.0,
            compass_noise_ref_deg: 1.0,
            tilt_noise_ref_deg: 3.0,
            assumed_tilt_coupling: 2.0,
            tilt_coupling_uncertainty: 0.25,
        }
    }
}

impl RobustParams {
    /// Override parameters by name: `["mag_tau_s=12"]`; an unknown name is an error
    /// naming it.
    pub fn with_overrides(
        &self,
        overrides: &[String],
    ) -> Result<Self, sightline_core::params::ParamError> {
        sightline_core::params::with_overrides(self, overrides, "robust-filter parameter")
    }
}

/// The learned strength and dip of the magnetic field, and whether it is disturbed now.
#[derive(Clone, Copy, Debug, Default)]
struct FieldReference {
    norm_ut: f64,
    dip_rad: f64,
    learned_s: f64,
    disturbed_since_s: Option<f64>,
}

impl FieldReference {
    /// Whether the field (strength `norm`, dip `dip`) can be trusted at `t_s`; learns it.
    fn check(&mut self, p: &RobustParams, t_s: f64, dt: f64, norm: f64, dip: f64) -> bool {
        if self.learned_s < 1.0 {
            // Learning the first second, trusting it.
            let a = if self.learned_s == 0.0 { 1.0 } else { (dt / 0.5).min(1.0) };
            self.norm_ut += a * (norm - self.norm_ut);
            self.dip_rad += a * (dip - self.dip_rad);
            self.learned_s += dt.max(1e-6);
            return true;
        }
        let off = (norm - self.norm_ut).abs() > p.field_norm_tolerance * self.norm_ut
            || (dip - self.dip_rad).abs() > p.field_dip_tolerance_deg.to_radians();
        if off {
            let since = *self.disturbed_since_s.get_or_insert(t_s);
            if t_s - since > p.field_reaccept_s {
                // A long disturbance is the new normal: learn it afresh.
                *self = Self::default();
                return self.check(p, t_s, dt, norm, dip);
            }
            return false;
        }
        self.disturbed_since_s = None;
        let a = (dt / p.field_reference_tau_s).min(1.0);
        self.norm_ut += a * (norm - self.norm_ut);
        self.dip_rad += a * (dip - self.dip_rad);
        true
    }
}

/// Huber weight of an innovation of `e` radians with threshold `k` radians.
fn huber(e: f64, k: f64) -> f64 {
    if e.abs() <= k { 1.0 } else { k / e.abs() }
}

/// Our filter.
#[derive(Clone, Debug)]
pub struct RobustFilter {
    p: RobustParams,
    latency_s: f64,
    /// The compass's tilt sensor's lag (the profile's `[compass] tilt_lag_ms`), s.
    tilt_lag_s: f64,
    nominal_dt_s: f64,
    q: Option<DQuat>,
    bias_rps: DVec3,
    /// The last bias-corrected rate, rad/s.
    rate_rps: DVec3,
    /// Low-passed raw gyro (for rest detection and the rest bias), rad/s.
    gyro_lp_rps: DVec3,
    /// The gyro low-passed over 50 ms, rad/s.
    gyro_fast_rps: DVec3,
    /// Low-passed |fast − lp|: how unsteady the gyro is, rad/s.
    gyro_unsteady_rps: f64,
    rest_since_s: Option<f64>,
    last_t_s: Option<f64>,
    first_t_s: Option<f64>,
    last_accel_s: Option<f64>,
    last_mag_s: Option<f64>,
    /// Past orientations, each with the tilt sensor's lag then: what the lagged
    /// sensor-frame down direction is, less the estimate's own.
    history: History<(DQuat, DVec3)>,
    /// The tilt sensor's lagged down direction less the estimate's, sensor frame.
    tilt_lag_offset: DVec3,
    /// The estimate's down direction in the sensor frame after the last gyro step, while
    /// no correction has turned it since.
    down: Option<DVec3>,
    /// The last step's length and the lag's decay over it.
    lag_keep: (f64, f64),
    history_short: u64,
    field: FieldReference,
    weight: f64,
    /// The magnetometer samples' weights since the last window was read: sum, count.
    window_weights: (f64, u32),
}

impl RobustFilter {
    /// A filter comparing compass words against the estimate `latency_s` before their
    /// receipt, its ring sized for `gyro_rate_hz`.
    #[must_use]
    pub fn new(p: RobustParams, latency_s: f64, gyro_rate_hz: f64) -> Self {
        Self {
            p,
            latency_s,
            tilt_lag_s: 0.0,
            nominal_dt_s: 1.0 / gyro_rate_hz.max(1.0),
            q: None,
            bias_rps: DVec3::ZERO,
            rate_rps: DVec3::ZERO,
            gyro_lp_rps: DVec3::ZERO,
            gyro_fast_rps: DVec3::ZERO,
            gyro_unsteady_rps: 0.0,
            rest_since_s: None,
            last_t_s: None,
            first_t_s: None,
            last_accel_s: None,
            last_mag_s: None,
            history: History::for_span(latency_s.max(0.3) + 0.2, gyro_rate_hz),
            history_short: 0,
            tilt_lag_offset: DVec3::ZERO,
            down: None,
            lag_keep: (f64::NAN, 1.0),
            field: FieldReference::default(),
            weight: 1.0,
            window_weights: (0.0, 0),
        }
    }

    /// A new compass latency.
    pub fn set_latency(&mut self, latency_s: f64) {
        self.latency_s = latency_s;
    }

    /// The compass's tilt sensor's lag, s (a first-order settling time: a fluid
    /// inclinometer's); 0: none. A word's tilt is compared against the estimate's tilt
    /// passed through the same lag, so the fluid's settling is not taken for error.
    pub fn set_tilt_lag(&mut self, lag_s: f64) {
        self.tilt_lag_s = if lag_s.is_finite() { lag_s.max(0.0) } else { 0.0 };
        self.lag_keep = (f64::NAN, 1.0);
        if self.tilt_lag_s == 0.0 {
            self.tilt_lag_offset = DVec3::ZERO;
        }
    }

    /// `ned_from_sensor`, once initialized.
    #[must_use]
    pub fn orientation(&self) -> Option<DQuat> {
        self.q
    }

    /// The bias-corrected body rate, rad/s.
    #[must_use]
    pub fn rate(&self) -> DVec3 {
        self.rate_rps
    }

    /// The estimated gyro bias (beyond the profile's), rad/s.
    #[must_use]
    pub fn bias_rps(&self) -> DVec3 {
        self.bias_rps
    }

    /// The mean weight of the magnetometer samples taken since the last call (`None`:
    /// none): what the engine made of a 9-axis IMU's compass window, whose samples it
    /// takes one by one.
    pub fn take_window_weight(&mut self) -> Option<f64> {
        let (sum, n) = std::mem::take(&mut self.window_weights);
        (n > 0).then(|| sum / f64::from(n))
    }

    /// The weight of the last correction (0: refused as a disturbance).
    #[must_use]
    pub fn compass_weight(&self) -> f64 {
        self.weight
    }

    /// Compass words older than the ring.
    #[must_use]
    pub fn history_short(&self) -> u64 {
        self.history_short
    }

    /// How much the rig moves: 0 still … 1 moving.
    fn motion(&self) -> f64 {
        let rate_dps = (self.gyro_lp_rps - self.bias_rps).length().to_degrees()
            + self.gyro_unsteady_rps.to_degrees();
        let x = rate_dps / self.p.motion_scale_dps;
        x * x / (1.0 + x * x)
    }

    /// How many times its nominal gain a correction of time constant `tau_s` takes at
    /// `t_s`: the running average's τ / elapsed until τ has passed, at most
    /// `startup_boost`.
    fn boost(&self, t_s: f64, tau_s: f64) -> f64 {
        let since = t_s - self.first_t_s.unwrap_or(t_s);
        (tau_s / since.max(1e-3)).clamp(1.0, self.p.startup_boost.max(1.0))
    }

    /// The gain of a correction of time constant `tau_s` over `dt_s` at `t_s`.
    fn gain(&self, t_s: f64, dt_s: f64, tau_s: f64) -> f64 {
        (self.boost(t_s, tau_s) * dt_s / tau_s).min(1.0)
    }

    /// One gyro sample (calibrated by the profile), rad/s.
    pub fn gyro(&mut self, t_s: f64, rate_rps: DVec3) {
        let dt = match self.last_t_s {
            Some(t0) if t_s > t0 => (t_s - t0).min(0.1),
            Some(_) => 0.0,
            None => self.nominal_dt_s,
        };
        if self.last_t_s.is_none() {
            // The low-passes start at the first rate, not at zero (which would look like
            // motion while they settle).
            self.gyro_lp_rps = rate_rps;
            self.gyro_fast_rps = rate_rps;
        }
        self.last_t_s = Some(t_s);
        self.first_t_s.get_or_insert(t_s);
        // Rest detection and the rest bias.
        let a = (dt / 0.5).min(1.0);
        self.gyro_lp_rps += a * (rate_rps - self.gyro_lp_rps);
        // Unsteadiness from a 50 ms average rather than single samples: a MEMS gyro's
        // noise (3 °/s per sample at 0.1 °/s/√Hz and 1 kHz) would look like motion.
        self.gyro_fast_rps += (dt / FAST_TAU_S).min(1.0) * (rate_rps - self.gyro_fast_rps);
        self.gyro_unsteady_rps +=
            a * ((self.gyro_fast_rps - self.gyro_lp_rps).length() - self.gyro_unsteady_rps);
        let still = (self.gyro_lp_rps - self.bias_rps).length() < self.p.rest_rate_dps.to_radians()
            && self.gyro_unsteady_rps < self.p.rest_unsteady_dps.to_radians();
        if still {
            let since = *self.rest_since_s.get_or_insert(t_s);
            if t_s - since > self.p.rest_time_s {
                let b = (dt / self.p.bias_rest_tau_s).min(1.0);
                self.bias_rps += b * (self.gyro_lp_rps - self.bias_rps);
            }
        } else {
            self.rest_since_s = None;
        }
        self.rate_rps = rate_rps - self.bias_rps;
        if let Some(q0) = self.q {
            let q = super::rotate_by_rate(q0, self.rate_rps, dt);
            self.q = Some(q);
            // The lagged down follows the estimate's by a first-order lag: its offset
            // from it decays and takes up the estimate's own motion.
            let lag = self.tilt_lag_s;
            if lag > 0.0 {
                // Per sample: the decay for this step (the step is the stream's period
                // nearly always, so its exponential is kept), and the down direction the
                // last step left (unless a correction has turned the estimate since).
                if self.lag_keep.0.to_bits() != dt.to_bits() {
                    self.lag_keep = (dt, (-dt / lag).exp());
                }
                let down0 = self.down.unwrap_or_else(|| q0.inverse() * DVec3::Z);
                let down1 = q.inverse() * DVec3::Z;
                self.tilt_lag_offset = self.lag_keep.1 * (self.tilt_lag_offset + down0 - down1);
                self.down = Some(down1);
            }
            self.history.push(t_s, (q, self.tilt_lag_offset));
        }
    }

    /// Apply an earth-frame correction rotation `delta_ned` (rotation vector) to the
    /// present estimate.
    fn apply(&mut self, delta_ned: DVec3) {
        if let Some(q) = self.q {
            self.q = Some((DQuat::from_scaled_axis(delta_ned) * q).normalize());
            self.down = None;
        }
    }

    /// [`Self::apply`] and feed the correction to the bias integral: the tilt's over
    /// `tilt_integral_tau_s`, the heading's over `heading_integral_tau_s`.
    fn apply_with(
        &mut self,
        delta_ned: DVec3,
        dt_s: f64,
        tilt_integral_tau_s: f64,
        heading_integral_tau_s: f64,
    ) {
        self.apply(delta_ned);
        let Some(q) = self.q else { return };
        if dt_s > 0.0 {
            // The integral term: corrections that keep pointing one way are a bias. The
            // tilt's (gravity: a clean reference at rest) apart from the heading's (the
            // compass: what is left of its distortion).
            let inv = |tau: f64| if tau > 0.0 { 1.0 / tau } else { 0.0 };
            let tilt = DVec3::new(delta_ned.x, delta_ned.y, 0.0) * inv(tilt_integral_tau_s);
            let heading = DVec3::new(0.0, 0.0, delta_ned.z) * inv(heading_integral_tau_s);
            self.bias_rps -= q.inverse() * (tilt + heading);
        }
    }

    /// The orientation at `t_s`, and the tilt sensor's lag offset then, from the ring.
    fn orientation_at(&mut self, t_s: f64) -> Option<(DQuat, DVec3)> {
        match self.history.at(t_s) {
            Lookup::Between(a, b, f) => Some((a.0.slerp(b.0, f), a.1.lerp(b.1, f))),
            Lookup::Newest(a) => Some(a),
            Lookup::TooOld(a) => {
                self.history_short += 1;
                Some(a)
            }
            Lookup::Empty => self.q.map(|q| (q, self.tilt_lag_offset)),
        }
    }

    /// A compass word (calibrated, true heading).
    pub fn compass(&mut self, obs: &CompassObs) {
        let t = obs.t_rx_s;
        if self.q.is_none() {
            // Start from the word, carried from its moment to now (the last gyro
            // sample's time; gyro samples received in a burst after the word may be
            // older than its receipt) by the gyros.
            let now = self.last_t_s.unwrap_or(obs.t_rx_s);
            let q = super::rotate_by_rate(obs.angles.to_quat(), self.rate_rps, now - obs.t_seen_s);
            self.q = Some(q);
            self.first_t_s.get_or_insert(t);
            self.last_mag_s = Some(t);
            return;
        }
        let dt = self.last_mag_s.map_or(1.0 / 16.0, |t0| (t - t0).clamp(0.0, 1.0));
        self.last_mag_s = Some(t);
        let Some((then, lag_offset)) = self.orientation_at(obs.t_seen_s) else {
            return;
        };
        let motion = self.motion();
        let p = self.p;
        let tau = |rest: f64, moving: f64| rest + (moving - rest) * motion;
        // A field in the word: check strength and dip.
        let mut field_ok = true;
        if let Some(f) = obs.field_ut {
            let norm = f.length();
            if norm > 0.0 {
                let dip = ((then * f).z / norm).clamp(-1.0, 1.0).asin();
                field_ok = self.field.check(&p, t, dt, norm, dip);
            }
        }
        // Heading: about the vertical.
        let measured = obs.angles;
        let est = Tcm2Angles::from_quat(then);
        let e_heading =
            sightline_core::attitude::wrap_pi(obs.heading_unleaked(est) - est.heading_rad);
        let w_heading = if field_ok { huber(e_heading, p.huber_deg.to_radians()) } else { 0.0 };
        let heading_tau = tau(p.compass_heading_tau_rest_s, p.compass_heading_tau_moving_s);
        let k_heading = self.gain(t, dt, heading_tau);
        // Tilt: about a horizontal axis, from the gravity directions then.
        let g_meas = measured.to_quat().inverse() * DVec3::Z;
        // What a lagging tilt sensor shows of the estimate's tilt then.
        let g_then = then.inverse() * DVec3::Z;
        let g_est = (g_then + lag_offset).normalize_or(DVec3::Z);
        let cross = g_meas.cross(g_est);
        let e_tilt = cross.length().atan2(g_meas.dot(g_est));
        // A tilt off ours by much more than a tilt sensor's noise is an acceleration (a
        // walk, a swing): a Cauchy weight of that scale, so it hardly counts.
        let tilt_spread = e_tilt / p.tilt_noise_ref_deg.to_radians();
        let w_tilt = huber(e_tilt, p.huber_deg.to_radians()) / (1.0 + tilt_spread * tilt_spread);
        let tilt_tau = tau(p.compass_tilt_tau_rest_s, p.compass_tilt_tau_moving_s);
        // A word whose tilt is off ours has a heading off by up to the leak times that
        // (what is left of it after `heading_unleaked`, or all of it without a coupling):
        // its heading counts for less, as a measurement of that much more variance.
        let off = g_meas.cross(g_then).length().atan2(g_meas.dot(g_then));
        let leak_left = if obs.tilt_coupling == 0.0 {
            p.assumed_tilt_coupling
        } else {
            p.tilt_coupling_uncertainty * obs.tilt_coupling.abs()
        };
        let spread = leak_left * off / p.compass_noise_ref_deg.to_radians();
        let w_heading = if obs.tilt { w_heading / (1.0 + spread * spread) } else { w_heading };
        self.weight = w_heading;
        let k_tilt = self.gain(t, dt, tilt_tau);
        // A heading-only compass (HDM, HDG, HDT) tells nothing of the tilt.
        let k_tilt = if obs.tilt { k_tilt } else { 0.0 };
        let tilt_ned = then * (cross.normalize_or_zero() * e_tilt * k_tilt * w_tilt);
        let delta = DVec3::new(tilt_ned.x, tilt_ned.y, 0.0)
            + DVec3::Z * (e_heading * k_heading * w_heading);
        // The tilt's integral follows its proportional gain: fast while the compass's
        // tilt is trusted (at rest), slow while it moves (when a fluid tilt sensor, or
        // an accelerometer, reads accelerations).
        let tilt_integral_tau_s =
            (p.bias_tilt_integral_ratio * tilt_tau).min(p.bias_tilt_integral_tau_s);
        // The start-up's large corrections (the estimate meeting the compass) say
        // nothing of the bias: the integral waits until the gains are nominal.
        let starting = self.boost(t, heading_tau.max(tilt_tau)) > 1.0;
        let dt_integral = if starting { 0.0 } else { dt };
        // The heading's integral only while the rig moves: at rest the gyros read the bias
        // themselves (the rest bias above), and a compass that jumps is not a bias.
        let heading_integral_tau_s = if p.bias_integral_tau_s > 0.0 {
            p.bias_integral_tau_s / motion.max(1e-9)
        } else {
            0.0
        };
        self.apply_with(delta, dt_integral, tilt_integral_tau_s, heading_integral_tau_s);
    }

    /// An accelerometer sample (9-axis), specific force in m/s².
    pub fn accel(&mut self, t_s: f64, f: DVec3) {
        let dt = self.last_accel_s.map_or(0.0, |t0| (t_s - t0).clamp(0.0, 0.1));
        self.last_accel_s = Some(t_s);
        let Some(q) = self.q else { return };
        // Earth-frame error between the measured down (−f / g, linear in f so that
        // linear accelerations average out) and the true down.
        let down_meas = q * (-f / G);
        let cross = down_meas.cross(DVec3::Z);
        let k = self.gain(t_s, dt, self.p.accel_tau_s);
        self.apply(DVec3::new(cross.x, cross.y, 0.0) * k);
    }

    /// A magnetometer sample (9-axis), µT; `accel` the latest specific force, used to
    /// initialize.
    pub fn mag(&mut self, t_s: f64, m: DVec3, accel: Option<DVec3>) {
        let dt = self.last_mag_s.map_or(0.0, |t0| (t_s - t0).clamp(0.0, 0.1));
        self.last_mag_s = Some(t_s);
        let Some(q) = self.q else {
            if let Some(a) = accel {
                self.q = super::quat_from_accel_mag(a, m);
                self.first_t_s.get_or_insert(t_s);
            }
            return;
        };
        let m_ned = q * m;
        let norm = m_ned.length();
        let dip = (m_ned.z / norm).clamp(-1.0, 1.0).asin();
        if !(norm > 0.0 && self.field.check(&self.p, t_s, dt, norm, dip)) {
            self.weight = 0.0;
            self.window_weights.1 = self.window_weights.1.saturating_add(1);
            return;
        }
        // Heading error: the field's horizontal part should point north.
        let e = -m_ned.y.atan2(m_ned.x);
        let w = huber(e, 3.0 * self.p.huber_deg.to_radians());
        self.weight = w;
        self.window_weights.0 += w;
        self.window_weights.1 = self.window_weights.1.saturating_add(1);
        let k = self.gain(t_s, dt, self.p.mag_tau_s);
        self.apply(DVec3::Z * (e * k * w));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_windows_weight_is_the_mean_of_its_magnetometer_samples() {
        let mut f = RobustFilter::new(RobustParams::default(), 0.0, 1000.0);
        // Level, facing magnetic north, in a field dipping 68°.
        let (accel, field) = (DVec3::new(0.0, 0.0, -9.81), DVec3::new(17.0, 0.0, 42.0));
        f.mag(0.0, field, Some(accel));
        assert!(f.orientation().is_some(), "the first sample sets the orientation");
        assert_eq!(f.take_window_weight(), None, "no sample weighed yet");
        // 1.4 s of the same field, which the field check learns; then a window of two
        // samples that agree and two whose field has halved (a disturbance it refuses).
        for k in 1..=400 {
            f.mag(f64::from(k) * 0.0035, field, Some(accel));
        }
        let _ = f.take_window_weight();
        let t = 401.0 * 0.0035;
        f.mag(t, field, Some(accel));
        f.mag(t + 0.0035, field, Some(accel));
        f.mag(t + 0.007, 0.5 * field, Some(accel));
        f.mag(t + 0.0105, 0.5 * field, Some(accel));
        let w = f.take_window_weight().expect("four samples");
        assert!((w - 0.5).abs() < 1e-9, "two taken in full, two refused: {w}");
        assert_eq!(f.take_window_weight(), None, "each sample counts in one window");
        // A zero field is no measurement: weight 0, no NaN.
        f.mag(t + 0.014, DVec3::ZERO, Some(accel));
        assert_eq!(f.take_window_weight(), Some(0.0));
        assert!(f.orientation().is_some_and(glam::DQuat::is_finite));
    }
}
