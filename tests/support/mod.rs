//! Shared test helpers: the views the frame tests use, and the one place that owns the
//! golden-image thresholds.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use sightline_core::attitude::EulerZyx;
use sightline_core::camera::{Camera, View};
use sightline_core::landmarks::{self, LandmarkSet};

/// A bundled site and a view from its standpoint.
pub fn site_view(
    site: &str,
    heading: f64,
    pitch: f64,
    roll: f64,
    size: (u32, u32),
) -> (LandmarkSet, View) {
    let set = landmarks::bundled_site(site).expect("bundled").expect("loads");
    let eye = set.default_standpoint().expect("standpoint").position;
    let view = View::new(
        eye,
        EulerZyx::from_degrees(heading, pitch, roll).to_quat(),
        Camera { width_px: size.0, height_px: size.1, hfov_rad: 40f64.to_radians() },
    );
    (set, view)
}

/// How two images may differ and still be "the same".
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    /// A pixel whose largest channel difference is at most this many counts matches.
    pub per_pixel: u8,
    /// At most this fraction of pixels may fail to match.
    pub max_fraction: f64,
}

/// Golden images: produced on Linux by Mesa's llvmpipe. Different Mesa/LLVM builds and the
/// Vulkan vs GL paths round transcendental functions (atan2, sqrt in the sky shader) and
/// edge coverage slightly differently: a few counts per channel (per_pixel 6). Analytic
/// anti-aliasing puts edge pixels at fractional coverage, and a rasterizer that rounds a
/// coverage the other way flips a handful of them by more: 0.3 % of the image.
pub const GOLDEN: Tolerance = Tolerance { per_pixel: 6, max_fraction: 0.003 };

/// GPU against the tiny-skia CPU reference: two different rasterizers. Fills, glyphs and
/// the background agree to rounding; tiny-skia's path anti-aliasing (supersampled) and the
/// shader's analytic coverage differ on edge pixels by up to ~40 % coverage, and box and
/// line edges are ~3 % of a label-dense frame: up to 4 % of pixels may differ by more
/// than 24 counts.
pub const GPU_VS_CPU: Tolerance = Tolerance { per_pixel: 24, max_fraction: 0.04 };

/// The fraction of pixels that differ by more than `per_pixel`, and a diff image.
pub fn compare(a: &[u8], b: &[u8], per_pixel: u8) -> (f64, Vec<u8>) {
    assert_eq!(a.len(), b.len(), "image sizes differ");
    let mut bad = 0usize;
    let mut diff = Vec::with_capacity(a.len());
    for (pa, pb) in a.chunks_exact(4).zip(b.chunks_exact(4)) {
        let d = pa.iter().zip(pb).map(|(x, y)| x.abs_diff(*y)).max().unwrap_or(0);
        if d > per_pixel {
            bad += 1;
            diff.extend_from_slice(&[255, 0, 255, 255]);
        } else {
            let g = pa[1] / 3;
            diff.extend_from_slice(&[g, g, g, 255]);
        }
    }
    (bad as f64 / (a.len() / 4) as f64, diff)
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// Compare a frame with `tests/golden/NAME.png`; `UPDATE_GOLDENS=1` rewrites it. On a
/// mismatch, `NAME.new.png` and `NAME.diff.png` are written beside it.
pub fn check_golden(name: &str, width: u32, height: u32, rgba: &[u8]) {
    let path = golden_dir().join(format!("{name}.png"));
    let new = golden_dir().join(format!("{name}.new.png"));
    let diff_path = golden_dir().join(format!("{name}.diff.png"));
    if std::env::var_os("UPDATE_GOLDENS").is_some() {
        sightline_render::write_png(&path, width, height, rgba).expect("write golden");
        return;
    }
    let Ok((w, h, want)) = sightline_render::read_png(&path) else {
        sightline_render::write_png(&new, width, height, rgba).expect("write new");
        panic!(
            "{} is missing: wrote {}; run with UPDATE_GOLDENS=1 to accept",
            path.display(),
            new.display()
        );
    };
    assert_eq!((w, h), (width, height), "{name}: size");
    let (fraction, diff) = compare(rgba, &want, GOLDEN.per_pixel);
    if fraction > GOLDEN.max_fraction {
        sightline_render::write_png(&new, width, height, rgba).expect("write new");
        sightline_render::write_png(&diff_path, width, height, &diff).expect("write diff");
        panic!(
            "{name}: {:.3} % of pixels differ by more than {} counts (allowed {:.3} %); see {} and {}",
            100.0 * fraction,
            GOLDEN.per_pixel,
            100.0 * GOLDEN.max_fraction,
            new.display(),
            diff_path.display()
        );
    }
    let _ = std::fs::remove_file(&new);
    let _ = std::fs::remove_file(&diff_path);
}

#[allow(unused_imports)]
pub use sightline_testdata::{data_dir, shared_data, skip};
