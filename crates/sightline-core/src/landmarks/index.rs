//! The landmark database a frame draws from: every landmark's fields in columns, in the
//! order of a Hilbert curve over latitude and longitude, under a packed R-tree of ECEF
//! bounding boxes — and the per-frame query, the landmarks inside a view's frustum out
//! to a range.
//!
//! The tree is implicit in the order (Flatbush's layout): the boxes of level 0 each
//! bound [`NODE`] consecutive landmarks, those of level 1 [`NODE`] consecutive boxes of
//! level 0, and so on up to one root. Neighbours along the curve are neighbours on the
//! ground, so the boxes are tight; the frustum test runs on them, so whole branches
//! outside the field of view are skipped and a query costs in proportion to what lies
//! near the view, not to the size of the database. Built in O(n log n) (the sort); the
//! boxes alone are rebuilt in O(n) when an index is read back from a file
//! ([`super::packed`]), which stores the columns in this order.

use glam::{DMat3, DVec3, Vec3};

use super::{Landmark, LandmarkClass};
use crate::camera::View;
use crate::geo::Geodetic;

/// Landmarks (or boxes) under one box of the tree.
pub const NODE: usize = 16;

/// The most landmarks one database holds: 2³¹ − 1.
pub const MAX_LANDMARKS: u32 = (1 << 31) - 1;

/// The fields few landmarks have, kept aside from the columns.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Extras {
    /// Which landmark (its index in the database).
    pub i: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty_m: Option<f64>,
}

/// What a database is made of before its derived parts (ECEF, normals, boxes): what the
/// packed file stores.
#[derive(Debug, Default)]
pub(crate) struct Columns {
    /// Latitude, longitude (radians), height above sea level (m).
    pub geo: Vec<[f64; 3]>,
    pub class: Vec<LandmarkClass>,
    pub priority: Vec<u8>,
    pub approximate: Vec<bool>,
    /// Ids and names back to back: landmark `i`'s id is `text[spans[2i]..spans[2i+1]]`,
    /// its name `text[spans[2i+1]..spans[2i+2]]`.
    pub text: String,
    pub spans: Vec<u32>,
    /// Sorted by landmark.
    pub extras: Vec<Extras>,
}

/// Why landmarks could not go into a database.
#[derive(Debug, thiserror::Error)]
pub enum DbError {
    /// Ids and names together exceed what 32-bit offsets address.
    #[error("the landmarks' ids and names come to more than 4 GiB of text")]
    TextTooLarge,
    /// More landmarks than one database holds (2³¹ − 1: indices are `u32`, and the
    /// overlay keeps the top bit for what the team shares).
    #[error("{0} landmarks: at most 2,147,483,647 fit one database")]
    TooMany(usize),
}

/// Landmarks with their spatial index: what a frame draws from. Indices (`u32`) refer
/// to the database's own order (along its Hilbert curve), not to the order given.
pub struct LandmarkDb {
    cols: Columns,
    ecef: Vec<DVec3>,
    up: Vec<Vec3>,
    /// `levels[0]` bounds landmarks, `levels[k]` boxes of `levels[k - 1]`; the last
    /// level has one box (none when empty). Each box is (min, max) in ECEF, metres.
    levels: Vec<Vec<(DVec3, DVec3)>>,
}

impl std::fmt::Debug for LandmarkDb {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LandmarkDb")
            .field("landmarks", &self.len())
            .field("levels", &self.levels.len())
            .finish_non_exhaustive()
    }
}

impl Default for LandmarkDb {
    fn default() -> Self {
        Self::new(Vec::new())
    }
}

impl LandmarkDb {
    /// Index `landmarks`. Panics only past 2³² landmarks or 4 GiB of names, which no
    /// landmark file reaches; [`Self::try_new`] says so instead.
    #[must_use]
    pub fn new(landmarks: Vec<Landmark>) -> Self {
        match Self::try_new(landmarks) {
            Ok(db) => db,
            Err(e) => panic!("{e}"),
        }
    }

    /// Index `landmarks`, in Hilbert order.
    pub fn try_new(landmarks: Vec<Landmark>) -> Result<Self, DbError> {
        let mut b = DbBuilder::with_capacity(landmarks.len());
        for l in landmarks {
            b.push(l)?;
        }
        Ok(b.finish())
    }

    /// The database over `cols`: ECEF positions, normals and boxes computed here.
    pub(crate) fn from_columns(cols: Columns) -> Self {
        const CHUNK: usize = 65_536;
        let n = cols.geo.len();
        let mut ecef = vec![DVec3::ZERO; n];
        let mut up = vec![Vec3::ZERO; n];
        let place = |geo: &[[f64; 3]], ecef: &mut [DVec3], up: &mut [Vec3]| {
            for ((g, e), u) in geo.iter().zip(ecef).zip(up) {
                let p = Geodetic { lat_rad: g[0], lon_rad: g[1], height_m: g[2] };
                *e = p.to_ecef().0;
                *u = p.up_in_ecef().as_vec3();
            }
        };
        // Two sine-cosine pairs a landmark: a big file's split over the cores, a small
        // one's (a site, the team's points every second) done here.
        if n <= CHUNK {
            place(&cols.geo, &mut ecef, &mut up);
        } else {
            let threads = std::thread::available_parallelism().map_or(1, |t| t.get().min(8));
            let chunk = n.div_ceil(threads).max(CHUNK);
            std::thread::scope(|s| {
                for ((geo, ecef), up) in
                    cols.geo.chunks(chunk).zip(ecef.chunks_mut(chunk)).zip(up.chunks_mut(chunk))
                {
                    s.spawn(move || place(geo, ecef, up));
                }
            });
        }
        let mut levels = Vec::new();
        let mut below: Vec<(DVec3, DVec3)> = ecef
            .chunks(NODE)
            .map(|c| c.iter().fold((c[0], c[0]), |(lo, hi), &p| (lo.min(p), hi.max(p))))
            .collect();
        while below.len() > 1 {
            let above = below
                .chunks(NODE)
                .map(|c| c.iter().fold(c[0], |(lo, hi), &(l, h)| (lo.min(l), hi.max(h))))
                .collect();
            levels.push(below);
            below = above;
        }
        levels.push(below);
        Self { cols, ecef, up, levels }
    }

    /// The columns, for writing to a file.
    pub(crate) fn columns(&self) -> &Columns {
        &self.cols
    }

    /// How many landmarks.
    #[must_use]
    pub fn len(&self) -> usize {
        self.ecef.len()
    }

    /// Whether there are none.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.ecef.is_empty()
    }

    /// Landmark `i`'s id.
    #[must_use]
    pub fn id(&self, i: u32) -> &str {
        let s = &self.cols.spans[2 * i as usize..];
        &self.cols.text[s[0] as usize..s[1] as usize]
    }

    /// Landmark `i`'s name (the label text).
    #[must_use]
    pub fn name(&self, i: u32) -> &str {
        let s = &self.cols.spans[2 * i as usize + 1..];
        &self.cols.text[s[0] as usize..s[1] as usize]
    }

    /// Landmark `i`'s class.
    #[must_use]
    pub fn class(&self, i: u32) -> LandmarkClass {
        self.cols.class[i as usize]
    }

    /// Landmark `i`'s label priority.
    #[must_use]
    pub fn priority(&self, i: u32) -> u8 {
        self.cols.priority[i as usize]
    }

    /// Landmark `i`'s position (height above sea level).
    #[must_use]
    pub fn position(&self, i: u32) -> Geodetic {
        let [lat_rad, lon_rad, height_m] = self.cols.geo[i as usize];
        Geodetic { lat_rad, lon_rad, height_m }
    }

    /// Landmark `i`'s position in ECEF, metres.
    #[must_use]
    pub fn position_ecef(&self, i: u32) -> DVec3 {
        self.ecef[i as usize]
    }

    /// Landmark `i`'s ellipsoid normal ("up") in ECEF (single precision: 10⁻⁷ rad).
    #[must_use]
    pub fn up_ecef(&self, i: u32) -> DVec3 {
        self.up[i as usize].as_dvec3()
    }

    /// The rare fields of landmark `i`, if it has any.
    fn extras(&self, i: u32) -> Option<&Extras> {
        self.cols.extras.binary_search_by_key(&i, |e| e.i).ok().map(|k| &self.cols.extras[k])
    }

    /// The model landmark `i`'s file names, if any.
    #[must_use]
    pub fn model(&self, i: u32) -> Option<&str> {
        self.extras(i).and_then(|e| e.model.as_deref())
    }

    /// Landmark `i`, whole.
    #[must_use]
    pub fn landmark(&self, i: u32) -> Landmark {
        let extras = self.extras(i).cloned().unwrap_or_default();
        Landmark {
            id: self.id(i).to_owned(),
            name: self.name(i).to_owned(),
            class: self.class(i),
            priority: self.priority(i),
            model: extras.model,
            description: extras.description,
            position: self.position(i),
            approximate: self.cols.approximate[i as usize],
            uncertainty_m: extras.uncertainty_m,
        }
    }

    /// Every landmark, whole, in the database's order.
    pub fn iter(&self) -> impl Iterator<Item = Landmark> + '_ {
        (0..self.len() as u32).map(|i| self.landmark(i))
    }

    /// The landmark with id `id` (a scan: for the odd lookup, not per frame).
    #[must_use]
    pub fn find(&self, id: &str) -> Option<u32> {
        (0..self.len() as u32).find(|&i| self.id(i) == id)
    }

    /// Append to `out` the indices of the landmarks that `query` selects, in the
    /// database's order. `out` is not cleared, so a caller can reuse one buffer.
    pub fn query(&self, query: &ViewQuery, out: &mut Vec<u32>) {
        let Some(top) = self.levels.len().checked_sub(1) else {
            return;
        };
        if self.levels[top].is_empty() {
            return;
        }
        // Depth first, nearest the root last popped: at most NODE entries a level.
        let mut stack = Vec::with_capacity(NODE * self.levels.len());
        stack.push((top, 0usize));
        while let Some((level, k)) = stack.pop() {
            let (lo, hi) = self.levels[level][k];
            if !query.may_contain(lo, hi) {
                continue;
            }
            let first = k * NODE;
            if level == 0 {
                let end = (first + NODE).min(self.ecef.len());
                for (j, &p) in self.ecef[first..end].iter().enumerate() {
                    if query.contains(p) {
                        out.push((first + j) as u32);
                    }
                }
            } else {
                let end = (first + NODE).min(self.levels[level - 1].len());
                stack.extend((first..end).rev().map(|c| (level - 1, c)));
            }
        }
    }
}

/// Landmarks gathered for a database, in any order; [`Self::finish`] sorts them along
/// the curve and builds the tree. Takes one landmark at a time, so a big database is
/// never a `Vec<Landmark>` (about 150 bytes and two allocations each) on the way.
#[derive(Debug, Default)]
pub struct DbBuilder {
    cols: Columns,
}

impl DbBuilder {
    /// A builder with room for `n` landmarks.
    #[must_use]
    pub fn with_capacity(n: usize) -> Self {
        let cols = Columns {
            geo: Vec::with_capacity(n),
            class: Vec::with_capacity(n),
            priority: Vec::with_capacity(n),
            approximate: Vec::with_capacity(n),
            text: String::new(),
            spans: Vec::with_capacity(2 * n + 1),
            extras: Vec::new(),
        };
        Self { cols }
    }

    /// How many so far.
    #[must_use]
    pub fn len(&self) -> usize {
        self.cols.geo.len()
    }

    /// Whether none yet.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.cols.geo.is_empty()
    }

    /// Add one landmark.
    pub fn push(&mut self, l: Landmark) -> Result<(), DbError> {
        let i = u32::try_from(self.len())
            .ok()
            .filter(|&i| i < MAX_LANDMARKS)
            .ok_or(DbError::TooMany(self.len() + 1))?;
        let c = &mut self.cols;
        let p = l.position;
        c.geo.push([p.lat_rad, p.lon_rad, p.height_m]);
        c.class.push(l.class);
        c.priority.push(l.priority);
        c.approximate.push(l.approximate);
        if c.spans.is_empty() {
            c.spans.push(0);
        }
        for s in [&l.id, &l.name] {
            c.text.push_str(s);
            c.spans.push(u32::try_from(c.text.len()).map_err(|_| DbError::TextTooLarge)?);
        }
        if l.model.is_some() || l.description.is_some() || l.uncertainty_m.is_some() {
            let (model, description, uncertainty_m) = (l.model, l.description, l.uncertainty_m);
            c.extras.push(Extras { i, model, description, uncertainty_m });
        }
        Ok(())
    }

    /// The database: the landmarks in Hilbert order, their tree built.
    #[must_use]
    pub fn finish(self) -> LandmarkDb {
        let c = self.cols;
        let n = c.geo.len();
        // Sort keys: the curve's index in the high half, the landmark's in the low, so
        // equal positions keep the order given.
        let mut keys: Vec<u64> = c
            .geo
            .iter()
            .enumerate()
            .map(|(i, g)| (hilbert_of(g[0], g[1]) << 32) | i as u64)
            .collect();
        keys.sort_unstable();
        let order = keys.iter().map(|k| (k & 0xffff_ffff) as usize);
        let mut s = Columns {
            geo: Vec::with_capacity(n),
            class: Vec::with_capacity(n),
            priority: Vec::with_capacity(n),
            approximate: Vec::with_capacity(n),
            text: String::with_capacity(c.text.len()),
            spans: Vec::with_capacity(2 * n + 1),
            extras: Vec::with_capacity(c.extras.len()),
        };
        let mut new_index = vec![0u32; if c.extras.is_empty() { 0 } else { n }];
        s.spans.push(0);
        for (k, i) in order.enumerate() {
            s.geo.push(c.geo[i]);
            s.class.push(c.class[i]);
            s.priority.push(c.priority[i]);
            s.approximate.push(c.approximate[i]);
            s.text.push_str(&c.text[c.spans[2 * i] as usize..c.spans[2 * i + 2] as usize]);
            let start = s.spans[2 * k];
            let id_len = c.spans[2 * i + 1] - c.spans[2 * i];
            s.spans.push(start + id_len);
            s.spans.push(s.text.len() as u32);
            if let Some(slot) = new_index.get_mut(i) {
                *slot = k as u32;
            }
        }
        s.extras = c.extras;
        for e in &mut s.extras {
            e.i = new_index[e.i as usize];
        }
        s.extras.sort_unstable_by_key(|e| e.i);
        LandmarkDb::from_columns(s)
    }
}

/// The index along a Hilbert curve of order 16 (65,536² cells, 300 m by 600 m at the
/// equator) of a latitude and longitude, radians.
fn hilbert_of(lat_rad: f64, lon_rad: f64) -> u64 {
    use std::f64::consts::PI;
    const N: u32 = 1 << 16;
    let cell = |v: f64, range: f64| (((v / range + 0.5) * f64::from(N)) as u32).min(N - 1);
    let (mut x, mut y) = (cell(lon_rad, 2.0 * PI), cell(lat_rad, PI));
    let mut d = 0u64;
    let mut s = N / 2;
    while s > 0 {
        let rx = u32::from(x & s > 0);
        let ry = u32::from(y & s > 0);
        d += u64::from(s) * u64::from(s) * u64::from((3 * rx) ^ ry);
        if ry == 0 {
            if rx == 1 {
                x = N - 1 - x;
                y = N - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

/// The region a frame can label: inside the camera's frustum widened by a margin, between
/// a minimum and a maximum range from the eye. Conservative: it may select a point just
/// outside the image, never miss one inside.
#[derive(Clone, Copy, Debug)]
pub struct ViewQuery {
    eye_ecef: DVec3,
    /// Inward normals of the four side planes, which all pass through the eye (ECEF);
    /// zero for a query of every direction.
    planes: [DVec3; 4],
    min_range_m: f64,
    max_range_m: f64,
}

impl ViewQuery {
    /// The query for `view`, out to `max_range_m`, widened by `margin_rad` on every side.
    #[must_use]
    pub fn new(view: &View, min_range_m: f64, max_range_m: f64, margin_rad: f64) -> Self {
        let half_h = (0.5 * view.camera.hfov_rad + margin_rad).min(1.55);
        let half_v = (0.5 * view.camera.vfov_rad() + margin_rad).min(1.55);
        let (th, tv) = (half_h.tan(), half_v.tan());
        let ecef_from_sensor =
            view.frame.ned_from_ecef.transpose() * DMat3::from_quat(view.ned_from_sensor);
        let planes = [
            DVec3::new(th, 1.0, 0.0),
            DVec3::new(th, -1.0, 0.0),
            DVec3::new(tv, 0.0, 1.0),
            DVec3::new(tv, 0.0, -1.0),
        ]
        .map(|n| ecef_from_sensor * n);
        Self { eye_ecef: view.frame.origin_ecef.0, planes, min_range_m, max_range_m }
    }

    /// Every direction from `eye`, between the two ranges.
    #[must_use]
    pub fn around(eye: &Geodetic, min_range_m: f64, max_range_m: f64) -> Self {
        Self { eye_ecef: eye.to_ecef().0, planes: [DVec3::ZERO; 4], min_range_m, max_range_m }
    }

    /// Whether a point (ECEF) is selected.
    #[must_use]
    pub fn contains(&self, p_ecef: DVec3) -> bool {
        let d = p_ecef - self.eye_ecef;
        let r2 = d.length_squared();
        r2 <= self.max_range_m * self.max_range_m
            && r2 >= self.min_range_m * self.min_range_m
            && self.planes.iter().all(|n| n.dot(d) >= 0.0)
    }

    /// Whether a box (ECEF corners) may hold a selected point.
    fn may_contain(&self, lo: DVec3, hi: DVec3) -> bool {
        let (lo, hi) = (lo - self.eye_ecef, hi - self.eye_ecef);
        // Nearest point of the box to the eye, for the range sphere.
        if DVec3::ZERO.clamp(lo, hi).length_squared() > self.max_range_m * self.max_range_m {
            return false;
        }
        // Farthest point of the box from the eye, for the inner range.
        if lo.abs().max(hi.abs()).length_squared() < self.min_range_m * self.min_range_m {
            return false;
        }
        // A box lies wholly outside a plane when even its best corner is behind it.
        let (centre, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        self.planes.iter().all(|n| n.dot(centre) + n.abs().dot(half) >= 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::EulerZyx;
    use crate::camera::Camera;
    use crate::landmarks::DEFAULT_PRIORITY;

    fn place(i: usize, lat: f64, lon: f64) -> Landmark {
        Landmark {
            id: format!("p{i}"),
            name: format!("P{i}"),
            class: LandmarkClass::Landmark,
            priority: DEFAULT_PRIORITY,
            model: None,
            description: None,
            position: Geodetic::from_degrees(lat, lon, 0.0),
            approximate: false,
            uncertainty_m: None,
        }
    }

    #[test]
    fn the_tree_selects_exactly_what_a_linear_scan_selects() {
        // A grid of 201 × 201 points, 0.01° apart, around the eye.
        let mut all = Vec::new();
        for i in 0..201 {
            for j in 0..201 {
                all.push(place(
                    all.len(),
                    33.0 + 0.01 * f64::from(i),
                    -119.0 + 0.01 * f64::from(j),
                ));
            }
        }
        let db = LandmarkDb::new(all.clone());
        let eye = Geodetic::from_degrees(34.0, -118.0, 100.0);
        let camera = Camera { width_px: 640, height_px: 360, hfov_rad: 40f64.to_radians() };
        for heading in [0.0, 37.0, 90.0, 181.0, 300.0] {
            let view = View::new(eye, EulerZyx::from_degrees(heading, 5.0, 10.0).to_quat(), camera);
            let q = ViewQuery::new(&view, 500.0, 50_000.0, 0.0);
            let mut got: Vec<String> = Vec::new();
            let mut hits = Vec::new();
            db.query(&q, &mut hits);
            got.extend(hits.iter().map(|&i| db.id(i).to_owned()));
            got.sort_unstable();
            let mut want: Vec<String> = all
                .iter()
                .filter(|l| q.contains(l.position.to_ecef().0))
                .map(|l| l.id.clone())
                .collect();
            want.sort_unstable();
            assert_eq!(got, want, "heading {heading}");
            assert!(got.len() > 100, "the view sees part of the grid");
        }
        // Every direction: a ring between 5 and 20 km.
        let q = ViewQuery::around(&eye, 5_000.0, 20_000.0);
        let mut hits = Vec::new();
        db.query(&q, &mut hits);
        let want = all.iter().filter(|l| q.contains(l.position.to_ecef().0)).count();
        assert_eq!(hits.len(), want);
        assert!(want > 1000);
    }

    #[test]
    fn a_database_gives_back_every_landmark_as_given() {
        let mut all: Vec<Landmark> = (0..100)
            .map(|i| place(i, 10.0 + f64::from(i as u32 % 7), 20.0 - f64::from(i as u32) * 0.3))
            .collect();
        all[3].model = Some("tower".into());
        all[3].approximate = true;
        all[40].description = Some("é — a name in UTF-8".into());
        all[40].name = "Cháteau d'Œx".into();
        all[77].uncertainty_m = Some(12.5);
        all[77].class = LandmarkClass::Peak;
        all[77].priority = 9;
        let db = LandmarkDb::new(all.clone());
        let mut back: Vec<Landmark> = db.iter().collect();
        back.sort_by_key(|l| l.id[1..].parse::<u32>().ok());
        assert_eq!(back, all);
        assert_eq!(db.find("p40").map(|i| db.name(i)), Some("Cháteau d'Œx"));
        assert_eq!(db.find("nope"), None);
        assert!(LandmarkDb::new(Vec::new()).is_empty());
        let mut none = Vec::new();
        LandmarkDb::default().query(&ViewQuery::around(&all[0].position, 0.0, 1e9), &mut none);
        assert!(none.is_empty());
    }

    #[test]
    fn the_curve_visits_every_cell_once_and_steps_to_a_neighbour() {
        // The order-16 curve through one 4×4 corner: a permutation of 0..16 there
        // (the curve starts at the south-west corner and stays in its quadrant).
        let cell = |x: u32, y: u32| {
            use std::f64::consts::PI;
            let step = 1.0 / 65_536.0;
            let lon = ((f64::from(x) + 0.5) * step - 0.5) * 2.0 * PI;
            let lat = ((f64::from(y) + 0.5) * step - 0.5) * PI;
            hilbert_of(lat, lon)
        };
        let mut seen: Vec<(u64, (u32, u32))> =
            (0..4).flat_map(|x| (0..4).map(move |y| (cell(x, y), (x, y)))).collect();
        seen.sort_unstable();
        assert_eq!(seen.iter().map(|s| s.0).collect::<Vec<_>>(), (0..16).collect::<Vec<_>>());
        for w in seen.windows(2) {
            let ((x0, y0), (x1, y1)) = (w[0].1, w[1].1);
            assert_eq!(x0.abs_diff(x1) + y0.abs_diff(y1), 1, "{w:?}");
        }
    }
}
