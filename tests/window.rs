//! The real window under Xvfb (installed by `.ci/run`): some hundreds of frames of the
//! default viewer through winit, the wgpu surface and egui, and the frame statistics it
//! writes on exit. Xvfb's presenting does not block, so this also checks that the
//! viewer paces itself to the display's 60 Hz rather than racing.

mod support;

use std::process::Command;

fn have_xvfb() -> bool {
    Command::new("xvfb-run")
        .arg("--help")
        .output()
        .is_ok_and(|o| o.status.success() || !o.stdout.is_empty() || !o.stderr.is_empty())
}

#[test]
fn the_window_runs_hundreds_of_paced_frames_under_xvfb() {
    if !have_xvfb() {
        let test = "the_window_runs_hundreds_of_paced_frames_under_xvfb";
        support::skip(test, "xvfb-run (Debian: apt install xvfb xauth)");
        return;
    }
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    let stats_path = dir.join("window-stats.json");
    let _ = std::fs::remove_file(&stats_path);
    let frames = 300;
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", "-screen 0 1280x720x24"])
        .arg(env!("CARGO_BIN_EXE_sightline"))
        .args(["view", "--uncalibrated", "--frames", &frames.to_string(), "--stats-out"])
        .arg(&stats_path)
        .args(["--screenshot-dir"])
        .arg(dir)
        .output()
        .expect("runs xvfb-run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the viewer failed: {stderr}");
    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats_path).expect("stats written"))
            .expect("stats are JSON");
    assert_eq!(stats["frames"], frames, "{stats}");
    let period = stats["period_s"].as_f64().expect("period");
    assert!((period - 1.0 / 60.0).abs() < 1e-9, "Xvfb reports no rate: 60 Hz ({stats})");
    let mean = stats["mean_interval_s"].as_f64().expect("mean interval");
    // Paced: not faster than the display. The pacer watches the first 40 frames
    // (pacing::AUTO_SKIP + AUTO_FRAMES) before its clock takes over; even if those came
    // at 5 ms the mean of 300 would be (40 × 5 + 260 × 16.7) / 300 = 15.1 ms, 0.9 of
    // the period. Unpaced, Xvfb runs these frames at 3–8 ms. (Slower than the display
    // is possible on a 2-core software rasterizer, and shows as missed frames.)
    assert!(mean >= 0.85 * period, "frames came faster than 60 Hz: {stats}");
    let missed = stats["missed"].as_u64().expect("missed");
    assert!(missed < frames, "{stats}");
    let max = stats["max_interval_s"].as_f64().expect("max");
    assert!(max >= mean && stats["p99_interval_s"].as_f64().expect("p99") <= max, "{stats}");
    let latency = stats["mean_latency_s"].as_f64().expect("latency");
    assert!(latency > 0.0 && latency < 1.0, "sample to present {latency} s: {stats}");
}
