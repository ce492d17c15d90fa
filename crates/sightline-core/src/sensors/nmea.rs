//! NMEA 0183 sentences from GPS receivers and NMEA compasses: a hand-written field splitter
//! and decoder that never panics.
//!
//! [`parse`] takes one sentence as received (trailing `\r\n` and spaces allowed), checks the
//! `*hh` checksum when there is one (a sentence without one is accepted and says so in
//! [`Sentence::checksum_present`]), splits the fields and decodes the sentence types the
//! system uses: GGA, RMC, GSA, GLL, VTG, ZDA, HDT, HDG, HDM and True North's `$PTNTHPR`.
//! Every other well-formed sentence (GSV, TXT, `$PGRME`, AIS `!AIVDM`, ...) is kept as
//! [`Data::Other`] with its raw fields.
//!
//! Conventions:
//! - A field that is empty in the sentence is `None`.
//! - Latitude and longitude are degrees, north and east positive (`ddmm.mmmm` plus the
//!   hemisphere letter; ranges checked).
//! - UTC time of day is seconds since midnight, `f64`, fractional seconds kept (a leap
//!   second `23:59:60` gives 86 400 and more).
//! - Two-digit years map 80..=99 to 19xx and 00..=79 to 20xx; dates are checked against the
//!   calendar.
//! - Magnetic variation and deviation are signed, east positive.
//! - Numbers are plain decimals: `nan`, `inf`, exponents and hex are errors, never values.
//! - Extra trailing fields (NMEA 4.11's RMC navigational status and GSA system id, or
//!   anything newer) are accepted.
//!
//! Errors ([`NmeaError`]) name the field at fault, counted as in the NMEA standard: field 0
//! is the address (`GPGGA`), field 1 the first data field.

use std::fmt::Write as _;

use serde_json::{Map, Value, json};

use crate::geo::Geodetic;
use crate::sensors::{FixQuality, GpsFix};

/// The longest line [`parse`] looks at, in bytes. NMEA 0183 allows 82; real receivers
/// (high-precision GGA, long proprietary sentences) go past it, so this only bounds the
/// work done on garbage.
pub const MAX_LINE_LEN: usize = 1024;

/// Why a line is not a usable NMEA sentence.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NmeaError {
    /// Nothing but whitespace.
    #[error("empty line")]
    Empty,
    /// The line does not start with `$` or `!`.
    #[error("not an NMEA sentence: the line does not start with '$' or '!'")]
    NotASentence,
    /// The line is longer than [`MAX_LINE_LEN`].
    #[error("line too long: {len} bytes (at most {max})")]
    TooLong {
        /// The line's length, bytes.
        len: usize,
        /// The limit.
        max: usize,
    },
    /// A byte that is not printable ASCII.
    #[error("byte {position} of the line is not printable ASCII")]
    NonAscii {
        /// Byte offset in the (trimmed) line.
        position: usize,
    },
    /// A second sentence start inside the sentence: two sentences run together, the first
    /// one truncated.
    #[error("a '$' at byte {position} inside the sentence: a truncated sentence run into the next")]
    EmbeddedStart {
        /// Byte offset in the (trimmed) line.
        position: usize,
    },
    /// The `*hh` checksum does not match the bytes.
    #[error("checksum field: the sentence says {found:02X}, its bytes XOR to {expected:02X}")]
    Checksum {
        /// What the checksum should be: the XOR of the bytes between `$`/`!` and `*`.
        expected: u8,
        /// What the sentence's `*hh` field says.
        found: u8,
    },
    /// What follows `*` is not two hex digits.
    #[error("checksum field: {text:?} is not two hex digits")]
    BadChecksumField {
        /// The text after `*`.
        text: String,
    },
    /// Fewer fields than the sentence type needs.
    #[error("{kind} sentence too short: {found} fields after the address, needs at least {needed}")]
    TooShort {
        /// The sentence type (`GGA`, ...).
        kind: String,
        /// Data fields present.
        found: usize,
        /// Data fields needed.
        needed: usize,
    },
    /// A field that cannot be decoded.
    #[error("field {index} ({name}): {reason}")]
    Field {
        /// Field number: 0 the address, 1 the first data field.
        index: usize,
        /// What the field holds.
        name: &'static str,
        /// What is wrong with it, quoting it.
        reason: String,
    },
}

/// A calendar date, UTC.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Date {
    /// Four-digit year.
    pub year: u16,
    /// Month, 1..=12.
    pub month: u8,
    /// Day of the month, 1..=31 (checked against the month).
    pub day: u8,
}

impl Date {
    /// The day for the magnetic model; `None` if it is not a calendar date.
    #[must_use]
    pub fn to_calendar_date(&self) -> Option<crate::geo::CalendarDate> {
        let month = time::Month::try_from(self.month).ok()?;
        let d = time::Date::from_calendar_date(i32::from(self.year), month, self.day).ok()?;
        Some(crate::geo::CalendarDate {
            year: d.year(),
            ordinal_day: d.ordinal(),
        })
    }
}

impl Sentence {
    /// RMC's date, where this is an RMC sentence that carries one.
    #[must_use]
    pub fn rmc_date(&self) -> Option<crate::geo::CalendarDate> {
        match &self.data {
            Data::Rmc(rmc) => rmc.date.and_then(|d| d.to_calendar_date()),
            _ => None,
        }
    }
}

/// RMC/GLL status: whether the receiver calls the data valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Status {
    /// `A`: data valid.
    Valid,
    /// `V`: data invalid (navigation receiver warning).
    Invalid,
}

/// The NMEA 2.3+ mode indicator (RMC, GLL, VTG).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Mode {
    /// `A`: autonomous.
    Autonomous,
    /// `D`: differential.
    Differential,
    /// `E`: estimated (dead reckoning).
    Estimated,
    /// `F`: float RTK.
    FloatRtk,
    /// `M`: manual input.
    Manual,
    /// `N`: no fix, data not valid.
    NoFix,
    /// `P`: precise.
    Precise,
    /// `R`: RTK with fixed integers.
    Rtk,
    /// `S`: simulator.
    Simulated,
}

impl Mode {
    fn from_letter(c: &str) -> Option<Self> {
        Some(match c {
            "A" => Self::Autonomous,
            "D" => Self::Differential,
            "E" => Self::Estimated,
            "F" => Self::FloatRtk,
            "M" => Self::Manual,
            "N" => Self::NoFix,
            "P" => Self::Precise,
            "R" => Self::Rtk,
            "S" => Self::Simulated,
            _ => return None,
        })
    }

    /// The fix quality this mode stands for (`Precise` counts as autonomous GPS).
    #[must_use]
    pub fn quality(self) -> FixQuality {
        match self {
            Self::Autonomous | Self::Precise => FixQuality::Gps,
            Self::Differential => FixQuality::Dgps,
            Self::Estimated => FixQuality::Estimated,
            Self::FloatRtk => FixQuality::FloatRtk,
            Self::Manual => FixQuality::Manual,
            Self::NoFix => FixQuality::None,
            Self::Rtk => FixQuality::Rtk,
            Self::Simulated => FixQuality::Simulated,
        }
    }

    /// The mode's name as [`Sentence::to_json`] writes it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Autonomous => "autonomous",
            Self::Differential => "differential",
            Self::Estimated => "estimated",
            Self::FloatRtk => "float_rtk",
            Self::Manual => "manual",
            Self::NoFix => "none",
            Self::Precise => "precise",
            Self::Rtk => "rtk",
            Self::Simulated => "simulated",
        }
    }
}

/// GGA: fix data.
#[derive(Clone, Debug, PartialEq)]
pub struct Gga {
    /// UTC time of day, seconds since midnight.
    pub time_s: Option<f64>,
    /// Latitude, degrees, north positive.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees, east positive.
    pub lon_deg: Option<f64>,
    /// The quality indicator digit as sent, 0..=8.
    pub quality_code: Option<u8>,
    /// The quality indicator decoded (3, PPS, counts as [`FixQuality::Gps`]).
    pub quality: Option<FixQuality>,
    /// Satellites in use.
    pub satellites: Option<u8>,
    /// Horizontal dilution of precision.
    pub hdop: Option<f64>,
    /// Antenna height above mean sea level, metres.
    pub height_m: Option<f64>,
    /// Geoid separation (ellipsoid minus mean sea level), metres.
    pub geoid_sep_m: Option<f64>,
    /// Age of the differential corrections, seconds.
    pub dgps_age_s: Option<f64>,
    /// Differential reference station id.
    pub dgps_station: Option<u16>,
}

/// RMC: recommended minimum data.
#[derive(Clone, Debug, PartialEq)]
pub struct Rmc {
    /// UTC time of day, seconds since midnight.
    pub time_s: Option<f64>,
    /// Valid (`A`) or not (`V`).
    pub status: Option<Status>,
    /// Latitude, degrees, north positive.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees, east positive.
    pub lon_deg: Option<f64>,
    /// Speed over ground, knots.
    pub speed_knots: Option<f64>,
    /// Track made good, degrees true.
    pub track_deg: Option<f64>,
    /// UTC date.
    pub date: Option<Date>,
    /// Magnetic variation, degrees, east positive.
    pub magvar_deg: Option<f64>,
    /// NMEA 2.3+ mode indicator.
    pub mode: Option<Mode>,
    /// NMEA 4.1+ navigational status letter (`S` safe, `C` caution, `U` unsafe, `V` not
    /// valid), as sent.
    pub nav_status: Option<char>,
}

/// GSA: dilution of precision and the satellites in use.
#[derive(Clone, Debug, PartialEq)]
pub struct Gsa {
    /// `A` automatic or `M` manual 2D/3D selection, as sent.
    pub selection: Option<char>,
    /// 1 no fix, 2 2D, 3 3D.
    pub fix_type: Option<u8>,
    /// Ids of the satellites used (empty slots left out).
    pub satellites: Vec<u16>,
    /// Position dilution of precision.
    pub pdop: Option<f64>,
    /// Horizontal dilution of precision.
    pub hdop: Option<f64>,
    /// Vertical dilution of precision.
    pub vdop: Option<f64>,
    /// NMEA 4.11 GNSS system id (1 GPS, 2 GLONASS, 3 Galileo, 4 BeiDou, ...).
    pub system_id: Option<u8>,
}

/// GLL: geographic position.
#[derive(Clone, Debug, PartialEq)]
pub struct Gll {
    /// Latitude, degrees, north positive.
    pub lat_deg: Option<f64>,
    /// Longitude, degrees, east positive.
    pub lon_deg: Option<f64>,
    /// UTC time of day, seconds since midnight.
    pub time_s: Option<f64>,
    /// Valid (`A`) or not (`V`).
    pub status: Option<Status>,
    /// NMEA 2.3+ mode indicator.
    pub mode: Option<Mode>,
}

/// VTG: track and ground speed.
#[derive(Clone, Debug, PartialEq)]
pub struct Vtg {
    /// Track made good, degrees true.
    pub track_deg: Option<f64>,
    /// Track made good, degrees magnetic.
    pub track_mag_deg: Option<f64>,
    /// Speed over ground, knots.
    pub speed_knots: Option<f64>,
    /// Speed over ground, km/h.
    pub speed_kmh: Option<f64>,
    /// NMEA 2.3+ mode indicator.
    pub mode: Option<Mode>,
}

/// ZDA: UTC time and date, and the local zone.
#[derive(Clone, Debug, PartialEq)]
pub struct Zda {
    /// UTC time of day, seconds since midnight.
    pub time_s: Option<f64>,
    /// UTC date (all three of day, month and year present).
    pub date: Option<Date>,
    /// Local zone hours, -13..=13 (local = UTC + zone).
    pub zone_hours: Option<i8>,
    /// Local zone minutes, 0..=59, with the sign of the hours.
    pub zone_minutes: Option<u8>,
}

/// HDT (true) or HDM (magnetic) heading.
#[derive(Clone, Debug, PartialEq)]
pub struct Heading {
    /// Heading, degrees.
    pub heading_deg: Option<f64>,
}

/// HDG: the magnetic sensor's heading, with deviation and variation.
#[derive(Clone, Debug, PartialEq)]
pub struct Hdg {
    /// The sensor's heading, degrees.
    pub heading_deg: Option<f64>,
    /// Magnetic deviation, degrees, east positive (magnetic = sensor + deviation).
    pub deviation_deg: Option<f64>,
    /// Magnetic variation, degrees, east positive (true = magnetic + variation).
    pub variation_deg: Option<f64>,
}

/// `$PTNTHPR`: True North Technologies heading, pitch and roll with status letters (`N`
/// normal; `C`, `L`, `M`, `O`, `P`, `V` alarms and warnings).
#[derive(Clone, Debug, PartialEq)]
pub struct Hpr {
    /// Heading, degrees.
    pub heading_deg: Option<f64>,
    /// The magnetometer's status letter.
    pub heading_status: Option<char>,
    /// Pitch, degrees.
    pub pitch_deg: Option<f64>,
    /// The pitch status letter.
    pub pitch_status: Option<char>,
    /// Roll, degrees.
    pub roll_deg: Option<f64>,
    /// The roll status letter.
    pub roll_status: Option<char>,
}

/// A sentence's decoded fields.
#[derive(Clone, Debug, PartialEq)]
pub enum Data {
    /// GGA fix data.
    Gga(Gga),
    /// RMC recommended minimum.
    Rmc(Rmc),
    /// GSA DOP and satellites used.
    Gsa(Gsa),
    /// GLL geographic position.
    Gll(Gll),
    /// VTG track and speed.
    Vtg(Vtg),
    /// ZDA time and date.
    Zda(Zda),
    /// HDT true heading.
    Hdt(Heading),
    /// HDG sensor heading, deviation, variation.
    Hdg(Hdg),
    /// HDM magnetic heading.
    Hdm(Heading),
    /// `$PTNTHPR` heading, pitch, roll.
    Ptnthpr(Hpr),
    /// Any other well-formed sentence.
    Other {
        /// The sentence type: `GSV`, or the whole address of a proprietary sentence
        /// (`PGRME`).
        kind: String,
        /// The raw data fields (after the address).
        fields: Vec<String>,
    },
}

/// Whether a heading is referred to true or magnetic north.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadingRef {
    /// True north (HDT).
    True,
    /// Magnetic north (HDG, HDM, `$PTNTHPR`).
    Magnetic,
}

/// One decoded NMEA sentence.
#[derive(Clone, Debug, PartialEq)]
pub struct Sentence {
    /// The talker id (`GP`, `GN`, `HC`, ...); `P` for proprietary sentences.
    pub talker: String,
    /// Whether the sentence carried a `*hh` checksum (it matched: a wrong one is an
    /// error).
    pub checksum_present: bool,
    /// The decoded fields.
    pub data: Data,
}

/// Parses one sentence as received.
///
/// Accepts trailing (and leading) whitespace, `$` and `!` starts, and sentences without a
/// checksum. Never panics.
pub fn parse(line: &str) -> Result<Sentence, NmeaError> {
    let line = line.trim_matches(|c: char| c.is_ascii_whitespace());
    if line.is_empty() {
        return Err(NmeaError::Empty);
    }
    if line.len() > MAX_LINE_LEN {
        return Err(NmeaError::TooLong {
            len: line.len(),
            max: MAX_LINE_LEN,
        });
    }
    let bytes = line.as_bytes();
    if bytes[0] != b'$' && bytes[0] != b'!' {
        return Err(NmeaError::NotASentence);
    }
    if let Some(position) = bytes.iter().position(|&b| !(0x20..0x7f).contains(&b)) {
        return Err(NmeaError::NonAscii { position });
    }
    let rest = &line[1..];
    let (body, checksum_present) = match rest.find('*') {
        Some(star) => {
            let body = &rest[..star];
            let text = &rest[star + 1..];
            let found = parse_checksum(text)?;
            let expected = super::xor_checksum(body);
            if found != expected {
                return Err(NmeaError::Checksum { expected, found });
            }
            (body, true)
        }
        None => (rest, false),
    };
    if let Some(position) = body.find(['$', '!']) {
        return Err(NmeaError::EmbeddedStart {
            position: position + 1,
        });
    }
    let fields: Vec<&str> = body.split(',').collect();
    let address = fields.first().copied().unwrap_or("");
    let (talker, kind) = split_address(address)?;
    let f = Fields {
        kind,
        fields: &fields,
    };
    let data = match kind {
        "GGA" => Data::Gga(f.gga()?),
        "RMC" => Data::Rmc(f.rmc()?),
        "GSA" => Data::Gsa(f.gsa()?),
        "GLL" => Data::Gll(f.gll()?),
        "VTG" => Data::Vtg(f.vtg()?),
        "ZDA" => Data::Zda(f.zda()?),
        "HDT" => Data::Hdt(f.heading("T")?),
        "HDM" => Data::Hdm(f.heading("M")?),
        "HDG" => Data::Hdg(f.hdg()?),
        "PTNTHPR" => Data::Ptnthpr(f.hpr()?),
        _ => Data::Other {
            kind: kind.to_owned(),
            fields: fields[1..].iter().map(|s| (*s).to_owned()).collect(),
        },
    };
    Ok(Sentence {
        talker: talker.to_owned(),
        checksum_present,
        data,
    })
}

fn parse_checksum(text: &str) -> Result<u8, NmeaError> {
    let bad = || NmeaError::BadChecksumField {
        text: text.to_owned(),
    };
    if text.len() != 2 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    u8::from_str_radix(text, 16).map_err(|_| bad())
}

/// Splits the address into talker and type: `GPGGA` → (`GP`, `GGA`); proprietary `PGRME`
/// → (`P`, `PGRME`).
fn split_address(address: &str) -> Result<(&str, &str), NmeaError> {
    let bad = |why: &str| NmeaError::Field {
        index: 0,
        name: "address",
        reason: format!("{address:?} {why}"),
    };
    if address.is_empty() {
        return Err(bad("is empty"));
    }
    if !address
        .bytes()
        .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit())
    {
        return Err(bad("is not upper-case letters and digits"));
    }
    if address.starts_with('P') {
        if address.len() < 2 {
            return Err(bad("is a proprietary prefix without a maker code"));
        }
        return Ok(("P", address));
    }
    if address.len() != 5 || !address.as_bytes()[..2].iter().all(u8::is_ascii_uppercase) {
        return Err(bad("is not a two-letter talker id and a three-letter type"));
    }
    Ok(address.split_at(2))
}

/// The fields of one sentence, with the decoding helpers (field 0 is the address).
struct Fields<'a> {
    kind: &'a str,
    fields: &'a [&'a str],
}

impl Fields<'_> {
    fn need(&self, data_fields: usize) -> Result<(), NmeaError> {
        let found = self.fields.len().saturating_sub(1);
        if found < data_fields {
            return Err(NmeaError::TooShort {
                kind: self.kind.to_owned(),
                found,
                needed: data_fields,
            });
        }
        Ok(())
    }

    /// The field's text; missing trailing fields read as empty.
    fn get(&self, i: usize) -> &str {
        self.fields.get(i).copied().unwrap_or("")
    }

    fn f64(&self, i: usize, name: &'static str) -> Result<Option<f64>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        decimal(s)
            .map(Some)
            .ok_or_else(|| field_err(i, name, format!("{s:?} is not a decimal number")))
    }

    fn nonneg(&self, i: usize, name: &'static str) -> Result<Option<f64>, NmeaError> {
        match self.f64(i, name)? {
            Some(v) if v < 0.0 => Err(field_err(i, name, format!("{:?} is negative", self.get(i)))),
            v => Ok(v),
        }
    }

    fn angle(&self, i: usize, name: &'static str) -> Result<Option<f64>, NmeaError> {
        match self.f64(i, name)? {
            Some(v) if !(0.0..=360.0).contains(&v) => Err(field_err(
                i,
                name,
                format!("{:?} is not an angle in 0..=360 degrees", self.get(i)),
            )),
            v => Ok(v),
        }
    }

    fn uint<T: TryFrom<u64>>(
        &self,
        i: usize,
        name: &'static str,
        max: u64,
    ) -> Result<Option<T>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        let v = digits(s)
            .filter(|&v| v <= max)
            .ok_or_else(|| field_err(i, name, format!("{s:?} is not an integer in 0..={max}")))?;
        T::try_from(v)
            .map(Some)
            .map_err(|_| field_err(i, name, format!("{s:?} is out of range")))
    }

    /// A one-letter field that must be one of `allowed`.
    fn letter(
        &self,
        i: usize,
        name: &'static str,
        allowed: &str,
    ) -> Result<Option<char>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        let mut chars = s.chars();
        match (chars.next(), chars.next()) {
            (Some(c), None) if allowed.contains(c) => Ok(Some(c)),
            _ => Err(field_err(
                i,
                name,
                format!("{s:?} is not one of {allowed:?}"),
            )),
        }
    }

    /// A unit letter that must be `unit` when present.
    fn unit(&self, i: usize, name: &'static str, unit: &str) -> Result<(), NmeaError> {
        let s = self.get(i);
        if s.is_empty() || s == unit {
            Ok(())
        } else {
            Err(field_err(i, name, format!("{s:?} is not {unit:?}")))
        }
    }

    fn status(&self, i: usize) -> Result<Option<Status>, NmeaError> {
        Ok(self.letter(i, "status", "AV")?.map(|c| {
            if c == 'A' {
                Status::Valid
            } else {
                Status::Invalid
            }
        }))
    }

    fn mode(&self, i: usize) -> Result<Option<Mode>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        Mode::from_letter(s)
            .map(Some)
            .ok_or_else(|| field_err(i, "mode", format!("{s:?} is not one of \"ADEFMNPRS\"")))
    }

    /// A signed value with an E/W letter: east positive.
    fn east_west(
        &self,
        i: usize,
        name: &'static str,
        letter_name: &'static str,
    ) -> Result<Option<f64>, NmeaError> {
        let v = self.f64(i, name)?;
        let dir = self.letter(i + 1, letter_name, "EW")?;
        Ok(match (v, dir) {
            (Some(v), Some('W')) => Some(-v),
            (v, _) => v,
        })
    }

    /// UTC time of day `hhmmss[.sss]`, seconds since midnight.
    fn time(&self, i: usize) -> Result<Option<f64>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        let bad = || field_err(i, "UTC time", format!("{s:?} is not hhmmss.sss"));
        let (int, frac) = s.split_once('.').unwrap_or((s, ""));
        if int.len() != 6 || !frac.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        let hh = digits(&int[0..2]).ok_or_else(bad)?;
        let mm = digits(&int[2..4]).ok_or_else(bad)?;
        let ss = decimal(&s[4..]).ok_or_else(bad)?;
        if hh > 23 || mm > 59 || ss >= 61.0 {
            return Err(field_err(
                i,
                "UTC time",
                format!("{s:?} is not a time of day"),
            ));
        }
        Ok(Some((hh * 3600 + mm * 60) as f64 + ss))
    }

    /// RMC's date `ddmmyy`.
    fn date_ddmmyy(&self, i: usize) -> Result<Option<Date>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        let bad = || field_err(i, "date", format!("{s:?} is not ddmmyy"));
        if s.len() != 6 {
            return Err(bad());
        }
        let day = digits(&s[0..2]).ok_or_else(bad)?;
        let month = digits(&s[2..4]).ok_or_else(bad)?;
        let yy = digits(&s[4..6]).ok_or_else(bad)?;
        let year = if yy >= 80 { 1900 + yy } else { 2000 + yy };
        calendar(year, month, day)
            .map(Some)
            .ok_or_else(|| field_err(i, "date", format!("{s:?} is not a calendar date")))
    }

    /// Latitude or longitude `dddmm.mmmm` at `i`, hemisphere letter at `i + 1`.
    fn coordinate(&self, i: usize, lat: bool) -> Result<Option<f64>, NmeaError> {
        let (name, hem_name, hems, max_deg) = if lat {
            ("latitude", "N/S", "NS", 90.0)
        } else {
            ("longitude", "E/W", "EW", 180.0)
        };
        let s = self.get(i);
        let hem = self.letter(i + 1, hem_name, hems)?;
        if s.is_empty() {
            return match hem {
                None => Ok(None),
                Some(_) => Err(field_err(i, name, "is empty but its hemisphere is given")),
            };
        }
        let bad = || {
            let form = if lat { "ddmm.mmmm" } else { "dddmm.mmmm" };
            field_err(i, name, format!("{s:?} is not {form}"))
        };
        let (int, frac) = s.split_once('.').unwrap_or((s, ""));
        if int.len() < 3 || !int.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        if !frac.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad());
        }
        let split = int.len() - 2;
        let deg = digits(&int[..split]).ok_or_else(bad)? as f64;
        let minutes = decimal(&s[split..]).ok_or_else(bad)?;
        if minutes >= 60.0 {
            return Err(field_err(i, name, format!("{s:?} has 60 or more minutes")));
        }
        let v = deg + minutes / 60.0;
        if v > max_deg {
            return Err(field_err(
                i,
                name,
                format!("{s:?} is beyond {max_deg} degrees"),
            ));
        }
        match hem {
            None => Err(field_err(
                i + 1,
                hem_name,
                format!("is empty but the {name} is given"),
            )),
            Some('S' | 'W') => Ok(Some(-v)),
            Some(_) => Ok(Some(v)),
        }
    }

    fn gga(&self) -> Result<Gga, NmeaError> {
        self.need(9)?;
        let quality_code = self.uint::<u8>(6, "quality", 8)?;
        let quality = quality_code.map(|q| match q {
            0 => FixQuality::None,
            2 => FixQuality::Dgps,
            4 => FixQuality::Rtk,
            5 => FixQuality::FloatRtk,
            6 => FixQuality::Estimated,
            7 => FixQuality::Manual,
            8 => FixQuality::Simulated,
            _ => FixQuality::Gps,
        });
        self.unit(10, "altitude unit", "M")?;
        self.unit(12, "geoid separation unit", "M")?;
        Ok(Gga {
            time_s: self.time(1)?,
            lat_deg: self.coordinate(2, true)?,
            lon_deg: self.coordinate(4, false)?,
            quality_code,
            quality,
            satellites: self.uint(7, "satellites", 99)?,
            hdop: self.nonneg(8, "HDOP")?,
            height_m: self.f64(9, "altitude")?,
            geoid_sep_m: self.f64(11, "geoid separation")?,
            dgps_age_s: self.nonneg(13, "DGPS age")?,
            dgps_station: self.uint(14, "DGPS station", 9999)?,
        })
    }

    fn rmc(&self) -> Result<Rmc, NmeaError> {
        self.need(9)?;
        Ok(Rmc {
            time_s: self.time(1)?,
            status: self.status(2)?,
            lat_deg: self.coordinate(3, true)?,
            lon_deg: self.coordinate(5, false)?,
            speed_knots: self.nonneg(7, "speed")?,
            track_deg: self.angle(8, "track")?,
            date: self.date_ddmmyy(9)?,
            magvar_deg: self.east_west(10, "magnetic variation", "variation E/W")?,
            mode: self.mode(12)?,
            nav_status: self.letter(13, "navigational status", "SCUV")?,
        })
    }

    fn gsa(&self) -> Result<Gsa, NmeaError> {
        self.need(17)?;
        let fix_type = self.uint::<u8>(2, "fix type", 3)?;
        if fix_type == Some(0) {
            return Err(field_err(2, "fix type", "\"0\" is not 1, 2 or 3"));
        }
        let mut satellites = Vec::new();
        for i in 3..=14 {
            if let Some(id) = self.uint::<u16>(i, "satellite id", 999)? {
                satellites.push(id);
            }
        }
        Ok(Gsa {
            selection: self.letter(1, "selection mode", "AM")?,
            fix_type,
            satellites,
            pdop: self.nonneg(15, "PDOP")?,
            hdop: self.nonneg(16, "HDOP")?,
            vdop: self.nonneg(17, "VDOP")?,
            system_id: self.uint(18, "system id", 15)?,
        })
    }

    fn gll(&self) -> Result<Gll, NmeaError> {
        self.need(4)?;
        Ok(Gll {
            lat_deg: self.coordinate(1, true)?,
            lon_deg: self.coordinate(3, false)?,
            time_s: self.time(5)?,
            status: self.status(6)?,
            mode: self.mode(7)?,
        })
    }

    fn vtg(&self) -> Result<Vtg, NmeaError> {
        self.need(4)?;
        // NMEA 2.0+: track,T,track,M,speed,N,speed,K[,mode]; older: track,track,knots,kmh.
        if self.get(2) == "T" || self.fields.len() > 6 {
            self.need(8)?;
            self.unit(2, "true track unit", "T")?;
            self.unit(4, "magnetic track unit", "M")?;
            self.unit(6, "knots unit", "N")?;
            self.unit(8, "km/h unit", "K")?;
            Ok(Vtg {
                track_deg: self.angle(1, "true track")?,
                track_mag_deg: self.angle(3, "magnetic track")?,
                speed_knots: self.nonneg(5, "speed in knots")?,
                speed_kmh: self.nonneg(7, "speed in km/h")?,
                mode: self.mode(9)?,
            })
        } else {
            Ok(Vtg {
                track_deg: self.angle(1, "true track")?,
                track_mag_deg: self.angle(2, "magnetic track")?,
                speed_knots: self.nonneg(3, "speed in knots")?,
                speed_kmh: self.nonneg(4, "speed in km/h")?,
                mode: None,
            })
        }
    }

    fn zda(&self) -> Result<Zda, NmeaError> {
        self.need(4)?;
        let day = self.uint::<u8>(2, "day", 31)?;
        let month = self.uint::<u8>(3, "month", 12)?;
        let year = self.uint::<u16>(4, "year", 9999)?;
        let date = match (year, month, day) {
            (None, None, None) => None,
            (Some(y), Some(m), Some(d)) => Some(
                calendar(u64::from(y), u64::from(m), u64::from(d)).ok_or_else(|| {
                    field_err(
                        2,
                        "day",
                        format!("{y:04}-{m:02}-{d:02} is not a calendar date"),
                    )
                })?,
            ),
            _ => {
                return Err(field_err(
                    2,
                    "day",
                    "day, month and year (fields 2 to 4) must be all given or all empty",
                ));
            }
        };
        let zone_hours = match self.get(5) {
            "" => None,
            s => Some(
                signed_int(s)
                    .and_then(|v| i8::try_from(v).ok())
                    .filter(|v| (-13..=13).contains(v))
                    .ok_or_else(|| field_err(5, "zone hours", format!("{s:?} is not -13..=13")))?,
            ),
        };
        Ok(Zda {
            time_s: self.time(1)?,
            date,
            zone_hours,
            zone_minutes: self.uint(6, "zone minutes", 59)?,
        })
    }

    fn heading(&self, reference: &str) -> Result<Heading, NmeaError> {
        self.need(1)?;
        self.unit(2, "heading reference", reference)?;
        Ok(Heading {
            heading_deg: self.angle(1, "heading")?,
        })
    }

    fn hdg(&self) -> Result<Hdg, NmeaError> {
        self.need(1)?;
        Ok(Hdg {
            heading_deg: self.angle(1, "heading")?,
            deviation_deg: self.east_west(2, "deviation", "deviation E/W")?,
            variation_deg: self.east_west(4, "variation", "variation E/W")?,
        })
    }

    fn hpr(&self) -> Result<Hpr, NmeaError> {
        const STATUS: &str = "CLMNOPV";
        self.need(5)?;
        let pitch_deg = self.f64(3, "pitch")?;
        if pitch_deg.is_some_and(|p| !(-90.0..=90.0).contains(&p)) {
            return Err(field_err(
                3,
                "pitch",
                format!("{:?} is not in -90..=90", self.get(3)),
            ));
        }
        let roll_deg = self.f64(5, "roll")?;
        if roll_deg.is_some_and(|r| !(-180.0..=180.0).contains(&r)) {
            return Err(field_err(
                5,
                "roll",
                format!("{:?} is not in -180..=180", self.get(5)),
            ));
        }
        Ok(Hpr {
            heading_deg: self.angle(1, "heading")?,
            heading_status: self.letter(2, "heading status", STATUS)?,
            pitch_deg,
            pitch_status: self.letter(4, "pitch status", STATUS)?,
            roll_deg,
            roll_status: self.letter(6, "roll status", STATUS)?,
        })
    }
}

fn field_err(index: usize, name: &'static str, reason: impl Into<String>) -> NmeaError {
    NmeaError::Field {
        index,
        name,
        reason: reason.into(),
    }
}

/// A plain decimal number: optional sign, digits, optional point and digits. No `nan`,
/// `inf`, exponent or hex; the result is finite.
fn decimal(s: &str) -> Option<f64> {
    let unsigned = s.strip_prefix(['+', '-']).unwrap_or(s);
    let (int, frac) = unsigned.split_once('.').unwrap_or((unsigned, ""));
    let ok = !(int.is_empty() && frac.is_empty())
        && int.bytes().all(|b| b.is_ascii_digit())
        && frac.bytes().all(|b| b.is_ascii_digit());
    if !ok {
        return None;
    }
    s.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Unsigned decimal digits only (at most 18 of them).
fn digits(s: &str) -> Option<u64> {
    if s.is_empty() || s.len() > 18 || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok()
}

fn signed_int(s: &str) -> Option<i64> {
    match s.strip_prefix('-') {
        Some(rest) => digits(rest).map(|v| -(v as i64)),
        None => digits(s.strip_prefix('+').unwrap_or(s)).map(|v| v as i64),
    }
}

fn calendar(year: u64, month: u64, day: u64) -> Option<Date> {
    let year = i32::try_from(year).ok()?;
    let month_t = time::Month::try_from(u8::try_from(month).ok()?).ok()?;
    let d = time::Date::from_calendar_date(year, month_t, u8::try_from(day).ok()?).ok()?;
    Some(Date {
        year: u16::try_from(d.year()).ok()?,
        month: u8::from(d.month()),
        day: d.day(),
    })
}

/// `hh:mm:ss.sss` for seconds since midnight (a leap second shows as `23:59:60.xxx`).
#[must_use]
pub fn format_time_of_day(time_s: f64) -> String {
    let mut ms = (time_s.max(0.0) * 1000.0).round() as u64;
    if time_s < 86_400.0 {
        // Rounding must not carry 23:59:59.9996 into the next day.
        ms = ms.min(86_399_999);
    }
    let (h, m, s_ms) = if ms >= 86_400_000 {
        (23, 59, ms - 86_400_000 + 60_000)
    } else {
        (ms / 3_600_000, ms / 60_000 % 60, ms % 60_000)
    };
    format!("{h:02}:{m:02}:{:02}.{:03}", s_ms / 1000, s_ms % 1000)
}

fn format_datetime(date: Date, time_s: f64) -> String {
    let mut out = format!("{:04}-{:02}-{:02}T", date.year, date.month, date.day);
    let _ = write!(out, "{}Z", format_time_of_day(time_s));
    out
}

impl Sentence {
    /// The sentence type: `GGA`, `RMC`, ..., `PTNTHPR`, or an [`Data::Other`]'s type.
    #[must_use]
    pub fn kind(&self) -> &str {
        match &self.data {
            Data::Gga(_) => "GGA",
            Data::Rmc(_) => "RMC",
            Data::Gsa(_) => "GSA",
            Data::Gll(_) => "GLL",
            Data::Vtg(_) => "VTG",
            Data::Zda(_) => "ZDA",
            Data::Hdt(_) => "HDT",
            Data::Hdg(_) => "HDG",
            Data::Hdm(_) => "HDM",
            Data::Ptnthpr(_) => "PTNTHPR",
            Data::Other { kind, .. } => kind,
        }
    }

    /// The UTC time of day the sentence carries (GGA, RMC, GLL, ZDA), seconds since
    /// midnight.
    #[must_use]
    pub fn utc_time_s(&self) -> Option<f64> {
        match &self.data {
            Data::Gga(g) => g.time_s,
            Data::Rmc(r) => r.time_s,
            Data::Gll(g) => g.time_s,
            Data::Zda(z) => z.time_s,
            _ => None,
        }
    }

    /// A position report, from a GGA with quality ≥ 1 or an RMC/GLL with status `A` and a
    /// mode other than `N`, when latitude and longitude are both given. Height: GGA's
    /// altitude above mean sea level (`NaN` when empty); RMC and GLL have none (`NaN`).
    /// `t_s` is the receive time.
    #[must_use]
    pub fn fix(&self, t_s: f64) -> Option<GpsFix> {
        let make = |lat: f64, lon: f64, height_m: f64, quality| GpsFix {
            t_s,
            position: Geodetic::from_degrees(lat, lon, height_m),
            quality,
            satellites: None,
            hdop: None,
            utc_time_s: None,
        };
        match &self.data {
            Data::Gga(g) => {
                let quality = g.quality.filter(|&q| q != FixQuality::None)?;
                Some(GpsFix {
                    satellites: g.satellites,
                    hdop: g.hdop,
                    utc_time_s: g.time_s,
                    ..make(
                        g.lat_deg?,
                        g.lon_deg?,
                        g.height_m.unwrap_or(f64::NAN),
                        quality,
                    )
                })
            }
            Data::Rmc(r) => Some(GpsFix {
                utc_time_s: r.time_s,
                ..make(
                    r.lat_deg?,
                    r.lon_deg?,
                    f64::NAN,
                    fix_quality(r.status, r.mode)?,
                )
            }),
            Data::Gll(g) => Some(GpsFix {
                utc_time_s: g.time_s,
                ..make(
                    g.lat_deg?,
                    g.lon_deg?,
                    f64::NAN,
                    fix_quality(g.status, g.mode)?,
                )
            }),
            _ => None,
        }
    }

    /// The heading of an HDT, HDG, HDM or `$PTNTHPR`, degrees, and its reference. HDG's is
    /// the sensor heading plus the deviation where one is given (magnetic); the variation
    /// is not applied.
    #[must_use]
    pub fn heading(&self) -> Option<(f64, HeadingRef)> {
        match &self.data {
            Data::Hdt(h) => h.heading_deg.map(|d| (d, HeadingRef::True)),
            Data::Hdm(h) => h.heading_deg.map(|d| (d, HeadingRef::Magnetic)),
            Data::Hdg(h) => h.heading_deg.map(|d| {
                let m = (d + h.deviation_deg.unwrap_or(0.0)).rem_euclid(360.0);
                (m, HeadingRef::Magnetic)
            }),
            Data::Ptnthpr(h) => h.heading_deg.map(|d| (d, HeadingRef::Magnetic)),
            _ => None,
        }
    }

    /// The heading in degrees (see [`Sentence::heading`] for its reference).
    #[must_use]
    pub fn heading_deg(&self) -> Option<f64> {
        self.heading().map(|(d, _)| d)
    }

    /// The sentence as one JSON object, as `sightline decode` prints it: `"type"`,
    /// `"talker"` and the decoded fields by name, units in the keys (`lat_deg`, `height_m`
    /// above mean sea level, `speed_knots`, ...). Fields empty in the sentence are left
    /// out. `"time"` is the UTC time of day `hh:mm:ss.sss`, or for RMC and ZDA with a date
    /// `YYYY-MM-DDThh:mm:ss.sssZ`.
    #[must_use]
    pub fn to_json(&self) -> Value {
        let mut o = Obj(Map::new());
        o.put("type", Some(self.kind()));
        o.put("talker", Some(self.talker.as_str()));
        match &self.data {
            Data::Gga(g) => {
                o.put("time", g.time_s.map(format_time_of_day));
                o.put("lat_deg", g.lat_deg);
                o.put("lon_deg", g.lon_deg);
                o.put("quality", g.quality.map(|q| json!(q)));
                o.put("quality_code", g.quality_code);
                o.put("satellites", g.satellites);
                o.put("hdop", g.hdop);
                o.put("height_m", g.height_m);
                o.put("geoid_sep_m", g.geoid_sep_m);
                o.put("dgps_age_s", g.dgps_age_s);
                o.put("dgps_station", g.dgps_station);
            }
            Data::Rmc(r) => {
                o.put("time", time_json(r.date, r.time_s));
                o.put("status", r.status.map(status_name));
                o.put("lat_deg", r.lat_deg);
                o.put("lon_deg", r.lon_deg);
                o.put("speed_knots", r.speed_knots);
                o.put("track_deg", r.track_deg);
                o.put("magvar_deg", r.magvar_deg);
                o.put("mode", r.mode.map(Mode::name));
                o.put("nav_status", r.nav_status.map(String::from));
            }
            Data::Gsa(g) => {
                o.put("selection", g.selection.map(String::from));
                o.put(
                    "fix",
                    g.fix_type.map(|t| match t {
                        1 => "none",
                        2 => "2d",
                        _ => "3d",
                    }),
                );
                o.put("satellites", Some(json!(g.satellites)));
                o.put("pdop", g.pdop);
                o.put("hdop", g.hdop);
                o.put("vdop", g.vdop);
                o.put("system_id", g.system_id);
            }
            Data::Gll(g) => {
                o.put("time", g.time_s.map(format_time_of_day));
                o.put("lat_deg", g.lat_deg);
                o.put("lon_deg", g.lon_deg);
                o.put("status", g.status.map(status_name));
                o.put("mode", g.mode.map(Mode::name));
            }
            Data::Vtg(v) => {
                o.put("track_deg", v.track_deg);
                o.put("track_mag_deg", v.track_mag_deg);
                o.put("speed_knots", v.speed_knots);
                o.put("speed_kmh", v.speed_kmh);
                o.put("mode", v.mode.map(Mode::name));
            }
            Data::Zda(z) => {
                o.put("time", time_json(z.date, z.time_s));
                o.put("zone_hours", z.zone_hours);
                o.put("zone_minutes", z.zone_minutes);
            }
            Data::Hdt(h) | Data::Hdm(h) => o.put("heading_deg", h.heading_deg),
            Data::Hdg(h) => {
                o.put("heading_deg", h.heading_deg);
                o.put("deviation_deg", h.deviation_deg);
                o.put("variation_deg", h.variation_deg);
            }
            Data::Ptnthpr(h) => {
                o.put("heading_deg", h.heading_deg);
                o.put("heading_status", h.heading_status.map(String::from));
                o.put("pitch_deg", h.pitch_deg);
                o.put("pitch_status", h.pitch_status.map(String::from));
                o.put("roll_deg", h.roll_deg);
                o.put("roll_status", h.roll_status.map(String::from));
            }
            Data::Other { fields, .. } => o.put("fields", Some(json!(fields))),
        }
        if let Some((_, reference)) = self.heading() {
            o.put(
                "heading_ref",
                Some(match reference {
                    HeadingRef::True => "true",
                    HeadingRef::Magnetic => "magnetic",
                }),
            );
        }
        Value::Object(o.0)
    }
}

/// GGA quality from an RMC/GLL status and mode: a fix needs status `A` and a mode other than
/// `N` (no mode letter, before NMEA 2.3: autonomous).
fn fix_quality(status: Option<Status>, mode: Option<Mode>) -> Option<FixQuality> {
    if status != Some(Status::Valid) {
        return None;
    }
    let q = mode.map_or(FixQuality::Gps, Mode::quality);
    (q != FixQuality::None).then_some(q)
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Valid => "valid",
        Status::Invalid => "invalid",
    }
}

fn time_json(date: Option<Date>, time_s: Option<f64>) -> Option<String> {
    match (date, time_s) {
        (Some(d), Some(t)) => Some(format_datetime(d, t)),
        (None, Some(t)) => Some(format_time_of_day(t)),
        (Some(d), None) => Some(format!("{:04}-{:02}-{:02}", d.year, d.month, d.day)),
        (None, None) => None,
    }
}

/// A JSON object that leaves out absent values.
struct Obj(Map<String, Value>);

impl Obj {
    fn put<V: Into<Value>>(&mut self, key: &str, v: Option<V>) {
        if let Some(v) = v {
            let v = v.into();
            // A non-finite number would serialise as null; never put one in.
            if !v.is_null() {
                self.0.insert(key.to_owned(), v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok(line: &str) -> Sentence {
        match parse(line) {
            Ok(s) => s,
            Err(e) => panic!("{line}: {e}"),
        }
    }

    fn err(line: &str) -> NmeaError {
        match parse(line) {
            Ok(s) => panic!("{line}: accepted as {s:?}"),
            Err(e) => e,
        }
    }

    fn close(a: Option<f64>, b: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() < 1e-9)
    }

    /// Builds a sentence with a correct checksum from its body.
    fn with_checksum(body: &str) -> String {
        crate::sensors::framed(body)
    }

    #[test]
    fn gga_from_nmea_rtk() {
        let s = ok(
            "$GNGGA,133900.00,4134.50180323,N,09345.03586581,W,4,19,0.7,280.827,M,-31.442,M,6.0,0002*61\r\n",
        );
        assert_eq!(s.talker, "GN");
        assert!(s.checksum_present);
        let Data::Gga(g) = &s.data else {
            panic!("{s:?}")
        };
        assert!(close(g.time_s, 13.0 * 3600.0 + 39.0 * 60.0));
        // Every digit counts: 1e-8 minute is 1.7e-10 degree.
        let lat = g.lat_deg.unwrap_or(f64::NAN);
        assert!((lat - (41.0 + 34.501_803_23 / 60.0)).abs() < 1e-13);
        assert!((lat - (41.0 + 34.501_803_22 / 60.0)).abs() > 1e-10);
        assert!(close(g.lon_deg, -(93.0 + 45.035_865_81 / 60.0)));
        assert_eq!(g.quality, Some(FixQuality::Rtk));
        assert_eq!(g.satellites, Some(19));
        assert!(close(g.hdop, 0.7));
        assert!(close(g.height_m, 280.827));
        assert!(close(g.geoid_sep_m, -31.442));
        assert!(close(g.dgps_age_s, 6.0));
        assert_eq!(g.dgps_station, Some(2));
        let fix = s.fix(12.5).expect("fix");
        assert!((fix.t_s - 12.5).abs() < f64::EPSILON);
        assert_eq!(fix.quality, FixQuality::Rtk);
        assert!((fix.position.height_m - 280.827).abs() < 1e-9);
        assert!((fix.position.lat_deg() - 41.575_030_053_833).abs() < 1e-9);
        let j = s.to_json();
        assert_eq!(j["type"], "GGA");
        assert_eq!(j["quality"], "rtk");
        assert_eq!(j["time"], "13:39:00.000");
        assert_eq!(j["height_m"], 280.827);
    }

    #[test]
    fn gga_quality_digits_and_no_fix() {
        // GPSmap-76S: simulator mode, quality 8.
        let s = ok("$GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,*7F");
        assert_eq!(s.fix(0.0).map(|f| f.quality), Some(FixQuality::Simulated));
        // telit-he910: no fix, all empty.
        let s = ok("$GPGGA,,,,,,0,00,99.99,,,,,,*48");
        let Data::Gga(g) = &s.data else { panic!() };
        assert_eq!((g.time_s, g.lat_deg, g.height_m), (None, None, None));
        assert_eq!(g.quality, Some(FixQuality::None));
        assert!(s.fix(0.0).is_none());
        for (digit, q) in [
            (3, FixQuality::Gps),
            (5, FixQuality::FloatRtk),
            (6, FixQuality::Estimated),
            (7, FixQuality::Manual),
        ] {
            let line = with_checksum(&format!(
                "GPGGA,125106,3854.5087,N,07726.4523,W,{digit},10,2.0,268.8,M,-33.9,M,,"
            ));
            assert_eq!(ok(&line).fix(0.0).map(|f| f.quality), Some(q));
        }
        let e = err(&with_checksum(
            "GPGGA,125106,3854.5087,N,07726.4523,W,9,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert!(
            matches!(
                e,
                NmeaError::Field {
                    index: 6,
                    name: "quality",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn rmc_from_quectel_with_nmea_411_nav_status() {
        let s =
            ok("$GPRMC,022021.00,A,3644.759368,S,17444.072860,E,0.0,301.9,071020,18.3,E,A,V*6E");
        let Data::Rmc(r) = &s.data else { panic!() };
        assert!(close(r.time_s, 2.0 * 3600.0 + 20.0 * 60.0 + 21.0));
        assert_eq!(r.status, Some(Status::Valid));
        assert!(close(r.lat_deg, -(36.0 + 44.759_368 / 60.0)));
        assert!(close(r.lon_deg, 174.0 + 44.072_86 / 60.0));
        assert!(close(r.speed_knots, 0.0));
        assert!(close(r.track_deg, 301.9));
        assert_eq!(
            r.date,
            Some(Date {
                year: 2020,
                month: 10,
                day: 7
            })
        );
        assert!(close(r.magvar_deg, 18.3));
        assert_eq!(r.mode, Some(Mode::Autonomous));
        assert_eq!(r.nav_status, Some('V'));
        let fix = s.fix(1.0).expect("fix");
        assert!(fix.position.height_m.is_nan());
        assert_eq!(fix.quality, FixQuality::Gps);
        assert_eq!(s.to_json()["time"], "2020-10-07T02:20:21.000Z");
    }

    #[test]
    fn rmc_void_and_old_style_and_1990s_date() {
        // GPSmap-76S: status V, simulator mode, magvar W.
        let s = ok("$GPRMC,125106,V,3854.5087,N,07726.4523,W,0.0,0.0,241011,10.5,W,S*28");
        let Data::Rmc(r) = &s.data else { panic!() };
        assert!(close(r.magvar_deg, -10.5));
        assert!(s.fix(0.0).is_none());
        // An NMEA 2.0 RMC (no mode letter) from 1999.
        let s = ok(&with_checksum(
            "GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,191199,020.3,E",
        ));
        let Data::Rmc(r) = &s.data else { panic!() };
        assert_eq!(
            r.date,
            Some(Date {
                year: 1999,
                month: 11,
                day: 19
            })
        );
        assert_eq!(s.fix(0.0).map(|f| f.quality), Some(FixQuality::Gps));
        // Mode N: no fix even with status A.
        let s = ok(&with_checksum(
            "GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,191199,020.3,E,N",
        ));
        assert!(s.fix(0.0).is_none());
        // 30 February is not a date.
        let e = err(&with_checksum(
            "GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,300299,020.3,E",
        ));
        assert!(
            matches!(
                e,
                NmeaError::Field {
                    index: 9,
                    name: "date",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn gsa_with_beidou_and_system_id() {
        let s = ok("$BDGSA,A,3,214,,,,,,,,,,,,2.1,1.1,1.7*11");
        assert_eq!(s.talker, "BD");
        let Data::Gsa(g) = &s.data else { panic!() };
        assert_eq!(g.selection, Some('A'));
        assert_eq!(g.fix_type, Some(3));
        assert_eq!(g.satellites, vec![214]);
        assert!(close(g.pdop, 2.1) && close(g.hdop, 1.1) && close(g.vdop, 1.7));
        assert_eq!(g.system_id, None);
        let s = ok("$GPGSA,A,2,06,07,11,19,22,28,30,,,,,,1.4,1.1,0.8,1*23");
        let Data::Gsa(g) = &s.data else { panic!() };
        assert_eq!(g.satellites.len(), 7);
        assert_eq!(g.system_id, Some(1));
        assert_eq!(s.to_json()["fix"], "2d");
    }

    #[test]
    fn gll_valid_void_and_empty() {
        let s = ok("$GPGLL,3854.5087,N,07726.4523,W,125106,V,S*55");
        let Data::Gll(g) = &s.data else { panic!() };
        assert_eq!(g.status, Some(Status::Invalid));
        assert_eq!(g.mode, Some(Mode::Simulated));
        assert!(s.fix(0.0).is_none());
        let s = ok("$GPGLL,,,,,,V,N*64");
        let Data::Gll(g) = &s.data else { panic!() };
        assert_eq!((g.lat_deg, g.lon_deg, g.time_s), (None, None, None));
        let s = ok(&with_checksum(
            "GPGLL,5050.4126,N,00420.8228,E,101500.00,A,A",
        ));
        let fix = s.fix(3.0).expect("fix");
        assert!((fix.position.lon_deg() - (4.0 + 20.8228 / 60.0)).abs() < 1e-9);
        assert_eq!(fix.utc_time_s, Some(36900.0));
    }

    #[test]
    fn vtg_both_forms() {
        let s = ok("$GPVTG,301.9,T,283.6,M,0.0,N,0.0,K,A*27");
        let Data::Vtg(v) = &s.data else { panic!() };
        assert!(close(v.track_deg, 301.9) && close(v.track_mag_deg, 283.6));
        assert_eq!(v.mode, Some(Mode::Autonomous));
        let s = ok("$GPVTG,,T,,M,,N,,K,N*2C");
        let Data::Vtg(v) = &s.data else { panic!() };
        assert_eq!((v.track_deg, v.speed_knots), (None, None));
        let s = ok(&with_checksum("GPVTG,054.7,034.4,005.5,010.2"));
        let Data::Vtg(v) = &s.data else { panic!() };
        assert!(close(v.speed_kmh, 10.2));
    }

    #[test]
    fn zda_with_zone() {
        let s = ok("$GPZDA,094737,20,08,2018,-01,00*6B");
        let Data::Zda(z) = &s.data else { panic!() };
        assert!(close(z.time_s, 9.0 * 3600.0 + 47.0 * 60.0 + 37.0));
        assert_eq!(
            z.date,
            Some(Date {
                year: 2018,
                month: 8,
                day: 20
            })
        );
        assert_eq!((z.zone_hours, z.zone_minutes), (Some(-1), Some(0)));
        assert_eq!(s.to_json()["time"], "2018-08-20T09:47:37.000Z");
        let e = err(&with_checksum("GPZDA,094737,20,,2018,-01,00"));
        assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
    }

    #[test]
    fn headings() {
        // bundg_zeus_9: HDG with deviation and no variation.
        let s = ok("$SDHDG,228.5,,,1.3,E*3A");
        let Data::Hdg(h) = &s.data else { panic!() };
        assert!(close(h.heading_deg, 228.5));
        assert_eq!(h.deviation_deg, None);
        assert!(close(h.variation_deg, 1.3));
        assert!(close(s.heading_deg(), 228.5));
        assert_eq!(s.heading(), Some((228.5, HeadingRef::Magnetic)));
        let s = ok(&with_checksum("HCHDG,101.1,2.0,W,,"));
        assert!(close(s.heading_deg(), 99.1));
        let s = ok(&with_checksum("HEHDT,274.07,T"));
        assert_eq!(s.heading(), Some((274.07, HeadingRef::True)));
        assert_eq!(s.to_json()["heading_ref"], "true");
        let s = ok(&with_checksum("HCHDM,238.5,M"));
        assert!(close(s.heading_deg(), 238.5));
        let e = err(&with_checksum("HCHDM,238.5,T"));
        assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
        let s = ok("$PTNTHPR,85.9,N,-0.9,N,0.8,N*2C");
        assert_eq!(s.talker, "P");
        let Data::Ptnthpr(h) = &s.data else {
            panic!("{s:?}")
        };
        assert!(close(h.heading_deg, 85.9) && close(h.pitch_deg, -0.9) && close(h.roll_deg, 0.8));
        assert_eq!(
            (h.heading_status, h.pitch_status, h.roll_status),
            (Some('N'), Some('N'), Some('N'))
        );
        assert_eq!(s.to_json()["pitch_deg"], -0.9);
        assert!(close(s.heading_deg(), 85.9));
    }

    #[test]
    fn other_and_proprietary_sentences() {
        let s = ok("$PGRME,7.6,M,41.7,M,42.4,M*2F");
        assert_eq!((s.talker.as_str(), s.kind()), ("P", "PGRME"));
        let s = ok("$PTNTHTM,14223,N,169,N,-43,N,13641,2454*15");
        assert_eq!(s.kind(), "PTNTHTM");
        assert!(s.heading_deg().is_none());
        let s = ok("$GPGSV,3,3,10,24,06,166,35,28,09,271,36*7D");
        assert_eq!(s.kind(), "GSV");
        assert_eq!(s.to_json()["fields"][0], "3");
        let s =
            ok(&with_checksum("AIVDM,1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0").replacen('$', "!", 1));
        assert_eq!((s.talker.as_str(), s.kind()), ("AI", "VDM"));
    }

    #[test]
    fn checksum_mismatch_bad_field_and_absence() {
        let e = err("$GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,*7E");
        assert_eq!(
            e,
            NmeaError::Checksum {
                expected: 0x7F,
                found: 0x7E
            }
        );
        assert!(e.to_string().contains("checksum"));
        assert!(matches!(
            err("$GPGLL,,,,,,V,N*6"),
            NmeaError::BadChecksumField { .. }
        ));
        assert!(matches!(
            err("$GPGLL,,,,,,V,N*6G"),
            NmeaError::BadChecksumField { .. }
        ));
        assert!(matches!(
            err("$GPGLL,,,,,,V,N*64x"),
            NmeaError::BadChecksumField { .. }
        ));
        // Lower-case hex is fine; no checksum is fine and reported.
        assert!(ok("$GPGLL,,,,,,V,N*64").checksum_present);
        assert!(ok("$BDGSA,A,3,214,,,,,,,,,,,,2.1,1.1,1.7*11 \r\n").checksum_present);
        let s = ok("$GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,");
        assert!(!s.checksum_present);
        assert!(s.fix(0.0).is_some());
    }

    #[test]
    fn empty_fields_are_none() {
        let s = ok("$GPRMC,,V,,,,,,,,,,N*53");
        let Data::Rmc(r) = &s.data else { panic!() };
        assert_eq!(r.time_s, None);
        assert_eq!(r.lat_deg, None);
        assert_eq!(r.date, None);
        assert_eq!(r.mode, Some(Mode::NoFix));
        let j = s.to_json();
        assert!(j.get("lat_deg").is_none());
        assert_eq!(j["status"], "invalid");
        // A latitude without its hemisphere is an error naming the hemisphere field.
        let e = err(&with_checksum("GPGLL,3854.5087,,07726.4523,W,125106,A,A"));
        assert!(
            matches!(
                e,
                NmeaError::Field {
                    index: 2,
                    name: "N/S",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn truncated_sentences() {
        // A GGA cut off after the latitude, no checksum.
        let e = err("$GPGGA,125106,3854.50");
        assert!(
            matches!(
                e,
                NmeaError::TooShort {
                    needed: 9,
                    found: 2,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("GGA"));
        // A truncated sentence run into the next one.
        let e = err(
            "$GPGGA,125106,3854.5$GPRMC,125106,V,3854.5087,N,07726.4523,W,0.0,0.0,241011,10.5,W,S*28",
        );
        assert!(
            matches!(
                e,
                NmeaError::Checksum { .. } | NmeaError::EmbeddedStart { .. }
            ),
            "{e}"
        );
        let e = err("$GPGGA,125106,3854.5$GPRMC,125106,V");
        assert!(
            matches!(e, NmeaError::EmbeddedStart { position: 20 }),
            "{e}"
        );
        assert!(matches!(err("$"), NmeaError::Field { index: 0, .. }));
        assert!(matches!(err("$GP"), NmeaError::Field { index: 0, .. }));
    }

    #[test]
    fn garbage() {
        assert_eq!(err(""), NmeaError::Empty);
        assert_eq!(err("  \r\n"), NmeaError::Empty);
        assert_eq!(err("hello world"), NmeaError::NotASentence);
        assert_eq!(err("GPGGA,1,2"), NmeaError::NotASentence);
        assert!(matches!(
            err("$gpgga,1,2"),
            NmeaError::Field {
                index: 0,
                name: "address",
                ..
            }
        ));
        assert!(matches!(err("$,,,,"), NmeaError::Field { index: 0, .. }));
        assert!(matches!(
            err("$GPGGA\t,1"),
            NmeaError::NonAscii { position: 6 }
        ));
        let e = err(&with_checksum(
            "GPGGA,125106,32x8.91,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert_eq!(
            e.to_string(),
            "field 2 (latitude): \"32x8.91\" is not ddmm.mmmm"
        );
        let e = err(&with_checksum(
            "GPGGA,256106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert!(
            matches!(
                e,
                NmeaError::Field {
                    index: 1,
                    name: "UTC time",
                    ..
                }
            ),
            "{e}"
        );
        let e = err(&with_checksum(
            "GPGGA,125106,9154.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
        let e = err(&with_checksum(
            "GPGGA,125106,3864.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert!(e.to_string().contains("60 or more minutes"), "{e}");
        let e = err(&with_checksum(
            "GPGGA,125106,3854.5087,N,18126.4523,W,8,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert!(
            matches!(
                e,
                NmeaError::Field {
                    index: 4,
                    name: "longitude",
                    ..
                }
            ),
            "{e}"
        );
        let e = err(&with_checksum(
            "GPGGA,125106,-3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,",
        ));
        assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
        // Every printable byte pattern of a short line: no panic.
        for a in 0x20u8..0x7f {
            for b in [b'$', b',', b'*', b'.', b'0', b'A', a] {
                let line = format!(
                    "${}{}GGA,{}{},*{}{}",
                    a as char, b as char, a as char, b as char, b as char, a as char
                );
                let _ = parse(&line);
            }
        }
    }

    #[test]
    fn non_utf8_and_very_long_lines() {
        let bytes = b"$GPGGA,125106,3854.5087,N,\xff\xfe07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,*7F";
        let line = String::from_utf8_lossy(bytes);
        assert!(matches!(
            parse(&line),
            Err(NmeaError::NonAscii { position: 26 })
        ));
        assert!(matches!(
            parse("$GPGGA,é"),
            Err(NmeaError::NonAscii { position: 7 })
        ));
        let long = format!("$GPGGA,{}", "9".repeat(5000));
        assert!(matches!(
            parse(&long),
            Err(NmeaError::TooLong { len: 5007, .. })
        ));
        // Just under the limit: a huge number is an error, not infinity.
        let body = format!(
            "GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,{},M,-33.9,M,,",
            "9".repeat(400)
        );
        let e = err(&with_checksum(&body));
        assert!(
            matches!(
                e,
                NmeaError::Field {
                    index: 9,
                    name: "altitude",
                    ..
                }
            ),
            "{e}"
        );
    }

    #[test]
    fn nan_and_other_non_decimals_are_errors() {
        for bad in [
            "nan", "NaN", "inf", "-inf", "infinity", "1e3", "0x10", ".", "-", "1.2.3", " 1", "+-1",
        ] {
            let line = with_checksum(&format!(
                "GPGGA,125106,3854.5087,N,07726.4523,W,1,10,2.0,{bad},M,-33.9,M,,"
            ));
            let e = err(&line);
            assert!(
                matches!(
                    e,
                    NmeaError::Field {
                        index: 9,
                        name: "altitude",
                        ..
                    }
                ),
                "{bad}: {e}"
            );
            let line = with_checksum(&format!("HEHDT,{bad},T"));
            assert!(
                matches!(err(&line), NmeaError::Field { index: 1, .. }),
                "{bad}"
            );
        }
        let e = err(&with_checksum(
            "GPGGA,nan,3854.5087,N,07726.4523,W,1,10,2.0,1,M,-33.9,M,,",
        ));
        assert!(matches!(e, NmeaError::Field { index: 1, .. }), "{e}");
        let e = err(&with_checksum(
            "GPGGA,125106,nan,N,07726.4523,W,1,10,2.0,1,M,-33.9,M,,",
        ));
        assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
        assert_eq!(decimal("+1.5"), Some(1.5));
        assert_eq!(decimal(".5"), Some(0.5));
        assert_eq!(decimal("5."), Some(5.0));
    }

    #[test]
    fn time_formatting() {
        assert_eq!(format_time_of_day(0.0), "00:00:00.000");
        assert_eq!(
            format_time_of_day(13.0 * 3600.0 + 28.0 * 60.0 + 20.6),
            "13:28:20.600"
        );
        assert_eq!(format_time_of_day(86_399.999_6), "23:59:59.999");
        assert_eq!(format_time_of_day(86_400.5), "23:59:60.500");
        let s = ok(&with_checksum(
            "GPGLL,3854.5087,N,07726.4523,W,235960.50,A,A",
        ));
        assert_eq!(s.utc_time_s(), Some(86_400.5));
    }
}
