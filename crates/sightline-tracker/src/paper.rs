//! The paper's fusion filter (Azuma et al. 1999, section 4.3), faithfully.
//!
//! State x = [r_c p_c h_c r_g p_g h_g]: the TCM2 angles (roll, pitch, heading) and the
//! gyro rates (about forward, right, down). At every gyro sample i → i+1, with t the time
//! step:
//!
//! ```text
//! x_{i+1} = A_i x_i + K (z_{i+1} − A_i [x_{i−L}^{1−3}; x_i^{4−6}])          (2)
//! A_i = [I  t A₁₂(x_i); 0  I],   K = [g_c I  0; 0  g_g I]
//! ```
//!
//! where x_{i−L} is the estimate one compass latency before (found by time in a history
//! ring, not a fixed 92 samples), and g_c is zero at the steps without a compass word.
//! A₁₂ is derived in [`sightline_core::attitude`]. Heading and roll innovations are wrapped
//! into (−π, π], so a compass crossing 0°/360° pulls the short way round. Skipped words
//! (E002/E004) never reach the filter.

use glam::{DQuat, DVec3};

use super::history::{History, Lookup};
use super::{CompassObs, PaperGains, lerp_rph};
use sightline_core::attitude::{MAX_TILT_RAD, Tcm2Angles, a12, wrap_pi};

/// Beyond this tilt (TCM2 pitch or roll, 70°) the first-order step t·A₁₂·ω grows
/// inaccurate near the angles' singularity at 90°, and the step is taken exactly (the
/// same kinematics, by quaternion) instead. The TCM2 itself works only to ±50°, so
/// wherever its words reach the filter, the filter is the paper's.
const EXACT_STEP_TILT_RAD: f64 = 70.0 * std::f64::consts::PI / 180.0;

/// Longest time step taken as one step, s: a gap in the gyro stream longer than this is
/// not integrated across (the rates are unknown there).
const MAX_STEP_S: f64 = 0.1;

/// The paper's filter.
#[derive(Clone, Debug)]
pub struct PaperFilter {
    gains: PaperGains,
    latency_s: f64,
    nominal_dt_s: f64,
    /// (r, p, h), radians; `None` until the first compass word.
    angles: Option<DVec3>,
    /// (r_g, p_g, h_g): rates about forward, right, down, rad/s.
    rates: DVec3,
    last_t_s: Option<f64>,
    pending: Option<CompassObs>,
    /// Past angles, each with the tilt sensor's lag offset then.
    history: History<(DVec3, DVec3)>,
    history_short: u64,
    /// The compass's tilt sensor's lag (the profile's `[compass] tilt_lag_ms`), s.
    tilt_lag_s: f64,
    /// What a tilt sensor of that lag shows less the angles' own (roll, pitch, 0).
    lag_offset: DVec3,
}

impl PaperFilter {
    /// A filter with gains `gains`, comparing compass words against the estimate
    /// `latency_s` before their receipt; its ring is sized for `gyro_rate_hz`.
    #[must_use]
    pub fn new(gains: PaperGains, latency_s: f64, gyro_rate_hz: f64) -> Self {
        Self {
            gains,
            latency_s,
            nominal_dt_s: 1.0 / gyro_rate_hz.max(1.0),
            angles: None,
            rates: DVec3::ZERO,
            last_t_s: None,
            pending: None,
            history: History::for_span(latency_s.max(0.3) + 0.2, gyro_rate_hz),
            history_short: 0,
            tilt_lag_s: 0.0,
            lag_offset: DVec3::ZERO,
        }
    }

    /// The compass's tilt sensor's lag, s (0: none). The paper compares a word with the
    /// angles of its moment, x_{i−L}; a fluid tilt sensor also settles late, so a word's
    /// tilt is compared with those angles' tilt as a sensor of this first-order lag
    /// would show it (with 0, the filter is the paper's exactly).
    pub fn set_tilt_lag(&mut self, lag_s: f64) {
        self.tilt_lag_s = if lag_s.is_finite() { lag_s.max(0.0) } else { 0.0 };
        if self.tilt_lag_s == 0.0 {
            self.lag_offset = DVec3::ZERO;
        }
    }

    /// New gains, from the next step on.
    pub fn set_gains(&mut self, gains: PaperGains) {
        self.gains = gains;
    }

    /// A new compass latency (the ring keeps its size).
    pub fn set_latency(&mut self, latency_s: f64) {
        self.latency_s = latency_s;
    }

    /// Compass words compared against the ring's oldest entry because they were older
    /// than it.
    #[must_use]
    pub fn history_short(&self) -> u64 {
        self.history_short
    }

    /// The TCM2 angles (roll, pitch, heading), once initialized.
    #[must_use]
    pub fn angles(&self) -> Option<DVec3> {
        self.angles
    }

    /// `ned_from_sensor`, once initialized.
    #[must_use]
    pub fn orientation(&self) -> Option<DQuat> {
        self.angles.map(|a| Tcm2Angles::from_rph(a).to_quat())
    }

    /// The rate state (body rates), rad/s.
    #[must_use]
    pub fn rate(&self) -> DVec3 {
        self.rates
    }

    /// A compass word (calibrated, true heading). It is folded in at the next gyro step
    /// (z_{i+1}); a second word before that step folds the first in at once.
    pub fn compass(&mut self, obs: &CompassObs) {
        if self.angles.is_none() {
            // Start from the word, carried from its moment to now (the last gyro
            // sample's time) by the rate state.
            let now = self.last_t_s.unwrap_or(obs.t_rx_s);
            let q = super::rotate_by_rate(obs.angles.to_quat(), self.rates, now - obs.t_seen_s);
            self.angles = Some(normalized(Tcm2Angles::from_quat(q).to_rph()));
            return;
        }
        if let Some(prev) = self.pending.replace(*obs) {
            self.correct(&prev, DVec3::ZERO);
        }
    }

    /// The estimate's angles at `t_s`, and the tilt sensor's lag offset then, from the
    /// ring.
    fn angles_at(&mut self, t_s: f64) -> Option<(DVec3, DVec3)> {
        match self.history.at(t_s) {
            Lookup::Between(a, b, f) => Some((lerp_rph(a.0, b.0, f), a.1.lerp(b.1, f))),
            Lookup::Newest(a) => Some(a),
            Lookup::TooOld(a) => {
                self.history_short += 1;
                Some(a)
            }
            Lookup::Empty => self.angles.map(|a| (a, self.lag_offset)),
        }
    }

    /// Fold a compass word in: angles += g_c (z_c − (x_{i−L} + step)).
    fn correct(&mut self, obs: &CompassObs, step: DVec3) {
        let Some((then, lag_offset)) = self.angles_at(obs.t_seen_s) else {
            return;
        };
        let Some(angles) = self.angles.as_mut() else {
            return;
        };
        let z = Tcm2Angles {
            heading_rad: obs.heading_unleaked(Tcm2Angles::from_rph(then)),
            ..obs.angles
        }
        .to_rph();
        let predicted = then + step + lag_offset;
        let mut innovation =
            DVec3::new(wrap_pi(z.x - predicted.x), z.y - predicted.y, wrap_pi(z.z - predicted.z));
        if !obs.tilt {
            // A heading-only compass (HDM, HDG, HDT) tells nothing of the tilt.
            (innovation.x, innovation.y) = (0.0, 0.0);
        }
        *angles += self.gains.compass * innovation;
        *angles = normalized(*angles);
    }

    /// One gyro sample (calibrated rates, rad/s, FRD): one step of equation (2).
    pub fn gyro(&mut self, t_s: f64, z_gyro: DVec3) {
        let dt = match self.last_t_s {
            Some(t0) if t_s > t0 => (t_s - t0).min(MAX_STEP_S),
            Some(_) => 0.0,
            None => self.nominal_dt_s,
        };
        self.last_t_s = Some(t_s);
        if let Some(angles) = self.angles {
            // A_i x_i: the angles move by t A₁₂(x_i) times the rate state.
            let step = if angles.x.abs().max(angles.y.abs()) < EXACT_STEP_TILT_RAD {
                a12(angles.x, angles.y) * self.rates * dt
            } else {
                let q = Tcm2Angles::from_rph(angles).to_quat();
                let next = Tcm2Angles::from_quat(super::rotate_by_rate(q, self.rates, dt)).to_rph();
                DVec3::new(
                    wrap_pi(next.x - angles.x),
                    next.y - angles.y,
                    wrap_pi(next.z - angles.z),
                )
            };
            let next = normalized(angles + step);
            if self.tilt_lag_s > 0.0 {
                // The lagged tilt's offset from the angles decays and takes up their move.
                let keep = (-dt / self.tilt_lag_s).exp();
                let moved = DVec3::new(wrap_pi(next.x - angles.x), next.y - angles.y, 0.0);
                self.lag_offset = keep * (self.lag_offset - moved);
            }
            self.angles = Some(next);
            if let Some(obs) = self.pending.take() {
                // The paper's comparison term subtracts A_i [x_{i−L}; x_i]: the old
                // angles moved by the same step.
                self.correct(&obs, step);
            }
        }
        self.rates += self.gains.gyro * (z_gyro - self.rates);
        if let Some(a) = self.angles {
            self.history.push(t_s, (a, self.lag_offset));
        }
    }
}

/// Heading in [0, 2π), roll in (−π, π], pitch short of the singularity.
fn normalized(a: DVec3) -> DVec3 {
    DVec3::new(
        wrap_pi(a.x),
        a.y.clamp(-MAX_TILT_RAD, MAX_TILT_RAD),
        if (0.0..std::f64::consts::TAU).contains(&a.z) {
            a.z
        } else {
            a.z.rem_euclid(std::f64::consts::TAU)
        },
    )
}
