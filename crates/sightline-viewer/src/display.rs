//! Display configurations (`--display hmd|handheld|monitor`) and the composition of one
//! view: the labels laid out with the TRACKED pose over the world drawn with the TRUE
//! pose (when the truth is known), as the window, headless frames and `replay --frames`
//! all draw it. Knows frames, the world and the camera; knows nothing of windows or egui.

use glam::{DQuat, Mat3};

use sightline_core::camera::{Camera, View};
use sightline_core::geo::{self, Geodetic, LocalFrame};
use sightline_core::landmarks::LandmarkDb;
use sightline_render::overlay::{FrameBuilder, FrameStyle, HudText, LabelRecord};
use sightline_render::scene::{BackgroundKind, Scene};
use sightline_render::world::{ModelLibrary, WorldView};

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
    pub style: FrameStyle,
}

impl DisplayConfig {
    /// The defaults of `kind`.
    #[must_use]
    pub fn new(kind: DisplayKind) -> Self {
        let mut style = FrameStyle::default();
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
}

/// Builds views: the frame builder, the world's placement and the models.
#[derive(Debug)]
pub struct Composer {
    /// Labels, HUD.
    pub builder: FrameBuilder,
    /// The models.
    pub models: ModelLibrary,
    /// Draw the world when the truth is known.
    pub world: bool,
    /// Model scale (1: true size).
    pub model_scale: f64,
    placed: WorldView,
}

impl Composer {
    /// A composer with this look and these models.
    #[must_use]
    pub fn new(style: FrameStyle, models: ModelLibrary, world: bool) -> Self {
        Self {
            builder: FrameBuilder::new(style),
            models,
            world,
            model_scale: 1.0,
            placed: WorldView::default(),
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
        self.builder.build(&view, db, hud, dt_s, scene, labels);
        scene.models.clear();
        if let (true, Some((true_q, true_pos))) = (self.world, pose.truth) {
            let k = self.builder.style.refraction_k;
            scene.background.ned_from_camera = Mat3::from_quat(true_q.as_quat());
            scene.background.horizon_dip_rad = geo::horizon_dip_rad(true_pos.height_m, k) as f32;
            if scene.background.kind == BackgroundKind::Sky {
                let eye = LocalFrame::new(true_pos);
                self.placed.place(
                    &self.models,
                    db.landmarks(),
                    &eye,
                    self.builder.style.max_range_m,
                    self.model_scale,
                );
                scene.models.extend_from_slice(&self.placed.instances);
            }
        }
    }
}

/// Why [`write_log_frames`] stopped.
#[derive(Debug, thiserror::Error)]
pub enum FramesError {
    /// The folder could not be made.
    #[error("creating {path}: {source}")]
    Folder {
        /// The folder.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The log could not be read.
    #[error(transparent)]
    Log(#[from] sightline_core::sensors::log::LogError),
    /// A frame could not be rendered or written.
    #[error(transparent)]
    Render(#[from] sightline_render::RenderError),
    /// The bundled models did not load.
    #[error(transparent)]
    Models(#[from] sightline_render::world::WorldError),
    /// A PNG could not be written.
    #[error(transparent)]
    Image(#[from] sightline_core::image::ImageError),
}

/// What [`write_log_frames`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct FramesSummary {
    /// Frames written.
    pub frames: u64,
    /// Of those, drawn with the truth (the world and the true pose behind the labels).
    pub with_truth: u64,
    /// Lines of the log that did not decode.
    pub bad_lines: u64,
    /// The renderer.
    pub adapter: String,
}

/// Render a log's view headless at the display rate into `dir` (`frame-00000.png`,
/// ...): the tracker as `replay` runs it, each frame predicted to its display time,
/// the labels with that pose over the world drawn with the log's truth at the same
/// moment (slerped between truth samples) — the figures' and tests' frames. At most
/// `max_frames`, from `start_s` seconds into the log.
#[allow(clippy::too_many_arguments)]
pub fn write_log_frames(
    log: &std::path::Path,
    dir: &std::path::Path,
    tracker: sightline_core::fusion::TrackerConfig,
    mode: sightline_core::fusion::Mode,
    site: &sightline_core::landmarks::LandmarkSet,
    display: &DisplayConfig,
    size: (u32, u32),
    rate_hz: f64,
    start_s: f64,
    max_frames: u64,
    on_error: &mut dyn FnMut(&sightline_core::sensors::log::LogError),
) -> Result<FramesSummary, FramesError> {
    use sightline_core::sensors::Sample;
    use sightline_core::sensors::log::LogReader;
    std::fs::create_dir_all(dir).map_err(|source| FramesError::Folder {
        path: dir.display().to_string(),
        source,
    })?;
    let mut gpu = sightline_render::Offscreen::new()?;
    let models = ModelLibrary::bundled()?;
    gpu.set_models(&models.meshes);
    let mut composer = Composer::new(display.style.clone(), models, display.world);
    let db = LandmarkDb::new(site.landmarks.clone());
    let camera = Camera {
        width_px: size.0,
        height_px: size.1,
        hfov_rad: display.hfov_deg.to_radians(),
    };
    let fallback = site
        .default_standpoint()
        .map_or_else(|| Geodetic::from_degrees(0.0, 0.0, 0.0), |s| s.position);
    let mut reader = LogReader::open(log)?;
    let mut tracker = sightline_core::fusion::Tracker::new(tracker);
    tracker.set_mode(mode);
    let mut clock = sightline_core::fusion::replay::FrameClock::new(rate_hz);
    let period = 1.0 / rate_hz;
    // Frames wait for the truth of their display time (as eval scores them).
    let mut matcher = sightline_core::eval::TruthMatcher::default();
    let mut matched = Vec::new();
    let mut has_truth = false;
    let mut summary = FramesSummary {
        frames: 0,
        with_truth: 0,
        bad_lines: 0,
        adapter: gpu.adapter.clone(),
    };
    let mut scene = Scene::empty();
    let mut draw = |pose: ViewPose, summary: &mut FramesSummary| -> Result<(), FramesError> {
        let hud = HudText {
            mode: mode.name().to_uppercase(),
            status: log.display().to_string(),
        };
        composer.compose(&db, camera, &pose, &hud, period as f32, &mut scene, None);
        let rgba = gpu.render_rgba(&scene, &composer.builder.text)?;
        let path = dir.join(format!("frame-{:05}.png", summary.frames));
        sightline_render::write_png(&path, size.0, size.1, &rgba)?;
        summary.frames += 1;
        summary.with_truth += u64::from(pose.truth.is_some());
        Ok(())
    };
    while let Some(item) = reader.next_sample() {
        if summary.frames >= max_frames {
            break;
        }
        let (t, sample) = match item {
            Ok((_, t, s)) => (t, s),
            Err(e) => {
                summary.bad_lines += 1;
                on_error(&e);
                continue;
            }
        };
        while let Some(render_t) = clock.next_before(t) {
            let e = tracker.estimate();
            let t_display_s = render_t + period;
            if e.t_s.is_finite() && t_display_s >= start_s {
                let frame = sightline_core::eval::DisplayFrame {
                    t_display_s,
                    q: e.predict(t_display_s),
                    position: Some(e.position.unwrap_or(fallback)),
                };
                if has_truth {
                    matcher.frame(frame);
                } else {
                    // A log without truth (so far): drawn at once, the sky following
                    // the tracked pose.
                    let pose = ViewPose {
                        displayed: frame.q,
                        position: e.position.unwrap_or(fallback),
                        truth: None,
                    };
                    draw(pose, &mut summary)?;
                }
            }
        }
        if let Sample::Truth(truth) = &sample {
            has_truth = true;
            matched.clear();
            matcher.truth(t, truth.ned_from_sensor, truth.position, &mut matched);
            for m in &matched {
                if summary.frames >= max_frames {
                    break;
                }
                let position = m.frame.position.unwrap_or(fallback);
                let pose = ViewPose {
                    displayed: m.frame.q,
                    position,
                    truth: Some((m.true_q, m.true_position.unwrap_or(position))),
                };
                draw(pose, &mut summary)?;
            }
        }
        tracker.push(t, &sample);
    }
    Ok(summary)
}

/// One picture of the handheld camera.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Tightly packed RGBA8, sRGB-encoded.
    pub rgba: Vec<u8>,
    /// Which file of the folder (0, 1, ...).
    pub index: usize,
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
    pub fn start(dir: &std::path::Path, fps: f64) -> Result<Self, String> {
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
            return Err(format!(
                "camera rate {fps}: must lie in (0, 240] frames per second"
            ));
        }
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .map_err(|e| format!("{}: {e}", dir.display()))?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
            .collect();
        paths.sort();
        if paths.is_empty() {
            return Err(format!("{}: no PNG images", dir.display()));
        }
        let files = paths.len();
        let (tx, rx) = std::sync::mpsc::sync_channel(1);
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let bad_files = std::sync::Arc::new(AtomicU64::new(0));
        let (stop2, bad2) = (
            std::sync::Arc::clone(&stop),
            std::sync::Arc::clone(&bad_files),
        );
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
                    let image = CameraImage {
                        width,
                        height,
                        rgba,
                        index: k,
                    };
                    if tx.send(image).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| e.to_string())?;
        Ok(Self {
            rx,
            stop,
            bad_files,
            files,
        })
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

impl Drop for ImageSequence {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        // Unblock a send waiting on the full channel.
        while self.rx.try_recv().is_ok() {}
    }
}
