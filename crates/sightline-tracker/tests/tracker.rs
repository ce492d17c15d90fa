//! The hybrid tracker: wrap-around, the delayed compass comparison, skipped words, mode
//! switching, prediction, the worker, on synthetic motion whose truth is exact and on
//! the simulated rig.

use std::time::{Duration, Instant};

mod support;

use glam::{DQuat, DVec3};

use sightline_core::attitude::{EulerZyx, Tcm2Angles, wrap_pi};
use sightline_core::profile::Profile;
use sightline_sensors::Sample;
use sightline_sensors::source::{Pace, Source};
use sightline_sensors::{CompassReading, GyroSample};
use sightline_sim::source::SimSource;
use sightline_tracker::score::orientation_error;
use sightline_tracker::worker::{Command, Worker};
use sightline_tracker::{DeclinationSource, FilterKind, Mode, Tracker, TrackerConfig};

/// The paper's rates: gyros at 1 kHz, compass at 16 Hz, 92 ms late (section 4.2–4.3).
const GYRO_HZ: f64 = 1000.0;
const COMPASS_HZ: f64 = 16.0;
const LATENCY_S: f64 = 0.092;

fn gyro(t: f64, rate_rps: DVec3) -> Sample {
    Sample::Gyro(GyroSample { t_s: t, rate_rps, device_t_s: None })
}

fn word(t: f64, a: Tcm2Angles, error_code: u16) -> Sample {
    Sample::Tcm2(CompassReading {
        t_s: t,
        heading_rad: Some(a.heading_rad.rem_euclid(std::f64::consts::TAU)),
        pitch_rad: Some(a.pitch_rad),
        roll_rad: Some(a.roll_rad),
        field_ut: None,
        temperature_c: None,
        error_code,
        usable: error_code == 0,
    })
}

fn config(filter: FilterKind, latency_ms: f64) -> TrackerConfig {
    let mut profile = Profile::uncalibrated();
    profile.latency.compass_ms = latency_ms;
    TrackerConfig {
        filter,
        profile,
        declination: DeclinationSource::Fixed(0.0),
        ..TrackerConfig::default()
    }
}

/// Drive a tracker with exact gyros and an exact compass that is `LATENCY_S` late,
/// following `truth(t)` (with body rate `rate(t)`), for `seconds`. Calls `each` after
/// every gyro sample with the time and the truth then.
fn drive(
    tracker: &mut Tracker,
    seconds: f64,
    truth: impl Fn(f64) -> DQuat,
    rate: impl Fn(f64) -> DVec3,
    mut each: impl FnMut(&Tracker, f64, DQuat),
) {
    let n = (seconds * GYRO_HZ) as u64;
    let mut next_word = LATENCY_S;
    for i in 0..n {
        let t = i as f64 / GYRO_HZ;
        if t >= next_word {
            let seen = Tcm2Angles::from_quat(truth(t - LATENCY_S));
            tracker.push(t, &word(t, seen, 0));
            next_word += 1.0 / COMPASS_HZ;
        }
        tracker.push(t, &gyro(t, rate(t)));
        each(tracker, t, truth(t));
    }
}

fn heading_error_deg(q: DQuat, truth: DQuat) -> f64 {
    wrap_pi(Tcm2Angles::from_quat(q).heading_rad - Tcm2Angles::from_quat(truth).heading_rad)
        .to_degrees()
}

#[test]
fn heading_crosses_north_the_short_way() {
    // Still, the compass says 358°; then it says 2°. The estimate must go up through
    // 0°/360° (4°), never down through 180°.
    for filter in [FilterKind::Paper, FilterKind::Robust] {
        let mut tracker = Tracker::new(config(filter, 92.0));
        let mut worst_from_north = 0.0f64;
        for i in 0..20_000u64 {
            let t = i as f64 / GYRO_HZ;
            if i % 62 == 0 {
                let h = if t < 8.0 { 358.0 } else { 2.0 };
                let a =
                    Tcm2Angles { heading_rad: f64::to_radians(h), pitch_rad: 0.0, roll_rad: 0.0 };
                tracker.push(t, &word(t, a, 0));
            }
            tracker.push(t, &gyro(t, DVec3::ZERO));
            let h = Tcm2Angles::from_quat(tracker.estimate().ned_from_sensor).heading_rad;
            worst_from_north = worst_from_north.max(wrap_pi(h).abs().to_degrees());
        }
        let h = Tcm2Angles::from_quat(tracker.estimate().ned_from_sensor).heading_rad.to_degrees();
        assert!((h - 2.0).abs() < 0.05, "{filter:?}: settled at {h}°");
        // (Going the long way would pass 180°; ours may overshoot 2° by a hair: its
        // bias integral.)
        assert!(worst_from_north <= 2.1, "{filter:?}: went {worst_from_north}° from north");
    }
}

#[test]
fn the_late_compass_is_compared_against_the_estimate_of_its_moment() {
    // A steady 30°/s turn with exact gyros. A compass 92 ms late lags the truth by
    // 30 × 0.092 = 2.76°. Compared against the estimate of 92 ms ago it agrees with the
    // filter; compared against the present it drags the estimate back towards its lag.
    let rate = DVec3::new(0.0, 0.0, 30f64.to_radians());
    let truth = |t: f64| DQuat::from_rotation_z(rate.z * t);
    for filter in [FilterKind::Paper, FilterKind::Robust] {
        let final_error = |latency_ms: f64| {
            let mut tracker = Tracker::new(config(filter, latency_ms));
            let mut last = 0.0;
            drive(
                &mut tracker,
                20.0,
                truth,
                |_| rate,
                |tr, _, q| {
                    last = heading_error_deg(tr.estimate().ned_from_sensor, q);
                },
            );
            last
        };
        let compensated = final_error(92.0);
        let uncompensated = final_error(0.0);
        assert!(compensated.abs() < 0.05, "{filter:?}: compensated error {compensated}°");
        // The paper filter settles onto the compass' 2.76° lag; ours too, more slowly
        // while it sees motion (its compass gain is low while turning).
        assert!(uncompensated < -0.5, "{filter:?}: uncompensated error {uncompensated}°");
    }
}

#[test]
fn the_paper_filter_settles_on_the_compass_lag_without_compensation() {
    // The paper's filter at g_c = 0.05, 16 Hz: time constant 1/(0.05·16) = 1.25 s, so
    // after 20 s it sits on the lagging compass: −2.76° (30°/s × 92 ms).
    let rate = DVec3::new(0.0, 0.0, 30f64.to_radians());
    let mut tracker = Tracker::new(config(FilterKind::Paper, 0.0));
    let mut last = 0.0;
    drive(
        &mut tracker,
        20.0,
        |t| DQuat::from_rotation_z(rate.z * t),
        |_| rate,
        |tr, _, q| {
            last = heading_error_deg(tr.estimate().ned_from_sensor, q);
        },
    );
    assert!((last + 2.76).abs() < 0.1, "error {last}°");
}

#[test]
fn unusable_words_and_bad_samples_are_skipped() {
    for filter in FilterKind::ALL {
        let mut tracker = Tracker::new(config(filter, 92.0));
        let level = Tcm2Angles { heading_rad: 1.0, pitch_rad: 0.1, roll_rad: -0.05 };
        for i in 0..3000u64 {
            let t = i as f64 / GYRO_HZ;
            if i % 62 == 0 {
                tracker.push(t, &word(t, level, 0));
            }
            tracker.push(t, &gyro(t, DVec3::ZERO));
        }
        let before = tracker.estimate();
        assert!(before.health.initialized, "{filter:?}");
        // Far-off words with E002 (tilt) and E004 (magnetometer), a word without its
        // heading, NaNs: none may move the estimate.
        let wild = Tcm2Angles { heading_rad: 3.0, pitch_rad: 1.2, roll_rad: 1.2 };
        let t = 3.0;
        tracker.push(t, &word(t, wild, 0x002));
        tracker.push(t, &word(t, wild, 0x004));
        let Sample::Tcm2(mut no_heading) = word(t, wild, 0) else { unreachable!() };
        no_heading.heading_rad = None;
        tracker.push(t, &Sample::Tcm2(no_heading));
        let Sample::Tcm2(mut nan) = word(t, wild, 0) else { unreachable!() };
        nan.pitch_rad = Some(f64::NAN);
        tracker.push(t, &Sample::Tcm2(nan));
        tracker.push(t, &gyro(t, DVec3::new(f64::NAN, 0.0, 0.0)));
        tracker.push(t + 0.001, &gyro(t + 0.001, DVec3::ZERO));
        let after = tracker.estimate();
        let moved = after.ned_from_sensor.angle_between(before.ned_from_sensor);
        // (angle_between resolves about 1e-8 rad near zero.)
        assert!(moved < 1e-6, "{filter:?}: moved {moved} rad");
        assert_eq!(after.health.compass_skipped, 4, "{filter:?}");
        assert_eq!(after.health.rejected_samples, 1, "{filter:?}");
        assert!(after.ned_from_sensor.is_finite());
    }
}

#[test]
fn near_singular_tilt_gives_no_nan() {
    // Pitch up through 90° and over, with the compass words beyond ±50° flagged E002
    // as the TCM2 does.
    let rate = DVec3::new(0.0, 45f64.to_radians(), 0.0);
    for filter in [FilterKind::Paper, FilterKind::Robust] {
        let mut tracker = Tracker::new(config(filter, 92.0));
        let mut next_word = LATENCY_S;
        for i in 0..6000u64 {
            let t = i as f64 / GYRO_HZ;
            let truth = |t: f64| DQuat::from_rotation_y((rate.y * (t - 1.0)).max(0.0));
            if t >= next_word {
                let seen = truth(t - LATENCY_S);
                let e = EulerZyx::from_quat(seen);
                let code = if e.pitch_rad.abs() > 50f64.to_radians() { 0x002 } else { 0 };
                tracker.push(t, &word(t, Tcm2Angles::from_quat(seen), code));
                next_word += 1.0 / COMPASS_HZ;
            }
            let r = if t >= 1.0 { rate } else { DVec3::ZERO };
            tracker.push(t, &gyro(t, r));
            let e = tracker.estimate();
            assert!(e.ned_from_sensor.is_finite(), "{filter:?} at {t}: {e:?}");
            if e.health.initialized {
                let err = e.ned_from_sensor.angle_between(truth(t)).to_degrees();
                assert!(err < 1.0, "{filter:?} at {t} s: {err}° off");
            }
        }
    }
}

fn short_session(seconds: f64) -> (Vec<(f64, Sample)>, Profile) {
    support::session_samples(3, seconds)
}

#[test]
fn switching_modes_neither_resets_nor_disturbs_the_filter() {
    let (samples, profile) = short_session(20.0);
    for filter in FilterKind::ALL {
        let cfg = TrackerConfig { filter, profile: profile.clone(), ..TrackerConfig::default() };
        let mut steady = Tracker::new(cfg.clone());
        let mut switched = Tracker::new(cfg);
        let mut last_word = None;
        for (k, (t, s)) in samples.iter().enumerate() {
            // Switch mode every 700 samples, round the three.
            switched.set_mode(Mode::ALL[(k / 700) % 3]);
            steady.push(*t, s);
            switched.push(*t, s);
            if let Sample::Tcm2(c) = s {
                last_word = Some(*c);
            }
            let a = steady.estimate_in(Mode::Stabilized);
            let b = switched.estimate_in(Mode::Stabilized);
            assert_eq!(a.ned_from_sensor, b.ned_from_sensor, "{filter:?} at {t}");
            assert_eq!(a.rate_rps, b.rate_rps);
            // Whatever is reported, it is that mode's own estimate.
            // (Compared as text: a NaN time before the first word is not equal to itself.)
            assert_eq!(
                format!("{:?}", switched.estimate()),
                format!("{:?}", switched.estimate_in(switched.mode()))
            );
        }
        // Raw is the compass alone with the declination: the last word's heading plus
        // the profile's 11.5°.
        let raw = switched.estimate_in(Mode::Raw);
        let c = last_word.expect("words");
        let expect = (c.heading_rad.expect("heading") + 11.5f64.to_radians())
            .rem_euclid(std::f64::consts::TAU);
        let got = Tcm2Angles::from_quat(raw.ned_from_sensor).heading_rad;
        assert!(wrap_pi(got - expect).abs() < 1e-9, "raw {got} vs {expect}");
        assert_eq!(raw.rate_rps, DVec3::ZERO, "raw mode does not predict");
    }
}

#[test]
fn stabilized_beats_calibrated_beats_raw_on_the_simulated_rig() {
    // With the rig's ideal calibration, the distortion (25° p-p) is what raw suffers
    // from; calibrated suffers the compass' lag and noise while the head moves;
    // stabilized should be well under the paper's "typical under 1°".
    let (samples, profile) = short_session(60.0);
    for filter in [FilterKind::Paper, FilterKind::Robust] {
        let mut tracker = Tracker::new(TrackerConfig {
            filter,
            profile: profile.clone(),
            ..TrackerConfig::default()
        });
        let mut sums = [0.0f64; 3];
        let mut n = 0u64;
        for (t, s) in &samples {
            if let Sample::Truth(truth) = s
                && *t > 10.0
            {
                for (k, mode) in Mode::ALL.iter().enumerate() {
                    let e = tracker.estimate_in(*mode);
                    let err = orientation_error(e.predict(*t), truth.ned_from_sensor).total_rad;
                    sums[k] += err * err;
                }
                n += 1;
            }
            tracker.push(*t, s);
        }
        let rms = sums.map(|s| (s / n as f64).sqrt().to_degrees());
        eprintln!(
            "{filter:?}: raw {:.2}°, calibrated {:.2}°, stabilized {:.2}° RMS",
            rms[0], rms[1], rms[2]
        );
        assert!(rms[0] > 5.0, "{filter:?}: raw {rms:?}");
        assert!(rms[1] < rms[0] && rms[2] < rms[1], "{filter:?}: {rms:?}");
        assert!(rms[2] < 1.0, "{filter:?}: stabilized {rms:?}");
    }
}

#[test]
fn prediction_carries_a_steady_turn_to_any_horizon() {
    // A steady turn about a tilted axis: the true orientation at t + h is the present
    // one turned by ω h, which is what the predictor must give, for a frame (16.7 ms)
    // and for a long display pipeline (250 ms).
    let omega = DVec3::new(0.3, -0.2, 1.2);
    let q0 = EulerZyx::from_degrees(20.0, 5.0, -3.0).to_quat();
    let truth = move |t: f64| q0 * DQuat::from_scaled_axis(omega * t);
    for filter in [FilterKind::Paper, FilterKind::Robust] {
        let mut tracker = Tracker::new(config(filter, 92.0));
        drive(&mut tracker, 10.0, truth, |_| omega, |_, _, _| {});
        let e = tracker.estimate();
        for h in [1.0 / 60.0, 0.25] {
            let predicted = e.predict(e.t_s + h);
            let err_predicted = predicted.angle_between(truth(e.t_s + h)).to_degrees();
            let err_held = e.ned_from_sensor.angle_between(truth(e.t_s + h)).to_degrees();
            let err_now = e.ned_from_sensor.angle_between(truth(e.t_s)).to_degrees();
            assert!(
                err_predicted < err_now + 0.08,
                "{filter:?} h {h}: predicted {err_predicted}° (now {err_now}°)"
            );
            assert!(err_held > 1.0, "{filter:?}: holding would be {err_held}° off");
        }
    }
}

#[test]
fn the_worker_publishes_and_obeys() {
    let rig = support::session_rig(5, 8.0);
    let profile = rig.ideal_profile();
    let source: Box<dyn Source> = Box::new(SimSource::new(rig, Pace::AsFastAsPossible));
    let mut worker = Worker::spawn(
        source,
        TrackerConfig { profile, ..TrackerConfig::default() },
        Mode::Stabilized,
    )
    .expect("spawns");
    let deadline = Instant::now() + Duration::from_mins(1);
    while !worker.stats().ended.load(std::sync::atomic::Ordering::Relaxed) {
        assert!(Instant::now() < deadline, "the worker never finished the source");
        let e = worker.latest();
        assert!(e.ned_from_sensor.is_finite());
        std::thread::sleep(Duration::from_millis(2));
    }
    let e = worker.latest();
    assert!(e.health.initialized);
    assert_eq!(e.mode, Mode::Stabilized);
    assert!(e.t_s > 7.9, "the last estimate is at {}", e.t_s);
    assert!(worker.send(Command::SetMode(Mode::Raw)));
    let deadline = Instant::now() + Duration::from_secs(10);
    while worker.latest().mode != Mode::Raw {
        assert!(Instant::now() < deadline, "the mode never switched");
        std::thread::sleep(Duration::from_millis(2));
    }
    let report = worker.stop().expect("joins");
    assert!(report.samples > 8000, "{} samples", report.samples);
    assert_eq!(report.source_errors, 0);
    assert_eq!(report.last.mode, Mode::Raw);
}

/// The bound while the compass is lost grows with the turn the gyros measured since the
/// last trusted word, summed in the earth's frame: a scale error (the profile's
/// `gyro_scale_sigma`, half a percent by default) makes an error of that share of a
/// turn, and a turn back undoes it.
#[test]
fn the_bound_grows_with_the_turn_made_while_the_compass_is_lost() {
    /// The turn `turn` makes in its 4 s.
    fn turn_total(turn: fn(f64) -> f64) -> f64 {
        (0..4000).map(|i| turn(f64::from(i) / GYRO_HZ) / GYRO_HZ).sum()
    }
    let bound_after = |turn: fn(f64) -> f64| {
        let mut cfg = config(FilterKind::Robust, 92.0);
        // A measured compass map and latency, so the gyros' terms show.
        cfg.profile.bound.map_residual_deg = 0.1;
        cfg.profile.bound.latency_sigma_ms = 1.0;
        let mut tracker = Tracker::new(cfg);
        // 5 s still with the compass, then 4 s of turning with every word E002.
        let rate = |t: f64| if t < 5.0 { 0.0 } else { turn(t - 5.0) };
        let mut heading = 0.0;
        let n = (10.0 * GYRO_HZ) as u64;
        let mut next_word = LATENCY_S;
        for i in 0..n {
            let t = i as f64 / GYRO_HZ;
            if t >= next_word {
                let seen = Tcm2Angles { heading_rad: 0.3, pitch_rad: 0.0, roll_rad: 0.0 };
                tracker.push(t, &word(t, seen, if t < 5.0 { 0 } else { 0x002 }));
                next_word += 1.0 / COMPASS_HZ;
            }
            heading += rate(t) / GYRO_HZ;
            tracker.push(t, &gyro(t, DVec3::new(0.0, 0.0, rate(t))));
        }
        let e = tracker.estimate();
        assert!((heading - turn_total(turn)).abs() < 0.01, "turned {heading}");
        e.bound(e.t_s).orientation_deg()
    };
    // One whole turn in 4 s, then 1 s still.
    let once_round = bound_after(|t| if t < 4.0 { std::f64::consts::TAU / 4.0 } else { 0.0 });
    // Half a turn out and back.
    let out_and_back = bound_after(|t| {
        if t < 2.0 {
            std::f64::consts::PI / 2.0
        } else if t < 4.0 {
            -std::f64::consts::PI / 2.0
        } else {
            0.0
        }
    });
    // A turn at half a percent is 1.8° at 1σ; the bias's 0.1 °/s (the uncalibrated
    // default) for the 5 s since the last trusted word 0.5°; the map's 0.1° and the
    // floor's 0.05°. At 95 %: 2.448 σ.
    let k95 = sightline_core::bound::K95;
    let expected =
        |turn_deg: f64| k95 * (turn_deg.powi(2) + 0.5f64.powi(2) + 0.1f64.powi(2)).sqrt();
    assert!((once_round - expected(1.8)).abs() < 0.15, "{once_round} against {}", expected(1.8));
    assert!(
        (out_and_back - expected(0.0)).abs() < 0.15,
        "{out_and_back} against {}",
        expected(0.0)
    );
}
