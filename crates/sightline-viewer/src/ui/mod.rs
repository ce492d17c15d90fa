//! The egui side of the viewer: the panel (modes, filter and gains, live calibration,
//! playback, sensor status, frame timing, registration error), the live plots of
//! Figures 9–11, the sighting crosshair, and [`Viewer`] — one frame of the
//! whole view (session → pose → labels and world → panel) that the window and the
//! headless renderer both run. egui is drawn over our own pass, into the same target.
//!
//! Keys come through egui's input, so a window and a test drive it alike: Tab shows the
//! panel, 1 / 2 / 3 the modes (the paper's demonstration), Space records a sighting,
//! P pauses, F11 asks for fullscreen, F12 for a screenshot, Escape to quit.

mod headless;
mod painter;
mod panel;
mod plots;
mod recording;
mod viewer;

pub use headless::{HeadlessError, HeadlessViewer, key_press, raw_input, write_frames};
pub use painter::EguiPainter;
pub use panel::{PANEL_BACKDROP, PanelInfo, PanelState, UiAction, fonts, panel_ui};
pub use plots::{Series, plots_ui, strip_chart_ui};
pub use recording::VideoRecording;
pub use viewer::{Viewer, ViewerFrame, align_cursor};
