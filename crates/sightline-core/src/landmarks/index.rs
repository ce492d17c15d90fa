//! A spatial index over landmark positions (an R*-tree over ECEF points) and the
//! per-frame query: the landmarks inside a view's frustum, out to a range.
//!
//! The frustum test runs on the tree's bounding boxes, so whole branches outside the
//! field of view are skipped: a query costs in proportion to what lies near the view,
//! not to the size of the database.

use glam::{DMat3, DVec3};
use rstar::primitives::GeomWithData;
use rstar::{AABB, RTree, SelectionFunction};

use super::Landmark;
use crate::camera::View;

type Entry = GeomWithData<[f64; 3], u32>;

/// An R*-tree over landmark positions, with each landmark's ECEF position and ellipsoid
/// normal computed once (a frame then needs no trigonometry to place a landmark).
/// Indices refer to the slice it was built from.
pub struct LandmarkIndex {
    tree: RTree<Entry>,
    ecef: Vec<DVec3>,
    up: Vec<DVec3>,
}

impl LandmarkIndex {
    /// Index `landmarks` (bulk-loaded: O(n log n)).
    #[must_use]
    pub fn new(landmarks: &[Landmark]) -> Self {
        let ecef: Vec<DVec3> = landmarks.iter().map(|l| l.position.to_ecef().0).collect();
        let up = landmarks.iter().map(|l| l.position.up_in_ecef()).collect();
        let entries = ecef
            .iter()
            .enumerate()
            .map(|(i, p)| GeomWithData::new(p.to_array(), i as u32))
            .collect();
        Self { tree: RTree::bulk_load(entries), ecef, up }
    }

    /// Landmark `i`'s position in ECEF, metres.
    #[must_use]
    pub fn position_ecef(&self, i: u32) -> DVec3 {
        self.ecef[i as usize]
    }

    /// Landmark `i`'s ellipsoid normal ("up") in ECEF.
    #[must_use]
    pub fn up_ecef(&self, i: u32) -> DVec3 {
        self.up[i as usize]
    }

    /// How many landmarks are indexed.
    #[must_use]
    pub fn len(&self) -> usize {
        self.tree.size()
    }

    /// Whether the index is empty.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.tree.size() == 0
    }

    /// Append to `out` the indices of the landmarks that `query` selects (in no
    /// particular order). `out` is not cleared, so a caller can reuse one buffer.
    pub fn query(&self, query: &ViewQuery, out: &mut Vec<u32>) {
        out.extend(self.tree.locate_with_selection_function(query).map(|e| e.data));
    }
}

/// The region a frame can label: inside the camera's frustum widened by a margin, between
/// a minimum and a maximum range from the eye. Conservative: it may select a point just
/// outside the image, never miss one inside.
#[derive(Clone, Copy, Debug)]
pub struct ViewQuery {
    eye_ecef: DVec3,
    /// Inward normals of the four side planes, which all pass through the eye (ECEF).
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

    /// Whether a point (ECEF) is selected.
    #[must_use]
    pub fn contains(&self, p_ecef: DVec3) -> bool {
        let d = p_ecef - self.eye_ecef;
        let r2 = d.length_squared();
        r2 <= self.max_range_m * self.max_range_m
            && r2 >= self.min_range_m * self.min_range_m
            && self.planes.iter().all(|n| n.dot(d) >= 0.0)
    }
}

impl SelectionFunction<Entry> for &ViewQuery {
    fn should_unpack_parent(&self, envelope: &AABB<[f64; 3]>) -> bool {
        let lo = DVec3::from_array(envelope.lower()) - self.eye_ecef;
        let hi = DVec3::from_array(envelope.upper()) - self.eye_ecef;
        let centre = 0.5 * (lo + hi);
        let half = 0.5 * (hi - lo);
        // Nearest point of the box to the eye, for the range sphere.
        let nearest = DVec3::ZERO.clamp(lo, hi);
        if nearest.length_squared() > self.max_range_m * self.max_range_m {
            return false;
        }
        // Farthest point of the box from the eye, for the inner range.
        let far = lo.abs().max(hi.abs());
        if far.length_squared() < self.min_range_m * self.min_range_m {
            return false;
        }
        // A box lies wholly outside a plane when even its best corner is behind it.
        self.planes.iter().all(|n| n.dot(centre) + n.abs().dot(half) >= 0.0)
    }

    fn should_unpack_leaf(&self, leaf: &Entry) -> bool {
        self.contains(DVec3::from_array(*leaf.geom()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::EulerZyx;
    use crate::camera::Camera;
    use crate::geo::Geodetic;
    use crate::landmarks::{DEFAULT_PRIORITY, LandmarkClass};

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
        let index = LandmarkIndex::new(&all);
        let eye = Geodetic::from_degrees(34.0, -118.0, 100.0);
        let camera = Camera { width_px: 640, height_px: 360, hfov_rad: 40f64.to_radians() };
        for heading in [0.0, 37.0, 90.0, 181.0, 300.0] {
            let view = View::new(eye, EulerZyx::from_degrees(heading, 5.0, 10.0).to_quat(), camera);
            let q = ViewQuery::new(&view, 500.0, 50_000.0, 0.0);
            let mut got = Vec::new();
            index.query(&q, &mut got);
            got.sort_unstable();
            let want: Vec<u32> = (0..all.len() as u32)
                .filter(|&i| q.contains(all[i as usize].position.to_ecef().0))
                .collect();
            assert_eq!(got, want, "heading {heading}");
            assert!(got.len() > 100, "the view sees part of the grid");
        }
    }
}
