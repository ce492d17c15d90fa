//! Tracker benchmarks (issue 4's target: the paper filter at 100 ns or less per gyro
//! sample, i.e. an hour of 1 kHz data in under a second).
//!
//! `cargo bench --bench tracker`. Side by side: the paper filter, ours (robust) and VQF
//! on the same TCM2-style input (the simulated rig: 1 kHz gyros, 16 Hz compass words)
//! and on a 9-axis IMU (BROAD trial 02, when `../shared/data/broad` is there); then
//! `replay` over whole logs, parsing included.

// criterion_group! generates undocumented items.
#![allow(missing_docs, clippy::semicolon_if_nothing_returned)]

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sightline_core::landmarks;
use sightline_sensors::Sample;
use sightline_sensors::log::LogReader;
use sightline_sensors::source::{Pace, Source};
use sightline_sim::source::SimSource;
use sightline_sim::{Rig, RigParams, Scenario, simulate};
use sightline_tracker::replay::{ReplayOptions, replay};
use sightline_tracker::{DeclinationSource, FilterKind, Mode, Tracker, TrackerConfig};

fn broad_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/broad")
}

fn site() -> landmarks::LandmarkSet {
    landmarks::bundled_site("hrl-254").expect("bundled").expect("loads")
}

/// The samples of a log or source, decoded, in memory.
fn load_log(path: &Path) -> Vec<(f64, Sample)> {
    let mut log = LogReader::open(path).expect("opens");
    let mut out = Vec::new();
    while let Some(r) = log.next_record() {
        let r = r.expect("well formed");
        out.push((r.t_s, r.sample().expect("decodes")));
    }
    out
}

fn gyro_count(samples: &[(f64, Sample)]) -> u64 {
    samples.iter().filter(|(_, s)| matches!(s, Sample::Gyro(_))).count() as u64
}

fn config(filter: FilterKind) -> TrackerConfig {
    TrackerConfig { filter, declination: DeclinationSource::Fixed(0.0), ..TrackerConfig::default() }
}

fn per_sample(c: &mut Criterion, group: &str, samples: &[(f64, Sample)]) {
    let mut g = c.benchmark_group(group);
    g.throughput(Throughput::Elements(gyro_count(samples)));
    g.sample_size(20);
    for filter in FilterKind::ALL {
        g.bench_function(filter.name(), |b| {
            b.iter(|| {
                let mut tracker = Tracker::new(config(filter));
                for (t, s) in samples {
                    tracker.push(*t, s);
                }
                black_box(tracker.estimate())
            })
        });
    }
    g.finish();
}

fn filters(c: &mut Criterion) {
    // 30 s of the simulated rig, TCM2-style: 30,000 gyro samples, 480 compass words.
    let mut source = SimSource::new(
        Rig::new(Scenario::Session, &site(), &RigParams::default(), 1, Some(30.0)),
        Pace::AsFastAsPossible,
    );
    let mut samples = Vec::new();
    while let Some(s) = source.next_blocking() {
        let s = s.expect("decodes");
        samples.push((s.t_s, s.sample));
    }
    per_sample(c, "tracker per gyro sample: simulated rig (TCM2)", &samples);
    let broad = broad_dir().join("02_undisturbed_slow_rotation_B.imu.log.gz");
    if broad.exists() {
        per_sample(c, "tracker per gyro sample: BROAD 02 (9-axis)", &load_log(&broad));
    } else {
        eprintln!("{}: not found; 9-axis group skipped", broad.display());
    }
}

fn replays(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("sightline-bench-tracker-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let sim = dir.join("session.log.gz");
    simulate(
        Scenario::Session,
        &site(),
        &RigParams::default(),
        1,
        Some(120.0),
        &sim,
        &mut sightline_sensors::progress::Quiet,
    )
    .expect("simulates");
    let mut logs = vec![("simulated session, 120 s".to_owned(), sim)];
    let broad = broad_dir().join("02_undisturbed_slow_rotation_B.tcm2.log.gz");
    if broad.exists() {
        logs.push(("BROAD 02 tcm2, 186 s".to_owned(), broad));
    }
    let mut g = c.benchmark_group("replay, parsing included");
    g.sample_size(10);
    for (name, path) in &logs {
        let records = load_log(path).len() as u64;
        g.throughput(Throughput::Elements(records));
        for filter in [FilterKind::Paper, FilterKind::Robust] {
            g.bench_function(format!("{name}: {} filter, no CSV", filter.name()), |b| {
                b.iter(|| {
                    replay(
                        path,
                        config(filter),
                        Mode::Stabilized,
                        &ReplayOptions::default(),
                        None,
                        &mut sightline_sensors::progress::Quiet,
                    )
                    .expect("replays")
                })
            });
        }
        // Issue 19's command: `replay LOG --frame-rate 60 --display-latency-ms 16.7
        // --out est.csv`, beside inflating the log alone (our gunzip).
        let frames =
            ReplayOptions { frame_rate_hz: Some(60.0), display_latency_s: 0.0167, truth: None };
        g.bench_function(format!("{name}: robust filter, 60 Hz frames, CSV per frame"), |b| {
            b.iter(|| {
                let mut sink = std::io::sink();
                replay(
                    path,
                    config(FilterKind::Robust),
                    Mode::Stabilized,
                    &frames,
                    Some(&mut sink),
                    &mut sightline_sensors::progress::Quiet,
                )
                .expect("replays")
            })
        });
        if path.extension().is_some_and(|e| e == "gz") {
            g.bench_function(format!("{name}: inflate only (zlib-rs)"), |b| {
                b.iter(|| {
                    let file = std::fs::File::open(path).expect("opens");
                    let mut gz = sightline_sensors::log::gzip_decoder(file);
                    std::io::copy(&mut gz, &mut std::io::sink()).expect("inflates")
                })
            });
        }
        g.bench_function(format!("{name}: paper filter, CSV per gyro sample"), |b| {
            b.iter(|| {
                let mut sink = std::io::sink();
                replay(
                    path,
                    config(FilterKind::Paper),
                    Mode::Stabilized,
                    &ReplayOptions::default(),
                    Some(&mut sink),
                    &mut sightline_sensors::progress::Quiet,
                )
                .expect("replays")
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    // Criterion's reports draw with plotters, which this crate builds without system
    // fonts: give it the bundled one.
    config = {
        sightline_core::plot::register_fonts();
        Criterion::default()
    };
    targets = filters, replays
}
criterion_main!(benches);
