//! What the terrain hides from a standpoint: for each azimuth (0.1° steps) the terrain's
//! highest apparent elevation up to each range, kept where it rises (a step function of
//! range, exact at the marched samples), so a landmark is tested only against terrain
//! nearer than itself — one in front of the ridge that forms the horizon stays visible —
//! and the last rise of each azimuth is the skyline (the horizon silhouette of the
//! paper's reference [4]).
//!
//! Elevations are computed as [`crate::geo::LocalNed::observe`] computes a landmark's:
//! the geometric elevation of the ECEF point above the standpoint's horizontal, plus
//! refraction k·θ/2 (θ the central angle), so terrain and landmarks compare alike. The
//! march along an azimuth follows the normal section through the standpoint: exact
//! geodetic points every kilometre, linear between (the chord's error is 2 cm), samples
//! every DEM spacing out to where 0.1° of azimuth is wider than that, then every 0.1° of
//! arc (so a sample is never narrower than its azimuth bin).

use std::sync::{Arc, mpsc};

use glam::DVec3;

use super::dem::Dem;
use crate::geo::{Ecef, Geodetic, LocalNed, STANDARD_REFRACTION_K};

/// How the horizon is built; every field has its unit and default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HorizonParams {
    /// Azimuth step, degrees (0.1, issue 17).
    pub azimuth_step_deg: f64,
    /// Farthest terrain considered, metres (100 km: the farthest landmark labelled).
    pub max_range_m: f64,
    /// Refraction coefficient (0.13, standard).
    pub refraction_k: f64,
    /// An eye lower than this above the DEM's ground (a GPS height error, a standpoint
    /// file without heights) is raised to it, metres (1.7: eye level).
    pub eye_above_ground_m: f64,
    /// Terrain hides a landmark only where it rises more than this above the line of
    /// sight, as seen at the landmark's distance, metres (5: the vertical accuracy of
    /// the DEMs read — SRTM's 90 % absolute error is under 16 m, Copernicus GLO-30's
    /// under 4 m — and the depth by which a rounded summit's apex lies behind its own
    /// shoulder seen from below, s²/4c for sight slope s and curvature c: a few metres).
    pub clearance_m: f64,
}

impl Default for HorizonParams {
    fn default() -> Self {
        Self {
            azimuth_step_deg: 0.1,
            max_range_m: 100_000.0,
            refraction_k: STANDARD_REFRACTION_K,
            eye_above_ground_m: 1.7,
            clearance_m: 5.0,
        }
    }
}

/// Where the terrain's highest elevation rises along one azimuth.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Rise {
    /// Horizontal distance from the standpoint, metres.
    distance_m: f32,
    /// The highest apparent elevation of the terrain up to here, radians.
    elevation_rad: f32,
}

/// A landmark as the horizon's standpoint sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sight {
    /// Azimuth, radians clockwise from north.
    pub azimuth_rad: f64,
    /// Horizontal distance, metres.
    pub distance_m: f64,
    /// Apparent elevation (refraction included), radians.
    pub elevation_rad: f64,
}

/// The terrain in front of a landmark that hides it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ridge {
    /// How far the hiding terrain is, metres.
    pub distance_m: f64,
    /// Its apparent elevation, radians (above the landmark's).
    pub elevation_rad: f64,
}

/// The terrain's horizon from one standpoint.
#[derive(Clone, Debug)]
pub struct Horizon {
    /// The standpoint, at the height used (raised onto the ground where it was below).
    pub eye: Geodetic,
    /// The DEM's ground under the standpoint, metres; `None` outside the DEM.
    pub ground_m: Option<f64>,
    /// How far the eye was raised to stand on the ground, metres (0: not).
    pub raised_m: f64,
    /// Terrain within this horizontal distance of a landmark never hides it, metres:
    /// 1.5 DEM spacings (a DEM smooths a summit over its cells), at least 20 m.
    pub guard_m: f64,
    /// Terrain samples looked up.
    pub samples: usize,
    /// [`HorizonParams::clearance_m`].
    pub clearance_m: f64,
    frame: LocalNed,
    up: DVec3,
    refraction_k: f64,
    step_rad: f64,
    /// Rises of azimuth bin `b`: `rises[offsets[b]..offsets[b + 1]]`.
    offsets: Vec<u32>,
    rises: Vec<Rise>,
}

/// Spacing of the exact geodetic points of a march, metres.
const KNOT_M: f64 = 1000.0;
/// The farthest a horizon reaches, metres.
pub const MAX_RANGE_M: f64 = 1_000_000.0;

impl Horizon {
    /// The horizon of `dem` from `eye`, on as many threads as the machine has.
    #[must_use]
    pub fn compute(dem: &Dem, eye: Geodetic, params: &HorizonParams) -> Self {
        let ground_m = dem.height_m(eye.lat_deg(), eye.lon_deg());
        let mut eye = eye;
        let mut raised_m = 0.0;
        if let Some(g) = ground_m {
            let least = g + params.eye_above_ground_m;
            if eye.height_m < least {
                raised_m = least - eye.height_m;
                eye.height_m = least;
            }
        }
        let frame = LocalNed::new(eye);
        let step_rad = params.azimuth_step_deg.clamp(0.01, 10.0).to_radians();
        let bins = (std::f64::consts::TAU / step_rad).round().max(1.0) as usize;
        let step_rad = std::f64::consts::TAU / bins as f64;
        let spacing = dem.spacing_m().clamp(1.0, 5000.0);
        // Beyond 1000 km nothing stands above the horizon (from 10 km up it lies 360 km
        // off); a range that is not a number is none.
        let max_range_m = if params.max_range_m.is_finite() {
            params.max_range_m.clamp(0.0, MAX_RANGE_M)
        } else {
            0.0
        };
        // The sample distances, shared by every azimuth.
        let mut distances = Vec::new();
        let mut d = 0.5 * spacing;
        while d <= max_range_m {
            distances.push(d);
            d += spacing.max(d * step_rad);
        }
        let march = March {
            dem,
            frame: &frame,
            up: eye.up_in_ecef(),
            k: params.refraction_k,
            distances: &distances,
            knots: (max_range_m / KNOT_M).ceil() as usize + 2,
            step_rad,
        };
        let threads = std::thread::available_parallelism().map_or(1, usize::from).clamp(1, 16);
        let chunk = bins.div_ceil(threads);
        let parts: Vec<(Vec<u32>, Vec<Rise>)> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    let march = &march;
                    s.spawn(move || march.bins(t * chunk..((t + 1) * chunk).min(bins)))
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("a march does not panic")).collect()
        });
        let mut offsets = Vec::with_capacity(bins + 1);
        let mut rises = Vec::new();
        offsets.push(0);
        for (counts, r) in parts {
            let base = rises.len() as u32;
            offsets.extend(counts.iter().map(|c| base + c));
            rises.extend(r);
        }
        Self {
            eye,
            ground_m,
            raised_m,
            guard_m: (1.5 * spacing).max(20.0),
            samples: distances.len() * bins,
            clearance_m: params.clearance_m.max(0.0),
            frame,
            up: eye.up_in_ecef(),
            refraction_k: params.refraction_k,
            step_rad,
            offsets,
            rises,
        }
    }

    /// Number of azimuth bins (3600 at 0.1°).
    #[must_use]
    pub fn bins(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The azimuth of bin `b`'s centre, radians.
    #[must_use]
    pub fn azimuth_rad(&self, b: usize) -> f64 {
        b as f64 * self.step_rad
    }

    /// The bin an azimuth falls in.
    #[must_use]
    pub fn bin(&self, azimuth_rad: f64) -> usize {
        ((azimuth_rad / self.step_rad).round() as i64).rem_euclid(self.bins() as i64) as usize
    }

    fn rises(&self, b: usize) -> &[Rise] {
        &self.rises[self.offsets[b] as usize..self.offsets[b + 1] as usize]
    }

    /// The skyline in bin `b`: the terrain's highest apparent elevation out to the
    /// farthest range, radians, and how far it is, metres; `None` where no terrain was
    /// found (outside the DEM, voids).
    #[must_use]
    pub fn skyline(&self, b: usize) -> Option<(f64, f64)> {
        self.rises(b).last().map(|r| (f64::from(r.elevation_rad), f64::from(r.distance_m)))
    }

    /// The highest apparent elevation of terrain no farther than `distance_m` in bin `b`.
    #[must_use]
    pub fn highest_before(&self, b: usize, distance_m: f64) -> Option<Ridge> {
        let rises = self.rises(b);
        let n = rises.partition_point(|r| f64::from(r.distance_m) <= distance_m);
        n.checked_sub(1).map(|i| Ridge {
            distance_m: f64::from(rises[i].distance_m),
            elevation_rad: f64::from(rises[i].elevation_rad),
        })
    }

    /// Where a point (ECEF, with its ellipsoid normal `up`) is seen from the standpoint.
    #[must_use]
    pub fn sight(&self, p: DVec3, up: DVec3) -> Sight {
        let v = self.frame.ned_from_ecef * (p - self.frame.origin_ecef.0);
        let distance_m = v.x.hypot(v.y);
        let theta = self.up.cross(up).length().atan2(self.up.dot(up));
        let mut azimuth_rad = v.y.atan2(v.x);
        if azimuth_rad < 0.0 {
            azimuth_rad += std::f64::consts::TAU;
        }
        Sight {
            azimuth_rad,
            distance_m,
            elevation_rad: (-v.z).atan2(distance_m) + 0.5 * self.refraction_k * theta,
        }
    }

    /// The terrain that hides a point (ECEF and its normal), if any: terrain nearer than
    /// the point by more than [`Self::guard_m`], seen above it by more than
    /// [`Self::clearance_m`] at its distance.
    #[must_use]
    pub fn hides(&self, p: DVec3, up: DVec3) -> Option<Ridge> {
        let s = self.sight(p, up);
        let above = s.elevation_rad + self.clearance_m / s.distance_m.max(1.0);
        self.highest_before(self.bin(s.azimuth_rad), s.distance_m - self.guard_m)
            .filter(|r| r.elevation_rad > above)
    }

    /// Whether the terrain hides a position.
    #[must_use]
    pub fn occludes(&self, at: &Geodetic) -> bool {
        self.hides(at.to_ecef().0, at.up_in_ecef()).is_some()
    }
}

/// One azimuth's march, shared by the threads.
struct March<'a> {
    dem: &'a Dem,
    frame: &'a LocalNed,
    up: DVec3,
    k: f64,
    distances: &'a [f64],
    knots: usize,
    step_rad: f64,
}

/// An exact point of a march's normal section: where the ground is and its normal.
#[derive(Clone, Copy)]
struct Knot {
    lat_deg: f64,
    lon_deg: f64,
    foot: DVec3,
    up: DVec3,
    theta: f64,
}

impl March<'_> {
    /// The rises of bins `range` (counts per bin, cumulative from 0 within the range).
    fn bins(&self, range: std::ops::Range<usize>) -> (Vec<u32>, Vec<Rise>) {
        let mut counts = Vec::with_capacity(range.len());
        let mut rises = Vec::new();
        let mut knots = Vec::with_capacity(self.knots);
        let eye = self.frame.origin_ecef.0;
        let down_from_ecef = self.frame.ned_from_ecef.row(2);
        let (north, east) = (self.frame.ned_from_ecef.row(0), self.frame.ned_from_ecef.row(1));
        for b in range {
            let (sin_a, cos_a) = (b as f64 * self.step_rad).sin_cos();
            knots.clear();
            let mut last_lon = self.frame.origin.lon_deg();
            for m in 0..self.knots {
                let d = m as f64 * KNOT_M;
                let tangent = Ecef(eye + (north * cos_a + east * sin_a) * d);
                let g = tangent.to_geodetic();
                // Unwrapped, so that interpolation never crosses ±180° the long way.
                let mut lon_deg = g.lon_deg();
                lon_deg += 360.0 * ((last_lon - lon_deg) / 360.0).round();
                last_lon = lon_deg;
                let ground = Geodetic { height_m: 0.0, ..g };
                let up = ground.up_in_ecef();
                knots.push(Knot {
                    lat_deg: g.lat_deg(),
                    lon_deg,
                    foot: ground.to_ecef().0,
                    up,
                    theta: self.up.cross(up).length().atan2(self.up.dot(up)),
                });
            }
            let mut best = f64::NEG_INFINITY;
            // The grid of the last sample: the next is most likely in it too.
            let mut grid: Option<&super::Grid> = None;
            for &d in self.distances {
                let m = ((d / KNOT_M) as usize).min(self.knots - 2);
                let f = d / KNOT_M - m as f64;
                let (a, c) = (&knots[m], &knots[m + 1]);
                let lat = a.lat_deg + f * (c.lat_deg - a.lat_deg);
                let lon = a.lon_deg + f * (c.lon_deg - a.lon_deg);
                let lon = if (-180.0..180.0).contains(&lon) {
                    lon
                } else {
                    (lon + 180.0).rem_euclid(360.0) - 180.0
                };
                let h = match grid.and_then(|g| g.height_m(lat, lon)) {
                    Some(h) => h,
                    None => match self.dem.lookup(lat, lon) {
                        Some((g, h)) => {
                            grid = Some(g);
                            h
                        }
                        None => continue,
                    },
                };
                let up = a.up.lerp(c.up, f);
                let p = a.foot.lerp(c.foot, f) + up * h - eye;
                let (n, e, down) = (north.dot(p), east.dot(p), down_from_ecef.dot(p));
                let theta = a.theta + f * (c.theta - a.theta);
                let horizontal = n.hypot(e);
                let elevation = (-down).atan2(horizontal) + 0.5 * self.k * theta;
                if elevation > best {
                    best = elevation;
                    // The horizontal distance, as `sight` measures a landmark's.
                    rises.push(Rise {
                        distance_m: horizontal as f32,
                        elevation_rad: elevation as f32,
                    });
                }
            }
            counts.push(rises.len() as u32);
        }
        (counts, rises)
    }
}

/// The distance past which the horizon is recomputed, metres (issue 17).
pub const RECOMPUTE_M: f64 = 50.0;
/// The distance past which a horizon is not used at all while the next is built, metres.
pub const STALE_M: f64 = 500.0;

/// Builds horizons on a worker thread: [`Self::update`] asks for one when the standpoint
/// has moved more than [`RECOMPUTE_M`] from the last asked for, and returns the newest
/// finished. Dropping it ends the thread after the horizon in hand.
#[derive(Debug)]
pub struct HorizonWorker {
    requests: Option<mpsc::SyncSender<(u64, Geodetic)>>,
    results: mpsc::Receiver<(u64, Arc<Horizon>)>,
    /// Where the last request stood, and its number.
    asked: Option<(DVec3, u64)>,
    latest: Option<(u64, Arc<Horizon>)>,
}

impl HorizonWorker {
    /// A worker over `dem`.
    #[must_use]
    pub fn spawn(dem: Arc<Dem>, params: HorizonParams) -> Self {
        // One request waiting at most (a newer one is sent when there is room: the worker
        // takes only the newest), one result waiting to be taken.
        let (requests, inbox) = mpsc::sync_channel::<(u64, Geodetic)>(1);
        let (outbox, results) = mpsc::sync_channel(1);
        let spawned = std::thread::Builder::new().name("horizon".to_owned()).spawn(move || {
            while let Ok(mut request) = inbox.recv() {
                // Only the newest request matters.
                while let Ok(newer) = inbox.try_recv() {
                    request = newer;
                }
                let horizon = Horizon::compute(&dem, request.1, &params);
                if outbox.send((request.0, Arc::new(horizon))).is_err() {
                    break;
                }
            }
        });
        Self {
            // Without a thread (the system refused one) nothing is ever computed.
            requests: spawned.is_ok().then_some(requests),
            results,
            asked: None,
            latest: None,
        }
    }

    /// The newest horizon, after asking for one at `eye` if it has moved far enough;
    /// `None` until the first is built, and while the newest stood more than
    /// [`STALE_M`] from `eye` (a jump: the first fix, a replay's seek).
    pub fn update(&mut self, eye: &Geodetic) -> Option<&Arc<Horizon>> {
        let here = eye.to_ecef().0;
        if eye.is_valid() {
            let p = here;
            if self.asked.is_none_or(|(a, _)| a.distance(p) > RECOMPUTE_M) {
                let id = self.asked.map_or(0, |(_, n)| n + 1);
                if let Some(tx) = &self.requests
                    && tx.try_send((id, *eye)).is_ok()
                {
                    self.asked = Some((p, id));
                }
            }
        }
        while let Ok(h) = self.results.try_recv() {
            self.latest = Some(h);
        }
        self.latest.as_ref().map(|(_, h)| h).filter(|h| {
            !eye.is_valid() || h.frame.origin_ecef.0.distance(here) <= STALE_M + h.raised_m
        })
    }

    /// Wait for the horizon of the last request (a headless frame's); `None` without one.
    pub fn wait(&mut self) -> Option<&Arc<Horizon>> {
        let (_, id) = self.asked?;
        while self.latest.as_ref().is_none_or(|(n, _)| *n != id) {
            self.latest = Some(self.results.recv().ok()?);
        }
        self.latest.as_ref().map(|(_, h)| h)
    }
}
