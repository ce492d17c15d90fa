//! The session log: round trips (plain and gzip), logs cut off mid-write, errors that
//! name their line, and the real BROAD logs in ../shared/data.

use sightline_testdata as support;

use std::io::Write;
use std::path::{Path, PathBuf};

use sightline_sensors::Sample;
use sightline_sensors::log::{LogError, LogReader, LogWriter};

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-log-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// A record as (line, t, stream, payload).
type Owned = (u64, f64, String, String);

/// Every record, the errors' messages, and whether the log was cut off.
fn read_all(path: &Path) -> (Vec<Owned>, Vec<String>, bool) {
    let mut log = LogReader::open(path).expect("opens");
    let mut records = Vec::new();
    let mut errors = Vec::new();
    while let Some(r) = log.next_record() {
        match r {
            Ok(r) => records.push((r.line, r.t_s, r.stream.to_owned(), r.payload.to_owned())),
            Err(e) => errors.push(e.to_string()),
        }
    }
    (records, errors, log.truncated)
}

const RECORDS: [(f64, &str, &str); 8] = [
    (0.0, "event", "still"),
    (0.001, "gyro", "0.1 -0.2 0.3"),
    (0.002, "accel", "0.0 0.0 -9.81"),
    (0.002, "mag", "22.1 4.5 40.2"),
    (0.05, "tcm2", "$C328.3P28.4R-12.4T22.3*08"),
    (0.5, "nmea", "$GPGGA,113258,3238.9148,N,10822.4466,W,2,08,1.1,1577.4,M,-24.6,M,,*4D"),
    (0.6, "truth", "1 0 0 0 34.0 -118.7 150.0"),
    (0.7, "future-stream", "kept and ignored"),
];

#[test]
fn logs_round_trip_plain_and_gzip() {
    let dir = temp("roundtrip");
    for name in ["s.log", "s.log.gz"] {
        let path = dir.join(name);
        let mut w =
            LogWriter::create(&path, &[("site", "hrl-254"), ("rig", "test")]).expect("create");
        for (t, stream, payload) in RECORDS {
            w.write(t, stream, payload).expect("write");
        }
        w.finish().expect("finish");
        let log = LogReader::open(&path).expect("opens");
        assert_eq!(log.meta("site"), Some("hrl-254"));
        assert_eq!(log.meta("rig"), Some("test"));
        let (records, errors, truncated) = read_all(&path);
        assert!(errors.is_empty(), "{errors:?}");
        assert!(!truncated);
        assert_eq!(records.len(), RECORDS.len());
        for ((line, t, stream, payload), (t0, s0, p0)) in records.iter().zip(RECORDS) {
            assert_eq!((*t, stream.as_str(), payload.as_str()), (t0, s0, p0));
            assert!(*line >= 4, "records follow the magic line and the header");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn payloads_decode_by_stream() {
    let dir = temp("decode");
    let path = dir.join("d.log");
    let mut w = LogWriter::create(&path, &[]).expect("create");
    for (t, stream, payload) in RECORDS {
        w.write(t, stream, payload).expect("write");
    }
    w.finish().expect("finish");
    let mut log = LogReader::open(&path).expect("opens");
    let mut kinds = Vec::new();
    while let Some(r) = log.next_record() {
        let r = r.expect("well formed");
        let sample = r.sample().unwrap_or_else(|e| panic!("line {}: {e}", r.line));
        kinds.push(match sample {
            Sample::Event(e) => {
                assert_eq!(e.kind, "still");
                "event"
            }
            Sample::Gyro(g) => {
                // The log stores deg/s; samples carry rad/s.
                assert!((g.rate_rps.y - (-0.2f64).to_radians()).abs() < 1e-15);
                "gyro"
            }
            Sample::Accel(_) => "accel",
            Sample::Mag(_) => "mag",
            Sample::Tcm2(c) => {
                assert!(c.usable);
                "tcm2"
            }
            Sample::Nmea(_, fix) => {
                let fix = fix.expect("a GGA with a DGPS fix");
                assert!((fix.position.lat_deg() - 32.648_58).abs() < 1e-9);
                "nmea"
            }
            Sample::Truth(t) => {
                assert!(t.position.is_some());
                "truth"
            }
            Sample::Unknown { .. } => "unknown",
        });
    }
    assert_eq!(kinds, ["event", "gyro", "accel", "mag", "tcm2", "nmea", "truth", "unknown"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_log_cut_off_mid_line_reads_up_to_its_last_whole_line() {
    let dir = temp("cut");
    // Plain: cut inside the last record's number.
    let path = dir.join("cut.log");
    let mut w = LogWriter::create(&path, &[]).expect("create");
    for i in 0..100 {
        w.write(f64::from(i) * 0.001, "gyro", "0.1234 0.5 -0.25").expect("write");
    }
    w.finish().expect("finish");
    let len = std::fs::metadata(&path).expect("exists").len();
    let file = std::fs::OpenOptions::new().write(true).open(&path).expect("open");
    file.set_len(len - 6).expect("truncate");
    let (records, errors, truncated) = read_all(&path);
    assert_eq!(records.len(), 99, "the cut record is dropped, not misread as 0.12");
    assert!(errors.is_empty() && truncated);

    // Gzip: the recorder was killed after a flush, before the trailer; then the file
    // lost its last bytes as well.
    let path = dir.join("cut.log.gz");
    let mut w = LogWriter::create(&path, &[]).expect("create");
    for i in 0..5000 {
        w.write(f64::from(i) * 0.001, "gyro", "0.1234 0.5 -0.25").expect("write");
    }
    w.flush().expect("flush");
    std::mem::forget(w); // no trailer, as after a crash
    let bytes = std::fs::read(&path).expect("read");
    for cut in [0, 7, 300] {
        std::fs::write(&path, &bytes[..bytes.len() - cut]).expect("write");
        let (records, errors, truncated) = read_all(&path);
        assert!(errors.is_empty(), "{errors:?}");
        assert!(truncated);
        assert!(
            records.len() > 4000 - cut * 10 && records.len() <= 5000,
            "{cut}: {}",
            records.len()
        );
        assert!(records.windows(2).all(|w| w[1].0 == w[0].0 + 1), "consecutive lines");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_lines_are_named_and_reading_goes_on() {
    let dir = temp("bad");
    let path = dir.join("bad.log");
    let mut f = std::fs::File::create(&path).expect("create");
    f.write_all(b"#sightline-log 1\n# site: x\n0.1 gyro 1 2 3\nabc gyro 1 2 3\n0.05 gyro 1 2 3\n0.2\n\xff\xfe bytes\n0.3 gyro 1 2\n0.4 gyro 1 2 nan\n0.5 event moving\n")
        .expect("write");
    drop(f);
    let mut log = LogReader::open(&path).expect("opens");
    let mut good = Vec::new();
    let mut errors = Vec::new();
    while let Some(r) = log.next_record() {
        match r {
            Ok(r) => match r.sample() {
                Ok(_) => good.push(r.line),
                Err(e) => errors.push(format!("{}: {e}", r.line)),
            },
            Err(e) => errors.push(e.to_string()),
        }
    }
    assert_eq!(good, [3, 10]);
    let p = path.display();
    assert_eq!(
        errors,
        [
            format!("{p}:4: time \"abc\" is not a number of seconds"),
            format!("{p}:5: time 0.05 s goes back from 0.1 s (times must not decrease)"),
            format!("{p}:6: expected `<t> <stream> <payload>`, found \"0.2\""),
            format!("{p}:7: not UTF-8 text: invalid utf-8 sequence of 1 bytes from index 0"),
            "8: expected 3 numbers, found 2".to_owned(),
            "9: value 3 \"nan\" is not a finite number".to_owned(),
        ]
    );
    std::fs::write(&path, "time,stream\n").expect("write");
    assert!(matches!(LogReader::open(&path), Err(LogError::NotALog { .. })));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_broad_logs_read_whole_with_every_payload_decoded() {
    let Some(dir) =
        support::shared_data("the_broad_logs_read_whole_with_every_payload_decoded", "broad")
    else {
        return;
    };
    // One trial of each kind keeps the test short in debug builds.
    for name in [
        "02_undisturbed_slow_rotation_B.tcm2.log.gz",
        "29_disturbed_stationary_magnet_B.imu.log.gz",
    ] {
        let path = dir.join(name);
        let mut log = LogReader::open(&path).expect("opens");
        assert!(log.meta("source").is_some_and(|s| s.contains("BROAD")));
        let mut counts = std::collections::BTreeMap::new();
        while let Some(r) = log.next_record() {
            let r = r.unwrap_or_else(|e| panic!("{e}"));
            r.sample().unwrap_or_else(|e| panic!("{name}:{}: {e}", r.line));
            *counts.entry(r.stream.to_owned()).or_insert(0u64) += 1;
        }
        assert!(!log.truncated);
        // BROAD records at 285.714 Hz (its README): a gyro line per sample.
        assert!(counts["gyro"] > 10_000, "{name}: {counts:?}");
        eprintln!("{name}: {counts:?}");
    }
}

/// A line longer than any record (3 MB, no newline until its end), plain and gzipped:
/// named as too long and passed over, the records on either side read; the reader holds
/// at most its limit of it (a 1 GB line gzipped to 1 MB was held whole, and searched
/// again at every block: 50 s).
#[test]
fn a_line_longer_than_any_record_is_named_and_passed_over() {
    use sightline_sensors::log::MAX_LINE_BYTES;
    let dir = temp("long");
    let long = "A".repeat(3 * MAX_LINE_BYTES);
    for name in ["long.log", "long.log.gz"] {
        let path = dir.join(name);
        let mut w = LogWriter::create(&path, &[]).expect("create");
        w.write(0.1, "gyro", "1 2 3").expect("write");
        w.write(0.15, "junk", &long).expect("write");
        w.write(0.2, "gyro", "4 5 6").expect("write");
        w.finish().expect("finish");
        let (records, errors, truncated) = read_all(&path);
        let got: Vec<(f64, &str)> = records.iter().map(|r| (r.1, r.3.as_str())).collect();
        assert_eq!(got, [(0.1, "1 2 3"), (0.2, "4 5 6")], "{name}");
        assert_eq!(errors.len(), 1, "{errors:?}");
        let line = records[0].0 + 1;
        assert!(
            errors[0].contains(&format!(":{line}: a line of more than 1048576 bytes")),
            "{errors:?}"
        );
        assert!(!truncated);
    }
    // Just past the limit, its newline in the same block: too long all the same; a long
    // line in the header is reported by the first record, the header read on past it.
    let path = dir.join("header.log");
    let just = "A".repeat(MAX_LINE_BYTES + 1000);
    std::fs::write(
        &path,
        format!(
            "#sightline-log 1\n# {just}\n# site: x\n0.1 gyro 1 2 3\n0.2 x {just}\n0.3 gyro 1 2 3\n"
        ),
    )
    .expect("write");
    assert_eq!(LogReader::open(&path).expect("opens").meta("site"), Some("x"));
    let (records, errors, _) = read_all(&path);
    let lines: Vec<u64> = records.iter().map(|r| r.0).collect();
    assert_eq!(lines, [4, 6]);
    assert_eq!(errors.len(), 2, "{errors:?}");
    assert!(
        errors[0].contains(":2: a line of more than") && errors[1].contains(":5: a line"),
        "{errors:?}"
    );
    // Cut off inside such a line: the log was cut, what came before it read.
    let path = dir.join("cut.log");
    let text = std::fs::read(dir.join("long.log")).expect("read");
    std::fs::write(&path, &text[..text.len() - 100]).expect("write");
    let (records, errors, truncated) = read_all(&path);
    assert_eq!((records.len(), errors.len(), truncated), (1, 0, true), "{errors:?}");
    std::fs::remove_dir_all(&dir).ok();
}
