//! MAVLink telemetry logs (`.tlog`) against pymavlink, an independent implementation:
//! `tests/fixtures/mavlink/imu.tlog` (made by `make_tlog.py`: HIGHRES_IMU of a rig
//! turning 10 °/s, a SCALED_IMU2, a frame with its CRC broken) decodes and replays; a
//! BROAD trial written as a `.tlog` by pymavlink (`broad_tlog.py`, HIGHRES_IMU at the
//! trial's rate) scores in `eval --truth` as the trial's own `.imu.log.gz` does.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn sightline() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sightline"))
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mavlink").join(name)
}

/// Whether pymavlink is installed; where not, `test` says what it skips (or fails under
/// CI, which installs it).
fn pymavlink(test: &str) -> bool {
    let present = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !present {
        support::skip(test, "pymavlink (python3 -m pip install pymavlink)");
    }
    present
}

fn ok(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

#[test]
fn a_pymavlink_tlog_decodes_and_replays() {
    let tlog = fixture("imu.tlog");
    let out = ok(sightline().arg("decode").arg(&tlog));
    let records: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(records.len(), 203, "a heartbeat, 200 HIGHRES_IMU, a SCALED_IMU2, a broken frame");
    assert_eq!(records[0]["type"], "HEARTBEAT");
    let imu = &records[1];
    assert_eq!(imu["type"], "HIGHRES_IMU");
    // make_tlog.py's values: 10 °/s about z, gravity on -z, 0.22 G north and 0.40 G down.
    assert!((imu["zgyro"].as_f64().expect("zgyro") - 10f64.to_radians()).abs() < 1e-6, "{imu}");
    assert!((imu["zacc"].as_f64().expect("zacc") + 9.806_65).abs() < 1e-5);
    assert_eq!(imu["time_usec"], 123_000_000u64);
    assert!((imu["t_s"].as_f64().expect("t") - 1_765_000_000.002).abs() < 1e-6);
    assert_eq!(records[201]["type"], "SCALED_IMU2");
    assert_eq!(records[202]["ok"], false);
    assert!(records[202]["error"].as_str().is_some_and(|e| e.contains("CRC")), "{}", records[202]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("203 records, 1 not decoded"), "{stderr}");

    // replay reads it as a session log: 200 gyro samples (the SCALED_IMU2, another IMU,
    // kept as a frame), the broken frame a bad line; the heading turns 10°/s.
    let csv = std::env::temp_dir().join(format!("sightline-tlog-{}.csv", std::process::id()));
    let out = ok(sightline().arg("replay").arg(&tlog).arg("--out").arg(&csv));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("(1 bad)") && stderr.contains("200 gyro samples"), "{stderr}");
    let text = std::fs::read_to_string(&csv).expect("csv");
    let heading =
        |row: &str| row.split(',').nth(5).and_then(|h| h.parse::<f64>().ok()).expect("heading");
    let rows: Vec<&str> = text.lines().skip(1).collect();
    let time = |row: &str| row.split(',').next().and_then(|t| t.parse::<f64>().ok()).expect("time");
    let (first, last) = (rows[0], rows[rows.len() - 1]);
    let turned = heading(last) - heading(first);
    // 10 °/s over the rows' span, within 0.1° (the filter's start-up).
    let expected = 10.0 * (time(last) - time(first));
    assert!((turned - expected).abs() < 0.1, "turned {turned}° in place of {expected}°");
    let _ = std::fs::remove_file(&csv);
}

#[test]
fn a_broad_trial_as_a_pymavlink_tlog_scores_as_its_own_log() {
    const TEST: &str = "a_broad_trial_as_a_pymavlink_tlog_scores_as_its_own_log";
    let Some(trial) = support::shared_data(TEST, "broad/02_undisturbed_slow_rotation_B.imu.log.gz")
    else {
        return;
    };
    if !pymavlink(TEST) {
        return;
    }
    let tlog = std::env::temp_dir().join(format!("sightline-broad-{}.tlog", std::process::id()));
    ok(Command::new("python3").arg(fixture("broad_tlog.py")).arg(&trial).arg(&tlog));
    let score = |args: &[&Path]| -> Vec<(String, f64)> {
        let mut cmd = sightline();
        cmd.arg("eval").args(args).arg("--json");
        let j: serde_json::Value = serde_json::from_slice(&ok(&mut cmd).stdout).expect("json");
        j["runs"]
            .as_array()
            .expect("runs")
            .iter()
            .map(|r| {
                let name = format!("{} {}", r["mode"], r["filter"]);
                (name, r["broad"]["total_deg"].as_f64().expect("BROAD's metric"))
            })
            .collect()
    };
    let own = score(&[&trial]);
    let via_tlog = score(&[&tlog, Path::new("--truth"), &trial]);
    assert_eq!(own.len(), via_tlog.len());
    // The bound: within 2 % (measured: 1e-7, the f32 fields of HIGHRES_IMU).
    for ((name, a), (_, b)) in own.iter().zip(&via_tlog) {
        assert!(
            (a - b).abs() <= 0.02 * a,
            "{name}: {a}° from the trial's log, {b}° from the .tlog"
        );
    }
    let _ = std::fs::remove_file(&tlog);
}

/// A live flight controller over UDP on loopback (`record --mavlink udpin:…`), the
/// autopilot played by pymavlink (`autopilot.py`): it streams nothing until asked, so the
/// IMU arriving at all shows our SET_MESSAGE_INTERVAL reached it; its HIGHRES_IMU become
/// gyro lines with its device time; a frame with a broken CRC is counted, not fatal.
#[test]
fn a_pymavlink_autopilot_over_udp_is_asked_for_its_imu_and_recorded() {
    autopilot_link("udp", None);
}

/// RAW_IMU counts, with the board's scale factors given as the address's keys
/// (`?raw_imu=G,A,M`: rad/s, m/s², µT per count).
#[test]
fn raw_imu_counts_are_used_with_the_boards_scale_factors() {
    autopilot_link("udp", Some([0.001, 0.009_806_65, 0.1]));
}

/// The same over TCP: pymavlink listens (`tcpin`), we connect (`--mavlink tcpout:…`).
#[test]
fn a_pymavlink_autopilot_over_tcp_is_asked_for_its_imu_and_recorded() {
    autopilot_link("tcp", None);
}

fn autopilot_link(transport: &str, raw_scale: Option<[f64; 3]>) {
    let test = format!("a pymavlink autopilot over {transport} (RAW_IMU: {})", raw_scale.is_some());
    if !pymavlink(&test) {
        return;
    }
    let port = match transport {
        "udp" => std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()),
        _ => std::net::TcpListener::bind("127.0.0.1:0").and_then(|s| s.local_addr()),
    }
    .expect("a free port")
    .port();
    let (mut address, peer) = match transport {
        "udp" => (format!("udpin:127.0.0.1:{port}"), "udpout"),
        _ => (format!("tcpout:127.0.0.1:{port}"), "tcpin"),
    };
    if let Some([g, a, m]) = raw_scale {
        address = format!("{address}?raw_imu={g},{a},{m}");
    }
    let raw_flag = if raw_scale.is_some() { "raw" } else { "" };
    let dir = std::env::temp_dir().join(format!(
        "sightline-mavlink-{transport}-{}-{}",
        raw_flag,
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("dir");
    let (log, heard) = (dir.join("udp.log"), dir.join("heard.json"));
    // Recording until its input ends, after the autopilot has finished (however long
    // Python takes to start).
    let mut recorder = sightline()
        .args(["record", "--mavlink"])
        .arg(&address)
        .arg("--out")
        .arg(&log)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("record starts");
    std::thread::sleep(std::time::Duration::from_millis(500));
    ok(Command::new("python3")
        .arg(fixture("autopilot.py"))
        .arg(port.to_string())
        .arg("3.5")
        .arg(&heard)
        .arg(peer)
        .arg(raw_flag));
    std::thread::sleep(std::time::Duration::from_millis(300));
    drop(recorder.stdin.take());
    let output = recorder.wait_with_output().expect("record ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");

    let heard: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&heard).expect("heard")).expect("json");
    assert!(
        heard["heard"]["HEARTBEAT"].as_u64().is_some_and(|n| n >= 2),
        "our heartbeats: {heard}"
    );
    let asked = &heard["intervals"][0];
    assert_eq!(
        (asked[0].as_f64(), asked[1].as_f64()),
        (Some(105.0), Some(5000.0)),
        "HIGHRES_IMU at 200 Hz: {heard}"
    );
    assert_eq!(
        (asked[2].as_u64(), asked[3].as_u64()),
        (Some(1), Some(1)),
        "to the autopilot's ids"
    );
    let sent = heard["sent_imu"].as_u64().expect("sent");

    let mut reader = sightline_sensors::log::LogReader::open(&log).expect("a log");
    let (mut gyro, mut last_dev, mut fixes) = (0u64, 0.0, 0u64);
    while let Some(r) = reader.next_record() {
        let r = r.expect("well formed");
        let sample = r.sample().expect("decodes");
        if let sightline_sensors::Sample::Nmea(_, Some(fix)) = &sample {
            // autopilot.py's GPS_RAW_INT: 34.0452 N, 118.6938 W, 161.7 m (to the GGA's
            // 1e-4 minutes).
            let p = fix.position;
            assert!(
                (p.lat_deg() - 34.0452).abs() < 2e-6 && (p.lon_deg() + 118.6938).abs() < 2e-6,
                "{p:?}"
            );
            assert!(
                (p.height_m - 161.7).abs() < 0.05
                    && fix.hdop == Some(1.2)
                    && fix.satellites == Some(9)
            );
            fixes += 1;
        }
        if let sightline_sensors::Sample::Gyro(g) = sample {
            let dev = g.device_t_s.expect("HIGHRES_IMU's time_usec");
            assert!(dev > last_dev, "device times increase");
            last_dev = dev;
            // HIGHRES_IMU: 10 °/s; RAW_IMU: 175 counts of 1 mrad/s.
            let want = if raw_scale.is_some() { 0.175 } else { 10f64.to_radians() };
            assert!((g.rate_rps.z - want).abs() < 1e-6, "{:?}", g.rate_rps);
            gyro += 1;
        }
    }
    // Every IMU message sent while the recorder listened (UDP on loopback loses none here;
    // the last few may come after its end).
    assert!(gyro + 5 >= sent && gyro > 200, "{gyro} of {sent} HIGHRES_IMU recorded; {stderr}");
    assert!(fixes >= 5, "{fixes} GPS_RAW_INT fixes recorded");
    let last =
        stderr.lines().rev().find(|l| l.trim_start().starts_with("mavlink ")).expect("status");
    assert!(last.contains(", 1 bad,"), "the broken frame counted: {last}");
    std::fs::remove_dir_all(&dir).ok();
}

/// MAVLink over a serial port (a pty): the pymavlink frames of `imu.tlog` written in
/// bursts of 512 bytes, frames split across writes; all 200 HIGHRES_IMU recorded, the
/// broken one counted; our heartbeats come out of the port.
#[test]
fn mavlink_over_a_serial_port_is_read_across_split_writes() {
    use nix::fcntl::OFlag;
    use nix::pty::{grantpt, posix_openpt, ptsname_r, unlockpt};
    use std::io::{Read as _, Write as _};
    let master = posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC).expect("pty");
    grantpt(&master).expect("grantpt");
    unlockpt(&master).expect("unlockpt");
    let slave = ptsname_r(&master).expect("ptsname");
    let mut master = std::fs::File::from(std::os::fd::OwnedFd::from(master));
    let dir = std::env::temp_dir().join(format!("sightline-mavlink-pty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("pty.log");
    let mut recorder = sightline()
        .args(["record", "--mavlink"])
        .arg(format!("serial:{slave}:921600"))
        .arg("--out")
        .arg(&log)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("record starts");
    std::thread::sleep(std::time::Duration::from_millis(400));
    // The frames without their .tlog stamps, as a serial link carries them.
    let tlog = std::fs::read(fixture("imu.tlog")).expect("fixture");
    let stream: Vec<u8> = sightline_sensors::mavlink::tlog_frames(&tlog)
        .filter_map(Result::ok)
        .flat_map(|(_, f)| f.to_vec())
        .collect();
    for chunk in stream.chunks(512) {
        master.write_all(chunk).expect("write");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // What came out of the port: our heartbeats (a MAVLink 2 frame, message id 0).
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let mut out = vec![0u8; 4096];
    let n = master.read(&mut out).unwrap_or(0);
    // The end of its input ends the recording.
    drop(recorder.stdin.take());
    let output = recorder.wait_with_output().expect("record ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let ours = &out[..n];
    let heartbeat = sightline_sensors::mavlink::frame_len(ours)
        .filter(|len| *len <= ours.len())
        .and_then(|len| sightline_sensors::mavlink::decode(&ours[..len]).ok());
    assert!(
        heartbeat.is_some_and(|(h, m)| h.system_id == 255
            && matches!(m, sightline_sensors::mavlink::MavMessage::HEARTBEAT(_))),
        "our heartbeat on the port: {:02x?}",
        &ours[..ours.len().min(32)]
    );
    let text = std::fs::read_to_string(&log).expect("log");
    let gyro = text.lines().filter(|l| l.contains(" gyro ")).count();
    assert_eq!(gyro, 200, "every HIGHRES_IMU, frames split across writes; {stderr}");
    let last =
        stderr.lines().rev().find(|l| l.trim_start().starts_with("mavlink ")).expect("status");
    assert!(last.contains(", 1 bad,"), "the broken frame counted: {last}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `--filter device`: the autopilot's own ATTITUDE (pymavlink's `attitude.tlog`: yaw 30°
/// + 10 °/s, pitch 5°, roll -3°, at 50 Hz) is the estimate, as it sent it.
#[test]
fn the_autopilots_attitude_is_a_filter_to_compare_against() {
    let csv = std::env::temp_dir().join(format!("sightline-device-{}.csv", std::process::id()));
    let out = ok(sightline()
        .arg("replay")
        .arg(fixture("attitude.tlog"))
        .args(["--filter", "device", "--out"])
        .arg(&csv));
    assert!(String::from_utf8_lossy(&out.stderr).contains("device filter"));
    let text = std::fs::read_to_string(&csv).expect("csv");
    let rows: Vec<Vec<f64>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(8).map(|v| v.parse().expect("number")).collect())
        .collect();
    assert!(rows.len() > 100, "{} rows", rows.len());
    for r in &rows {
        let (t, heading, pitch, roll) = (r[0], r[5], r[6], r[7]);
        // An ATTITUDE of one of the 20 ms steps (0.2° apart), no later than t and at most
        // one step before it (the IMU sample of a step comes before its ATTITUDE).
        let step = (heading - 30.0) / 0.2;
        assert!((step - step.round()).abs() < 5e-3, "t {t}: heading {heading}");
        let sent_t = step.round() * 0.02;
        assert!(sent_t <= t + 1e-6 && sent_t >= t - 0.02 - 1e-6, "t {t}: heading {heading}");
        assert!((pitch - 5.0).abs() < 1e-3 && (roll + 3.0).abs() < 1e-3, "t {t}: {pitch} {roll}");
    }
    let _ = std::fs::remove_file(&csv);
}

/// Signed MAVLink 2 frames (pymavlink's `signed.tlog`): read, marked `signed`, their
/// signatures not verified (there is no key here), their messages used.
#[test]
fn signed_frames_are_read_and_marked() {
    let out = ok(sightline().arg("decode").arg(fixture("signed.tlog")));
    let records: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(records.len(), 2);
    for r in &records {
        assert_eq!((r["ok"].as_bool(), r["signed"].as_bool()), (Some(true), Some(true)), "{r}");
    }
    assert_eq!(records[1]["type"], "HIGHRES_IMU");
    let out = ok(sightline().arg("replay").arg(fixture("signed.tlog")));
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 gyro samples"));
}
