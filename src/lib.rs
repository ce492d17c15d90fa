//! Sightline: a motion-stabilized outdoor augmented-reality viewer, after Azuma, Hoff,
//! Neely and Sarfaty, *A Motion-Stabilized Outdoor Augmented Reality System* (IEEE VR
//! 1999). See `ARCHITECTURE.md` for the modules and how data flows between them.
//!
//! The layers below `render` (`geo`, `attitude`, `camera`, `landmarks`, `layout`, `text`)
//! know nothing of windows, GPUs or egui and are usable as a library.

pub mod app;
pub mod attitude;
pub mod calib;
pub mod camera;
pub mod display;
pub mod eval;
pub mod frame;
pub mod fusion;
pub mod geo;
pub mod headless;
pub mod landmarks;
pub mod layout;
pub mod live;
pub mod pacing;
pub mod params;
pub mod plot;
pub mod profile;
pub mod render;
pub mod sensors;
pub mod text;
pub mod ui;
pub mod world;
