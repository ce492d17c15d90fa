//! Headless frames: one view of a landmark set rendered off-screen (GPU or CPU
//! reference), with the records of the labels in view. What `sightline render`, the
//! golden tests and the frame benchmark share.

use crate::overlay::{HudText, LabelRecord, OverlayBuilder, OverlayStyle};
use crate::scene::Scene;
use crate::{Offscreen, RenderError, cpu};
use sightline_core::camera::View;
use sightline_core::landmarks::{LandmarkDb, LandmarkSet};

/// Which renderer draws a headless frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum RendererKind {
    /// wgpu on whatever adapter there is (a GPU, or Mesa's software rasterizer).
    #[default]
    Gpu,
    /// The tiny-skia CPU reference.
    Cpu,
}

sightline_core::choices!(RendererKind {
    Gpu => "gpu",
    Cpu => "cpu",
});

/// A rendered frame.
#[derive(Clone, Debug)]
pub struct HeadlessFrame {
    /// Width, pixels.
    pub width_px: u32,
    /// Height, pixels.
    pub height_px: u32,
    /// Tightly packed RGBA8 rows.
    pub rgba: Vec<u8>,
    /// Every landmark in view, shown or not.
    pub labels: Vec<LabelRecord>,
    /// What drew it (adapter name and backend, or "cpu reference").
    pub renderer: String,
}

/// Render one frame of `view` over `set`.
pub fn render_view(
    set: &LandmarkSet,
    view: &View,
    style: OverlayStyle,
    hud: &HudText,
    renderer: RendererKind,
) -> Result<HeadlessFrame, RenderError> {
    let db = LandmarkDb::new(set.landmarks.clone());
    let mut builder = OverlayBuilder::new(style);
    let mut scene = Scene::empty();
    let mut labels = Vec::new();
    builder.build(view, &db, hud, 0.0, &mut scene, Some(&mut labels));
    if builder.text.overflowed() {
        // The glyph atlas ran full mid-frame (a huge or very varied text): build again on
        // a fresh atlas rather than leave glyphs out of the only frame there is.
        builder.build(view, &db, hud, 0.0, &mut scene, Some(&mut labels));
    }
    let (rgba, name) = match renderer {
        RendererKind::Gpu => {
            let mut gpu = Offscreen::new()?;
            (gpu.render_rgba(&scene, &builder.text)?, gpu.adapter.clone())
        }
        RendererKind::Cpu => {
            (cpu::render_rgba(&scene, &builder.text), "cpu reference (tiny-skia)".to_owned())
        }
    };
    Ok(HeadlessFrame {
        width_px: view.camera.width_px,
        height_px: view.camera.height_px,
        rgba,
        labels,
        renderer: name,
    })
}

/// The `--labels-out` document of DESIGN.md:
/// `{"width","height","hfov_deg","refraction_k","labels":[...]}`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LabelsDoc<'a> {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// The refraction coefficient the anchors were projected with.
    pub refraction_k: f64,
    /// Every landmark in view, shown or not.
    pub labels: &'a [LabelRecord],
}

impl<'a> LabelsDoc<'a> {
    /// The document of `labels` in `view`.
    #[must_use]
    pub fn new(view: &View, refraction_k: f64, labels: &'a [LabelRecord]) -> Self {
        Self {
            width: view.camera.width_px,
            height: view.camera.height_px,
            hfov_deg: view.camera.hfov_rad.to_degrees(),
            refraction_k,
            labels,
        }
    }
}
