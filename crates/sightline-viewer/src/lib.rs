//! Sightline's viewer: the displays (HMD, handheld, monitor) and the [`display::Composer`]
//! that lays labels drawn with the tracked pose over the world drawn with the true one;
//! the egui panel and plots and [`ui::Viewer`], one frame of the whole view; the winit
//! [`window`]; frame [`pacing`].
//!
//! Depends on `sightline-core` (the live session) and `sightline-render` (scenes and
//! the wgpu renderer); knows nothing of the command line.

pub mod display;
pub mod frames;
pub mod pacing;
pub mod session;
pub mod ui;
pub mod window;
