//! Sensor benchmarks: reading session logs (issue 3's target: 2 million records per second
//! or more in release); the camera's (issue 16): a simulated camera frame (its 30 Hz
//! asks under 33 ms at 640x360) and the phase correlation of one frame pair (320 samples
//! across).
//!
//! `cargo bench --bench sensors`.

// criterion_group! generates undocumented items.
#![allow(missing_docs, clippy::semicolon_if_nothing_returned)]

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use sightline_sensors::log::{LogReader, LogWriter};

/// A 1 kHz gyro log with a 16 Hz compass word, `seconds` long.
fn write_log(path: &Path, seconds: u32) -> u64 {
    let mut w = LogWriter::create(path, &[("source", "benchmark")]).expect("create");
    let mut n = 0;
    for i in 0..seconds * 1000 {
        let t = f64::from(i) * 0.001;
        w.write(t, "gyro", "12.345678 -0.123456 98.765432").expect("write");
        n += 1;
        if i % 62 == 0 {
            w.write(t, "tcm2", "$C328.3P28.4R-12.4T22.3*08").expect("write");
            n += 1;
        }
    }
    w.finish().expect("finish");
    n
}

fn read(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("sightline-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut g = c.benchmark_group("log read");
    for name in ["bench.log", "bench.log.gz"] {
        let path = dir.join(name);
        let records = write_log(&path, 200);
        g.throughput(Throughput::Elements(records));
        g.sample_size(20);
        g.bench_function(format!("{name}: records"), |b| {
            b.iter(|| {
                let mut log = LogReader::open(&path).expect("opens");
                let mut n = 0u64;
                while let Some(r) = log.next_record() {
                    black_box(r.expect("well formed"));
                    n += 1;
                }
                assert_eq!(n, records);
            })
        });
        g.bench_function(format!("{name}: records decoded"), |b| {
            b.iter(|| {
                let mut log = LogReader::open(&path).expect("opens");
                while let Some(r) = log.next_record() {
                    black_box(r.expect("well formed").sample().expect("decodes"));
                }
            })
        });
    }
    g.finish();
    let broad = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data/broad/02_undisturbed_slow_rotation_B.imu.log.gz");
    let Ok(mut log) = LogReader::open(&broad) else {
        eprintln!("{}: not found; the BROAD log benchmark skipped", broad.display());
        return;
    };
    let mut records = 0;
    while let Some(r) = log.next_record() {
        r.expect("well formed");
        records += 1;
    }
    let mut g = c.benchmark_group("log read, BROAD trial 02 (imu, gzip)");
    g.throughput(Throughput::Elements(records));
    g.sample_size(20);
    g.bench_function("records decoded", |b| {
        b.iter(|| {
            let mut log = LogReader::open(&broad).expect("opens");
            while let Some(r) = log.next_record() {
                black_box(r.expect("well formed").sample().expect("decodes"));
            }
        })
    });
    g.finish();
    std::fs::remove_dir_all(&dir).ok();
}

fn camera(c: &mut Criterion) {
    use sightline_calib::motion::{Gray, PhaseCorrelator};
    use sightline_sim::camera::SimCamera;
    let site = sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let params = sightline_sim::RigParams::default();
    let eye = site.default_standpoint().expect("standpoint").position;
    let landmarks: Vec<_> = site.landmarks.iter().map(|l| l.position).collect();
    let cam = SimCamera::new(&params, eye, &landmarks, 0.0);
    let turn = |t: f64| glam::DQuat::from_rotation_z(2.3 + 0.5 * t);
    let mut g = c.benchmark_group("camera");
    g.sample_size(20);
    g.bench_function("simulated frame 640x360", |b| {
        let mut k = 0;
        b.iter(|| {
            k += 1;
            black_box(cam.frame(k, turn))
        })
    });
    let (a, b2) = (cam.frame(0, turn), cam.frame(1, turn));
    let f = Gray::factor_for(a.width, 320);
    let (ga, gb) = (
        Gray::from_rgba(&a.rgba, a.width, a.height, f),
        Gray::from_rgba(&b2.rgba, b2.width, b2.height, f),
    );
    let mut pc = PhaseCorrelator::new(ga.width, ga.height);
    g.bench_function("phase correlation of a pair, 320x180", |b| {
        b.iter(|| {
            pc.push(&ga);
            black_box(pc.push(&gb))
        })
    });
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
    targets = read, camera
}
criterion_main!(benches);
