//! The sentences as JSON objects, as `sightline decode` prints them.

use std::fmt::Write as _;

use serde_json::{Map, Value, json};

use super::{Data, Date, HeadingRef, Mode, Sentence, SentenceClass, Status};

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
            Data::Other { fields, .. } => {
                o.put("fields", Some(json!(fields)));
                o.put(
                    "class",
                    Some(match self.class() {
                        SentenceClass::Proprietary => "proprietary",
                        _ => "unknown",
                    }),
                );
            }
        }
        if !self.warnings.is_empty() {
            let warnings: Vec<String> = self.warnings.iter().map(ToString::to_string).collect();
            o.put("warnings", Some(json!(warnings)));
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

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Valid => "valid",
        Status::Invalid => "invalid",
        Status::Differential => "differential",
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
