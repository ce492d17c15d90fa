//! What the team has shared: the latest event of each uid, as landmarks for the view.
//!
//! A received point or member is the landmark `cot:<uid>` (its label's `source`), named by
//! its callsign (else its uid), at the height its `hae` gives less the geoid's (ours are
//! above sea level), or — where TAK says the height is not known — on the ground a DEM
//! gives, else at the viewer's own ground height, marked approximate. It moves when its
//! next event moves it; from its `stale` time it fades over [`FADE_S`], then it is gone.

use std::collections::HashMap;

use super::CotEvent;
use super::triangulate::{CHI2_2DOF_95, Fix, Sighting, triangulate};
use sightline_core::geo::Geodetic;
use sightline_core::landmarks::{Landmark, LandmarkClass};

/// How long a stale event stays in view, fading, s.
pub const FADE_S: f64 = 60.0;
/// Most events kept (the least recently heard forgotten beyond): a flood of uids cannot
/// grow without bound.
pub const MAX_ENTRIES: usize = 2000;

/// Slots wrap below 2³¹.
const SLOT_MASK: u32 = (1 << 31) - 1;

/// The id prefix of landmarks from CoT.
pub const COT_PREFIX: &str = "cot:";

#[derive(Clone, Debug)]
struct Entry {
    event: CotEvent,
    heard_s: f64,
    slot: u32,
}

/// The latest event of each uid.
#[derive(Clone, Debug, Default)]
pub struct Book {
    entries: HashMap<String, Entry>,
    /// Bumped whenever what [`Self::landmarks`] gives may have changed.
    pub version: u64,
    next_slot: u32,
}

/// One shared landmark and how faded it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Shared {
    /// The landmark (`cot:<uid>`).
    pub landmark: Landmark,
    /// 1 while fresh, falling to 0 over [`FADE_S`] once stale.
    pub fade: f32,
    /// The CoT type.
    pub kind: String,
    /// Its uid's number in this book (below 2³¹), the same from its first event to its
    /// last: the layout remembers its label by it.
    pub slot: u32,
}

impl Book {
    /// Take `event` (heard at `now_s`, Unix seconds): kept if it is newer than what the
    /// book has for its uid. Events stale on arrival are kept too (they fade).
    pub fn take(&mut self, event: CotEvent, now_s: f64) {
        if let Some(e) = self.entries.get(&event.uid)
            && e.event.time_s > event.time_s
        {
            return;
        }
        if self.entries.len() >= MAX_ENTRIES
            && !self.entries.contains_key(&event.uid)
            && let Some(oldest) = self
                .entries
                .iter()
                .min_by(|a, b| a.1.heard_s.total_cmp(&b.1.heard_s))
                .map(|e| e.0.clone())
        {
            self.entries.remove(&oldest);
        }
        let slot = if let Some(e) = self.entries.get(&event.uid) {
            e.slot
        } else {
            let s = self.next_slot;
            self.next_slot = (s + 1) & SLOT_MASK;
            s
        };
        self.entries.insert(event.uid.clone(), Entry { event, heard_s: now_s, slot });
        self.version += 1;
    }

    /// Forget what has faded out by `now_s`; whether anything went.
    pub fn expire(&mut self, now_s: f64) -> bool {
        let before = self.entries.len();
        self.entries.retain(|_, e| now_s < e.event.stale_s + FADE_S);
        let gone = self.entries.len() < before;
        if gone {
            self.version += 1;
        }
        gone
    }

    /// How many events the book holds.
    #[must_use]
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether it holds none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The latest event of `uid`.
    #[must_use]
    pub fn get(&self, uid: &str) -> Option<&CotEvent> {
        self.entries.get(uid).map(|e| &e.event)
    }

    /// Every event, in no particular order.
    pub fn events(&self) -> impl Iterator<Item = &CotEvent> {
        self.entries.values().map(|e| &e.event)
    }

    /// Every point and member as a landmark at `now_s`, sorted by uid. `ground(lat, lon)`
    /// is the ground's height above sea level there (a DEM), `fallback_m` the height for
    /// a point with neither a known `hae` nor ground.
    pub fn landmarks(
        &self,
        now_s: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> Vec<Shared> {
        let mut out: Vec<Shared> = self
            .entries
            .values()
            // A bearing line is a line from its member, not a point: it is labelled
            // where lines cross ([`Self::fixes`]).
            .filter(|e| now_s < e.event.stale_s + FADE_S && e.event.bearing.is_none())
            .map(|e| {
                let ev = &e.event;
                let sea = ev.hae_m.and_then(|h| {
                    sightline_core::geoid::sea_level_height_m(ev.lat_deg, ev.lon_deg, h)
                });
                let (height_m, approximate) = match (sea, ground(ev.lat_deg, ev.lon_deg)) {
                    (Some(h), _) => (h, false),
                    (None, Some(g)) => (g, false),
                    (None, None) => (fallback_m, true),
                };
                let mut l = Landmark::imported(
                    format!("{COT_PREFIX}{}", ev.uid),
                    ev.callsign.clone().unwrap_or_else(|| ev.uid.clone()),
                    class_of(&ev.kind),
                    Geodetic::from_degrees(ev.lat_deg, ev.lon_deg, height_m),
                );
                l.approximate = approximate;
                l.uncertainty_m = ev.ce_m;
                l.description.clone_from(&ev.remarks);
                let fade = if now_s < ev.stale_s {
                    1.0
                } else {
                    (1.0 - (now_s - ev.stale_s) / FADE_S).clamp(0.0, 1.0) as f32
                };
                Shared { landmark: l, fade, kind: ev.kind.clone(), slot: e.slot }
            })
            .collect();
        out.sort_by(|a, b| a.landmark.id.cmp(&b.landmark.id));
        out
    }
}

/// A point where members' bearing lines cross.
#[derive(Clone, Debug, PartialEq)]
pub struct SharedFix {
    /// The point as a landmark (`triangulated:<uid>`, `uid` its lines' first by uid),
    /// named by that line's callsign and the ellipse's semi-major axis.
    pub shared: Shared,
    /// The fix.
    pub fix: Fix,
    /// The lines' uids, in order, and their authors.
    pub lines: Vec<(String, String)>,
}

/// The id prefix of triangulated points.
pub const TRIANGULATED_PREFIX: &str = "triangulated:";

/// Bearing lines considered at once (the most recent).
const MAX_LINES: usize = 64;

/// A line is taken to see the same thing as a fix when the fix lies within this many of
/// its standard errors of it ...
pub const SAME_THING_SIGMAS: f64 = 3.0;
/// ... and no farther from its member than this many times the line's drawn length.
pub const REACH: f64 = 1.5;

impl Book {
    /// Where members' bearing lines (`u-rb-a`, not stale) cross: lines from different
    /// authors (a line's `p-p` link, else its uid) are taken to see the same thing when
    /// their crossing lies ahead of each, within [`REACH`] times its drawn length, and
    /// within [`SAME_THING_SIGMAS`] standard errors of each (two lines always cross in
    /// plan: for a pair it is their inclinations and lengths that must agree) — the
    /// most consistent pair first, then every other author's line that agrees with it —
    /// and each line joins one crossing at most. A line's σ is its own
    /// (`<__sightline sigma_deg>`), else `default_sigma_deg`; its origin's height its
    /// `hae` less the geoid, else `ground`, else `fallback_m`.
    pub fn fixes(
        &self,
        now_s: f64,
        default_sigma_deg: f64,
        ground: impl Fn(f64, f64) -> Option<f64>,
        fallback_m: f64,
    ) -> Vec<SharedFix> {
        struct Line<'a> {
            entry: &'a Entry,
            author: &'a str,
            sight: Sighting,
            drawn_m: f64,
        }
        let mut lines: Vec<Line<'_>> = self
            .entries
            .values()
            .filter(|e| !e.event.is_stale(now_s))
            .filter_map(|e| {
                let b = e.event.bearing?;
                let ev = &e.event;
                let height = ev
                    .hae_m
                    .and_then(|h| {
                        sightline_core::geoid::sea_level_height_m(ev.lat_deg, ev.lon_deg, h)
                    })
                    .or_else(|| ground(ev.lat_deg, ev.lon_deg))
                    .unwrap_or(fallback_m);
                let sigma = b.sigma_deg.unwrap_or(default_sigma_deg).to_radians();
                let author = ev
                    .links
                    .iter()
                    .find(|l| l.relation == "p-p")
                    .map_or(ev.uid.as_str(), |l| l.uid.as_str());
                Some(Line {
                    entry: e,
                    drawn_m: b.range_m,
                    author,
                    sight: Sighting {
                        from: Geodetic::from_degrees(ev.lat_deg, ev.lon_deg, height),
                        azimuth_rad: b.bearing_deg.to_radians(),
                        elevation_rad: b.inclination_deg.to_radians(),
                        sigma_azimuth_rad: sigma,
                        sigma_elevation_rad: sigma,
                    },
                })
            })
            .collect();
        lines.sort_by(|a, b| b.entry.event.time_s.total_cmp(&a.entry.event.time_s));
        lines.truncate(MAX_LINES);
        lines.sort_by(|a, b| {
            a.entry
                .event
                .time_s
                .total_cmp(&b.entry.event.time_s)
                .then(a.entry.event.uid.cmp(&b.entry.event.uid))
        });
        // How far, in its σ, the worst of `group`'s lines misses their crossing.
        let consistent = |group: &[usize]| -> Option<(Fix, f64)> {
            let sights: Vec<Sighting> = group.iter().map(|&k| lines[k].sight).collect();
            let fix = triangulate(&sights).ok()?;
            // Ahead of each within half as far again as its member drew it.
            let reach = group.iter().zip(&sights).all(|(&k, s)| {
                let d = s.from.to_ecef().0.distance(fix.position.to_ecef().0);
                lines[k].drawn_m <= 0.0 || d <= REACH * lines[k].drawn_m
            });
            if !reach {
                return None;
            }
            let worst = fix
                .misses_rad
                .iter()
                .zip(&sights)
                .map(|(m, s)| m / s.sigma_azimuth_rad)
                .fold(0.0, f64::max);
            (worst <= SAME_THING_SIGMAS).then_some((fix, worst))
        };
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for i in 0..lines.len() {
            for j in i + 1..lines.len() {
                if lines[i].author != lines[j].author
                    && let Some((_, worst)) = consistent(&[i, j])
                {
                    pairs.push((worst, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut used = vec![false; lines.len()];
        let mut out = Vec::new();
        for (_, i, j) in pairs {
            if used[i] || used[j] {
                continue;
            }
            let mut group = vec![i, j];
            for k in 0..lines.len() {
                if !used[k]
                    && !group.contains(&k)
                    && group.iter().all(|&g| lines[g].author != lines[k].author)
                {
                    let mut with = group.clone();
                    with.push(k);
                    if consistent(&with).is_some() {
                        group = with;
                    }
                }
            }
            let Some((fix, _)) = consistent(&group) else { continue };
            // Named by the first of its lines by uid: the same however often each is
            // sent again (by time it would flip as they are).
            group.sort_by(|&x, &y| lines[x].entry.event.uid.cmp(&lines[y].entry.event.uid));
            for &g in &group {
                used[g] = true;
            }
            let first = lines[group[0]].entry;
            let name = first.event.callsign.clone().unwrap_or_else(|| first.event.uid.clone());
            let mut landmark = Landmark::imported(
                format!("{TRIANGULATED_PREFIX}{}", first.event.uid),
                format!("{name} ±{:.0} m", fix.semi_major_m),
                LandmarkClass::Landmark,
                fix.position,
            );
            landmark.uncertainty_m = Some(fix.semi_major_m / CHI2_2DOF_95.sqrt());
            out.push(SharedFix {
                shared: Shared {
                    landmark,
                    fade: 1.0,
                    kind: "b-m-p-s-m".to_owned(),
                    slot: first.slot,
                },
                lines: group
                    .iter()
                    .map(|&g| (lines[g].entry.event.uid.clone(), lines[g].author.to_owned()))
                    .collect(),
                fix,
            });
        }
        out
    }
}

/// The label style for a CoT type: atoms (`a-…`: units, people, vehicles) are members;
/// everything else (markers, points) the generic landmark.
#[must_use]
pub fn class_of(kind: &str) -> LandmarkClass {
    if kind.starts_with("a-") { LandmarkClass::Member } else { LandmarkClass::Landmark }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(uid: &str, time_s: f64, lat: f64) -> CotEvent {
        CotEvent {
            uid: uid.into(),
            kind: "b-m-p-s-m".into(),
            how: "h-e".into(),
            time_s,
            start_s: time_s,
            stale_s: time_s + 30.0,
            lat_deg: lat,
            lon_deg: -118.7,
            hae_m: None,
            ce_m: None,
            le_m: None,
            callsign: Some(format!("{uid} spot")),
            remarks: None,
            sensor: None,
            links: Vec::new(),
            bearing: None,
        }
    }

    #[test]
    fn points_move_fade_and_go() {
        let mut b = Book::default();
        b.take(event("a", 100.0, 34.0), 100.0);
        b.take(event("a", 90.0, 35.0), 101.0); // older: ignored
        let l = b.landmarks(101.0, |_, _| None, 42.0);
        assert_eq!(l.len(), 1);
        assert_eq!((l[0].landmark.id.as_str(), l[0].landmark.name.as_str()), ("cot:a", "a spot"));
        assert!((l[0].landmark.position.lat_deg() - 34.0).abs() < 1e-12);
        assert!(
            (l[0].landmark.position.height_m - 42.0).abs() < 1e-12 && l[0].landmark.approximate
        );
        let slot = l[0].slot;
        b.take(event("b", 105.0, 33.0), 105.0);
        b.take(event("a", 110.0, 34.1), 110.0); // it moves
        let l = b.landmarks(110.0, |_, _| Some(7.0), 42.0);
        assert_eq!(l[0].slot, slot, "a uid keeps its slot");
        assert_ne!(l[1].slot, slot);
        let l = &l[..1];
        assert!((l[0].landmark.position.lat_deg() - 34.1).abs() < 1e-12);
        assert!(
            (l[0].landmark.position.height_m - 7.0).abs() < 1e-12 && !l[0].landmark.approximate
        );
        // Stale at 140 s: half faded at 170 s, gone at 200 s.
        assert!((b.landmarks(170.0, |_, _| None, 0.0)[0].fade - 0.5).abs() < 1e-6);
        // b (stale at 135 s) is gone by 199 s, a not yet.
        assert!(b.expire(199.0) && b.len() == 1 && b.get("a").is_some());
        assert!(b.expire(200.0) && b.is_empty());
    }

    #[test]
    fn a_known_hae_is_turned_into_a_height_above_sea_level() {
        let mut b = Book::default();
        let mut e = event("m", 0.0, 34.0);
        e.kind = "a-f-G-U-C".into();
        e.hae_m = Some(100.0);
        b.take(e, 0.0);
        let l = &b.landmarks(0.0, |_, _| Some(5000.0), 0.0)[0];
        let n = sightline_core::geoid::undulation_m(34.0, -118.7).expect("geoid");
        assert!((l.landmark.position.height_m - (100.0 - n)).abs() < 1e-9, "{n}");
        assert_eq!(l.landmark.class, LandmarkClass::Member);
    }

    /// A bearing line from `from` toward `to`, by `author`.
    fn line(uid: &str, author: &str, from: &Geodetic, to: &Geodetic, off_deg: f64) -> CotEvent {
        let o = sightline_core::geo::LocalNed::new(*from).observe(to, 0.0);
        let mut e = event(uid, 100.0, from.lat_deg());
        e.kind = "u-rb-a".into();
        e.lon_deg = from.lon_deg();
        e.hae_m = sightline_core::geoid::ellipsoid_height_m(
            from.lat_deg(),
            from.lon_deg(),
            from.height_m,
        );
        e.callsign = Some("Tower?".into());
        e.links.push(super::super::Link {
            uid: author.into(),
            relation: "p-p".into(),
            kind: "a-f-G-U-C".into(),
        });
        e.bearing = Some(super::super::BearingLine {
            bearing_deg: o.bearing_rad.to_degrees() + off_deg,
            inclination_deg: o.geometric_elevation_rad.to_degrees(),
            range_m: o.range_m,
            sigma_deg: Some(0.5),
        });
        e
    }

    #[test]
    fn bearing_lines_from_two_members_cross_into_a_fix() {
        let a = Geodetic::from_degrees(34.0452, -118.6938, 161.7);
        let b = Geodetic::from_degrees(34.0452, -118.6829, 150.0);
        let tower = Geodetic::from_degrees(34.07, -118.69, 400.0);
        let elsewhere = Geodetic::from_degrees(34.02, -118.72, 50.0);
        let mut book = Book::default();
        book.take(line("la", "alpha", &a, &tower, 0.2), 100.0);
        book.take(line("lb", "bravo", &b, &tower, -0.3), 100.0);
        // Alpha's second line, elsewhere, and one of Bravo's the same way: a second fix;
        // never Alpha with Alpha.
        book.take(line("la2", "alpha", &a, &elsewhere, 0.0), 100.0);
        book.take(line("lb2", "bravo", &b, &elsewhere, 0.1), 100.0);
        let fixes = book.fixes(110.0, 2.0, |_, _| None, 0.0);
        assert_eq!(fixes.len(), 2, "{fixes:?}");
        let at_tower =
            fixes.iter().find(|f| f.shared.landmark.id == "triangulated:la").expect("the tower's");
        assert!(at_tower.fix.ellipse_contains(&tower), "{:?}", at_tower.fix);
        let uids: Vec<&str> = at_tower.lines.iter().map(|l| l.0.as_str()).collect();
        assert_eq!(uids, ["la", "lb"]);
        assert!(at_tower.shared.landmark.name.starts_with("Tower? ±"));
        // The lines themselves are not points to label.
        assert!(book.landmarks(110.0, |_, _| None, 0.0).is_empty());
        // Lines that meet far beyond where they were drawn to (Bravo's turned 10°
        // clockwise: they meet about 6 km out, the tower is 2.7 km), or not ahead of both
        // (turned 60°), make no fix.
        for off in [10.0, 60.0] {
            let mut book = Book::default();
            book.take(line("la", "alpha", &a, &tower, 0.0), 100.0);
            book.take(line("lb", "bravo", &b, &tower, off), 100.0);
            assert!(book.fixes(110.0, 2.0, |_, _| None, 0.0).is_empty(), "{off}");
        }
    }

    #[test]
    fn a_flood_of_uids_keeps_the_book_bounded() {
        let mut b = Book::default();
        for i in 0..(MAX_ENTRIES + 500) {
            b.take(event(&format!("u{i}"), i as f64, 34.0), i as f64);
        }
        assert_eq!(b.len(), MAX_ENTRIES);
        assert!(b.get("u0").is_none() && b.get(&format!("u{}", MAX_ENTRIES + 499)).is_some());
    }
}
