//! The registration-error bound (issue 15): how far from its label, 95 % of the time, a
//! landmark's true line of sight lies — from the error sources the system measures.
//!
//! Each source is a standard error of the drawn line of sight (per axis of the image,
//! radians), and independent sources add in quadrature. In the stabilized mode:
//!
//! - **the compass's disagreement** ([`Consistency`]): each compass word's heading
//!   (calibrated, its tilt leak taken out; a 9-axis IMU's field levelled by the
//!   estimate's tilt, as ours and VQF level it) against the fused estimate of the moment
//!   it describes, as an RMS over [`INNOVATION_TAU_S`], each word counted as far as the
//!   engine took it (a refused word is the compass-lost term's). The fused estimate
//!   follows the compass with the filter's time constant, so a share of what the compass
//!   gets wrong is the estimate's own error ([`innovation_share`], per engine). This is
//!   the term that follows the rig: a worse compass, the leak and lag that a moving head
//!   shows, a disturbance the engine takes, all raise it;
//! - **the compass map's constant**, which compass and estimate share and no innovation
//!   shows: what calibration measured of it (`[bound] map_residual_deg`, the standard
//!   error of the sightings' mean residual);
//! - **the latency**: its standard error (`[bound] latency_sigma_ms`) times the head's
//!   rate, for a late compass (TCM2 or NMEA words);
//! - **the gyros while the compass is lost**: the bias's standard error (`[bound]
//!   bias_sigma_dps`) times the time since the last compass word the engine trusted
//!   (weight ≥ [`TRUSTED_WEIGHT`]), and the scale's (`[bound] gyro_scale_sigma`) times
//!   the rotation measured since, summed in the earth's frame (a turn back undoes a
//!   turn out) — a disturbed or silent compass;
//! - **the prediction**: [`PREDICTION_PER_ACCEL`] × |α| × horizon²/2, the rate's change
//!   over the horizon;
//! - **a floor** ([`FLOOR_DEG`]);
//! - **the position**: the GPS filter's σ (HDOP × the fix quality's range error, grown
//!   while fixes are missing) over each landmark's range, and, where the caller gives
//!   it, the landmark's own `uncertainty_m` over its range ([`Bound::at`]; the labels
//!   and `eval` leave it out: `eval`'s truth uses the same landmark file).
//!
//! In the raw and calibrated modes, which show each compass word until the next: the
//! map's error (in raw, the map's correction at the word's heading, or without a map
//! the uncalibrated default), the compass's own error as its innovations show it (all
//! of it, every word's heading as it came: these modes show the compass), and the word's age (its latency and the time
//! since it came) times the gyros' rate.
//!
//! The bound is the radius that holds a two-dimensional normal error of that σ per axis
//! 95 % of the time: σ·√(−2 ln 0.05) = 2.448 σ. The innovation shares are the model's
//! free constants, chosen on the hard preset's seeds 0–9 and checked on seeds 10–19 and
//! on BROAD (README: "How far to trust each label").

use glam::DVec3;
use sightline_core::bound::{Bound, Source, Terms};

/// The compass noise through the filter, 1σ, degrees.
pub const FLOOR_DEG: f64 = 0.05;
/// The share of the angular acceleration's effect over the horizon that the predictor
/// misses.
pub const PREDICTION_PER_ACCEL: f64 = 1.0;
/// The time without a trusted compass word assumed before the first, s.
pub const MEMORY_S: f64 = 6.0;

/// How long the innovations' mean square averages over, s: long enough to hold many
/// head movements, short enough to follow a rig whose compass grows worse.
pub const INNOVATION_TAU_S: f64 = 30.0;
/// The headings kept for the innovations: one every this long, s…
const RING_STEP_S: f64 = 0.004;
/// … this many (2 s: past any compass's latency).
const RING_LEN: usize = 512;

/// The compass words' heading innovations against the stabilized estimate of their
/// moment, whatever the engine: how far the (calibrated, latency-compensated) compass
/// and the fused estimate disagree lately, twice over — as the engine took the words
/// (the stabilized mode's: the filter's own error is a share of it,
/// [`innovation_share`]; a rig whose compass is worse, a head that moves so that its leak
/// and lag show, a disturbance the engine takes, all raise it), and as the compass modes
/// show them (every word, as it came).
#[derive(Clone, Debug)]
pub struct Consistency {
    /// The stabilized estimate's roll, pitch and heading, at most [`RING_LEN`] of them.
    ring: super::history::History<DVec3>,
    /// When the newest went in, s.
    last_s: f64,
    /// The innovations' mean square as the engine took them, rad².
    taken_sq: f64,
    /// As the compass modes show them, rad².
    shown_sq: f64,
    last_word_s: f64,
}

impl Default for Consistency {
    fn default() -> Self {
        Self {
            ring: super::history::History::with_capacity(RING_LEN),
            last_s: f64::NAN,
            taken_sq: f64::NAN,
            shown_sq: f64::NAN,
            last_word_s: f64::NAN,
        }
    }
}

/// An exponential mean `mean` moved towards `x` by the share `a` (the first `x` as it is).
fn toward(mean: f64, x: f64, a: f64) -> f64 {
    if mean.is_finite() { mean + a * (x - mean) } else { x }
}

impl Consistency {
    /// Whether a heading at `t_s` is due in the ring (one every [`RING_STEP_S`]).
    #[must_use]
    pub fn due(&self, t_s: f64) -> bool {
        !(t_s - self.last_s < RING_STEP_S && t_s >= self.last_s)
    }

    /// The stabilized estimate's angles at `t_s`.
    pub fn record(&mut self, t_s: f64, angles: sightline_core::attitude::Tcm2Angles) {
        if t_s < self.last_s {
            self.ring.clear();
        }
        self.ring.push(t_s, angles.to_rph());
        self.last_s = t_s;
    }

    /// A compass word (calibrated, true heading) against the estimate of its moment.
    ///
    /// As the engine took it: its tilt's leak into its heading taken out as the engines
    /// take it out (with `levelled`, its field levelled by the estimate's tilt,
    /// [`super::CompassObs::heading_levelled`]: what an engine that levels a
    /// magnetometer itself compares), counted as far as the engine took it (`weight`, 0
    /// to 1): the estimate follows what it takes, and what it refuses is the bound's
    /// compass-lost term (the gyros' drift since the last trusted word), not an error
    /// the estimate shares; a refused word leaves that mean square as it was.
    ///
    /// As the compass modes show it: every word, its heading as it came.
    pub fn word(&mut self, obs: &super::CompassObs, weight: f64, levelled: bool) {
        let Some(est) = self.angles_at(obs.t_seen_s) else { return };
        let t_rx_s = obs.t_rx_s;
        let dt = if self.last_word_s.is_finite() {
            (t_rx_s - self.last_word_s).clamp(0.0, INNOVATION_TAU_S)
        } else {
            0.0
        };
        self.last_word_s = t_rx_s;
        let a = dt / INNOVATION_TAU_S;
        let shown = sightline_core::attitude::wrap_pi(obs.angles.heading_rad - est.heading_rad);
        if shown.is_finite() {
            self.shown_sq = toward(self.shown_sq, shown * shown, a);
        }
        let heading = if levelled { obs.heading_levelled(est) } else { None };
        let heading = heading.unwrap_or_else(|| obs.heading_unleaked(est));
        let e = sightline_core::attitude::wrap_pi(heading - est.heading_rad);
        if !e.is_finite() {
            return;
        }
        let w = if weight.is_finite() { weight.clamp(0.0, 1.0) } else { 0.0 };
        if w > 0.0 {
            self.taken_sq = toward(self.taken_sq, e * e, w * a);
        }
    }

    /// The innovations' RMS lately as the engine took them, radians (NaN before the
    /// first).
    #[must_use]
    pub fn rms_rad(&self) -> f64 {
        self.taken_sq.sqrt()
    }

    /// The innovations' RMS lately as the compass modes show them, radians (NaN before
    /// the first).
    #[must_use]
    pub fn shown_rms_rad(&self) -> f64 {
        self.shown_sq.sqrt()
    }

    fn angles_at(&self, t_s: f64) -> Option<sightline_core::attitude::Tcm2Angles> {
        use super::history::Lookup;
        let rph = match self.ring.at(t_s) {
            Lookup::Between(a, b, f) => super::lerp_rph(a, b, f),
            Lookup::Newest(a) => a,
            // Older than the ring: nothing to compare it with.
            Lookup::TooOld(_) | Lookup::Empty => return None,
        };
        Some(sightline_core::attitude::Tcm2Angles::from_rph(rph))
    }
}

/// What the bound needs from one estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uncertainty {
    /// The orientation's standard error at the estimate's time, per axis, radians: every
    /// source but the prediction.
    pub orientation_rad: f64,
    /// The angular acceleration, rad/s² (the prediction's share).
    pub accel_rps2: f64,
    /// The position's standard error, horizontal and vertical, m (`None`: no GPS
    /// position, so none from it).
    pub position_m: Option<(f64, f64)>,
    /// The largest source, for the HUD.
    pub dominant: Source,
}

impl Default for Uncertainty {
    fn default() -> Self {
        Self {
            orientation_rad: f64::INFINITY,
            accel_rps2: 0.0,
            position_m: None,
            dominant: Source::NoOrientation,
        }
    }
}

/// The share of the compass's heading innovations that is the stabilized estimate's own
/// error, per engine: the filter follows the compass with its own time constant, so
/// each engine keeps its own share of what the compass gets wrong. Chosen on the hard
/// preset's seeds 0–9 (README, the bound's table), checked on seeds 10–19 and BROAD.
#[must_use]
pub fn innovation_share(filter: super::FilterKind) -> f64 {
    match filter {
        super::FilterKind::Robust => 0.6,
        super::FilterKind::Paper => 0.7,
        super::FilterKind::Vqf | super::FilterKind::Device => 1.0,
    }
}

/// The innovation assumed before the compass has been compared with the estimate, rad.
pub const UNKNOWN_INNOVATION_RAD: f64 = 0.05;

/// A compass word the engine weighs at least this much is one it trusted: the bias it
/// carries is checked again.
pub const TRUSTED_WEIGHT: f64 = 0.5;

/// The orientation's standard error in the stabilized mode at an estimate's time.
/// `innovation_rad` is the compass's heading innovations' RMS lately
/// ([`Consistency`]), `rate` the body rate (rad/s), `untrusted_s` the time since the
/// last compass word the engine trusted and `turned_rad` the rotation the gyros measured
/// since (summed in the earth's frame); `late` whether the compass is a late one (TCM2
/// or NMEA words, compared at their latency; not a 9-axis IMU's own magnetometer).
#[must_use]
pub fn stabilized(
    inputs: &sightline_core::profile::BoundInputs,
    filter: super::FilterKind,
    innovation_rad: f64,
    rate: DVec3,
    untrusted_s: f64,
    turned_rad: f64,
    late: bool,
) -> (f64, Source) {
    let w = if late { rate.length() } else { 0.0 };
    let lost = if untrusted_s.is_finite() { untrusted_s.max(0.0) } else { MEMORY_S };
    let innovation =
        if innovation_rad.is_finite() { innovation_rad } else { UNKNOWN_INNOVATION_RAD };
    Terms::default()
        .with(Source::CompassMap, inputs.map_residual_deg.to_radians())
        .with(Source::CompassMap, FLOOR_DEG.to_radians())
        .with(Source::Motion, innovation_share(filter) * innovation)
        .with(Source::Latency, inputs.latency_sigma_ms / 1000.0 * w)
        .with(
            Source::CompassLost,
            (inputs.bias_sigma_dps.to_radians() * lost).hypot(inputs.gyro_scale_sigma * turned_rad),
        )
        .total()
}

/// The orientation's standard error in the raw and calibrated modes: the map's (in raw,
/// its correction at the heading), the compass's own as its innovations show it
/// (`innovation_rad`, NaN: not known yet), and the word's age times the rate.
#[must_use]
pub fn compass_only(map_deg: f64, innovation_rad: f64, age_s: f64, rate_rps: f64) -> (f64, Source) {
    let compass = if innovation_rad.is_finite() { innovation_rad } else { UNKNOWN_INNOVATION_RAD };
    Terms::default()
        .with(Source::CompassMap, map_deg.to_radians())
        .with(Source::Motion, compass)
        .with(Source::Latency, age_s.max(0.0) * rate_rps)
        .total()
}

impl Uncertainty {
    /// The bound `horizon_s` ahead of the estimate this is the uncertainty of.
    #[must_use]
    pub fn bound(&self, horizon_s: f64) -> Bound {
        let h = horizon_s.abs().min(super::predict::MAX_HORIZON_S * 4.0);
        let prediction = PREDICTION_PER_ACCEL * self.accel_rps2 * 0.5 * h * h;
        let (orientation_rad, dominant) = Terms::default()
            .with(self.dominant, self.orientation_rad)
            .with(Source::Prediction, prediction)
            .total();
        Bound { orientation_rad, position_m: self.position_m, dominant }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::bound::K95;

    #[test]
    fn the_95_percent_radius_of_a_circular_normal_is_its_k95_sigma() {
        // P(r ≤ kσ) = 1 − exp(−k²/2) for a circular two-dimensional normal.
        assert!((1.0 - (-K95 * K95 / 2.0).exp() - 0.95).abs() < 1e-12);
    }

    #[test]
    fn terms_add_in_quadrature_and_name_the_largest() {
        let (s, src) =
            Terms::default().with(Source::CompassMap, 3.0).with(Source::Latency, 4.0).total();
        assert!((s - 5.0).abs() < 1e-12);
        assert_eq!(src, Source::Latency);
        let (s, _) = Terms::default().with(Source::Motion, f64::NAN).total();
        assert!(s.is_infinite(), "a term not known is not small");
    }

    fn obs(t_rx_s: f64, t_seen_s: f64, heading_deg: f64) -> super::super::CompassObs {
        super::super::CompassObs {
            t_rx_s,
            t_seen_s,
            angles: sightline_core::attitude::Tcm2Angles {
                heading_rad: heading_deg.to_radians(),
                pitch_rad: 0.0,
                roll_rad: 0.0,
            },
            field_ut: None,
            tilt: true,
            tilt_coupling: 0.0,
            magnetic_rad: heading_deg.to_radians(),
            engine_weight: None,
        }
    }

    #[test]
    fn innovations_compare_each_word_with_the_estimate_of_its_moment() {
        let mut c = Consistency::default();
        // The estimate turns at 10°/s; a compass 0.5° ahead of it, 92 ms late.
        for k in 0..2000 {
            let t = f64::from(k) * 0.001;
            if c.due(t) {
                let a = sightline_core::attitude::Tcm2Angles {
                    heading_rad: (10.0 * t).to_radians(),
                    pitch_rad: 0.0,
                    roll_rad: 0.0,
                };
                c.record(t, a);
            }
        }
        for k in 0..16 {
            let seen = 1.0 + f64::from(k) / 16.0;
            c.word(&obs(seen + 0.092, seen, 10.0 * seen + 0.5), 1.0, false);
        }
        // Compared at its moment, not at its receipt (0.92° further on).
        assert!((c.rms_rad().to_degrees() - 0.5).abs() < 0.01, "{}", c.rms_rad().to_degrees());
        // A word older than the ring says nothing.
        let before = c.rms_rad();
        c.word(&obs(0.1, -5.0, 50.0), 1.0, false);
        assert_eq!(c.rms_rad().to_bits(), before.to_bits());
    }

    #[test]
    fn a_field_levelled_by_the_estimates_tilt_gives_the_heading_an_accelerometer_misses() {
        use sightline_core::attitude::Tcm2Angles;
        // Heading 30°, pitch 10°, roll −5°; a field of 45 µT dipping 68° (Berlin's, BROAD's
        // site) to magnetic north, here true north.
        let truth = Tcm2Angles {
            heading_rad: 30f64.to_radians(),
            pitch_rad: 10f64.to_radians(),
            roll_rad: -5f64.to_radians(),
        };
        let dip = 68f64.to_radians();
        let field_ned = 45.0 * DVec3::new(dip.cos(), 0.0, dip.sin());
        let field = truth.to_quat().inverse() * field_ned;
        // An accelerometer 4° off in roll (a swing): its levelled heading turns by about
        // tan(dip) times that.
        let own = Tcm2Angles { heading_rad: 0.0, roll_rad: -1f64.to_radians(), ..truth };
        let m = own.to_quat() * field;
        let measured = Tcm2Angles { heading_rad: (-m.y).atan2(m.x), ..own };
        let word = super::super::CompassObs {
            angles: measured,
            field_ut: Some(field),
            magnetic_rad: measured.heading_rad,
            ..obs(1.0, 1.0, 0.0)
        };
        let off = sightline_core::attitude::wrap_pi(measured.heading_rad - truth.heading_rad)
            .to_degrees();
        assert!(off.abs() > 3.0, "the accelerometer's heading is off {off}°");
        let levelled = word.heading_levelled(truth).expect("a field");
        assert!((levelled - truth.heading_rad).abs() < 1e-9, "{}", levelled.to_degrees());
        assert!(
            super::super::CompassObs { field_ut: None, ..word }.heading_levelled(truth).is_none()
        );
    }

    #[test]
    fn words_count_as_far_as_the_engine_took_them() {
        let still = sightline_core::attitude::Tcm2Angles {
            heading_rad: 0.0,
            pitch_rad: 0.0,
            roll_rad: 0.0,
        };
        let fill = |c: &mut Consistency| {
            for k in 0..2000 {
                let t = f64::from(k) * 0.001;
                if c.due(t) {
                    c.record(t, still);
                }
            }
        };
        let (mut taken, mut refused, mut half) =
            (Consistency::default(), Consistency::default(), Consistency::default());
        for c in [&mut taken, &mut refused, &mut half] {
            fill(c);
            // 0.5° of disagreement at 16 Hz, taken in full…
            for k in 0..16 {
                let seen = 1.0 + f64::from(k) / 16.0;
                c.word(&obs(seen, seen, 0.5), 1.0, false);
            }
        }
        // … then a second of a 20° disturbance: taken, refused, or at half weight.
        for (c, w) in [(&mut taken, 1.0), (&mut refused, 0.0), (&mut half, 0.5)] {
            for k in 0..16 {
                let seen = 2.0 + f64::from(k) / 16.0;
                c.word(&obs(seen, seen, 20.0), w, false);
            }
        }
        let rms = |c: &Consistency| c.rms_rad().to_degrees();
        // One second of 16 words into a 30 s mean square: 20² · (1 − e^(−1/30)) ≈ 13 deg².
        assert!(rms(&taken) > 3.0, "{}", rms(&taken));
        assert!((rms(&refused) - 0.5).abs() < 1e-9, "a refused word leaves it: {}", rms(&refused));
        // The compass modes show every word, refused or not.
        for c in [&taken, &refused, &half] {
            assert!((c.shown_rms_rad() - taken.rms_rad()).abs() < 1e-12, "{}", c.shown_rms_rad());
        }
        assert!(rms(&half) > 1.5 && rms(&half) < rms(&taken), "{}", rms(&half));
        // A weight that is not a number counts as none.
        let before = refused.rms_rad();
        refused.word(&obs(3.5, 3.5, 40.0), f64::NAN, false);
        assert_eq!(refused.rms_rad().to_bits(), before.to_bits());
    }

    /// Our filter's stabilized σ and its largest source, with 0.3° of innovations and a
    /// still head, `untrusted_s` and `turned_rad` since the last trusted compass word;
    /// the map's residual 0.1°, the latency's σ 1 ms.
    fn lost_for(bias_dps: f64, scale: f64, untrusted_s: f64, turned_rad: f64) -> (f64, Source) {
        let inputs = sightline_core::profile::BoundInputs {
            map_residual_deg: 0.1,
            latency_sigma_ms: 1.0,
            bias_sigma_dps: bias_dps,
            gyro_scale_sigma: scale,
        };
        let filter = super::super::FilterKind::Robust;
        let innovation = 0.3f64.to_radians();
        stabilized(&inputs, filter, innovation, DVec3::ZERO, untrusted_s, turned_rad, true)
    }

    #[test]
    fn the_stabilized_bound_grows_while_the_compass_is_lost() {
        let at = |untrusted_s: f64| {
            let (s, src) = lost_for(0.02, 0.0, untrusted_s, 0.0);
            (
                Uncertainty { orientation_rad: s, dominant: src, ..Uncertainty::default() }
                    .bound(0.0),
                src,
            )
        };
        let (now, _) = at(0.06);
        let (later, src) = at(60.0);
        // 0.02 °/s for a minute: 1.2° of bias at 1σ, over the rest.
        assert_eq!(src, Source::CompassLost);
        assert!(later.orientation_deg() > 2.4 && now.orientation_deg() < 0.6, "{now:?} {later:?}");
    }

    #[test]
    fn the_stabilized_bound_grows_with_the_turn_since_the_compass_was_lost() {
        let at = |turned_rad: f64| {
            let (s, src) = lost_for(0.0, 0.005, 1.0, turned_rad);
            ((K95 * s).to_degrees(), src)
        };
        // Two whole turns one way at half a percent: 3.6° at 1σ, 8.8° at 95 %.
        let (two_turns, src) = at(4.0 * std::f64::consts::PI);
        assert!((two_turns - K95 * 3.6).abs() < 0.1, "{two_turns}");
        assert_eq!(src, Source::CompassLost);
        // None: the rest alone (0.1° map, 0.05° floor, 0.18° of innovation).
        let (none, src) = at(0.0);
        assert!(none < 0.6, "{none}");
        assert_eq!(src, Source::Motion);
    }

    #[test]
    fn the_position_counts_over_the_range_and_the_orientation_at_any() {
        let u = Uncertainty {
            orientation_rad: 0.1f64.to_radians(),
            accel_rps2: 0.0,
            position_m: Some((3.0, 4.5)),
            dominant: Source::CompassMap,
        };
        let b = u.bound(0.0);
        let far = b.at(1e9, None).0;
        assert!((far - b.orientation_deg()).abs() < 1e-9);
        let (near, src) = b.at(500.0, None);
        // (3² + 4.5²)/2 per axis → 3.82 m over 500 m: 0.44°, well over the 0.1°.
        assert_eq!(src, Source::Position);
        let expected = K95 * ((0.1f64.to_radians()).powi(2) + (3.824 / 500.0f64).powi(2)).sqrt();
        assert!((near - expected.to_degrees()).abs() < 0.01, "{near}");
        let with_own = b.at(500.0, Some(50.0)).0;
        assert!(with_own > 10.0 * near.min(1.0), "{with_own}");
    }
}
