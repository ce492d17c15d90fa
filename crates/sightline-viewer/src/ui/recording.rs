//! The view recorded as video (`--record-video`).

/// Frames being written as video: each at its time, the first's time the video's zero;
/// its size that of the first (a frame of another size, after a window's resize, is left
/// out and counted).
pub struct VideoRecording {
    /// The video file.
    pub path: std::path::PathBuf,
    maker: sightline_sensors::video::SinkMaker,
    sink: Option<Box<dyn sightline_sensors::video::FrameSink>>,
    size: Option<(u32, u32)>,
    first_s: Option<f64>,
    /// Frames written.
    pub frames: u64,
    /// Frames left out: another size than the first.
    pub skipped: u64,
    /// Why it stopped, if it did.
    pub error: Option<String>,
}

impl VideoRecording {
    /// A recording into `path`, its writer made by `maker` at the first frame.
    #[must_use]
    pub fn new(path: std::path::PathBuf, maker: sightline_sensors::video::SinkMaker) -> Self {
        Self {
            path,
            maker,
            sink: None,
            size: None,
            first_s: None,
            frames: 0,
            skipped: 0,
            error: None,
        }
    }

    /// Write a frame of `width` × `height` at `t_s` (any clock; the first frame's time
    /// is the video's zero). Whether it was the first.
    pub fn push(&mut self, rgba: &[u8], width: u32, height: u32, t_s: f64, fps: f64) -> bool {
        if self.error.is_some() {
            return false;
        }
        let first = self.size.is_none();
        if first {
            match (self.maker)(&self.path, width, height, fps) {
                Ok(sink) => self.sink = Some(sink),
                Err(e) => {
                    self.error = Some(e);
                    return false;
                }
            }
            self.size = Some((width, height));
            self.first_s = Some(t_s);
        }
        if self.size != Some((width, height)) {
            self.skipped += 1;
            return false;
        }
        let pts = (t_s - self.first_s.unwrap_or(t_s)).max(0.0);
        if let Some(sink) = self.sink.as_mut() {
            match sink.push(rgba.to_vec(), pts) {
                Ok(()) => self.frames += 1,
                Err(e) => self.error = Some(e),
            }
        }
        first
    }

    /// End the video: what it holds, in words.
    pub fn finish(&mut self) -> String {
        use std::fmt::Write as _;
        if let Some(sink) = self.sink.take()
            && let Err(e) = sink.finish()
        {
            self.error.get_or_insert(e);
        }
        let mut said = format!("{}: {} frames", self.path.display(), self.frames);
        if self.skipped > 0 {
            let (w, h) = self.size.unwrap_or_default();
            let _ = write!(said, ", {} left out (not {w}x{h})", self.skipped);
        }
        if let Some(e) = &self.error {
            let _ = write!(said, "; stopped: {e}");
        }
        said
    }
}
