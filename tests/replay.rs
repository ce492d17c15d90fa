//! `sightline replay` as a user runs it: the CSV of DESIGN.md per gyro sample and per
//! display frame, every mode and filter, bad lines, and its score against an independent
//! computation from its own CSV and the log's truth.

use std::collections::HashMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DQuat;

use sightline_core::attitude::EulerZyx;
use sightline_tracker::replay::CSV_HEADER;

fn sightline() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sightline"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-replay-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A simulated session of `seconds` and the rig's ideal calibration.
fn session(dir: &Path, seconds: u32) -> (PathBuf, PathBuf) {
    let (log, profile) = (dir.join("session.log"), dir.join("ideal.toml"));
    let status = sightline()
        .args(["simulate", "--scenario", "session", "--seed", "4", "--duration"])
        .arg(seconds.to_string())
        .arg("--out")
        .arg(&log)
        .arg("--ideal-profile")
        .arg(&profile)
        .status()
        .expect("runs");
    assert!(status.success());
    (log, profile)
}

fn read_csv(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("csv");
    let mut lines = text.lines();
    let header = lines.next().expect("header").to_owned();
    let rows = lines.map(|l| l.split(',').map(str::to_owned).collect()).collect();
    (header, rows)
}

fn num(s: &str) -> f64 {
    s.parse().expect("a number")
}

fn json_of(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("json")
}

#[test]
fn one_row_per_gyro_sample_with_design_md_columns() {
    let dir = temp_dir("rows");
    let (log, profile) = session(&dir, 5);
    let csv = dir.join("estimate.csv");
    let out = sightline()
        .arg("replay")
        .arg(&log)
        .arg("--calibration")
        .arg(&profile)
        .arg("--out")
        .arg(&csv)
        .arg("--json")
        .output()
        .expect("runs");
    let summary = json_of(&out);
    let (header, rows) = read_csv(&csv);
    assert_eq!(header, CSV_HEADER);
    assert_eq!(
        header,
        "t_s,qw,qx,qy,qz,heading_deg,pitch_deg,roll_deg,lat_deg,lon_deg,height_m,bound_deg"
    );
    // 5 s at 1 kHz; rows start once the first compass word (92 ms late) has arrived.
    let gyro = summary["gyro_samples"].as_u64().expect("count");
    assert_eq!(gyro, 5000);
    assert!(rows.len() as u64 >= gyro - 100 && rows.len() as u64 <= gyro, "{} rows", rows.len());
    let mut with_position = 0;
    for r in &rows {
        assert_eq!(r.len(), 12);
        // The orientation's 95 % bound: there from the first row (a compass word), and
        // a calibrated simulated rig's is under a degree once the filter has settled.
        let bound = num(&r[11]);
        assert!(bound > 0.0 && bound < 20.0, "{r:?}");
        let q = DQuat::from_xyzw(num(&r[2]), num(&r[3]), num(&r[4]), num(&r[1]));
        assert!((q.length() - 1.0).abs() < 1e-6);
        // Heading/pitch/roll are the ZYX Euler angles of the row's quaternion.
        let e = EulerZyx::from_quat(q.normalize());
        let dh = (e.yaw_rad.to_degrees() - num(&r[5]) + 180.0).rem_euclid(360.0) - 180.0;
        assert!(dh.abs() < 1e-3, "{r:?}");
        assert!((e.pitch_rad.to_degrees() - num(&r[6])).abs() < 1e-3);
        assert!((e.roll_rad.to_degrees() - num(&r[7])).abs() < 1e-3);
        if !r[8].is_empty() {
            with_position += 1;
            // The HRL Bldg. 254 patio, within the DGPS error.
            assert!((num(&r[8]) - 34.045).abs() < 0.01 && (num(&r[9]) + 118.694).abs() < 0.01);
        }
    }
    // The first fix comes at 0.5 s.
    assert!(with_position > 4000, "{with_position} rows with a position");
}

#[test]
fn display_frame_rows_are_predicted_to_their_display_time() {
    let dir = temp_dir("frames");
    let (log, profile) = session(&dir, 5);
    let csv = dir.join("frames.csv");
    let status = sightline()
        .arg("replay")
        .arg(&log)
        .arg("--calibration")
        .arg(&profile)
        .args(["--frame-rate", "60", "--display-latency-ms", "25", "--out"])
        .arg(&csv)
        .status()
        .expect("runs");
    assert!(status.success());
    let (_, rows) = read_csv(&csv);
    // 5 s at 60 Hz, less the frames before the first compass word.
    assert!((290..=300).contains(&rows.len()), "{} rows", rows.len());
    let times: Vec<f64> = rows.iter().map(|r| num(&r[0])).collect();
    for w in times.windows(2) {
        assert!((w[1] - w[0] - 1.0 / 60.0).abs() < 1e-5, "frame spacing {w:?}");
    }
    // Frame k is rendered at k/60 s and seen 25 ms later.
    let k = (times[0] - 0.025) * 60.0;
    assert!((k - k.round()).abs() < 1e-3, "first row at {}", times[0]);
}

#[test]
fn every_mode_and_filter_runs_and_the_modes_rank_as_in_the_paper() {
    let dir = temp_dir("modes");
    let (log, profile) = session(&dir, 30);
    let mut total = HashMap::new();
    for mode in ["raw", "calibrated", "stabilized"] {
        for filter in ["paper", "robust", "vqf"] {
            let out = sightline()
                .arg("replay")
                .arg(&log)
                .arg("--calibration")
                .arg(&profile)
                .args(["--mode", mode, "--filter", filter, "--json"])
                .output()
                .expect("runs");
            let j = json_of(&out);
            let t = j["broad"]["total_deg"].as_f64().expect("scored");
            total.insert((mode, filter), t);
        }
    }
    // Raw and calibrated do not depend on the filter.
    assert!((total[&("raw", "paper")] - total[&("raw", "vqf")]).abs() < 1e-12);
    for filter in ["paper", "robust"] {
        let (r, c, s) = (
            total[&("raw", filter)],
            total[&("calibrated", filter)],
            total[&("stabilized", filter)],
        );
        assert!(r > 5.0 && c < r && s < c && s < 1.0, "{filter}: {r} {c} {s}");
    }
}

#[test]
fn the_score_agrees_with_the_csv_and_the_truth() {
    // BROAD's metric computed here from the CSV and the log's truth lines must give
    // what replay reports.
    let dir = temp_dir("score");
    let (log, profile) = session(&dir, 10);
    let csv = dir.join("estimate.csv");
    let out = sightline()
        .arg("replay")
        .arg(&log)
        .arg("--calibration")
        .arg(&profile)
        .arg("--out")
        .arg(&csv)
        .arg("--json")
        .output()
        .expect("runs");
    let reported = json_of(&out)["broad"]["total_deg"].as_f64().expect("scored");
    let (_, rows) = read_csv(&csv);
    let estimate: HashMap<i64, DQuat> = rows
        .iter()
        .map(|r| {
            let t = (num(&r[0]) * 1e6).round() as i64;
            (t, DQuat::from_xyzw(num(&r[2]), num(&r[3]), num(&r[4]), num(&r[1])))
        })
        .collect();
    let file = std::fs::File::open(&log).expect("log");
    let (mut sum, mut n) = (0.0, 0u32);
    for line in std::io::BufReader::new(file).lines() {
        let line = line.expect("line");
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() >= 6 && f[1] == "truth" {
            let t = (num(f[0]) * 1e6).round() as i64;
            let truth = DQuat::from_xyzw(num(f[3]), num(f[4]), num(f[5]), num(f[2]));
            if let Some(q) = estimate.get(&t) {
                // Total error: the angle of q ⊗ truth⁻¹ (BROAD).
                let e = (*q * truth.inverse()).normalize();
                let angle = 2.0 * e.w.abs().min(1.0).acos();
                sum += angle * angle;
                n += 1;
            }
        }
    }
    assert!(n > 1900, "{n} truth samples matched");
    let ours = (sum / f64::from(n)).sqrt().to_degrees();
    assert!((ours - reported).abs() < 0.005, "CSV gives {ours}°, replay said {reported}°");
}

#[test]
fn bad_lines_are_reported_with_their_place_and_skipped() {
    let dir = temp_dir("bad");
    let (log, _) = session(&dir, 2);
    let text = std::fs::read_to_string(&log).expect("log");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    // Bad payloads at the times of their neighbours: a NaN rate, a wrong checksum.
    let time_of = |l: &String| l.split_whitespace().next().expect("time").to_owned();
    let t = time_of(&lines[199]);
    lines.insert(200, format!("{t} gyro 1.0 nan 2.0"));
    let t = time_of(&lines[300]);
    lines.insert(301, format!("{t} tcm2 $C10.0P1.0R2.0*00"));
    let bad = dir.join("bad.log");
    let mut f = std::fs::File::create(&bad).expect("create");
    for l in &lines {
        writeln!(f, "{l}").expect("write");
    }
    drop(f);
    let out = sightline().arg("replay").arg(&bad).arg("--json").output().expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let j = json_of(&out);
    assert_eq!(j["bad_lines"].as_u64(), Some(2), "{stderr}");
    assert!(stderr.contains("bad.log:201:"), "{stderr}");
    assert!(stderr.contains("bad.log:302:"), "{stderr}");
    assert!(j["broad"]["total_deg"].as_f64().is_some());
    // A malformed profile is refused, naming the key.
    let profile = dir.join("bad.toml");
    std::fs::write(&profile, "version = 1\n[latency]\ncompass_ms = -5\n").expect("write");
    let out = sightline()
        .arg("replay")
        .arg(&log)
        .arg("--calibration")
        .arg(&profile)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("bad.toml") && stderr.contains("latency.compass_ms"), "{stderr}");
}

/// Headless frames from a start past the log's end: none, and it says why.
#[test]
fn frames_from_past_the_logs_end_say_why_there_are_none() {
    let dir = temp_dir("past-end");
    let log = dir.join("s.log");
    let out = sightline()
        .args(["simulate", "--scenario", "session", "--seed", "1", "--duration-s", "3", "--out"])
        .arg(&log)
        .output()
        .expect("runs");
    assert!(out.status.success());
    let out = sightline()
        .arg("replay")
        .arg(&log)
        .arg("--headless")
        .arg(dir.join("frames"))
        .args(["--size", "64x36", "--start-s", "1e6"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains(" 0 frames") && stderr.contains("past the log's end"), "{stderr}");
}
