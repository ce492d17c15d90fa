//! The tracker on real data: BROAD trials (Laidig et al., *Data* 2021) in
//! `../shared/data/broad`, scored with BROAD's metric. One trial from each group
//! (rotation, translation, tapping, magnet); the whole table, all 20 trials, is made by
//! `tools/broad_table.py` and is in README.
//!
//! The claims checked are issue 4's: on the TCM2-style logs the stabilized mode beats
//! the raw compass and the 92 ms compensation beats none; on the 9-axis logs our filter
//! is within 10 % of VQF or better.

use std::path::{Path, PathBuf};

use sightline_testdata as support;

use sightline_core::profile::Profile;
use sightline_tracker::replay::{ReplayOptions, replay};
use sightline_tracker::{DeclinationSource, FilterKind, Mode, TrackerConfig};

const TRIALS: [&str; 4] = [
    "02_undisturbed_slow_rotation_B",
    "12_undisturbed_slow_translation_C",
    "24_disturbed_tapping_A",
    "34_disturbed_attached_magnet_3cm",
];

/// The trial's log, or `None` (and a line saying what `test` skips) without the data.
fn trial(test: &str, name: &str, kind: &str) -> Option<PathBuf> {
    support::shared_data(test, &format!("broad/{name}.{kind}.log.gz"))
}

/// Total RMSE, degrees, over `movement 1`.
fn total_rmse(log: &Path, mode: Mode, filter: FilterKind, latency_ms: f64) -> f64 {
    let mut profile = Profile::uncalibrated();
    profile.latency.compass_ms = latency_ms;
    let config = TrackerConfig {
        filter,
        profile,
        // BROAD's north is the magnetometer's: no declination.
        declination: DeclinationSource::Fixed(0.0),
        ..TrackerConfig::default()
    };
    let summary = replay(
        log,
        config,
        mode,
        &ReplayOptions::default(),
        None,
        &mut |e: &sightline_sensors::log::LogError| panic!("{e}"),
    )
    .expect("replays");
    assert_eq!(summary.bad_lines, 0);
    summary.broad.expect("the log has truth").total_deg
}

#[test]
fn stabilized_beats_raw_and_latency_compensation_beats_none() {
    let test = "stabilized_beats_raw_and_latency_compensation_beats_none";
    let (mut compensated, mut uncompensated) = (0.0, 0.0);
    for name in TRIALS {
        let Some(log) = trial(test, name, "tcm2") else {
            return;
        };
        let raw = total_rmse(&log, Mode::Raw, FilterKind::Paper, 92.0);
        let paper = total_rmse(&log, Mode::Stabilized, FilterKind::Paper, 92.0);
        let paper_late = total_rmse(&log, Mode::Stabilized, FilterKind::Paper, 0.0);
        let robust = total_rmse(&log, Mode::Stabilized, FilterKind::Robust, 92.0);
        eprintln!(
            "{name}: raw {raw:.2}°, paper {paper:.2}° (no latency {paper_late:.2}°), robust {robust:.2}°"
        );
        assert!(paper < raw && robust < raw, "{name}: raw {raw}, paper {paper}, robust {robust}");
        compensated += paper;
        uncompensated += paper_late;
    }
    assert!(
        compensated < 0.9 * uncompensated,
        "92 ms: {compensated}°, none: {uncompensated}° (sums over the trials)"
    );
}

#[test]
fn our_filter_is_within_ten_percent_of_vqf_on_nine_axis_data() {
    let test = "our_filter_is_within_ten_percent_of_vqf_on_nine_axis_data";
    let (mut ours, mut vqf) = (0.0, 0.0);
    for name in TRIALS {
        let Some(log) = trial(test, name, "imu") else {
            return;
        };
        let r = total_rmse(&log, Mode::Stabilized, FilterKind::Robust, 0.0);
        let v = total_rmse(&log, Mode::Stabilized, FilterKind::Vqf, 0.0);
        eprintln!("{name}: robust {r:.2}°, VQF {v:.2}°");
        // VQF's own published level on BROAD is about 2–3° total RMSE.
        assert!(v < 5.0, "{name}: VQF at {v}° means the input is misread");
        ours += r;
        vqf += v;
    }
    let n = TRIALS.len() as f64;
    assert!(ours / n <= 1.1 * vqf / n, "ours {}° vs VQF {}° (means)", ours / n, vqf / n);
}
