//! The Precision Navigation TCM2 compass/tilt output word (9600 baud, 8N1):
//! `$C<heading>P<pitch>R<roll>[X<bx>Y<by>Z<bz>][T<temp>][E<code>]*hh`.
//!
//! Every field may be absent. The checksum is the XOR of the bytes between `$` and `*`,
//! two hex digits. The error code is a hexadecimal bit field (TCM2 manual, "Error
//! codes"); E002 (tilt out of range) and E004 (magnetometer out of range) make the reading
//! unusable (DESIGN.md). The heading is magnetic; pitch and roll are the TCM2 tilt angles
//! of DESIGN.md's conventions. Field values are in µT for X/Y/Z (the TCM2 reports µT in
//! its default units) and °C for T.

use glam::DVec3;

use super::CompassReading;

/// Error bits that make a reading unusable: 0x002 tilt out of range, 0x004 magnetometer
/// out of range.
pub const UNUSABLE_ERRORS: u16 = 0x002 | 0x004;

/// Why a TCM2 word could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Tcm2Error {
    /// It does not start with `$C`.
    #[error("not a TCM2 word: it must start with \"$C\"")]
    NotAWord,
    /// The checksum does not match.
    #[error("checksum mismatch: computed {computed:02X}, the word says {found:02X}")]
    Checksum {
        /// XOR of the bytes between `$` and `*`.
        computed: u8,
        /// What the word carries.
        found: u8,
    },
    /// The checksum field is not two hex digits.
    #[error("checksum field {0:?} is not two hex digits")]
    BadChecksumField(String),
    /// A field's value does not parse or is out of range.
    #[error("field {field}: {value:?} {reason}")]
    Field {
        /// The field letter.
        field: char,
        /// Its text.
        value: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// A letter the TCM2 does not send.
    #[error("unknown field letter {0:?}")]
    UnknownField(char),
}

/// Parse one TCM2 word received at `t_s`. Trailing `\r`, `\n` and spaces are ignored.
pub fn parse(line: &str, t_s: f64) -> Result<CompassReading, Tcm2Error> {
    let line = line.trim_end_matches(['\r', '\n', ' ']);
    let body = line.strip_prefix('$').ok_or(Tcm2Error::NotAWord)?;
    let (body, checksum) = match body.split_once('*') {
        Some((b, c)) => (b, Some(c)),
        None => (body, None),
    };
    if !body.starts_with('C') {
        return Err(Tcm2Error::NotAWord);
    }
    if let Some(c) = checksum {
        let found = (c.len() == 2)
            .then(|| u8::from_str_radix(c, 16).ok())
            .flatten()
            .ok_or_else(|| Tcm2Error::BadChecksumField(c.to_owned()))?;
        let computed = super::xor_checksum(body);
        if computed != found {
            return Err(Tcm2Error::Checksum { computed, found });
        }
    }
    let mut reading = CompassReading {
        t_s,
        heading_rad: None,
        pitch_rad: None,
        roll_rad: None,
        field_ut: None,
        temperature_c: None,
        error_code: 0,
        usable: true,
    };
    let mut field = [None::<f64>; 3];
    let bytes = body.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let letter = bytes[i] as char;
        let start = i + 1;
        let mut end = start;
        while end < bytes.len() && !bytes[end].is_ascii_alphabetic() {
            end += 1;
        }
        let value = &body[start..end];
        i = end;
        let bad = |reason| Tcm2Error::Field { field: letter, value: value.to_owned(), reason };
        if value.is_empty() && "CPRXYZTE".contains(letter) {
            // A letter with no value: the device left that field out.
            continue;
        }
        if letter == 'E' {
            reading.error_code =
                u16::from_str_radix(value, 16).map_err(|_| bad("is not a hex error code"))?;
            continue;
        }
        let number: f64 = value
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| bad("is not a number"))?;
        match letter {
            'C' => {
                if !(0.0..=360.0).contains(&number) {
                    return Err(bad("is outside 0..360 degrees"));
                }
                reading.heading_rad = Some(number.to_radians());
            }
            'P' | 'R' => {
                // Beyond its tilt range the TCM2 still sends angles (up to ±180°, with
                // E002); the reading is then unusable, not malformed.
                if number.abs() > 180.0 {
                    return Err(bad("is outside ±180 degrees"));
                }
                let slot =
                    if letter == 'P' { &mut reading.pitch_rad } else { &mut reading.roll_rad };
                *slot = Some(number.to_radians());
            }
            'X' => field[0] = Some(number),
            'Y' => field[1] = Some(number),
            'Z' => field[2] = Some(number),
            'T' => reading.temperature_c = Some(number),
            other => return Err(Tcm2Error::UnknownField(other)),
        }
    }
    if let [Some(x), Some(y), Some(z)] = field {
        reading.field_ut = Some(DVec3::new(x, y, z));
    }
    reading.usable = reading.error_code & UNUSABLE_ERRORS == 0
        && reading.heading_rad.is_some()
        && reading.pitch_rad.is_none_or(|p| p.abs() <= std::f64::consts::FRAC_PI_2);
    Ok(reading)
}

/// Format a reading as a TCM2 word with its checksum (what the simulator sends and the
/// recorder logs): heading, pitch and roll to 0.1°, the field to 0.01 µT, temperature
/// to 0.1 °C, the error code when non-zero.
#[must_use]
pub fn format(reading: &CompassReading) -> String {
    use std::fmt::Write;
    let mut body = String::from("C");
    if let Some(h) = reading.heading_rad {
        let _ = write!(body, "{:.1}", h.to_degrees().rem_euclid(360.0));
    }
    if let Some(p) = reading.pitch_rad {
        let _ = write!(body, "P{:.1}", p.to_degrees());
    }
    if let Some(r) = reading.roll_rad {
        let _ = write!(body, "R{:.1}", r.to_degrees());
    }
    if let Some(b) = reading.field_ut {
        let _ = write!(body, "X{:.2}Y{:.2}Z{:.2}", b.x, b.y, b.z);
    }
    if let Some(t) = reading.temperature_c {
        let _ = write!(body, "T{t:.1}");
    }
    if reading.error_code != 0 {
        let _ = write!(body, "E{:03X}", reading.error_code);
    }
    super::framed(&body)
}

/// Whether a raw line looks like a TCM2 word: `$C` then a digit, a field letter or the
/// end (NMEA sentences have a five-letter address there).
#[must_use]
pub fn looks_like(text: &str) -> bool {
    let b = text.as_bytes();
    b.len() >= 2
        && b[0] == b'$'
        && b[1] == b'C'
        && b.get(2).is_none_or(|c| c.is_ascii_digit() || b"PRXYZTE*.".contains(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_checksum(body: &str) -> String {
        crate::framed(body)
    }

    #[test]
    fn the_design_example_parses() {
        let word = with_checksum("C328.3P28.4R-12.4T22.3");
        let r = parse(&word, 1.5).expect("valid");
        assert!((r.heading_rad.expect("heading").to_degrees() - 328.3).abs() < 1e-9);
        assert!((r.pitch_rad.expect("pitch").to_degrees() - 28.4).abs() < 1e-9);
        assert!((r.roll_rad.expect("roll").to_degrees() + 12.4).abs() < 1e-9);
        assert_eq!(r.temperature_c, Some(22.3));
        assert!(r.usable);
        assert!((r.t_s - 1.5).abs() < f64::EPSILON);
    }

    #[test]
    fn fields_may_be_absent_and_the_field_vector_is_read() {
        let r = parse(&with_checksum("C10.0X12.50Y-3.25Z40.00"), 0.0).expect("valid");
        assert_eq!(r.pitch_rad, None);
        assert_eq!(r.field_ut, Some(DVec3::new(12.5, -3.25, 40.0)));
        let r = parse("$C", 0.0).expect("an empty word is a word");
        assert!(!r.usable, "no heading, nothing to use");
    }

    #[test]
    fn range_errors_make_the_reading_unusable() {
        for (code, usable) in [("E002", false), ("E004", false), ("E006", false), ("E001", true)] {
            let r = parse(&with_checksum(&format!("C90.0P60.0R1.0{code}")), 0.0).expect("valid");
            assert_eq!(r.usable, usable, "{code}");
        }
        // Beyond ±50° of tilt BROAD's converted TCM2 words carry angles up to ±180° with
        // E002 (../shared/data/broad/README.md): read, and unusable.
        let r = parse("$C95.8P-160.5R-95.1X0.01Y-41.57Z-16.69T21.5E002*14", 0.0).expect("valid");
        assert!(!r.usable);
        assert!((r.pitch_rad.expect("pitch").to_degrees() + 160.5).abs() < 1e-9);
    }

    #[test]
    fn bad_words_say_what_is_wrong() {
        let good = with_checksum("C328.3P28.4R-12.4");
        let mut corrupt = good.clone();
        corrupt.replace_range(3..4, "9");
        assert!(matches!(parse(&corrupt, 0.0), Err(Tcm2Error::Checksum { .. })));
        assert!(matches!(parse("$GPGGA,1", 0.0), Err(Tcm2Error::NotAWord)));
        assert!(matches!(parse("C1", 0.0), Err(Tcm2Error::NotAWord)));
        let e = parse("$C12.3.4P1", 0.0).expect_err("two dots");
        assert_eq!(e.to_string(), "field C: \"12.3.4\" is not a number");
        assert!(parse("$Cnan", 0.0).is_err(), "NaN is refused");
        assert!(parse("$C400", 0.0).is_err());
        assert!(matches!(parse("$C1Q2", 0.0), Err(Tcm2Error::UnknownField('Q'))));
        assert!(matches!(parse("$C1*G1", 0.0), Err(Tcm2Error::BadChecksumField(_))));
        assert!(parse("$C1\u{e9}", 0.0).is_err(), "non-ASCII is refused, not a panic");
    }

    #[test]
    fn format_and_parse_round_trip() {
        let r =
            parse(&with_checksum("C5.5P-3.2R170.0X1.00Y2.00Z3.00T-4.5E002"), 7.0).expect("valid");
        let again = parse(&format(&r), 7.0).expect("formatted words parse");
        assert_eq!(r, again);
    }

    #[test]
    fn tcm2_words_are_told_from_nmea_by_their_look() {
        assert!(looks_like("$C121.3P0.2R-0.3T21.5*0E"));
        assert!(looks_like("$C"));
        assert!(!looks_like("$HCHDM,121.3,M*2B"));
        assert!(!looks_like("$PTNTHPR,85.9,N,-0.9,N,0.8,N*2C"));
        assert!(!looks_like("$CCHDT,1.0,T"));
    }
}
