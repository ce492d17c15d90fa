//! Sources behind one interface: a log and the simulator, as fast as possible or paced
//! with pause, seek and speed; serial devices through real pseudo-terminals.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use sightline_core::landmarks;
use sightline_sensors::Sample;
use sightline_sensors::Timed;
use sightline_sensors::log::LogReader;
use sightline_sensors::source::{LogSource, Pace, Playback, Source};
use sightline_sim::source::SimSource;
use sightline_sim::{Rig, RigParams, Scenario, simulate};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-src-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn drain(source: &mut dyn Source) -> Vec<Timed> {
    let mut out = Vec::new();
    while let Some(s) = source.next_blocking() {
        out.push(s.expect("decodes"));
    }
    out
}

fn simulated_log(name: &str, seconds: f64) -> PathBuf {
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let path = temp(name);
    simulate(
        Scenario::Session,
        &site,
        &RigParams::default(),
        9,
        Some(seconds),
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    path
}

#[test]
fn the_simulator_and_its_log_yield_the_same_samples() {
    let path = simulated_log("same.log", 5.0);
    let from_log = drain(&mut LogSource::open(&path, Pace::AsFastAsPossible).expect("opens"));
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let rig = Rig::new(Scenario::Session, &site, &RigParams::default(), 9, Some(5.0));
    let live = drain(&mut SimSource::new(rig, Pace::AsFastAsPossible));
    assert_eq!(from_log.len(), live.len());
    assert!(from_log.len() > 5000);
    for (a, b) in from_log.iter().zip(&live) {
        // The log stores times to the microsecond.
        assert!((a.t_s - b.t_s).abs() < 1e-6, "{a:?} {b:?}");
        assert_eq!(std::mem::discriminant(&a.sample), std::mem::discriminant(&b.sample));
    }
    assert!(from_log.windows(2).all(|w| w[1].t_s >= w[0].t_s), "time order");
    // And the log source yields exactly what the reader reads.
    let mut reader = LogReader::open(&path).expect("opens");
    let mut n = 0;
    while reader.next_record().is_some() {
        n += 1;
    }
    assert_eq!(n, from_log.len());
}

#[test]
fn a_paced_source_follows_the_wall_clock_its_speed_and_its_pause() {
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let playback = Arc::new(Playback::default());
    playback.set_speed(4.0);
    let rig = Rig::new(Scenario::Session, &site, &RigParams::default(), 2, Some(2.0));
    let mut source = SimSource::new(rig, Pace::RealTime(playback.clone()));
    let start = Instant::now();
    let n = drain(&mut source).len();
    let took = start.elapsed().as_secs_f64();
    assert!(n > 2000);
    // 2 s of samples at speed 4: half a second of wall time, not less.
    assert!(took >= 0.45, "{took} s");
    assert!(took < 10.0, "{took} s");

    // Paused, the position stands still; resumed, it moves on.
    let path = simulated_log("pause.log", 3.0);
    let playback = Arc::new(Playback::default());
    let mut source = LogSource::open(&path, Pace::RealTime(playback.clone())).expect("opens");
    let worker = std::thread::Builder::new()
        .name("drain".into())
        .spawn(move || drain(&mut source).len())
        .expect("spawns");
    std::thread::sleep(Duration::from_millis(300));
    playback.set_paused(true);
    std::thread::sleep(Duration::from_millis(50));
    let held = playback.position_s();
    std::thread::sleep(Duration::from_millis(400));
    assert!(
        (playback.position_s() - held).abs() < 0.05,
        "paused at {held}, now {}",
        playback.position_s()
    );
    assert!(held > 0.1 && held < 2.0, "{held}");
    playback.set_paused(false);
    playback.set_speed(16.0);
    assert!(worker.join().expect("joins") > 2000);
}

#[test]
fn seeking_jumps_forward_and_back() {
    let path = simulated_log("seek.log", 8.0);
    let playback = Arc::new(Playback::default());
    let mut source = LogSource::open(&path, Pace::RealTime(playback.clone())).expect("opens");
    let first = source.next_blocking().expect("a sample").expect("decodes");
    assert!(first.t_s < 0.01);
    playback.seek(6.0);
    let start = Instant::now();
    let after = source.next_blocking().expect("a sample").expect("decodes");
    assert!(after.t_s >= 6.0 && after.t_s < 6.01, "{}", after.t_s);
    assert!(start.elapsed() < Duration::from_secs(3), "a seek does not wait out the skipped time");
    playback.seek(1.0);
    let back = source.next_blocking().expect("a sample").expect("decodes");
    assert!(back.t_s >= 1.0 && back.t_s < 1.01, "{}", back.t_s);
}

#[test]
fn devices_are_a_source_too() {
    use nix::fcntl::OFlag;
    use nix::pty::{grantpt, posix_openpt, ptsname_r, unlockpt};
    use sightline_sensors::serial::{DeviceConfig, DeviceKind};
    use sightline_sensors::source::DeviceSource;
    let open = || {
        let m = posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC).expect("pty");
        grantpt(&m).expect("grantpt");
        unlockpt(&m).expect("unlockpt");
        let path = ptsname_r(&m).expect("name");
        (m, path)
    };
    let (mut gps, gps_path) = open();
    let (mut imu, imu_path) = open();
    let mut source = DeviceSource::start(&[
        DeviceConfig { kind: DeviceKind::Gps, port: gps_path, baud: 9600 },
        DeviceConfig { kind: DeviceKind::Imu, port: imu_path, baud: 921_600 },
    ])
    .expect("starts");
    std::thread::sleep(Duration::from_millis(300));
    imu.write_all(b"gyro 1 2 3\n").expect("write");
    std::thread::sleep(Duration::from_millis(30));
    gps.write_all(b"$GPGGA,113258,3238.9148,N,10822.4466,W,2,08,1.1,1577.4,M,-24.6,M,,*4D\r\n")
        .expect("write");
    std::thread::sleep(Duration::from_millis(30));
    imu.write_all(b"accel 0 0 -9.81\n").expect("write");
    let mut got = Vec::new();
    while got.len() < 3 {
        got.push(source.next_blocking().expect("running").expect("decodes"));
    }
    assert!(matches!(got[0].sample, Sample::Gyro(_)));
    assert!(matches!(got[1].sample, Sample::Nmea(_, Some(_))));
    assert!(matches!(got[2].sample, Sample::Accel(_)));
    assert!(got.windows(2).all(|w| w[1].t_s >= w[0].t_s));
    assert!(source.describe().contains("gps"));
    assert!(source.status().iter().all(|(_, s)| s.connected));
}

#[test]
fn seeking_the_simulated_rig_forward_and_back_replays_its_own_samples() {
    let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let rig = || Rig::new(Scenario::Session, &site, &RigParams::default(), 4, Some(8.0));
    let reference = drain(&mut SimSource::new(rig(), Pace::AsFastAsPossible));
    let at = |t: f64| reference.iter().position(|s| s.t_s >= t).expect("within the run");
    let playback = Arc::new(Playback::default());
    let mut source = SimSource::new(rig(), Pace::RealTime(playback.clone()));
    let first = source.next_blocking().expect("a sample").expect("decodes");
    assert_eq!(first, reference[0]);
    playback.seek(6.0);
    let start = Instant::now();
    let after = source.next_blocking().expect("a sample").expect("decodes");
    assert!(start.elapsed() < Duration::from_secs(3), "a seek does not wait out the skipped time");
    assert_eq!(after, reference[at(6.0)], "forward: the rig run on to 6 s");
    playback.seek(1.0);
    let k = at(1.0);
    for (n, expected) in reference[k..k + 200].iter().enumerate() {
        let got = source.next_blocking().expect("a sample").expect("decodes");
        assert_eq!(&got, expected, "back: sample {n} after the seek to 1 s");
    }
}

#[test]
fn the_fusion_worker_stops_within_100_ms_with_every_device_silent() {
    use nix::fcntl::OFlag;
    use nix::pty::{grantpt, posix_openpt, ptsname_r, unlockpt};
    use sightline_sensors::serial::{DeviceConfig, DeviceKind};
    use sightline_sensors::source::DeviceSource;
    use sightline_tracker::worker::Worker;
    use sightline_tracker::{Mode, TrackerConfig};
    // Three real serial ports (pseudo-terminals) whose devices never say a word: what
    // the viewer sees with every device unplugged from its adapter.
    let ports: Vec<_> = [DeviceKind::Gps, DeviceKind::Compass, DeviceKind::Imu]
        .into_iter()
        .map(|kind| {
            let m = posix_openpt(OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_CLOEXEC).expect("pty");
            grantpt(&m).expect("grantpt");
            unlockpt(&m).expect("unlockpt");
            let port = ptsname_r(&m).expect("name");
            (m, DeviceConfig { kind, port, baud: kind.default_baud() })
        })
        .collect();
    let devices: Vec<DeviceConfig> = ports.iter().map(|(_, d)| d.clone()).collect();
    let source = DeviceSource::start(&devices).expect("starts");
    let worker = Worker::spawn(Box::new(source), TrackerConfig::default(), Mode::Stabilized)
        .expect("spawns");
    std::thread::sleep(Duration::from_millis(300));
    // Stopped from a thread of its own, so that a worker stuck on its source fails the
    // test instead of hanging it.
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("stopper".into())
        .spawn(move || {
            let asked = Instant::now();
            let report = worker.stop();
            let _ = tx.send((asked.elapsed(), report));
        })
        .expect("spawns");
    let (took, report) = rx.recv_timeout(Duration::from_secs(5)).expect("the worker stops at all");
    let report = report.expect("the worker's thread joins");
    // The bound: 100 ms from the stop request to the joined thread.
    assert!(took < Duration::from_millis(100), "stopping took {took:?}");
    assert_eq!(report.samples, 0, "the devices said nothing");
    drop(ports);
}
