//! `sightline record` against real pseudo-terminals (a pty is a real serial port to the
//! reader: termios, blocking reads, EIO when the other end goes away). The GPS is
//! unplugged mid-recording and plugged back in under the same name.

use std::fmt::Write as _;
use std::io::Write;
use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use nix::fcntl::OFlag;
use nix::pty::{PtyMaster, grantpt, posix_openpt, ptsname_r, unlockpt};
use sightline_sensors::Sample;
use sightline_sensors::log::LogReader;

/// A pseudo-terminal whose slave end is reachable at `link` (as a udev symlink would be).
fn plug(link: &Path) -> PtyMaster {
    // O_CLOEXEC: the recorder (a child process) must not inherit the master, or closing
    // it here would not hang up the port.
    let master =
        posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC).expect("posix_openpt");
    grantpt(&master).expect("grantpt");
    unlockpt(&master).expect("unlockpt");
    let slave = ptsname_r(&master).expect("ptsname");
    let _ = std::fs::remove_file(link);
    symlink(slave, link).expect("symlink");
    master
}

fn nmea(body: &str) -> String {
    format!("{}\r\n", sightline_sensors::framed(body))
}

/// A folder of `test`'s own (the tests run in parallel, each removing its folder).
fn temp_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-pty-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn record_from_ptys_survives_a_device_vanishing_and_returning() {
    let dir = temp_dir("unplug");
    let (gps_link, compass_link, imu_link) =
        (dir.join("gps"), dir.join("compass"), dir.join("imu"));
    let mut gps = plug(&gps_link);
    let mut compass = plug(&compass_link);
    let mut imu = plug(&imu_link);
    let out = dir.join("session.log.gz");
    let child = Command::new(env!("CARGO_BIN_EXE_sightline"))
        .arg("record")
        .arg("--gps")
        .arg(&gps_link)
        .arg("--compass")
        .arg(&compass_link)
        .arg("--imu")
        .arg(&imu_link)
        .args(["--imu-baud", "921600", "--duration", "4", "--out"])
        .arg(&out)
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    // Let the readers open their ports.
    std::thread::sleep(Duration::from_millis(400));
    let start = Instant::now();
    let mut sent_gps = Vec::new();
    let mut unplugged = false;
    let mut replugged = false;
    let mut k = 0u32;
    while start.elapsed() < Duration::from_secs(3) {
        let t = start.elapsed().as_secs_f64();
        // IMU at ~200 Hz, compass at ~16 Hz, GPS at ~5 Hz, with some garbage mixed in.
        let _ = imu.write_all(format!("gyro {:.3} 0.5 -0.25\n", f64::from(k) * 0.01).as_bytes());
        if k.is_multiple_of(12) {
            let _ =
                compass.write_all(format!("$C{:.1}P1.0R-2.0*00\n", f64::from(k % 360)).as_bytes());
            let body = format!("C{:.1}P1.0R-2.0T21.0", f64::from(k % 360));
            let word = format!("{}\n", sightline_sensors::framed(&body));
            let _ = compass.write_all(word.as_bytes());
        }
        let gps_plugged = !unplugged || replugged;
        if k.is_multiple_of(40) && gps_plugged {
            let sentence = nmea(&format!(
                "GPGGA,1200{:02}.00,3402.7000,N,11841.6000,W,2,08,1.0,160.0,M,-35.0,M,,",
                k / 40 % 60
            ));
            if gps.write_all(sentence.as_bytes()).is_ok() {
                sent_gps.push(t);
            }
            let _ = gps.write_all(b"garbage that is not NMEA\r\n");
        }
        if !unplugged && t > 1.0 {
            // Unplug: the master goes away, the slave's reader gets EIO, the node vanishes.
            drop(std::mem::replace(&mut gps, plug(&dir.join("spare"))));
            let _ = std::fs::remove_file(&gps_link);
            unplugged = true;
        }
        if unplugged && !replugged && t > 1.6 {
            gps = plug(&gps_link);
            replugged = true;
        }
        k += 1;
        std::thread::sleep(Duration::from_millis(5));
    }
    let output = child.wait_with_output().expect("exits");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");

    let mut log = LogReader::open(&out).expect("a log");
    assert_eq!(log.meta("source"), Some("sightline record"));
    let mut gps_times = Vec::new();
    let (mut gyro, mut tcm2, mut last_t) = (0, 0, f64::NEG_INFINITY);
    while let Some(r) = log.next_record() {
        let r = r.expect("well-formed records");
        assert!(r.t_s >= last_t, "times never decrease");
        last_t = r.t_s;
        match r.sample().expect("every recorded line decodes") {
            Sample::Nmea(_, fix) => {
                assert!(fix.is_some(), "the GGA lines carry a DGPS fix");
                gps_times.push(r.t_s);
            }
            Sample::Gyro(_) => gyro += 1,
            Sample::Tcm2(c) => {
                assert!(c.usable);
                tcm2 += 1;
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    assert!(!log.truncated);
    // About 3 s of each: generous bounds, the writer thread sleeps 5 ms per step.
    assert!(gyro > 200, "{gyro} gyro lines");
    assert!(tcm2 > 20, "{tcm2} compass words (the bad-checksum ones are left out)");
    let before = gps_times.iter().filter(|&&t| t < gps_times[0] + 0.9).count();
    let gap = gps_times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(before >= 3, "GPS lines before the unplug: {gps_times:?}");
    assert!(gap > 0.4, "the unplugged stretch shows as a gap: {gps_times:?}; {stderr}");
    assert!(
        gps_times.last().copied().unwrap_or(0.0) > gps_times[0] + 1.8,
        "GPS lines after it came back: {gps_times:?} (sent at {sent_gps:?}); {stderr}"
    );
    // The recorder's last status line per device: `gps PORT: ..., N bad, N dropped, N
    // reconnects...`.
    let last_status = |name: &str| {
        stderr
            .lines()
            .rev()
            .find(|l| l.trim_start().starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} status in {stderr}"))
            .to_owned()
    };
    let count = |line: &str, what: &str| -> u64 {
        let before = line.split(&format!(" {what}")).next().expect("text");
        before
            .rsplit(' ')
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("{what} in {line}"))
    };
    let gps_status = last_status("gps");
    assert_eq!(count(&gps_status, "reconnects"), 1, "the GPS came back once: {gps_status}");
    assert!(count(&gps_status, "bad") >= 3, "garbage lines are counted: {gps_status}");
    assert!(gps_status.contains("connected"), "{gps_status}");
    let compass_status = last_status("compass");
    assert!(count(&compass_status, "bad") >= 10, "bad checksums are counted: {compass_status}");
    assert_eq!(count(&compass_status, "reconnects"), 0, "{compass_status}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `record`'s commands typed at its terminal (a pty as its standard input), with an IMU
/// streaming (bursts of 16 lines per write, as a USB serial adapter delivers them, each
/// with the device's sample time) and an NMEA compass (`$HCHDM`) beside it: each command an event at the moment it is typed,
/// in time order with the devices' lines; `q` stops.
#[test]
fn record_writes_the_events_typed_at_its_terminal() {
    let dir = temp_dir("commands");
    std::fs::create_dir_all(&dir).expect("dir");
    let (imu_link, compass_link) = (dir.join("imu"), dir.join("compass"));
    let mut imu = plug(&imu_link);
    let mut compass = plug(&compass_link);
    let mut terminal = plug(&dir.join("tty"));
    let tty = std::fs::File::options().read(true).write(true).open(dir.join("tty")).expect("tty");
    let out = dir.join("typed.log");
    let child = Command::new(env!("CARGO_BIN_EXE_sightline"))
        .arg("record")
        .arg("--imu")
        .arg(&imu_link)
        .arg("--compass")
        .arg(&compass_link)
        .arg("--out")
        .arg(&out)
        .stdin(tty)
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    std::thread::sleep(Duration::from_millis(400));
    let typed = [
        (0.3, "s"),
        (0.6, "t 45"),
        (0.9, "g tower"),
        (1.2, "hello there"),
        (1.5, "t x"),
        (1.8, "m"),
        (2.1, "q"),
    ];
    let start = Instant::now();
    let (mut k, mut next) = (0u32, 0);
    while start.elapsed() < Duration::from_secs(4) && next <= typed.len() {
        let t = start.elapsed().as_secs_f64();
        let mut burst = String::new();
        for i in 0..16 {
            // With the device's own sample time (its clock 100 s ahead).
            let dev = 100.0 + f64::from(k + i) * 0.001;
            let _ = writeln!(burst, "gyro {:.3} 0.5 -0.25 {dev:.6}", f64::from(k + i) * 0.001);
        }
        if k == 320 {
            // Once, a device time that goes back (a device reset): counted, kept.
            burst.push_str("gyro 0.0 0.5 -0.25 50.000000\n");
        }
        // Nothing reads the ports once `q` is typed: writing on would fill them and block.
        if next < typed.len() {
            let _ = imu.write_all(burst.as_bytes());
            if k.is_multiple_of(64) {
                let hdm = nmea(&format!("HCHDM,{:.1},M", f64::from(k % 360)));
                let _ = compass.write_all(hdm.as_bytes());
            }
        }
        if next < typed.len() && t >= typed[next].0 {
            terminal.write_all(format!("{}\n", typed[next].1).as_bytes()).expect("type");
            next += 1;
        } else if next == typed.len() && t > 3.0 {
            next += 1;
        }
        k += 16;
        std::thread::sleep(Duration::from_millis(16));
    }
    let output = child.wait_with_output().expect("exits");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(stderr.contains("event turntable 45 at"), "echoed: {stderr}");

    let mut log = LogReader::open(&out).expect("a log");
    let (mut events, mut last_t, mut gyro, mut headings) = (Vec::new(), f64::NEG_INFINITY, 0, 0);
    let mut went_back = 0;
    while let Some(r) = log.next_record() {
        let r = r.expect("well-formed records");
        assert!(r.t_s >= last_t, "times never decrease");
        last_t = r.t_s;
        match r.sample().expect("decodes") {
            Sample::Event(e) => events.push((r.t_s, e.kind.clone(), e.args.clone())),
            Sample::Gyro(g) => {
                // The device time kept as received, the receive time as stamped.
                let dev = g.device_t_s.expect("the line's device time");
                went_back += usize::from(dev < 100.0);
                assert!(dev < 100.0 || r.t_s < dev, "{:?}", r.payload);
                gyro += 1;
            }
            Sample::Nmea(s, _) => headings += usize::from(s.compass().is_some()),
            other => panic!("unexpected {other:?}"),
        }
    }
    let kinds: Vec<(&str, &str)> =
        events.iter().map(|(_, k, a)| (k.as_str(), a.as_str())).collect();
    assert_eq!(
        kinds,
        [
            ("still", ""),
            ("turntable", "45"),
            ("sighting", "tower"),
            ("note", "hello there"),
            ("note", "t x"),
            ("moving", "")
        ],
        "{stderr}"
    );
    // Typed 0.3 s apart, each stamped when it arrived (within the recorder's 10 ms poll
    // and the terminal's delivery).
    for w in events.windows(2) {
        let gap = w[1].0 - w[0].0;
        assert!((0.2..0.45).contains(&gap), "events {w:?}");
    }
    assert!(gyro > 1000, "{gyro} gyro lines");
    assert_eq!(went_back, 1, "the line whose device time went back is kept");
    let imu_status =
        stderr.lines().rev().find(|l| l.trim_start().starts_with("imu ")).expect("imu status");
    assert!(imu_status.contains("1 device-time faults"), "{imu_status}");
    assert!(headings > 3, "{headings} compass headings");
    std::fs::remove_dir_all(&dir).ok();
}

/// `sightline devices PORT…`: a pty streaming NMEA and one streaming IMU lines are told
/// apart by what they send (at the first rate tried: a pty has none of its own); a port
/// that is not there is named with the error.
#[test]
fn devices_tells_what_each_port_speaks() {
    let dir = temp_dir("devices");
    std::fs::create_dir_all(&dir).expect("dir");
    let (gps_link, imu_link) = (dir.join("gps"), dir.join("imu"));
    let mut gps = plug(&gps_link);
    let mut imu = plug(&imu_link);
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = std::sync::Arc::clone(&stop);
    let writer = std::thread::Builder::new().name("devices-writer".into()).spawn(move || {
        let gga = nmea("GPGGA,120000.00,3402.7000,N,11841.6000,W,2,08,1.0,160.0,M,-35.0,M,,");
        while !flag.load(std::sync::atomic::Ordering::Relaxed) {
            let _ = gps.write_all(gga.as_bytes());
            let _ = imu.write_all(b"gyro 0.1 0.2 0.3\n");
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    let writer = writer.expect("writer thread");
    let out = Command::new(env!("CARGO_BIN_EXE_sightline"))
        .arg("devices")
        .arg(&gps_link)
        .arg(&imu_link)
        .arg(dir.join("absent"))
        .arg("--json")
        .output()
        .expect("runs");
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    writer.join().expect("writer");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let reports: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect();
    assert_eq!(reports.len(), 3, "{reports:?}");
    assert_eq!(reports[0]["speaks"], "nmea", "{}", reports[0]);
    assert_eq!(reports[0]["baud"], 4800, "the first rate tried that hears it");
    assert_eq!(reports[1]["speaks"], "imu_lines", "{}", reports[1]);
    assert!(
        reports[2]["error"].as_str().is_some_and(|e| e.contains("cannot open")),
        "{}",
        reports[2]
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `view --record` with devices (through `Live`, as the viewer runs it): each line is
/// recorded as the device sent it — an RMC whose date is malformed kept byte for byte,
/// though the parser left the date out.
#[test]
fn the_viewer_records_device_lines_as_they_were_read() {
    use sightline_live::{Live, SourceSpec};
    use sightline_sensors::serial::{DeviceConfig, DeviceKind};
    use sightline_tracker::{Mode, TrackerConfig};
    let dir = temp_dir("view-record");
    std::fs::create_dir_all(&dir).expect("dir");
    let link = dir.join("gps");
    let mut gps = plug(&link);
    let out = dir.join("recorded.log");
    let site = sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let devices =
        vec![DeviceConfig::parse(DeviceKind::Gps, &link.display().to_string()).expect("port")];
    let mut live = Live::start_recording(
        &SourceSpec::Devices(devices),
        site,
        TrackerConfig::default(),
        Mode::Stabilized,
        1.0 / 60.0,
        Some(&out),
    )
    .expect("starts");
    std::thread::sleep(Duration::from_millis(400));
    let sent = nmea("GPRMC,181204,A,3238.9154,N,10822.4478,W,0.11,231.00,18A207,,,A");
    for _ in 0..5 {
        gps.write_all(sent.as_bytes()).expect("write");
        std::thread::sleep(Duration::from_millis(50));
        live.poll();
    }
    // Until the worker has taken all five (each is recorded as it is taken).
    let deadline = Instant::now() + Duration::from_secs(10);
    while live.worker_counts().samples < 5 && Instant::now() < deadline {
        live.poll();
        std::thread::sleep(Duration::from_millis(20));
    }
    live.stop().expect("the tracker ran without a panic");
    let text = std::fs::read_to_string(&out).expect("recorded");
    let recorded: Vec<&str> = text.lines().filter(|l| l.contains(" nmea ")).collect();
    assert_eq!(recorded.len(), 5, "{text}");
    for l in recorded {
        assert!(l.ends_with(sent.trim_end()), "as sent: {l}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
