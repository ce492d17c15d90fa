//! The simulated compass's heading: either two harmonics of the heading (the default
//! model: distortion as the paper's turntable saw it, independent of tilt), or a
//! tilt-compensated magnetometer as a TCM2 is one — the earth's field (strength, dip,
//! declination) seen in the sensor frame through soft and hard iron fixed to the rig,
//! levelled with the compass's own (fluid, lagging, accelerated) tilt. The second model
//! makes the distortion depend on tilt as well as heading, and leaks tilt error into
//! heading as tilt error × tan(dip), as a real tilt-compensated compass does.

use std::f64::consts::TAU;

use glam::{DMat3, DQuat, DVec3};

use super::RigParams;
use sightline_core::attitude::{EulerZyx, wrap_pi};

/// How the simulated compass makes its heading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CompassModel {
    /// Two harmonics of the heading, `compass_distortion_pp_deg` peak to peak.
    #[default]
    Harmonic,
    /// A magnetometer behind soft and hard iron, levelled with the fluid tilt.
    Magnetometer,
}

sightline_core::choices!(CompassModel {
    Harmonic => "harmonic",
    Magnetometer => "magnetometer",
});

/// The compass's heading distortion (measured minus true magnetic), radians, at true
/// magnetic heading `h`: two harmonics scaled to `pp_deg` peak to peak, their phases
/// drifting by `drift_rad`.
#[must_use]
pub fn distortion_rad(h: f64, pp_deg: f64, phases: [f64; 2], drift_rad: f64) -> f64 {
    // 0.8 sin + 0.45 sin 2θ peaks at ±~1.09 (numerically): scale so p-p = pp_deg.
    const PEAK: f64 = 1.0968;
    let a = pp_deg.to_radians() / (2.0 * PEAK);
    a * (0.8 * (h + phases[0] + drift_rad).sin()
        + 0.45 * (2.0 * h + phases[1] + 0.5 * drift_rad).sin())
}

/// The magnetometer model's physics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Magnetics {
    /// The earth's field in true NED, µT.
    pub field_ned_ut: DVec3,
    /// Soft iron: the measured field is `soft_iron · field + hard_iron` (sensor frame).
    pub soft_iron: DMat3,
    /// Hard iron, µT, sensor frame.
    pub hard_iron_ut: DVec3,
}

impl Magnetics {
    /// From the rig's parameters.
    #[must_use]
    pub fn new(p: &RigParams) -> Self {
        let (dip, decl) = (p.dip_deg.to_radians(), p.declination_deg.to_radians());
        let horizontal = p.field_ut * dip.cos();
        let field_ned_ut =
            DVec3::new(horizontal * decl.cos(), horizontal * decl.sin(), p.field_ut * dip.sin());
        let s = p.soft_iron;
        let soft_iron = DMat3::from_cols_array(&s).transpose();
        Self { field_ned_ut, soft_iron, hard_iron_ut: DVec3::from_array(p.hard_iron_ut) }
    }

    /// The field the magnetometer measures at orientation `ned_from_sensor`, µT.
    #[must_use]
    pub fn measured(&self, ned_from_sensor: DQuat) -> DVec3 {
        self.measured_in(ned_from_sensor, self.field_ned_ut)
    }

    /// What it measures in the field `field_ned_ut` (the earth's and a local anomaly's).
    #[must_use]
    pub fn measured_in(&self, ned_from_sensor: DQuat, field_ned_ut: DVec3) -> DVec3 {
        self.soft_iron * (ned_from_sensor.inverse() * field_ned_ut) + self.hard_iron_ut
    }

    /// The magnetic heading a compass computes from the field `m` (sensor frame),
    /// levelled with its own Euler tilt `pitch`, `roll`: radians in [0, 2π).
    #[must_use]
    pub fn heading(m: DVec3, pitch_rad: f64, roll_rad: f64) -> f64 {
        let level = EulerZyx { yaw_rad: 0.0, pitch_rad, roll_rad }.to_quat();
        let h = level * m;
        (-h.y).atan2(h.x).rem_euclid(TAU)
    }

    /// The heading map a perfect calibration finds on a level turntable: true minus
    /// measured heading, degrees, at measured headings (after declination, as the
    /// profile's map) 0, 5, …, 355.
    #[must_use]
    pub fn level_map_deg(&self, declination_rad: f64) -> Vec<f64> {
        // Measured heading of every true one, a tenth of a degree apart, then inverted.
        let n = 3600;
        let measured: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let h = f64::from(k) * TAU / f64::from(n);
                let q = DQuat::from_rotation_z(h + declination_rad);
                (h, Self::heading(self.measured(q), 0.0, 0.0))
            })
            .collect();
        (0..72)
            .map(|k| {
                // The measured magnetic heading whose true reading is k · 5°.
                let m = f64::from(k) * 5f64.to_radians() - declination_rad;
                // The true heading whose measurement is nearest m, refined linearly.
                let (i, _) = measured.iter().enumerate().fold((0, f64::MAX), |(bi, bd), (i, x)| {
                    let d = wrap_pi(x.1 - m).abs();
                    if d < bd { (i, d) } else { (bi, bd) }
                });
                let (h0, m0) = measured[i];
                let (h1, m1) = measured[(i + 1) % measured.len()];
                let slope = wrap_pi(m1 - m0) / wrap_pi(h1 - h0);
                let h = h0 + if slope.abs() > 1e-9 { wrap_pi(m - m0) / slope } else { 0.0 };
                wrap_pi(h - m).to_degrees()
            })
            .collect()
    }
}

impl Magnetics {
    /// The first-order change of the distortion with tilt a perfect calibration finds
    /// ([`sightline_core::profile::CompassMap::tilt_terms`]): the heading the magnetometer gives
    /// when levelled with its true tilt, at 24 headings each pitched and rolled by ±10°,
    /// less the level map's correction, fitted by least squares to θ sin ψ, θ cos ψ,
    /// φ sin ψ, φ cos ψ (ψ the measured heading after declination).
    #[must_use]
    pub fn tilt_terms(
        &self,
        declination_rad: f64,
        level: &sightline_core::profile::CompassMap,
    ) -> [f64; 4] {
        let mut ata = [[0.0f64; 4]; 4];
        let mut atb = [0.0f64; 4];
        let tilt = 10f64.to_radians();
        for k in 0..24 {
            let yaw = f64::from(k) * 15f64.to_radians();
            for (pitch, roll) in [(tilt, 0.0), (-tilt, 0.0), (0.0, tilt), (0.0, -tilt)] {
                let e = EulerZyx { yaw_rad: yaw, pitch_rad: pitch, roll_rad: roll };
                let measured =
                    Self::heading(self.measured(e.to_quat()), pitch, roll) + declination_rad;
                let y = wrap_pi(yaw - measured - level.correction_rad(measured));
                let (s, c) = measured.sin_cos();
                let x = [pitch * s, pitch * c, roll * s, roll * c];
                for i in 0..4 {
                    atb[i] += x[i] * y;
                    for j in 0..4 {
                        ata[i][j] += x[i] * x[j];
                    }
                }
            }
        }
        sightline_core::linalg::solve(ata, atb).unwrap_or([0.0; 4])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clean_magnetometer_reads_the_magnetic_heading_and_tilt_error_leaks_by_tan_dip() {
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let p = RigParams { hard_iron_ut: [0.0; 3], soft_iron: identity, ..RigParams::default() };
        let m = Magnetics::new(&p);
        let decl = p.declination_deg.to_radians();
        for yaw_deg in [0.0, 37.0, 181.0, 300.0] {
            let e = EulerZyx::from_degrees(yaw_deg, 12.0, -7.0);
            let h = Magnetics::heading(m.measured(e.to_quat()), e.pitch_rad, e.roll_rad);
            assert!(wrap_pi(h - (e.yaw_rad - decl)).abs() < 1e-12, "{yaw_deg}");
        }
        // Facing magnetic north, a 1° roll error tilts the levelled field's vertical part
        // into its east component: about tan(dip) degrees of heading.
        let north = EulerZyx::from_degrees(p.declination_deg, 0.0, 0.0);
        let h = Magnetics::heading(m.measured(north.to_quat()), 0.0, 1f64.to_radians());
        let leak = wrap_pi(h).to_degrees().abs();
        let expect = p.dip_deg.to_radians().tan();
        assert!((leak - expect).abs() < 0.05 * expect, "{leak} vs tan(dip) {expect}");
    }

    #[test]
    fn tilt_error_leaks_as_tan_dip_times_roll_cos_minus_pitch_sin_of_the_heading() {
        // The first-order leak calibration and the tracker model (calib::latency):
        // δψ = tan(dip) (δφ cos ψ − δθ sin ψ), ψ the magnetic heading.
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let p = RigParams { hard_iron_ut: [0.0; 3], soft_iron: identity, ..RigParams::default() };
        let m = Magnetics::new(&p);
        let (decl, k) = (p.declination_deg.to_radians(), p.dip_deg.to_radians().tan());
        for psi_deg in [0.0, 30.0, 90.0, 135.0, 250.0] {
            for (d_pitch, d_roll) in [(0.2f64, 0.0f64), (0.0, 0.2), (-0.1, 0.15)] {
                let psi = f64::to_radians(psi_deg);
                let e = EulerZyx { yaw_rad: psi + decl, pitch_rad: 0.05, roll_rad: -0.03 };
                let (dp, dr) = (d_pitch.to_radians(), d_roll.to_radians());
                let h =
                    Magnetics::heading(m.measured(e.to_quat()), e.pitch_rad + dp, e.roll_rad + dr);
                let leak = wrap_pi(h - psi);
                let model = k * (dr * psi.cos() - dp * psi.sin());
                // To first order: what is left is of the order of tilt × tilt error (0.01°).
                assert!(
                    (leak - model).abs() < 0.05 * model.abs() + 2e-4,
                    "{psi_deg} {d_pitch} {d_roll}: {leak} vs {model}"
                );
            }
        }
    }

    #[test]
    fn the_level_map_undoes_hard_iron() {
        let p = RigParams { hard_iron_ut: [4.0, -2.0, 1.0], ..RigParams::default() };
        let m = Magnetics::new(&p);
        let decl = p.declination_deg.to_radians();
        let map = sightline_core::profile::CompassMap {
            step_deg: sightline_core::profile::CompassMap::STEP_DEG,
            correction_deg: m.level_map_deg(decl),
            tilt_terms: None,
        };
        // As the profile applies it: measured magnetic + declination, then the map.
        let (lo, hi) =
            map.correction_deg.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(hi - lo > 15.0, "4.5 µT of hard iron against ~25 µT horizontal: {lo}..{hi}");
        for yaw_deg in (0..360).step_by(7) {
            let h_true = f64::from(yaw_deg).to_radians();
            let h = Magnetics::heading(m.measured(DQuat::from_rotation_z(h_true + decl)), 0.0, 0.0);
            let corrected = h + decl + map.correction_rad(h + decl);
            assert!(wrap_pi(corrected - (h_true + decl)).to_degrees().abs() < 0.05, "{yaw_deg}");
        }
    }

    #[test]
    fn the_tracker_takes_the_leak_back_out_against_its_own_tilt() {
        // A magnetometer compass levelled by a fluid 3° off in pitch and 2° in roll: its
        // heading is off by about tan(dip) times that; `heading_unleaked` with the true
        // tilt gives back what the true tilt would have given, to first order. (Iron on
        // the rig changes the field's slope from tan(dip): calibration fits k itself.)
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let p = RigParams { hard_iron_ut: [0.0; 3], soft_iron: identity, ..RigParams::default() };
        let m = Magnetics::new(&p);
        let k = p.dip_deg.to_radians().tan();
        for psi_deg in [10.0f64, 100.0, 200.0, 300.0] {
            let e = EulerZyx::from_degrees(psi_deg, 4.0, -2.0);
            let field = m.measured(e.to_quat());
            let (dp, dr) = (3f64.to_radians(), 2f64.to_radians());
            let leaky = Magnetics::heading(field, e.pitch_rad + dp, e.roll_rad + dr);
            let clean = Magnetics::heading(field, e.pitch_rad, e.roll_rad);
            let tcm2 = |pitch_rad, roll_rad| sightline_core::attitude::Tcm2Angles {
                heading_rad: leaky,
                pitch_rad,
                roll_rad,
            };
            let obs = sightline_tracker::CompassObs {
                t_rx_s: 0.0,
                t_seen_s: 0.0,
                angles: tcm2(e.pitch_rad + dp, e.roll_rad + dr),
                field_ut: None,
                tilt: true,
                tilt_coupling: k,
                magnetic_rad: leaky,
                engine_weight: None,
            };
            let before = wrap_pi(leaky - clean).to_degrees();
            let after = wrap_pi(obs.heading_unleaked(tcm2(e.pitch_rad, e.roll_rad)) - clean);
            assert!(before.abs() > 1.0, "{psi_deg}: the leak is there ({before}°)");
            // What is left is second order in the tilts and their errors.
            assert!(
                after.to_degrees().abs() < 0.1 * before.abs(),
                "{psi_deg}: {before}° → {}°",
                after.to_degrees()
            );
        }
    }

    #[test]
    fn the_tilt_terms_undo_iron_seen_tilted() {
        // Vertical hard iron: the level map is right only level. With the fitted tilt
        // terms, the corrected heading at 8° of pitch or roll is right to a few tenths
        // where the level map alone leaves over a degree.
        let p = RigParams { hard_iron_ut: [3.0, -2.0, 8.0], ..RigParams::default() };
        let m = Magnetics::new(&p);
        let decl = p.declination_deg.to_radians();
        let mut map = sightline_core::profile::CompassMap {
            step_deg: sightline_core::profile::CompassMap::STEP_DEG,
            correction_deg: m.level_map_deg(decl),
            tilt_terms: None,
        };
        map.tilt_terms = Some(m.tilt_terms(decl, &map));
        let (mut worst_level, mut worst_tilted) = (0.0f64, 0.0f64);
        for yaw_deg in (0..360).step_by(30) {
            for (pitch, roll) in [(8.0f64, 0.0f64), (-8.0, 0.0), (0.0, 8.0), (0.0, -8.0)] {
                let e = EulerZyx::from_degrees(f64::from(yaw_deg), pitch, roll);
                let h = Magnetics::heading(m.measured(e.to_quat()), e.pitch_rad, e.roll_rad) + decl;
                let level = h + map.correction_rad(h);
                let tilted = level + map.tilt_correction_rad(h, e.pitch_rad, e.roll_rad);
                worst_level = worst_level.max(wrap_pi(level - e.yaw_rad).to_degrees().abs());
                worst_tilted = worst_tilted.max(wrap_pi(tilted - e.yaw_rad).to_degrees().abs());
            }
        }
        assert!(worst_level > 1.0 && worst_tilted < 0.3, "{worst_level}° → {worst_tilted}°");
    }
}
