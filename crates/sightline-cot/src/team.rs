//! Sightline as a TAK citizen: the links, the book of what others share, and our own
//! position-location information (self SA) going out.
//!
//! Self SA: a friendly ground unit (`a-f-G-U-C`) with our callsign, our position (its
//! height above the ellipsoid: ours plus the geoid's), and a `<sensor>` with the azimuth,
//! elevation and horizontal field of view of our line of sight — sent at
//! [`SA_INTERVAL_S`], and at once on a move of [`SA_MOVE_M`] or a turn of
//! [`SA_TURN_DEG`]; it goes stale after [`SA_STALE_S`].

use std::collections::HashMap;

use glam::DVec3;

use super::book::{SharedFix, TRIANGULATED_PREFIX};
use super::net::{CotLinks, Endpoint};
use super::tls::TlsClient;
use super::{BearingLine, Book, CotEvent, Link, Sensor, Shared};
use sightline_core::geo::{Geodetic, LocalNed};

/// Our marks' standard error where the tracker gives none, degrees: the registration
/// error the README measures (typical under 1°). The viewer's marks carry the tracker's
/// own ([`Team::mark_sigma_deg`], from the registration bound).
pub const MARK_SIGMA_DEG: f64 = 1.0;
/// Other members' bearing lines' standard error where they do not say, degrees (a
/// phone's compass).
pub const FOREIGN_SIGMA_DEG: f64 = 2.0;
/// How long a mark's bearing line is drawn without a range, m.
pub const MARK_LINE_M: f64 = 10_000.0;
/// How far a mark's line of sight is followed to the terrain, m.
const MARK_MARCH_M: f64 = 30_000.0;
/// The farthest range a spot mark is put at, m: past any line of sight over the earth
/// (from 9 km up the horizon is 340 km away, and a peak as high beyond it shows 680 km
/// off).
pub const MAX_MARK_RANGE_M: f64 = 1_000_000.0;

/// Whether `range_m` is one a spot mark may be put at: in (0, [`MAX_MARK_RANGE_M`]].
#[must_use]
pub fn is_mark_range(range_m: f64) -> bool {
    range_m > 0.0 && range_m <= MAX_MARK_RANGE_M
}
/// Marks and triangulated points hold this long, s.
const MARK_STALE_S: f64 = 600.0;
/// Our marks go out again this often while fresh, s: a datagram can be lost, and a
/// member who joins later hears them too (a TAK server keeps them; multicast does not).
pub const MARK_RESEND_S: f64 = 5.0;
/// A triangulated point we publish goes out again this often, s.
const FIX_INTERVAL_S: f64 = 5.0;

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
    /// The refraction coefficient the view draws with: a mark's line of sight is the
    /// apparent one, bent down to the geometric by k·θ/2 at each range (see
    /// [`Self::mark`]).
    pub refraction_k: f64,
    /// Our marks' standard error, degrees (1σ per axis: the tracker's registration bound
    /// over 2.448, where the viewer sets it; else [`MARK_SIGMA_DEG`]).
    pub mark_sigma_deg: f64,
    last_sa: Option<(f64, Lookout)>,
    marks: u32,
    /// Our marks not stale yet, with when each last went out.
    sent_marks: Vec<(f64, CotEvent)>,
    published: HashMap<String, f64>,
    /// When the crossings were last worked out for publishing (every pair of lines is
    /// triangulated: not every frame).
    fixes_checked_s: f64,
}

impl Team {
    /// Open the links (see [`CotLinks::open`]).
    pub fn open(
        endpoints: &[Endpoint],
        tls: Option<&TlsClient>,
        me: Identity,
    ) -> Result<Self, String> {
        let links = CotLinks::open(endpoints, tls, &me.uid)?;
        Ok(Self {
            links,
            book: Book::default(),
            me,
            refraction_k: sightline_core::geo::STANDARD_REFRACTION_K,
            mark_sigma_deg: MARK_SIGMA_DEG,
            last_sa: None,
            marks: 0,
            sent_marks: Vec::new(),
            published: HashMap::new(),
            fixes_checked_s: f64::NEG_INFINITY,
        })
    }

    /// Take what has arrived and forget what has faded, at `now_s` (Unix seconds).
    pub fn poll(&mut self, now_s: f64) {
        let heard: Vec<CotEvent> = self.links.drain().map(|r| r.event).collect();
        for event in heard {
            self.hear(event, now_s);
        }
        self.book.expire(now_s);
    }

    /// An event heard from the team. One with the uid of a mark of ours is ours looped
    /// back (multicast) or someone else's under our name: the book keeps ours as we sent
    /// it.
    pub fn hear(&mut self, event: CotEvent, now_s: f64) {
        if self.sent_marks.iter().any(|(_, e)| e.uid == event.uid) {
            return;
        }
        self.book.take(event, now_s);
    }

    /// What the team shares, as landmarks: points and members (see [`Book::landmarks`])
    /// and where bearing lines cross (see [`Book::fixes`]; a triangulated point another
    /// Sightline published is ours too, and shown once).
    pub fn shared(
        &self,
        now_s: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> Vec<Shared> {
        let fixes = self.fixes(now_s, &ground, fallback_m);
        let mut out = self.book.landmarks(now_s, &ground, fallback_m);
        out.retain(|s| {
            let published = s.landmark.id.strip_prefix(super::book::COT_PREFIX);
            !fixes.iter().any(|f| Some(f.shared.landmark.id.as_str()) == published)
        });
        out.extend(fixes.into_iter().map(|f| f.shared));
        out
    }

    /// Where the team's bearing lines cross ([`Book::fixes`], foreign lines at
    /// [`FOREIGN_SIGMA_DEG`]).
    pub fn fixes(
        &self,
        now_s: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> Vec<SharedFix> {
        self.book.fixes(now_s, FOREIGN_SIGMA_DEG, ground, fallback_m)
    }

    /// Mark what the line of sight `at` is on: where it meets the ground (`ground`, a DEM)
    /// or at `range_m`, a spot marker (`b-m-p-s-m`) there; else a bearing line (`u-rb-a`)
    /// from us along it, which a second member's line to the same thing triangulates.
    /// Sent, and kept in our own book. The event.
    pub fn mark(
        &mut self,
        now_s: f64,
        at: &Lookout,
        ground: impl Fn(f64, f64) -> Option<f64>,
        range_m: Option<f64>,
    ) -> CotEvent {
        self.marks += 1;
        let n = self.marks;
        let (az, el) = (at.azimuth_deg.to_radians(), at.elevation_deg.to_radians());
        let frame = LocalNed::new(at.position);
        // What is seen along the line of sight at range r lies below it by the
        // refraction lift there, k·θ/2 (θ = r/R, the central angle): the marked point is
        // seen exactly where the crosshair was.
        let k = self.refraction_k;
        let along = |r: f64| {
            let e = el - 0.5 * k * r / sightline_core::geo::EARTH_MEAN_RADIUS_M;
            frame.to_geodetic(r * DVec3::new(e.cos() * az.cos(), e.cos() * az.sin(), -e.sin()))
        };
        let hit = range_m.filter(|r| is_mark_range(*r)).or_else(|| {
            // Follow the line of sight out until it passes below the ground.
            (1..=(MARK_MARCH_M / 30.0) as u32).map(|k| 30.0 * f64::from(k)).find(|&r| {
                let p = along(r);
                ground(p.lat_deg(), p.lon_deg()).is_some_and(|g| p.height_m <= g)
            })
        });
        let author =
            Link { uid: self.me.uid.clone(), relation: "p-p".into(), kind: "a-f-G-U-C".into() };
        let (point, kind, bearing) = match hit {
            Some(r) => (along(r), "b-m-p-s-m", None),
            None => (
                at.position,
                "u-rb-a",
                Some(BearingLine {
                    bearing_deg: at.azimuth_deg.rem_euclid(360.0),
                    inclination_deg: at.elevation_deg,
                    range_m: MARK_LINE_M,
                    sigma_deg: Some(self.mark_sigma_deg),
                }),
            ),
        };
        let uid = format!("{}-mark-{n}", self.me.uid);
        let event = CotEvent {
            callsign: Some(format!("{} mark {n}", self.me.callsign)),
            links: vec![author],
            bearing,
            ..CotEvent::new(uid, kind, "h-e", now_s, MARK_STALE_S, &point)
        };
        self.links.send(&event);
        self.book.take(event.clone(), now_s);
        self.sent_marks.push((now_s, event.clone()));
        event
    }

    /// Publish the triangulated points whose first line (by uid) is ours (so that one
    /// member publishes each), every [`FIX_INTERVAL_S`]: spot markers `triangulated:<uid>` with
    /// `ce` the ellipse's 1σ along its major axis and the ellipse in the remarks. How
    /// many went out.
    pub fn publish_fixes(
        &mut self,
        now_s: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> usize {
        // Each crossing goes out every FIX_INTERVAL_S: looking once a second is enough.
        if (0.0..1.0).contains(&(now_s - self.fixes_checked_s)) {
            return 0;
        }
        self.fixes_checked_s = now_s;
        // What went out longer ago than the interval is due again, as if never sent: kept
        // no longer (crossings come and go; the map held every one for ever).
        self.published.retain(|_, t| (0.0..FIX_INTERVAL_S).contains(&(now_s - *t)));
        let mut sent = 0;
        for f in self.fixes(now_s, ground, fallback_m) {
            // Ours where its first line is one of the marks we sent (a line whose author
            // link merely names us, which anyone can write, is not).
            let ours = f.lines.first().is_some_and(|(uid, author)| {
                *author == self.me.uid && self.sent_marks.iter().any(|(_, e)| e.uid == *uid)
            });
            let id = &f.shared.landmark.id;
            let due = self.published.get(id).is_none_or(|t| now_s - t >= FIX_INTERVAL_S);
            if !(ours && due) {
                continue;
            }
            let fixed = CotEvent::new(
                id.clone(),
                "b-m-p-s-m",
                "h-g-i-g-o",
                now_s,
                MARK_STALE_S,
                &f.fix.position,
            );
            let event = CotEvent {
                ce_m: Some(f.fix.semi_major_m / super::triangulate::CHI2_2DOF_95.sqrt()),
                le_m: Some(f.fix.height_95_m / 1.96),
                callsign: Some(f.shared.landmark.name.clone()),
                remarks: Some(format!(
                    "triangulated by Sightline from {} lines: 95 % ellipse {:.0} x {:.0} m, major axis {:.0} deg; height +-{:.0} m",
                    f.lines.len(),
                    f.fix.semi_major_m,
                    f.fix.semi_minor_m,
                    f.fix.major_azimuth_rad.to_degrees(),
                    f.fix.height_95_m
                )),
                sensor: None,
                links: f
                    .lines
                    .iter()
                    .map(|(uid, _)| Link {
                        uid: uid.clone(),
                        relation: "p-s".into(),
                        kind: "u-rb-a".into(),
                    })
                    .collect(),
                ..fixed
            };
            debug_assert!(id.starts_with(TRIANGULATED_PREFIX));
            self.links.send(&event);
            self.published.insert(id.clone(), now_s);
            sent += 1;
        }
        sent
    }

    /// Send self SA if it is due (a second since the last, or a move or turn since it),
    /// and our marks due again ([`MARK_RESEND_S`]). Whether self SA was sent.
    pub fn report(&mut self, now_s: f64, at: Lookout) -> bool {
        let due = match &self.last_sa {
            None => true,
            Some((t, last)) => {
                let dt = now_s - t;
                let moved = last.position.to_ecef().0.distance(at.position.to_ecef().0);
                let turned = sightline_core::attitude::wrap_pi(
                    (at.azimuth_deg - last.azimuth_deg).to_radians(),
                )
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
        self.sent_marks.retain(|(_, e)| now_s < e.stale_s);
        for (sent_s, e) in &mut self.sent_marks {
            if now_s - *sent_s >= MARK_RESEND_S || now_s < *sent_s {
                self.links.send(e);
                *sent_s = now_s;
            }
        }
        due
    }

    /// Our self SA event at `now_s`.
    #[must_use]
    pub fn self_sa(&self, now_s: f64, at: &Lookout) -> CotEvent {
        CotEvent {
            callsign: Some(self.me.callsign.clone()),
            remarks: None,
            sensor: Some(Sensor {
                azimuth_deg: at.azimuth_deg.rem_euclid(360.0),
                fov_deg: at.hfov_deg,
                elevation_deg: Some(at.elevation_deg),
                range_m: None,
            }),
            ..CotEvent::new(
                self.me.uid.clone(),
                "a-f-G-U-C",
                "m-g",
                now_s,
                SA_STALE_S,
                &at.position,
            )
        }
    }
}
