//! The draw list one frame is made of: a background and quads in painter's order. Plain
//! data, built by [`crate::overlay`] and [`crate::world`] and drawn by the GPU renderer or the CPU reference.

use glam::{Mat3, Vec2, Vec3};

/// Colours are sRGB-encoded, straight (not premultiplied) alpha, 0..1.
pub type Rgba = [f32; 4];

/// What lies behind the labels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackgroundKind {
    /// Black: transparent on an optical see-through display.
    Black,
    /// A plain sky and ground meeting at the true horizon (dip included).
    #[default]
    Sky,
    /// The handheld camera's picture (`Renderer::set_camera_image`), scaled to fill the
    /// target. The CPU reference draws it black.
    Camera,
}

sightline_core::choices!(BackgroundKind {
    Black => "black",
    Sky => "sky";
    Camera => "camera"
});

/// The background and what it needs to know of the view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Background {
    /// Which background.
    pub kind: BackgroundKind,
    /// Rotates camera-frame (FRD) rays into NED.
    pub ned_from_camera: Mat3,
    /// Focal length, pixels.
    pub focal_px: f32,
    /// Depression of the visible horizon below the horizontal, radians.
    pub horizon_dip_rad: f32,
}

/// How a quad is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum QuadKind {
    /// A rounded box from `a` (top-left) to `b` (bottom-right) with an optional border.
    Box = 0,
    /// A glyph: atlas texels from `uv` copied 1:1 to the box `a`..`b`, tinted `color`.
    Glyph = 1,
    /// A line from `a` to `b`, `width` pixels wide, round-free butt ends.
    Line = 2,
}

/// One instance of the quad pipeline (also the GPU's vertex layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Quad {
    /// First corner or line end, pixels.
    pub a: [f32; 2],
    /// Second corner or line end, pixels.
    pub b: [f32; 2],
    /// Atlas texel of the glyph's top-left (glyphs only).
    pub uv: [f32; 2],
    /// Corner radius (boxes) or width (lines), pixels.
    pub radius_or_width: f32,
    /// Border width, pixels (boxes only; 0 for none).
    pub border_px: f32,
    /// Fill / ink colour.
    pub color: Rgba,
    /// Border colour (boxes only).
    pub border_color: Rgba,
    /// A [`QuadKind`].
    pub kind: u32,
    /// The anchor of the label this quad belongs to, pixels: the point the late latch
    /// ([`LateLatch`]) moves it with. Unused unless `follows_view` is 1.
    pub anchor: [f32; 2],
    /// 1: part of a label, moved with its anchor by the late latch; 0: fixed to the
    /// screen (the HUD).
    pub follows_view: u32,
}

impl Quad {
    /// A rounded box.
    #[must_use]
    pub fn rounded_box(
        min: Vec2,
        max: Vec2,
        radius: f32,
        fill: Rgba,
        border_px: f32,
        border: Rgba,
    ) -> Self {
        Self {
            a: min.to_array(),
            b: max.to_array(),
            uv: [0.0; 2],
            radius_or_width: radius,
            border_px,
            color: fill,
            border_color: border,
            kind: QuadKind::Box as u32,
            anchor: [0.0; 2],
            follows_view: 0,
        }
    }

    /// A line segment.
    #[must_use]
    pub fn line(from: Vec2, to: Vec2, width_px: f32, color: Rgba) -> Self {
        Self {
            a: from.to_array(),
            b: to.to_array(),
            uv: [0.0; 2],
            radius_or_width: width_px,
            border_px: 0.0,
            color,
            border_color: [0.0; 4],
            kind: QuadKind::Line as u32,
            anchor: [0.0; 2],
            follows_view: 0,
        }
    }

    /// A glyph from the atlas.
    #[must_use]
    pub fn glyph(glyph: &crate::text::GlyphQuad, color: Rgba) -> Self {
        let size = Vec2::new(glyph.slot.size[0] as f32, glyph.slot.size[1] as f32);
        Self {
            a: glyph.dst_min.to_array(),
            b: (glyph.dst_min + size).to_array(),
            uv: [glyph.slot.atlas_min[0] as f32, glyph.slot.atlas_min[1] as f32],
            radius_or_width: 0.0,
            border_px: 0.0,
            color,
            border_color: [0.0; 4],
            kind: QuadKind::Glyph as u32,
            anchor: [0.0; 2],
            follows_view: 0,
        }
    }
    /// This quad as part of the label anchored at `anchor` (moved with it by the late
    /// latch).
    #[must_use]
    pub fn following(self, anchor: Vec2) -> Self {
        Self { anchor: anchor.to_array(), follows_view: 1, ..self }
    }
}

/// A frame's late latch (issue 19): the pose taken again after the frame's CPU work,
/// just before it is submitted, changing only what the view's rotation sets (uniforms;
/// the draw list stays). The sky, ground and models are drawn with the latched rotation
/// itself; each label moves as one piece to where the latched rotation puts its anchor,
/// by whole pixels, so glyphs stay on the atlas's texel grid (at most half a pixel from
/// exact: 0.01 degrees at the HMD's 30 degrees over 1280 px). The HUD stays put.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LateLatch {
    /// Rotates camera-frame rays of the pose the frame was built with into the latched
    /// pose's camera frame.
    pub late_from_built: Mat3,
    /// The background's `ned_from_camera` at the latch.
    pub ned_from_camera: Mat3,
}

impl LateLatch {
    /// How far the latch moves a label anchored at `anchor` in a `width` x `height` view
    /// of focal length `focal_px`: whole pixels (`shaders/quads.wgsl` does the same sum).
    #[must_use]
    pub fn shift(&self, anchor: Vec2, width: f32, height: f32, focal_px: f32) -> Vec2 {
        let c = 0.5 * Vec2::new(width, height);
        let ray = Vec3::new(1.0, (anchor.x - c.x) / focal_px, (anchor.y - c.y) / focal_px);
        let r = self.late_from_built * ray;
        if r.x <= 1e-6 {
            return Vec2::ZERO;
        }
        let moved = c + focal_px * Vec2::new(r.y, r.z) / r.x;
        (moved - anchor).round()
    }
}

impl Scene {
    /// This frame as `latch` leaves it: the definition the GPU's late latch follows in
    /// its shaders, and what the CPU reference draws for a latched frame.
    #[must_use]
    pub fn latched(&self, latch: &LateLatch) -> Self {
        let mut scene = self.clone();
        scene.background.ned_from_camera = latch.ned_from_camera;
        let (w, h, f) = (self.width_px as f32, self.height_px as f32, self.background.focal_px);
        for q in scene.quads.iter_mut().filter(|q| q.follows_view == 1) {
            let d = latch.shift(Vec2::from_array(q.anchor), w, h, f);
            for p in [&mut q.a, &mut q.b, &mut q.anchor] {
                *p = (Vec2::from_array(*p) + d).to_array();
            }
        }
        scene
    }
}

/// One frame's draw list.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// Target width, pixels.
    pub width_px: u32,
    /// Target height, pixels.
    pub height_px: u32,
    /// What lies behind.
    pub background: Background,
    /// The simulated world's models, drawn with depth over the background and with its
    /// pose (`background.ned_from_camera`), under the quads. Empty when the truth is
    /// not known. The CPU reference does not draw them.
    pub models: Vec<ModelInstance>,
    /// Drawn in order over the background and the models.
    pub quads: Vec<Quad>,
    /// Where anything is drawn; outside it the target is one colour (the viewer's
    /// panels). `None`: the whole target.
    pub clip: Option<Clip>,
}

/// The part of the target a scene draws into.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clip {
    /// Top-left corner, pixels.
    pub min: [u32; 2],
    /// Bottom-right corner (exclusive), pixels.
    pub max: [u32; 2],
    /// The colour outside (opaque).
    pub outside: Rgba,
}

/// The background colour seen along a ray whose elevation above the horizontal has sine
/// `sin_elevation`, with the visible horizon at a dip whose sine is `sin_dip`: the one
/// definition both renderers follow (`shaders/background.wgsl` mirrors it line by line).
/// Sky above the horizon, ground or sea below, each an eased gradient.
#[must_use]
pub fn sky_color(sin_elevation: f32, sin_dip: f32) -> [f32; 3] {
    const HORIZON: [f32; 3] = [0.78, 0.85, 0.92];
    const ZENITH: [f32; 3] = [0.22, 0.42, 0.72];
    const SHORE: [f32; 3] = [0.36, 0.40, 0.36];
    const NADIR: [f32; 3] = [0.12, 0.16, 0.13];
    let s = sin_elevation + sin_dip;
    let mix = |a: [f32; 3], b: [f32; 3], t: f32| {
        let t = t * (2.0 - t);
        [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
    };
    if s >= 0.0 {
        mix(HORIZON, ZENITH, (s / 0.6).clamp(0.0, 1.0))
    } else {
        mix(SHORE, NADIR, (-s / 0.3).clamp(0.0, 1.0))
    }
}

/// One vertex of a model: position and normal in the model's glTF frame (metres, +Y
/// up), and its material's base colour (sRGB-encoded, straight alpha).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct MeshVertex {
    /// Position, metres.
    pub position: [f32; 3],
    /// Unit normal.
    pub normal: [f32; 3],
    /// Base colour.
    pub color: [f32; 4],
}

/// A model as triangles.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Its name (the file stem).
    pub name: String,
    /// Vertices.
    pub vertices: Vec<MeshVertex>,
    /// Triangles, three indices each.
    pub indices: Vec<u32>,
    /// Height of its highest vertex above its base, metres (where the anchor goes).
    pub top_m: f32,
}

/// One model placed in the world, relative to the eye.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct ModelInstance {
    /// Rotates (and scales) glTF model axes into NED: columns are the model's +X, +Y,
    /// +Z in NED.
    pub ned_from_model: [[f32; 3]; 3],
    /// The model's origin (its base) in the eye's NED frame, metres.
    pub origin_ned_m: [f32; 3],
    /// Which mesh of the library.
    pub model: u32,
}
