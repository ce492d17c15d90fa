//! Calibration on the simulated rig, whose truth is known: latency, the compass map and
//! the gyro bias against the rig's own values over seeds and latencies, and the bad
//! inputs the issue lists, each saying what could not be calibrated and why.

use std::path::{Path, PathBuf};
use std::process::Command;

use sightline_calib::{Collected, Options, Report, calibrate};
use sightline_core::landmarks::{self, LandmarkSet};
use sightline_core::profile::Profile;
use sightline_sim::{Rig, RigParams, Scenario, simulate};
use sightline_tracker::Mode;
use sightline_tracker::replay::ReplayOptions;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn site() -> LandmarkSet {
    landmarks::bundled_site("hrl-254").expect("bundled").expect("loads")
}

/// Simulate the calibration scenario; the log and the rig's ideal profile.
fn calibration_log(seed: u64, latency_s: f64) -> (PathBuf, Profile) {
    let params = RigParams { compass_latency_s: latency_s, ..RigParams::default() };
    calibration_log_of(&format!("cal-{seed}-{latency_s}.log"), seed, &params)
}

/// The same for the rig `params`, written to `name`.
fn calibration_log_of(name: &str, seed: u64, params: &RigParams) -> (PathBuf, Profile) {
    let path = temp(name);
    simulate(
        Scenario::Calibration,
        &site(),
        params,
        seed,
        None,
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let ideal = Rig::new(Scenario::Calibration, &site(), params, seed, None).ideal_profile();
    (path, ideal)
}

fn run(path: &Path, site: Option<&LandmarkSet>) -> (Profile, Report) {
    let c = Collected::from_log(path, &mut |e: &sightline_sensors::log::LogError| panic!("{e}"))
        .expect("reads");
    calibrate(&c, site, &Options::default())
}

/// The true heading the profile gives for magnetic compass heading `m` (degrees).
fn corrected_deg(p: &Profile, m_deg: f64) -> f64 {
    let d = p.declination.as_ref().map_or(0.0, |d| d.deg);
    let h = (m_deg + d).to_radians();
    (h + p.compass_map.correction_rad(h)).to_degrees()
}

/// RMS over all headings (every 1°) of the difference between two profiles' corrected
/// headings: the heading error a still rig keeps after calibration.
fn heading_rms_deg(a: &Profile, b: &Profile) -> f64 {
    heading_rms_where(a, b, |_| true)
}

/// The same over the magnetic headings `keep` accepts.
fn heading_rms_where(a: &Profile, b: &Profile, keep: impl Fn(f64) -> bool) -> f64 {
    let errors: Vec<f64> = (0..360)
        .map(f64::from)
        .filter(|m| keep(*m))
        .map(|m| (corrected_deg(a, m) - corrected_deg(b, m) + 180.0).rem_euclid(360.0) - 180.0)
        .collect();
    (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
}

#[test]
fn latency_map_and_bias_match_the_rig_over_seeds_and_latencies() {
    // Issue 5's goals: latency within ±3 ms, heading 0.5° RMS or less over all
    // headings, gyro bias within 0.01°/s, for latencies from 60 to 130 ms.
    for (seed, latency_s) in [(1, 0.060), (2, 0.092), (3, 0.130), (4, 0.075), (5, 0.110)] {
        let (log, ideal) = calibration_log(seed, latency_s);
        let (profile, report) = run(&log, Some(&site()));
        let latency_ms = profile.latency.compass_ms;
        let heading = heading_rms_deg(&profile, &ideal);
        let bias_err = (0..3)
            .map(|k| (profile.gyro.bias_dps[k] - ideal.gyro.bias_dps[k]).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "seed {seed}, latency {:.0} ms: found {latency_ms:.2} ms, heading {heading:.3}° RMS, bias off by {bias_err:.4}°/s",
            latency_s * 1000.0
        );
        assert!((latency_ms - latency_s * 1000.0).abs() <= 3.0, "{report}");
        assert!(heading <= 0.5, "heading {heading}° RMS\n{report}");
        assert!(bias_err <= 0.01, "bias off by {bias_err}°/s\n{report}");
        assert!(report.latency.as_ref().is_some_and(|l| l.sigma_s < 0.003));
        let map = report.map.as_ref().expect("a map");
        assert_eq!(map.turntable_steps, 72);
        assert!(map.sightings.iter().all(|s| s.residual_after_rad.to_degrees().abs() < 0.5));
    }
}

#[test]
fn sightings_alone_and_a_sweep_with_one_sighting_still_make_a_map() {
    let (log, ideal) = calibration_log(6, 0.092);
    let c = Collected::from_log(&log, &mut |e: &sightline_sensors::log::LogError| panic!("{e}"))
        .expect("reads");
    // Without the turntable's readings: the gyros' integrated heading over the same
    // turns makes the map (natural motion), the sightings its constant.
    let mut no_table = c.clone();
    no_table.turntable.clear();
    let (p, r) = calibrate(&no_table, Some(&site()), &Options::default());
    let map = r.map.as_ref().expect("map");
    assert!(map.source.contains("natural motion"), "{}", map.source);
    // (Not yet as good as the turntable's readings, which reach under 0.1°: 0.6° here.)
    let motion = heading_rms_deg(&p, &ideal);
    eprintln!("natural motion and the landmark sightings: {motion:.2}° RMS from the ideal map");
    assert!(motion < 1.0, "natural motion and the sightings: {motion:.2}° RMS");
    // Sightings alone: also no word between 300° and 60° (measured, true), where the
    // site has no landmark, so that the rig did not turn through all headings.
    let decl_rad = p.declination.as_ref().map_or(0.0, |d| d.deg).to_radians();
    no_table.words.retain(|w| {
        let h = (w.heading_rad + decl_rad).to_degrees().rem_euclid(360.0);
        (60.0..300.0).contains(&h)
    });
    let (p, r) = calibrate(&no_table, Some(&site()), &Options::default());
    let map = r.map.as_ref().expect("map");
    assert!(map.source.contains("sightings alone"), "{}", map.source);
    assert!(r.notes.iter().any(|n| n.contains("did not turn through all headings")), "{r}");
    // The site's landmarks lie between about 30° and 300° (true): within 20° of a
    // sighting the fit is good; across the gap it can only guess.
    let near: Vec<f64> = map.sightings.iter().map(|s| s.measured_rad.to_degrees()).collect();
    let decl = p.declination.as_ref().map_or(0.0, |d| d.deg);
    let covered = |m: f64| {
        near.iter().any(|h| ((m + decl - h + 180.0).rem_euclid(360.0) - 180.0).abs() < 20.0)
    };
    let alone = heading_rms_where(&p, &ideal, covered);
    let everywhere = heading_rms_deg(&p, &ideal);
    eprintln!("sightings alone: {alone:.2}° RMS near them, {everywhere:.2}° over all headings");
    assert!(alone < 1.0, "sightings alone: {alone}° RMS near them");
    // One sighting and the sweep: the sweep's shape, the sighting's constant.
    let mut one = c.clone();
    one.sightings.truncate(1);
    let (p, _) = calibrate(&one, Some(&site()), &Options::default());
    let single = heading_rms_deg(&p, &ideal);
    assert!(single < 0.5, "sweep + one sighting: {single}° RMS");
    // The sweep alone has no absolute reference: said so.
    let mut none = c;
    none.sightings.clear();
    let (_, r) = calibrate(&none, Some(&site()), &Options::default());
    assert!(r.notes.iter().any(|n| n.contains("no sightings")), "{r}");
}

#[test]
fn calibration_lowers_the_errors_of_replay() {
    // The same seed is the same rig: calibrate from its calibration log, replay its
    // session log.
    let (cal, _) = calibration_log(7, 0.092);
    let (profile, _) = run(&cal, Some(&site()));
    let session = temp("session-7.log");
    simulate(
        Scenario::Session,
        &site(),
        &RigParams::default(),
        7,
        Some(40.0),
        &session,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let with = |p: Profile, mode| {
        let config = sightline_tracker::TrackerConfig {
            filter: sightline_tracker::FilterKind::Paper,
            profile: p,
            ..Default::default()
        };
        sightline_tracker::replay::replay(
            &session,
            config,
            mode,
            &ReplayOptions::default(),
            None,
            &mut |e: &sightline_sensors::log::LogError| panic!("{e}"),
        )
        .expect("replays")
        .broad
        .expect("truth")
        .total_deg
    };
    for mode in [Mode::Calibrated, Mode::Stabilized] {
        let before = with(Profile::uncalibrated(), mode);
        let after = with(profile.clone(), mode);
        eprintln!("{mode:?}: {before:.2}° uncalibrated, {after:.2}° calibrated");
        assert!(after < 0.6 * before, "{mode:?}: {before}° → {after}°");
    }
}

fn write_log(name: &str, lines: &[String]) -> PathBuf {
    let path = temp(name);
    let mut text = String::from("#sightline-log 1\n");
    for l in lines {
        text.push_str(l);
        text.push('\n');
    }
    std::fs::write(&path, text).expect("write");
    path
}

/// The calibration log's lines, filtered.
fn filtered(keep: impl Fn(&str) -> bool) -> Vec<String> {
    let (log, _) = calibration_log(8, 0.092);
    std::fs::read_to_string(log)
        .expect("log")
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with('#') && keep(l))
        .map(str::to_owned)
        .collect()
}

#[test]
fn bad_calibration_input_says_what_could_not_be_calibrated() {
    // No still period, no GPS: bias and declination are refused with their reasons,
    // the rest (latency, the map) is still calibrated and saved.
    let lines = filtered(|l| {
        !l.contains(" event still") && !l.contains(" event moving") && !l.contains(" nmea ")
    });
    let log = write_log("no-still-no-gps.log", &lines);
    let (p, r) = run(&log, Some(&site()));
    let text = r.to_string();
    assert!(text.contains("gyro bias not calibrated: the log has no `still`"), "{text}");
    // Without GPS the declination is WMM's at the landmark file's standpoint (DESIGN.md's
    // map is "after declination", whichever way the profile was made).
    assert!(text.contains("WMM at the landmark file's standpoint"), "{text}");
    assert!(p.declination.is_some() && p.gyro.bias_dps.iter().all(|b| b.abs() < 1e-12));
    assert!(r.latency.is_some() && r.map.is_some(), "{text}");
    // A sighting of an unknown landmark, and a sweep with a gap (steps 100°–160° gone).
    let lines = filtered(|l| {
        let gone = (100..=160).step_by(5).any(|d| l.ends_with(&format!(" event turntable {d}.0")));
        !gone
    });
    let mut lines = lines;
    let k = lines.iter().position(|l| l.contains(" event sighting ")).expect("a sighting");
    let t: String = lines[k].split_whitespace().next().expect("time").to_owned();
    lines.insert(k, format!("{t} event sighting no-such-tower"));
    let log = write_log("gap-unknown.log", &lines);
    let (_, r) = run(&log, Some(&site()));
    let text = r.to_string();
    assert!(text.contains("sighting of \"no-such-tower\""), "{text}");
    assert!(text.contains("no such landmark"), "{text}");
    assert!(text.contains("the turntable sweep has a gap"), "{text}");
    // Only a still rig: no motion for the latency.
    let still: Vec<String> =
        filtered(|_| true).into_iter().take_while(|l| !l.contains(" event moving")).collect();
    let log = write_log("still-only.log", &still);
    let (p, r) = run(&log, None);
    let text = r.to_string();
    assert!(text.contains("compass latency not calibrated"), "{text}");
    assert!(
        text.contains("too little heading motion") || text.contains("usable compass words"),
        "{text}"
    );
    assert!(r.bias.is_some(), "the still period still gives the bias");
    assert!((p.latency.compass_ms - 92.0).abs() < 1e-9, "the default latency stays");
}

#[test]
fn the_command_writes_profile_report_and_curve() {
    let (log, _) = calibration_log(9, 0.092);
    let out = temp("cli-profile.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_sightline"))
        .arg("calibrate")
        .arg(&log)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "gyro bias:",
        "gyro scale check",
        "declination:",
        "compass latency:",
        "compass map:",
        "sighting ",
    ] {
        assert!(report.contains(needle), "{needle:?} missing:\n{report}");
    }
    let profile = Profile::load(&out).expect("reads back");
    assert!((profile.latency.compass_ms - 92.0).abs() < 3.0);
    assert_eq!(profile.compass_map.correction_deg.len(), 72);
    let mut csv = out.clone().into_os_string();
    csv.push(".latency.csv");
    let csv = std::fs::read_to_string(PathBuf::from(csv)).expect("curve csv");
    assert!(csv.starts_with("shift_ms,mean_sq_diff_deg2\n"));
    assert_eq!(csv.lines().count(), 302);
    let mut png = out.into_os_string();
    png.push(".latency.png");
    let bytes = std::fs::read(PathBuf::from(png)).expect("curve png");
    assert_eq!(&bytes[1..4], b"PNG");
}

/// Simulate the calibration scenario with rig parameters `params` (overrides by name).
fn calibration_log_with(name: &str, seed: u64, params: &[&str]) -> PathBuf {
    let params: Vec<String> = params.iter().map(|p| (*p).to_owned()).collect();
    let params = RigParams::default().with_overrides(&params).expect("known names");
    let path = temp(name);
    simulate(
        Scenario::Calibration,
        &site(),
        &params,
        seed,
        None,
        &path,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    path
}

#[test]
fn turntable_rests_survive_a_noisy_biased_gyro_and_a_step_cut_short_is_named() {
    // Issue 13: rests of 1 s after a turntable event are used with gyro noise up to
    // 0.1 °/s/√Hz (3 °/s per sample at 1 kHz) and bias up to 0.5 °/s. The rig rests
    // 1.5 s after each of its 72 events.
    let log = calibration_log_with(
        "noisy-gyro.log",
        11,
        &["gyro_noise_density_dps_rthz=0.1", "gyro_bias_dps=[0.5,-0.5,0.5]"],
    );
    let (_, r) = run(&log, Some(&site()));
    let map = r.map.as_ref().expect("a map");
    assert!(
        map.turntable_steps >= 69,
        "{} of 72 steps used (95 % asked)\n{r}",
        map.turntable_steps
    );
    let noise = r.rest_noise.expect("measured in the still period");
    let density = noise.density_rps_rthz().to_degrees();
    assert!((0.08..0.12).contains(&density), "the still period's noise density {density} °/s/√Hz");
    // One step whose event comes 1.45 s into its rest, 50 ms before the table turns on:
    // left out, by line and reason.
    let text = std::fs::read_to_string(&log).expect("log");
    let mut lines: Vec<(f64, String)> = text
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            (l.split_whitespace().next().and_then(|t| t.parse().ok()).unwrap_or(0.0), l.to_owned())
        })
        .collect();
    let k = lines.iter().position(|(_, l)| l.ends_with(" event turntable 90.0")).expect("step");
    let late = lines[k].0 + 1.45;
    lines[k] = (late, format!("{late:.6} event turntable 90.0"));
    lines.sort_by(|a, b| a.0.total_cmp(&b.0));
    let log =
        write_log("step-cut-short.log", &lines.into_iter().map(|(_, l)| l).collect::<Vec<_>>());
    let (_, r) = run(&log, Some(&site()));
    let text = r.to_string();
    assert!(text.contains("1 of 72 turntable steps left out: line"), "{text}");
    assert!(text.contains("(90°): "), "{text}");
    assert!(text.contains("moved") || text.contains("usable compass words"), "{text}");
}

#[test]
fn a_profile_is_the_same_with_or_without_gps() {
    // Issue 13's bug: without GPS, calibrate wrote no declination and folded it into
    // the map, and the tracker then added WMM's again at the first fix. Now both give
    // the declination and a map after it.
    let with = calibration_log_with("with-gps.log", 12, &[]);
    let lines: Vec<String> = std::fs::read_to_string(&with)
        .expect("log")
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with('#') && !l.contains(" nmea "))
        .map(str::to_owned)
        .collect();
    let without = write_log("without-gps.log", &lines);
    let (a, _) = run(&with, Some(&site()));
    let (b, rb) = run(&without, Some(&site()));
    let da = a.declination.as_ref().expect("with GPS").deg;
    let db = b.declination.as_ref().expect("without GPS").deg;
    // The standpoint is within metres of the fixes: WMM's values agree to 0.01°.
    assert!((da - db).abs() < 0.01, "{da} vs {db}\n{rb}");
    let rms = heading_rms_deg(&a, &b);
    assert!(rms < 0.05, "the corrected headings differ by {rms:.3}° RMS");
}

#[test]
fn a_gyro_noise_spike_is_found_at_rest_and_notched() {
    // The paper's GyroChips had a noise spike near 322 Hz (section 4.2). A rig with a
    // 3 °/s one: calibration finds it in the still period and writes the notch, and the
    // tracker's rate (what it predicts the display with) loses it.
    let log = calibration_log_with("spike.log", 13, &["gyro_spike_hz=322", "gyro_spike_dps=3"]);
    let (with_notch, r) = run(&log, Some(&site()));
    let line = r.gyro_line.expect("a spectrum");
    assert!(line.is_spike() && (line.hz - 322.0).abs() < 1.0, "{line:?}");
    assert!(with_notch.gyro.notch_hz.is_some_and(|f| (f - 322.0).abs() < 1.0));
    let clean = calibration_log_with("no-spike.log", 13, &[]);
    let (_, r) = run(&clean, Some(&site()));
    assert!(!r.gyro_line.expect("a spectrum").is_spike(), "white noise has no spike");
    let mut without = with_notch.clone();
    without.gyro.notch_hz = None;
    let rate_rms = |profile: &Profile| {
        let config =
            sightline_tracker::TrackerConfig { profile: profile.clone(), ..Default::default() };
        let mut tracker = sightline_tracker::Tracker::new(config);
        let mut log = sightline_sensors::log::LogReader::open(&log).expect("opens");
        let mut rates = Vec::new();
        while let Some(rec) = log.next_record() {
            let rec = rec.expect("well formed");
            let sample = rec.sample().expect("decodes");
            if tracker.push(rec.t_s, &sample) && (2.0..9.0).contains(&rec.t_s) {
                rates.push(tracker.estimate().rate_rps * (180.0 / std::f64::consts::PI));
            }
        }
        let mean = rates.iter().fold(glam::DVec3::ZERO, |a, r| a + *r) / rates.len() as f64;
        (rates.iter().map(|r| (*r - mean).length_squared()).sum::<f64>() / rates.len() as f64)
            .sqrt()
    };
    let (a, b) = (rate_rms(&without), rate_rms(&with_notch));
    // The spike is 3 °/s in amplitude on each axis (3.7 °/s RMS of the three together);
    // the rest is the rig's 0.05 °/s of noise.
    assert!(a > 3.0 && b < 0.5, "rate RMS at rest: {a:.2} °/s without the notch, {b:.2} with it");
}

/// Logs an audit found crashing or hanging `calibrate` (crafted, run through the binary):
/// each now finishes with a report (or a clear error), never a panic.
#[test]
fn logs_with_too_short_a_still_one_gyro_sample_or_a_still_that_never_ends_calibrate() {
    let gyro = |t0: f64, n: u32| -> Vec<String> {
        (0..n).map(|k| format!("{:.3} gyro 0.01 -0.02 0.03", t0 + f64::from(k) * 0.001)).collect()
    };
    // A still period of 0.2 s: shorter than its 0.5 s trims at both ends (a slice that
    // started after it ended).
    let mut short = vec!["0.000 event still".to_owned()];
    short.extend(gyro(0.0, 200));
    short.push("0.200 event moving".to_owned());
    short.extend(gyro(0.2, 2000));
    // One gyro sample, and turntable events at its moment (an interpolation clamped to
    // [1, 0]).
    let one = ["5.0 gyro 0 0 0", "5.0 event turntable 0.0", "5.0 event turntable 5.0"]
        .map(str::to_owned)
        .to_vec();
    // A still period that ends at 1e300 s (windows stepped 0.1 s at a time to there).
    let mut endless = vec!["0.000 event still".to_owned()];
    endless.extend(gyro(0.0, 3000));
    endless.push("1e300 event moving".to_owned());
    for (name, lines) in [("short-still", short), ("one-gyro", one), ("endless-still", endless)] {
        let log = write_log(&format!("{name}.log"), &lines);
        let out = Command::new("timeout")
            .arg("60")
            .arg(env!("CARGO_BIN_EXE_sightline"))
            .arg("calibrate")
            .arg(&log)
            .arg("--out")
            .arg(temp(&format!("{name}.toml")))
            .output()
            .expect("runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
        assert!(matches!(out.status.code(), Some(0 | 1)), "{name}: {:?} {stderr}", out.status);
    }
}

/// A log whose turntable readings are all 0° (a stuck encoder) fits a compass map past
/// ±180°, which no reader of profiles takes: `calibrate` says so, naming the value, and
/// writes nothing (it wrote the file, and every later command refused it).
#[test]
fn a_profile_out_of_range_is_refused_not_written() {
    let lines: Vec<String> = filtered(|_| true)
        .into_iter()
        .map(|l| match l.split_once(" event turntable ") {
            Some((t, _)) => format!("{t} event turntable 0.0"),
            None => l,
        })
        .collect();
    let log = write_log("stuck-turntable.log", &lines);
    let out = temp("stuck-turntable.toml");
    let e = sightline_calib::calibrate_log(
        (&log, None),
        &site(),
        &Options::default(),
        &out,
        (None, None),
        &mut |e: &sightline_sensors::log::LogError| panic!("{e}"),
    )
    .expect_err("out of range");
    let said = e.to_string();
    assert!(
        said.contains("stuck-turntable.log")
            && said.contains("compass_map.correction_deg")
            && said.contains("nothing written"),
        "{said}"
    );
    assert!(!out.exists(), "no profile written");
}

#[test]
fn two_sightings_of_the_sun_give_the_turntable_map_its_constant() {
    // Malibu at 20:00 UTC in December: the sun 30° up in the south. The rig's turntable
    // and two sun sightings; its landmark sightings taken out, so the sun is the only
    // absolute reference (its direction from `sightline_core::sun`, which
    // crates/sightline-core/tests/sun.rs holds to pysolar within 0.02°).
    let params = RigParams { utc_start_s: 72_000.0, sun_sightings: 2, ..RigParams::default() };
    let (path, ideal) = calibration_log_of("cal-sun.log", 4, &params);
    let mut c =
        Collected::from_log(&path, &mut |e: &sightline_sensors::log::LogError| panic!("{e}"))
            .expect("reads");
    assert_eq!(c.sightings.iter().filter(|s| s.id == "sun").count(), 2, "two sun sightings");
    c.sightings.retain(|s| s.id == "sun");
    // No landmark file at all: the sun needs none.
    let (p, r) = calibrate(&c, None, &Options::default());
    let map = r.map.as_ref().expect("a map");
    assert_eq!(map.sightings.len(), 2, "{r}");
    let rms = heading_rms_deg(&p, &ideal);
    assert!(rms < 0.5, "turntable + two sun sightings: {rms:.2}° RMS from the ideal map\n{r}");
    eprintln!("turntable + two sun sightings: {rms:.3}° RMS from the ideal map");
    // No turntable readings either: the gyros' integrated heading over the same turns
    // makes the map (natural motion), the sun its constant.
    let mut no_table = c.clone();
    no_table.turntable.clear();
    let (p_motion, r) = calibrate(&no_table, None, &Options::default());
    let map = r.map.as_ref().expect("a map");
    assert!(map.source.contains("natural motion"), "{}", map.source);
    let motion = heading_rms_deg(&p_motion, &ideal);
    eprintln!(
        "natural motion + two sun sightings: {motion:.3}° RMS from the ideal map ({})",
        map.source
    );
    assert!(motion < 0.5, "natural motion + two sun sightings: {motion:.2}° RMS\n{r}");
    // Read twelve hours later the sun is below the horizon: said so, nothing taken.
    let mut night = c.clone();
    night.utc = night.utc.map(|(t, unix)| (t, unix + 12.0 * 3600.0));
    let (_, r) = calibrate(&night, None, &Options::default());
    assert!(r.notes.iter().any(|n| n.contains("below the horizon")), "{r}");
    // And with no UTC time in the log, neither.
    night.utc = None;
    let (_, r) = calibrate(&night, None, &Options::default());
    assert!(r.notes.iter().any(|n| n.contains("no UTC time")), "{r}");
    // Without them the constant is unknown, and said so.
    c.sightings.clear();
    let (_, r) = calibrate(&c, None, &Options::default());
    assert!(r.notes.iter().any(|n| n.contains("no sightings")), "{r}");
}
