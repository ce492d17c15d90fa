//! Sightline's camera on GStreamer (issue 16): a `--camera` source into an appsink, each
//! frame stamped as it arrives there ([`Capture`], a [`CameraFeed`]); a recorded video
//! decoded in its own time ([`decode_file`]); and video written with an encoder Debian
//! ships, VP8 in Matroska ([`VideoWriter`]).
//!
//! Time (DESIGN.md's Time rule): a live source's frame time is its arrival at the
//! appsink, a receive time, stamped with the wall clock there ([`Arrival::Wall`]; the
//! viewer puts it on the session clock). A recorded video's frames arrived when it was
//! recorded: at the session time of its first frame (`event camera-start` in the log,
//! or `--camera-offset-s`) plus their presentation time ([`Arrival::Session`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::time::Duration;

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;
use gstreamer_video as gst_video;
use sightline_sensors::video::CameraSpec;
use sightline_sensors::video::feed::{Arrival, CameraFeed, CameraImage};

/// What Sightline appends to every source: RGBA into its sink.
const TAIL: &str = "videoconvert ! video/x-raw,format=RGBA ! appsink name=sightline_sink";

/// Why the camera does not run.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// GStreamer itself would not start.
    #[error("GStreamer: {0}")]
    Init(String),
    /// The pipeline could not be made (an unknown element, a bad description).
    #[error("camera {spec}: the pipeline {pipeline:?}: {why}")]
    Pipeline {
        /// The `--camera` value.
        spec: String,
        /// The pipeline tried.
        pipeline: String,
        /// What GStreamer said.
        why: String,
    },
    /// It would not start playing, or failed while it ran.
    #[error("camera {spec}: {why}")]
    Stream {
        /// The `--camera` value.
        spec: String,
        /// What GStreamer said, from which element.
        why: String,
    },
    /// Not a source this crate captures (`dir:` and `sim` are the viewer's own).
    #[error("camera {0}: not a GStreamer source (dir: and sim are the viewer's own)")]
    NotGstreamer(String),
    /// A file source with no time on the session clock.
    #[error(
        "camera {0}: a recorded video needs its start on the session clock: an `event camera-start` in the log, or --camera-offset-s"
    )]
    NoStart(String),
    /// A frame of the wrong size or format.
    #[error("camera {spec}: frame {index}: {why}")]
    Frame {
        /// The `--camera` value.
        spec: String,
        /// Which frame.
        index: u64,
        /// What was wrong.
        why: String,
    },
}

fn init() -> Result<(), CameraError> {
    gst::init().map_err(|e| CameraError::Init(e.to_string()))
}

/// A source's path, set on its element (`location`, `device`) rather than written into
/// the description (no quoting to get wrong).
type PathProperty = Option<(&'static str, PathBuf)>;

/// The pipeline description for `spec` (its source, then [`TAIL`]), with the path its
/// source element takes.
fn description(spec: &CameraSpec) -> Result<(String, PathProperty), CameraError> {
    Ok(match spec {
        CameraSpec::Gst(src) => (format!("{src} ! {TAIL}"), None),
        CameraSpec::V4l2(dev) => {
            (format!("v4l2src name=sightline_src ! {TAIL}"), Some(("device", dev.clone())))
        }
        CameraSpec::File(path) => (
            format!("filesrc name=sightline_src ! decodebin ! {TAIL}"),
            Some(("location", path.clone())),
        ),
        CameraSpec::Dir(_) | CameraSpec::Sim => {
            return Err(CameraError::NotGstreamer(spec.to_string()));
        }
    })
}

/// A pipeline ending in our appsink, which takes each frame as it comes (not held to the
/// pipeline's clock: a frame's time is its arrival, a recording's its own).
fn pipeline(spec: &CameraSpec) -> Result<(gst::Pipeline, gst_app::AppSink), CameraError> {
    init()?;
    let (desc, path) = description(spec)?;
    let bad =
        |why: String| CameraError::Pipeline { spec: spec.to_string(), pipeline: desc.clone(), why };
    let element = gst::parse::launch(&desc).map_err(|e| bad(e.to_string()))?;
    let pipeline = element
        .downcast::<gst::Pipeline>()
        .map_err(|_| bad("not a pipeline (give a source, without a sink)".into()))?;
    if let Some((property, path)) = path {
        let src = pipeline.by_name("sightline_src").ok_or_else(|| bad("no source".into()))?;
        src.set_property(property, path.to_string_lossy().as_ref());
    }
    let sink = pipeline
        .by_name("sightline_sink")
        .and_then(|e| e.downcast::<gst_app::AppSink>().ok())
        .ok_or_else(|| bad("no appsink".into()))?;
    sink.set_property("sync", false);
    Ok((pipeline, sink))
}

/// An RGBA frame out of a sample: tightly packed (rows copied past any stride), its
/// presentation time in seconds where the buffer carries one.
fn rgba_of(sample: &gst::Sample) -> Result<(u32, u32, Vec<u8>, Option<f64>), String> {
    let caps = sample.caps().ok_or("a frame without caps")?;
    let info = gst_video::VideoInfo::from_caps(caps).map_err(|e| e.to_string())?;
    if info.format() != gst_video::VideoFormat::Rgba {
        return Err(format!("format {:?}, not RGBA", info.format()));
    }
    let buffer = sample.buffer().ok_or("a sample without a buffer")?;
    let pts = buffer.pts().map(|t| t.nseconds() as f64 * 1e-9);
    let map = buffer.map_readable().map_err(|e| e.to_string())?;
    let (w, h) = (info.width(), info.height());
    let stride = info.stride()[0] as usize;
    let row = 4 * w as usize;
    if h == 0 || stride < row || map.len() < stride * (h as usize - 1) + row {
        return Err(format!("{} bytes for {w}x{h} at stride {stride}", map.len()));
    }
    let mut rgba = Vec::with_capacity(row * h as usize);
    for y in 0..h as usize {
        rgba.extend_from_slice(&map[y * stride..y * stride + row]);
    }
    Ok((w, h, rgba, pts))
}

/// What the bus says of a pipeline's end.
#[derive(Debug, PartialEq)]
enum BusSays {
    /// An element failed: what and where.
    Error(String),
    /// The stream ended.
    Eos,
}

/// The bus's error or end of stream, waiting up to `wait` for one.
fn bus_says(pipeline: &gst::Pipeline, wait: Duration) -> Option<BusSays> {
    let bus = pipeline.bus()?;
    let types = [gst::MessageType::Error, gst::MessageType::Eos];
    // gstreamer-rs's timed_pop_filtered with a zero timeout returns before it looks.
    let msg = if wait.is_zero() {
        bus.pop_filtered(&types)?
    } else {
        bus.timed_pop_filtered(gst::ClockTime::from_nseconds(wait.as_nanos() as u64), &types)?
    };
    match msg.view() {
        gst::MessageView::Error(e) => Some(BusSays::Error(format!(
            "{} (from {}{})",
            e.error(),
            e.src().map_or_else(|| "?".into(), |s| s.path_string().to_string()),
            e.debug().map_or_else(String::new, |d| format!(": {d}"))
        ))),
        gst::MessageView::Eos(_) => Some(BusSays::Eos),
        _ => None,
    }
}

/// The bus's error, if one comes within `wait`.
fn bus_error(pipeline: &gst::Pipeline, wait: Duration) -> Option<String> {
    match bus_says(pipeline, wait)? {
        BusSays::Error(why) => Some(why),
        BusSays::Eos => None,
    }
}

/// Set `pipeline` playing; where it will not, what the bus says, and the pipeline
/// stopped.
fn play(pipeline: &gst::Pipeline, spec: &str) -> Result<(), CameraError> {
    pipeline.set_state(gst::State::Playing).map(drop).map_err(|e| {
        let why = bus_error(pipeline, Duration::from_millis(500)).unwrap_or_else(|| e.to_string());
        let _ = pipeline.set_state(gst::State::Null);
        CameraError::Stream { spec: spec.to_owned(), why }
    })
}

/// Counters a capture keeps.
#[derive(Debug, Default)]
struct Counts {
    frames: AtomicU64,
    dropped: AtomicU64,
    bad: AtomicU64,
    ended: AtomicBool,
}

/// A running GStreamer source (`v4l2:`, `file:`, `gst:`) as a [`CameraFeed`].
pub struct Capture {
    spec: String,
    pipeline: gst::Pipeline,
    rx: Receiver<CameraImage>,
    waiting: Option<CameraImage>,
    counts: Arc<Counts>,
    stop: Arc<AtomicBool>,
    error: Arc<std::sync::Mutex<Option<String>>>,
}

impl Capture {
    /// Start `spec`. A recorded video (`file:`) is played in session time: its frame at
    /// presentation time `pts` arrived at `start_s + pts` (required for `file:`, ignored
    /// otherwise); its decoding waits while the session has not reached its frames.
    pub fn start(spec: &CameraSpec, start_s: Option<f64>) -> Result<Self, CameraError> {
        let recorded = matches!(spec, CameraSpec::File(_));
        let start_s = match (recorded, start_s) {
            (true, None) => return Err(CameraError::NoStart(spec.to_string())),
            (_, s) => s.unwrap_or(0.0),
        };
        let (pipeline, sink) = pipeline(spec)?;
        // A live camera: the newest frame matters, a full queue drops. A recording: every
        // frame in order, the decoder held back by the queue.
        let (tx, rx): (SyncSender<CameraImage>, _) = sync_channel(if recorded { 8 } else { 2 });
        let counts = Arc::new(Counts::default());
        let stop = Arc::new(AtomicBool::new(false));
        let error = Arc::new(std::sync::Mutex::new(None));
        let (c2, stop2, e2) = (Arc::clone(&counts), Arc::clone(&stop), Arc::clone(&error));
        let index = AtomicU64::new(0);
        sink.set_callbacks(
            gst_app::AppSinkCallbacks::builder()
                .new_sample(move |sink| {
                    // The arrival, before anything else.
                    let at = std::time::Instant::now();
                    let sample = sink.pull_sample().map_err(|_| gst::FlowError::Eos)?;
                    let k = index.fetch_add(1, Ordering::Relaxed);
                    let (width, height, rgba, pts) = match rgba_of(&sample) {
                        Ok(f) => f,
                        Err(why) => {
                            c2.bad.fetch_add(1, Ordering::Relaxed);
                            if let Ok(mut e) = e2.lock() {
                                *e = Some(format!("frame {k}: {why}"));
                            }
                            return Ok(gst::FlowSuccess::Ok);
                        }
                    };
                    let arrival = if recorded {
                        Arrival::Session(start_s + pts.unwrap_or(0.0))
                    } else {
                        Arrival::Wall(at)
                    };
                    let mut image = CameraImage { width, height, rgba, index: k as usize, arrival };
                    c2.frames.fetch_add(1, Ordering::Relaxed);
                    if recorded {
                        // Wait for the viewer, looking at the stop flag now and then.
                        loop {
                            match tx.try_send(image) {
                                Ok(()) => break,
                                Err(TrySendError::Full(back)) => {
                                    if stop2.load(Ordering::Relaxed) {
                                        return Err(gst::FlowError::Flushing);
                                    }
                                    image = back;
                                    std::thread::sleep(Duration::from_millis(2));
                                }
                                Err(TrySendError::Disconnected(_)) => {
                                    return Err(gst::FlowError::Flushing);
                                }
                            }
                        }
                    } else if let Err(TrySendError::Full(_)) = tx.try_send(image) {
                        c2.dropped.fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(gst::FlowSuccess::Ok)
                })
                .eos({
                    let c3 = Arc::clone(&counts);
                    move |_| c3.ended.store(true, Ordering::Relaxed)
                })
                .build(),
        );
        play(&pipeline, &spec.to_string())?;
        // A source that fails at once (no such device, no such file) says so now.
        let (state_change, _, _) = pipeline.state(gst::ClockTime::from_seconds(5));
        if state_change.is_err() {
            let why = bus_error(&pipeline, Duration::from_millis(500))
                .unwrap_or_else(|| "would not start".into());
            let _ = pipeline.set_state(gst::State::Null);
            return Err(CameraError::Stream { spec: spec.to_string(), why });
        }
        Ok(Self { spec: spec.to_string(), pipeline, rx, waiting: None, counts, stop, error })
    }

    /// Why it stopped, if it did: an error from the bus (the end of the stream is the
    /// appsink's `ended`).
    fn check_bus(&self) {
        if let Some(why) = bus_error(&self.pipeline, Duration::ZERO)
            && let Ok(mut e) = self.error.lock()
        {
            *e = Some(why);
        }
    }
}

impl CameraFeed for Capture {
    fn latest(&mut self, now_s: f64) -> Option<CameraImage> {
        self.check_bus();
        sightline_sensors::video::feed::newest_arrived(&self.rx, &mut self.waiting, now_s)
    }

    fn status(&self) -> String {
        let c = &self.counts;
        let mut s = format!(
            "camera {}: {} frames, {} dropped (the viewer behind), {} bad",
            self.spec,
            c.frames.load(Ordering::Relaxed),
            c.dropped.load(Ordering::Relaxed),
            c.bad.load(Ordering::Relaxed)
        );
        if let Ok(e) = self.error.lock()
            && let Some(e) = &*e
        {
            let _ = write!(s, "; {e}");
        } else if c.ended.load(Ordering::Relaxed) {
            s += "; ended";
        }
        s
    }
}

impl Drop for Capture {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        while self.rx.try_recv().is_ok() {}
        let _ = self.pipeline.set_state(gst::State::Null);
    }
}

/// Every frame of the video at `path`, in order, as fast as it decodes: `each(pts_s,
/// rgba, width, height)`. The frames decoded.
pub fn decode_file(
    path: &Path,
    mut each: impl FnMut(f64, &[u8], u32, u32),
) -> Result<u64, CameraError> {
    let spec = CameraSpec::File(path.to_owned()).to_string();
    let (pipeline, sink) = pipeline(&CameraSpec::File(path.to_owned()))?;
    play(&pipeline, &spec)?;
    let mut n = 0u64;
    let frame_error =
        |index, why: &str| CameraError::Frame { spec: spec.clone(), index, why: why.into() };
    let result = loop {
        match sink.try_pull_sample(gst::ClockTime::from_mseconds(200)) {
            Some(sample) => match rgba_of(&sample) {
                Ok((w, h, rgba, Some(pts))) => {
                    each(pts, &rgba, w, h);
                    n += 1;
                }
                Ok((_, _, _, None)) => break Err(frame_error(n, "no presentation time")),
                Err(why) => break Err(frame_error(n, &why)),
            },
            None if sink.is_eos() => break Ok(n),
            None => {
                if let Some(why) = bus_error(&pipeline, Duration::ZERO) {
                    break Err(CameraError::Stream { spec: spec.clone(), why });
                }
            }
        }
    };
    let _ = pipeline.set_state(gst::State::Null);
    result
}

/// A video being written: RGBA frames into VP8 (`vp8enc`) in Matroska (`matroskamux`),
/// both in Debian's gstreamer1.0-plugins-good.
pub struct VideoWriter {
    /// `file:PATH`, for errors.
    spec: String,
    pipeline: gst::Pipeline,
    src: gst_app::AppSrc,
    size: (u32, u32),
    frames: u64,
}

impl VideoWriter {
    /// A `width` × `height` video at `fps` into `path`.
    pub fn create(path: &Path, width: u32, height: u32, fps: f64) -> Result<Self, CameraError> {
        init()?;
        let spec = format!("file:{}", path.display());
        let desc = "appsrc name=sightline_src format=time ! videoconvert ! \
                    vp8enc deadline=1 cpu-used=4 target-bitrate=4000000 keyframe-max-dist=60 ! \
                    matroskamux timecodescale=100000 ! filesink name=sightline_file";
        let bad =
            |why: String| CameraError::Pipeline { spec: spec.clone(), pipeline: desc.into(), why };
        let pipeline = gst::parse::launch(desc)
            .map_err(|e| bad(e.to_string()))?
            .downcast::<gst::Pipeline>()
            .map_err(|_| bad("not a pipeline".into()))?;
        let file = pipeline.by_name("sightline_file").ok_or_else(|| bad("no filesink".into()))?;
        file.set_property("location", path.to_string_lossy().as_ref());
        let src = pipeline
            .by_name("sightline_src")
            .and_then(|e| e.downcast::<gst_app::AppSrc>().ok())
            .ok_or_else(|| bad("no appsrc".into()))?;
        let rate = gst::Fraction::approximate_f64(fps).ok_or_else(|| bad(format!("{fps} fps")))?;
        let caps = gst_video::VideoInfo::builder(gst_video::VideoFormat::Rgba, width, height)
            .fps(rate)
            .build()
            .and_then(|i| i.to_caps())
            .map_err(|e| bad(e.to_string()))?;
        src.set_caps(Some(&caps));
        src.set_property("block", true);
        // Four frames queued before a push waits for the encoder.
        src.set_property("max-bytes", 4 * 4 * u64::from(width) * u64::from(height));
        play(&pipeline, &spec)?;
        Ok(Self { spec, pipeline, src, size: (width, height), frames: 0 })
    }

    /// The next frame, presented at `pts_s`.
    pub fn push(&mut self, rgba: Vec<u8>, pts_s: f64) -> Result<(), CameraError> {
        let (w, h) = self.size;
        if rgba.len() != 4 * w as usize * h as usize {
            return Err(CameraError::Frame {
                spec: self.spec.clone(),
                index: self.frames,
                why: format!("{} bytes for {w}x{h} RGBA", rgba.len()),
            });
        }
        let mut buffer = gst::Buffer::from_mut_slice(rgba);
        if let Some(b) = buffer.get_mut() {
            b.set_pts(gst::ClockTime::from_nseconds((pts_s.max(0.0) * 1e9).round() as u64));
        }
        self.src.push_buffer(buffer).map_err(|e| CameraError::Stream {
            spec: self.spec.clone(),
            why: bus_error(&self.pipeline, Duration::from_millis(100))
                .unwrap_or_else(|| e.to_string()),
        })?;
        self.frames += 1;
        Ok(())
    }

    /// End the stream and wait until the file is complete. The frames written.
    pub fn finish(self) -> Result<u64, CameraError> {
        let _ = self.src.end_of_stream();
        let said = bus_says(&self.pipeline, Duration::from_mins(1));
        let _ = self.pipeline.set_state(gst::State::Null);
        let why = match said {
            Some(BusSays::Eos) => return Ok(self.frames),
            Some(BusSays::Error(why)) => why,
            None => "the encoder did not finish in 60 s".into(),
        };
        Err(CameraError::Stream { spec: self.spec, why })
    }
}

impl sightline_sensors::video::FrameSink for VideoWriter {
    fn push(&mut self, rgba: Vec<u8>, pts_s: f64) -> Result<(), String> {
        VideoWriter::push(self, rgba, pts_s).map_err(|e| e.to_string())
    }

    fn finish(self: Box<Self>) -> Result<u64, String> {
        VideoWriter::finish(*self).map_err(|e| e.to_string())
    }
}

/// Video writers as a recorder makes them ([`VideoWriter::create`]).
#[must_use]
pub fn sink_maker() -> sightline_sensors::video::SinkMaker {
    std::sync::Arc::new(|path: &Path, w: u32, h: u32, fps: f64| {
        VideoWriter::create(path, w, h, fps)
            .map(|v| Box::new(v) as Box<dyn sightline_sensors::video::FrameSink>)
            .map_err(|e| e.to_string())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frame `k` of a test clip: a horizontal ramp whose colour turns with `k`.
    fn clip_frame(k: u32, w: u32, h: u32) -> Vec<u8> {
        let mut rgba = Vec::with_capacity((4 * w * h) as usize);
        for _y in 0..h {
            for x in 0..w {
                let r = (x * 255 / (w - 1)) as u8;
                let g = (k * 20 % 256) as u8;
                rgba.extend_from_slice(&[r, g, 128, 255]);
            }
        }
        rgba
    }

    /// What VideoWriter writes, decode_file reads back: every frame, at its presentation
    /// time (to the 0.1 ms of our Matroska timestamps), its picture within VP8's loss.
    #[test]
    fn a_written_video_decodes_to_its_frames_at_their_times() {
        let dir = std::env::temp_dir().join(format!("sightline-camera-rt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("clip.mkv");
        let (w, h, fps) = (64u32, 48u32, 30.0);
        let mut writer = VideoWriter::create(&path, w, h, fps).expect("writer");
        for k in 0..10 {
            writer.push(clip_frame(k, w, h), f64::from(k) / fps).expect("push");
        }
        let wrong = writer.push(vec![0; 10], 1.0).expect_err("a short frame");
        assert!(wrong.to_string().contains("10 bytes for 64x48 RGBA"), "{wrong}");
        assert_eq!(writer.finish().expect("finished"), 10);
        let mut got = Vec::new();
        let n = decode_file(&path, |pts, rgba, fw, fh| {
            assert_eq!((fw, fh), (w, h));
            got.push((pts, rgba.to_vec()));
        })
        .expect("decodes");
        assert_eq!(n, 10);
        for (k, (pts, rgba)) in got.iter().enumerate() {
            assert!((pts - k as f64 / fps).abs() < 1e-4, "frame {k} at {pts}");
            let want = clip_frame(k as u32, w, h);
            let err = rgba.iter().zip(&want).map(|(a, b)| f64::from(a.abs_diff(*b))).sum::<f64>()
                / want.len() as f64;
            assert!(err < 8.0, "frame {k}: mean error {err}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn what_is_not_a_video_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("sightline-camera-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("not-a-video.mkv");
        std::fs::write(&path, b"this is text, not Matroska").expect("write");
        let e = decode_file(&path, |_, _, _, _| {}).expect_err("refused");
        assert!(e.to_string().contains("not-a-video.mkv"), "{e}");
        let e = decode_file(&dir.join("missing.mkv"), |_, _, _, _| {}).expect_err("refused");
        assert!(e.to_string().contains("missing.mkv"), "{e}");
        let e = Capture::start(&CameraSpec::Sim, None).err().expect("not ours");
        assert!(matches!(e, CameraError::NotGstreamer(_)), "{e}");
        let e = Capture::start(&CameraSpec::File(path.clone()), None).err().expect("no start");
        assert!(matches!(e, CameraError::NoStart(_)), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
