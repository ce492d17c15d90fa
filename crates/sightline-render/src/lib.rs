//! Sightline's renderer. A frame is plain data — a [`scene::Scene`]: background, quads
//! (boxes, glyphs, lines) and model instances — built from the core's view, landmarks
//! and layout ([`overlay`]: labels, leader lines, HUD; [`world`]: the landmarks' glTF
//! models placed around the eye), and drawn by the wgpu [`Renderer`] into any texture
//! view (a window's surface or [`Offscreen`]) or by the tiny-skia reference ([`cpu`]).
//! [`headless`] renders one frame off-screen with its label records.
//!
//! Depends on `sightline-core`; knows nothing of windows, egui or the command line. The
//! wgpu renderer and the CPU reference take only the scene and the glyph atlas.

pub mod cpu;
mod gpu;
pub mod headless;
pub mod overlay;
pub mod scene;
pub mod text;
pub mod world;

pub use gpu::{
    DEPTH_FORMAT, OFFSCREEN_FORMAT, Offscreen, Overlay, RenderError, Renderer, SHADERS,
    padded_bytes_per_row,
};
pub use sightline_core::image::{read_png, write_png};
