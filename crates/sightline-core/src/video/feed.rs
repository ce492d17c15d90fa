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

/// The simulated camera (`--camera sim`): the simulated rig's world rendered on a thread
/// of its own (`sightline-simcam`) as the rig's camera sees it, each frame at its arrival
/// on the session clock (`video::sim`). It renders the frame due next and waits until the
/// session reaches it; a renderer slower than the camera skips to the newest frame due.
pub struct SimFeed {
    rx: std::sync::mpsc::Receiver<CameraImage>,
    now_bits: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    waiting: Option<CameraImage>,
    shown: u64,
    fps: f64,
    size: (u32, u32),
}

impl SimFeed {
    /// Start rendering `camera`'s frames from `rig`'s truth.
    pub fn start(
        camera: crate::video::sim::SimCamera,
        mut rig: Box<crate::sensors::simulate::Rig>,
    ) -> std::io::Result<Self> {
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        let (tx, rx) = std::sync::mpsc::sync_channel(2);
        let now_bits = std::sync::Arc::new(AtomicU64::new(f64::NEG_INFINITY.to_bits()));
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let (now2, stop2) = (std::sync::Arc::clone(&now_bits), std::sync::Arc::clone(&stop));
        let (fps, size) = (camera.fps, (camera.camera.width_px, camera.camera.height_px));
        std::thread::Builder::new().name("sightline-simcam".into()).spawn(move || {
            let mut next = 0u64;
            while !stop2.load(Ordering::Relaxed) {
                let now = f64::from_bits(now2.load(Ordering::Relaxed));
                if now == f64::NEG_INFINITY {
                    // Not asked yet: the first frame rendered is the one due then, not
                    // one the session has long passed.
                    std::thread::sleep(std::time::Duration::from_millis(2));
                    continue;
                }
                // Behind: skip to the newest frame due.
                if let Some(due) = camera.newest_by(now) {
                    next = next.max(due);
                }
                if tx.send(camera.frame(next, |t| rig.true_orientation_at(t))).is_err() {
                    break;
                }
                next += 1;
            }
        })?;
        Ok(Self { rx, now_bits, stop, waiting: None, shown: 0, fps, size })
    }
}

impl CameraFeed for SimFeed {
    fn latest(&mut self, now_s: f64) -> Option<CameraImage> {
        self.now_bits.store(now_s.to_bits(), std::sync::atomic::Ordering::Relaxed);
        let newest = newest_arrived(&self.rx, &mut self.waiting, now_s);
        if newest.is_some() {
            self.shown += 1;
        }
        newest
    }

    fn status(&self) -> String {
        format!(
            "the simulated camera, {}x{} at {} Hz: {} frames shown",
            self.size.0, self.size.1, self.fps, self.shown
        )
    }
}

impl Drop for SimFeed {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        while self.rx.try_recv().is_ok() {}
    }
}
