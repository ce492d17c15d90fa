//! The simulated DGPS receiver: GGA and RMC once a fix period, its error a first-order
//! Gauss–Markov process; where asked, dropouts (no fix: GGA quality 0, RMC status V, no
//! position) and changes of fix quality (differential corrections lost and found: an
//! autonomous fix three times as far off).

use glam::DVec3;

use super::{RigParams, resolved};
use sightline_core::geo::LocalNed;
use sightline_core::rng::Rng;
use sightline_sensors::{FixQuality, nmea};

/// The simulated receiver's date (its time of day starts at `utc_start_s`).
pub(super) const DATE: nmea::Date = nmea::Date { year: 2026, month: 12, day: 13 };

/// How much farther off an autonomous fix is than a differential one.
const AUTONOMOUS_ERROR_FACTOR: f64 = 3.0;
/// A receiver's Doppler speed error, m/s per axis (datasheets: 0.05–0.1).
const DOPPLER_SIGMA_MPS: f64 = 0.05;
/// Knots per metre per second (1 kn = 1852 m/h).
const KNOTS_PER_MPS: f64 = 3600.0 / 1852.0;

/// The receiver's state.
#[derive(Clone, Debug)]
pub(super) struct Receiver {
    error_ned_m: DVec3,
    /// Its own generator for dropouts and quality changes, so that a rig without them
    /// draws exactly what it always did.
    events: Rng,
    dropout_until_s: f64,
    autonomous: bool,
    /// The speed's noise, its own generator as well.
    doppler: Rng,
}

impl Receiver {
    pub(super) fn new(seed: u64) -> Self {
        Self {
            error_ned_m: DVec3::ZERO,
            events: Rng::new(seed ^ 0x0006_9500_D809),
            dropout_until_s: f64::NEG_INFINITY,
            autonomous: false,
            doppler: Rng::new(seed ^ 0x0000_D099_1E50_0000),
        }
    }

    /// The GGA and RMC at `t`, at their output resolution (0.0001′, 0.1 m).
    pub(super) fn sentences(
        &mut self,
        p: &RigParams,
        rng: &mut Rng,
        frame: &LocalNed,
        (eye_ned, velocity_ned): (DVec3, DVec3),
        t: f64,
    ) -> [nmea::Sentence; 2] {
        let period = 1.0 / p.gps_rate_hz;
        // A first-order Gauss–Markov error, horizontal and (×1.5) vertical.
        let phi = (-period / p.gps_error_tau_s).exp();
        let sigma = p.gps_error_m / 2f64.sqrt() * (1.0 - phi * phi).sqrt();
        self.error_ned_m = self.error_ned_m * phi
            + DVec3::new(rng.gauss(), rng.gauss(), 1.5 * rng.gauss()) * sigma;
        if p.gps_dropouts_per_min > 0.0
            && t >= self.dropout_until_s
            && self.events.uniform() < p.gps_dropouts_per_min * period / 60.0
        {
            self.dropout_until_s = t + p.gps_dropout_s * (0.5 + self.events.uniform());
        }
        if p.gps_quality_changes_per_min > 0.0
            && self.events.uniform() < p.gps_quality_changes_per_min * period / 60.0
        {
            self.autonomous = !self.autonomous;
        }
        let outage = p.gps_outage_s > 0.0
            && (p.gps_outage_at_s..p.gps_outage_at_s + p.gps_outage_s).contains(&t);
        let fix = t >= self.dropout_until_s && !outage;
        let factor = if self.autonomous { AUTONOMOUS_ERROR_FACTOR } else { 1.0 };
        let pos = frame.to_geodetic(eye_ned + self.error_ned_m * factor);
        // Speed and track over ground (Doppler: 0.05 m/s per axis), 0.01 kn and 0.1°.
        let (speed_knots, track_deg) = if velocity_ned.truncate().length() > 0.0 {
            let v = velocity_ned.truncate()
                + glam::DVec2::new(self.doppler.gauss(), self.doppler.gauss()) * DOPPLER_SIGMA_MPS;
            let track = v.y.atan2(v.x).to_degrees().rem_euclid(360.0);
            (resolved(v.length() * KNOTS_PER_MPS, 0.01), resolved(track, 0.1) % 360.0)
        } else {
            (0.0, 0.0)
        };
        let time_s = Some((p.utc_start_s + t).rem_euclid(86_400.0));
        let minutes = |deg: f64| fix.then(|| resolved(deg * 60.0, 1e-4) / 60.0);
        let (lat_deg, lon_deg) = (minutes(pos.lat_deg()), minutes(pos.lon_deg()));
        let (quality, code, mode) = match (fix, self.autonomous) {
            (false, _) => (FixQuality::None, 0, nmea::Mode::NoFix),
            (true, true) => (FixQuality::Gps, 1, nmea::Mode::Autonomous),
            (true, false) => (FixQuality::Dgps, 2, nmea::Mode::Differential),
        };
        let differential = fix && !self.autonomous;
        let sentence = |data| nmea::Sentence {
            talker: "GP".into(),
            checksum_present: true,
            data,
            warnings: Vec::new(),
        };
        [
            sentence(nmea::Data::Gga(nmea::Gga {
                time_s,
                lat_deg,
                lon_deg,
                quality_code: Some(code),
                quality: Some(quality),
                satellites: Some(if fix { 8 } else { 0 }),
                hdop: fix.then_some(if self.autonomous { 1.8 } else { 1.0 }),
                height_m: fix.then(|| resolved(pos.height_m, 0.1)),
                geoid_sep_m: fix.then_some(-35.0),
                dgps_age_s: differential.then_some(1.0),
                dgps_station: differential.then_some(1),
            })),
            sentence(nmea::Data::Rmc(nmea::Rmc {
                time_s,
                status: Some(if fix { nmea::Status::Valid } else { nmea::Status::Invalid }),
                lat_deg,
                lon_deg,
                speed_knots: fix.then_some(speed_knots),
                track_deg: fix.then_some(track_deg),
                date: Some(DATE),
                magvar_deg: Some(11.5),
                mode: Some(mode),
                nav_status: None,
            })),
        ]
    }
}
