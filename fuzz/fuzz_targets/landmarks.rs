//! Landmark files from elsewhere (Overpass JSON, GPX, KML): any text must load or be
//! refused with an error, never panic; whatever loads is in range and writes out as
//! GPX and KML that load back with as many landmarks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sightline_core::landmarks::{self, ImportOptions};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let options = ImportOptions { lang: Some("de".into()), ..ImportOptions::default() };
    for set in [
        landmarks::parse_overpass(text, "fuzz.json", &options),
        landmarks::parse_gpx(text, "fuzz.gpx"),
        landmarks::parse_kml(text, "fuzz.kml"),
    ]
    .into_iter()
    .flatten()
    {
        for l in &set.landmarks {
            assert!(l.position.lat_deg().abs() <= 90.0 && l.position.lon_deg().abs() <= 180.0);
            assert!(l.position.height_m.is_finite());
        }
        let n = set.landmarks.len() + set.standpoints.len();
        for back in [
            landmarks::parse_gpx(&landmarks::to_gpx(&set), "back.gpx"),
            landmarks::parse_kml(&landmarks::to_kml(&set), "back.kml"),
        ] {
            let back = back.expect("our own GPX and KML load");
            assert_eq!(back.landmarks.len() + back.standpoints.len(), n);
        }
    }
});
