//! A few seeds of issue 13's sweep (`tools/sweep.py` runs all twenty): rigs of the
//! `hard` preset, each drawn per seed, at compass latency 50 + 100·k/19 ms, calibrated by
//! `sightline calibrate` and evaluated by `sightline eval`, as a user would.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name)
}

fn sightline(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_sightline")).args(args).output().expect("runs");
    assert!(out.status.success(), "sightline {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The rig's parameters as the log's header records them.
fn rig(log: &Path) -> Value {
    let reader = sightline_sensors::log::LogReader::open(log).expect("opens");
    serde_json::from_str(reader.meta("rig").expect("a rig header")).expect("JSON")
}

#[test]
fn hard_rigs_are_calibrated_and_tracked() {
    // The registration bound's (frame, landmark) pairs within it, and all, of our filter.
    let (mut within, mut pairs) = (0.0, 0.0);
    for seed in [2u32, 6, 14] {
        let latency_ms = 50.0 + 100.0 * f64::from(seed) / 19.0;
        let (cal, ses) = (temp(&format!("cal-{seed}.log.gz")), temp(&format!("ses-{seed}.log.gz")));
        let (ideal, profile) =
            (temp(&format!("ideal-{seed}.toml")), temp(&format!("cal-{seed}.toml")));
        let (seed_s, latency) =
            (seed.to_string(), format!("compass_latency_s={}", latency_ms / 1000.0));
        let common = ["--seed", &seed_s, "--param", "preset=hard", "--param", &latency];
        let (cal_s, ses_s) = (cal.to_str().expect("utf-8"), ses.to_str().expect("utf-8"));
        let (ideal_s, profile_s) =
            (ideal.to_str().expect("utf-8"), profile.to_str().expect("utf-8"));
        let calibration =
            ["simulate", "--scenario", "calibration", "--out", cal_s, "--ideal-profile", ideal_s];
        sightline(&[&calibration[..], &common[..]].concat());
        sightline(&[&["simulate", "--scenario", "session", "--out", ses_s], &common[..]].concat());
        let found: Value =
            serde_json::from_str(&sightline(&["calibrate", cal_s, "--out", profile_s, "--json"]))
                .expect("JSON");
        let rig = rig(&cal);
        // Every turntable step's rest is found (issue 13: at least 95 %).
        let (used, steps) =
            (found["turntable_steps_used"].as_u64(), found["turntable_steps"].as_u64());
        assert!(used.zip(steps).is_some_and(|(u, s)| u * 100 >= s * 95), "seed {seed}: {found}");
        // The bias within 0.01 °/s of the still period's true mean, or three standard
        // errors (σ/√T) where that is larger (issue 13).
        let truth = sightline_core::profile::Profile::load(&ideal).expect("ideal").gyro.bias_dps;
        let density = rig["gyro_noise_density_dps_rthz"].as_f64().expect("drawn");
        let rate = rig["gyro_rate_hz"].as_f64().expect("rate");
        let per_sample =
            rig["gyro_noise_dps"].as_f64().expect("noise").hypot(density * rate.sqrt());
        let still_s = found["still_s"].as_f64().expect("a still period");
        let bound = 0.01f64.max(3.0 * per_sample / (rate * still_s).sqrt());
        for axis in 0..3 {
            let b = found["bias_dps"][axis].as_f64().expect("bias");
            assert!(
                (b - truth[axis]).abs() <= bound,
                "seed {seed} axis {axis}: {b} vs {} (±{bound})",
                truth[axis]
            );
        }
        // The latency against the compass's less the gyro's delivery delay (which no
        // stamp shows): issue 13 asks ±2 ms; the twenty seeds' worst is 1.9 ms.
        let effective = latency_ms - 1000.0 * rig["gyro_burst_delay_s"].as_f64().expect("drawn");
        let l = found["latency_ms"].as_f64().expect("a latency");
        assert!((l - effective).abs() <= 2.0, "seed {seed}: latency {l:.1} ms for {effective:.1}");
        // The compass's tilt, against what the simulator records of the rig (its ideal
        // profile): the tilt sensor's lag, the leak (tan dip for a magnetometer), the
        // map's change with tilt; and the z scale from the turntable's moves.
        let ideal_p = sightline_core::profile::Profile::load(&ideal).expect("ideal");
        let found_p = sightline_core::profile::Profile::load(&profile).expect("profile");
        let (lag, lag_truth) = (found_p.compass.tilt_lag_ms, ideal_p.compass.tilt_lag_ms);
        assert!((lag - lag_truth).abs() < 0.1 * lag_truth, "seed {seed}: lag {lag} vs {lag_truth}");
        let (k, k_truth) = (found_p.compass.tilt_coupling, ideal_p.compass.tilt_coupling);
        assert!((k - k_truth).abs() < 0.15 * k_truth, "seed {seed}: coupling {k} vs {k_truth}");
        let terms = found_p.compass_map.tilt_terms.expect("tilt terms fitted");
        let terms_truth = ideal_p.compass_map.tilt_terms.expect("the rig's");
        for (a, b) in terms.iter().zip(&terms_truth) {
            assert!((a - b).abs() < 0.06, "seed {seed}: tilt terms {terms:?} vs {terms_truth:?}");
        }
        let (z, z_truth) = (found_p.gyro.scale[2], ideal_p.gyro.scale[2]);
        assert!((z - z_truth).abs() < 0.004, "seed {seed}: z scale {z} vs {z_truth}");
        // Registration with the calibrated profile: issue 13 asks typical ≤ 0.3° and peak
        // ≤ 1° of the best filter; the twenty seeds' worst are 0.22° and 0.96° (README).
        let ev: Value = serde_json::from_str(&sightline(&[
            "eval",
            ses_s,
            "--calibration",
            profile_s,
            "--json",
        ]))
        .expect("JSON");
        let scored = |mode: &str, filter: &str, key: &str| {
            ev["runs"]
                .as_array()
                .expect("runs")
                .iter()
                .find(|r| r["mode"] == mode && r["filter"] == filter)
                .and_then(|r| r["registration"][key].as_f64())
                .expect("scored")
        };
        let (raw, calibrated) =
            (scored("raw", "paper", "typical_deg"), scored("calibrated", "paper", "typical_deg"));
        let (typical, peak) = (
            scored("stabilized", "robust", "typical_deg"),
            scored("stabilized", "robust", "peak_deg"),
        );
        let paper = scored("stabilized", "paper", "typical_deg");
        assert!(
            raw > 3.0
                && calibrated < 1.5
                && typical <= 0.3
                && peak <= 1.0
                && paper <= 2.0 * typical,
            "seed {seed}: raw {raw:.2}°, calibrated {calibrated:.2}°, stabilized robust {typical:.2}° \
             (peak {peak:.2}°), paper {paper:.2}°"
        );
        // The 95 % bound (issue 15): on these three rigs 94–100 % of pairs lie within it
        // (README's table: 95–97 % pooled over ten seeds), its median 2.7–5.8× the median
        // error (the best-tracked rig, 6, widest).
        let bound = ev["runs"]
            .as_array()
            .expect("runs")
            .iter()
            .find(|r| r["mode"] == "stabilized" && r["filter"] == "robust")
            .map(|r| r["bound"].clone())
            .expect("a bound");
        let (coverage, samples) = (
            bound["coverage"].as_f64().expect("coverage"),
            bound["samples"].as_f64().expect("samples"),
        );
        let ratio = bound["width_ratio"].as_f64().expect("ratio");
        assert!(coverage >= 0.88 && ratio > 1.5 && ratio < 7.0, "seed {seed}: bound {bound}");
        within += coverage * samples;
        pairs += samples;
    }
    let pooled = within / pairs;
    assert!((0.93..=0.99).contains(&pooled), "pooled coverage {pooled:.3}");
}
