//! The autopilot's own estimate as a "filter" (`--filter device`): a flight controller's
//! ATTITUDE (roll, pitch, yaw and body rates) or ATTITUDE_QUATERNION, read from the log's
//! `mavlink` stream, to compare our filters against. Autopilots report yaw from true
//! north (ArduPilot and PX4 apply the declination themselves), so nothing is added.

use glam::{DQuat, DVec3};

use sightline_core::attitude::EulerZyx;
use sightline_sensors::mavlink::{self, MavMessage};

/// The latest autopilot attitude.
#[derive(Clone, Debug, Default)]
pub struct DeviceAttitude {
    latest: Option<(DQuat, DVec3)>,
    /// Frames whose hex or CRC did not check.
    pub bad_frames: u64,
}

impl DeviceAttitude {
    /// A `mavlink` record's payload (hex): an ATTITUDE or ATTITUDE_QUATERNION becomes the
    /// estimate; other messages are ignored. Returns whether it moved.
    pub fn frame(&mut self, payload: &str) -> bool {
        let Some((_, message)) =
            mavlink::from_hex(payload).ok().and_then(|f| mavlink::decode(&f).ok())
        else {
            self.bad_frames += 1;
            return false;
        };
        let rate = |x: f32, y: f32, z: f32| DVec3::new(f64::from(x), f64::from(y), f64::from(z));
        let (q, w) = match message {
            MavMessage::ATTITUDE(a) => {
                let e = EulerZyx {
                    yaw_rad: f64::from(a.yaw),
                    pitch_rad: f64::from(a.pitch),
                    roll_rad: f64::from(a.roll),
                };
                (e.to_quat(), rate(a.rollspeed, a.pitchspeed, a.yawspeed))
            }
            MavMessage::ATTITUDE_QUATERNION(a) => {
                let q = DQuat::from_xyzw(
                    f64::from(a.q2),
                    f64::from(a.q3),
                    f64::from(a.q4),
                    f64::from(a.q1),
                );
                (q, rate(a.rollspeed, a.pitchspeed, a.yawspeed))
            }
            _ => return false,
        };
        if !(q.is_finite() && q.length() > 0.5 && w.is_finite()) {
            self.bad_frames += 1;
            return false;
        }
        self.latest = Some((q.normalize(), w));
        true
    }

    /// The autopilot's `ned_from_sensor` and body rate, once one has arrived.
    #[must_use]
    pub fn orientation(&self) -> Option<(DQuat, DVec3)> {
        self.latest
    }
}
