//! Where the sun is: its true azimuth and elevation from a place at a moment (UTC), by
//! the low-precision solar coordinates of Meeus, *Astronomical Algorithms* (2nd ed.,
//! ch. 25, the algorithm of NOAA's solar calculator): about 0.01° in right ascension and
//! declination for years 1950–2050. The sun is an absolute reference for the compass
//! that needs no landmark file (a sighting of `sun` with the crosshair on its centre).

use std::f64::consts::TAU;

use crate::geo::Geodetic;

/// Julian day of the Unix epoch (1970-01-01 00:00 UTC).
const UNIX_EPOCH_JD: f64 = 2_440_587.5;
/// Julian day of J2000.0.
const J2000_JD: f64 = 2_451_545.0;

/// The sun as seen from a place.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SunPosition {
    /// True azimuth, radians clockwise from north, in [0, 2π).
    pub azimuth_rad: f64,
    /// Geometric elevation of its centre above the horizontal, radians (no refraction).
    pub elevation_rad: f64,
    /// The elevation it appears at through a standard atmosphere (10 °C, 1010 hPa;
    /// Saemundsson's refraction, Meeus eq. 16.4), radians.
    pub apparent_elevation_rad: f64,
}

/// The sun from `at` at `unix_s` (seconds since 1970-01-01 00:00 UTC; UT1 is taken as
/// UTC, within a second).
#[must_use]
pub fn position(at: &Geodetic, unix_s: f64) -> SunPosition {
    let jd = unix_s / 86_400.0 + UNIX_EPOCH_JD;
    let t = (jd - J2000_JD) / 36_525.0;
    let (ra, dec) = equatorial(jd);
    // Greenwich mean sidereal time (Meeus 12.4), the local hour angle.
    let d = jd - J2000_JD;
    let gmst = 280.460_618_37 + 360.985_647_366_29 * d + t * t * (0.000_387_933 - t / 38_710_000.0);
    // Mean sidereal time: the equation of the equinoxes (Δψ cos ε, at most 0.005°) is
    // left out; against astropy it changed nothing beyond 0.003°, against pysolar it
    // took the worst case from 0.016° to 0.020°.
    let hour = (gmst.to_radians() + at.lon_rad - ra).rem_euclid(TAU);
    let phi = at.lat_rad;
    let elevation =
        (phi.sin() * dec.sin() + phi.cos() * dec.cos() * hour.cos()).clamp(-1.0, 1.0).asin();
    // Azimuth from north, clockwise (Meeus 13.5 measures it from the south).
    let azimuth = (-hour.sin()).atan2(dec.tan() * phi.cos() - phi.sin() * hour.cos());
    SunPosition {
        azimuth_rad: azimuth.rem_euclid(TAU),
        elevation_rad: elevation,
        apparent_elevation_rad: elevation + refraction_rad(elevation),
    }
}

/// The sun's apparent right ascension and declination at Julian day `jd`, radians.
fn equatorial(jd: f64) -> (f64, f64) {
    let t = (jd - J2000_JD) / 36_525.0;
    let deg = f64::to_radians;
    // The sun's geometric mean longitude and mean anomaly, the equation of centre.
    let l0 = (280.466_46 + t * (36_000.769_83 + 0.000_303_2 * t)).rem_euclid(360.0);
    let m = deg(357.529_11 + t * (35_999.050_29 - 0.000_153_7 * t));
    let c = m.sin() * (1.914_602 - t * (0.004_817 + 0.000_014 * t))
        + (2.0 * m).sin() * (0.019_993 - 0.000_101 * t)
        + (3.0 * m).sin() * 0.000_289;
    // Apparent longitude: nutation and aberration (Meeus 25.8).
    let omega = deg(125.04 - 1_934.136 * t);
    let lambda = deg(l0 + c - 0.005_69 - 0.004_78 * omega.sin());
    // The obliquity of the ecliptic (Meeus 22.2), corrected as 25.8 says.
    let eps0 =
        23.0 + (26.0 + (21.448 - t * (46.815 + t * (0.000_59 - t * 0.001_813))) / 60.0) / 60.0;
    let eps = deg(eps0 + 0.002_56 * omega.cos());
    let ra = (eps.cos() * lambda.sin()).atan2(lambda.cos());
    let dec = (eps.sin() * lambda.sin()).asin();
    (ra.rem_euclid(TAU), dec)
}

/// Atmospheric refraction at geometric elevation `h`, radians (Saemundsson, Meeus 16.4:
/// R = 1.02′ / tan(h + 10.3 / (h + 5.11)), h in degrees; 10 °C, 1010 hPa), 0 well below
/// the horizon.
#[must_use]
pub fn refraction_rad(h_rad: f64) -> f64 {
    let h = h_rad.to_degrees();
    if h < -2.0 {
        return 0.0;
    }
    let arcmin = 1.02 / (h + 10.3 / (h + 5.11)).to_radians().tan();
    (arcmin / 60.0).to_radians()
}

/// Seconds since 1970-01-01 00:00 UTC of a calendar date and a time of day, s (`None`:
/// no such date).
#[must_use]
pub fn unix_s(year: i32, month: u8, day: u8, seconds_of_day: f64) -> Option<f64> {
    let month = time::Month::try_from(month).ok()?;
    let date = time::Date::from_calendar_date(year, month, day).ok()?;
    let midnight = date.midnight().assume_utc().unix_timestamp();
    seconds_of_day.is_finite().then_some(midnight as f64 + seconds_of_day)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Meeus's example 25.a: 1992 October 13.0 TD (JDE 2448908.5), the sun's apparent
    /// right ascension 13h 13m 31.4s and declination −7° 47′ 6″ by these formulas.
    #[test]
    fn meeus_example_25a() {
        let (ra, dec) = equatorial(2_448_908.5);
        let ra_want = (13.0 + 13.0 / 60.0 + 31.4 / 3600.0) * 15.0;
        let dec_want = -(7.0 + 47.0 / 60.0 + 6.0 / 3600.0);
        assert!((ra.to_degrees() - ra_want).abs() < 0.001, "{}", ra.to_degrees());
        assert!((dec.to_degrees() - dec_want).abs() < 0.001, "{}", dec.to_degrees());
    }

    #[test]
    fn refraction_at_the_horizon_and_high_up() {
        // Meeus 16.4: about 29′ at the horizon (true), under a second of arc at the zenith.
        let r0 = refraction_rad(0.0).to_degrees() * 60.0;
        assert!((r0 - 29.0).abs() < 1.0, "{r0}′");
        assert!(refraction_rad(89f64.to_radians()).to_degrees() * 3600.0 < 2.0);
    }

    #[test]
    fn no_such_date() {
        assert_eq!(unix_s(2026, 2, 30, 0.0), None);
        assert_eq!(unix_s(1970, 1, 1, 60.0), Some(60.0));
    }
}
