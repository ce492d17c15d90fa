//! Cooperative triangulation (issue 18, item 3): where two or more members' lines of
//! sight to the same thing cross, and how well that is known.
//!
//! Each sighting is a ray from its member's position along an azimuth and an elevation,
//! each angle with its standard error. The point is the weighted least-squares point of
//! the rays in ECEF: each ray contributes its two directions across the line of sight,
//! the horizontal one weighted by 1/(σ_az·r·cos el)² and the other by 1/(σ_el·r)², r the
//! range from its member to the point (an angle's error grows into a distance with range), so
//! the solution is iterated with the ranges of the last (three passes from an unweighted
//! start). Its covariance is the inverse of the summed weights; from it, the horizontal
//! 95 % error ellipse (χ²₂ = 5.991) in the local east–north plane and the 95 % height
//! interval (±1.96σ).

use glam::{DMat2, DMat3, DVec2, DVec3};

use sightline_core::geo::{Geodetic, LocalNed};

/// χ² with two degrees of freedom at 95 %.
pub const CHI2_2DOF_95: f64 = 5.991_464_547_107_979;

/// One member's line of sight to the thing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sighting {
    /// Where the member stands (the eye; height above sea level).
    pub from: Geodetic,
    /// True azimuth of the line of sight, radians clockwise from north.
    pub azimuth_rad: f64,
    /// Elevation above the local horizon, radians.
    pub elevation_rad: f64,
    /// Standard error of the azimuth, radians (the registration bound's share, or the
    /// compass's).
    pub sigma_azimuth_rad: f64,
    /// Standard error of the elevation, radians.
    pub sigma_elevation_rad: f64,
}

/// A triangulated point and its uncertainty.
#[derive(Clone, Debug, PartialEq)]
pub struct Fix {
    /// The point (height above sea level).
    pub position: Geodetic,
    /// The 95 % horizontal error ellipse: semi-major and semi-minor axes, m.
    pub semi_major_m: f64,
    /// See `semi_major_m`.
    pub semi_minor_m: f64,
    /// The semi-major axis's azimuth, radians clockwise from north, in [0, π).
    pub major_azimuth_rad: f64,
    /// The 95 % height interval's half-width, m.
    pub height_95_m: f64,
    /// The horizontal covariance, east–north, m².
    pub covariance_en: DMat2,
    /// Each sighting's miss: the point's angle off its line of sight, radians.
    pub misses_rad: Vec<f64>,
}

impl Fix {
    /// Whether a point lies inside the 95 % horizontal ellipse.
    #[must_use]
    pub fn ellipse_contains(&self, p: &Geodetic) -> bool {
        let local = LocalNed::new(self.position).to_ned(p);
        let en = DVec2::new(local.y, local.x);
        en.dot(self.covariance_en.inverse() * en) <= CHI2_2DOF_95
    }
}

/// Why sightings give no point.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TriangulateError {
    /// Fewer than two sightings.
    #[error("{0} sighting(s): at least two are needed")]
    TooFew(usize),
    /// The rays are (nearly) parallel, or a standard error is not positive.
    #[error("the lines of sight are parallel or their errors are not positive: no crossing")]
    Degenerate,
    /// The rays meet behind a member.
    #[error("the lines of sight cross behind sighting {0}")]
    Behind(usize),
}

/// The point where `sightings` cross, and its 95 % uncertainty.
pub fn triangulate(sightings: &[Sighting]) -> Result<Fix, TriangulateError> {
    if sightings.len() < 2 {
        return Err(TriangulateError::TooFew(sightings.len()));
    }
    let ok = |s: &f64| s.is_finite() && *s > 0.0;
    if !sightings.iter().all(|s| ok(&s.sigma_azimuth_rad) && ok(&s.sigma_elevation_rad)) {
        return Err(TriangulateError::Degenerate);
    }
    // Each ray in ECEF: origin, direction, and its horizontal and vertical cross axes.
    let rays: Vec<(DVec3, DVec3, DVec3, DVec3)> = sightings
        .iter()
        .map(|s| {
            let frame = LocalNed::new(s.from);
            let ecef_from_ned = frame.ned_from_ecef.transpose();
            let (se, ce) = s.elevation_rad.sin_cos();
            let (sa, ca) = s.azimuth_rad.sin_cos();
            let d = ecef_from_ned * DVec3::new(ce * ca, ce * sa, -se);
            let h = ecef_from_ned * DVec3::new(-sa, ca, 0.0);
            let v = d.cross(h);
            (frame.origin_ecef.0, d, h, v)
        })
        .collect();
    // Unweighted first, then weighted by the ranges of the last solution.
    let mut ranges: Vec<f64> = vec![1.0; rays.len()];
    let mut x = DVec3::ZERO;
    let mut information = DMat3::ZERO;
    for pass in 0..4 {
        let mut a = DMat3::ZERO;
        let mut b = DVec3::ZERO;
        for ((&(p, _, h, v), s), r) in rays.iter().zip(sightings).zip(&ranges) {
            let (wh, wv) = if pass == 0 {
                (1.0, 1.0)
            } else {
                // An azimuth error moves the point across the line by its horizontal
                // range (r cos el), an elevation error by r.
                let horizontal = r * s.elevation_rad.cos().max(1e-3);
                ((s.sigma_azimuth_rad * horizontal).powi(-2), (s.sigma_elevation_rad * r).powi(-2))
            };
            let w = outer(h, h) * wh + outer(v, v) * wv;
            a += w;
            b += w * p;
        }
        // Parallel rays leave a direction unconstrained: the determinant vanishes
        // against the cube of the mean eigenvalue.
        let scale = (a.x_axis.x + a.y_axis.y + a.z_axis.z) / 3.0;
        let det = a.determinant();
        if det.is_nan() || det <= 1e-12 * scale.powi(3) {
            return Err(TriangulateError::Degenerate);
        }
        x = a.inverse() * b;
        information = a;
        for (k, &(p, d, _, _)) in rays.iter().enumerate() {
            let along = (x - p).dot(d);
            if along <= 0.0 {
                return Err(TriangulateError::Behind(k));
            }
            ranges[k] = (x - p).length();
        }
        if !x.is_finite() {
            return Err(TriangulateError::Degenerate);
        }
    }
    let position = sightline_core::geo::Ecef(x).to_geodetic();
    // The covariance in the point's own east, north, up.
    let frame = LocalNed::new(position);
    let cov_ned = frame.ned_from_ecef * information.inverse() * frame.ned_from_ecef.transpose();
    let covariance_en = DMat2::from_cols(
        DVec2::new(cov_ned.y_axis.y, cov_ned.y_axis.x),
        DVec2::new(cov_ned.x_axis.y, cov_ned.x_axis.x),
    );
    let (l1, l2, axis) = symmetric_eigen(covariance_en);
    let misses_rad = rays
        .iter()
        .map(|&(p, d, _, _)| {
            let to = (x - p).normalize_or_zero();
            to.cross(d).length().atan2(to.dot(d))
        })
        .collect();
    Ok(Fix {
        position,
        semi_major_m: (CHI2_2DOF_95 * l1).sqrt(),
        semi_minor_m: (CHI2_2DOF_95 * l2.max(0.0)).sqrt(),
        major_azimuth_rad: axis.x.atan2(axis.y).rem_euclid(std::f64::consts::PI),
        height_95_m: 1.959_963_984_540_054 * cov_ned.z_axis.z.max(0.0).sqrt(),
        covariance_en,
        misses_rad,
    })
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// Eigenvalues (larger first) of a symmetric 2×2 and the larger's unit eigenvector.
fn symmetric_eigen(m: DMat2) -> (f64, f64, DVec2) {
    let (a, b, d) = (m.x_axis.x, m.y_axis.x, m.y_axis.y);
    let mean = 0.5 * (a + d);
    let spread = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (l1, l2) = (mean + spread, mean - spread);
    let v = if b.abs() > 1e-300 {
        DVec2::new(l1 - d, b)
    } else if a >= d {
        DVec2::X
    } else {
        DVec2::Y
    };
    (l1, l2, v.normalize_or_zero())
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::rng::Rng;

    fn sight(from: Geodetic, to: &Geodetic, noise: (f64, f64), sigma: f64) -> Sighting {
        let o = LocalNed::new(from).observe(to, 0.0);
        Sighting {
            from,
            azimuth_rad: o.bearing_rad + noise.0,
            elevation_rad: o.geometric_elevation_rad + noise.1,
            sigma_azimuth_rad: sigma,
            sigma_elevation_rad: sigma,
        }
    }

    #[test]
    fn exact_sightings_cross_at_the_point() {
        let a = Geodetic::from_degrees(34.0452, -118.6938, 161.7);
        let b = Geodetic::from_degrees(34.0452, -118.6829, 150.0); // 1 km east
        let t = Geodetic::from_degrees(34.0700, -118.6900, 420.0);
        let s = 0.5f64.to_radians();
        let fix = triangulate(&[sight(a, &t, (0.0, 0.0), s), sight(b, &t, (0.0, 0.0), s)])
            .expect("crosses");
        let miss = LocalNed::new(t).to_ned(&fix.position).length();
        assert!(miss < 1e-3, "{miss} m");
        assert!(fix.ellipse_contains(&t));
        assert!(fix.semi_major_m >= fix.semi_minor_m && fix.semi_minor_m > 0.0);
        // Parallel rays, too few, behind.
        let far = Geodetic::from_degrees(35.0, -118.6938, 0.0);
        let p = sight(a, &far, (0.0, 0.0), s);
        assert_eq!(triangulate(&[p, p]), Err(TriangulateError::Degenerate));
        assert_eq!(triangulate(&[p]), Err(TriangulateError::TooFew(1)));
        let mut away = sight(b, &t, (0.0, 0.0), s);
        away.azimuth_rad += std::f64::consts::PI;
        away.elevation_rad = -away.elevation_rad;
        assert!(matches!(
            triangulate(&[sight(a, &t, (0.0, 0.0), s), away]),
            Err(TriangulateError::Behind(_))
        ));
    }

    /// The test: a point marked from two standpoints 1 km apart, in 1,000 and more
    /// trials with the sightings' errors drawn at their stated σ, lies within its 95 %
    /// ellipse in 93–97 % of them (10,000 trials: a binomial 95 % band of ±0.4 %). The
    /// ellipse is linearized: where the lines cross at under 8° it holds the point a
    /// little less often (92.9 % in 20,000 trials, against 94.9 % above 15°).
    #[test]
    fn the_95_percent_ellipse_holds_the_point_95_percent_of_the_time() {
        let mut rng = Rng::new(18);
        let a = Geodetic::from_degrees(34.0452, -118.6938, 161.7);
        let trials = 10_000;
        let mut inside = 0;
        let mut height_inside = 0;
        for k in 0..trials {
            // Standpoint B 1 km from A in a random direction; the target 1.5–6 km out,
            // 30–150° off the baseline, 0–600 m up; σ 0.2–1°.
            let base = rng.uniform() * std::f64::consts::TAU;
            let b = LocalNed::new(a).to_geodetic(DVec3::new(
                1000.0 * base.cos(),
                1000.0 * base.sin(),
                10.0,
            ));
            let off =
                (30.0 + 120.0 * rng.uniform()).to_radians() * if k % 2 == 0 { 1.0 } else { -1.0 };
            let range = 1500.0 + 4500.0 * rng.uniform();
            let dir = base + off;
            let mut t =
                LocalNed::new(a).to_geodetic(DVec3::new(range * dir.cos(), range * dir.sin(), 0.0));
            t.height_m = 600.0 * rng.uniform();
            let sigma = (0.2 + 0.8 * rng.uniform()).to_radians();
            let noise = |rng: &mut Rng| (sigma * rng.gauss(), sigma * rng.gauss());
            let (na, nb) = (noise(&mut rng), noise(&mut rng));
            let Ok(fix) = triangulate(&[sight(a, &t, na, sigma), sight(b, &t, nb, sigma)]) else {
                panic!("trial {k}: no fix");
            };
            inside += usize::from(fix.ellipse_contains(&t));
            height_inside +=
                usize::from((fix.position.height_m - t.height_m).abs() <= fix.height_95_m);
        }
        let coverage = inside as f64 / f64::from(trials);
        let height = height_inside as f64 / f64::from(trials);
        eprintln!(
            "triangulation: {trials} trials, inside the 95 % ellipse {:.1} %, height interval {:.1} %",
            100.0 * coverage,
            100.0 * height
        );
        assert!((0.93..=0.97).contains(&coverage), "{coverage}");
        assert!((0.93..=0.97).contains(&height), "{height}");
    }
}
