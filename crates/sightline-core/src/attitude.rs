//! Orientation math shared by the simulator, calibration and fusion: the ZYX Euler
//! angles of `ned_from_sensor` (yaw = heading, pitch, roll), the TCM2's own angles in
//! the paper's convention (DESIGN.md, "TCM2 angles": heading = ψ, pitch = θ, roll r with
//! tan r = tan φ / cos θ) and in the per-axis convention some compasses use, their
//! quaternions, and the paper's A₁₂: how small rotations of the sensor change the TCM2
//! angles.
//!
//! Knows nothing of sensors or filters.
//!
//! # A₁₂, as printed
//!
//! Azuma et al. (section 4.3) step the TCM2 angles x = (r, p, h) with the gyro rates
//! ω = (ωx, ωy, ωz) (FRD: about forward, right, down) as ẋ = A₁₂(r, p) ω, with
//!
//! ```text
//!         ⎡ cp c²r / a²    a sr cr sp (t²r + 2 / c²p)    a tp c²r / c²p ⎤
//! A₁₂  =  ⎢ 0              a / cp                        −a tr          ⎥
//!         ⎣ 0              a tr / cp                     a / c²p        ⎦
//!
//! a = 1 / √(1 + t²p + t²r)      (c = cos, s = sin, t = tan; cp = cos p, t²r = tan² r)
//! ```
//!
//! The matrix is exact, entry by entry, for the convention above: p is the Euler pitch θ
//! and a = cos φ cos θ (the down component of gravity in the sensor frame), so rows 2 and
//! 3 are the ZYX Euler kinematics θ̇ = cos φ ωy − sin φ ωz and
//! ψ̇ = (sin φ ωy + cos φ ωz) / cos θ, and row 1 is the derivative of
//! r = atan(tan φ / cos θ). The tests check it against DESIGN.md's numbers and against
//! numerical differentiation of the quaternion at random poses. [`a12`] evaluates the
//! printed entries as they stand; it is singular only where the TCM2 angles are (tilt at
//! ±90°), and keeps the tilt below [`MAX_TILT_RAD`] so nothing there becomes infinite or
//! NaN.

use glam::{DMat3, DQuat, DVec3};

/// The largest tilt [`a12`] and [`Tcm2Angles::to_quat`] take as given, radians
/// (89.999°): at 90° the TCM2 angles are singular, so tilts are clamped short of it.
pub const MAX_TILT_RAD: f64 = 89.999 * std::f64::consts::PI / 180.0;

/// An angle wrapped into (−π, π].
#[must_use]
pub fn wrap_pi(a: f64) -> f64 {
    // Already there, as nearly every angle is: no remainder (a libm call) to take.
    if a > -std::f64::consts::PI && a <= std::f64::consts::PI {
        return a;
    }
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

/// How a compass/tilt sensor reports its tilt (DESIGN.md, "TCM2 angles"); its heading is
/// ψ either way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TiltConvention {
    /// The paper's: pitch = θ, tan roll = tan φ / cos θ (the angles A₁₂ is printed for).
    #[default]
    Paper,
    /// Per-axis liquid angles: tan pitch = tan θ / cos φ, roll = φ.
    Axis,
}

crate::choices!(TiltConvention {
    Paper => "paper",
    Axis => "axis",
});

impl TiltConvention {
    /// A reading's (heading, pitch, roll), radians, as the paper's angles.
    #[must_use]
    pub fn angles(self, heading_rad: f64, pitch_rad: f64, roll_rad: f64) -> Tcm2Angles {
        match self {
            Self::Paper => Tcm2Angles { heading_rad, pitch_rad, roll_rad },
            Self::Axis => {
                // θ = atan(tan p cos φ), written so that nothing divides by zero.
                let (sp, cp) = pitch_rad.sin_cos();
                let theta = (sp * roll_rad.cos()).atan2(cp.abs()) * cp.signum();
                let e = EulerZyx { yaw_rad: heading_rad, pitch_rad: theta, roll_rad };
                Tcm2Angles { heading_rad, ..Tcm2Angles::from_euler(e) }
            }
        }
    }

    /// The (pitch, roll) this convention reports for `ned_from_sensor`, radians.
    #[must_use]
    pub fn tilt_of(self, ned_from_sensor: DQuat) -> (f64, f64) {
        let e = EulerZyx::from_quat(ned_from_sensor);
        match self {
            Self::Paper => {
                let t = Tcm2Angles::from_euler(e);
                (t.pitch_rad, t.roll_rad)
            }
            // tan p = tan θ / cos φ: the angle of gravity's forward component against
            // its down component, (−sin θ, ·, cos φ cos θ), never dividing by zero.
            Self::Axis => {
                (e.pitch_rad.sin().atan2(e.pitch_rad.cos() * e.roll_rad.cos()), e.roll_rad)
            }
        }
    }
}

/// The compass/tilt sensor's angles of an orientation, in the paper's convention
/// (DESIGN.md, "TCM2 angles").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tcm2Angles {
    /// Heading of the line of sight, clockwise from north (ψ), radians.
    pub heading_rad: f64,
    /// Pitch: the elevation of the line of sight (θ), radians.
    pub pitch_rad: f64,
    /// Roll r, tan r = tan φ / cos θ, radians.
    pub roll_rad: f64,
}

impl Tcm2Angles {
    /// The TCM2 angles of `ned_from_sensor`; heading in [0, 2π).
    #[must_use]
    pub fn from_quat(ned_from_sensor: DQuat) -> Self {
        Self::from_euler(EulerZyx::from_quat(ned_from_sensor))
    }

    /// The TCM2 angles of ZYX Euler angles. tan r = tan φ / cos θ is written as
    /// atan2(sin φ, cos φ cos θ): r keeps φ's quadrant and nothing divides by zero.
    #[must_use]
    pub fn from_euler(e: EulerZyx) -> Self {
        let (sf, cf) = e.roll_rad.sin_cos();
        let roll_rad = sf.atan2(cf * e.pitch_rad.cos());
        Self { heading_rad: e.yaw_rad, pitch_rad: e.pitch_rad, roll_rad }
    }

    /// The ZYX Euler angles these describe (tan φ = tan r cos θ); the pitch is clamped
    /// to ±[`MAX_TILT_RAD`] first.
    #[must_use]
    pub fn to_euler(&self) -> EulerZyx {
        let theta = self.pitch_rad.clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
        let (sr, cr) = self.roll_rad.sin_cos();
        EulerZyx {
            yaw_rad: self.heading_rad,
            pitch_rad: theta,
            roll_rad: (sr * theta.cos()).atan2(cr),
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

/// The paper's A₁₂ at TCM2 roll `r` and pitch `p` (the paper's convention): maps body
/// rates (ωx, ωy, ωz), rad/s, FRD, to the rates of the TCM2 angles (ṙ, ṗ, ḣ). The
/// printed entries, as they stand (module docs). Tilts beyond ±[`MAX_TILT_RAD`] are
/// clamped, so the result is always finite.
#[must_use]
pub fn a12(roll_rad: f64, pitch_rad: f64) -> DMat3 {
    let r = roll_rad.clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
    let p = pitch_rad.clamp(-MAX_TILT_RAD, MAX_TILT_RAD);
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    // Three divisions, not nine (this runs for every gyro sample): 1/cos θ, 1/cos φ and
    // 1/a² = 1 + tan²θ + tan²φ.
    let (icp, icr) = (1.0 / cp, 1.0 / cr);
    let (tr, tp) = (sr * icr, sp * icp);
    let inv_a2 = 1.0 + tp * tp + tr * tr;
    let a = 1.0 / inv_a2.sqrt();
    let icp2 = icp * icp;
    // Rows as printed; glam is column-major, so build the transpose's columns.
    let rows = [
        DVec3::new(
            cp * cr * cr * inv_a2,
            a * sr * cr * sp * (tr * tr + 2.0 * icp2),
            a * tp * cr * cr * icp2,
        ),
        DVec3::new(0.0, a * icp, -a * tr),
        DVec3::new(0.0, a * tr * icp, a * icp2),
    ];
    DMat3::from_cols(rows[0], rows[1], rows[2]).transpose()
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

    /// Central differences of the TCM2 angles along the quaternion path, per body axis.
    fn numerical_a12(x: Tcm2Angles) -> DMat3 {
        let dt = 1e-6;
        let col = |omega: DVec3| {
            let mut d = angles_after(x, omega, dt).to_rph() - angles_after(x, omega, -dt).to_rph();
            d.x = wrap_pi(d.x);
            d.z = wrap_pi(d.z);
            d / (2.0 * dt)
        };
        DMat3::from_cols(col(DVec3::X), col(DVec3::Y), col(DVec3::Z))
    }

    /// A deterministic generator for the random poses (SplitMix64), uniform in [lo, hi).
    fn uniform(state: &mut u64, lo: f64, hi: f64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }

    #[test]
    fn a12_as_printed_matches_design_md_entry_by_entry() {
        // DESIGN.md ("TCM2 angles"): at (ψ, θ, φ) = (0.7, 0.3, 0.4) rad the printed matrix
        // and the central-difference Jacobian agree to five digits, rows as below.
        let x = Tcm2Angles::from_euler(EulerZyx { yaw_rad: 0.7, pitch_rad: 0.3, roll_rad: 0.4 });
        let rows = [[1.03178, 0.22973, 0.24939], [0.0, 0.92106, -0.38942], [0.0, 0.40762, 0.96412]];
        let (printed, numeric) = (a12(x.roll_rad, x.pitch_rad), numerical_a12(x));
        for (i, row) in rows.iter().enumerate() {
            for (j, &want) in row.iter().enumerate() {
                let (p, n) = (printed.row(i)[j], numeric.row(i)[j]);
                assert!((p - want).abs() < 1e-4, "printed ({i},{j}) = {p:.6}, DESIGN.md {want}");
                assert!((n - want).abs() < 1e-4, "numeric ({i},{j}) = {n:.6}, DESIGN.md {want}");
            }
        }
        // a = 1/√(1 + tan²p + tan²r) is cos φ cos θ.
        let a = 1.0 / (1.0 + x.pitch_rad.tan().powi(2) + x.roll_rad.tan().powi(2)).sqrt();
        assert!((a - 0.4f64.cos() * 0.3f64.cos()).abs() < 1e-12);
    }

    #[test]
    fn a12_as_printed_matches_numerical_differentiation_at_random_poses() {
        // 2000 poses with Euler tilts up to ±80° (the TCM2 works to ±50° and reports E002
        // beyond) and any heading.
        let mut state = 12;
        for _ in 0..2000 {
            let tilt = 80f64.to_radians();
            let e = EulerZyx {
                yaw_rad: uniform(&mut state, -3.2, 3.2),
                pitch_rad: uniform(&mut state, -tilt, tilt),
                roll_rad: uniform(&mut state, -tilt, tilt),
            };
            let x = Tcm2Angles::from_euler(e);
            let (printed, numeric) = (a12(x.roll_rad, x.pitch_rad), numerical_a12(x));
            let scale = 1.0 + numeric.abs().to_cols_array().iter().fold(0.0f64, |m, v| m.max(*v));
            let err =
                (printed - numeric).abs().to_cols_array().iter().fold(0.0f64, |m, v| m.max(*v));
            assert!(err / scale < 1e-6, "{e:?}: printed {printed} numeric {numeric}");
        }
    }

    #[test]
    fn the_axis_convention_is_the_per_axis_liquid_angles() {
        // tan p = tan θ / cos φ and roll = φ; read back, the same orientation.
        let mut state = 7;
        for _ in 0..500 {
            let tilt = 60f64.to_radians();
            let e = EulerZyx {
                yaw_rad: uniform(&mut state, 0.0, std::f64::consts::TAU),
                pitch_rad: uniform(&mut state, -tilt, tilt),
                roll_rad: uniform(&mut state, -tilt, tilt),
            };
            let q = e.to_quat();
            let (p, r) = TiltConvention::Axis.tilt_of(q);
            assert!((p.tan() - e.pitch_rad.tan() / e.roll_rad.cos()).abs() < 1e-9, "{e:?}");
            assert!((r - e.roll_rad).abs() < 1e-12);
            let back = TiltConvention::Axis.angles(e.yaw_rad, p, r).to_quat();
            assert!(back.dot(q).abs() > 1.0 - 1e-12, "{e:?}");
            let (pp, rp) = TiltConvention::Paper.tilt_of(q);
            assert!(
                (pp - e.pitch_rad).abs() < 1e-12
                    && (rp.tan() - e.roll_rad.tan() / e.pitch_rad.cos()).abs() < 1e-9
            );
        }
        // At 20°/20° the two differ by about 1°, at 30°/15° roll by about 2° (the issue's
        // measure of the old misreading).
        let q = EulerZyx::from_degrees(0.0, 30.0, 15.0).to_quat();
        let (paper, axis) = (TiltConvention::Paper.tilt_of(q), TiltConvention::Axis.tilt_of(q));
        assert!((paper.1 - axis.1).to_degrees().abs() > 1.5);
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
        // DESIGN.md: pitch is the elevation of the line of sight, and gravity's down
        // component in the sensor frame is a = 1/√(1+tan²p+tan²r) = cos φ cos θ; so
        // gravity there is (−sin p, a tan r cos p, a).
        for &(y, p, r) in &[(10.0, 20.0, 30.0), (200.0, -35.0, 12.0), (0.0, 49.0, -49.0)] {
            let q = EulerZyx::from_degrees(y, p, r).to_quat();
            let t = Tcm2Angles::from_quat(q);
            let g = q.inverse() * DVec3::Z;
            let (tp, tr) = (t.pitch_rad.tan(), t.roll_rad.tan());
            let a = 1.0 / (1.0 + tp * tp + tr * tr).sqrt();
            let expect = DVec3::new(-t.pitch_rad.sin(), a * tr * t.pitch_rad.cos(), a);
            assert!((g - expect).length() < 1e-12, "{y} {p} {r}: {g} vs {expect}");
            assert!(
                ((q * DVec3::X).z.asin().to_degrees() + p).abs() < 1e-9,
                "pitch is the elevation"
            );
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
