//! The landmark database's tree against a linear scan, for landmarks anywhere on earth
//! (clusters on the poles and across the antimeridian, where latitude and longitude
//! neighbours are not ECEF neighbours) and views in any direction; and a packed file
//! answering exactly as the database it was written from.

use proptest::prelude::*;
use proptest::strategy::ValueTree as _;
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::{Camera, View};
use sightline_core::geo::Geodetic;
use sightline_core::landmarks::{
    self, Landmark, LandmarkClass, LandmarkDb, LandmarkSet, ViewQuery,
};

/// A cluster: a centre and a spread, degrees (the poles and the antimeridian as likely
/// as anywhere).
fn centre() -> impl Strategy<Value = (f64, f64)> {
    prop_oneof![
        (-90.0..=90.0f64, -180.0..180.0f64),
        (prop_oneof![Just(89.9), Just(-89.9)], -180.0..180.0f64),
        (-60.0..60.0f64, prop_oneof![Just(179.95), Just(-179.95)]),
    ]
}

fn cloud() -> impl Strategy<Value = Vec<Landmark>> {
    proptest::collection::vec(
        (
            centre(),
            0.001..3.0f64,
            proptest::collection::vec((0.0..1.0f64, 0.0..1.0f64, 0.0..3000.0f64), 1..300),
        ),
        1..5,
    )
    .prop_map(|clusters| {
        let mut all = Vec::new();
        for ((lat0, lon0), spread, points) in clusters {
            for (u, v, h) in points {
                let lat = (lat0 + (u - 0.5) * spread).clamp(-90.0, 90.0);
                let lon = (lon0 + (v - 0.5) * spread + 540.0).rem_euclid(360.0) - 180.0;
                let i = all.len();
                let mut l = Landmark::imported(
                    format!("l{i}"),
                    format!("L{i}"),
                    LandmarkClass::ALL[i % LandmarkClass::ALL.len()],
                    Geodetic::from_degrees(lat, lon, h),
                );
                l.priority = (i % 11) as u8;
                l.uncertainty_m = (i % 7 == 0).then_some(i as f64);
                all.push(l);
            }
        }
        all
    })
}

fn sorted_ids(db: &LandmarkDb, hits: &[u32]) -> Vec<String> {
    let mut ids: Vec<String> = hits.iter().map(|&i| db.id(i).to_owned()).collect();
    ids.sort_unstable();
    ids
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_tree_selects_what_a_scan_selects(
        all in cloud(),
        pick in 0usize..1000,
        (heading, pitch, roll) in (0.0..360.0f64, -89.0..89.0f64, -180.0..180.0f64),
        hfov in 5.0..170.0f64,
        (min_km, max_km) in (0.0..5.0f64, 1.0..2000.0f64),
        margin_deg in 0.0..5.0f64,
    ) {
        let db = LandmarkDb::new(all.clone());
        // The eye beside one of the landmarks, so the view has some in it.
        let near = all[pick % all.len()].position;
        let eye = Geodetic { height_m: near.height_m + 100.0, ..near };
        let camera = Camera { width_px: 800, height_px: 600, hfov_rad: hfov.to_radians() };
        let view = View::new(eye, EulerZyx::from_degrees(heading, pitch, roll).to_quat(), camera);
        for q in [
            ViewQuery::new(&view, min_km * 1000.0, max_km * 1000.0, margin_deg.to_radians()),
            ViewQuery::around(&eye, min_km * 1000.0, max_km * 1000.0),
        ] {
            let mut hits = Vec::new();
            db.query(&q, &mut hits);
            let mut want: Vec<String> = all
                .iter()
                .filter(|l| q.contains(l.position.to_ecef().0))
                .map(|l| l.id.clone())
                .collect();
            want.sort_unstable();
            prop_assert_eq!(sorted_ids(&db, &hits), want);
        }
    }
}

#[test]
fn a_packed_file_answers_as_its_database() {
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let all = cloud().new_tree(&mut runner).expect("a cloud").current();
    let db = LandmarkDb::new(all.clone());
    let dir = std::env::temp_dir().join(format!("landmark-index-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("cloud.sldb");
    let site = LandmarkSet { title: Some("a cloud".into()), ..LandmarkSet::default() };
    landmarks::write_packed(&path, &db, &site).expect("writes");
    // Through the loader every command uses: the database stays packed.
    let set =
        landmarks::load_landmarks(&path, &landmarks::ImportOptions::default()).expect("loads");
    assert!(set.landmarks.is_empty());
    assert_eq!(set.landmark_count(), all.len());
    assert_eq!(set.title.as_deref(), Some("a cloud"));
    let back = set.db();
    assert_eq!(back.iter().collect::<Vec<_>>(), db.iter().collect::<Vec<_>>());
    for l in all.iter().step_by(17) {
        let eye = Geodetic { height_m: l.position.height_m + 10.0, ..l.position };
        let q = ViewQuery::around(&eye, 0.0, 200_000.0);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        db.query(&q, &mut a);
        back.query(&q, &mut b);
        assert_eq!(a, b);
        assert_eq!(set.get(&l.id).as_ref(), Some(l));
    }
    let mut unpacked = set.clone();
    unpacked.unpack();
    assert_eq!(unpacked.landmarks.len(), all.len());
    assert!(unpacked.packed.is_none());
    std::fs::remove_dir_all(&dir).ok();
}
