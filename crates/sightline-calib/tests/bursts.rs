//! Gyro lines delivered in bursts (a USB serial adapter hands over 16 at once, with one
//! receive time): the tracker's input gives each sample its time back from the stream's
//! rate (DESIGN.md, "Time"), so a burst-stamped log gives the same estimate as its
//! ideally stamped twin, and calibration finds the same latency from either.

use std::path::{Path, PathBuf};

use glam::DQuat;
use sightline_calib::{self as calib, Collected};
use sightline_core::landmarks::{self, LandmarkSet};
use sightline_core::profile::Profile;
use sightline_sensors::Sample;
use sightline_sensors::clock::DEVICE_WINDOW_S;
use sightline_sensors::log::LogReader;
use sightline_sensors::progress::Quiet;
use sightline_sim::{Rig, RigParams, Scenario, simulate};
use sightline_tracker::{FilterKind, Tracker, TrackerConfig};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-bursts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn site() -> LandmarkSet {
    landmarks::bundled_site("hrl-254").expect("bundled").expect("loads")
}

/// The same rig and seed, its gyro delivered sample by sample and in bursts of 16.
fn twins(scenario: Scenario, seed: u64, duration_s: Option<f64>) -> (PathBuf, PathBuf, Profile) {
    twins_with(scenario, seed, duration_s, &[])
}

/// The same rig and seed, its gyro delivered sample by sample and in bursts of 16 with
/// `more` rig parameters.
fn twins_with(
    scenario: Scenario,
    seed: u64,
    duration_s: Option<f64>,
    more: &[&str],
) -> (PathBuf, PathBuf, Profile) {
    let site = site();
    let mut paths = Vec::new();
    for burst in [1, 16] {
        let mut given = vec![format!("gyro_burst={burst}")];
        if burst > 1 {
            given.extend(more.iter().map(|m| (*m).to_owned()));
        }
        let params = RigParams::default().with_overrides(&given).expect("known name");
        let path = temp(&format!("{scenario}-{seed}-burst-{burst}-{}.log", more.len()));
        simulate(scenario, &site, &params, seed, duration_s, &path, &mut Quiet).expect("simulates");
        paths.push(path);
    }
    let ideal = Rig::new(scenario, &site, &RigParams::default(), seed, duration_s).ideal_profile();
    (paths.remove(0), paths.remove(0), ideal)
}

/// The stabilized estimate after each gyro sample of the log (`None` before the first
/// compass word), and the share of gyro lines that share their receive time with the
/// one before.
fn estimates(path: &Path, config: &TrackerConfig) -> (Vec<Option<DQuat>>, f64) {
    let mut tracker = Tracker::new(config.clone());
    let mut log = LogReader::open(path).expect("opens");
    let (mut out, mut shared, mut last_t) = (Vec::new(), 0usize, f64::NAN);
    while let Some(r) = log.next_record() {
        let r = r.expect("well formed");
        let sample = r.sample().expect("decodes");
        if matches!(sample, Sample::Gyro(_)) {
            shared += usize::from((r.t_s - last_t).abs() < 1e-9);
            last_t = r.t_s;
        }
        if tracker.push(r.t_s, &sample) {
            let e = tracker.estimate();
            out.push(e.health.initialized.then_some(e.ned_from_sensor));
        }
    }
    let share = shared as f64 / out.len().max(1) as f64;
    (out, share)
}

#[test]
fn a_burst_stamped_log_tracks_as_its_ideally_stamped_twin() {
    let (ideal, bursty, profile) = twins(Scenario::Session, 4, Some(60.0));
    for filter in [FilterKind::Robust, FilterKind::Paper] {
        let config = TrackerConfig { filter, profile: profile.clone(), ..TrackerConfig::default() };
        let (a, share_a) = estimates(&ideal, &config);
        let (b, share_b) = estimates(&bursty, &config);
        assert_eq!(a.len(), b.len(), "the same gyro samples");
        assert!(share_a < 0.01 && share_b > 0.9, "bursts: {share_a} and {share_b}");
        // The bound: after each gyro sample, matched by index, within 0.05°
        // (from the first sample after which both have seen a compass word).
        let both = a.iter().zip(&b).filter_map(|(p, q)| p.zip(*q));
        let worst = both.map(|(p, q)| p.angle_between(q).to_degrees()).fold(0.0, f64::max);
        let started = a.iter().zip(&b).position(|(p, q)| p.is_some() && q.is_some());
        assert!(started.is_some_and(|k| k < 200), "both start within 0.2 s: {started:?}");
        assert!(worst < 0.05, "{filter}: worst difference {worst:.4}°");
    }
}

/// Device clocks (issue 14): the gyro's lines carry the device's own sample time (its
/// clock 100 s ahead and 50 ppm fast), delivered in bursts of 16 with up to 8 ms of
/// jitter on top — the tracker maps the device times onto the session clock and tracks
/// as the ideally stamped twin, within 0.05° matched by sample index.
#[test]
fn a_jittery_bursty_stream_with_device_times_tracks_as_its_ideal_twin() {
    let more = ["gyro_burst_jitter_s=0.008", "gyro_device_clock=true"];
    let (ideal, bursty, profile) = twins_with(Scenario::Session, 4, Some(60.0), &more);
    let first_gyro = std::fs::read_to_string(&bursty)
        .expect("log")
        .lines()
        .find(|l| l.contains(" gyro "))
        .map(str::to_owned)
        .expect("a gyro line");
    assert_eq!(first_gyro.split_whitespace().count(), 6, "t gyro gx gy gz dev_t_s: {first_gyro}");
    for filter in [FilterKind::Robust, FilterKind::Paper] {
        let config = TrackerConfig { filter, profile: profile.clone(), ..TrackerConfig::default() };
        let (a, _) = estimates(&ideal, &config);
        let (b, share) = estimates(&bursty, &config);
        assert_eq!(a.len(), b.len(), "the same gyro samples");
        assert!(share > 0.9, "bursts: {share}");
        // From the first sample after the device clock's window has filled (before it, its
        // least lag still holds the first bursts' jitter: the mapping is late by up to
        // their least jitter, a few ms, as any such driver is while it converges).
        let settled = (DEVICE_WINDOW_S * 1000.0) as usize;
        let both = a.iter().zip(&b).skip(settled).filter_map(|(p, q)| p.zip(*q));
        let worst = both.map(|(p, q)| p.angle_between(q).to_degrees()).fold(0.0, f64::max);
        let early = a.iter().zip(&b).take(settled).filter_map(|(p, q)| p.zip(*q));
        let early = early.map(|(p, q)| p.angle_between(q).to_degrees()).fold(0.0, f64::max);
        println!("{filter}: worst {worst:.4}° after the window, {early:.4}° before it");
        assert!(worst < 0.05, "{filter}: worst difference {worst:.4}°");
    }
}

#[test]
fn calibration_finds_the_same_latency_and_bias_from_bursts() {
    let (ideal, bursty, truth) = twins(Scenario::Calibration, 5, None);
    let site = site();
    let mut found = Vec::new();
    for path in [&ideal, &bursty] {
        let collected = Collected::from_log(path, &mut Quiet).expect("reads");
        let (profile, report) =
            calib::calibrate(&collected, Some(&site), &calib::Options::default());
        assert!(report.latency.is_some(), "{report}");
        found.push(profile);
    }
    let (a, b) = (&found[0], &found[1]);
    assert!(
        (a.latency.compass_ms - b.latency.compass_ms).abs() < 1.0,
        "latency {} ms sample by sample, {} ms in bursts (truth {})",
        a.latency.compass_ms,
        b.latency.compass_ms,
        truth.latency.compass_ms
    );
    for axis in 0..3 {
        assert!((a.gyro.bias_dps[axis] - b.gyro.bias_dps[axis]).abs() < 1e-3);
    }
}
