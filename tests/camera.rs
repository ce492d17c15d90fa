//! The camera of video see-through (issue 16), through the binary: GStreamer's
//! `videotestsrc` through the camera path into headless frames; the simulated camera's
//! video (VP8 in Matroska, GStreamer's encoder and decoder) calibrating its latency;
//! labels over its pictures registered as `eval` says the tracker registers; and, with
//! no GStreamer at all, the simulated camera in the viewer.
//!
//! The GStreamer tests need the binary's `camera` feature (`.ci/run` builds it); without
//! it they say what they skipped, and a source that needs it is refused by name.

mod support;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DQuat, DVec2};
use sightline_core::camera::Camera;
use sightline_core::geo::LocalNed;
use sightline_core::landmarks::LandmarkSet;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sightline"))
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-camera-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn run(cmd: &mut Command) -> String {
    let out = cmd.output().expect("runs");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{cmd:?} failed:\n{err}");
    err
}

fn hrl() -> LandmarkSet {
    sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads")
}

/// Whether this build has the camera (else the test says it skipped). `.ci/run` runs
/// these tests with the feature first and then the README's `cargo test` with
/// `SIGHTLINE_CAMERA_TESTED` set, where they say so instead of failing as a missing
/// part under CI would.
fn has_camera(test: &str) -> bool {
    if cfg!(feature = "camera") {
        return true;
    }
    if std::env::var_os("SIGHTLINE_CAMERA_TESTED").is_some() {
        // Past the harness's capture, as `support::skip` says what it skips.
        let _ = writeln!(
            std::io::stderr(),
            "skipped {test} here: run with --features camera before (.ci/run)"
        );
        return false;
    }
    support::skip(test, "the `camera` feature (cargo test --features camera; GStreamer)");
    false
}

fn frame_doc(dir: &Path, k: usize) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join(format!("frame-{k:05}.json"))).ok()?;
    serde_json::from_str(&text).ok()
}

/// The truth of a session log: `(t, ned_from_sensor)`, slerped between its samples.
fn log_truth(log: &Path) -> impl Fn(f64) -> DQuat {
    let mut truth = Vec::new();
    let text = std::fs::read_to_string(log).expect("log");
    for line in text.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() >= 6 && f[1] == "truth" {
            let n = |i: usize| f[i].parse::<f64>().expect("number");
            truth.push((n(0), DQuat::from_xyzw(n(3), n(4), n(5), n(2)).normalize()));
        }
    }
    move |t: f64| {
        let k = truth.partition_point(|e| e.0 <= t).clamp(1, truth.len() - 1);
        let (a, b) = (truth[k - 1], truth[k]);
        a.1.slerp(b.1, ((t - a.0) / (b.0 - a.0)).clamp(0.0, 1.0))
    }
}

/// Over every headless frame of `dir` drawn over a camera picture: the angle between each
/// label's anchor and where the landmark truly is in that picture — its true direction
/// through the true camera pose at the picture's true mid-exposure (`arrival −
/// true_latency_s`). Their median and count.
fn picture_errors(
    dir: &Path,
    frames: usize,
    site: &LandmarkSet,
    true_latency_s: f64,
    truth: &dyn Fn(f64) -> DQuat,
) -> (f64, usize) {
    let eye = site.default_standpoint().expect("standpoint").position;
    let frame = LocalNed::new(eye);
    let mut errors = Vec::new();
    for k in 0..frames {
        let Some(doc) = frame_doc(dir, k) else { continue };
        let Some(arrival) = doc["picture"]["arrival_s"].as_f64() else { continue };
        let camera = Camera {
            width_px: doc["width"].as_u64().expect("width") as u32,
            height_px: doc["height"].as_u64().expect("height") as u32,
            hfov_rad: doc["hfov_deg"].as_f64().expect("hfov").to_radians(),
        };
        let k_refr = doc["refraction_k"].as_f64().expect("k");
        let q = truth(arrival - true_latency_s);
        for l in doc["labels"].as_array().expect("labels") {
            let id = l["id"].as_str().expect("id");
            let Some(mark) = site.landmarks.iter().find(|m| m.id == id) else { continue };
            let d = frame.observe(&mark.position, k_refr).apparent_direction_ned;
            let Some(true_px) = camera.project(q.inverse() * d).filter(|p| camera.contains(*p))
            else {
                continue;
            };
            let a = &l["anchor_px"];
            let anchor = DVec2::new(a[0].as_f64().expect("u"), a[1].as_f64().expect("v"));
            let angle = camera.ray(anchor).angle_between(camera.ray(true_px)).to_degrees();
            errors.push(angle);
        }
    }
    errors.sort_by(f64::total_cmp);
    (errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN), errors.len())
}

/// The typical stabilized registration error `eval` gives the log with `profile` (its
/// robust filter, the viewer's default).
fn eval_typical(log: &Path, profile: &Path) -> f64 {
    let out = bin()
        .args(["eval", &log.display().to_string(), "--calibration", &profile.display().to_string()])
        .arg("--json")
        .output()
        .expect("eval runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    doc["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .find(|r| r["mode"] == "stabilized" && r["filter"] == "robust")
        .and_then(|r| r["registration"]["typical_deg"].as_f64())
        .expect("a stabilized robust run")
}

/// The ideal profile of seed 3's rig with `params` (its camera's latency among it).
fn ideal_profile(dir: &Path, params: &str) -> PathBuf {
    let ideal = dir.join("ideal.toml");
    run(bin()
        .args(["simulate", "--duration-s", "1", "--seed", "3", "--param", params, "--out"])
        .arg(dir.join("x.log"))
        .arg("--ideal-profile")
        .arg(&ideal));
    ideal
}

/// A 12 s session of seed 3 with its simulated camera's video (320x180 at 30 Hz, a 50 ms
/// latency: RigParams' defaults but the size) and the rig's ideal profile.
fn simulated_with_video(dir: &Path, latency_s: f64) -> (PathBuf, PathBuf, PathBuf) {
    let (log, video, ideal) = (dir.join("s.log"), dir.join("v.mkv"), dir.join("ideal.toml"));
    run(bin()
        .args(["simulate", "--duration-s", "12", "--seed", "3"])
        .args(["--param", "camera_size_px=[320,180]"])
        .args(["--param", &format!("camera_latency_s={latency_s}")])
        .arg("--camera-video")
        .arg(&video)
        .arg("--out")
        .arg(&log)
        .arg("--ideal-profile")
        .arg(&ideal));
    (log, video, ideal)
}

/// The first case: `videotestsrc` (SMPTE bars) through `--camera gst:` into
/// headless frames. The bars are under the labels in their order and colours (the
/// pipeline's RGBA reaches the GPU in the right order), and every frame says which
/// picture it shows and when it arrived.
#[test]
fn videotestsrc_runs_through_the_camera_path_into_headless_frames() {
    if !has_camera("videotestsrc_runs_through_the_camera_path_into_headless_frames") {
        return;
    }
    let dir = temp("testsrc");
    let frames = dir.join("frames");
    run(bin()
        .args(["view", "--headless"])
        .arg(&frames)
        .args(["--display", "handheld", "--uncalibrated", "--size", "640x360"])
        .args(["--frame-rate", "10", "--max-frames", "12", "--camera"])
        .arg("gst:videotestsrc pattern=smpte is-live=true ! video/x-raw,width=320,height=180,framerate=30/1"));
    // SMPTE's seven bars, which channels are lit in each: white, yellow, cyan, green,
    // magenta, red, blue.
    let bars: [[bool; 3]; 7] = [
        [true, true, true],
        [true, true, false],
        [false, true, true],
        [false, true, false],
        [true, false, true],
        [true, false, false],
        [false, false, true],
    ];
    let (mut checked, mut arrivals) = (0, Vec::new());
    for k in 2..12 {
        let doc = frame_doc(&frames, k).expect("labels document");
        arrivals.push(doc["picture"]["arrival_s"].as_f64().expect("a picture's arrival"));
        let png = frames.join(format!("frame-{k:05}.png"));
        let (w, _, rgba) = sightline_render::read_png(&png).expect("png");
        let boxes: Vec<[f64; 4]> = doc["labels"]
            .as_array()
            .expect("labels")
            .iter()
            .filter(|l| l["shown"] == true)
            .map(|l| {
                let b = &l["box_px"];
                std::array::from_fn(|i| b[i].as_f64().expect("box"))
            })
            .collect();
        for (i, want) in bars.iter().enumerate() {
            let x = (f64::from(w) * (i as f64 + 0.5) / 7.0) as u32;
            // Down the bar's middle, the first row in the top two thirds clear of labels,
            // below the heading tape and its readout.
            for y in (75..230).step_by(15) {
                let (fx, fy) = (f64::from(x), f64::from(y));
                if boxes.iter().any(|b| {
                    fx >= b[0] - 6.0 && fx <= b[2] + 6.0 && fy >= b[1] - 6.0 && fy <= b[3] + 6.0
                }) {
                    continue;
                }
                let p = 4 * (y * w + x) as usize;
                let got = [rgba[p], rgba[p + 1], rgba[p + 2]];
                let wrong =
                    got.iter().zip(want).any(|(g, lit)| if *lit { *g < 150 } else { *g > 60 });
                assert!(!wrong, "frame {k}: bar {i} at ({x}, {y}) is {got:?}, lit {want:?}");
                checked += 1;
                break;
            }
        }
    }
    assert!(checked >= 50, "{checked} bar samples checked");
    assert!(arrivals.windows(2).all(|w| w[1] >= w[0]), "{arrivals:?}");
    assert!(arrivals.last() > arrivals.first(), "the pictures move on: {arrivals:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The second case: the simulated camera's video at a 50 ms latency, through
/// VP8 and back, calibrates `[latency] camera_ms` to within ±2 ms; its curve is written
/// beside the profile. At 100 ms the same.
#[test]
fn the_simulated_cameras_latency_is_calibrated_from_its_video() {
    if !has_camera("the_simulated_cameras_latency_is_calibrated_from_its_video") {
        return;
    }
    for latency_s in [0.05, 0.1] {
        let dir = temp(&format!("latency-{latency_s}"));
        let (log, video, _) = simulated_with_video(&dir, latency_s);
        let profile = dir.join("p.toml");
        let out = bin()
            .arg("calibrate")
            .arg(&log)
            .arg("--camera")
            .arg(format!("file:{}", video.display()))
            .arg("--out")
            .arg(&profile)
            .arg("--json")
            .output()
            .expect("calibrate runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let [ms, sigma] = [0, 1].map(|i| doc["camera_latency_ms"][i].as_f64().expect("found"));
        assert!((ms - latency_s * 1000.0).abs() < 2.0, "{ms} ± {sigma} ms for {latency_s} s");
        assert!(sigma < 2.0, "{sigma}");
        let p = sightline_core::profile::Profile::load(&profile).expect("profile");
        assert!((p.latency.camera_ms - ms).abs() < 1e-9);
        let mut csv = profile.clone().into_os_string();
        csv.push(".camera-latency.csv");
        let curve = std::fs::read_to_string(&csv).expect("the curve");
        assert!(curve.starts_with("latency_ms,rms_residual_px\n") && curve.lines().count() > 700);
        std::fs::remove_dir_all(&dir).ok();
    }
}

/// The third case: labels over the simulated camera's recorded pictures
/// (`--camera file:` in the log's time, its start from the log's `camera-start`) are
/// drawn with the pose at each picture's exposure: the typical angle between a label's
/// anchor and where its landmark truly is in that picture agrees with `eval`'s typical
/// registration error for the log within 0.2°. Drawn a picture early or late (a camera
/// latency of 0 in the profile, the picture 50 ms late), it does not.
#[test]
fn labels_over_recorded_pictures_are_registered_as_eval_says() {
    if !has_camera("labels_over_recorded_pictures_are_registered_as_eval_says") {
        return;
    }
    let dir = temp("registered");
    let (log, video, ideal) = simulated_with_video(&dir, 0.05);
    let site = hrl();
    let truth = log_truth(&log);
    let typical_eval = eval_typical(&log, &ideal);
    let text = std::fs::read_to_string(&ideal).expect("profile");
    let no_latency = dir.join("no-latency.toml");
    std::fs::write(&no_latency, text.replace("camera_ms = 50.0", "camera_ms = 0.0"))
        .expect("write");
    let mut typical = Vec::new();
    for (name, profile) in [("ideal", &ideal), ("no-latency", &no_latency)] {
        let frames = dir.join(name);
        run(bin()
            .args(["view", "--headless"])
            .arg(&frames)
            .arg("--log")
            .arg(&log)
            .arg("--calibration")
            .arg(profile)
            .arg("--camera")
            .arg(format!("file:{}", video.display()))
            .args(["--display", "handheld", "--size", "320x180", "--frame-rate", "10"])
            .args(["--max-frames", "110"]));
        let (median, n) = picture_errors(&frames, 110, &site, 0.05, &truth);
        assert!(n > 200, "{name}: {n} labels over pictures");
        typical.push(median);
    }
    eprintln!(
        "typical over the pictures, right latency and none: {typical:?}; eval {typical_eval}"
    );
    assert!(
        (typical[0] - typical_eval).abs() < 0.2,
        "over the pictures {:.3}°, eval {typical_eval:.3}°",
        typical[0]
    );
    eprintln!("typical over the pictures, right latency and none: {typical:?}");
    assert!(typical[1] > 3.0 * typical[0], "a picture's latency ignored: {typical:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// With no GStreamer: `--camera sim` renders the simulated rig's camera on a thread of
/// its own; its pictures arrive every 1/30 s on the session clock, each shown the
/// profile's camera latency earlier, and the labels over them are where their landmarks
/// are in them (the rig's ideal profile: within 0.3°, `eval`'s typical being about 0.1°);
/// with the latency left out of the profile they are drawn 50 ms late, and are not.
#[test]
fn the_simulated_camera_shows_under_the_labels() {
    let dir = temp("sim");
    let (seed, params) = (3u64, "camera_size_px=[320,180]");
    let ideal = ideal_profile(&dir, params);
    let text = std::fs::read_to_string(&ideal).expect("profile");
    assert!(text.contains("camera_ms = 50.0"), "the ideal profile holds the camera's latency");
    let no_latency = dir.join("no-latency.toml");
    std::fs::write(&no_latency, text.replace("camera_ms = 50.0", "camera_ms = 0.0"))
        .expect("write");
    let site = hrl();
    let rig_params =
        sightline_sim::RigParams::default().with_overrides(&[params.to_owned()]).expect("params");
    let mut typical = Vec::new();
    for (name, profile, latency_s) in [("ideal", &ideal, 0.05), ("no-latency", &no_latency, 0.0)] {
        let frames = dir.join(name);
        run(bin()
            .args(["view", "--headless"])
            .arg(&frames)
            .args(["--display", "handheld", "--camera", "sim", "--seed", "3", "--param", params])
            .arg("--calibration")
            .arg(profile)
            .args(["--size", "320x180", "--frame-rate", "10", "--max-frames", "60"]));
        let mut pictures = 0;
        for k in 0..60 {
            let Some(doc) = frame_doc(&frames, k) else { continue };
            let p = &doc["picture"];
            let (Some(a), Some(s)) = (p["arrival_s"].as_f64(), p["shown_s"].as_f64()) else {
                continue;
            };
            pictures += 1;
            // On the camera's 30 Hz grid from its start (`video::sim::CAMERA_START_S`),
            // shown the profile's latency earlier.
            let grid = (a - 0.5) * 30.0;
            assert!((grid - grid.round()).abs() < 1e-6, "{name}: arrival {a}");
            assert!((a - s - latency_s).abs() < 1e-9, "{name}: {a} {s}");
        }
        assert!(pictures > 40, "{name}: {pictures} frames over a picture");
        let mut rig = sightline_sim::Rig::new(
            sightline_sim::Scenario::Session,
            &site,
            &rig_params,
            seed,
            Some(3600.0),
        );
        let truth = std::cell::RefCell::new(move |t| rig.true_orientation_at(t));
        let (median, n) = picture_errors(&frames, 60, &site, rig_params.camera_latency_s, &|t| {
            (truth.borrow_mut())(t)
        });
        assert!(n > 100, "{name}: {n} labels over pictures");
        typical.push(median);
    }
    assert!(typical[0] < 0.3, "registered over the pictures: {typical:?}");
    eprintln!("typical over the pictures, right latency and none: {typical:?}");
    assert!(typical[1] > 3.0 * typical[0], "a picture's latency ignored: {typical:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Recording (the item 5): `view --record FILE` over the simulated camera keeps
/// the camera's own pictures beside the log (`FILE.camera.mkv`, its `camera-start` event
/// with the first picture's exact time) and `--record-video` the composed view; the
/// session then replays over its own pictures, registered as when it ran. `replay
/// --video` renders a log's view to video.
#[test]
fn a_recorded_session_replays_over_its_own_pictures() {
    if !has_camera("a_recorded_session_replays_over_its_own_pictures") {
        return;
    }
    let dir = temp("recorded");
    let params = "camera_size_px=[320,180]";
    let ideal = ideal_profile(&dir, params);
    let (log, view) = (dir.join("rec.log"), dir.join("view.mkv"));
    let said = run(bin()
        .args(["view", "--headless"])
        .arg(dir.join("live"))
        .args(["--display", "handheld", "--camera", "sim", "--seed", "3", "--param", params])
        .arg("--calibration")
        .arg(&ideal)
        .args(["--size", "320x180", "--frame-rate", "10", "--max-frames", "60", "--record"])
        .arg(&log)
        .arg("--record-video")
        .arg(&view));
    assert!(said.contains("view.mkv: 60 frames"), "{said}");
    let camera_video = dir.join("rec.log.camera.mkv");
    let text = std::fs::read_to_string(&log).expect("the recorded log");
    let start = text
        .lines()
        .find_map(|l| l.split_once(" event camera-start rec.log.camera.mkv "))
        .map(|(_, t)| t.trim().parse::<f64>().expect("its time"))
        .expect("a camera-start event");
    // The simulated camera's frames arrive at 0.5 + k / 30 s.
    let k = (start - 0.5) * 30.0;
    assert!((k - k.round()).abs() < 1e-4, "{start}");
    #[cfg(feature = "camera")]
    {
        let mut sizes = Vec::new();
        let n =
            sightline_camera::decode_file(&view, |_, _, w, h| sizes.push((w, h))).expect("decodes");
        assert!(n == 60 && sizes.iter().all(|s| *s == (320, 180)), "{n} {sizes:?}");
        let n = sightline_camera::decode_file(&camera_video, |_, _, _, _| {}).expect("decodes");
        assert!(n > 40, "{n} camera pictures");
    }
    let frames = dir.join("replayed");
    run(bin()
        .args(["view", "--headless"])
        .arg(&frames)
        .arg("--log")
        .arg(&log)
        .arg("--camera")
        .arg(format!("file:{}", camera_video.display()))
        .arg("--calibration")
        .arg(&ideal)
        .args(["--display", "handheld", "--size", "320x180", "--frame-rate", "10"])
        .args(["--max-frames", "50"]));
    let (median, n) = picture_errors(&frames, 50, &hrl(), 0.05, &log_truth(&log));
    assert!(n > 100 && median < 0.3, "replayed over its pictures: {median}° over {n} labels");
    // A log's view to video.
    let out = dir.join("replay.mkv");
    let said = run(bin()
        .arg("replay")
        .arg(&log)
        .arg("--calibration")
        .arg(&ideal)
        .args(["--size", "320x180", "--max-frames", "30", "--video"])
        .arg(&out));
    assert!(said.contains("replay.mkv: 30 frames"), "{said}");
    #[cfg(feature = "camera")]
    {
        let mut pts = Vec::new();
        sightline_camera::decode_file(&out, |t, _, _, _| pts.push(t)).expect("decodes");
        assert_eq!(pts.len(), 30);
        assert!(pts.iter().enumerate().all(|(k, t)| (t - k as f64 / 60.0).abs() < 2e-4), "{pts:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A source that needs GStreamer, in a build without it, is refused by name; with it, a
/// device that is not there and an element GStreamer does not have are named.
#[test]
fn a_camera_that_cannot_run_is_refused_by_name() {
    let cases: Vec<(&str, &str)> = if cfg!(feature = "camera") {
        vec![
            ("v4l2:/dev/sightline-no-such-camera", "sightline-no-such-camera"),
            ("gst:sightlinenosuchsrc", "sightlinenosuchsrc"),
            ("file:/nonexistent/clip.mkv", "--camera-offset-s"),
        ]
    } else {
        vec![("v4l2:/dev/video0", "`camera` feature"), ("gst:videotestsrc", "`camera` feature")]
    };
    if !cfg!(feature = "camera") {
        let out = bin()
            .args(["view", "--headless", "/nonexistent-frames", "--max-frames", "1"])
            .args(["--uncalibrated", "--record-video", "/nonexistent/v.mkv"])
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains("--record-video"), "{err}");
    }
    for (spec, said) in cases {
        let out = bin()
            .args(["view", "--headless", "/nonexistent-frames", "--display", "handheld"])
            .args(["--max-frames", "1", "--uncalibrated", "--camera", spec])
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{spec}: {err}");
        assert!(err.contains(said), "{spec}: {err}");
        assert!(!err.contains("panicked"), "{spec}: {err}");
    }
    let out = bin().args(["view", "--camera", "rtsp://x"]).output().expect("runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("expected v4l2:/dev/videoN"), "{err}");
}

/// Pictures a GPU cannot hold (an audit's 20000 × 16 PNG: wgpu's validation panicked the
/// viewer) are not shown, and the viewer goes on.
#[test]
fn a_picture_wider_than_the_gpus_textures_is_passed_over() {
    let dir = temp("wide");
    let pictures = dir.join("pictures");
    std::fs::create_dir_all(&pictures).expect("folder");
    let (w, h) = (20_000u32, 16u32);
    sightline_core::image::write_png(
        &pictures.join("0000.png"),
        w,
        h,
        &vec![90; (w * h * 4) as usize],
    )
    .expect("png");
    let said = run(bin()
        .args(["view", "--headless"])
        .arg(dir.join("frames"))
        .args(["--display", "handheld", "--size", "320x180", "--max-frames", "3", "--camera"])
        .arg(format!("dir:{}", pictures.display())));
    assert!(!said.contains("panicked"), "{said}");
    assert!(dir.join("frames").join("frame-00002.png").exists(), "{said}");
    std::fs::remove_dir_all(&dir).ok();
}
