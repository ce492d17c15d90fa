//! Sensor samples and their parsers: the GPS (NMEA 0183), the TCM2 compass/tilt word, the
//! IMU lines, and the session log that records them all as one time-ordered stream.
//!
//! Every sample carries its receive time `t_s` (seconds on the session's monotonic
//! clock); a device's latency is a calibration value, never folded into its timestamps.
//! Parsers never panic: bad input is an error value naming what is wrong.
//!
//! Knows geodesy; knows nothing of calibration, fusion, layout or GPUs.

pub mod clock;
pub mod codec;
pub mod decode;
pub mod drive;
pub mod log;
pub mod mavlink;
mod mavlink_link;
pub mod nmea;
pub mod progress;
pub mod record;
pub mod serial;
pub mod sniff;
pub mod source;
pub mod tcm2;
pub mod video;

use glam::{DQuat, DVec3};

/// The NMEA 0183 and TCM2 checksum: the XOR of the bytes between `$` and `*`.
#[must_use]
pub fn xor_checksum(body: &str) -> u8 {
    body.bytes().fold(0u8, |acc, b| acc ^ b)
}

/// `$body*hh`: a sentence or word framed with its checksum.
#[must_use]
pub fn framed(body: &str) -> String {
    format!("${body}*{:02X}", xor_checksum(body))
}

use sightline_core::geo::Geodetic;

/// How a GPS position was obtained (GGA's quality field; RMC/GLL's mode letter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FixQuality {
    /// No fix: the position fields, if any, are not to be used.
    None,
    /// Autonomous GPS/GNSS.
    Gps,
    /// Differential (DGPS, SBAS).
    Dgps,
    /// RTK with fixed integers.
    Rtk,
    /// RTK with float integers.
    FloatRtk,
    /// Dead reckoning / estimated.
    Estimated,
    /// Position entered by hand.
    Manual,
    /// A simulator.
    Simulated,
}

/// A GPS position report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GpsFix {
    /// Receive time, seconds.
    pub t_s: f64,
    /// Position (height above mean sea level; `NaN` height when the sentence has none).
    pub position: Geodetic,
    /// How it was obtained.
    pub quality: FixQuality,
    /// Satellites used, where reported.
    pub satellites: Option<u8>,
    /// Horizontal dilution of precision, where reported.
    pub hdop: Option<f64>,
    /// UTC time of day of the fix, seconds since midnight, where reported.
    pub utc_time_s: Option<f64>,
}

/// A compass/tilt reading (the TCM2 word, or an NMEA heading sentence).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompassReading {
    /// Receive time, seconds.
    pub t_s: f64,
    /// Magnetic heading of the line of sight, radians (None where absent).
    pub heading_rad: Option<f64>,
    /// TCM2 pitch as the device reports it, radians: in the paper's convention the
    /// elevation θ, in the per-axis one atan(tan θ / cos φ) (DESIGN.md, "TCM2 angles";
    /// the profile's `[compass] convention` says which).
    pub pitch_rad: Option<f64>,
    /// TCM2 roll as the device reports it, radians (paper: atan(tan φ / cos θ); axis: φ).
    pub roll_rad: Option<f64>,
    /// Magnetic field in the sensor frame, µT, where reported.
    pub field_ut: Option<DVec3>,
    /// Temperature, °C, where reported.
    pub temperature_c: Option<f64>,
    /// The device's error code (`E` field), 0 when none.
    pub error_code: u16,
    /// Whether the reading may be used (no tilt or magnetometer range error).
    pub usable: bool,
}

/// A rate-gyro sample: angular rate in the sensor frame, radians per second.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GyroSample {
    /// Receive time, seconds.
    pub t_s: f64,
    /// Angular rate, rad/s (the log stores deg/s).
    pub rate_rps: DVec3,
    /// The device's own sample time, s, where its line carries one (`gyro gx gy gz
    /// dev_t_s`): on the device's clock, mapped onto the session's by
    /// [`clock::DeviceClock`].
    pub device_t_s: Option<f64>,
}

/// An accelerometer sample: specific force in the sensor frame, m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelSample {
    /// Receive time, seconds.
    pub t_s: f64,
    /// Specific force, m/s² (level and at rest: (0, 0, −9.81)).
    pub specific_force_mps2: DVec3,
}

/// A magnetometer sample: the magnetic field in the sensor frame, µT.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagSample {
    /// Receive time, seconds.
    pub t_s: f64,
    /// Field, µT.
    pub field_ut: DVec3,
}

/// Ground truth, where a log has it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    /// Time, seconds.
    pub t_s: f64,
    /// True orientation `ned_from_sensor`.
    pub ned_from_sensor: DQuat,
    /// True position, where known.
    pub position: Option<Geodetic>,
}

/// An event: a word and its arguments (`still`, `moving`, `turntable 35`, `sighting id`,
/// `movement 1`, free notes).
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Time, seconds.
    pub t_s: f64,
    /// The first word.
    pub kind: String,
    /// The rest of the line, as written.
    pub args: String,
}

/// A sample as a source hands it out: decoded by its stream.
#[derive(Clone, Debug, PartialEq)]
pub enum Sample {
    /// An NMEA sentence (and the position fix it carries, if any). Boxed: a sentence is
    /// several times the size of the 1 kHz samples, and every sample moves by value.
    Nmea(Box<nmea::Sentence>, Option<GpsFix>),
    /// A TCM2 compass/tilt word.
    Tcm2(CompassReading),
    /// A gyro sample.
    Gyro(GyroSample),
    /// An accelerometer sample.
    Accel(AccelSample),
    /// A magnetometer sample.
    Mag(MagSample),
    /// Ground truth.
    Truth(Truth),
    /// An event.
    Event(Event),
    /// A stream this version does not know: kept as it was, ignored.
    Unknown {
        /// The stream's name.
        stream: String,
        /// The payload as written.
        payload: String,
    },
}

/// A sample and its time, seconds on the session's clock.
#[derive(Clone, Debug, PartialEq)]
pub struct Timed {
    /// Time, seconds (its receive time).
    pub t_s: f64,
    /// What was received.
    pub sample: Sample,
}
