//! The display's alignment to the sensors (boresight) and its field of view, calibrated
//! from sightings (issue 15, item 4): a simulated display pitched and rolled 1.5° on its
//! sensors with a 42° field of view (the viewer's default is 40°, so 2° off), SPAAM-style
//! pixel sightings, and `calibrate` recovering all three to 0.1° (the tolerance);
//! `eval` scoring labels through the display the eye sees through; bad sighting events
//! named and skipped.

use std::path::PathBuf;

use sightline_calib::eval::{self, EvalSetup, FrameModel};
use sightline_calib::{Collected, Options, Report, calibrate};
use sightline_core::camera::Camera;
use sightline_core::landmarks::{self, LandmarkSet};
use sightline_core::profile::{Alignment, Profile};
use sightline_sensors::log::LogError;
use sightline_sim::{RigParams, Scenario, simulate};
use sightline_tracker::{FilterKind, Mode, TrackerConfig};

/// The simulated display: 1.5° of pitch and of roll on the sensors, a 42° field of view.
const DISPLAY: [&str; 2] = ["display_from_sensor_deg=[0, 1.5, 1.5]", "display_hfov_deg=42"];

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-align-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn site() -> LandmarkSet {
    landmarks::bundled_site("hrl-254").expect("bundled").expect("loads")
}

fn log(
    name: &str,
    scenario: Scenario,
    seed: u64,
    extra: &[&str],
    duration_s: Option<f64>,
) -> PathBuf {
    let given: Vec<String> = DISPLAY.iter().chain(extra).map(|p| (*p).to_owned()).collect();
    let params = RigParams::default().with_overrides(&given).expect("known names");
    let path = temp(name);
    simulate(
        scenario,
        &site(),
        &params,
        seed,
        duration_s,
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    path
}

fn calibrated(path: &std::path::Path) -> (Profile, Report) {
    let c = Collected::from_log(path, &mut |e: &LogError| panic!("{e}")).expect("reads");
    calibrate(&c, Some(&site()), &Options::default())
}

#[test]
fn a_boresight_and_a_field_of_view_are_recovered_to_a_tenth_of_a_degree() {
    for seed in [1, 2] {
        let path = log(
            &format!("spaam-{seed}.log"),
            Scenario::Calibration,
            seed,
            &["spaam_points=12"],
            None,
        );
        let (profile, report) = calibrated(&path);
        let [yaw, pitch, roll] = profile.alignment.display_from_sensor_deg;
        let hfov = profile.display.hfov_deg.expect("the field of view is fitted");
        let text = report.to_string();
        assert!((pitch - 1.5).abs() < 0.1, "seed {seed}: pitch {pitch}\n{text}");
        assert!((roll - 1.5).abs() < 0.1, "seed {seed}: roll {roll}\n{text}");
        assert!((hfov - 42.0).abs() < 0.1, "seed {seed}: field of view {hfov}\n{text}");
        // The yaw stays in the compass map, and the report says so.
        assert!(yaw.to_bits() == 0f64.to_bits(), "{yaw}");
        assert!(report.notes.iter().any(|n| n.contains("yaw") && n.contains("map")), "{text}");
        // Its residuals are reported, in pixels, and few are left out.
        let fit = report.alignment.as_ref().expect("fitted");
        assert!(fit.rms_px > 0.0 && fit.rms_px < 4.0, "{}", fit.rms_px);
        assert!(fit.residuals.iter().filter(|r| r.outlier).count() <= 2, "{text}");
        assert!(text.contains("display alignment: pitch +1."), "{text}");
    }
}

#[test]
fn centre_sightings_alone_give_the_pitch_and_say_what_they_cannot_give() {
    let path = log("centre.log", Scenario::Calibration, 3, &[], None);
    let (profile, report) = calibrated(&path);
    let [_, pitch, roll] = profile.alignment.display_from_sensor_deg;
    assert!((pitch - 1.5).abs() < 0.1, "pitch {pitch}\n{report}");
    assert!(roll.to_bits() == 0f64.to_bits() && profile.display.hfov_deg.is_none(), "{report}");
    for what in ["roll not fitted", "field of view not fitted"] {
        assert!(report.notes.iter().any(|n| n.contains(what)), "{:?}", report.notes);
    }
}

#[test]
fn a_square_display_on_a_hard_rig_is_left_square() {
    // The hard preset's seed 3 (its display square on its sensors): the tilt at its
    // centre sightings errs by 0.3° (the gyros' biases wander after the still period),
    // which must not be written as a boresight — it took this rig's typical
    // registration error from 0.22° to 0.31° (tools/sweep.py) before the floor.
    let given = ["preset=hard".to_owned()];
    let params = RigParams::default().with_overrides(&given).expect("known names");
    let path = temp("hard-square.log");
    simulate(
        Scenario::Calibration,
        &site(),
        &params,
        3,
        None,
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let (profile, report) = calibrated(&path);
    let fit = report.alignment.as_ref().expect("a pitch is fitted");
    assert!(fit.pitch_rad.to_degrees().abs() > 0.1, "{}", fit.pitch_rad.to_degrees());
    assert!(profile.alignment.is_identity(), "{:?}", profile.alignment);
    assert!(report.notes.iter().any(|n| n.contains("not written")), "{:?}", report.notes);
}

#[test]
fn labels_are_scored_through_the_display_the_eye_sees_and_the_alignment_mends_them() {
    let cal = log("spaam-7.log", Scenario::Calibration, 7, &["spaam_points=12"], None);
    let session = log("session-7.log", Scenario::Session, 7, &[], Some(40.0));
    let (aligned, _) = calibrated(&cal);
    let unaligned = Profile {
        alignment: Alignment::default(),
        display: sightline_core::profile::DisplayCal::default(),
        ..aligned.clone()
    };
    let typical = |profile: &Profile| {
        let hfov_deg = profile.display.hfov_deg.unwrap_or(40.0);
        let model = FrameModel {
            camera: Camera { width_px: 1280, height_px: 720, hfov_rad: hfov_deg.to_radians() },
            ..FrameModel::default()
        };
        let config = TrackerConfig { profile: profile.clone(), ..TrackerConfig::default() };
        let runs = [(Mode::Stabilized, FilterKind::Robust)];
        let setup = EvalSetup {
            runs: &runs,
            config: &config,
            site: Some(&site()),
            model: &model,
            collect_calibration: false,
            truth: None,
            keep_bound_pairs: false,
        };
        let e = eval::evaluate(&session, &setup, &mut sightline_sensors::progress::Quiet)
            .expect("evaluates");
        e.runs[0].registration.expect("landmarks in view").typical_deg
    };
    let (with, without) = (typical(&aligned), typical(&unaligned));
    // Drawn as if the display sat square on the sensors, every label is off by about
    // the 1.5° of pitch and roll; with the calibrated alignment, by the tracker's own
    // error (the paper's "typical under 1°", far under it on this rig).
    assert!(without > 1.0, "without the alignment: {without}°");
    assert!(with < 0.3, "with it: {with}°");
}

#[test]
fn a_bad_sighting_event_is_named_and_the_rest_goes_on() {
    let path = temp("bad-sightings.log");
    let lines = [
        "#sightline-log 1",
        "0.0 event sighting point-dume",
        "0.1 event sighting point-dume 640 360 1280 720",
        "0.2 event sighting point-dume 640 360",
        "0.3 event sighting point-dume 2000 360 1280 720",
        "0.4 event sighting point-dume 640 nan 1280 720",
        "0.5 event sighting point-dume 640 360 1280 720",
    ];
    std::fs::write(&path, lines.join("\n") + "\n").expect("writes");
    let mut bad = Vec::new();
    let c = Collected::from_log(&path, &mut |e: &LogError| bad.push(e.to_string())).expect("reads");
    assert_eq!(c.sightings.len(), 3, "{:?}", c.sightings);
    assert_eq!(c.sightings.iter().filter(|s| s.pixel.is_some()).count(), 2);
    assert_eq!(bad.len(), 3, "{bad:?}");
    for (e, line) in bad.iter().zip([4, 5, 6]) {
        assert!(e.contains(&format!(".log:{line}:")) && e.contains("u_px v_px"), "{e}");
    }
}
