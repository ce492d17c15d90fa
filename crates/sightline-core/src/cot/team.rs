//! Sightline as a TAK citizen: the links, the book of what others share, and our own
//! position-location information (self SA) going out.
//!
//! Self SA: a friendly ground unit (`a-f-G-U-C`) with our callsign, our position (its
//! height above the ellipsoid: ours plus the geoid's), and a `<sensor>` with the azimuth,
//! elevation and horizontal field of view of our line of sight — sent at
//! [`SA_INTERVAL_S`], and at once on a move of [`SA_MOVE_M`] or a turn of
//! [`SA_TURN_DEG`]; it goes stale after [`SA_STALE_S`].

use super::net::{CotLinks, Endpoint};
use super::{Book, CotEvent, Sensor, Shared};
use crate::geo::Geodetic;

/// Self SA's interval, s.
pub const SA_INTERVAL_S: f64 = 1.0;
/// A move that sends self SA at once, m.
pub const SA_MOVE_M: f64 = 5.0;
/// A turn that sends self SA at once, degrees.
pub const SA_TURN_DEG: f64 = 5.0;
/// How long our self SA holds, s (TAK greys a contact out after it).
pub const SA_STALE_S: f64 = 30.0;
/// Sent no more often than this, even while turning, s (a head turns 5° in 20 ms).
const SA_MIN_INTERVAL_S: f64 = 0.2;

/// Who we are on the network.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Identity {
    /// Our uid (stable for the session).
    pub uid: String,
    /// Our callsign.
    pub callsign: String,
}

impl Identity {
    /// `SIGHTLINE-<host>-<pid>` and the callsign given (else `Sightline-<pid>`).
    #[must_use]
    pub fn new(callsign: Option<&str>) -> Self {
        let host = std::fs::read_to_string("/etc/hostname")
            .ok()
            .map(|h| h.trim().to_owned())
            .filter(|h| !h.is_empty())
            .unwrap_or_else(|| "host".to_owned());
        let pid = std::process::id();
        Self {
            uid: format!("SIGHTLINE-{host}-{pid}"),
            callsign: callsign.map_or_else(|| format!("Sightline-{pid}"), str::to_owned),
        }
    }
}

/// Where we are and look, for self SA.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lookout {
    /// Our position (height above sea level).
    pub position: Geodetic,
    /// The line of sight's azimuth (true) and elevation, degrees.
    pub azimuth_deg: f64,
    /// See `azimuth_deg`.
    pub elevation_deg: f64,
    /// The display's horizontal field of view, degrees.
    pub hfov_deg: f64,
}

/// The links, the book, and self SA.
#[derive(Debug)]
pub struct Team {
    /// The links.
    pub links: CotLinks,
    /// What others share.
    pub book: Book,
    /// Who we are.
    pub me: Identity,
    last_sa: Option<(f64, Lookout)>,
}

impl Team {
    /// Open the links (see [`CotLinks::open`]).
    pub fn open(endpoints: &[Endpoint], me: Identity) -> Result<Self, String> {
        let links = CotLinks::open(endpoints, &me.uid)?;
        Ok(Self { links, book: Book::default(), me, last_sa: None })
    }

    /// Take what has arrived and forget what has faded, at `now_s` (Unix seconds).
    pub fn poll(&mut self, now_s: f64) {
        for r in self.links.drain() {
            self.book.take(r.event, now_s);
        }
        self.book.expire(now_s);
    }

    /// What others share, as landmarks (see [`Book::landmarks`]).
    pub fn shared(
        &self,
        now_s: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> Vec<Shared> {
        self.book.landmarks(now_s, ground, fallback_m)
    }

    /// Send self SA if it is due: a second since the last, or a move or turn since it.
    /// Whether it was sent.
    pub fn report(&mut self, now_s: f64, at: Lookout) -> bool {
        let due = match &self.last_sa {
            None => true,
            Some((t, last)) => {
                let dt = now_s - t;
                let moved = last.position.to_ecef().0.distance(at.position.to_ecef().0);
                let turned =
                    crate::attitude::wrap_pi((at.azimuth_deg - last.azimuth_deg).to_radians())
                        .abs()
                        .to_degrees()
                        .max((at.elevation_deg - last.elevation_deg).abs());
                dt >= SA_INTERVAL_S
                    || (dt >= SA_MIN_INTERVAL_S && (moved >= SA_MOVE_M || turned >= SA_TURN_DEG))
                    || dt < 0.0
            }
        };
        if due {
            self.links.send(&self.self_sa(now_s, &at));
            self.last_sa = Some((now_s, at));
        }
        due
    }

    /// Our self SA event at `now_s`.
    #[must_use]
    pub fn self_sa(&self, now_s: f64, at: &Lookout) -> CotEvent {
        let (lat, lon) = (at.position.lat_deg(), at.position.lon_deg());
        CotEvent {
            uid: self.me.uid.clone(),
            kind: "a-f-G-U-C".to_owned(),
            how: "m-g".to_owned(),
            time_s: now_s,
            start_s: now_s,
            stale_s: now_s + SA_STALE_S,
            lat_deg: lat,
            lon_deg: lon,
            hae_m: crate::geoid::ellipsoid_height_m(lat, lon, at.position.height_m),
            ce_m: None,
            le_m: None,
            callsign: Some(self.me.callsign.clone()),
            remarks: None,
            sensor: Some(Sensor {
                azimuth_deg: at.azimuth_deg.rem_euclid(360.0),
                fov_deg: at.hfov_deg,
                elevation_deg: Some(at.elevation_deg),
                range_m: None,
            }),
            links: Vec::new(),
        }
    }
}
