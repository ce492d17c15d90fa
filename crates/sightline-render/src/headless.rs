//! Headless frames: one view of a landmark set rendered off-screen (GPU or CPU
//! reference), with the records of the labels in view. What `sightline render`, the
//! golden tests and the frame benchmark share.

use crate::overlay::{HudText, LabelRecord, OverlayBuilder, OverlayStyle};
use crate::scene::Scene;
use crate::{Offscreen, RenderError, cpu};
use sightline_core::camera::View;
use sightline_core::landmarks::LandmarkSet;
use sightline_core::terrain::Horizon;
use std::sync::Arc;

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
    render_view_with(set, view, style, hud, renderer, None)
}

/// [`render_view`] with the terrain's horizon: occluded landmarks and the skyline.
pub fn render_view_with(
    set: &LandmarkSet,
    view: &View,
    style: OverlayStyle,
    hud: &HudText,
    renderer: RendererKind,
    horizon: Option<Arc<Horizon>>,
) -> Result<HeadlessFrame, RenderError> {
    let db = set.db();
    let mut builder = OverlayBuilder::new(style);
    builder.horizon = horizon;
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

/// Why a still frame was not written.
#[derive(Debug, thiserror::Error)]
pub enum StillError {
    /// It could not be rendered.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The PNG could not be written.
    #[error(transparent)]
    Image(#[from] sightline_core::image::ImageError),
    /// The labels JSON could not be written.
    #[error("writing {path}: {source}")]
    Labels {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
}

/// `sightline render`: one still frame of a landmark set, to a PNG and, if asked, its
/// labels to JSON ([`LabelsDoc`]).
#[derive(Clone, Debug)]
pub struct Still<'a> {
    /// The landmarks.
    pub set: &'a LandmarkSet,
    /// Where the eye is and looks.
    pub view: View,
    /// The frame's look.
    pub style: OverlayStyle,
    /// Which renderer.
    pub renderer: RendererKind,
    /// The PNG to write.
    pub png: &'a std::path::Path,
    /// The labels JSON to write.
    pub labels: Option<&'a std::path::Path>,
    /// What the terrain hides, if a DEM was given.
    pub horizon: Option<Arc<Horizon>>,
}

impl Still<'_> {
    /// Render and write; one line saying what was drawn.
    pub fn write(&self) -> Result<String, StillError> {
        let status = self.set.title.clone().unwrap_or_else(|| self.set.source.clone());
        let hud = HudText { mode: "STATIC POSE".into(), status };
        let horizon = self.horizon.clone();
        let frame = render_view_with(
            self.set,
            &self.view,
            self.style.clone(),
            &hud,
            self.renderer,
            horizon,
        )?;
        crate::write_png(self.png, frame.width_px, frame.height_px, &frame.rgba)?;
        if let Some(path) = self.labels {
            let doc = LabelsDoc::new(&self.view, self.style.refraction_k, &frame.labels);
            let text = serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n";
            std::fs::write(path, text).map_err(|source| StillError::Labels {
                path: path.display().to_string(),
                source,
            })?;
        }
        let shown = frame.labels.iter().filter(|l| l.shown).count();
        let (png, all, by) = (self.png.display(), frame.labels.len(), &frame.renderer);
        let hidden = match frame.labels.iter().filter(|l| l.occluded).count() {
            0 if self.horizon.is_none() => String::new(),
            n => format!(", {n} hidden by the terrain"),
        };
        Ok(format!("{png}: {shown} of {all} landmarks in view labelled{hidden} ({by})"))
    }
}
