//! The session log's payloads (DESIGN.md, "The session log"): a typed [`Sample`] to and
//! from the text of its stream. Decoding is what every reader of a log does, and for the
//! 1 kHz streams it does not allocate; encoding is what the simulator does where it
//! writes a log — the only place its samples become text. Lines from devices are logged
//! as received, never re-encoded.
//!
//! Encoded resolution (what a round trip keeps): gyro 1e-5 °/s, accel 1e-5 m/s², mag
//! 1e-4 µT, truth quaternion 1e-9 and position 1e-8° and 1 mm, TCM2 words 0.1° and
//! 0.01 µT and 0.1 °C ([`tcm2::format`]), NMEA sentences as [`nmea::Sentence::to_nmea`]
//! writes them; events and unknown streams as text.

use std::fmt::Write as _;

use glam::{DQuat, DVec3};

use super::{AccelSample, Event, GyroSample, MagSample, Sample, Truth, nmea, tcm2};
use crate::geo::Geodetic;

/// Why a record's payload does not decode (the reader adds the file and line).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PayloadError {
    /// An NMEA sentence that does not parse.
    #[error(transparent)]
    Nmea(#[from] nmea::NmeaError),
    /// A TCM2 word that does not parse.
    #[error(transparent)]
    Tcm2(#[from] tcm2::Tcm2Error),
    /// Fewer numbers than the stream needs.
    #[error("expected 3 numbers, found {found}")]
    TooFew {
        /// How many there were.
        found: usize,
    },
    /// More numbers than the stream takes.
    #[error("expected 3 numbers, found more")]
    TooMany,
    /// A value that is not a finite number.
    #[error("value {index} {text:?} is not a finite number")]
    NotANumber {
        /// Which value, from 1.
        index: usize,
        /// Its text.
        text: String,
    },
    /// A truth record with the wrong number of values.
    #[error("truth needs qw qx qy qz [lat_deg lon_deg height_m], found {found} numbers")]
    TruthCount {
        /// How many there were.
        found: usize,
    },
    /// A truth quaternion that is not a rotation.
    #[error("the quaternion's norm is {norm}, not 1")]
    TruthNorm {
        /// Its norm.
        norm: f64,
    },
    /// An event without its word.
    #[error("an event needs a word")]
    EmptyEvent,
    /// A MAVLink frame that is not one.
    #[error("MAVLink: {0}")]
    Mavlink(String),
    /// An event whose arguments are not what its word needs.
    #[error("{kind} reading {args:?} is not a number")]
    EventArgs {
        /// The event's word.
        kind: String,
        /// Its arguments.
        args: String,
    },
}

/// Three finite numbers separated by white space (the gyro, accel and mag payloads).
pub fn parse_vec3(payload: &str) -> Result<DVec3, PayloadError> {
    let mut it = payload.split_ascii_whitespace();
    let mut v = [0.0; 3];
    for (k, slot) in v.iter_mut().enumerate() {
        let text = it.next().ok_or(PayloadError::TooFew { found: k })?;
        *slot = text
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| PayloadError::NotANumber { index: k + 1, text: text.to_owned() })?;
    }
    if it.next().is_some() {
        return Err(PayloadError::TooMany);
    }
    Ok(DVec3::from_array(v))
}

/// A gyro payload: `gx gy gz [dev_t_s]`, deg/s and the device's own sample time.
pub fn parse_gyro(payload: &str) -> Result<(DVec3, Option<f64>), PayloadError> {
    let mut words = payload.split_ascii_whitespace();
    let rates: Vec<&str> = words.by_ref().take(3).collect();
    let dps = parse_vec3(&rates.join(" "))?;
    let device_t_s = match (words.next(), words.next()) {
        (None, _) => None,
        (Some(text), None) => Some(
            text.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| PayloadError::NotANumber { index: 4, text: text.to_owned() })?,
        ),
        (Some(_), Some(_)) => return Err(PayloadError::TooMany),
    };
    Ok((dps, device_t_s))
}

/// Decode `payload` of `stream`, received at `t_s`.
pub fn decode(t_s: f64, stream: &str, payload: &str) -> Result<Sample, PayloadError> {
    match stream {
        "nmea" => {
            let sentence = nmea::parse(payload)?;
            let fix = sentence.fix(t_s);
            Ok(Sample::Nmea(sentence, fix))
        }
        "tcm2" => Ok(Sample::Tcm2(tcm2::parse(payload, t_s)?)),
        "gyro" => parse_gyro(payload).map(|(dps, device_t_s)| {
            let rate_rps = dps * std::f64::consts::PI / 180.0;
            Sample::Gyro(GyroSample { t_s, rate_rps, device_t_s })
        }),
        "accel" => {
            parse_vec3(payload).map(|a| Sample::Accel(AccelSample { t_s, specific_force_mps2: a }))
        }
        "mag" => parse_vec3(payload).map(|b| Sample::Mag(MagSample { t_s, field_ut: b })),
        "truth" => parse_truth(payload, t_s).map(Sample::Truth),
        // A MAVLink frame other than the IMU's: checked, and kept as it is.
        "mavlink" => {
            let frame = super::mavlink::from_hex(payload).map_err(PayloadError::Mavlink)?;
            super::mavlink::decode(&frame).map_err(PayloadError::Mavlink)?;
            Ok(Sample::Unknown { stream: stream.to_owned(), payload: payload.to_owned() })
        }
        "event" => {
            let text = payload.trim();
            let (kind, args) = text.split_once(' ').unwrap_or((text, ""));
            if kind.is_empty() {
                return Err(PayloadError::EmptyEvent);
            }
            Ok(Sample::Event(Event { t_s, kind: kind.to_owned(), args: args.trim().to_owned() }))
        }
        _ => Ok(Sample::Unknown { stream: stream.to_owned(), payload: payload.to_owned() }),
    }
}

fn parse_truth(payload: &str, t_s: f64) -> Result<Truth, PayloadError> {
    let mut values = [0.0; 7];
    let mut n = 0;
    for text in payload.split_ascii_whitespace() {
        let v = text
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| PayloadError::NotANumber { index: n + 1, text: text.to_owned() })?;
        if n < values.len() {
            values[n] = v;
        }
        n += 1;
    }
    if n != 4 && n != 7 {
        return Err(PayloadError::TruthCount { found: n });
    }
    let q = DQuat::from_xyzw(values[1], values[2], values[3], values[0]);
    let norm = q.length();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(PayloadError::TruthNorm { norm });
    }
    let position = (n == 7).then(|| Geodetic::from_degrees(values[4], values[5], values[6]));
    Ok(Truth { t_s, ned_from_sensor: q / norm, position })
}

/// The stream a sample is logged in.
#[must_use]
pub fn stream(sample: &Sample) -> &str {
    match sample {
        Sample::Nmea(..) => "nmea",
        Sample::Tcm2(_) => "tcm2",
        Sample::Gyro(_) => "gyro",
        Sample::Accel(_) => "accel",
        Sample::Mag(_) => "mag",
        Sample::Truth(_) => "truth",
        Sample::Event(_) => "event",
        Sample::Unknown { stream, .. } => stream,
    }
}

/// Append `sample`'s payload, as its stream logs it, to `out`.
pub fn encode(sample: &Sample, out: &mut String) {
    let vec3 = |out: &mut String, v: DVec3, decimals: usize| {
        let _ = write!(out, "{:.*} {:.*} {:.*}", decimals, v.x, decimals, v.y, decimals, v.z);
    };
    match sample {
        Sample::Nmea(sentence, _) => out.push_str(&sentence.to_nmea()),
        Sample::Tcm2(reading) => out.push_str(&tcm2::format(reading)),
        Sample::Gyro(g) => {
            vec3(out, g.rate_rps * (180.0 / std::f64::consts::PI), 5);
            if let Some(d) = g.device_t_s {
                let _ = write!(out, " {d:.6}");
            }
        }
        Sample::Accel(a) => vec3(out, a.specific_force_mps2, 5),
        Sample::Mag(m) => vec3(out, m.field_ut, 4),
        Sample::Truth(t) => {
            let q = t.ned_from_sensor;
            let _ = write!(out, "{:.9} {:.9} {:.9} {:.9}", q.w, q.x, q.y, q.z);
            if let Some(p) = t.position {
                let _ = write!(out, " {:.8} {:.8} {:.3}", p.lat_deg(), p.lon_deg(), p.height_m);
            }
        }
        Sample::Event(e) => {
            out.push_str(&e.kind);
            if !e.args.is_empty() {
                out.push(' ');
                out.push_str(&e.args);
            }
        }
        Sample::Unknown { payload, .. } => out.push_str(payload),
    }
}
