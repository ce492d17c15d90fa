//! The field splitter's decoding helpers: one sentence's fields (field 0 is the address),
//! each read by its kind with an error naming the field.

use super::{
    Date, FixQuality, Gga, Gll, Gsa, Hdg, Heading, Hpr, Mode, NmeaError, Rmc, Status, Vtg, Zda,
};

/// The fields of one sentence, with the decoding helpers (field 0 is the address).
pub(super) struct Fields<'a> {
    pub(super) kind: &'a str,
    pub(super) parts: &'a [&'a str],
    /// Fields that were malformed and left out, the rest of the sentence decoded
    /// ([`Fields::soft`]).
    pub(super) warnings: std::cell::RefCell<Vec<NmeaError>>,
}

impl<'a> Fields<'a> {
    pub(super) fn new(kind: &'a str, parts: &'a [&'a str]) -> Self {
        Self { kind, parts, warnings: std::cell::RefCell::new(Vec::new()) }
    }

    /// A field the sentence's fix does not depend on, read leniently as gpsd reads it: a
    /// malformed one is left out (`None`) and its error kept as a warning.
    fn soft<T>(&self, read: Result<Option<T>, NmeaError>) -> Option<T> {
        read.unwrap_or_else(|e| {
            self.warnings.borrow_mut().push(e);
            None
        })
    }

    pub(super) fn need(&self, data_fields: usize) -> Result<(), NmeaError> {
        let found = self.parts.len().saturating_sub(1);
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
    pub(super) fn get(&self, i: usize) -> &str {
        self.parts.get(i).copied().unwrap_or("")
    }

    pub(super) fn f64(&self, i: usize, name: &'static str) -> Result<Option<f64>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        decimal(s)
            .map(Some)
            .ok_or_else(|| field_err(i, name, format!("{s:?} is not a decimal number")))
    }

    pub(super) fn nonneg(&self, i: usize, name: &'static str) -> Result<Option<f64>, NmeaError> {
        match self.f64(i, name)? {
            Some(v) if v < 0.0 => Err(field_err(i, name, format!("{:?} is negative", self.get(i)))),
            v => Ok(v),
        }
    }

    pub(super) fn angle(&self, i: usize, name: &'static str) -> Result<Option<f64>, NmeaError> {
        match self.f64(i, name)? {
            Some(v) if !(0.0..=360.0).contains(&v) => Err(field_err(
                i,
                name,
                format!("{:?} is not an angle in 0..=360 degrees", self.get(i)),
            )),
            v => Ok(v),
        }
    }

    pub(super) fn uint<T: TryFrom<u64>>(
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
        T::try_from(v).map(Some).map_err(|_| field_err(i, name, format!("{s:?} is out of range")))
    }

    /// A one-letter field that must be one of `allowed`.
    pub(super) fn letter(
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
            _ => Err(field_err(i, name, format!("{s:?} is not one of {allowed:?}"))),
        }
    }

    /// A unit letter that must be `unit` when present.
    pub(super) fn unit(&self, i: usize, name: &'static str, unit: &str) -> Result<(), NmeaError> {
        let s = self.get(i);
        if s.is_empty() || s == unit {
            Ok(())
        } else {
            Err(field_err(i, name, format!("{s:?} is not {unit:?}")))
        }
    }

    /// `A` valid or `V` invalid; RMC also `D`, valid and differential, as some receivers
    /// send it (gpsd takes it so).
    pub(super) fn status(&self, i: usize, allowed: &str) -> Result<Option<Status>, NmeaError> {
        Ok(self.letter(i, "status", allowed)?.map(|c| match c {
            'A' => Status::Valid,
            'D' => Status::Differential,
            _ => Status::Invalid,
        }))
    }

    pub(super) fn mode(&self, i: usize) -> Result<Option<Mode>, NmeaError> {
        let s = self.get(i);
        if s.is_empty() {
            return Ok(None);
        }
        Mode::from_letter(s)
            .map(Some)
            .ok_or_else(|| field_err(i, "mode", format!("{s:?} is not one of \"ADEFMNPRS\"")))
    }

    /// A signed value with an E/W letter: east positive.
    pub(super) fn east_west(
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
    pub(super) fn time(&self, i: usize) -> Result<Option<f64>, NmeaError> {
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
            return Err(field_err(i, "UTC time", format!("{s:?} is not a time of day")));
        }
        Ok(Some((hh * 3600 + mm * 60) as f64 + ss))
    }

    /// RMC's date `ddmmyy`.
    pub(super) fn date_ddmmyy(&self, i: usize) -> Result<Option<Date>, NmeaError> {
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
    pub(super) fn coordinate(&self, i: usize, lat: bool) -> Result<Option<f64>, NmeaError> {
        let (name, hem_name, hems, max_deg) =
            if lat { ("latitude", "N/S", "NS", 90.0) } else { ("longitude", "E/W", "EW", 180.0) };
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
            return Err(field_err(i, name, format!("{s:?} is beyond {max_deg} degrees")));
        }
        match hem {
            None => Err(field_err(i + 1, hem_name, format!("is empty but the {name} is given"))),
            Some('S' | 'W') => Ok(Some(-v)),
            Some(_) => Ok(Some(v)),
        }
    }

    pub(super) fn gga(&self) -> Result<Gga, NmeaError> {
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
        let unit = |i, name, unit| self.soft(self.unit(i, name, unit).map(|()| Some(())));
        let height_m = unit(10, "altitude unit", "M").and(self.soft(self.f64(9, "altitude")));
        let geoid = unit(12, "geoid separation unit", "M");
        Ok(Gga {
            time_s: self.soft(self.time(1)),
            lat_deg: self.coordinate(2, true)?,
            lon_deg: self.coordinate(4, false)?,
            quality_code,
            quality,
            satellites: self.soft(self.uint(7, "satellites", 99)),
            hdop: self.soft(self.nonneg(8, "HDOP")),
            height_m,
            geoid_sep_m: geoid.and(self.soft(self.f64(11, "geoid separation"))),
            dgps_age_s: self.soft(self.nonneg(13, "DGPS age")),
            dgps_station: self.soft(self.uint(14, "DGPS station", 9999)),
        })
    }

    pub(super) fn rmc(&self) -> Result<Rmc, NmeaError> {
        self.need(9)?;
        // NMEA 2.3's short form (Motorola, SAAB): eleven data fields, the FAA mode where
        // the variation's E/W would be (`…,181207,0,A`). `E` reads as the direction (it
        // is a mode letter too, but the eleven-field form before 2.3 is far more common).
        let short = self.parts.len() == 12
            && matches!(self.get(11), "A" | "D" | "F" | "M" | "N" | "P" | "R" | "S");
        let (magvar_deg, mode) = if short {
            (None, self.soft(self.mode(11)))
        } else {
            let magvar = self.soft(self.east_west(10, "magnetic variation", "variation E/W"));
            (magvar, self.soft(self.mode(12)))
        };
        Ok(Rmc {
            time_s: self.soft(self.time(1)),
            status: self.status(2, "AVD")?,
            lat_deg: self.coordinate(3, true)?,
            lon_deg: self.coordinate(5, false)?,
            speed_knots: self.soft(self.nonneg(7, "speed")),
            track_deg: self.soft(self.angle(8, "track")),
            date: self.soft(self.date_ddmmyy(9)),
            magvar_deg,
            mode,
            nav_status: self.soft(self.letter(13, "navigational status", "SCUV")),
        })
    }

    pub(super) fn gsa(&self) -> Result<Gsa, NmeaError> {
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

    pub(super) fn gll(&self) -> Result<Gll, NmeaError> {
        self.need(4)?;
        Ok(Gll {
            lat_deg: self.coordinate(1, true)?,
            lon_deg: self.coordinate(3, false)?,
            time_s: self.soft(self.time(5)),
            status: self.status(6, "AV")?,
            mode: self.soft(self.mode(7)),
        })
    }

    pub(super) fn vtg(&self) -> Result<Vtg, NmeaError> {
        self.need(4)?;
        // NMEA 2.0+: track,T,track,M,speed,N,speed,K[,mode]; older: track,track,knots,kmh.
        if self.get(2) == "T" || self.parts.len() > 6 {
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

    pub(super) fn zda(&self) -> Result<Zda, NmeaError> {
        self.need(4)?;
        let day = self.uint::<u8>(2, "day", 31)?;
        let month = self.uint::<u8>(3, "month", 12)?;
        let year = self.uint::<u16>(4, "year", 9999)?;
        let date = match (year, month, day) {
            (None, None, None) => None,
            (Some(y), Some(m), Some(d)) => {
                Some(calendar(u64::from(y), u64::from(m), u64::from(d)).ok_or_else(|| {
                    field_err(2, "day", format!("{y:04}-{m:02}-{d:02} is not a calendar date"))
                })?)
            }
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

    pub(super) fn heading(&self, reference: &str) -> Result<Heading, NmeaError> {
        self.need(1)?;
        self.unit(2, "heading reference", reference)?;
        Ok(Heading { heading_deg: self.angle(1, "heading")? })
    }

    pub(super) fn hdg(&self) -> Result<Hdg, NmeaError> {
        self.need(1)?;
        Ok(Hdg {
            heading_deg: self.angle(1, "heading")?,
            deviation_deg: self.east_west(2, "deviation", "deviation E/W")?,
            variation_deg: self.east_west(4, "variation", "variation E/W")?,
        })
    }

    pub(super) fn hpr(&self) -> Result<Hpr, NmeaError> {
        const STATUS: &str = "CLMNOPV";
        self.need(5)?;
        let pitch_deg = self.f64(3, "pitch")?;
        if pitch_deg.is_some_and(|p| !(-90.0..=90.0).contains(&p)) {
            return Err(field_err(3, "pitch", format!("{:?} is not in -90..=90", self.get(3))));
        }
        let roll_deg = self.f64(5, "roll")?;
        if roll_deg.is_some_and(|r| !(-180.0..=180.0).contains(&r)) {
            return Err(field_err(5, "roll", format!("{:?} is not in -180..=180", self.get(5))));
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
    NmeaError::Field { index, name, reason: reason.into() }
}

/// A plain decimal number: optional sign, digits, optional point and digits. No `nan`,
/// `inf`, exponent or hex; the result is finite.
pub(super) fn decimal(s: &str) -> Option<f64> {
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
    Some(Date { year: u16::try_from(d.year()).ok()?, month: u8::from(d.month()), day: d.day() })
}
