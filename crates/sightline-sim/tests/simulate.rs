//! The simulated rig: deterministic per seed, the calibration scenario's events, and the
//! sensors' physics as the parameters say (gyro bias, compass latency and distortion,
//! level tilt, DGPS error).

use std::path::{Path, PathBuf};

use glam::DQuat;
use sightline_core::attitude::{EulerZyx, TiltConvention};
use sightline_core::geo::LocalNed;
use sightline_core::landmarks;
use sightline_sensors::Sample;
use sightline_sensors::log::LogReader;
use sightline_sensors::progress::Quiet;
use sightline_sim::{RigParams, Scenario, simulate};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-sim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn samples(path: &Path) -> Vec<(f64, Sample)> {
    let mut log = LogReader::open(path).expect("opens");
    let mut out = Vec::new();
    while let Some(r) = log.next_record() {
        let r = r.expect("well formed");
        out.push((r.t_s, r.sample().unwrap_or_else(|e| panic!("line {}: {e}", r.line))));
    }
    out
}

#[test]
fn the_same_seed_gives_the_same_log() {
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let p = RigParams::default();
    let (a, b, c) = (temp("a.log"), temp("b.log"), temp("c.log"));
    simulate(
        Scenario::Session,
        &site,
        &p,
        7,
        Some(20.0),
        &a,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    simulate(
        Scenario::Session,
        &site,
        &p,
        7,
        Some(20.0),
        &b,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    simulate(
        Scenario::Session,
        &site,
        &p,
        8,
        Some(20.0),
        &c,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let read = |p: &Path| std::fs::read(p).expect("read");
    assert_eq!(read(&a), read(&b));
    assert_ne!(read(&a), read(&c));
}

#[test]
fn the_calibration_scenario_has_its_events_and_physics() {
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let params = RigParams::default();
    let path = temp("cal.log.gz");
    simulate(
        Scenario::Calibration,
        &site,
        &params,
        3,
        None,
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let all = samples(&path);

    let events: Vec<(f64, String, String)> = all
        .iter()
        .filter_map(|(t, s)| match s {
            Sample::Event(e) => Some((*t, e.kind.clone(), e.args.clone())),
            _ => None,
        })
        .collect();
    let kinds = |k: &str| events.iter().filter(|e| e.1 == k).count();
    assert_eq!(kinds("still"), 1);
    assert_eq!(kinds("moving"), 1);
    assert_eq!(kinds("turntable"), 72, "5° steps over a full turn");
    assert_eq!(kinds("sighting"), site.landmarks.len());
    assert!(events.iter().filter(|e| e.1 == "sighting").all(|e| site.get(&e.2).is_some()));

    // Truth, for comparisons: (t, yaw, pitch, roll).
    let truth: Vec<(f64, EulerZyx)> = all
        .iter()
        .filter_map(|(t, s)| match s {
            Sample::Truth(tr) => Some((*t, EulerZyx::from_quat(tr.ned_from_sensor))),
            _ => None,
        })
        .collect();
    let truth_at = |t: f64| {
        let k = truth.partition_point(|x| x.0 < t).min(truth.len() - 1);
        truth[k].1
    };

    // Gyro bias: the mean rate over the still period is the configured bias.
    let (still, moving) = (events[0].0, events[1].0);
    let rates: Vec<glam::DVec3> = all
        .iter()
        .filter(|(t, _)| *t > still && *t < moving)
        .filter_map(|(_, s)| match s {
            Sample::Gyro(g) => Some(g.rate_rps),
            _ => None,
        })
        .collect();
    let mean_dps = rates.iter().copied().sum::<glam::DVec3>() / rates.len() as f64
        * (180.0 / std::f64::consts::PI);
    let bias = glam::DVec3::from_array(params.gyro_bias_dps);
    // 10 s of 0.05 °/s white noise at 1 kHz averages to 0.0005 °/s; the bias walks by
    // 0.002 °/s·√s × √10 s ≈ 0.006 °/s; the rig rests, so nothing else moves.
    assert!((mean_dps - bias).abs().max_element() < 0.02, "mean {mean_dps} vs bias {bias}");

    // Compass: heading minus the true magnetic heading one latency earlier, on the
    // turntable (level and still): the distortion, 25° peak to peak, plus 0.2° noise.
    let decl = params.declination_deg;
    let turntable: Vec<f64> = events.iter().filter(|e| e.1 == "turntable").map(|e| e.0).collect();
    let mut errors = Vec::new();
    for (t, s) in &all {
        let Sample::Tcm2(c) = s else { continue };
        let on_table = turntable.iter().any(|&t0| *t > t0 + 0.1 && *t < t0 + 1.4);
        if !on_table {
            continue;
        }
        let truth = truth_at(t - params.compass_latency_s);
        let err = (c.heading_rad.expect("heading").to_degrees() + decl
            - truth.yaw_rad.to_degrees()
            + 540.0)
            .rem_euclid(360.0)
            - 180.0;
        errors.push(err);
        assert!(c.usable);
        // Level on the table: the tilt sensor reads ~0 (noise 0.1°, jitter off while held).
        assert!(c.pitch_rad.expect("pitch").to_degrees().abs() < 0.6, "{c:?}");
        assert!(c.roll_rad.expect("roll").to_degrees().abs() < 0.6, "{c:?}");
    }
    // Nowhere does the head tilt the fluid sensor wildly: the largest tilt errors come
    // from turning (0.1 m lever arm) and the fluid's lag behind the closing nods and
    // rolls (to ±10°), a few degrees; a step in the modelled motion would show as tens
    // of degrees here.
    for (t, s) in &all {
        if let Sample::Tcm2(c) = s {
            assert!(c.usable, "{t}: {c:?}");
            let truth = truth_at(t - params.compass_latency_s);
            let off = c.roll_rad.expect("roll").to_degrees() - truth.roll_rad.to_degrees();
            assert!(off.abs() < 10.0, "{t}: {c:?} against a roll of {truth:?}");
        }
    }
    let pp = errors.iter().copied().fold(f64::MIN, f64::max)
        - errors.iter().copied().fold(f64::MAX, f64::min);
    assert!(errors.len() > 500, "{}", errors.len());
    assert!((20.0..=30.0).contains(&pp), "distortion {pp}° peak to peak (the paper: 20–30°)");

    // DGPS: fixes within a few metres of the standpoint (2.5 m RMS, a 60 s random walk).
    let eye = site.default_standpoint().expect("standpoint").position;
    let frame = LocalNed::new(eye);
    let mut fixes = 0;
    for (_, s) in &all {
        if let Sample::Nmea(_, Some(fix)) = s {
            let mut p = fix.position;
            if !p.height_m.is_finite() {
                p.height_m = eye.height_m;
            }
            let off = frame.to_ned(&p);
            assert!(off.x.hypot(off.y) < 12.0, "{off}");
            assert_eq!(fix.quality, sightline_sensors::FixQuality::Dgps);
            fixes += 1;
        }
    }
    assert!(fixes > 400, "GGA and RMC at 1 Hz: {fixes}");
}

#[test]
fn the_long_scenario_drifts_its_distortion_and_parameters_override_by_name() {
    let site = landmarks::bundled_site("webster-field").expect("bundled").expect("loads");
    let path = temp("long.log");
    let params = RigParams::default()
        .with_overrides(&["gyro_rate_hz=200".into(), "compass_latency_s=0.12".into()])
        .expect("known names");
    let summary = simulate(
        Scenario::Long,
        &site,
        &params,
        1,
        Some(60.0),
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    assert!((summary.gyro as f64 - 60.0 * 200.0).abs() <= 1.0, "{summary:?}");
    let log = LogReader::open(&path).expect("opens");
    assert_eq!(log.meta("scenario"), Some("long"));
    let rig: serde_json::Value = serde_json::from_str(log.meta("rig").expect("rig")).expect("json");
    assert_eq!(rig["compass_distortion_drift_deg_per_h"], 6.0);
    assert_eq!(rig["compass_latency_s"], 0.12);
    assert!(RigParams::default().with_overrides(&["no_such=1".into()]).is_err());
    assert!(RigParams::default().with_overrides(&["gyro_noise_dps=fast".into()]).is_err());
}

#[test]
fn the_compass_words_describe_the_moment_one_latency_before_their_receipt() {
    // Without distortion and noise, what is left of the heading error is the latency:
    // during the head swings a word matches the truth 92 ms before its receipt, not the
    // truth at its receipt.
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let params = RigParams::default()
        .with_overrides(&["compass_distortion_pp_deg=0".into(), "compass_noise_deg=0".into()])
        .expect("known names");
    let path = temp("latency.log");
    simulate(
        Scenario::Session,
        &site,
        &params,
        5,
        Some(60.0),
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let all = samples(&path);
    let truth: Vec<(f64, f64)> = all
        .iter()
        .filter_map(|(t, s)| match s {
            Sample::Truth(tr) => Some((*t, EulerZyx::from_quat(tr.ned_from_sensor).yaw_rad)),
            _ => None,
        })
        .collect();
    let yaw_at = |t: f64| {
        let k = truth.partition_point(|x| x.0 < t).clamp(1, truth.len() - 1);
        let ((t0, y0), (t1, y1)) = (truth[k - 1], truth[k]);
        let dy = (y1 - y0 + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        y0 + dy * ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
    };
    let rms = |lag: f64| {
        let e: Vec<f64> = all
            .iter()
            .filter_map(|(t, s)| match s {
                Sample::Tcm2(c) if *t > 1.0 => {
                    let d = c.heading_rad.expect("heading").to_degrees() + params.declination_deg
                        - yaw_at(t - lag).to_degrees();
                    let d = (d + 540.0).rem_euclid(360.0) - 180.0;
                    Some(d * d)
                }
                _ => None,
            })
            .collect();
        (e.iter().sum::<f64>() / e.len() as f64).sqrt()
    };
    let (late, now) = (rms(params.compass_latency_s), rms(0.0));
    // The word's heading is printed to 0.1°, and the truth is sampled at 200 Hz: a few
    // hundredths of a degree remain.
    assert!(late < 0.1, "heading RMS against the truth one latency earlier: {late:.3}°");
    assert!(now > 10.0 * late, "against the truth at receipt: {now:.2}°");
}

#[test]
fn the_compass_reports_its_tilt_in_the_convention_it_is_given() {
    // Wide nods and rolls (up to 45°), an instant fluid sensor on the neck's pivot, no
    // tilt noise: each word's tilt is the truth one latency before its receipt, in the
    // rig's convention (DESIGN.md, "TCM2 angles"), to its 0.1° resolution, and not in the
    // other one.
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    for (convention, other) in [
        (TiltConvention::Paper, TiltConvention::Axis),
        (TiltConvention::Axis, TiltConvention::Paper),
    ] {
        let params = RigParams::default()
            .with_overrides(&[
                format!("compass_convention={convention}"),
                "nod_deg=15".into(),
                "head_roll_deg=15".into(),
                "tilt_noise_deg=0".into(),
                "tilt_settle_s=0.0001".into(),
                "lever_arm_m=0".into(),
                "jitter_deg=0".into(),
            ])
            .expect("known names");
        let path = temp(&format!("convention-{convention}.log"));
        simulate(Scenario::Session, &site, &params, 3, Some(60.0), &path, &mut Quiet)
            .expect("simulates");
        let all = samples(&path);
        let truth: Vec<(f64, DQuat)> = all
            .iter()
            .filter_map(|(t, s)| match s {
                Sample::Truth(tr) => Some((*t, tr.ned_from_sensor)),
                _ => None,
            })
            .collect();
        let at = |t: f64| {
            let k = truth.partition_point(|x| x.0 < t).clamp(1, truth.len() - 1);
            let ((t0, a), (t1, b)) = (truth[k - 1], truth[k]);
            a.slerp(b, ((t - t0) / (t1 - t0)).clamp(0.0, 1.0))
        };
        let rms = |c: TiltConvention| {
            let mut sq = Vec::new();
            for (t, s) in &all {
                if let Sample::Tcm2(w) = s
                    && w.usable
                    && *t > 1.0
                {
                    let (p, r) = c.tilt_of(at(t - params.compass_latency_s));
                    let (wp, wr) = (w.pitch_rad.expect("pitch"), w.roll_rad.expect("roll"));
                    sq.push((wp - p).to_degrees().powi(2) + (wr - r).to_degrees().powi(2));
                }
            }
            (sq.iter().sum::<f64>() / sq.len() as f64).sqrt()
        };
        let (own, theirs) = (rms(convention), rms(other));
        // 0.1° steps leave 0.04° RMS in each of the two angles; the 200 Hz truth a little.
        assert!(own < 0.1, "{convention}: {own:.3}° RMS against its own convention");
        assert!(theirs > 5.0 * own, "{convention}: {theirs:.3}° against {other}");
    }
}

/// A site of 2 000 landmarks: the calibration run sights 48 of them, spread over their
/// bearings (each sighting holds ~3.7 s: 100 000 landmarks made a run of four days,
/// written as 25 GB, and `view` on such a file seemed to hang while it calibrated).
#[test]
fn a_site_of_thousands_of_landmarks_is_sighted_in_a_bounded_run() {
    use sightline_sim::MAX_SIGHTED;
    let mut site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let first = site.landmarks[0].clone();
    let frame = LocalNed::new(site.eye(None, None, None).expect("a standpoint"));
    site.landmarks = (0..2000)
        .map(|k| {
            let b = f64::from(k) * 0.618_034 * std::f64::consts::TAU;
            let r = 1000.0 + 10.0 * f64::from(k);
            let mut l = first.clone();
            l.id = format!("lm-{k}");
            l.position = frame.to_geodetic(glam::DVec3::new(r * b.cos(), r * b.sin(), -30.0));
            l
        })
        .collect();
    let path = temp("many.log.gz");
    simulate(Scenario::Calibration, &site, &RigParams::default(), 1, None, &path, &mut Quiet)
        .expect("simulates");
    let (mut sighted, mut last_t) = (std::collections::BTreeSet::new(), 0.0);
    let mut log = LogReader::open(&path).expect("opens");
    while let Some(r) = log.next_record() {
        let r = r.expect("well formed");
        last_t = r.t_s;
        if r.stream == "event" && r.payload.starts_with("sighting ") {
            sighted.insert(r.payload.split_whitespace().nth(1).expect("an id").to_owned());
        }
    }
    assert_eq!(sighted.len(), MAX_SIGHTED, "{sighted:?}");
    // Spread over the bearings: every quarter of the horizon has some.
    let quarter = |id: &str| {
        let k: u32 = id.trim_start_matches("lm-").parse().expect("ours");
        ((f64::from(k) * 0.618_034).fract() * 4.0) as usize
    };
    let mut quarters = [0; 4];
    for id in &sighted {
        quarters[quarter(id)] += 1;
    }
    assert!(quarters.iter().all(|&n| n >= 8), "{quarters:?}");
    assert!(last_t < 600.0, "a bounded run: {last_t} s");
}
