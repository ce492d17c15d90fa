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
use sightline_core::geo::Geodetic;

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
    /// A sighting whose arguments are neither an id nor an id and a pixel.
    #[error(
        "sighting {0:?}: expected a landmark id, or an id and `u_px v_px width_px height_px` with the pixel inside the image"
    )]
    SightingArgs(String),
}

/// Powers of ten that an `f64` holds exactly (10^22 is the last).
const EXACT_POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A finite number, parsed exactly as `str::parse::<f64>` parses it, fast for the forms
/// the logs write (`-12.34567`: a sign, digits, a point, digits).
///
/// Those take Clinger's fast path: when the digits, read as an integer, are below 2^53
/// and there are at most 22 after the point, integer and power of ten are both exact
/// doubles and one IEEE division rounds their quotient correctly — the same double the
/// standard library's correctly rounded parser gives (checked against it in the tests).
/// The digits are read eight at a time (Lemire's SWAR), so a number costs a few
/// multiplications and no branch per digit. Anything else (exponents, long mantissas,
/// `inf`) goes to the standard parser.
#[must_use]
pub fn parse_number(text: &str) -> Option<f64> {
    parse_number_bytes(text.as_bytes())
}

/// [`parse_number`] over bytes (which must be UTF-8 for the slow path to take them).
pub(crate) fn parse_number_bytes(bytes: &[u8]) -> Option<f64> {
    match fast_number(bytes, 0) {
        Some((value, end)) if end == bytes.len() => Some(value),
        _ => std::str::from_utf8(bytes).ok().and_then(slow_number),
    }
}

/// Eight bytes from `at` as a little-endian word, padded with spaces past the end.
fn word_at(bytes: &[u8], at: usize) -> u64 {
    if let Some(Ok(word)) = bytes.get(at..at + 8).map(<[u8; 8]>::try_from) {
        return u64::from_le_bytes(word);
    }
    let mut word = [b' '; 8];
    for (slot, &b) in word.iter_mut().zip(bytes.get(at..).unwrap_or_default()) {
        *slot = b;
    }
    u64::from_le_bytes(word)
}

/// How many of the word's bytes, from its first, are ASCII digits (0 to 8). A byte is
/// flagged when adding 0x46 or taking 0x30 sets its top bit; carries and borrows move
/// only toward later bytes, so the first flag is the first byte that is not a digit.
fn leading_digits(word: u64) -> usize {
    let flags = (word.wrapping_add(0x4646_4646_4646_4646)
        | word.wrapping_sub(0x3030_3030_3030_3030))
        & 0x8080_8080_8080_8080;
    flags.trailing_zeros() as usize / 8
}

/// The value of the word's first `n` digits (1 to 8): they are moved to the word's
/// last bytes, zeros before them, and summed in three multiplications (Lemire's
/// eight-digit parse).
fn digits_value(word: u64, n: usize) -> u64 {
    let v = word.wrapping_sub(0x3030_3030_3030_3030) << (8 * (8 - n));
    let v = v.wrapping_mul(10).wrapping_add(v >> 8);
    let mask = 0x0000_00FF_0000_00FF;
    let mul1 = 0x000F_4240_0000_0064; // 100 + (1_000_000 << 32)
    let mul2 = 0x0000_2710_0000_0001; // 1 + (10_000 << 32)
    ((v & mask).wrapping_mul(mul1).wrapping_add(((v >> 16) & mask).wrapping_mul(mul2))) >> 32
}

/// Powers of ten as integers, for up to 15 digits after the point.
const POW10_U64: [u64; 16] = [
    1,
    10,
    100,
    1_000,
    10_000,
    100_000,
    1_000_000,
    10_000_000,
    100_000_000,
    1_000_000_000,
    10_000_000_000,
    100_000_000_000,
    1_000_000_000_000,
    10_000_000_000_000,
    100_000_000_000_000,
    1_000_000_000_000_000,
];

/// Clinger's fast path over `[+-]digits[.digits]` at `pos`, ending at ASCII white space
/// or the end: the value and where it ends, or `None` (the caller falls back). Up to 7
/// digits before the point and 15 after.
fn fast_number(bytes: &[u8], pos: usize) -> Option<(f64, usize)> {
    let mut at = pos;
    let negative = bytes.get(at) == Some(&b'-');
    if negative || bytes.get(at) == Some(&b'+') {
        at += 1;
    }
    let word = word_at(bytes, at);
    let whole_digits = leading_digits(word);
    if whole_digits == 8 {
        return None;
    }
    let whole = if whole_digits == 0 { 0 } else { digits_value(word, whole_digits) };
    at += whole_digits;
    let (mut mantissa, mut decimals) = (whole, 0);
    if bytes.get(at) == Some(&b'.') {
        at += 1;
        for _ in 0..2 {
            let word = word_at(bytes, at);
            let n = leading_digits(word);
            if n > 0 {
                // Past 2^53 the fast path is off anyway; never let it wrap.
                mantissa =
                    mantissa.checked_mul(POW10_U64[n])?.checked_add(digits_value(word, n))?;
            }
            decimals += n;
            at += n;
            if n < 8 {
                break;
            }
        }
        if bytes.get(at).is_some_and(u8::is_ascii_digit) || decimals > 15 {
            return None;
        }
    }
    let ends = bytes.get(at).is_none_or(u8::is_ascii_whitespace);
    if whole_digits + decimals == 0 || !ends || mantissa >= 1 << 53 {
        return None;
    }
    // Exact: the mantissa is below 2^53, the power of ten at most 10^15.
    #[allow(clippy::cast_precision_loss)]
    let value = mantissa as f64 / EXACT_POW10[decimals];
    Some((if negative { -value } else { value }, at))
}

fn slow_number(text: &str) -> Option<f64> {
    text.parse::<f64>().ok().filter(|x| x.is_finite())
}

/// Fill `values` from the space-separated numbers of `payload` (any ASCII white space
/// separates them, as `split_ascii_whitespace` has it) in one pass; returns the rest of
/// the payload after them.
fn parse_numbers<'a>(payload: &'a str, values: &mut [f64]) -> Result<&'a str, PayloadError> {
    let bytes = payload.as_bytes();
    let mut pos = 0;
    for (k, slot) in values.iter_mut().enumerate() {
        while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        if pos == bytes.len() {
            return Err(PayloadError::TooFew { found: k });
        }
        if let Some((value, end)) = fast_number(bytes, pos) {
            *slot = value;
            pos = end;
            continue;
        }
        let start = pos;
        while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
            pos += 1;
        }
        // Token boundaries are ASCII white space, so the slice is on char boundaries.
        let text = &payload[start..pos];
        *slot = slow_number(text)
            .ok_or_else(|| PayloadError::NotANumber { index: k + 1, text: text.to_owned() })?;
    }
    Ok(&payload[pos..])
}

/// Three finite numbers separated by white space (the gyro, accel and mag payloads).
pub fn parse_vec3(payload: &str) -> Result<DVec3, PayloadError> {
    let mut v = [0.0; 3];
    let rest = parse_numbers(payload, &mut v)?;
    if !rest.trim_ascii_start().is_empty() {
        return Err(PayloadError::TooMany);
    }
    Ok(DVec3::from_array(v))
}

/// A gyro payload: `gx gy gz [dev_t_s]`, deg/s and the device's own sample time.
pub fn parse_gyro(payload: &str) -> Result<(DVec3, Option<f64>), PayloadError> {
    let mut v = [0.0; 3];
    let rest = parse_numbers(payload, &mut v)?;
    let mut words = rest.split_ascii_whitespace();
    let device_t_s = match (words.next(), words.next()) {
        (None, _) => None,
        (Some(text), None) => Some(
            parse_number(text)
                .ok_or_else(|| PayloadError::NotANumber { index: 4, text: text.to_owned() })?,
        ),
        (Some(_), Some(_)) => return Err(PayloadError::TooMany),
    };
    Ok((DVec3::from_array(v), device_t_s))
}

/// Decode `payload` of `stream`, received at `t_s`.
pub fn decode(t_s: f64, stream: &str, payload: &str) -> Result<Sample, PayloadError> {
    match stream {
        "nmea" => {
            let sentence = nmea::parse(payload)?;
            let fix = sentence.fix(t_s);
            Ok(Sample::Nmea(Box::new(sentence), fix))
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
        let v = parse_number(text)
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
