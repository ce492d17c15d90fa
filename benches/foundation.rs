//! Foundation benchmarks: geodesy, layout, view queries at scale, and one offscreen frame.
//!
//! `cargo bench --bench foundation`. Targets (issue 2): query + layout at 1M landmarks
//! under 1 ms per frame; a 1280×720 frame with 50 landmarks under 4 ms on the software
//! rasterizer.

// criterion_group! generates undocumented items; b.iter closures return values on purpose.
#![allow(missing_docs, clippy::semicolon_if_nothing_returned)]

use std::hint::black_box;
use std::path::Path;

use criterion::measurement::WallTime;
use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec2;
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::{Camera, View};
use sightline_core::geo::{Geodetic, LocalNed, STANDARD_REFRACTION_K};
use sightline_core::landmarks::{self, DbBuilder, Landmark, LandmarkClass, LandmarkDb, ViewQuery};
use sightline_core::layout::{Candidate, LabelLayout, Rect};
use sightline_core::rng::Rng;
use sightline_core::terrain::{Dem, Grid, Horizon, HorizonParams};
use sightline_render::Offscreen;
use sightline_render::overlay::{HudText, OverlayBuilder, OverlayStyle};
use sightline_render::scene::Scene;

fn hrl() -> Geodetic {
    landmarks::bundled_site("hrl-254")
        .expect("bundled")
        .expect("loads")
        .default_standpoint()
        .expect("standpoint")
        .position
}

/// `n` landmarks spread uniformly over a square `half_side_m` around the HRL patio.
fn synthetic(n: usize, half_side_m: f64, seed: u64) -> Vec<Landmark> {
    synthetic_iter(n, half_side_m, seed).collect()
}

/// [`synthetic`], one at a time (ten million never sit in a `Vec<Landmark>`).
fn synthetic_iter(n: usize, half_side_m: f64, seed: u64) -> impl Iterator<Item = Landmark> {
    let frame = LocalNed::new(hrl());
    let mut rng = Rng::new(seed);
    (0..n).map(move |i| {
        let ned = glam::DVec3::new(
            (2.0 * rng.uniform() - 1.0) * half_side_m,
            (2.0 * rng.uniform() - 1.0) * half_side_m,
            -rng.uniform() * 800.0,
        );
        let mut position = frame.to_geodetic(ned);
        position.height_m = -ned.z;
        Landmark {
            id: format!("s{i}"),
            name: format!("Landmark {i}"),
            class: LandmarkClass::Landmark,
            priority: (rng.uniform() * 10.99) as u8,
            model: None,
            description: None,
            position,
            approximate: true,
            uncertainty_m: None,
        }
    })
}

fn view(eye: Geodetic, heading_deg: f64) -> View {
    View::new(
        eye,
        EulerZyx::from_degrees(heading_deg, -2.0, 0.0).to_quat(),
        Camera { width_px: 1280, height_px: 720, hfov_rad: 40f64.to_radians() },
    )
}

fn geodesy(c: &mut Criterion) {
    let eye = hrl();
    let frame = LocalNed::new(eye);
    let target = Geodetic::from_degrees(34.0259, -118.7798, 150.0);
    let ecef = target.to_ecef();
    let mut g = c.benchmark_group("geodesy");
    g.bench_function("geodetic_to_ecef", |b| b.iter(|| black_box(black_box(target).to_ecef())));
    g.bench_function("ecef_to_geodetic", |b| b.iter(|| black_box(black_box(ecef).to_geodetic())));
    g.bench_function("observe (ned, bearing, elevation, refraction)", |b| {
        b.iter(|| black_box(frame.observe(black_box(&target), STANDARD_REFRACTION_K)))
    });
    g.finish();
}

fn layout(c: &mut Criterion) {
    let mut rng = Rng::new(7);
    let candidates: Vec<Candidate> = (0..50)
        .map(|i| Candidate {
            key: i,
            anchor_px: Vec2::new(
                40.0 + 1200.0 * rng.uniform() as f32,
                80.0 + 560.0 * rng.uniform() as f32,
            ),
            priority: (rng.uniform() * 10.99) as u8,
            range_m: 500.0 + 30_000.0 * rng.uniform() as f32,
        })
        .collect();
    let sizes: Vec<Vec2> =
        (0..50).map(|_| Vec2::new(110.0 + 100.0 * rng.uniform() as f32, 38.0)).collect();
    let area = Rect { min: Vec2::new(0.0, 54.0), max: Vec2::new(1280.0, 696.0) };
    let mut layout = LabelLayout::default();
    let mut out = Vec::new();
    c.bench_function("layout: 50 landmarks into 10 labels (steady frame)", |b| {
        b.iter(|| {
            layout.update(
                black_box(&candidates),
                area,
                1.0 / 60.0,
                |k| sizes[k as usize],
                &mut out,
            );
            black_box(out.len())
        })
    });
    c.bench_function("layout: 50 landmarks into 10 labels (first frame)", |b| {
        b.iter(|| {
            layout.reset();
            layout.update(
                black_box(&candidates),
                area,
                1.0 / 60.0,
                |k| sizes[k as usize],
                &mut out,
            );
            black_box(out.len())
        })
    });
}

fn queries(c: &mut Criterion) {
    let gazetteer =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/places/cities1000.csv.gz");
    let mut g = c.benchmark_group("view query");
    let mut hits = Vec::new();
    let mut scene = Scene::empty();
    let hud = HudText::default();
    match landmarks::load_gazetteer_csv(&gazetteer) {
        Ok((places, _)) => gazetteer_views(&mut g, &LandmarkDb::new(places.landmarks)),
        Err(_) => eprintln!("{}: not found; the gazetteer queries skipped", gazetteer.display()),
    }
    // One million landmarks over 1000 km × 1000 km (one per km²) around the patio, and
    // ten million at the same density over ten times the area (a continent: 3162 km
    // square), read back from a packed file.
    let million = LandmarkDb::new(synthetic(1_000_000, 500_000.0, 11));
    let ten_million = ten_million(&mut g);
    let v = view(hrl(), 135.0);
    for (db, n) in [(&million, "1M"), (&ten_million, "10M")] {
        for range_km in [30.0, 100.0] {
            let q = ViewQuery::new(&v, 0.0, range_km * 1000.0, 2f64.to_radians());
            hits.clear();
            db.query(&q, &mut hits);
            eprintln!("{n} landmarks: {} in view within {range_km} km", hits.len());
            g.bench_function(format!("{n} landmarks, {range_km} km"), |b| {
                b.iter(|| {
                    hits.clear();
                    db.query(black_box(&q), &mut hits);
                    black_box(hits.len())
                })
            });
            let style = OverlayStyle { max_range_m: range_km * 1000.0, ..OverlayStyle::default() };
            let mut builder = OverlayBuilder::new(style);
            g.bench_function(
                format!("{n} landmarks, {range_km} km: query + project + layout + draw list"),
                |b| {
                    b.iter(|| {
                        builder.build(black_box(&v), db, &hud, 1.0 / 60.0, &mut scene, None);
                        black_box(scene.quads.len())
                    })
                },
            );
        }
    }
    g.finish();
}

/// The gazetteer's densest view: downtown Los Angeles looking south-west over the basin.
fn gazetteer_views(g: &mut criterion::BenchmarkGroup<'_, WallTime>, db: &LandmarkDb) {
    let la = view(Geodetic::from_degrees(34.0522, -118.2437, 100.0), 225.0);
    let q = ViewQuery::new(&la, 0.0, 100_000.0, 2f64.to_radians());
    let mut hits = Vec::new();
    db.query(&q, &mut hits);
    eprintln!("gazetteer: {} places, {} in the LA view within 100 km", db.len(), hits.len());
    g.bench_function("gazetteer 144k, 100 km", |b| {
        b.iter(|| {
            hits.clear();
            db.query(black_box(&q), &mut hits);
            black_box(hits.len())
        })
    });
    let mut builder = OverlayBuilder::new(OverlayStyle::default());
    let mut scene = Scene::empty();
    let hud = HudText::default();
    g.bench_function("gazetteer 144k: query + project + layout + draw list", |b| {
        b.iter(|| {
            builder.build(black_box(&la), db, &hud, 1.0 / 60.0, &mut scene, None);
            black_box(scene.quads.len())
        })
    });
}

/// Ten million synthetic landmarks (one per km² over 3162 km square around the patio)
/// as a packed database in `target/bench-data` (written on the first run, about a minute),
/// and its load from that file benchmarked.
fn ten_million(g: &mut criterion::BenchmarkGroup<'_, WallTime>) -> LandmarkDb {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-data");
    let path = dir.join("synthetic-10m-v1.sldb");
    if landmarks::read_packed(&path).is_err() {
        eprintln!("writing {} (ten million landmarks, once)", path.display());
        std::fs::create_dir_all(&dir).expect("bench-data folder");
        let mut b = DbBuilder::with_capacity(10_000_000);
        for l in synthetic_iter(10_000_000, 1_581_139.0, 13) {
            b.push(l).expect("fits");
        }
        let site = landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
        landmarks::write_packed(&path, &b.finish(), &site).expect("writes");
    }
    let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
    eprintln!("{}: {:.0} MB", path.display(), bytes as f64 / 1e6);
    g.sample_size(10);
    g.bench_function("10M landmarks: load the packed file (page cache)", |b| {
        b.iter(|| black_box(landmarks::read_packed(&path).expect("reads").0.len()))
    });
    g.sample_size(100);
    landmarks::read_packed(&path).expect("reads").0
}

/// A 3″ DEM of rolling hills (heights 0–1400 m, wavelengths 9–40 km) over 2.4° × 2.4°
/// around the patio: 2881² samples.
fn rolling_hills() -> Dem {
    let (lat0, lon0) = (hrl().lat_deg(), hrl().lon_deg());
    let n = 2881;
    let step = 1.0 / 1200.0;
    let (north, west) = (lat0 + 1.2, lon0 - 1.2);
    let mut heights = Vec::with_capacity(n * n);
    for r in 0..n {
        for c in 0..n {
            let (y, x) = ((north - r as f64 * step) * 111.2, (west + c as f64 * step) * 92.1);
            let h = 500.0
                + 400.0 * (x / 6.4).sin() * (y / 4.1).cos()
                + 300.0 * (x / 1.5 + y / 2.3).sin();
            heights.push(h.max(0.0) as f32);
        }
    }
    let grid = Grid {
        north_deg: north,
        west_deg: west,
        dlat_deg: step,
        dlon_deg: step,
        rows: n,
        cols: n,
        heights,
    };
    Dem::from_grid("rolling hills", grid).expect("a grid")
}

fn terrain(c: &mut Criterion) {
    let dem = rolling_hills();
    let mut g = c.benchmark_group("terrain");
    g.sample_size(10);
    let eye = Geodetic {
        height_m: dem.height_m(hrl().lat_deg(), hrl().lon_deg()).unwrap_or(0.0) + 1.7,
        ..hrl()
    };
    let params = HorizonParams::default();
    let h = Horizon::compute(&dem, eye, &params);
    let with_terrain = (0..h.bins()).filter(|&b| h.skyline(b).is_some()).count();
    eprintln!(
        "horizon: {} azimuths ({with_terrain} with terrain), {} samples",
        h.bins(),
        h.samples
    );
    g.bench_function("horizon: 3″ DEM, 100 km, 0.1° azimuths", |b| {
        b.iter(|| black_box(Horizon::compute(&dem, black_box(eye), &params).samples))
    });
    g.finish();
    // The frame's share: one lookup per landmark in view and the skyline's segments.
    let million = synthetic(1_000_000, 500_000.0, 11);
    let db = LandmarkDb::new(million);
    let v = view(eye, 135.0);
    let hud = HudText::default();
    let mut scene = Scene::empty();
    let mut g = c.benchmark_group("view query");
    let mut builder = OverlayBuilder::new(OverlayStyle::default());
    builder.horizon = Some(std::sync::Arc::new(h));
    g.bench_function(
        "1M landmarks, 100 km: query + project + occlusion + skyline + layout + draw list",
        |b| {
            b.iter(|| {
                builder.build(black_box(&v), &db, &hud, 1.0 / 60.0, &mut scene, None);
                black_box(scene.quads.len())
            })
        },
    );
    g.finish();
}

fn frame(c: &mut Criterion) {
    let fifty = synthetic(50, 15_000.0, 3);
    let v = view(hrl(), 135.0);
    let mut builder = OverlayBuilder::new(OverlayStyle::default());
    let mut scene = Scene::empty();
    let db = LandmarkDb::new(fifty);
    builder.build(
        &v,
        &db,
        &HudText { mode: "BENCH".into(), status: String::new() },
        0.0,
        &mut scene,
        None,
    );
    let Ok(mut gpu) = Offscreen::new() else {
        eprintln!("no GPU adapter: skipping the frame benchmark");
        return;
    };
    eprintln!("offscreen frame on {}: {} quads", gpu.adapter, scene.quads.len());
    let mut g = c.benchmark_group("offscreen frame 1280x720, 50 landmarks");
    g.sample_size(40);
    g.bench_function(format!("draw and wait ({})", gpu.adapter), |b| {
        b.iter(|| gpu.draw(black_box(&scene), &builder.text).expect("draws"))
    });
    let mut black = scene.clone();
    black.background.kind = sightline_render::scene::BackgroundKind::Black;
    g.bench_function("draw and wait, black background", |b| {
        b.iter(|| gpu.draw(black_box(&black), &builder.text).expect("draws"))
    });
    let mut empty = black.clone();
    empty.quads.clear();
    g.bench_function("clear only (submission + wait overhead)", |b| {
        b.iter(|| gpu.draw(black_box(&empty), &builder.text).expect("draws"))
    });
    g.bench_function("draw, wait and read back", |b| {
        b.iter(|| {
            black_box(gpu.render_rgba(black_box(&scene), &builder.text).expect("draws").len())
        })
    });
    // The simulated world: the HRL site's models placed with the true pose.
    let site = sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let models = sightline_render::world::ModelLibrary::bundled().expect("bundled models");
    let mut placed = sightline_render::world::WorldView::default();
    placed.place(
        &models,
        site.landmarks.iter().map(sightline_render::world::ModelSite::from),
        &sightline_core::geo::LocalNed::new(hrl()),
        100_000.0,
        1.0,
    );
    gpu.set_models(&models.meshes);
    let mut world = scene.clone();
    world.models.clone_from(&placed.instances);
    eprintln!("world: {} model instances", world.models.len());
    g.bench_function("draw and wait, with the world's models", |b| {
        b.iter(|| gpu.draw(black_box(&world), &builder.text).expect("draws"))
    });
    g.bench_function("cpu reference (tiny-skia)", |b| {
        b.iter(|| {
            black_box(sightline_render::cpu::render_rgba(black_box(&scene), &builder.text).len())
        })
    });
    g.finish();
}

/// The whole viewer frame headless, as the window draws it: the session's pose, labels,
/// the world, the HUD, the egui panel and plots, drawn and read back.
fn viewer_frame(c: &mut Criterion) {
    use sightline_live::{Live, SourceSpec};
    use sightline_sim::{Rig, RigParams, Scenario};
    use sightline_tracker::{Mode, TrackerConfig};
    use sightline_viewer::display::{DisplayConfig, DisplayKind};
    use sightline_viewer::ui::{HeadlessViewer, Viewer, raw_input};
    let site = sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let params = RigParams::default();
    let profile = Rig::new(Scenario::Session, &site, &params, 1, None).ideal_profile();
    let mut g = c.benchmark_group("viewer frame 1280x720, HRL site, simulated rig");
    g.sample_size(30);
    for kind in [DisplayKind::Hmd, DisplayKind::Handheld, DisplayKind::Monitor] {
        let spec = SourceSpec::Sim {
            scenario: Scenario::Session,
            seed: 1,
            duration_s: Some(3600.0),
            params: Box::new(params.clone()),
        };
        let tracker = TrackerConfig { profile: profile.clone(), ..TrackerConfig::default() };
        let live = Live::start(&spec, site.clone(), tracker, Mode::Stabilized, 1.0 / 60.0)
            .expect("starts");
        let models = sightline_render::world::ModelLibrary::bundled().expect("models");
        let mut viewer = Viewer::new(live, DisplayConfig::new(kind), models, 60.0);
        let Ok(mut gpu) = HeadlessViewer::new(&mut viewer) else {
            eprintln!("no GPU adapter: skipping the viewer benchmark");
            return;
        };
        let start = std::time::Instant::now();
        g.bench_function(format!("{kind:?}: frame, draw and read back"), |b| {
            b.iter(|| {
                let input = raw_input(1280, 720, start.elapsed().as_secs_f64(), Vec::new());
                black_box(
                    gpu.frame(&mut viewer, input, 1280, 720, 1.0 / 60.0).expect("renders").1.len(),
                )
            })
        });
        g.bench_function(format!("{kind:?}: frame only (CPU)"), |b| {
            b.iter(|| {
                let input = raw_input(1280, 720, start.elapsed().as_secs_f64(), Vec::new());
                let mut f = viewer.frame(input, 1280, 720, 1.0 / 60.0);
                f.textures.clear();
                black_box(f.egui.len())
            })
        });
        viewer.live.stop().expect("the tracker ran through the bench");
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
    targets = geodesy, layout, queries, terrain, frame, viewer_frame
}
criterion_main!(benches);
