//! `sightline replay LOG --headless DIR`: a log's view rendered headless at the display
//! rate (`frame-00000.png`, ...) — the tracker as `replay` runs it, each frame predicted
//! to its display time, the labels drawn with that pose over the world drawn with the
//! log's truth at the same moment. The figures' and tests' frames.

use std::path::Path;

use sightline_core::camera::Camera;
use sightline_core::geo::Geodetic;
use sightline_core::landmarks::{LandmarkDb, LandmarkSet};
use sightline_render::overlay::HudText;
use sightline_render::scene::Scene;
use sightline_render::world::ModelLibrary;
use sightline_render::{Offscreen, RenderError};
use sightline_sensors::drive::{
    self, Context, DisplayFrame, FrameOptions, FrameTime, MatchedFrame,
};
use sightline_sensors::drive::{Record, Visitor};
use sightline_sensors::log::LogError;
use sightline_sensors::progress::Watch;
use sightline_tracker::{Mode, Tracker, TrackerConfig};

use crate::display::{Composer, DisplayConfig, ViewPose};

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
    Log(#[from] LogError),
    /// A frame could not be rendered.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The bundled models did not load.
    #[error(transparent)]
    Models(#[from] sightline_render::world::WorldError),
    /// A PNG could not be written.
    #[error(transparent)]
    Image(#[from] sightline_core::image::ImageError),
}

/// What to render.
#[derive(Clone, Debug)]
pub struct LogFrames<'a> {
    /// The session log.
    pub log: &'a Path,
    /// The folder the PNGs go into (made if missing; none: no PNGs, a video only).
    pub dir: Option<&'a Path>,
    /// The tracker.
    pub tracker: TrackerConfig,
    /// The mode drawn.
    pub mode: Mode,
    /// The landmarks.
    pub site: &'a LandmarkSet,
    /// The display.
    pub display: &'a DisplayConfig,
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// Display frames per second (each shown one frame after it is rendered).
    pub rate_hz: f64,
    /// Frames shown before this many seconds of the log are left out.
    pub start_s: f64,
    /// At most this many frames.
    pub max_frames: u64,
}

/// What [`write_log_frames`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct FramesSummary {
    /// The log.
    pub log: std::path::PathBuf,
    /// The folder, where PNGs were written.
    pub dir: Option<std::path::PathBuf>,
    /// Frames written.
    pub frames: u64,
    /// Of those, drawn with the truth (the world and the true pose behind the labels).
    pub with_truth: u64,
    /// Lines of the log that did not decode.
    pub bad_lines: u64,
    /// The renderer.
    pub adapter: String,
}

impl std::fmt::Display for FramesSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let log = self.log.display();
        let dir =
            self.dir.as_ref().map_or_else(|| "a video".to_owned(), |d| d.display().to_string());
        let (frames, truth, bad, on) =
            (self.frames, self.with_truth, self.bad_lines, &self.adapter);
        write!(
            f,
            "{log}: {frames} frames ({truth} with the truth's world) into {dir} on {on}; {bad} bad lines"
        )
    }
}

/// The frames being drawn, as the walk's visitor.
struct Drawing<'a> {
    job: &'a LogFrames<'a>,
    video: Option<&'a mut crate::ui::VideoRecording>,
    tracker: Tracker,
    gpu: Offscreen,
    composer: Composer,
    db: std::sync::Arc<LandmarkDb>,
    camera: Camera,
    fallback: Geodetic,
    scene: Scene,
    /// The true display's attitude in the sensors (the log's rig, where it says).
    seen: glam::DQuat,
    frames: u64,
    with_truth: u64,
}

impl Drawing<'_> {
    fn draw(&mut self, pose: &ViewPose) -> Result<(), FramesError> {
        let job = self.job;
        let hud =
            HudText { mode: job.mode.name().to_uppercase(), status: job.log.display().to_string() };
        let period = (1.0 / job.rate_hz) as f32;
        self.composer.compose(&self.db, self.camera, pose, &hud, period, &mut self.scene, None);
        let rgba = self.gpu.render_rgba(&self.scene, &self.composer.builder.text)?;
        if let Some(dir) = job.dir {
            let path = dir.join(format!("frame-{:05}.png", self.frames));
            sightline_render::write_png(&path, job.width_px, job.height_px, &rgba)?;
        }
        if let Some(video) = self.video.as_deref_mut() {
            let t = self.frames as f64 / job.rate_hz;
            video.push(&rgba, job.width_px, job.height_px, t, job.rate_hz);
        }
        self.frames += 1;
        self.with_truth += u64::from(pose.truth.is_some());
        Ok(())
    }
}

impl Visitor for Drawing<'_> {
    type Error = FramesError;

    fn frame(
        &mut self,
        time: FrameTime,
        context: &Context,
        to_match: &mut Vec<DisplayFrame>,
    ) -> Result<(), FramesError> {
        let e = self.tracker.estimate();
        let t_display_s = time.display_t_s;
        if self.done() || !(e.t_s.is_finite() && t_display_s >= self.job.start_s) {
            return Ok(());
        }
        let position = e.position.unwrap_or(self.fallback);
        let q = e.predict(t_display_s) * self.job.tracker.profile.alignment.sensor_from_display();
        let bound = Some(e.bound(t_display_s));
        if context.has_truth {
            // It waits for the truth of its display time (as eval scores it).
            to_match.push(DisplayFrame { run: 0, t_display_s, q, position: Some(position), bound });
            return Ok(());
        }
        // A log without truth (so far): drawn at once, the sky following the tracked
        // pose.
        self.draw(&ViewPose { displayed: q, position, truth: None, bound })
    }

    fn matched(&mut self, m: &MatchedFrame, _: &Context) -> Result<(), FramesError> {
        if self.done() {
            return Ok(());
        }
        let position = m.frame.position.unwrap_or(self.fallback);
        self.draw(&ViewPose {
            displayed: m.frame.q,
            position,
            truth: Some((m.true_q * self.seen, m.true_position.unwrap_or(position))),
            bound: m.frame.bound,
        })
    }

    fn record(&mut self, r: &Record<'_>, _: &Context) -> Result<(), FramesError> {
        self.tracker.push(r.t_s, r.sample);
        Ok(())
    }

    fn done(&self) -> bool {
        self.frames >= self.job.max_frames
    }
}

/// Render the frames of `job`; bad lines are told to `watch`, the walk goes on.
pub fn write_log_frames(
    job: &LogFrames<'_>,
    video: Option<&mut crate::ui::VideoRecording>,
    watch: &mut dyn Watch,
) -> Result<FramesSummary, FramesError> {
    if let Some(dir) = job.dir {
        std::fs::create_dir_all(dir)
            .map_err(|source| FramesError::Folder { path: dir.display().to_string(), source })?;
    }
    let mut gpu = Offscreen::new()?;
    let models = ModelLibrary::bundled()?;
    gpu.set_models(&models.meshes);
    let mut tracker = Tracker::new(job.tracker.clone());
    tracker.set_mode(job.mode);
    let camera = Camera {
        width_px: job.width_px,
        height_px: job.height_px,
        hfov_rad: job.display.hfov_deg.to_radians(),
    };
    let mut frames = Drawing {
        job,
        video,
        tracker,
        composer: Composer::new(job.display.style.clone(), models, job.display.world),
        db: job.site.db(),
        camera,
        fallback: job
            .site
            .default_standpoint()
            .map_or_else(|| Geodetic::from_degrees(0.0, 0.0, 0.0), |s| s.position),
        scene: Scene::empty(),
        // The rig's own display where the log says, else the profile's (taken as right,
        // as `eval` takes it).
        seen: sightline_calib::eval::DisplayModel::rig_of_log(job.log)
            .map_or_else(|| job.tracker.profile.alignment.sensor_from_display(), |d| d.0),
        frames: 0,
        with_truth: 0,
        gpu,
    };
    let options = FrameOptions { rate_hz: Some(job.rate_hz), display_latency_s: 1.0 / job.rate_hz };
    let walk = drive::walk(job.log, options, &mut frames, watch)?;
    Ok(FramesSummary {
        log: job.log.to_path_buf(),
        dir: job.dir.map(Path::to_path_buf),
        frames: frames.frames,
        with_truth: frames.with_truth,
        bad_lines: walk.bad_lines,
        adapter: frames.gpu.adapter.clone(),
    })
}
