//! The viewer without a window: the full view (world, labels, HUD, the egui panel and
//! plots) rendered headless on the software rasterizer through the same path as the
//! window; the keys and panel actions against a running session; live calibration from a
//! simulated calibration run replayed fast.

use std::time::{Duration, Instant};

use sightline_core::landmarks::{self, LandmarkSet};
use sightline_live::{Capture, Live, SourceSpec};
use sightline_render::world::ModelLibrary;
use sightline_sim::{Rig, RigParams, Scenario};
use sightline_tracker::{FilterKind, Mode, PaperGains, TrackerConfig};
use sightline_viewer::display::{DisplayConfig, DisplayKind};
use sightline_viewer::ui::{HeadlessViewer, UiAction, Viewer, key_press, raw_input};

const W: u32 = 1280;
const H: u32 = 720;

fn hrl() -> LandmarkSet {
    landmarks::bundled_site("hrl-254").expect("bundled").expect("loads")
}

/// A simulated rig with its ideal calibration (so the test measures the tracker and the
/// viewer, not the calibration).
fn sim_viewer(display: DisplayKind, seed: u64) -> Viewer {
    let site = hrl();
    let params = RigParams::default();
    let profile = Rig::new(Scenario::Session, &site, &params, seed, None).ideal_profile();
    let spec = SourceSpec::Sim {
        scenario: Scenario::Session,
        seed,
        duration_s: Some(600.0),
        params: Box::new(params),
    };
    let tracker = TrackerConfig { profile, ..TrackerConfig::default() };
    let live = Live::start(&spec, site, tracker, Mode::Stabilized, 1.0 / 60.0).expect("starts");
    Viewer::new(live, DisplayConfig::new(display), ModelLibrary::bundled().expect("models"), 60.0)
}

/// Run `frames` frames at 60 Hz of wall time (the session runs on the wall clock),
/// pressing `keys` at the given frames; the last frame's pixels.
fn run(
    viewer: &mut Viewer,
    gpu: &mut HeadlessViewer,
    frames: u32,
    keys: &[(u32, egui::Key)],
) -> Vec<u8> {
    run_measured(viewer, gpu, frames, keys).0
}

/// [`run`], also returning each frame's typical (median) registration error, degrees.
fn run_measured(
    viewer: &mut Viewer,
    gpu: &mut HeadlessViewer,
    frames: u32,
    keys: &[(u32, egui::Key)],
) -> (Vec<u8>, Vec<f64>) {
    let start = Instant::now();
    let mut last = Vec::new();
    let mut typical = Vec::new();
    for k in 0..frames {
        let due = start + Duration::from_secs_f64(f64::from(k) / 60.0);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        let events =
            keys.iter().filter(|(at, _)| *at == k).flat_map(|(_, key)| key_press(*key)).collect();
        let input = raw_input(W, H, start.elapsed().as_secs_f64(), events);
        let (_, rgba) = gpu.frame(viewer, input, W, H, 1.0 / 60.0).expect("renders");
        last = rgba;
        if let Some(r) = viewer.live.registration {
            typical.push(r.frame_typical_deg);
        }
    }
    (last, typical)
}

fn median(mut v: Vec<f64>) -> f64 {
    assert!(!v.is_empty(), "no frame had landmarks in the true view");
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mean_rgb(rgba: &[u8], x0: u32, x1: u32, y0: u32, y1: u32) -> [f64; 3] {
    let mut sum = [0.0; 3];
    let mut n = 0.0;
    for y in y0..y1 {
        for x in x0..x1 {
            let i = ((y * W + x) * 4) as usize;
            for c in 0..3 {
                sum[c] += f64::from(rgba[i + c]);
            }
            n += 1.0;
        }
    }
    sum.map(|s| s / n)
}

#[test]
fn the_full_view_renders_headless_with_the_panel_and_the_keys_work() {
    let mut viewer = sim_viewer(DisplayKind::Monitor, 1);
    let Ok(mut gpu) = HeadlessViewer::new(&mut viewer) else {
        panic!("no GPU adapter: install Mesa's software rasterizer (mesa-vulkan-drivers)");
    };
    // Two seconds for the filter to settle (eval's warm-up), then one measured.
    let _ = run(&mut viewer, &mut gpu, 120, &[]);
    let (rgba, stabilized) = run_measured(&mut viewer, &mut gpu, 60, &[]);
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("viewer-monitor.png");
    sightline_render::write_png(&out, W, H, &rgba).expect("writes");

    // The panel's backdrop on the left: dark, near PANEL_BACKDROP (0.07 of full scale,
    // ~18 counts; text and widgets brighten it a little).
    let panel = mean_rgb(&rgba, 10, 300, 100, 700);
    assert!(panel.iter().all(|&c| c < 70.0), "panel backdrop {panel:?} ({})", out.display());
    // The sky in the middle, above the horizon: the sky shader's blue (DESIGN: sky above
    // the true horizon, brighter and bluer than the ground).
    let mut sky = 0;
    let mut area = 0;
    for y in 62..200 {
        for x in 380..900 {
            let i = ((y * W + x) * 4) as usize;
            let (r, b) = (rgba[i], rgba[i + 2]);
            sky += usize::from(b > 150 && b > r.saturating_add(20));
            area += 1;
        }
    }
    assert!(sky * 3 > area, "{sky} of {area} pixels sky-blue ({})", out.display());

    // Labels: the HRL site from its patio has landmarks in view, some labelled.
    assert!(viewer.labels().iter().any(|l| l.shown), "no label shown ({})", out.display());
    // The registration error, measured against the rig's truth at display time: the
    // stabilized mode's goal (typical ≤ 0.3°, docs/results.md) with margin for a loaded
    // test machine.
    let stabilized = median(stabilized);
    assert!(stabilized < 1.0, "stabilized typical {stabilized:.2}°");
    assert!(viewer.stats.frames == 180);

    // Keys: 1 is raw (the paper's first demonstration mode), Tab hides the panel.
    let (rgba, raw) =
        run_measured(&mut viewer, &mut gpu, 60, &[(0, egui::Key::Num1), (0, egui::Key::Tab)]);
    assert_eq!(viewer.live.mode, Mode::Raw);
    assert!(!viewer.panel.visible);
    let left = mean_rgb(&rgba, 10, 300, 100, 700);
    assert!(
        left.iter().sum::<f64>() > panel.iter().sum::<f64>() + 60.0,
        "with the panel hidden the left shows the world: {left:?} vs {panel:?}"
    );
    // Raw mode: the compass alone, with the rig's 25° distortion uncorrected — the
    // labels swim off their landmarks (the paper: "over ten degrees"; our sim's raw
    // median is 4.6°, docs/results.md). Seed 1 looks past landmarks where the distortion
    // is several degrees.
    let raw = median(raw[10..].to_vec());
    eprintln!("typical registration error: stabilized {stabilized:.2}°, raw {raw:.2}°");
    assert!(
        raw > 3.0 * stabilized && raw > 1.0,
        "raw typical {raw:.2}° against stabilized {stabilized:.2}°"
    );
    let _ = run(&mut viewer, &mut gpu, 2, &[(0, egui::Key::Num3)]);
    assert_eq!(viewer.live.mode, Mode::Stabilized);
    viewer.live.stop().expect("the tracker ran without a panic");
}

#[test]
fn the_hmd_display_is_black_behind_high_contrast_labels() {
    let mut viewer = sim_viewer(DisplayKind::Hmd, 2);
    let mut gpu = HeadlessViewer::new(&mut viewer).expect("adapter");
    let rgba = run(&mut viewer, &mut gpu, 30, &[]);
    // Optical see-through: black is transparent, so nothing but labels and the HUD is
    // drawn; most of the image is exactly black.
    let black = rgba.chunks_exact(4).filter(|p| p[0] == 0 && p[1] == 0 && p[2] == 0).count();
    assert!(black as f64 > 0.6 * f64::from(W * H), "{black} black pixels of {}", W * H);
    assert!(!viewer.panel.visible, "the HMD starts without the panel");
    assert!((viewer.display.hfov_deg - 30.0).abs() < 1e-12);
    viewer.live.stop().expect("the tracker ran without a panic");
}

#[test]
fn frames_take_their_pose_at_the_late_latch_from_a_1_khz_source() {
    // The simulated rig delivers a gyro sample every 1 ms of wall time (its 1 kHz rate)
    // and the worker publishes after each one. Built, a frame's pose is as old as the
    // frame's CPU work (the full view's tens of ms on llvmpipe); latched just before the
    // submission, about one sample period (issue 19: at most about 1 ms; 3 ms allows
    // for a two-core machine running the test suite in parallel).
    let mut viewer = sim_viewer(DisplayKind::Monitor, 4);
    let mut gpu = HeadlessViewer::new(&mut viewer).expect("adapter");
    let mut built_age = Vec::new();
    let start = Instant::now();
    for k in 0..90 {
        let due = start + Duration::from_secs_f64(f64::from(k) / 60.0);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
        let input = raw_input(W, H, start.elapsed().as_secs_f64(), Vec::new());
        let (frame, _) = gpu.frame(&mut viewer, input, W, H, 1.0 / 60.0).expect("renders");
        assert!(frame.built_pose.is_some(), "over the world, every frame is latched");
        built_age.push(frame.sample_age_s);
    }
    let stats = viewer.stats.clone();
    assert_eq!(stats.frames, 90);
    assert!(stats.mean_submit_age_s < 0.003, "{stats:?}");
    let work = stats.mean_work_s;
    let built = built_age.iter().sum::<f64>() / built_age.len() as f64 + work;
    assert!(stats.mean_submit_age_s < built, "latched {stats:?}, built {built}");
    viewer.live.stop().expect("the tracker ran without a panic");
}

#[test]
fn panel_actions_reach_the_session() {
    let mut viewer = sim_viewer(DisplayKind::Monitor, 3);
    // Let the session start.
    std::thread::sleep(Duration::from_millis(300));
    viewer.live.poll();
    assert!(!viewer.act(&UiAction::SetFilter(FilterKind::Paper), W, H));
    assert_eq!(viewer.live.filter, FilterKind::Paper);
    let gains = PaperGains { compass: 0.1, gyro: 0.9 };
    viewer.act(&UiAction::SetGains(gains), W, H);
    assert_eq!(viewer.live.gains, gains);
    // Out-of-range gains are clamped to the paper's 0..=1.
    viewer.act(&UiAction::SetGains(PaperGains { compass: 7.0, gyro: -1.0 }), W, H);
    assert_eq!(viewer.live.gains, PaperGains { compass: 1.0, gyro: 0.0 });
    // Save and load the profile.
    let path = std::env::temp_dir().join(format!("sightline-viewer-{}.toml", std::process::id()));
    viewer.act(&UiAction::SaveProfile(path.clone()), W, H);
    let saved = sightline_core::profile::Profile::load(&path).expect("saved profile loads");
    assert_eq!(saved, viewer.live.profile);
    let mut other = saved.clone();
    other.latency.compass_ms = 80.0;
    other.save(&path).expect("saves");
    viewer.act(&UiAction::LoadProfile(path.clone()), W, H);
    assert!((viewer.live.profile.latency.compass_ms - 80.0).abs() < 1e-9);
    let _ = std::fs::remove_file(&path);
    // A profile that does not load is a message, and the session keeps its profile.
    viewer.act(&UiAction::LoadProfile("/nonexistent/profile.toml".into()), W, H);
    assert!((viewer.live.profile.latency.compass_ms - 80.0).abs() < 1e-9);
    assert!(
        viewer.panel.messages.iter().any(|m| m.contains("nonexistent")),
        "{:?}",
        viewer.panel.messages
    );
    // Playback.
    viewer.act(&UiAction::Pause(true), W, H);
    assert!(viewer.live.playback().expect("sim has playback").paused());
    viewer.act(&UiAction::Speed(2.0), W, H);
    assert!((viewer.live.playback().expect("playback").speed() - 2.0).abs() < 1e-12);
    viewer.act(&UiAction::Pause(false), W, H);
    // The window's own requests come back to it.
    assert!(viewer.act(&UiAction::Screenshot, W, H));
    assert!(viewer.act(&UiAction::ToggleFullscreen, W, H));
    viewer.live.stop().expect("the tracker ran without a panic");
}

#[test]
fn the_display_alignment_guide_clicks_each_place_and_says_when_it_is_done() {
    let mut viewer = sim_viewer(DisplayKind::Monitor, 4);
    viewer.live.playback().expect("sim has playback").set_speed(16.0);
    viewer.act(&UiAction::Align(true), W, H);
    assert_eq!(viewer.panel.align_step, Some(0));
    // The cursor's places reach under the side panels: they hide while it runs.
    assert!(!viewer.panel.visible);
    let places = sightline_core::camera::ALIGNMENT_PLACES.len();
    let deadline = Instant::now() + Duration::from_mins(1);
    for k in 0..places {
        // One capture at a time: each rests 2 s of source time (1/8 s of wall time here).
        while viewer.live.calibration.capture.is_some() {
            assert!(Instant::now() < deadline, "capture {k} did not end");
            viewer.live.poll();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(viewer.panel.align_step, Some(k));
        viewer.act(&UiAction::Sighting(Some("point-dume".into())), W, H);
    }
    assert_eq!(viewer.panel.align_step, None, "the guide ends after its last place");
    assert!(viewer.panel.visible, "the panels come back");
    assert!(
        viewer.panel.messages.iter().any(|m| m.contains("pixel sightings recorded")),
        "{:?}",
        viewer.panel.messages
    );
    // Each sighting is an event with the guide's cursor in it, as calibration reads it.
    let clicked: Vec<_> =
        viewer.live.calibration.collected.sightings.iter().filter_map(|s| s.pixel).collect();
    assert_eq!(clicked.len(), places);
    for (k, p) in clicked.iter().enumerate() {
        let want = sightline_viewer::ui::align_cursor(k, W, H);
        assert!((p.u_px - want.u_px).abs() < 0.1 && (p.v_px - want.v_px).abs() < 0.1, "{p:?}");
        assert!(p.width_px.to_bits() == f64::from(W).to_bits(), "{p:?}");
    }
    // The guide stops midway when asked.
    viewer.act(&UiAction::Align(true), W, H);
    viewer.act(&UiAction::Align(false), W, H);
    assert_eq!(viewer.panel.align_step, None);
    viewer.live.stop().expect("the tracker ran without a panic");
}

/// A simulated log replayed by a live session at `speed` times real time. The tap holds
/// 4096 samples (`TAP_DEPTH`): at 24× a poll may come 170 ms late without a drop, which a
/// loaded two-core test machine needs (at 64× it had 64 ms, and sometimes dropped).
fn fast_log(
    scenario: Scenario,
    seed: u64,
    duration_s: Option<f64>,
    speed: f64,
) -> (std::path::PathBuf, Live) {
    fast_log_with(scenario, &RigParams::default(), seed, duration_s, speed)
}

/// [`fast_log`] of a rig with `params`.
fn fast_log_with(
    scenario: Scenario,
    params: &RigParams,
    seed: u64,
    duration_s: Option<f64>,
    speed: f64,
) -> (std::path::PathBuf, Live) {
    let site = hrl();
    let path = std::env::temp_dir().join(format!(
        "sightline-viewer-{:?}-{seed}-{}.log",
        scenario,
        std::process::id()
    ));
    sightline_sim::simulate(
        scenario,
        &site,
        params,
        seed,
        duration_s,
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let live = Live::start(
        &SourceSpec::Log(path.clone()),
        site,
        TrackerConfig::default(),
        Mode::Stabilized,
        1.0 / 60.0,
    )
    .expect("starts");
    live.playback().expect("a log has playback").set_speed(speed);
    (path, live)
}

/// Play the live session's log to its end (no sample dropped), then calibrate from all
/// it collected and wait for the result to be applied.
fn finish_and_calibrate(live: &mut Live) {
    let deadline = Instant::now() + Duration::from_mins(1);
    while !live.worker_counts().ended {
        assert!(Instant::now() < deadline, "the log did not finish");
        live.poll();
        std::thread::sleep(Duration::from_millis(10));
    }
    live.poll();
    assert_eq!(live.worker_counts().tap_dropped, 0, "the tap dropped samples");
    let site = live.site.clone();
    live.calibration.calibrate_in_background(&site).expect("starts");
    let deadline = Instant::now() + Duration::from_mins(2);
    while live.calibration.calibrating() {
        assert!(Instant::now() < deadline, "calibration did not finish");
        live.poll();
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn live_calibration_from_a_calibration_run_finds_the_rigs_latency_and_bias() {
    let (path, mut live) = fast_log(Scenario::Calibration, 5, None, 24.0);
    // The calibration scenario is about 300 s: under 15 s at 24×.
    finish_and_calibrate(&mut live);
    // The rig's truth (RigParams::default): latency 92 ms, bias [0.3, -0.2, 0.15] °/s.
    // The offline calibration of the same run is within 1 ms and 0.01 °/s
    // (tools/calibration_accuracy.py); the live one reads the same samples.
    let p = &live.profile;
    assert!((p.latency.compass_ms - 92.0).abs() < 3.0, "latency {}", p.latency.compass_ms);
    for (b, want) in p.gyro.bias_dps.iter().zip([0.3, -0.2, 0.15]) {
        assert!((b - want).abs() < 0.02, "bias {:?}", p.gyro.bias_dps);
    }
    assert_eq!(p.compass_map.correction_deg.len(), 72);
    assert!(live.last_report.as_deref().is_some_and(|r| r.contains("compass latency")));
    live.stop().expect("the tracker ran without a panic");
    let _ = std::fs::remove_file(path);
}

#[test]
fn live_calibration_fits_the_display_alignment_from_pixel_sightings() {
    // A display pitched and rolled 1.5° on its sensors, of a 42° field of view, and the
    // calibration run's pixel sightings (8 places at each of four landmarks).
    let given: Vec<String> =
        ["display_from_sensor_deg=[0, 1.5, 1.5]", "display_hfov_deg=42", "spaam_points=8"]
            .map(str::to_owned)
            .to_vec();
    let params = RigParams::default().with_overrides(&given).expect("known names");
    let (path, mut live) = fast_log_with(Scenario::Calibration, &params, 8, None, 24.0);
    finish_and_calibrate(&mut live);
    // What it found is applied (the offline fit of such runs is within 0.1°,
    // crates/sightline-calib/tests/alignment.rs; the live one reads the same samples, through its window).
    let [_, pitch, roll] = live.profile.alignment.display_from_sensor_deg;
    let hfov = live.profile.display.hfov_deg.expect("the field of view is applied");
    assert!((pitch - 1.5).abs() < 0.2 && (roll - 1.5).abs() < 0.2, "{pitch} {roll}");
    assert!((hfov - 42.0).abs() < 0.2, "{hfov}");
    assert!(live.last_report.as_deref().is_some_and(|r| r.contains("display alignment")));
    live.stop().expect("the tracker ran without a panic");
    let _ = std::fs::remove_file(path);
}

#[test]
fn a_bias_capture_while_the_head_moves_is_refused() {
    let (path, mut live) = fast_log(Scenario::Session, 6, Some(60.0), 64.0);
    // Some seconds in: the session scenario pans and nods.
    while live.now_s < 5.0 {
        live.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    let until_s = live.now_s + 5.0;
    live.start_capture(Capture::Bias { until_s }).expect("starts");
    let before = live.profile.gyro.bias_dps;
    let deadline = Instant::now() + Duration::from_secs(30);
    while live.calibration.capture.is_some() {
        assert!(Instant::now() < deadline, "the capture did not end");
        live.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(
        live.profile.gyro.bias_dps.map(f64::to_bits) == before.map(f64::to_bits),
        "a moving capture must not become the bias"
    );
    assert!(
        live.calibration.messages.iter().any(|m| m.contains("moved")),
        "{:?}",
        live.calibration.messages
    );
    live.stop().expect("the tracker ran without a panic");
    let _ = std::fs::remove_file(path);
}

#[test]
fn the_handheld_camera_folder_is_drawn_behind_the_labels() {
    // Two frames of a "camera": solid colours, written as PNGs (and one broken file,
    // skipped and counted).
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("camera-folder");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("mkdir");
    let (cw, ch) = (320, 180);
    let solid = |rgb: [u8; 3]| -> Vec<u8> {
        (0..cw * ch).flat_map(|_| [rgb[0], rgb[1], rgb[2], 255]).collect()
    };
    sightline_render::write_png(&dir.join("000.png"), cw, ch, &solid([200, 40, 40])).expect("png");
    sightline_render::write_png(&dir.join("001.png"), cw, ch, &solid([200, 40, 40])).expect("png");
    std::fs::write(dir.join("002.png"), b"not a png").expect("writes");
    let mut viewer = sim_viewer(DisplayKind::Handheld, 4);
    let feed = sightline_viewer::display::ImageSequence::start(&dir, 30.0).expect("starts");
    assert_eq!(feed.files, 3);
    let bad = std::sync::Arc::clone(&feed.bad_files);
    viewer.set_camera(Box::new(feed));
    let mut gpu = HeadlessViewer::new(&mut viewer).expect("adapter");
    let rgba = run(&mut viewer, &mut gpu, 20, &[]);
    // Most of the frame is the camera's red (labels and the HUD cover the rest); no sky.
    let red = rgba.chunks_exact(4).filter(|p| p[0] == 200 && p[1] == 40 && p[2] == 40).count();
    assert!(red as f64 > 0.5 * f64::from(W * H), "{red} camera pixels");
    assert!(bad.load(std::sync::atomic::Ordering::Relaxed) >= 1);
    // An empty folder is an error naming it.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    let e = sightline_viewer::display::ImageSequence::start(&empty, 30.0).err().expect("no images");
    let e = e.to_string();
    assert!(e.contains("empty") && e.contains("no PNG"), "{e}");
    viewer.live.stop().expect("the tracker ran without a panic");
}

#[test]
fn replay_frames_draw_a_logs_view_with_its_truth() {
    let site = hrl();
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("replay-frames");
    let _ = std::fs::remove_dir_all(&dir);
    let log = dir.with_extension("log");
    sightline_sim::simulate(
        Scenario::Session,
        &site,
        &RigParams::default(),
        7,
        Some(5.0),
        &log,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let job = sightline_viewer::frames::LogFrames {
        log: &log,
        dir: Some(&dir),
        tracker: TrackerConfig::default(),
        mode: Mode::Stabilized,
        site: &site,
        display: &DisplayConfig::new(DisplayKind::Monitor),
        width_px: 320,
        height_px: 180,
        rate_hz: 60.0,
        start_s: 2.0,
        max_frames: 12,
    };
    let summary = sightline_viewer::frames::write_log_frames(
        &job,
        None,
        &mut |e: &sightline_sensors::log::LogError| panic!("{e}"),
    )
    .expect("renders");
    // 12 frames from 2 s into a 5 s log with 200 Hz truth: every one has its truth.
    assert_eq!(summary.frames, 12);
    assert_eq!(summary.with_truth, 12);
    let (w, h, _) =
        sightline_render::read_png(&dir.join("frame-00011.png")).expect("the last frame");
    assert_eq!((w, h), (320, 180));
    assert!(!dir.join("frame-00012.png").exists());
    let _ = std::fs::remove_file(log);
}

/// `view --record`: every sample the worker takes goes to a session log, with the
/// panel's capture as events among them; the recording reads back as the source did
/// and calibrate can read it.
#[test]
fn the_viewer_records_every_sample_and_its_captures() {
    let site = hrl();
    let dir = std::env::temp_dir().join(format!("sightline-view-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let (played, recorded) = (dir.join("played.log"), dir.join("recorded.log.gz"));
    let params = RigParams::default();
    sightline_sim::simulate(
        Scenario::Session,
        &site,
        &params,
        3,
        Some(12.0),
        &played,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let mut live = Live::start_recording(
        &SourceSpec::Log(played.clone()),
        site,
        TrackerConfig::default(),
        Mode::Stabilized,
        1.0 / 60.0,
        Some(&recorded),
    )
    .expect("starts");
    live.playback().expect("a log has playback").set_speed(16.0);
    while live.now_s < 3.0 {
        live.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    let until_s = live.now_s + 1.0;
    live.start_capture(Capture::Turntable { reading_deg: 45.0, until_s }).expect("starts");
    let deadline = Instant::now() + Duration::from_secs(30);
    while !live.worker_counts().ended {
        assert!(Instant::now() < deadline, "the log did not finish");
        live.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    live.stop().expect("the tracker ran without a panic");

    let count = |path: &std::path::Path| {
        let mut log = sightline_sensors::log::LogReader::open(path).expect("opens");
        let (mut samples, mut events, mut last) = (0usize, Vec::new(), f64::NEG_INFINITY);
        while let Some(r) = log.next_record() {
            let r = r.expect("well formed");
            assert!(r.t_s >= last, "time order");
            last = r.t_s;
            match r.sample().expect("decodes") {
                sightline_sensors::Sample::Event(e) => {
                    events.push(format!("{} {}", e.kind, e.args));
                }
                _ => samples += 1,
            }
        }
        (samples, events)
    };
    let (played_samples, _) = count(&played);
    let (recorded_samples, events) = count(&recorded);
    assert_eq!(recorded_samples, played_samples, "every sample recorded");
    assert_eq!(events, ["turntable 45", "moving "], "the capture's events");
    let collected =
        sightline_calib::Collected::from_log(&recorded, &mut sightline_sensors::progress::Quiet)
            .expect("calibrate reads it");
    assert_eq!(collected.turntable.len(), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_dem_hides_in_the_viewer_what_its_terrain_hides_and_the_panel_dims_it() {
    use sightline_core::terrain::{Dem, Grid};
    use sightline_render::overlay::Occluded;
    // A crater around the HRL patio: the ground at the patio's height out to 1 km, then a
    // wall 600 m higher, out past every landmark of the site (all 1–15 km away).
    let eye = hrl().default_standpoint().expect("standpoint").position;
    let (lat0, lon0) = (eye.lat_deg(), eye.lon_deg());
    let (n, step) = (721, 1.0 / 1200.0);
    let mut heights = Vec::with_capacity(n * n);
    for r in 0..n {
        for c in 0..n {
            let north = (lat0 + 0.3 - r as f64 * step - lat0) * 111_195.0;
            let east = (lon0 - 0.3 + c as f64 * step - lon0) * 111_195.0 * lat0.to_radians().cos();
            let wall = if north.hypot(east) > 1000.0 { 600.0 } else { 0.0 };
            heights.push((eye.height_m - 10.0 + wall) as f32);
        }
    }
    let grid = Grid {
        north_deg: lat0 + 0.3,
        west_deg: lon0 - 0.3,
        dlat_deg: step,
        dlon_deg: step,
        rows: n,
        cols: n,
        heights,
    };
    let mut viewer = sim_viewer(DisplayKind::Monitor, 3);
    viewer.set_terrain(std::sync::Arc::new(Dem::from_grid("crater", grid).expect("a grid")), true);
    let Ok(mut gpu) = HeadlessViewer::new(&mut viewer) else {
        panic!("no GPU adapter: install Mesa's software rasterizer (mesa-vulkan-drivers)");
    };
    // The simulated head turns on the wall clock (and the first frame waits for the
    // horizon): frames until landmarks are in view, every one of them hidden. One clock
    // for all the frames (egui's animations must not see time run backwards).
    let start = Instant::now();
    let mut frame = |viewer: &mut Viewer| {
        std::thread::sleep(Duration::from_secs_f64(1.0 / 60.0));
        let input = raw_input(W, H, start.elapsed().as_secs_f64(), Vec::new());
        gpu.frame(viewer, input, W, H, 1.0 / 60.0).expect("renders");
    };
    let mut in_view = 0;
    for _ in 0..900 {
        frame(&mut viewer);
        let labels = viewer.labels();
        assert!(labels.iter().all(|l| l.occluded && !l.shown), "behind the wall: {labels:?}");
        in_view += labels.len();
        if in_view > 0 {
            break;
        }
    }
    assert!(in_view > 0, "no landmark came into view in 15 s");
    // The panel's toggle: dimmed, they are labelled again, still marked occluded.
    viewer.panel.terrain.as_mut().expect("the panel's terrain section").occluded = Occluded::Dim;
    let mut shown = 0;
    for _ in 0..900 {
        frame(&mut viewer);
        let labels = viewer.labels();
        assert!(labels.iter().all(|l| l.occluded), "{labels:?}");
        shown += labels.iter().filter(|l| l.shown).count();
        if shown > 0 {
            break;
        }
    }
    assert!(shown > 0, "no dimmed label in 15 s");
    viewer.live.stop().expect("the tracker ran without a panic");
}

/// The viewer on a TAK server's port (played by the test on 127.0.0.1): self SA goes out
/// with the displayed line of sight, and the M key marks it as a bearing line whose bearing
/// is that line of sight's; the panel's team section says so.
#[test]
fn the_m_key_marks_the_line_of_sight_for_the_team() {
    use sightline_cot::net::Endpoint;
    use sightline_cot::{CotEvent, Framer, Identity, Team};
    use std::io::Read as _;
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("binds");
    let port = listener.local_addr().expect("addr").port();
    let mut viewer = sim_viewer(DisplayKind::Monitor, 5);
    let me = Identity { uid: "SIGHTLINE-viewer-test".into(), callsign: "Viewer".into() };
    let endpoint = Endpoint::Tcp { host: "127.0.0.1".into(), port };
    viewer.set_team(Team::open(&[endpoint], None, me).expect("opens"));
    let Ok(mut gpu) = HeadlessViewer::new(&mut viewer) else {
        eprintln!("no GPU adapter: skipping");
        return;
    };
    let (mut server, _) = listener.accept().expect("the viewer connects");
    server.set_read_timeout(Some(Duration::from_millis(200))).expect("timeout");
    // A range typed past any line of sight (1000 km): a bearing line, and the panel says
    // the range was not used.
    viewer.panel.team.as_mut().expect("a team section").mark_range_m = "1e9".into();
    run(&mut viewer, &mut gpu, 90, &[(60, egui::Key::M)]);
    let mut framer = Framer::default();
    let mut events = Vec::new();
    let mut buf = [0u8; 8192];
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until && !events.iter().any(|e: &CotEvent| e.kind == "u-rb-a") {
        if let Ok(n) = server.read(&mut buf) {
            framer.push(&buf[..n]);
        }
        while let Some(e) = framer.next_event() {
            events.push(CotEvent::parse(&e, "viewer").expect("the viewer's events parse"));
        }
    }
    let sa: Vec<&CotEvent> = events.iter().filter(|e| e.kind == "a-f-G-U-C").collect();
    let mark = events.iter().find(|e| e.kind == "u-rb-a").expect("the mark went out");
    assert!(!sa.is_empty(), "self SA went out");
    assert_eq!(sa[0].callsign.as_deref(), Some("Viewer"));
    // The mark's bearing is the line of sight self SA last reported before it (the head
    // moves, so within a few degrees).
    let before = sa.iter().rev().find(|s| s.time_s <= mark.time_s).expect("SA before the mark");
    let line = mark.bearing.expect("a bearing line");
    let sensor = before.sensor.expect("a sensor");
    let d = (line.bearing_deg - sensor.azimuth_deg + 540.0).rem_euclid(360.0) - 180.0;
    assert!(d.abs() < 5.0, "mark {} vs SA {}", line.bearing_deg, sensor.azimuth_deg);
    assert_eq!(mark.links[0].uid, "SIGHTLINE-viewer-test");
    assert!(
        viewer
            .panel
            .messages
            .iter()
            .any(|m| m.contains("marked a bearing line")
                && m.contains("the range \"1e9\" was not used")),
        "{:?}",
        viewer.panel.messages
    );
    let team = viewer.panel.team.as_ref().expect("a team section");
    assert!(team.counts.contains("sent"), "{}", team.counts);
    viewer.live.stop().expect("the tracker ran without a panic");
}
