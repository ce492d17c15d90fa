//! The camera of video see-through (issue 16): what a `--camera` names, a camera frame
//! on the session clock, the image motion between frames ([`motion`]) and the simulated
//! camera ([`sim`]). Capture and encoding (GStreamer) live in `sightline-camera`, behind
//! the binary's `camera` feature; everything here needs no codec.
//!
//! Time: a frame's time is its **arrival** on the session clock (DESIGN.md's Time rule:
//! a receive time). The profile's `[latency] camera_ms` is arrival minus mid-exposure, so
//! the moment a frame shows is `t_s - camera_ms / 1000`, for every kind of source.

pub mod feed;

use std::path::PathBuf;

/// Where camera frames come from (`--camera`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CameraSpec {
    /// A V4L2 device (`v4l2:/dev/video0`): any webcam or capture card.
    V4l2(PathBuf),
    /// A recorded video (`file:clip.mkv`), played in the session log's time.
    File(PathBuf),
    /// Any GStreamer source pipeline (`gst:videotestsrc is-live=true`); Sightline
    /// appends its own conversion and sink.
    Gst(String),
    /// A folder of PNGs (`dir:frames/`), looped at a fixed rate, unrelated to sensor time.
    Dir(PathBuf),
    /// The simulated camera: the simulated world as the rig's camera sees it.
    Sim,
}

/// Why a `--camera` value names no camera.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum SpecError {
    /// No known kind before the colon.
    #[error("camera {0:?}: expected v4l2:/dev/videoN, file:PATH, gst:PIPELINE, dir:PATH or sim")]
    Kind(String),
    /// A kind with nothing after its colon.
    #[error("camera {0:?}: nothing after the colon")]
    Empty(String),
}

impl std::str::FromStr for CameraSpec {
    type Err = SpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "sim" {
            return Ok(Self::Sim);
        }
        let Some((kind, rest)) = s.split_once(':') else {
            return Err(SpecError::Kind(s.to_owned()));
        };
        if rest.trim().is_empty() {
            return Err(SpecError::Empty(s.to_owned()));
        }
        Ok(match kind {
            "v4l2" => Self::V4l2(rest.into()),
            "file" => Self::File(rest.into()),
            "gst" => Self::Gst(rest.to_owned()),
            "dir" => Self::Dir(rest.into()),
            _ => return Err(SpecError::Kind(s.to_owned())),
        })
    }
}

impl std::fmt::Display for CameraSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::V4l2(p) => write!(f, "v4l2:{}", p.display()),
            Self::File(p) => write!(f, "file:{}", p.display()),
            Self::Gst(p) => write!(f, "gst:{p}"),
            Self::Dir(p) => write!(f, "dir:{}", p.display()),
            Self::Sim => f.write_str("sim"),
        }
    }
}

/// The event a session log carries at the session time of a video's first frame's
/// arrival: `camera-start <file> [<first_frame_s>]` (the video beside the log; its frame
/// at presentation time `pts` arrived at that time plus `pts`). Where the event could
/// only be written after its moment (a recorder writes events in time order, after the
/// samples already written), `first_frame_s` gives the moment itself.
pub const CAMERA_START_EVENT: &str = "camera-start";

/// Where frames become a video (`sightline-camera`'s `VideoWriter`: VP8 in Matroska).
pub trait FrameSink: Send {
    /// The next frame, RGBA8 at the size the sink was made for, presented at `pts_s`.
    fn push(&mut self, rgba: Vec<u8>, pts_s: f64) -> Result<(), String>;
    /// End the video and wait until it is complete: the frames written.
    fn finish(self: Box<Self>) -> Result<u64, String>;
}

/// Makes a [`FrameSink`] at a path, `width` × `height` at a nominal `fps` — what a
/// recorder calls once it knows the size (the binary's `camera` feature provides one).
pub type SinkMaker = std::sync::Arc<
    dyn Fn(&std::path::Path, u32, u32, f64) -> Result<Box<dyn FrameSink>, String> + Send + Sync,
>;

/// The session time of the first `camera-start` event in the log at `path` naming a
/// file whose name is `video`'s (any folder), or any `camera-start` where `video` is
/// `None`.
pub fn camera_start_in_log(
    path: &std::path::Path,
    video: Option<&std::path::Path>,
) -> Result<Option<f64>, crate::log::LogError> {
    use crate::{Sample, source::Source as _};
    let mut log = crate::source::LogSource::open(path, crate::source::Pace::AsFastAsPossible)?;
    let name = video.and_then(std::path::Path::file_name);
    while let Some(next) = log.next_blocking() {
        let Ok(timed) = next else { continue };
        if let Sample::Event(e) = &timed.sample
            && e.kind == CAMERA_START_EVENT
        {
            // `<file> [<T>]`: the last word is T where it is a time (a file's name may
            // hold spaces).
            let args = e.args.trim();
            let (file, given) = match args.rsplit_once(' ') {
                Some((f, t)) => match t.parse::<f64>() {
                    Ok(t) if t.is_finite() => (f.trim_end(), Some(t)),
                    _ => (args, None),
                },
                None => (args, None),
            };
            if name.is_none_or(|n| std::path::Path::new(file).file_name() == Some(n)) {
                return Ok(Some(given.unwrap_or(timed.t_s)));
            }
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_print_back() {
        for s in
            ["v4l2:/dev/video0", "file:a b.mkv", "gst:videotestsrc is-live=true", "dir:f/", "sim"]
        {
            let spec: CameraSpec = s.parse().expect(s);
            assert_eq!(spec.to_string(), s);
        }
        assert_eq!("file:x.mkv".parse(), Ok(CameraSpec::File("x.mkv".into())));
        assert!(matches!("rtsp://cam".parse::<CameraSpec>(), Err(SpecError::Kind(_))));
        assert!(matches!("webcam".parse::<CameraSpec>(), Err(SpecError::Kind(_))));
        assert!(matches!("gst: ".parse::<CameraSpec>(), Err(SpecError::Empty(_))));
    }

    #[test]
    fn a_camera_start_is_found_by_its_videos_name_at_its_given_time() {
        let dir = std::env::temp_dir().join(format!("sightline-camstart-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let log = dir.join("s.log");
        let mut w = crate::log::LogWriter::create(&log, &[("source", "test")]).expect("log");
        w.write(3.0, "event", "camera-start my clip.mkv 1.25").expect("write");
        w.write(4.0, "event", "camera-start other.mkv").expect("write");
        w.finish().expect("finish");
        let found = |v: Option<&str>| {
            camera_start_in_log(&log, v.map(std::path::Path::new)).expect("reads")
        };
        assert_eq!(found(Some("elsewhere/my clip.mkv")), Some(1.25));
        assert_eq!(found(Some("other.mkv")), Some(4.0));
        assert_eq!(found(None), Some(1.25));
        assert_eq!(found(Some("none.mkv")), None);
        std::fs::remove_dir_all(&dir).ok();
    }
}
