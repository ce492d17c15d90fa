//! Orientation math shared by the simulator, calibration and fusion: the ZYX Euler
//! angles of `ned_from_sensor` (yaw = heading, pitch, roll), the TCM2's own angles
//! (DESIGN.md: heading = ψ, pitch = atan(tan θ / cos φ), roll = φ), their quaternions,
//! and the paper's A₁₂: how small rotations of the sensor change the TCM2 angles.
//!
//! Knows nothing of sensors or filters.
//!
//! # A₁₂, derived
//!
//! Azuma et al. (section 4.3) step the TCM2 angles x = (r, p, h) with the gyro rates
//! ω = (ωx, ωy, ωz) (FRD: about forward, right, down) as ẋ = A₁₂(r, p) ω, but the
//! matrix printed in the paper is garbled and its derivation left out. Here it is.
//!
//! Start from the ZYX Euler kinematics of `ned_from_sensor` = Rz(ψ) Ry(θ) Rx(φ) with body
//! rates ω:
//!
//! ```text
//! φ̇ = ωx + sin φ tan θ ωy + cos φ tan θ ωz
//! θ̇ = cos φ ωy − sin φ ωz
//! ψ̇ = (sin φ ωy + cos φ ωz) / cos θ
//! ```
//!
//! The TCM2 angles are r = φ, h = ψ and p = atan(tan θ / cos φ), so tan θ = tan p cos r
//! and 1 / cos θ = √(1 + cos²r tan²p) = cos r / a, with the paper's
//! a = 1/√(1 + tan²p + tan²r) (= cos φ cos θ: the down component of gravity in the
//! sensor frame). Substituting gives ṙ and ḣ at once. For ṗ, differentiate
//! tan p = tan θ / cos φ: sec²p ṗ = sec²θ θ̇ / cos φ + tan θ tan φ sec φ φ̇, substitute
//! φ̇ and θ̇ and simplify (done with SymPy, then checked here against numerical
//! differentiation of the quaternion, in the tests). The result is pleasingly
//! symmetric between roll and pitch:
//!
//! ```text
//!         ⎡ 1                 sin r cos r tan p    cos²r tan p  ⎤
//! A₁₂  =  ⎢ sin p cos p tan r  1                  −cos²p tan r  ⎥
//!         ⎣ 0                 sin r / cos θ        cos r / cos θ ⎦
//! ```
//!
//! with 1/cos θ = √(1 + cos²r tan²p). It is singular only where the TCM2 angles are
//! (tilt at ±90°); [`a12`] keeps the tilt below [`MAX_TILT_RAD`] so nothing there becomes
//! infinite or NaN.

use glam::{DMat3, DQuat, DVec3};

/// The largest tilt [`a12`] and [`Tcm2Angles::to_quat`] take as given, radians
/// (89.999°): at 90° the TCM2 angles are singular, so tilts are clamped short of it.
pub const MAX_TILT_RAD: f64 = 89.999 * std::f64::consts::PI / 180.0;

/// An angle wrapped into (−π, π].
#[must_use]
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

/// The compass/tilt sensor's angles of an orientation (DESIGN.md, "TCM2 angles").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tcm2Angles {
    /// Heading of the line of sight, clockwise from north (ψ), radians.
    pub heading_rad: f64,
    /// The TCM2's pitch, atan(tan θ / cos φ), radians.
    pub pitch_rad: f64,
    /// Roll (φ), radians.
    pub roll_rad: f64,
}

impl Tcm2Angles {
    /// The TCM2 angles of `ned_from_sensor`; heading in [0, 2π).
    #[must_use]
    pub fn from_quat(ned_from_sensor: DQuat) -> Self {
        let e = EulerZyx::from_quat(ned_from_sensor);
        // tan p = tan θ / cos φ, written so that no division can produce NaN: gravity in
        // the sensor frame is (−sin θ, sin φ cos θ, cos φ cos θ), and p is the angle of
        // its forward component against its down component.
        let (s, c) = (e.pitch_rad.sin(), e.pitch_rad.cos() * e.roll_rad.cos());
        let pitch_rad =
            if c.abs() < 1e-300 { std::f64::consts::FRAC_PI_2.copysign(s) } else { (s / c).atan() };
        Self { heading_rad: e.yaw_rad, pitch_rad, roll_rad: e.roll_rad }
    }

    /// The ZYX Euler angles these describe (θ = atan(tan p cos r)); the tilt is clamped
    /// to ±[`MAX_TILT_RAD`] first.
    #[must_use]
    pub fn to_euler(&self) -> EulerZyx {
        let p = self.pitch_rad.clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
        EulerZyx {
            yaw_rad: self.heading_rad,
            pitch_rad: (p.tan() * self.roll_rad.cos()).atan(),
            roll_rad: self.roll_rad,
        }
    }

    /// The rotation `ned_from_sensor`.
    #[must_use]
    pub fn to_quat(&self) -> DQuat {
        self.to_euler().to_quat()
    }

    /// As a vector (roll, pitch, heading): the paper's order for its state.
    #[must_use]
    pub fn to_rph(&self) -> DVec3 {
        DVec3::new(self.roll_rad, self.pitch_rad, self.heading_rad)
    }

    /// From a vector (roll, pitch, heading).
    #[must_use]
    pub fn from_rph(v: DVec3) -> Self {
        Self { heading_rad: v.z, pitch_rad: v.y, roll_rad: v.x }
    }
}

/// The paper's A₁₂ at TCM2 roll `r` and pitch `p`: maps body rates (ωx, ωy, ωz), rad/s,
/// FRD, to the rates of the TCM2 angles (ṙ, ṗ, ḣ). Derived in the module docs. Tilts
/// beyond ±[`MAX_TILT_RAD`] are clamped, so the result is always finite.
#[must_use]
pub fn a12(roll_rad: f64, pitch_rad: f64) -> DMat3 {
    let r = roll_rad.clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
    let p = pitch_rad.clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (tr, tp) = (sr / cr, sp / cp);
    let sec_theta = (1.0 + cr * cr * tp * tp).sqrt();
    // Columns (glam is column-major): the effect of ωx, of ωy, of ωz.
    DMat3::from_cols(
        DVec3::new(1.0, sp * cp * tr, 0.0),
        DVec3::new(sr * cr * tp, 1.0, sr * sec_theta),
        DVec3::new(cr * cr * tp, -cp * cp * tr, cr * sec_theta),
    )
}

/// ZYX Euler angles of `ned_from_sensor`, radians: rotate by `yaw` about down, then by
/// `pitch` about the new right axis, then by `roll` about the new forward axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EulerZyx {
    /// Heading of the line of sight, clockwise from north.
    pub yaw_rad: f64,
    /// Nose up positive.
    pub pitch_rad: f64,
    /// Right side down positive.
    pub roll_rad: f64,
}

impl EulerZyx {
    /// From degrees, as the command line and files give them.
    #[must_use]
    pub fn from_degrees(yaw_deg: f64, pitch_deg: f64, roll_deg: f64) -> Self {
        Self {
            yaw_rad: yaw_deg.to_radians(),
            pitch_rad: pitch_deg.to_radians(),
            roll_rad: roll_deg.to_radians(),
        }
    }

    /// The rotation `ned_from_sensor`.
    #[must_use]
    pub fn to_quat(&self) -> DQuat {
        DQuat::from_rotation_z(self.yaw_rad)
            * DQuat::from_rotation_y(self.pitch_rad)
            * DQuat::from_rotation_x(self.roll_rad)
    }

    /// The angles of a rotation `ned_from_sensor`; yaw in [0, 2π). At pitch ±90° the
    /// split between yaw and roll is arbitrary; roll is then reported as 0.
    #[must_use]
    pub fn from_quat(ned_from_sensor: DQuat) -> Self {
        let forward = ned_from_sensor * DVec3::X;
        let right = ned_from_sensor * DVec3::Y;
        let down = ned_from_sensor * DVec3::Z;
        let pitch_rad = (-forward.z).clamp(-1.0, 1.0).asin();
        let (yaw_rad, roll_rad) = if forward.x.hypot(forward.y) < 1e-12 {
            (right.y.atan2(right.x) - std::f64::consts::FRAC_PI_2, 0.0)
        } else {
            (forward.y.atan2(forward.x), right.z.atan2(down.z))
        };
        Self { yaw_rad: yaw_rad.rem_euclid(std::f64::consts::TAU), pitch_rad, roll_rad }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The TCM2 angles after turning the sensor by `omega · dt` (body frame).
    fn angles_after(x: Tcm2Angles, omega: DVec3, dt: f64) -> Tcm2Angles {
        Tcm2Angles::from_quat(x.to_quat() * DQuat::from_scaled_axis(omega * dt))
    }

    #[test]
    fn a12_matches_numerical_differentiation() {
        // Central differences of the quaternion path, over a grid of tilts up to 80°
        // (the TCM2's tilt range is ±50°; beyond that it reports E002) and headings.
        let dt = 1e-6;
        let mut worst = 0.0f64;
        for &r_deg in &[-80.0, -50.0, -20.0, 0.0, 5.0, 33.0, 60.0, 80.0] {
            for &p_deg in &[-80.0, -45.0, -10.0, 0.0, 12.0, 50.0, 79.0] {
                for &h_deg in &[0.5, 90.0, 181.0, 300.0] {
                    let x = Tcm2Angles {
                        heading_rad: f64::to_radians(h_deg),
                        pitch_rad: f64::to_radians(p_deg),
                        roll_rad: f64::to_radians(r_deg),
                    };
                    for omega in [DVec3::X, DVec3::Y, DVec3::Z, DVec3::new(0.3, -0.7, 0.2)] {
                        let plus = angles_after(x, omega, dt).to_rph();
                        let minus = angles_after(x, omega, -dt).to_rph();
                        let mut d = plus - minus;
                        d.z = wrap_pi(d.z);
                        let numeric = d / (2.0 * dt);
                        let analytic = a12(x.roll_rad, x.pitch_rad) * omega;
                        let scale = 1.0 + analytic.abs().max_element();
                        let err = (numeric - analytic).abs().max_element() / scale;
                        worst = worst.max(err);
                        assert!(
                            err < 1e-6,
                            "r {r_deg} p {p_deg} h {h_deg} ω {omega}: numeric {numeric} analytic {analytic}"
                        );
                    }
                }
            }
        }
        assert!(worst.is_finite());
    }

    #[test]
    fn a12_level_is_identity() {
        // Level, the body rates are the angle rates (roll about forward, pitch about right,
        // heading about down).
        let m = a12(0.0, 0.0);
        assert!((m - DMat3::IDENTITY).abs().to_cols_array().iter().all(|e| *e < 1e-15));
    }

    #[test]
    fn a12_is_finite_at_and_past_the_singularity() {
        for &(r, p) in &[
            (std::f64::consts::FRAC_PI_2, 0.0),
            (0.0, -std::f64::consts::FRAC_PI_2),
            (3.0, 3.0),
            (f64::MAX, -f64::MAX),
        ] {
            let m = a12(r, p);
            assert!(m.is_finite(), "{r} {p}: {m}");
        }
    }

    #[test]
    fn tcm2_angles_put_gravity_where_design_md_says() {
        // DESIGN.md: gravity in the sensor frame is (−tan p, tan r, 1)/√(1+tan²p+tan²r).
        for &(y, p, r) in &[(10.0, 20.0, 30.0), (200.0, -35.0, 12.0), (0.0, 49.0, -49.0)] {
            let q = EulerZyx::from_degrees(y, p, r).to_quat();
            let t = Tcm2Angles::from_quat(q);
            let g = q.inverse() * DVec3::Z;
            let (tp, tr) = (t.pitch_rad.tan(), t.roll_rad.tan());
            let expect = DVec3::new(-tp, tr, 1.0) / (1.0 + tp * tp + tr * tr).sqrt();
            assert!((g - expect).length() < 1e-12, "{y} {p} {r}: {g} vs {expect}");
            assert!(wrap_pi(t.heading_rad - f64::to_radians(y)).abs() < 1e-12);
            let back = t.to_quat();
            assert!(back.dot(q).abs() > 1.0 - 1e-12, "round trip {y} {p} {r}");
        }
    }

    #[test]
    fn tcm2_angles_never_nan() {
        let t = Tcm2Angles::from_quat(EulerZyx::from_degrees(0.0, 90.0, 0.0).to_quat());
        assert!(t.pitch_rad.is_finite() && t.roll_rad.is_finite());
        let q = Tcm2Angles {
            heading_rad: 1.0,
            pitch_rad: std::f64::consts::FRAC_PI_2,
            roll_rad: std::f64::consts::FRAC_PI_2,
        }
        .to_quat();
        assert!(q.is_finite());
    }

    #[test]
    fn wrap_pi_wraps() {
        assert!((wrap_pi(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_pi(-0.1) + 0.1).abs() < 1e-15);
        assert!((wrap_pi(f64::to_radians(359.0)) + f64::to_radians(1.0)).abs() < 1e-12);
    }

    #[test]
    fn yaw_turns_the_line_of_sight_clockwise_from_north() {
        let q = EulerZyx::from_degrees(90.0, 0.0, 0.0).to_quat();
        let los = q * DVec3::X;
        assert!((los - DVec3::Y).length() < 1e-15, "90° heading looks east: {los}");
        let up = EulerZyx::from_degrees(0.0, 30.0, 0.0).to_quat() * DVec3::X;
        assert!(up.z < 0.0, "positive pitch looks up (negative down)");
        let rolled = EulerZyx::from_degrees(0.0, 0.0, 30.0).to_quat() * DVec3::Y;
        assert!(rolled.z > 0.0, "positive roll puts the right side down");
    }

    #[test]
    fn angles_round_trip() {
        for &(y, p, r) in
            &[(0.0, 0.0, 0.0), (359.0, 10.0, -20.0), (123.4, -45.0, 170.0), (200.0, 89.0, 5.0)]
        {
            let e = EulerZyx::from_degrees(y, p, r);
            let back = EulerZyx::from_quat(e.to_quat());
            assert!((back.yaw_rad - e.yaw_rad).abs() < 1e-9, "{y} {p} {r}: {back:?}");
            assert!((back.pitch_rad - e.pitch_rad).abs() < 1e-9);
            assert!((back.roll_rad - e.roll_rad).abs() < 1e-9);
        }
    }
}
