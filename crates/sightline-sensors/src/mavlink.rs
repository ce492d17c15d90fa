//! MAVLink (the `mavlink` crate, dialect common): frames as a flight controller sends
//! them, MAVLink telemetry logs (`.tlog`: each frame after its 8-byte big-endian receive
//! time in µs since the Unix epoch), and the IMU messages as our samples.
//!
//! - `HIGHRES_IMU`: gyro (rad/s), accelerometer (m/s²), magnetometer (gauss → µT), its
//!   `time_usec` the device's sample time;
//! - `SCALED_IMU`, `SCALED_IMU2`, `SCALED_IMU3`: mrad/s, mG, mgauss; `time_boot_ms`.
//!
//! MAVLink's body frame is ours (x forward, y right, z down), and its accelerometer
//! reads specific force (level and at rest z = −9.81 m/s²), as ours does.

use glam::DVec3;
use mavlink::MavHeader;
pub use mavlink::dialects::common::MavMessage;

use super::{AccelSample, GyroSample, MagSample, Sample};

/// Standard gravity, m/s² (mG to m/s²).
const G: f64 = 9.806_65;

/// Why bytes are not a MAVLink frame.
#[derive(Debug, thiserror::Error)]
pub enum MavlinkError {
    /// Not a start byte (0xFD for MAVLink 2, 0xFE for 1) where a frame should begin.
    #[error("byte {at}: 0x{byte:02x} is not a MAVLink start byte")]
    NoStart {
        /// Offset in the input.
        at: usize,
        /// The byte found.
        byte: u8,
    },
    /// The input ends inside a frame.
    #[error("byte {at}: a frame of {len} bytes cut off after {have}")]
    Truncated {
        /// Offset of the frame.
        at: usize,
        /// Its length, from its header.
        len: usize,
        /// The bytes there are.
        have: usize,
    },
    /// The frame does not decode (a bad CRC, an unknown message id, a bad payload).
    #[error("byte {at}: {reason}")]
    Frame {
        /// Offset of the frame.
        at: usize,
        /// The decoder's words.
        reason: String,
    },
}

/// The length of the frame starting at `bytes[0]`, from its header: MAVLink 2 `0xFD`,
/// len, incompat flags (bit 0: signed), …, 10-byte header + payload + CRC (+13 signature);
/// MAVLink 1 `0xFE`, 6-byte header + payload + CRC. `None` where it is not a start byte
/// or the header is not all there.
#[must_use]
pub fn frame_len(bytes: &[u8]) -> Option<usize> {
    let len = usize::from(*bytes.get(1)?);
    match bytes[0] {
        0xFD => Some(12 + len + if bytes.get(2)? & 1 == 1 { 13 } else { 0 }),
        0xFE => Some(8 + len),
        _ => None,
    }
}

/// One frame decoded (its CRC checked against the message's).
pub fn decode(frame: &[u8]) -> Result<(MavHeader, MavMessage), String> {
    let mut reader = mavlink::MavlinkReader::new(frame);
    reader.read_any_message::<MavMessage>().map_err(|e| match e {
        // The decoder skips a frame it cannot check and then finds no other.
        mavlink::error::MessageReadError::Io(io)
            if io.kind() == std::io::ErrorKind::UnexpectedEof =>
        {
            "the frame does not check: a bad CRC, a cut frame or a message the common dialect lacks"
                .to_owned()
        }
        other => other.to_string(),
    })
}

/// A frame as the session log's `mavlink` stream keeps it: hex, start byte to CRC (or
/// signature).
#[must_use]
pub fn to_hex(frame: &[u8]) -> String {
    use std::fmt::Write as _;
    frame.iter().fold(String::with_capacity(2 * frame.len()), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// A `mavlink` stream payload back to its frame's bytes.
pub fn from_hex(text: &str) -> Result<Vec<u8>, String> {
    let text = text.trim();
    if !text.len().is_multiple_of(2) || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!("{} characters that are not hex bytes", text.len()));
    }
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).map_err(|e| e.to_string()))
        .collect()
}

/// The frames of a `.tlog`, each with its receive time (µs since the Unix epoch).
pub fn tlog_frames(bytes: &[u8]) -> impl Iterator<Item = Result<(u64, &[u8]), MavlinkError>> {
    let mut at = 0usize;
    std::iter::from_fn(move || {
        if at >= bytes.len() {
            return None;
        }
        let start = at;
        let Some(stamp) = bytes.get(at..at + 8) else {
            at = bytes.len();
            return Some(Err(MavlinkError::Truncated {
                at: start,
                len: 8,
                have: bytes.len() - start,
            }));
        };
        let stamp = u64::from_be_bytes(stamp.try_into().unwrap_or([0; 8]));
        let frame = &bytes[at + 8..];
        let Some(len) = frame_len(frame) else {
            at = bytes.len();
            return Some(match frame.first() {
                Some(&byte) => Err(MavlinkError::NoStart { at: start + 8, byte }),
                None => Err(MavlinkError::Truncated { at: start, len: 9, have: 8 }),
            });
        };
        if frame.len() < len {
            at = bytes.len();
            return Some(Err(MavlinkError::Truncated { at: start + 8, len, have: frame.len() }));
        }
        at += 8 + len;
        Some(Ok((stamp, &frame[..len])))
    })
}

/// Whether `bytes` look like a `.tlog`: a plausible receive time (1990 to 2100) and a
/// start byte after it.
#[must_use]
pub fn looks_like_tlog(bytes: &[u8]) -> bool {
    let Some(stamp) = bytes.get(..8) else { return false };
    let us = u64::from_be_bytes(stamp.try_into().unwrap_or([0; 8]));
    (631_152_000_000_000..4_102_444_800_000_000).contains(&us)
        && matches!(bytes.get(8), Some(0xFD | 0xFE))
}

/// The samples of a RAW_IMU, whose counts mean nothing without the board's scale factors
/// (`scale`: rad/s, m/s² and µT per count); `time_usec` the device time. None without them.
#[must_use]
pub fn raw_imu_samples(t_s: f64, message: &MavMessage, scale: Option<[f64; 3]>) -> Vec<Sample> {
    let (MavMessage::RAW_IMU(m), Some([g, a, b])) = (message, scale) else { return Vec::new() };
    let v =
        |x: i16, y: i16, z: i16, k: f64| DVec3::new(f64::from(x), f64::from(y), f64::from(z)) * k;
    vec![
        Sample::Gyro(GyroSample {
            t_s,
            rate_rps: v(m.xgyro, m.ygyro, m.zgyro, g),
            device_t_s: Some(m.time_usec as f64 * 1e-6),
        }),
        Sample::Accel(AccelSample { t_s, specific_force_mps2: v(m.xacc, m.yacc, m.zacc, a) }),
        Sample::Mag(MagSample { t_s, field_ut: v(m.xmag, m.ymag, m.zmag, b) }),
    ]
}

/// The samples of one message received at `t_s` (IMU messages; none for the rest).
#[must_use]
pub fn samples(t_s: f64, message: &MavMessage) -> Vec<Sample> {
    let v = |x: f32, y: f32, z: f32| DVec3::new(f64::from(x), f64::from(y), f64::from(z));
    let imu = |device_t_s: f64, gyro_rps: DVec3, accel: DVec3, mag_ut: DVec3| {
        vec![
            Sample::Gyro(GyroSample { t_s, rate_rps: gyro_rps, device_t_s: Some(device_t_s) }),
            Sample::Accel(AccelSample { t_s, specific_force_mps2: accel }),
            Sample::Mag(MagSample { t_s, field_ut: mag_ut }),
        ]
    };
    macro_rules! scaled_imu {
        ($m:expr) => {
            scaled(
                t_s,
                $m.time_boot_ms,
                [$m.xgyro, $m.ygyro, $m.zgyro],
                [$m.xacc, $m.yacc, $m.zacc],
                [$m.xmag, $m.ymag, $m.zmag],
            )
        };
    }
    match message {
        MavMessage::HIGHRES_IMU(m) => imu(
            m.time_usec as f64 * 1e-6,
            v(m.xgyro, m.ygyro, m.zgyro),
            v(m.xacc, m.yacc, m.zacc),
            v(m.xmag, m.ymag, m.zmag) * 100.0,
        ),
        // Three messages of one layout, each its own type.
        MavMessage::SCALED_IMU(m) => scaled_imu!(m),
        MavMessage::SCALED_IMU2(m) => scaled_imu!(m),
        MavMessage::SCALED_IMU3(m) => scaled_imu!(m),
        _ => Vec::new(),
    }
}

/// A GPS_RAW_INT as the GGA sentence it amounts to (the receiver's own fix: lat/lon in
/// 1e-7°, altitude above mean sea level in mm, HDOP ×100, satellites; `time_usec` as the
/// UTC time of day where it is Unix time), with its fix; `None` for other messages.
/// GLOBAL_POSITION_INT, the autopilot's fused estimate, is not a receiver's fix.
#[must_use]
pub fn position(t_s: f64, message: &MavMessage) -> Option<Sample> {
    use super::FixQuality;
    use super::nmea::{Data, Gga, Sentence};
    use mavlink::dialects::common::GpsFixType as F;
    let MavMessage::GPS_RAW_INT(g) = message else { return None };
    let (quality, code) = match g.fix_type {
        F::GPS_FIX_TYPE_NO_GPS | F::GPS_FIX_TYPE_NO_FIX => (FixQuality::None, 0),
        F::GPS_FIX_TYPE_DGPS => (FixQuality::Dgps, 2),
        F::GPS_FIX_TYPE_RTK_FIXED => (FixQuality::Rtk, 4),
        F::GPS_FIX_TYPE_RTK_FLOAT => (FixQuality::FloatRtk, 5),
        _ => (FixQuality::Gps, 1),
    };
    let fix = quality != FixQuality::None;
    // time_usec is Unix time where the receiver has it, else time since boot.
    let utc = (g.time_usec > 1_000_000_000_000_000)
        .then(|| (g.time_usec / 1000) as f64 * 1e-3 % 86_400.0);
    let gga = Gga {
        time_s: utc,
        lat_deg: fix.then(|| f64::from(g.lat) * 1e-7),
        lon_deg: fix.then(|| f64::from(g.lon) * 1e-7),
        quality_code: Some(code),
        quality: Some(quality),
        satellites: (g.satellites_visible != u8::MAX).then_some(g.satellites_visible),
        hdop: (fix && g.eph != u16::MAX).then(|| f64::from(g.eph) / 100.0),
        height_m: fix.then(|| f64::from(g.alt) * 1e-3),
        geoid_sep_m: None,
        dgps_age_s: None,
        dgps_station: None,
    };
    let sentence = Sentence {
        talker: "GP".into(),
        checksum_present: true,
        data: Data::Gga(gga),
        warnings: Vec::new(),
    };
    let fix = sentence.fix(t_s);
    Some(Sample::Nmea(Box::new(sentence), fix))
}

/// `SCALED_IMU*`: mrad/s, mG, mgauss.
fn scaled(
    t_s: f64,
    time_boot_ms: u32,
    gyro: [i16; 3],
    acc: [i16; 3],
    mag: [i16; 3],
) -> Vec<Sample> {
    let v = |a: [i16; 3], k: f64| DVec3::new(f64::from(a[0]), f64::from(a[1]), f64::from(a[2])) * k;
    vec![
        Sample::Gyro(GyroSample {
            t_s,
            rate_rps: v(gyro, 1e-3),
            device_t_s: Some(f64::from(time_boot_ms) * 1e-3),
        }),
        Sample::Accel(AccelSample { t_s, specific_force_mps2: v(acc, 1e-3 * G) }),
        Sample::Mag(MagSample { t_s, field_ut: v(mag, 0.1) }),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A MAVLink 2 HEARTBEAT as pymavlink 2.4.50 writes it (system 1, component 1,
    /// sequence 0, a quadrotor running ArduPilot): the bytes of
    /// `tests/fixtures/mavlink/imu.tlog`'s first frame.
    const HEARTBEAT: [u8; 21] = [
        0xfd, 0x09, 0x00, 0x00, 0x00, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02,
        0x03, 0x00, 0x00, 0x03, 0x00, 0x00,
    ];

    #[test]
    fn frames_are_measured_decoded_and_refused() {
        let tlog = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/mavlink/imu.tlog"
        ))
        .expect("fixture");
        assert!(looks_like_tlog(&tlog));
        let (_, first) = tlog_frames(&tlog).next().expect("a frame").expect("well framed");
        assert_eq!(frame_len(first), Some(21));
        assert_eq!(&first[..19], &HEARTBEAT[..19], "header and payload as pymavlink writes them");
        let (header, message) = decode(first).expect("decodes");
        assert_eq!((header.system_id, header.component_id), (1, 1));
        assert!(matches!(message, MavMessage::HEARTBEAT(_)));
        assert_eq!(from_hex(&to_hex(first)).expect("hex"), first);
        // A CRC off by one bit, a cut frame, garbage: refused, never a panic.
        let mut bad = first.to_vec();
        bad[19] ^= 1;
        assert!(decode(&bad).is_err_and(|e| e.contains("CRC")));
        assert!(decode(&first[..10]).is_err());
        assert!(from_hex("fd0").is_err() && from_hex("zz").is_err());
        assert!(!looks_like_tlog(b"#sightline-log 1\n"));
        let cut = &tlog[..tlog.len() - 3];
        assert!(
            tlog_frames(cut)
                .last()
                .is_some_and(|f| matches!(f, Err(MavlinkError::Truncated { .. })))
        );
    }

    #[test]
    fn imu_messages_become_samples_in_our_units() {
        let tlog = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/mavlink/imu.tlog"
        ))
        .expect("fixture");
        let frames: Vec<&[u8]> =
            tlog_frames(&tlog).filter_map(Result::ok).map(|(_, f)| f).collect();
        let (_, scaled) = decode(frames[201]).expect("SCALED_IMU2");
        let s = samples(0.0, &scaled);
        // make_tlog.py: 175 mrad/s about z, -1000 mG on z, 220 mgauss north.
        match (&s[0], &s[1], &s[2]) {
            (Sample::Gyro(g), Sample::Accel(a), Sample::Mag(m)) => {
                assert!((g.rate_rps.z - 0.175).abs() < 1e-12);
                assert!((a.specific_force_mps2.z + G).abs() < 1e-9);
                assert!((m.field_ut.x - 22.0).abs() < 1e-9);
                assert!(g.device_t_s.is_some_and(|d| (d - 123.999).abs() < 1e-9));
            }
            other => panic!("{other:?}"),
        }
    }
}
