//! The simulated camera as a feed: the rig's world rendered on a thread of its own.

use sightline_sensors::video::feed::{CameraFeed, CameraImage, newest_arrived};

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
        camera: crate::camera::SimCamera,
        mut rig: Box<crate::Rig>,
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
