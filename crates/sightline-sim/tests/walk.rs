//! The walking simulator's physics against what it should be by formulas written here,
//! not by the simulator's code: the fluid inclinometer's walking tilt (the apparent
//! vertical leans by a/g, lagged by the fluid's first-order settling), the GPS following
//! the walker through its outage, and the local anomalies' heading, magnitude and dip as
//! the field the compass reports says.

use std::f64::consts::TAU;

use glam::{DQuat, DVec3};
use sightline_core::attitude::EulerZyx;
use sightline_core::geo::LocalNed;
use sightline_core::landmarks;
use sightline_sensors::{FixQuality, Sample, Timed};
use sightline_sim::{Rig, RigParams, Scenario};

/// The standard gravity the simulator's apparent vertical uses, m/s².
const G: f64 = 9.806_65;

fn run(params: &RigParams, seed: u64, duration_s: f64) -> (Rig, Vec<Timed>) {
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let mut rig = Rig::new(Scenario::Walk, &site, params, seed, Some(duration_s));
    let mut out = Vec::new();
    while rig.step(&mut out) {}
    (rig, out)
}

fn truths(out: &[Timed]) -> Vec<(f64, DQuat, sightline_core::geo::Geodetic)> {
    out.iter()
        .filter_map(|s| match &s.sample {
            Sample::Truth(t) => Some((t.t_s, t.ned_from_sensor, t.position.expect("a position"))),
            _ => None,
        })
        .collect()
}

fn truth_at(truths: &[(f64, DQuat, sightline_core::geo::Geodetic)], t: f64) -> usize {
    let k = truths.partition_point(|x| x.0 < t);
    if k > 0 && (k == truths.len() || t - truths[k - 1].0 < truths[k].0 - t) { k - 1 } else { k }
}

/// The true attitude at `t`, between the truth's samples (5 ms apart) by slerp.
fn attitude_at(truths: &[(f64, DQuat, sightline_core::geo::Geodetic)], t: f64) -> DQuat {
    let k = truths.partition_point(|x| x.0 < t).clamp(1, truths.len() - 1);
    let (a, b) = (&truths[k - 1], &truths[k]);
    a.1.slerp(b.1, ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0))
}

/// The amplitude of `x` at angular frequency `w` (a lock-in: twice the mean of x e^{−iwt}).
fn amplitude(samples: &[(f64, f64)], w: f64) -> f64 {
    let n = samples.len() as f64;
    let (c, s) = samples
        .iter()
        .fold((0.0, 0.0), |(c, s), (t, x)| (c + x * (w * t).cos(), s + x * (w * t).sin()));
    2.0 * c.hypot(s) / n
}

/// A walking leg's middle (at speed, 3 s from either end) at `t`, and its heading.
fn mid_leg(walk: &sightline_sim::walk::Walk, t: f64) -> Option<f64> {
    let leg = walk.leg(t).filter(|l| !l.is_pause())?;
    (t > leg.t0_s + 3.0 && t < leg.t1_s - 3.0).then_some(leg.heading_rad)
}

/// (fore, right) of a horizontal NED vector for a walker heading `h`.
fn walker_frame(v: DVec3, h: f64) -> (f64, f64) {
    let (s, c) = h.sin_cos();
    (v.x * c + v.y * s, -v.x * s + v.y * c)
}

#[test]
fn the_walker_accelerates_as_asked_once_a_step_and_once_a_stride() {
    let p = RigParams::default();
    let (rig, _) = run(&p, 5, 150.0);
    let walk = rig.walk().expect("walks");
    let (mut fore, mut side) = (Vec::new(), Vec::new());
    let mut t = 0.0;
    while t < 150.0 {
        if let Some(h) = mid_leg(walk, t) {
            let (f, r) = walker_frame(walk.accel_ned(t, 1e-3), h);
            fore.push((t, f));
            side.push((t, r));
        }
        t += 0.005;
    }
    let w = TAU * p.walk_step_hz;
    let (fa, sw) = (amplitude(&fore, w), amplitude(&side, 0.5 * w));
    assert!((fa / p.walk_fore_aft_mps2 - 1.0).abs() < 0.03, "fore-aft {fa:.3} m/s²");
    assert!((sw / p.walk_sideways_mps2 - 1.0).abs() < 0.03, "sideways {sw:.3} m/s²");
    assert!(amplitude(&fore, 0.5 * w) < 0.05 * fa, "fore-aft once a stride");
    assert!(amplitude(&side, w) < 0.05 * sw, "sideways once a step");
}

#[test]
fn the_inclinometer_leans_with_the_walkers_steps_as_a_over_g_through_its_lag() {
    // No sway, lever arm, jitter or noise: what is left of the tilt error is the walk's.
    let p = RigParams {
        walk_sway_deg: 0.0,
        lever_arm_m: 0.0,
        jitter_deg: 0.0,
        tilt_noise_deg: 0.0,
        compass_noise_deg: 0.0,
        ..RigParams::default()
    };
    let (rig, out) = run(&p, 5, 150.0);
    let walk = rig.walk().expect("walks").clone();
    let truths = truths(&out);
    // What a fluid should show: the apparent vertical leans from the true one by
    // −a_h / (g − a_v), and the fluid follows that lean as a first-order lag of its
    // settling time (stepped here at 1 kHz, exactly for a held input).
    let dt = 1e-3;
    let k = 1.0 - (-dt / p.tilt_settle_s).exp();
    let mut lagged = Vec::with_capacity(150_001);
    let mut lean = DVec3::ZERO;
    for n in 0..=150_000 {
        let a = walk.accel_ned(f64::from(n) * dt, dt);
        let want = DVec3::new(-a.x, -a.y, 0.0) / (G - a.z);
        lean += k * (want - lean);
        lagged.push(lean);
    }
    // The lean each word shows: its tilt's apparent vertical turned into NED by the
    // true attitude when the word was measured.
    let (mut shown, mut expected) = ((Vec::new(), Vec::new()), (Vec::new(), Vec::new()));
    for s in &out {
        let Sample::Tcm2(w) = &s.sample else { continue };
        let seen = s.t_s - p.compass_latency_s;
        let Some(h) = mid_leg(&walk, seen) else { continue };
        let (pitch, roll) = (w.pitch_rad.expect("pitch"), w.roll_rad.expect("roll"));
        let e = p.compass_convention.angles(0.0, pitch, roll).to_euler();
        let (th, ph) = (e.pitch_rad, e.roll_rad);
        let down_body = DVec3::new(-th.sin(), ph.sin() * th.cos(), ph.cos() * th.cos());
        let down = attitude_at(&truths, seen) * down_body;
        let (f, r) = walker_frame(down / down.z, h);
        shown.0.push((seen, f));
        shown.1.push((seen, r));
        let (f, r) = walker_frame(lagged[(seen / dt).round() as usize], h);
        expected.0.push((seen, f));
        expected.1.push((seen, r));
    }
    assert!(shown.0.len() > 500, "{} words mid-leg", shown.0.len());
    let w = TAU * p.walk_step_hz;
    for (name, got, want, w) in
        [("fore-aft", &shown.0, &expected.0, w), ("sideways", &shown.1, &expected.1, 0.5 * w)]
    {
        let (got, want) = (amplitude(got, w), amplitude(want, w));
        // And what a/g and the lag alone say, to the first order.
        let asked = if name == "fore-aft" { p.walk_fore_aft_mps2 } else { p.walk_sideways_mps2 };
        let first_order = asked / G / (1.0 + (w * p.tilt_settle_s).powi(2)).sqrt();
        assert!((got / want - 1.0).abs() < 0.05, "{name}: lean {got:.4} rad, want {want:.4}");
        assert!(
            (got / first_order - 1.0).abs() < 0.25,
            "{name}: {got:.4} against {first_order:.4}"
        );
    }
}

#[test]
fn the_gps_follows_the_walker_and_falls_silent_in_its_outage() {
    let p = RigParams { gps_outage_at_s: 40.0, gps_outage_s: 20.0, ..RigParams::default() };
    let (rig, out) = run(&p, 2, 120.0);
    let truths = truths(&out);
    let frame = LocalNed::new(rig.eye());
    let walked = frame.to_ned(&truths.last().expect("truth").2).truncate().length();
    assert!(walked > 30.0, "walked {walked:.1} m");
    let (mut errors, mut speeds) = (Vec::new(), Vec::new());
    for s in &out {
        let Sample::Nmea(sentence, fix) = &s.sample else { continue };
        let in_outage = (40.0..60.0).contains(&s.t_s);
        match (&sentence.data, fix) {
            (sightline_sensors::nmea::Data::Gga(g), _) if in_outage => {
                assert_eq!(g.quality, Some(FixQuality::None), "at {}", s.t_s);
                assert!(g.lat_deg.is_none() && g.lon_deg.is_none(), "a position at {}", s.t_s);
                assert!(fix.is_none(), "a no-fix GGA is no fix");
            }
            (sightline_sensors::nmea::Data::Rmc(r), _) if in_outage => {
                assert_eq!(r.status, Some(sightline_sensors::nmea::Status::Invalid));
                assert!(fix.is_none());
            }
            (sightline_sensors::nmea::Data::Gga(_), Some(f)) => {
                let truth = truths[truth_at(&truths, s.t_s)].2;
                let d = frame.to_ned(&f.position) - frame.to_ned(&truth);
                errors.push(d.truncate().length());
            }
            (sightline_sensors::nmea::Data::Rmc(r), Some(_)) => {
                let v = rig.walk().expect("walks").leg(s.t_s).expect("a leg");
                if !v.is_pause() && s.t_s > v.t0_s + 2.0 && s.t_s < v.t1_s - 2.0 {
                    speeds.push(r.speed_knots.expect("speed") * 1852.0 / 3600.0);
                }
            }
            _ => {}
        }
    }
    // The fixes scatter about the walker by the DGPS error (2.5 m RMS horizontal), not
    // by how far the walker went.
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!(rms < 3.0 * p.gps_error_m, "{rms:.2} m RMS over {} fixes", errors.len());
    let mean_speed = speeds.iter().sum::<f64>() / speeds.len() as f64;
    // The walker's speed, with its gait's fore-aft sway, within Doppler's error.
    assert!((mean_speed - p.walk_speed_mps).abs() < 0.1, "{mean_speed:.3} m/s");
}

#[test]
fn an_anomaly_turns_the_heading_as_the_field_it_reports_turns() {
    // No iron, no harmonic distortion, no noise: the compass's heading error is the
    // anomalies' alone, and the field it reports is the earth's and theirs.
    let p = RigParams {
        anomalies_per_100m: 5.0,
        anomaly_max_deg: 8.0,
        compass_reports_field: true,
        compass_distortion_pp_deg: 0.0,
        compass_noise_deg: 0.0,
        tilt_noise_deg: 0.0,
        ..RigParams::default()
    };
    let (_, out) = run(&p, 9, 150.0);
    let truths = truths(&out);
    let (decl, dip) = (p.declination_deg.to_radians(), p.dip_deg.to_radians());
    let (mut worst, mut biggest, mut strength_change, mut dip_change) = (0f64, 0f64, 0f64, 0f64);
    for s in &out {
        let Sample::Tcm2(w) = &s.sample else { continue };
        let seen = s.t_s - p.compass_latency_s;
        let q = attitude_at(&truths, seen);
        let b = q * w.field_ut.expect("the word carries the field");
        // The reported field's own azimuth, strength and dip.
        let azimuth = b.y.atan2(b.x);
        let turn = sightline_core::attitude::wrap_pi(azimuth - decl);
        strength_change = strength_change.max((b.length() / p.field_ut - 1.0).abs());
        dip_change = dip_change.max((b.z.atan2(b.truncate().length()) - dip).abs());
        // The heading read is the true one less the field's turn (the 0.1° output).
        let yaw = EulerZyx::from_quat(q).yaw_rad;
        let read = w.heading_rad.expect("heading");
        let error = sightline_core::attitude::wrap_pi(read + decl - yaw);
        worst = worst.max((error + turn).abs().to_degrees());
        biggest = biggest.max(turn.abs().to_degrees());
    }
    assert!(biggest > 2.0, "the walk passed no anomaly: {biggest:.2}°");
    assert!(biggest < 8.5, "an anomaly beyond its 8°: {biggest:.2}°");
    // Within the word's 0.1° and the compass's own 1 ms sampling of the motion.
    assert!(worst < 0.3, "heading against the field's turn: {worst:.3}°");
    // A local dipole changes the field's strength and dip too, as a magnetometer sees.
    assert!(strength_change > 0.01, "{strength_change}");
    assert!(dip_change.to_degrees() > 0.5, "{}", dip_change.to_degrees());
}

#[test]
fn the_walker_stands_still_first_and_sights_the_sun_where_it_stands() {
    // Malibu at 20:00 UTC in December: the sun some 30° up.
    let p = RigParams { utc_start_s: 72_000.0, sun_sightings: 2, ..RigParams::default() };
    let (rig, out) = run(&p, 3, 120.0);
    let walk = rig.walk().expect("walks");
    let events: Vec<(f64, String, String)> = out
        .iter()
        .filter_map(|s| match &s.sample {
            Sample::Event(e) => Some((e.t_s, e.kind.clone(), e.args.clone())),
            _ => None,
        })
        .collect();
    // Still from the start for the walk's still time, the walker standing.
    assert_eq!(events[0].1, "still", "{events:?}");
    let moving = events.iter().find(|e| e.1 == "moving").expect("moving").0;
    assert!((moving - sightline_sim::walk::STILL_S).abs() < 1e-6, "{moving}");
    assert!(walk.leg(moving - 0.1).is_some_and(|l| l.is_pause()));
    // Two sightings of the sun, each at a pause.
    let suns: Vec<f64> =
        events.iter().filter(|e| e.1 == "sighting" && e.2 == "sun").map(|e| e.0).collect();
    assert_eq!(suns.len(), 2, "{events:?}");
    for t in suns {
        assert!(walk.leg(t).is_some_and(|l| l.is_pause()), "a sun sighting while walking at {t}");
    }
}
