//! Camera feeds: where the viewer takes its pictures from, each on a thread of its own,
//! and when each picture arrived.

/// When a camera picture arrived.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Arrival {
    /// Stamped with the wall clock as it reached us (a live camera): the viewer puts it
    /// on the session clock.
    Wall(std::time::Instant),
    /// On the session clock already, s (a recorded video played in its log's time, the
    /// simulated camera).
    Session(f64),
    /// Tied to no sensor time (an image folder, looped).
    Untimed,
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
    /// Which picture of the source (0, 1, ...; a folder's file).
    pub index: usize,
    /// When it arrived.
    pub arrival: Arrival,
}

/// A source of camera pictures: an image folder (the viewer's `ImageSequence`), the simulated
/// camera ([`SimFeed`]), a GStreamer pipeline (`sightline-camera`, the binary's `camera`
/// feature). Each runs on a thread of its own; the viewer takes the newest picture each
/// frame.
pub trait CameraFeed: Send {
    /// The newest picture since the last call: of a source on the session clock
    /// ([`Arrival::Session`]), the newest arrived by `now_s` (later ones wait, older ones
    /// are dropped); of others, the newest there is.
    fn latest(&mut self, now_s: f64) -> Option<CameraImage>;
    /// What it is, with its counters and why it stopped, if it did (for the panel and
    /// the end of a session).
    fn status(&self) -> String;
}

/// The newest picture from `rx` arrived by `now_s` ([`CameraFeed::latest`]'s rule): one
/// on the session clock later than `now_s` is held in `waiting` (and what follows it in
/// the queue waits behind it), older ones are dropped.
pub fn newest_arrived(
    rx: &std::sync::mpsc::Receiver<CameraImage>,
    waiting: &mut Option<CameraImage>,
    now_s: f64,
) -> Option<CameraImage> {
    let mut newest = None;
    loop {
        let image = match waiting.take() {
            Some(i) => i,
            None => match rx.try_recv() {
                Ok(i) => i,
                Err(_) => break,
            },
        };
        match image.arrival {
            Arrival::Session(t) if t > now_s => {
                *waiting = Some(image);
                break;
            }
            _ => newest = Some(image),
        }
    }
    newest
}
