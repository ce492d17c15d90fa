//! Display configurations (`--display hmd|handheld|monitor`) and the composition of one
//! view: the labels laid out with the TRACKED pose over the world drawn with the TRUE
//! pose (when the truth is known), as the window, headless frames and `replay --frames`
//! all draw it. Knows frames, the world and the camera; knows nothing of windows or egui.

use glam::{DQuat, Mat3};

use sightline_core::camera::{Camera, View};
use sightline_core::geo::{self, Geodetic, LocalNed};
use sightline_core::landmarks::{LandmarkDb, ViewQuery};
use sightline_core::terrain::HorizonWorker;
use sightline_render::overlay::{HudText, LabelRecord, OverlayBuilder, OverlayStyle};
use sightline_render::scene::{BackgroundKind, Scene};
use sightline_render::world::{ModelLibrary, ModelSite, WorldView};

/// How the view is shown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DisplayKind {
    /// Optical see-through HMD: black background (transparent on such a display),
    /// high-contrast labels, fullscreen, the HMD's field of view; the world is the real
    /// one, so no models are drawn.
    Hmd,
    /// A handheld camera: its field of view, over its picture (an image-sequence
    /// folder) or, without one, the simulated world.
    Handheld,
    /// The demo for groups: large labels, the panel and the plots, the simulated world
    /// when the truth is known.
    #[default]
    Monitor,
}

sightline_core::choices!(DisplayKind {
    Hmd => "hmd",
    Handheld => "handheld",
    Monitor => "monitor",
});

/// What a display kind implies; every field states its unit and default.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::struct_excessive_bools)] // independent switches, each named
pub struct DisplayConfig {
    /// Which display.
    pub kind: DisplayKind,
    /// Horizontal field of view, degrees (HMD 30: a monocular see-through display of the
    /// paper's V-Cap class; handheld and monitor 40, the paper's figures).
    pub hfov_deg: f64,
    /// Start fullscreen (HMD: yes).
    pub fullscreen: bool,
    /// Show the panel at start (monitor: yes).
    pub panel: bool,
    /// Show the live plots at start (monitor: yes).
    pub plots: bool,
    /// Draw the simulated world when the truth is known (not on an HMD).
    pub world: bool,
    /// The frame's look.
    pub style: OverlayStyle,
}

impl DisplayConfig {
    /// The defaults of `kind`.
    #[must_use]
    pub fn new(kind: DisplayKind) -> Self {
        let mut style = OverlayStyle::default();
        match kind {
            DisplayKind::Hmd => {
                style.background = BackgroundKind::Black;
                style.name_px = 20.0;
                style.detail_px = 15.0;
                Self {
                    kind,
                    hfov_deg: 30.0,
                    fullscreen: true,
                    panel: false,
                    plots: false,
                    world: false,
                    style,
                }
            }
            DisplayKind::Handheld => Self {
                kind,
                hfov_deg: 40.0,
                fullscreen: false,
                panel: false,
                plots: false,
                world: true,
                style,
            },
            DisplayKind::Monitor => {
                style.name_px = 22.0;
                style.detail_px = 15.0;
                Self {
                    kind,
                    hfov_deg: 40.0,
                    fullscreen: false,
                    panel: true,
                    plots: true,
                    world: true,
                    style,
                }
            }
        }
    }
}

/// One view's inputs: where the system thinks it looks from, and the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewPose {
    /// Tracked `ned_from_sensor`, predicted to display time (the labels).
    pub displayed: DQuat,
    /// The position the system uses (GPS).
    pub position: Geodetic,
    /// True orientation and position (the world), where known.
    pub truth: Option<(DQuat, Geodetic)>,
    /// The tracker's registration bound for the labels, where a tracker drew them.
    pub bound: Option<sightline_core::bound::Bound>,
}

/// Builds views: the frame builder, the world's placement and the models.
#[derive(Debug)]
pub struct Composer {
    /// Labels, HUD.
    pub builder: OverlayBuilder,
    /// The models.
    pub models: ModelLibrary,
    /// Draw the world when the truth is known.
    pub world: bool,
    /// Model scale (1: true size).
    pub model_scale: f64,
    /// The terrain's horizon, built on its own thread as the position moves (`--dem`).
    pub terrain: Option<HorizonWorker>,
    /// Wait for the first horizon rather than draw without it (headless frames).
    pub terrain_wait: bool,
    placed: WorldView,
    /// The landmarks in the world's range this frame (scratch).
    in_range: Vec<u32>,
}

impl Composer {
    /// A composer with this look and these models.
    #[must_use]
    pub fn new(style: OverlayStyle, models: ModelLibrary, world: bool) -> Self {
        Self {
            builder: OverlayBuilder::new(style),
            models,
            world,
            model_scale: 1.0,
            terrain: None,
            terrain_wait: false,
            placed: WorldView::default(),
            in_range: Vec::new(),
        }
    }

    /// Compose one view into `scene`: labels with the tracked pose; sky, ground and
    /// models with the true pose where it is known (else the sky follows the tracked
    /// pose and there are no models).
    #[allow(clippy::too_many_arguments)]
    pub fn compose(
        &mut self,
        db: &LandmarkDb,
        camera: Camera,
        pose: &ViewPose,
        hud: &HudText,
        dt_s: f32,
        scene: &mut Scene,
        labels: Option<&mut Vec<LabelRecord>>,
    ) {
        let view = View::new(pose.position, pose.displayed, camera);
        if let Some(t) = &mut self.terrain {
            let latest = t.update(&pose.position).cloned();
            self.builder.horizon =
                if latest.is_none() && self.terrain_wait { t.wait().cloned() } else { latest };
        }
        self.builder.bound = pose.bound;
        self.builder.build(&view, db, hud, dt_s, scene, labels);
        scene.models.clear();
        if let (true, Some((true_q, true_pos))) = (self.world, pose.truth) {
            let k = self.builder.style.refraction_k;
            scene.background.ned_from_camera = Mat3::from_quat(true_q.as_quat());
            scene.background.horizon_dip_rad = geo::horizon_dip_rad(true_pos.height_m, k) as f32;
            if scene.background.kind == BackgroundKind::Sky {
                let eye = LocalNed::new(true_pos);
                // The models of what lies within range (read in place: nothing copied).
                let max_range_m = self.builder.style.max_range_m;
                self.in_range.clear();
                db.query(&ViewQuery::around(&true_pos, 0.0, max_range_m), &mut self.in_range);
                let sites = self.in_range.iter().map(|&i| ModelSite {
                    class: db.class(i),
                    model: db.model(i),
                    position: db.position(i),
                });
                self.placed.place(
                    &self.models,
                    sites,
                    &eye,
                    self.builder.style.max_range_m,
                    self.model_scale,
                );
                scene.models.extend_from_slice(&self.placed.instances);
            }
        }
    }
}

pub use sightline_sensors::video::feed::{Arrival, CameraFeed, CameraImage};
pub use sightline_sim::feed::SimFeed;

/// Why the camera folder cannot be shown.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A rate that is not one.
    #[error("camera rate {0}: must lie in (0, 240] frames per second")]
    Rate(f64),
    /// The folder could not be read (or its thread started).
    #[error("{path}: {source}")]
    Folder {
        /// The folder.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// No PNG in it.
    #[error("{0}: no PNG images")]
    Empty(String),
}

/// The handheld camera as an image-sequence folder: its PNGs in name order, decoded on
/// a thread of their own (`sightline-camera`) and shown at a fixed rate, looping. A file
/// that does not decode is skipped and counted, the rest go on.
pub struct ImageSequence {
    rx: std::sync::mpsc::Receiver<CameraImage>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    /// Files that did not decode (shared with the thread).
    pub bad_files: std::sync::Arc<std::sync::atomic::AtomicU64>,
    /// How many files the folder has.
    pub files: usize,
}

impl ImageSequence {
    /// Start showing `dir`'s PNGs at `fps`.
    pub fn start(dir: &std::path::Path, fps: f64) -> Result<Self, CameraError> {
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
            return Err(CameraError::Rate(fps));
        }
        let folder = |source| CameraError::Folder { path: dir.display().to_string(), source };
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .map_err(folder)?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
            .collect();
        paths.sort();
        if paths.is_empty() {
            return Err(CameraError::Empty(dir.display().to_string()));
        }
        let files = paths.len();
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let bad_files = std::sync::Arc::new(AtomicU64::new(0));
        let (stop2, bad2) = (std::sync::Arc::clone(&stop), std::sync::Arc::clone(&bad_files));
        std::thread::Builder::new()
            .name("sightline-camera".into())
            .spawn(move || {
                let period = std::time::Duration::from_secs_f64(1.0 / fps);
                let mut due = std::time::Instant::now();
                let mut index = 0;
                while !stop2.load(Ordering::Relaxed) {
                    let k = index % paths.len();
                    index += 1;
                    let Ok((width, height, rgba)) = sightline_render::read_png(&paths[k]) else {
                        bad2.fetch_add(1, Ordering::Relaxed);
                        if bad2.load(Ordering::Relaxed) as usize >= paths.len()
                            && index >= paths.len()
                        {
                            std::thread::sleep(period);
                        }
                        continue;
                    };
                    std::thread::sleep(due.saturating_duration_since(std::time::Instant::now()));
                    due += period;
                    let image =
                        CameraImage { width, height, rgba, index: k, arrival: Arrival::Untimed };
                    if tx.send(image).is_err() {
                        break;
                    }
                }
            })
            .map_err(folder)?;
        Ok(Self { rx, stop, bad_files, files })
    }

    /// The newest picture since the last call, if any.
    #[must_use]
    pub fn latest(&self) -> Option<CameraImage> {
        let mut newest = None;
        while let Ok(image) = self.rx.try_recv() {
            newest = Some(image);
        }
        newest
    }
}

impl CameraFeed for ImageSequence {
    fn latest(&mut self, _now_s: f64) -> Option<CameraImage> {
        ImageSequence::latest(self)
    }

    fn status(&self) -> String {
        let bad = self.bad_files.load(std::sync::atomic::Ordering::Relaxed);
        format!("an image folder of {} files ({bad} did not decode), looped", self.files)
    }
}

impl Drop for ImageSequence {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        // Unblock a send waiting on the full channel.
        while self.rx.try_recv().is_ok() {}
    }
}
