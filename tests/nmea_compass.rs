//! NMEA compasses in the tracker and in `calibrate` (issue 14): a simulated rig's TCM2
//! words rewritten as True North's `$PTNTHPR` (heading, pitch, roll), as a heading-only
//! `$HCHDM` (magnetic), and as `$GPHDT` (true, a GNSS compass: taken here from the rig's
//! truth 92 ms back, the simulated compass' latency) — then run as a user runs them.

use std::path::{Path, PathBuf};
use std::process::Command;

fn sightline() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sightline"))
}

fn temp_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("sightline-nmea-compass-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn ok(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// `$body*hh`.
fn sentence(body: &str) -> String {
    let x = body.bytes().fold(0u8, |x, b| x ^ b);
    format!("${body}*{x:02X}")
}

/// A TCM2 word's heading, pitch and roll as printed (`$C121.3P0.2R-0.3T21.5*0E`); `None`
/// for a word with an error code.
fn tcm2_fields(word: &str) -> Option<(String, String, String)> {
    let body = word.strip_prefix("$C")?.split('*').next()?;
    if body.contains('E') {
        return None;
    }
    let (h, rest) = body.split_once('P')?;
    let (p, rest) = rest.split_once('R')?;
    let r = rest.split(|c: char| c.is_ascii_alphabetic()).next()?;
    Some((h.to_owned(), p.to_owned(), r.to_owned()))
}

/// The truth's yaw (heading of the line of sight), degrees, at `t_s` (nearest record).
fn truth_heading(truth: &[(f64, f64)], t_s: f64) -> f64 {
    let k = truth.partition_point(|(t, _)| *t < t_s).min(truth.len() - 1);
    truth[k].1
}

/// `log` with every TCM2 word replaced by `make(time, word fields, truth heading)`
/// (words with an error code dropped).
fn rewrite(log: &Path, out: &Path, make: impl Fn(&(String, String, String), f64) -> String) {
    let text = std::fs::read_to_string(log).expect("log");
    let truth: Vec<(f64, f64)> = text
        .lines()
        .filter_map(|l| {
            let mut f = l.split_whitespace();
            let t: f64 = f.next()?.parse().ok()?;
            (f.next()? == "truth").then_some(())?;
            let q: Vec<f64> = f.take(4).map(|v| v.parse().expect("q")).collect();
            let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
            let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
            Some((t, yaw.to_degrees().rem_euclid(360.0)))
        })
        .collect();
    let mut lines = Vec::new();
    for l in text.lines() {
        let parts: Vec<&str> = l.splitn(3, ' ').collect();
        if let [t, "tcm2", word] = parts.as_slice() {
            if let Some(fields) = tcm2_fields(word) {
                let t_s: f64 = t.parse().expect("time");
                let heading = truth_heading(&truth, t_s - 0.092);
                lines.push(format!("{t} nmea {}", make(&fields, heading)));
            }
        } else {
            lines.push(l.to_owned());
        }
    }
    std::fs::write(out, lines.join("\n") + "\n").expect("write");
}

/// The registration of `mode` (and `filter`) from `sightline eval --json`: typical, peak.
fn registration(j: &serde_json::Value, mode: &str, filter: &str) -> (f64, f64) {
    let run = j["runs"]
        .as_array()
        .expect("runs")
        .iter()
        .find(|r| r["mode"] == mode && (mode != "stabilized" || r["filter"] == filter))
        .expect("the run");
    let r = &run["registration"];
    (r["typical_deg"].as_f64().expect("typical"), r["peak_deg"].as_f64().expect("peak"))
}

fn eval(log: &Path, profile: &Path) -> serde_json::Value {
    let out = ok(sightline().arg("eval").arg(log).arg("--calibration").arg(profile).arg("--json"));
    serde_json::from_slice(&out.stdout).expect("json")
}

#[test]
fn nmea_compasses_track_as_the_tcm2_does() {
    let dir = temp_dir("track");
    let (log, profile) = (dir.join("tcm2.log"), dir.join("ideal.toml"));
    ok(sightline()
        .args(["simulate", "--scenario", "session", "--seed", "4", "--duration-s", "30", "--out"])
        .arg(&log)
        .arg("--ideal-profile")
        .arg(&profile));
    let tcm2 = eval(&log, &profile);

    // $PTNTHPR: the same angles as the words (both to 0.1°), so the same estimate.
    let hpr = dir.join("hpr.log");
    rewrite(&log, &hpr, |(h, p, r), _| sentence(&format!("PTNTHPR,{h},N,{p},N,{r},N")));
    let hpr = eval(&hpr, &profile);
    for (mode, filter) in
        [("raw", ""), ("calibrated", ""), ("stabilized", "paper"), ("stabilized", "robust")]
    {
        let (a, b) = (registration(&tcm2, mode, filter), registration(&hpr, mode, filter));
        assert!(
            (a.0 - b.0).abs() < 1e-3 && (a.1 - b.1).abs() < 1e-3,
            "{mode} {filter}: {a:?} {b:?}"
        );
    }

    // $HCHDM: the heading alone, magnetic and distorted (the map and declination apply);
    // the tilt is the gyros'. Issue 6's goals still hold (measured: robust 0.17° / 0.36°).
    let hdm = dir.join("hdm.log");
    rewrite(&log, &hdm, |(h, _, _), _| sentence(&format!("HCHDM,{h},M")));
    let hdm = eval(&hdm, &profile);
    for filter in ["paper", "robust"] {
        let (typical, peak) = registration(&hdm, "stabilized", filter);
        assert!(typical <= 0.3 && peak <= 1.0, "HDM, {filter}: {typical} / {peak}");
    }
    let (cal_hdm, cal_tcm2) =
        (registration(&hdm, "calibrated", ""), registration(&tcm2, "calibrated", ""));
    assert!((cal_hdm.0 - cal_tcm2.0).abs() < 0.1, "calibrated: {cal_hdm:?} {cal_tcm2:?}");

    // $GPHDT: true already. Were the profile's 11.5° declination or its map applied, the
    // raw mode would be off by about that much; it is only the compass' 92 ms late.
    let hdt = dir.join("hdt.log");
    rewrite(&log, &hdt, |_, truth| sentence(&format!("GPHDT,{truth:.1},T")));
    let hdt = eval(&hdt, &profile);
    let (raw_typical, _) = registration(&hdt, "raw", "");
    assert!(raw_typical < 1.0, "HDT raw typical {raw_typical}");
    for filter in ["paper", "robust"] {
        let (typical, peak) = registration(&hdt, "stabilized", filter);
        assert!(typical <= 0.3 && peak <= 1.0, "HDT, {filter}: {typical} / {peak}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_heading_only_compass_calibrates() {
    let dir = temp_dir("calibrate");
    let (log, ideal) = (dir.join("c.log"), dir.join("ideal.toml"));
    ok(sightline()
        .args(["simulate", "--scenario", "calibration", "--seed", "4", "--out"])
        .arg(&log)
        .arg("--ideal-profile")
        .arg(&ideal));
    let hdm = dir.join("hdm.log");
    rewrite(&log, &hdm, |(h, _, _), _| sentence(&format!("HCHDM,{h},M")));
    let out = ok(sightline()
        .arg("calibrate")
        .arg(&hdm)
        .arg("--out")
        .arg(dir.join("p.toml"))
        .arg("--json"));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    // Every turntable step and sighting used; the latency the simulated 92 ms (as the
    // TCM2 words give it, ±3 ms as tests/sweep.rs allows).
    assert_eq!(j["turntable_steps_used"], j["turntable_steps"], "{j}");
    assert!(j["turntable_steps"].as_u64().expect("steps") >= 36, "{j}");
    assert_eq!(j["sightings_used"], j["sightings"], "{j}");
    let latency = j["latency_ms"].as_f64().expect("latency");
    assert!((latency - 92.0).abs() < 3.0, "latency {latency} ms");

    // The events in a log of their own (as a `.tlog` has none): `--truth` merges them in,
    // and the calibration is the same.
    let text = std::fs::read_to_string(&hdm).expect("log");
    let (mut sensors, mut events) = (Vec::new(), vec!["#sightline-log 1".to_owned()]);
    for l in text.lines() {
        if l.contains(" event ") || l.contains(" truth ") {
            events.push(l.to_owned());
        } else {
            sensors.push(l.to_owned());
        }
    }
    let (sensors_log, events_log) = (dir.join("sensors.log"), dir.join("events.log"));
    std::fs::write(&sensors_log, sensors.join("\n") + "\n").expect("write");
    std::fs::write(&events_log, events.join("\n") + "\n").expect("write");
    let out = ok(sightline()
        .arg("calibrate")
        .arg(&sensors_log)
        .arg("--truth")
        .arg(&events_log)
        .arg("--out")
        .arg(dir.join("q.toml"))
        .arg("--json"));
    let k: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    for key in ["turntable_steps_used", "sightings_used", "latency_ms", "still_s"] {
        assert_eq!(k[key], j[key], "{key}: {k} against {j}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A GNSS compass (HDT) alone: `calibrate` measures its latency (here the truth 92 ms
/// back, as the rewrite makes it) and fits no map or declination to it.
#[test]
fn a_gnss_compass_is_calibrated_for_its_latency_alone() {
    let dir = temp_dir("hdt-calibrate");
    let log = dir.join("c.log");
    ok(sightline()
        .args(["simulate", "--scenario", "calibration", "--seed", "4", "--out"])
        .arg(&log));
    let hdt = dir.join("hdt.log");
    rewrite(&log, &hdt, |_, truth| sentence(&format!("GPHDT,{truth:.1},T")));
    let out = ok(sightline()
        .arg("calibrate")
        .arg(&hdt)
        .arg("--out")
        .arg(dir.join("p.toml"))
        .arg("--json"));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let latency = j["latency_ms"].as_f64().expect("latency");
    assert!((latency - 92.0).abs() < 3.0, "latency {latency} ms: {j}");
    assert!(j["map"].is_null(), "no map for a true heading: {j}");
    let notes = j["notes"].to_string();
    assert!(notes.contains("true headings (HDT"), "{notes}");
    let _ = std::fs::remove_dir_all(&dir);
}
