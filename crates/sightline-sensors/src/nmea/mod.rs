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

mod fields;
mod format;
mod json;
#[cfg(test)]
mod tests;

use fields::Fields;
pub use json::format_time_of_day;

use crate::{FixQuality, GpsFix};
use sightline_core::geo::Geodetic;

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
    pub fn to_calendar_date(&self) -> Option<sightline_core::geo::CalendarDate> {
        let month = time::Month::try_from(self.month).ok()?;
        let d = time::Date::from_calendar_date(i32::from(self.year), month, self.day).ok()?;
        Some(sightline_core::geo::CalendarDate { year: d.year(), ordinal_day: d.ordinal() })
    }
}

impl Sentence {
    /// RMC's date, where this is an RMC sentence that carries one.
    #[must_use]
    pub fn rmc_date(&self) -> Option<sightline_core::geo::CalendarDate> {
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
    /// `D`: data valid, differential (RMC from some receivers; not in the standard).
    Differential,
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

/// What a well-formed sentence is to this parser.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SentenceClass {
    /// A type decoded here (GGA, RMC, ..., `$PTNTHPR`).
    Decoded,
    /// A proprietary sentence (`$P` and a maker's code) not decoded here.
    Proprietary,
    /// Any other type: a standard one not decoded here (GSV, TXT, ...) or an address
    /// that is neither a talker and a type nor proprietary (SkyTraq's `$STI`, Unicore's
    /// `$KSXT`, MediaTek's `$GPACCURACY`).
    Unknown,
}

/// An NMEA compass' reading (HDT, HDG, HDM, `$PTNTHPR`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NmeaCompass {
    /// The heading of the line of sight, radians: magnetic (HDG with its deviation, HDM,
    /// `$PTNTHPR`) or true (HDT, a GNSS compass).
    pub heading_rad: f64,
    /// Which north the heading is referred to.
    pub north: HeadingRef,
    /// `$PTNTHPR`'s pitch and roll, radians, as the device reports them.
    pub pitch_rad: Option<f64>,
    /// See `pitch_rad`.
    pub roll_rad: Option<f64>,
    /// HDG's magnetic variation, radians, east positive (true = magnetic + variation).
    pub variation_rad: Option<f64>,
    /// Whether the reading may be used (`$PTNTHPR`: no alarm in its status letters).
    pub usable: bool,
}

/// One decoded NMEA sentence.
#[derive(Clone, Debug, PartialEq)]
pub struct Sentence {
    /// The talker id (`GP`, `GN`, `HC`, ...); `P` for proprietary sentences; empty for an
    /// address that is neither ([`SentenceClass::Unknown`]).
    pub talker: String,
    /// Whether the sentence carried a `*hh` checksum (it matched: a wrong one is an
    /// error).
    pub checksum_present: bool,
    /// The decoded fields.
    pub data: Data,
    /// Fields that were malformed and left out while the rest decoded, as gpsd reads
    /// them: an RMC's position stands when only its date is bad. Each names its field.
    pub warnings: Vec<NmeaError>,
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
        return Err(NmeaError::TooLong { len: line.len(), max: MAX_LINE_LEN });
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
        return Err(NmeaError::EmbeddedStart { position: position + 1 });
    }
    let fields: Vec<&str> = body.split(',').collect();
    let address = fields.first().copied().unwrap_or("");
    let (talker, kind) = split_address(address)?;
    let f = Fields::new(kind, &fields);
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
    let warnings = f.warnings.into_inner();
    Ok(Sentence { talker: talker.to_owned(), checksum_present, data, warnings })
}

fn parse_checksum(text: &str) -> Result<u8, NmeaError> {
    let bad = || NmeaError::BadChecksumField { text: text.to_owned() };
    if text.len() != 2 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    u8::from_str_radix(text, 16).map_err(|_| bad())
}

/// Splits the address into talker and type: `GPGGA` → (`GP`, `GGA`); proprietary `PGRME`
/// → (`P`, `PGRME`); any other address of letters and digits (`STI`, `KSXT`,
/// `GPACCURACY`) → (``, the address), a sentence of a type not known here.
fn split_address(address: &str) -> Result<(&str, &str), NmeaError> {
    let bad = |why: &str| NmeaError::Field {
        index: 0,
        name: "address",
        reason: format!("{address:?} {why}"),
    };
    if address.is_empty() {
        return Err(bad("is empty"));
    }
    if !address.bytes().all(|b| b.is_ascii_uppercase() || b.is_ascii_digit()) {
        return Err(bad("is not upper-case letters and digits"));
    }
    if address.starts_with('P') && address.len() >= 2 {
        return Ok(("P", address));
    }
    if address.len() == 5 && address.as_bytes()[..2].iter().all(u8::is_ascii_uppercase) {
        return Ok(address.split_at(2));
    }
    if address.len() < 3 {
        return Err(bad("is neither a talker id and a type nor a proprietary address"));
    }
    Ok(("", address))
}

impl Sentence {
    /// Whether the sentence was decoded, is proprietary, or of a type unknown here.
    #[must_use]
    pub fn class(&self) -> SentenceClass {
        match (&self.data, self.talker.as_str()) {
            (Data::Other { .. }, "P") => SentenceClass::Proprietary,
            (Data::Other { .. }, _) => SentenceClass::Unknown,
            _ => SentenceClass::Decoded,
        }
    }

    /// Speed over ground (m/s) and track made good (radians from true north; `NaN` where
    /// the receiver leaves it empty) of a valid RMC or a VTG.
    #[must_use]
    pub fn ground_velocity(&self) -> Option<(f64, f64)> {
        const MPS_PER_KNOT: f64 = 1852.0 / 3600.0;
        let (knots, track) = match &self.data {
            Data::Rmc(r) if matches!(r.status, Some(Status::Valid | Status::Differential)) => {
                (r.speed_knots?, r.track_deg)
            }
            Data::Vtg(v) if v.mode != Some(Mode::NoFix) => {
                let knots = v.speed_knots.or(v.speed_kmh.map(|k| k / 1.852))?;
                (knots, v.track_deg)
            }
            _ => return None,
        };
        let speed = knots * MPS_PER_KNOT;
        (speed.is_finite() && speed >= 0.0)
            .then(|| (speed, track.map_or(f64::NAN, f64::to_radians)))
    }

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
                    ..make(g.lat_deg?, g.lon_deg?, g.height_m.unwrap_or(f64::NAN), quality)
                })
            }
            Data::Rmc(r) => Some(GpsFix {
                utc_time_s: r.time_s,
                ..make(r.lat_deg?, r.lon_deg?, f64::NAN, fix_quality(r.status, r.mode)?)
            }),
            Data::Gll(g) => Some(GpsFix {
                utc_time_s: g.time_s,
                ..make(g.lat_deg?, g.lon_deg?, f64::NAN, fix_quality(g.status, g.mode)?)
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

    /// The sentence as a compass reading, where it is one (HDT, HDG, HDM, `$PTNTHPR`).
    #[must_use]
    pub fn compass(&self) -> Option<NmeaCompass> {
        let (heading_deg, north) = self.heading()?;
        let mut c = NmeaCompass {
            heading_rad: heading_deg.to_radians(),
            north,
            pitch_rad: None,
            roll_rad: None,
            variation_rad: None,
            usable: heading_deg.is_finite(),
        };
        match &self.data {
            Data::Hdg(h) => c.variation_rad = h.variation_deg.map(f64::to_radians),
            Data::Ptnthpr(h) => {
                c.pitch_rad = h.pitch_deg.map(f64::to_radians);
                c.roll_rad = h.roll_deg.map(f64::to_radians);
                // True North's status letters: N normal, M and O low and high warnings;
                // L and P alarms (out of range), C tuning, V invalid.
                let fine = |s: Option<char>| s.is_none_or(|c| matches!(c, 'N' | 'M' | 'O'));
                c.usable &= fine(h.heading_status) && fine(h.pitch_status) && fine(h.roll_status);
            }
            _ => {}
        }
        Some(c)
    }

    /// The heading in degrees (see [`Sentence::heading`] for its reference).
    #[must_use]
    pub fn heading_deg(&self) -> Option<f64> {
        self.heading().map(|(d, _)| d)
    }
}

/// GGA quality from an RMC/GLL status and mode: a fix needs status `A` (or RMC's `D`) and a
/// mode other than `N` (no mode letter, before NMEA 2.3: autonomous, or differential with
/// status `D`).
fn fix_quality(status: Option<Status>, mode: Option<Mode>) -> Option<FixQuality> {
    let unmoded = match status {
        Some(Status::Valid) => FixQuality::Gps,
        Some(Status::Differential) => FixQuality::Dgps,
        _ => return None,
    };
    let q = mode.map_or(unmoded, Mode::quality);
    (q != FixQuality::None).then_some(q)
}
