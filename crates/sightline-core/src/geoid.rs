//! The EGM96 geoid: how far mean sea level lies above the WGS84 ellipsoid, N(φ, λ). Our
//! heights are above sea level (DESIGN.md); GPS's and Cursor-on-Target's (`hae`) are
//! above the ellipsoid: h_ellipsoid = h_sea + N.
//!
//! The grid is NGA's 15′ one (721 × 1440 heights, from PROJ's `egm96_15.gtx`, public
//! domain: `assets/geoid`), 0.9 MB in the binary, decoded on first use; bilinear between
//! its nodes, as NGA's own interpolator does. Checked against the `egm96` crate's
//! spherical-harmonic synthesis of the model to degree 360 (tests/geoid.rs).

use std::io::Read as _;
use std::sync::OnceLock;

const ROWS: usize = 721;
const COLS: usize = 1440;
const STEP_DEG: f64 = 0.25;

static GRID: &[u8] = include_bytes!("../../../assets/geoid/egm96-15.bin.gz");

/// The grid in centimetres, row 0 at 90° S, column 0 at 180° W.
fn grid() -> &'static [i16] {
    static CELLS: OnceLock<Vec<i16>> = OnceLock::new();
    CELLS.get_or_init(|| {
        let mut bytes = Vec::with_capacity(2 * ROWS * COLS);
        // The asset is the build's own: if it did not decode the build is broken, and
        // every test of this module says so; the geoid then reads 0 (the ellipsoid).
        if flate2::read::GzDecoder::new(GRID).read_to_end(&mut bytes).is_err()
            || bytes.len() != 2 * ROWS * COLS
        {
            return vec![0; ROWS * COLS];
        }
        let mut cells = Vec::with_capacity(ROWS * COLS);
        for row in bytes.chunks_exact(2 * COLS) {
            let mut v = 0i16;
            for d in row.chunks_exact(2) {
                v = v.wrapping_add(i16::from_le_bytes([d[0], d[1]]));
                cells.push(v);
            }
        }
        cells
    })
}

/// EGM96's geoid height N at a latitude and longitude (degrees), metres: sea level is
/// N above the ellipsoid. `None` for a latitude outside ±90° or a value that is not finite.
#[must_use]
pub fn undulation_m(lat_deg: f64, lon_deg: f64) -> Option<f64> {
    if !(lat_deg.is_finite() && lon_deg.is_finite() && (-90.0..=90.0).contains(&lat_deg)) {
        return None;
    }
    let g = grid();
    let y = ((lat_deg + 90.0) / STEP_DEG).min((ROWS - 1) as f64);
    let x = (lon_deg + 180.0).rem_euclid(360.0) / STEP_DEG;
    let (r0, c0) = (y.floor() as usize, x.floor() as usize % COLS);
    let (r1, c1) = ((r0 + 1).min(ROWS - 1), (c0 + 1) % COLS);
    let (fy, fx) = (y - y.floor(), x - x.floor());
    let at = |r: usize, c: usize| f64::from(g[r * COLS + c]) / 100.0;
    let south = at(r0, c0) * (1.0 - fx) + at(r0, c1) * fx;
    let north = at(r1, c0) * (1.0 - fx) + at(r1, c1) * fx;
    Some(south * (1.0 - fy) + north * fy)
}

/// A height above the ellipsoid turned into one above sea level there.
#[must_use]
pub fn sea_level_height_m(lat_deg: f64, lon_deg: f64, ellipsoid_height_m: f64) -> Option<f64> {
    undulation_m(lat_deg, lon_deg).map(|n| ellipsoid_height_m - n)
}

/// A height above sea level turned into one above the ellipsoid there.
#[must_use]
pub fn ellipsoid_height_m(lat_deg: f64, lon_deg: f64, sea_level_height_m: f64) -> Option<f64> {
    undulation_m(lat_deg, lon_deg).map(|n| sea_level_height_m + n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_decodes_and_wraps_at_the_antimeridian() {
        assert_eq!(grid().len(), ROWS * COLS);
        assert!(grid().iter().any(|&v| v != 0));
        // Both sides of 180° are one place.
        let (w, e) = (undulation_m(10.0, -180.0), undulation_m(10.0, 180.0));
        assert!((w.expect("w") - e.expect("e")).abs() < 1e-9);
        let just = undulation_m(10.0, 179.999).expect("just west");
        assert!((just - w.expect("w")).abs() < 0.05);
        // The poles: every longitude the same node row.
        let n = undulation_m(90.0, 0.0).expect("pole");
        assert!((undulation_m(90.0, 123.0).expect("pole") - n).abs() < 1e-9);
        assert_eq!(undulation_m(91.0, 0.0), None);
        assert_eq!(undulation_m(f64::NAN, 0.0), None);
    }

    #[test]
    fn heights_convert_both_ways() {
        let h = ellipsoid_height_m(34.0, -118.7, 100.0).expect("in range");
        assert!((sea_level_height_m(34.0, -118.7, h).expect("in range") - 100.0).abs() < 1e-9);
    }
}
