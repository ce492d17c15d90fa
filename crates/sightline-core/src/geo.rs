//! Geodesy: WGS84 geodetic ↔ ECEF ↔ local NED, what a standpoint sees of a far point
//! (bearing, elevation with earth curvature and refraction, range), and magnetic
//! declination from the World Magnetic Model.
//!
//! Owns the earth model and nothing else: no cameras, no landmarks, no sensors.
//! Heights are metres above mean sea level (DESIGN.md) and are used as ellipsoidal heights:
//! the geoid undulation is nearly constant over the tens of kilometres between a user and
//! the landmarks they look at, so treating both heights alike moves a far landmark's
//! elevation by far less than the tracker's error.

use glam::{DMat3, DVec3};

/// WGS84 semi-major axis, metres (NIMA TR8350.2, table 3.1).
pub const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening (NIMA TR8350.2, table 3.1).
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS84 semi-minor axis, metres.
pub const WGS84_B_M: f64 = WGS84_A_M * (1.0 - WGS84_F);
/// First eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// Mean earth radius used for curvature and refraction, metres (IUGG R1).
pub const EARTH_MEAN_RADIUS_M: f64 = 6_371_008.8;
/// Standard terrestrial refraction coefficient: the ray's curvature as a fraction of the
/// earth's. 0.13 is the classic surveying value (Gauss; e.g. Bomford, *Geodesy*).
pub const STANDARD_REFRACTION_K: f64 = 0.13;

/// A position on or near the earth: WGS84 latitude and longitude, height above sea level.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geodetic {
    /// Geodetic latitude, radians, north positive.
    pub lat_rad: f64,
    /// Longitude, radians, east positive.
    pub lon_rad: f64,
    /// Height, metres (above mean sea level; see the module docs).
    pub height_m: f64,
}

/// A point in earth-centred, earth-fixed coordinates, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ecef(pub DVec3);

impl Geodetic {
    /// A position from degrees and metres, as files and the command line give it.
    #[must_use]
    pub fn from_degrees(lat_deg: f64, lon_deg: f64, height_m: f64) -> Self {
        Self { lat_rad: lat_deg.to_radians(), lon_rad: lon_deg.to_radians(), height_m }
    }

    /// Latitude in degrees.
    #[must_use]
    pub fn lat_deg(&self) -> f64 {
        self.lat_rad.to_degrees()
    }

    /// Longitude in degrees.
    #[must_use]
    pub fn lon_deg(&self) -> f64 {
        self.lon_rad.to_degrees()
    }

    /// Whether the values are finite and the latitude lies within ±90°.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.lat_rad.is_finite()
            && self.lon_rad.is_finite()
            && self.height_m.is_finite()
            && self.lat_rad.abs() <= std::f64::consts::FRAC_PI_2
    }

    /// The same place in ECEF.
    #[must_use]
    pub fn to_ecef(&self) -> Ecef {
        let (sin_lat, cos_lat) = self.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = self.lon_rad.sin_cos();
        let n = prime_vertical_radius_m(sin_lat);
        let r = (n + self.height_m) * cos_lat;
        Ecef(DVec3::new(r * cos_lon, r * sin_lon, (n * (1.0 - WGS84_E2) + self.height_m) * sin_lat))
    }

    /// The outward ellipsoid normal ("up") here, in ECEF.
    #[must_use]
    pub fn up_in_ecef(&self) -> DVec3 {
        let (sin_lat, cos_lat) = self.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = self.lon_rad.sin_cos();
        DVec3::new(cos_lat * cos_lon, cos_lat * sin_lon, sin_lat)
    }
}

/// Radius of curvature in the prime vertical, N(φ).
fn prime_vertical_radius_m(sin_lat: f64) -> f64 {
    WGS84_A_M / (1.0 - WGS84_E2 * sin_lat * sin_lat).sqrt()
}

impl Ecef {
    /// The geodetic position of this point.
    ///
    /// Bowring's parametric-latitude iteration (Bowring 1976), run to convergence: one
    /// step is already sub-millimetre on the earth's surface, three reach double precision
    /// from the centre of the earth to geostationary height. Height by the formula that
    /// stays well conditioned at the poles and the equator alike.
    #[must_use]
    pub fn to_geodetic(&self) -> Geodetic {
        let DVec3 { x, y, z } = self.0;
        let p = x.hypot(y);
        let lon_rad = y.atan2(x);
        let ep2 = WGS84_E2 / (1.0 - WGS84_E2);
        let mut beta = z.atan2((1.0 - WGS84_F) * p);
        let mut lat_rad = 0.0;
        for _ in 0..5 {
            let (sin_b, cos_b) = beta.sin_cos();
            lat_rad = (z + ep2 * WGS84_B_M * sin_b.powi(3))
                .atan2(p - WGS84_E2 * WGS84_A_M * cos_b.powi(3));
            let next = ((1.0 - WGS84_F) * lat_rad.sin()).atan2(lat_rad.cos());
            let done = (next - beta).abs() < 1e-15;
            beta = next;
            if done {
                break;
            }
        }
        let (sin_lat, cos_lat) = lat_rad.sin_cos();
        let n = prime_vertical_radius_m(sin_lat);
        let height_m = p * cos_lat + (z + WGS84_E2 * n * sin_lat) * sin_lat - n;
        Geodetic { lat_rad, lon_rad, height_m }
    }
}

/// A local north-east-down frame with its origin at a standpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocalNed {
    /// The standpoint.
    pub origin: Geodetic,
    /// The standpoint in ECEF.
    pub origin_ecef: Ecef,
    /// Rotates ECEF vectors into NED (rows: north, east, down in ECEF).
    pub ned_from_ecef: DMat3,
}

impl LocalNed {
    /// The NED frame at `origin`.
    #[must_use]
    pub fn new(origin: Geodetic) -> Self {
        let (sin_lat, cos_lat) = origin.lat_rad.sin_cos();
        let (sin_lon, cos_lon) = origin.lon_rad.sin_cos();
        let north = DVec3::new(-sin_lat * cos_lon, -sin_lat * sin_lon, cos_lat);
        let east = DVec3::new(-sin_lon, cos_lon, 0.0);
        let down = DVec3::new(-cos_lat * cos_lon, -cos_lat * sin_lon, -sin_lat);
        Self {
            origin,
            origin_ecef: origin.to_ecef(),
            ned_from_ecef: DMat3::from_cols(north, east, down).transpose(),
        }
    }

    /// An ECEF point as a vector from the origin, in NED metres.
    #[must_use]
    pub fn ned_from_ecef_point(&self, p: Ecef) -> DVec3 {
        self.ned_from_ecef * (p.0 - self.origin_ecef.0)
    }

    /// A geodetic position as a vector from the origin, in NED metres.
    #[must_use]
    pub fn to_ned(&self, p: &Geodetic) -> DVec3 {
        self.ned_from_ecef_point(p.to_ecef())
    }

    /// A NED vector from the origin back to a geodetic position.
    #[must_use]
    pub fn to_geodetic(&self, p_in_ned: DVec3) -> Geodetic {
        Ecef(self.origin_ecef.0 + self.ned_from_ecef.transpose() * p_in_ned).to_geodetic()
    }

    /// What the standpoint sees of `target`, with refraction coefficient `refraction_k`
    /// (use [`STANDARD_REFRACTION_K`]; 0 for the bare geometry).
    #[must_use]
    pub fn observe(&self, target: &Geodetic, refraction_k: f64) -> Observation {
        let p_in_ned = self.to_ned(target);
        Observation::from_ned(p_in_ned, central_angle_rad(&self.origin, target), refraction_k)
    }
}

/// The angle at the earth's centre between two positions' ellipsoid normals, radians: the
/// earth curvature between them (ground distance / radius on a sphere).
#[must_use]
pub fn central_angle_rad(a: &Geodetic, b: &Geodetic) -> f64 {
    let (ua, ub) = (a.up_in_ecef(), b.up_in_ecef());
    ua.cross(ub).length().atan2(ua.dot(ub))
}

/// The sine and cosine of the refraction lift δ = kθ/2 for a central angle θ given by
/// its sine and cosine (a cross and a dot product of the two normals). A frame needs it
/// for thousands of landmarks, nearly all with θ under 0.1 rad (640 km): there the
/// series for asin θ (to θ⁷) and for sin δ and cos δ stand in for `atan2` and `sin_cos`,
/// within 10⁻¹⁰ rad of them; libm elsewhere.
#[must_use]
pub fn refraction_lift_sin_cos(sin_theta: f64, cos_theta: f64, refraction_k: f64) -> (f64, f64) {
    if sin_theta < 0.1 && cos_theta > 0.0 {
        let s2 = sin_theta * sin_theta;
        let theta = sin_theta * (1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * 5.0 / 112.0)));
        let d = 0.5 * refraction_k * theta;
        if d.abs() < 0.05 {
            let d2 = d * d;
            return (d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0)), 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0));
        }
    }
    (0.5 * refraction_k * sin_theta.atan2(cos_theta)).sin_cos()
}

/// Bearing, elevation and range of a far point from a standpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Observation {
    /// Azimuth of the line of sight, radians clockwise from true north, in [0, 2π).
    pub bearing_rad: f64,
    /// Geometric elevation above the local horizon (ellipsoid normal), radians. Computed
    /// through ECEF, so it already contains the earth's curvature exactly.
    pub geometric_elevation_rad: f64,
    /// Apparent elevation: geometric plus standard refraction, radians. What the eye
    /// sees and where a label belongs.
    pub elevation_rad: f64,
    /// Slant range, metres.
    pub range_m: f64,
    /// Unit line of sight in NED, refraction included (apparent direction).
    pub apparent_direction_ned: DVec3,
}

impl Observation {
    /// From the target's NED vector and the central angle between the two points.
    ///
    /// Refraction bends the ray in its vertical plane with a curvature k/R, so the target
    /// appears raised by k·θ/2 where θ is the central angle (Bomford; the same term that
    /// turns the curvature-and-refraction correction (1 − k)·d²/2R in levelling).
    #[must_use]
    pub fn from_ned(p_in_ned: DVec3, central_angle_rad: f64, refraction_k: f64) -> Self {
        let range_m = p_in_ned.length();
        let horizontal_m = p_in_ned.x.hypot(p_in_ned.y);
        let mut bearing_rad = p_in_ned.y.atan2(p_in_ned.x);
        if bearing_rad < 0.0 {
            bearing_rad += std::f64::consts::TAU;
        }
        let geometric_elevation_rad = (-p_in_ned.z).atan2(horizontal_m);
        let elevation_rad = geometric_elevation_rad + 0.5 * refraction_k * central_angle_rad;
        let (sin_b, cos_b) = bearing_rad.sin_cos();
        let (sin_e, cos_e) = elevation_rad.sin_cos();
        Self {
            bearing_rad,
            geometric_elevation_rad,
            elevation_rad,
            range_m,
            apparent_direction_ned: DVec3::new(cos_e * cos_b, cos_e * sin_b, -sin_e),
        }
    }
}

/// Depression of the visible sea horizon below the local horizontal for an eye `height_m`
/// above the sea, with refraction `refraction_k`, radians: acos(R'/(R'+h)) with the
/// effective radius R' = R/(1 − k).
#[must_use]
pub fn horizon_dip_rad(height_m: f64, refraction_k: f64) -> f64 {
    if height_m <= 0.0 {
        return 0.0;
    }
    let r = EARTH_MEAN_RADIUS_M / (1.0 - refraction_k);
    (r / (r + height_m)).acos()
}

/// Distance to the visible sea horizon from `height_m` above the sea, with refraction
/// `refraction_k`, metres: √(2R'h + h²), R' = R/(1 − k). Zero at or below sea level.
/// Two points farther apart than the sum of their horizon distances cannot see each
/// other over the sea.
#[must_use]
pub fn horizon_distance_m(height_m: f64, refraction_k: f64) -> f64 {
    if height_m <= 0.0 {
        return 0.0;
    }
    let r = EARTH_MEAN_RADIUS_M / (1.0 - refraction_k);
    (2.0 * r * height_m + height_m * height_m).sqrt()
}

/// A day for the magnetic model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CalendarDate {
    /// Year, e.g. 2026.
    pub year: i32,
    /// Day of the year, 1 = 1 January.
    pub ordinal_day: u16,
}

impl CalendarDate {
    /// Today, by the system clock (UTC).
    #[must_use]
    pub fn today() -> Self {
        let now = time::OffsetDateTime::now_utc();
        Self { year: now.year(), ordinal_day: now.ordinal() }
    }

    /// The date as a decimal year (mid-day), as WMM tables quote it.
    #[must_use]
    pub fn decimal_year(&self) -> f64 {
        let days = if time::util::is_leap_year(self.year) { 366.0 } else { 365.0 };
        f64::from(self.year) + (f64::from(self.ordinal_day) - 0.5) / days
    }
}

/// Why the magnetic model could not answer.
#[derive(Debug, thiserror::Error)]
pub enum DeclinationError {
    /// The day does not exist.
    #[error("invalid date {year}-{ordinal_day:03}")]
    InvalidDate {
        /// Year asked for.
        year: i32,
        /// Day of the year asked for.
        ordinal_day: u16,
    },
    /// WMM refused: date outside its epochs, height or latitude out of range.
    #[error("World Magnetic Model: {0}")]
    Model(#[from] world_magnetic_model::Error),
}

/// Magnetic declination (true heading minus magnetic heading, east positive) at a place
/// and date, radians, from WMM2025 (WMM2020 before 2025), as bundled in the
/// `world_magnetic_model` crate.
pub fn declination_rad(at: &Geodetic, date: CalendarDate) -> Result<f64, DeclinationError> {
    use world_magnetic_model::uom::si::angle::{degree, radian};
    use world_magnetic_model::uom::si::f32::{Angle, Length};
    use world_magnetic_model::uom::si::length::meter;
    let day =
        world_magnetic_model::time::Date::from_ordinal_date(date.year, date.ordinal_day).map_err(
            |_| DeclinationError::InvalidDate { year: date.year, ordinal_day: date.ordinal_day },
        )?;
    let field = world_magnetic_model::GeomagneticField::new(
        Length::new::<meter>(at.height_m as f32),
        Angle::new::<degree>(at.lat_deg() as f32),
        Angle::new::<degree>(at.lon_deg() as f32),
        day,
    )?;
    Ok(f64::from(field.declination().get::<radian>()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_through_ecef_is_exact_to_a_micrometre() {
        for &(lat, lon, h) in &[
            (0.0, 0.0, 0.0),
            (89.999_999, 10.0, 100.0),
            (-90.0, 0.0, 0.0),
            (34.04, -118.69, 150.0),
            (-45.0, 179.999, -400.0),
            (60.0, 30.0, 36_000_000.0),
        ] {
            let g = Geodetic::from_degrees(lat, lon, h);
            let back = g.to_ecef().to_geodetic();
            assert!((back.lat_deg() - lat).abs() < 1e-11, "{lat} {lon} {h}: {back:?}");
            if lat.abs() < 90.0 {
                assert!((back.lon_deg() - lon).abs() < 1e-11);
            }
            assert!((back.height_m - h).abs() < 1e-6, "{lat} {lon} {h}: {back:?}");
        }
    }

    #[test]
    fn ned_axes_point_where_their_names_say() {
        let frame = LocalNed::new(Geodetic::from_degrees(34.0, -118.0, 0.0));
        let north = frame.to_ned(&Geodetic::from_degrees(34.001, -118.0, 0.0));
        let east = frame.to_ned(&Geodetic::from_degrees(34.0, -117.999, 0.0));
        let up = frame.to_ned(&Geodetic::from_degrees(34.0, -118.0, 10.0));
        assert!(north.x > 100.0 && north.y.abs() < 1e-6);
        assert!(east.y > 80.0 && east.x.abs() < 0.01);
        assert!((up.z + 10.0).abs() < 1e-9);
    }

    #[test]
    fn the_refraction_lift_series_agree_with_libm() {
        // θ from 0 to past the series' range (0.1 rad), k from a sinking mirage (-2) to
        // ducting (0.9), each against atan2 and sin_cos.
        for i in 0..=400 {
            let theta = f64::from(i) * 0.0005;
            for k in [-2.0, -0.5, 0.0, 0.13, STANDARD_REFRACTION_K, 0.5, 0.9] {
                let (s, c) = refraction_lift_sin_cos(theta.sin(), theta.cos(), k);
                let (ws, wc) = (0.5 * k * theta).sin_cos();
                assert!((s - ws).abs() < 1e-10 && (c - wc).abs() < 1e-10, "θ {theta}, k {k}");
            }
        }
        // Behind the earth's quarter (cos θ < 0): libm.
        let (s, _) = refraction_lift_sin_cos(0.05, -0.99875, 0.13);
        assert!((s - (0.065 * 0.05f64.atan2(-0.99875)).sin()).abs() < 1e-15);
    }

    #[test]
    fn refraction_raises_far_points_by_k_theta_over_two() {
        let eye = Geodetic::from_degrees(34.0, -118.0, 100.0);
        let frame = LocalNed::new(eye);
        let far = Geodetic::from_degrees(34.5, -118.0, 1000.0);
        let bare = frame.observe(&far, 0.0);
        let seen = frame.observe(&far, STANDARD_REFRACTION_K);
        let theta = central_angle_rad(&eye, &far);
        // 0.5° of latitude is ~55 km: θ ≈ 55.5 km / 6371 km.
        assert!((theta - 0.5_f64.to_radians()).abs() < 0.01_f64.to_radians());
        assert!(
            (seen.elevation_rad - bare.elevation_rad - 0.065 * theta).abs() < 1e-15,
            "refraction term"
        );
        assert!((bare.elevation_rad - bare.geometric_elevation_rad).abs() < 1e-18);
        // Curvature alone: a point at the eye's height 55 km away lies below the horizon by
        // about θ/2 (the chord's angle), ~0.25°.
        let level = frame.observe(&Geodetic::from_degrees(34.5, -118.0, 100.0), 0.0);
        assert!((level.elevation_rad + theta / 2.0).abs() < 1e-5);
    }

    #[test]
    fn curvature_and_refraction_match_the_surveyors_table() {
        // Levelling tables give the combined curvature-and-refraction drop of a level
        // sight as c = 0.0675 m per km² (k ≈ 0.14; e.g. US Army FM 5-233, ch. 4); with
        // k = 0.13 it is (1 − k)/(2R) = 0.0683 m/km². A target at the eye's height 10 km
        // away must appear that far below the horizontal.
        let eye = Geodetic::from_degrees(38.0, -76.4, 10.0);
        let frame = LocalNed::new(eye);
        let target = frame.to_geodetic(glam::DVec3::new(10_000.0, 0.0, 0.0));
        let level = Geodetic { height_m: 10.0, ..target };
        let obs = frame.observe(&level, STANDARD_REFRACTION_K);
        let drop_m = -obs.elevation_rad * 10_000.0;
        assert!((drop_m / 100.0 - 0.0683).abs() < 0.0683 * 0.01, "{drop_m} m over 10 km");
        assert!((drop_m / 100.0 - 0.0675).abs() < 0.0675 * 0.02);
        // The navigator's distance to the horizon with refraction (Bowditch, *American
        // Practical Navigator*, table 12): 2.07 nmi × √h(m) = 3.83 km × √h(m).
        let d = horizon_distance_m(100.0, STANDARD_REFRACTION_K);
        assert!((d / 1000.0 - 3.83 * 10.0).abs() < 0.2, "{d}");
    }

    #[test]
    fn horizon_dip_from_a_150_m_patio_is_about_0_37_degrees() {
        // Navigator's rule: dip ≈ 1.76' × √h(m) with standard refraction → 21.6' = 0.36°.
        let dip = horizon_dip_rad(150.0, STANDARD_REFRACTION_K).to_degrees();
        assert!((dip - 1.76 / 60.0 * 150f64.sqrt()).abs() < 0.01, "{dip}");
    }

    #[test]
    fn declination_rejects_dates_outside_the_model() {
        let at = Geodetic::from_degrees(34.0, -118.7, 0.0);
        assert!(declination_rad(&at, CalendarDate { year: 1999, ordinal_day: 60 }).is_err());
        let d = declination_rad(&at, CalendarDate { year: 2026, ordinal_day: 100 })
            .expect("2026 lies in WMM2025");
        // NOAA's calculator gives about +11.5° (east) at Malibu in 2026.
        assert!((d.to_degrees() - 11.5).abs() < 1.0, "{}", d.to_degrees());
    }
}
