//! Sightline's geodesy against reference vectors from independent libraries
//! (`tests/fixtures/geo`: pymap3d 3.2.0 for WGS84, pygeomag 1.1.0 for WMM2025).

use serde_json::Value;
use sightline_core::geo::{self, CalendarDate, Ecef, Geodetic, LocalNed};

fn vectors() -> Value {
    let text = include_str!("../../../tests/fixtures/geo/vectors.json");
    serde_json::from_str(text).expect("vectors.json parses")
}

fn f(row: &Value, key: &str) -> f64 {
    row[key].as_f64().unwrap_or_else(|| panic!("{key} in {row}"))
}

/// The tolerance for positions: 1 mm.
const MM: f64 = 1e-3;
/// The tolerance for angles: 1e-9 degrees (~0.1 mm on the earth's surface).
const NANO_DEG: f64 = 1e-9;

/// Differences of ECEF coordinates (~6.4e6 m) carry ~1e-9 m of rounding (one ulp is
/// 9e-10 m), so an angle to a target `range_m` away is good to about 2e-9 m / range: for
/// the fixture's 1–10 m targets that exceeds 1e-9°. The angle tolerance grows by that.
fn angle_tol_deg(range_m: f64) -> f64 {
    NANO_DEG + (2e-9 / range_m).to_degrees()
}

#[test]
fn geodetic_to_ecef_matches_pymap3d_to_a_millimetre() {
    let v = vectors();
    let rows = v["geodetic_ecef"].as_array().expect("array");
    assert!(rows.len() >= 50);
    for row in rows {
        let g = Geodetic::from_degrees(f(row, "lat_deg"), f(row, "lon_deg"), f(row, "h_m"));
        let e = g.to_ecef().0;
        let want = glam::DVec3::new(f(row, "x_m"), f(row, "y_m"), f(row, "z_m"));
        assert!((e - want).abs().max_element() < MM, "{row}: got {e}");
    }
}

#[test]
fn ecef_to_geodetic_matches_pymap3d_to_1e_9_degrees() {
    let v = vectors();
    for row in v["geodetic_ecef"].as_array().expect("array") {
        let p = Ecef(glam::DVec3::new(f(row, "x_m"), f(row, "y_m"), f(row, "z_m")));
        let g = p.to_geodetic();
        let (lat, lon) = (f(row, "lat_deg"), f(row, "lon_deg"));
        assert!((g.lat_deg() - lat).abs() < NANO_DEG, "{row}: lat {}", g.lat_deg());
        if lat.abs() < 89.99 {
            let dlon = (g.lon_deg() - lon + 540.0).rem_euclid(360.0) - 180.0;
            assert!(dlon.abs() < NANO_DEG, "{row}: lon {}", g.lon_deg());
        }
        assert!((g.height_m - f(row, "h_m")).abs() < MM, "{row}: h {}", g.height_m);
    }
}

#[test]
fn ned_matches_pymap3d_to_a_millimetre() {
    let v = vectors();
    let rows = v["ned"].as_array().expect("array");
    assert!(rows.len() >= 50);
    for row in rows {
        let frame = LocalNed::new(Geodetic::from_degrees(
            f(row, "lat0_deg"),
            f(row, "lon0_deg"),
            f(row, "h0_m"),
        ));
        let target = Geodetic::from_degrees(f(row, "lat_deg"), f(row, "lon_deg"), f(row, "h_m"));
        let ned = frame.to_ned(&target);
        let want = glam::DVec3::new(f(row, "n_m"), f(row, "e_m"), f(row, "d_m"));
        assert!((ned - want).abs().max_element() < MM, "{row}: got {ned}");
        // And back.
        let back = frame.to_geodetic(ned);
        assert!((back.lat_deg() - target.lat_deg()).abs() < NANO_DEG);
        assert!((back.height_m - target.height_m).abs() < MM);
    }
}

#[test]
fn bearing_elevation_range_match_pymap3d_aer() {
    let v = vectors();
    for row in v["aer"].as_array().expect("array") {
        let frame = LocalNed::new(Geodetic::from_degrees(
            f(row, "lat0_deg"),
            f(row, "lon0_deg"),
            f(row, "h0_m"),
        ));
        let target = Geodetic::from_degrees(f(row, "lat_deg"), f(row, "lon_deg"), f(row, "h_m"));
        // pymap3d's elevation is geometric: compare with refraction off.
        let obs = frame.observe(&target, 0.0);
        let range = f(row, "range_m");
        let tol = angle_tol_deg(range);
        let daz =
            (obs.bearing_rad.to_degrees() - f(row, "az_deg") + 540.0).rem_euclid(360.0) - 180.0;
        assert!(daz.abs() < tol, "{row}: az {} (tol {tol:e})", obs.bearing_rad.to_degrees());
        assert!(
            (obs.elevation_rad.to_degrees() - f(row, "el_deg")).abs() < tol,
            "{row}: el {}",
            obs.elevation_rad.to_degrees()
        );
        assert!((obs.range_m - range).abs() < MM, "{row}: range {}", obs.range_m);
    }
}

#[test]
fn declination_matches_pygeomag_wmm2025() {
    let v = vectors();
    let rows = v["declination"].as_array().expect("array");
    let mut worst: f64 = 0.0;
    for row in rows {
        let year_f = f(row, "decimal_year");
        let year = year_f.floor() as i32;
        let days = if time::util::is_leap_year(year) { 366.0 } else { 365.0 };
        let ordinal_day = ((year_f - f64::from(year)) * days).floor() as u16 + 1;
        let at = Geodetic::from_degrees(f(row, "lat_deg"), f(row, "lon_deg"), f(row, "h_m"));
        let d = geo::declination_rad(&at, CalendarDate { year, ordinal_day })
            .unwrap_or_else(|e| panic!("{row}: {e}"))
            .to_degrees();
        let err = (d - f(row, "decl_deg")).abs();
        worst = worst.max(err);
        // The crate computes in f32 and by whole days; the model's own uncertainty is
        // ~0.3–0.5° (WMM2025 report, table 4), so 0.01° is far inside what matters.
        assert!(err < 0.01, "{row}: got {d}");
    }
    eprintln!("declination: worst difference to pygeomag {worst:.2e}°");
}
