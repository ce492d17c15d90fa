//! `--camera` (issue 16): what the viewer is asked to show under its labels, the
//! simulated camera's video (`simulate --camera-video`) and a video's image motion for
//! `calibrate --camera`. GStreamer sources and video files need the `camera` feature
//! (`sightline-camera`); `dir:` and `sim` need nothing.

use std::path::Path;

use anyhow::{Context as _, Result};
use sightline_sensors::video::CameraSpec;
use sightline_viewer::session::CameraRequest;

/// What a build without the feature says of a GStreamer source or a video file.
const NO_FEATURE: &str = "this sightline was built without its `camera` feature (GStreamer): \
     install Debian's libgstreamer1.0-dev and libgstreamer-plugins-base1.0-dev, then \
     cargo build --release --features camera";

/// The session time of a recorded video's first frame: `--camera-offset-s`, else the
/// log's `camera-start` event naming it.
fn video_start(video: &Path, log: Option<&Path>, offset_s: Option<f64>) -> Result<f64> {
    if let Some(s) = offset_s {
        return Ok(s);
    }
    let log = log.with_context(|| {
        format!(
            "camera file:{}: a recorded video plays in a session log's time: give the log, or --camera-offset-s",
            video.display()
        )
    })?;
    sightline_sensors::video::camera_start_in_log(log, Some(video))?.with_context(|| {
        format!(
            "{}: no `event camera-start {}` in it; give --camera-offset-s (the session time of the video's first frame)",
            log.display(),
            video.file_name().map_or_else(|| video.display().to_string(), |n| n.to_string_lossy().into_owned())
        )
    })
}

/// The viewer's camera for `spec` (`dir:` shown at `dir_fps`; a `file:` played in the
/// time of `log`, or from `offset_s`).
pub fn request(
    spec: &CameraSpec,
    dir_fps: f64,
    log: Option<&Path>,
    offset_s: Option<f64>,
) -> Result<CameraRequest> {
    match spec {
        CameraSpec::Dir(dir) => Ok(CameraRequest::Dir(dir.clone(), dir_fps)),
        CameraSpec::Sim => Ok(CameraRequest::Sim),
        CameraSpec::File(video) => {
            let start = video_start(video, log, offset_s)?;
            feed(spec, Some(start))
        }
        CameraSpec::V4l2(_) | CameraSpec::Gst(_) => feed(spec, None),
    }
}

#[cfg(feature = "camera")]
fn feed(spec: &CameraSpec, start_s: Option<f64>) -> Result<CameraRequest> {
    let capture = sightline_camera::Capture::start(spec, start_s)?;
    eprintln!("sightline: {}", sightline_sensors::video::feed::CameraFeed::status(&capture));
    Ok(CameraRequest::Feed(Box::new(capture)))
}

#[cfg(not(feature = "camera"))]
fn feed(spec: &CameraSpec, _start_s: Option<f64>) -> Result<CameraRequest> {
    anyhow::bail!("--camera {spec}: {NO_FEATURE}")
}

/// Whether this build can write and read video files.
pub fn check_feature(what: &str) -> Result<()> {
    anyhow::ensure!(cfg!(feature = "camera"), "{what}: {NO_FEATURE}");
    Ok(())
}

/// What writes videos in this build, if anything (the `camera` feature).
#[must_use]
#[cfg_attr(feature = "camera", allow(clippy::unnecessary_wraps))]
pub fn writer() -> Option<sightline_sensors::video::SinkMaker> {
    #[cfg(feature = "camera")]
    return Some(sightline_camera::sink_maker());
    #[cfg(not(feature = "camera"))]
    None
}

/// What writes videos, or why this build cannot (`what` asked for one).
pub fn video_maker(what: &str) -> Result<sightline_sensors::video::SinkMaker> {
    check_feature(what)?;
    writer().with_context(|| what.to_owned())
}

/// `simulate --camera-video`: the simulated camera's frames over the whole run of `rig`
/// into `video`. The frames written.
#[cfg(feature = "camera")]
pub fn write_sim_video(
    video: &Path,
    mut rig: sightline_sim::Rig,
    site: &sightline_core::landmarks::LandmarkSet,
) -> Result<u64> {
    use sightline_sim::camera::{CAMERA_START_S, SimCamera};
    let landmarks: Vec<_> = site.landmarks.iter().map(|l| l.position).collect();
    let camera = SimCamera::new(rig.params(), rig.eye(), &landmarks, CAMERA_START_S);
    let end_s = rig.duration_s();
    let (w, h) = (camera.camera.width_px, camera.camera.height_px);
    let mut writer = sightline_camera::VideoWriter::create(video, w, h, camera.fps)?;
    let mut k = 0;
    while camera.arrival_s(k) <= end_s {
        let frame = camera.frame(k, |t| rig.true_orientation_at(t));
        writer.push(frame.rgba, camera.arrival_s(k) - CAMERA_START_S)?;
        k += 1;
    }
    Ok(writer.finish()?)
}

/// `simulate --camera-video` without the feature (refused before the log is written).
#[cfg(not(feature = "camera"))]
pub fn write_sim_video(
    video: &Path,
    _rig: sightline_sim::Rig,
    _site: &sightline_core::landmarks::LandmarkSet,
) -> Result<u64> {
    check_feature(&format!("--camera-video {}", video.display()))?;
    Ok(0)
}

/// `calibrate --camera file:VIDEO`: the video's image motion on the session clock of
/// `log`.
pub fn calibration_input(
    spec: &CameraSpec,
    log: &Path,
    offset_s: Option<f64>,
) -> Result<sightline_calib::CameraInput> {
    let CameraSpec::File(video) = spec else {
        anyhow::bail!("calibrate --camera {spec}: a recorded video, file:PATH");
    };
    check_feature(&format!("calibrate --camera {spec}"))?;
    let start = video_start(video, Some(log), offset_s)?;
    motions(video, start)
}

#[cfg(feature = "camera")]
fn motions(video: &Path, start_s: f64) -> Result<sightline_calib::CameraInput> {
    let mut tracker = sightline_calib::camera::MotionTracker::new();
    let n = sightline_camera::decode_file(video, |pts, rgba, w, h| {
        tracker.push(start_s + pts, rgba, w, h);
    })?;
    let (width_px, _) =
        tracker.size.with_context(|| format!("{}: {n} frames, none usable", video.display()))?;
    Ok(sightline_calib::CameraInput { motions: tracker.motions, width_px })
}

#[cfg(not(feature = "camera"))]
fn motions(video: &Path, _start_s: f64) -> Result<sightline_calib::CameraInput> {
    anyhow::bail!("{}: {NO_FEATURE}", video.display())
}
