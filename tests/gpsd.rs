//! gpsd as a GPS source (issue 14): Debian's gpsd, fed by its own `gpsfake` with real
//! captures from `../shared/data/nmea`, read by `sightline record --gps gpsd://…` —
//! which writes gpsd's sentences as the receiver sent them, and reconnects when gpsd
//! restarts. Needs gpsd and gpsd-clients (`.ci/run` installs them) and the shared data.

mod support;

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use sightline_sensors::Sample;
use sightline_sensors::log::LogReader;

fn gpsfake_present(test: &str) -> bool {
    let found = Command::new("gpsfake")
        .arg("-h")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok();
    if !found {
        support::skip(test, "gpsfake (Debian's gpsd-clients, with gpsd)");
    }
    found
}

/// A port on 127.0.0.1 nothing listens on now.
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

/// gpsfake on `port` playing `capture` once, a sentence every 10 ms (`-p`: its own client
/// prints gpsd's reports, here to nowhere; its gpsd ends with it).
fn gpsfake(port: u16, capture: &std::path::Path) -> Child {
    Command::new("gpsfake")
        .args(["-1", "-p", "-c", "0.01", "-P"])
        .arg(port.to_string())
        .arg(capture)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("gpsfake starts")
}

fn wait(mut child: Child, limit: Duration) {
    let start = Instant::now();
    while start.elapsed() < limit {
        if child.try_wait().expect("gpsfake").is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// The capture's `$`-sentences of `kind` (`GGA`), as lines.
fn sentences(text: &str, kind: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with('$') && l.get(3..6) == Some(kind))
        .map(|l| l.trim().to_owned())
        .collect()
}

#[test]
fn record_reads_gpsds_nmea_and_reconnects_when_gpsd_restarts() {
    const TEST: &str = "record_reads_gpsds_nmea_and_reconnects_when_gpsd_restarts";
    let Some(nmea) = support::shared_data(TEST, "nmea") else { return };
    if !gpsfake_present(TEST) {
        return;
    }
    let dir = std::env::temp_dir().join(format!("sightline-gpsd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let out = dir.join("gpsd.log");
    let port = free_port();
    // The recorder first: it tries gpsd until gpsd is there.
    let recorder = Command::new(env!("CARGO_BIN_EXE_sightline"))
        .args(["record", "--gps"])
        .arg(format!("gpsd://127.0.0.1:{port}"))
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("record starts");
    let (first, second) = (nmea.join("nmea-rtk.log"), nmea.join("garmin15x.log"));
    wait(gpsfake(port, &first), Duration::from_secs(20));
    // gpsd goes away and comes back.
    std::thread::sleep(Duration::from_millis(500));
    wait(gpsfake(port, &second), Duration::from_secs(20));
    std::thread::sleep(Duration::from_millis(300));
    // The end of its input ends the recording.
    let mut recorder = recorder;
    drop(recorder.stdin.take());
    let output = recorder.wait_with_output().expect("record ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");

    let mut log = LogReader::open(&out).expect("a log");
    let (mut gga, mut fixes) = (Vec::new(), 0);
    while let Some(r) = log.next_record() {
        let r = r.expect("well formed");
        if let Sample::Nmea(s, fix) = r.sample().expect("decodes") {
            if s.kind() == "GGA" {
                gga.push(r.payload.to_owned());
            }
            fixes += usize::from(fix.is_some());
        }
    }
    // Every recorded GGA is one the receivers sent, byte for byte; most of them got
    // through (gpsfake starts feeding as its own client connects, ours a moment later).
    let text = |p: &std::path::Path| {
        String::from_utf8_lossy(&std::fs::read(p).expect("capture")).into_owned()
    };
    let (sent_first, sent_second) =
        (sentences(&text(&first), "GGA"), sentences(&text(&second), "GGA"));
    let from_first = gga.iter().filter(|g| sent_first.contains(g)).count();
    let from_second = gga.iter().filter(|g| sent_second.contains(g)).count();
    assert_eq!(from_first + from_second, gga.len(), "only the captures' sentences: {gga:?}");
    assert!(
        from_first * 10 >= sent_first.len() * 7,
        "{from_first} of {} GGA from the first run",
        sent_first.len()
    );
    assert!(from_second >= 1, "GGA after gpsd came back: {stderr}");
    assert!(fixes >= from_first + from_second, "each GGA a fix");
    let last =
        stderr.lines().rev().find(|l| l.trim_start().starts_with("gps ")).expect("a status line");
    assert!(last.contains("1 reconnects") || last.contains("2 reconnects"), "{last}");
    std::fs::remove_dir_all(&dir).ok();
}
