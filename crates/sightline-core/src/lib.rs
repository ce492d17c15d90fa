//! Sightline's core: everything of a motion-stabilized outdoor AR viewer (after Azuma,
//! Hoff, Neely and Sarfaty, *A Motion-Stabilized Outdoor Augmented Reality System*, IEEE
//! VR 1999) that needs no GPU, window, GUI or command line — geodesy, attitude math, the
//! calibration profile, the pinhole camera, landmarks and label layout, sensors and
//! sources, the hybrid tracker, calibration, evaluation, plots and the live session.
//!
//! A server, a batch job or another language can use it without pulling a GPU stack: its
//! manifest names no wgpu, winit, egui or clap, and `sightline-render` and
//! `sightline-viewer` sit on top of it (ARCHITECTURE.md).

pub mod attitude;
pub mod bound;
pub mod camera;
pub mod fonts;
pub mod geo;
pub mod geoid;
pub mod image;
pub mod landmarks;
pub mod layout;
pub mod linalg;
pub mod params;
pub mod plot;
pub mod profile;
pub mod rng;
pub mod sun;
pub mod terrain;

/// What a caught panic said (its `&str` or `String` payload), or "a panic".
#[must_use]
pub fn panic_text(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic".to_owned())
}
