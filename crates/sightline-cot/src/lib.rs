//! Cursor-on-Target (issue 18): TAK's XML events read and written, the stream framing of
//! a TAK server's TCP port, the EGM96 geoid between CoT's heights (above the ellipsoid)
//! and ours (above sea level), and the links that carry them ([`net`]).
//!
//! An event (`<event version="2.0" uid type how time start stale>` with a `<point lat lon
//! hae ce le>` and a `<detail>`) keeps what Sightline uses — the callsign
//! (`<contact callsign>`), remarks, a `<sensor azimuth fov range>` (a member's line of
//! sight), `<link>`s — and is refused whole, with the reason, where a required part is
//! missing or out of range. TAK writes 9999999 for an unknown `hae`, `ce` or `le`; those
//! read as `None`.

pub mod book;
pub mod net;
mod stream;
pub mod team;
pub mod tls;
pub mod triangulate;

pub use book::{Book, Shared, SharedFix};
pub use stream::{Framer, MAX_EVENT_BYTES};
pub use team::{Identity, Lookout, Team};

use std::fmt::Write as _;

use sightline_core::landmarks::xml_files::{Element, parse_xml};

/// TAK's "not known" for a height or an error: 9 999 999.
pub const UNKNOWN: f64 = 9_999_999.0;

/// The longest uid or type an event may have, bytes (ATAK's are under 100); longer is
/// refused.
pub const MAX_ID_BYTES: usize = 256;
/// Callsigns and remarks are cut to these many bytes (at a character), and links to
/// this many: what a label and the book keep of a hostile event stays small.
pub const MAX_CALLSIGN_BYTES: usize = 128;
/// See [`MAX_CALLSIGN_BYTES`].
pub const MAX_REMARKS_BYTES: usize = 1024;
/// See [`MAX_CALLSIGN_BYTES`].
pub const MAX_LINKS: usize = 16;

/// `s` cut to at most `max` bytes, at a character boundary.
fn cut(mut s: String, max: usize) -> String {
    if s.len() > max {
        let mut at = max;
        while !s.is_char_boundary(at) {
            at -= 1;
        }
        s.truncate(at);
    }
    s
}

/// One CoT event.
#[derive(Clone, Debug, PartialEq)]
pub struct CotEvent {
    /// The thing's id, unique and stable across its updates.
    pub uid: String,
    /// The CoT type (`a-f-G-U-C`: a friendly ground unit; `b-m-p-s-m`: a spot marker).
    pub kind: String,
    /// How the position was found (`m-g` GPS, `h-e` entered by hand).
    pub how: String,
    /// When it was sent, when it holds from, and when it goes stale: Unix seconds, UTC.
    pub time_s: f64,
    /// See `time_s`.
    pub start_s: f64,
    /// See `time_s`.
    pub stale_s: f64,
    /// Latitude, longitude, degrees (WGS84).
    pub lat_deg: f64,
    /// See `lat_deg`.
    pub lon_deg: f64,
    /// Height above the WGS84 ellipsoid, m (`None`: not known).
    pub hae_m: Option<f64>,
    /// Horizontal error (circular, 1σ per the CoT schema), m.
    pub ce_m: Option<f64>,
    /// Vertical error, m.
    pub le_m: Option<f64>,
    /// `<contact callsign>`.
    pub callsign: Option<String>,
    /// `<remarks>`.
    pub remarks: Option<String>,
    /// `<sensor>`: where its line of sight points.
    pub sensor: Option<Sensor>,
    /// `<link uid relation type>`s.
    pub links: Vec<Link>,
    /// A range-and-bearing line's (`u-rb-a`: `<range>`, `<bearing>`, `<inclination>`),
    /// from the event's point.
    pub bearing: Option<BearingLine>,
}

/// A range-and-bearing line (ATAK's `u-rb-a`): from the event's point, along a true
/// bearing and an inclination, this far; with Sightline's own `<__sightline sigma_deg>`,
/// how well the line is known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BearingLine {
    /// True bearing, degrees (a magnetic one, `<northRef value="1">`, is turned true with
    /// WMM2025 at the point).
    pub bearing_deg: f64,
    /// Inclination above the horizon, degrees.
    pub inclination_deg: f64,
    /// How long the line is drawn, m.
    pub range_m: f64,
    /// The line's standard error, degrees (`None`: not said).
    pub sigma_deg: Option<f64>,
}

/// A `<sensor>` element: a line of sight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor {
    /// Azimuth, degrees clockwise from true north.
    pub azimuth_deg: f64,
    /// Horizontal field of view, degrees.
    pub fov_deg: f64,
    /// Elevation of the line of sight, degrees (`elevation`, not in every client's).
    pub elevation_deg: Option<f64>,
    /// How far it sees, m.
    pub range_m: Option<f64>,
}

/// A `<link>`: this event's relation to another.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Link {
    /// The other's uid.
    pub uid: String,
    /// `p-p`: produced by (the author of a marker).
    pub relation: String,
    /// The other's CoT type.
    pub kind: String,
}

/// Why bytes are not a CoT event.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{from}: {reason}")]
pub struct CotError {
    /// Where it came from (a sender's address, a file).
    pub from: String,
    /// What is wrong.
    pub reason: String,
}

impl CotEvent {
    /// An event of `kind` about `uid` at `position` (its height above sea level, given as
    /// CoT's `hae` above the ellipsoid through the geoid), sent at `now_s` and holding for
    /// `holds_s`; no errors, detail or links yet.
    #[must_use]
    pub fn new(
        uid: String,
        kind: &str,
        how: &str,
        now_s: f64,
        holds_s: f64,
        position: &sightline_core::geo::Geodetic,
    ) -> Self {
        let (lat_deg, lon_deg) = (position.lat_deg(), position.lon_deg());
        Self {
            uid,
            kind: kind.to_owned(),
            how: how.to_owned(),
            time_s: now_s,
            start_s: now_s,
            stale_s: now_s + holds_s,
            lat_deg,
            lon_deg,
            hae_m: sightline_core::geoid::ellipsoid_height_m(lat_deg, lon_deg, position.height_m),
            ce_m: None,
            le_m: None,
            callsign: None,
            remarks: None,
            sensor: None,
            links: Vec::new(),
            bearing: None,
        }
    }

    /// Parse one event, from `from` (for the error).
    pub fn parse(bytes: &[u8], from: &str) -> Result<Self, CotError> {
        let fail = |reason: String| CotError { from: from.to_owned(), reason };
        if bytes.len() > MAX_EVENT_BYTES {
            return Err(fail(format!("{} bytes: more than {MAX_EVENT_BYTES}", bytes.len())));
        }
        let text = std::str::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8: {e}")))?;
        let root = parse_xml(text, from).map_err(|e| fail(e.to_string()))?;
        if root.name != "event" {
            return Err(fail(format!("<{}>, not <event>", root.name)));
        }
        let need = |name: &str| {
            root.attribute(name)
                .map(str::trim)
                .filter(|v| !v.is_empty())
                .ok_or_else(|| fail(format!("<event> has no `{name}`")))
        };
        let time = |name: &str| {
            let v = need(name)?;
            parse_time(v).ok_or_else(|| fail(format!("`{name}` {v:?} is not an ISO 8601 UTC time")))
        };
        let uid = need("uid")?.to_owned();
        let kind = need("type")?.to_owned();
        if uid.len() > MAX_ID_BYTES || kind.len() > MAX_ID_BYTES {
            return Err(fail(format!("a uid or type longer than {MAX_ID_BYTES} bytes")));
        }
        let how = root.attribute("how").unwrap_or("").to_owned();
        let (time_s, stale_s) = (time("time")?, time("stale")?);
        let start_s = if root.attribute("start").is_some() { time("start")? } else { time_s };
        let point = root.child("point").ok_or_else(|| fail("no <point>".to_owned()))?;
        let number = |e: &Element, name: &str| -> Result<Option<f64>, CotError> {
            match e.attribute(name) {
                None => Ok(None),
                Some(v) => {
                    v.trim().parse::<f64>().ok().filter(|x| x.is_finite()).map(Some).ok_or_else(
                        || fail(format!("<{}> `{name}` {v:?} is not a finite number", e.name)),
                    )
                }
            }
        };
        let known = |v: Option<f64>| v.filter(|x| x.abs() < UNKNOWN);
        let lat_deg = number(point, "lat")?.ok_or_else(|| fail("<point> has no `lat`".into()))?;
        let lon_deg = number(point, "lon")?.ok_or_else(|| fail("<point> has no `lon`".into()))?;
        if !(-90.0..=90.0).contains(&lat_deg) || !(-180.0..=180.0).contains(&lon_deg) {
            return Err(fail(format!(
                "<point> {lat_deg}, {lon_deg} is not a latitude and longitude"
            )));
        }
        let (hae_m, ce_m, le_m) = (
            known(number(point, "hae")?),
            known(number(point, "ce")?),
            known(number(point, "le")?),
        );
        let detail = root.child("detail");
        let callsign = detail
            .and_then(|d| d.child("contact"))
            .and_then(|c| c.attribute("callsign"))
            .map(|c| cut(c.trim().to_owned(), MAX_CALLSIGN_BYTES))
            .filter(|c| !c.is_empty());
        let remarks = detail
            .and_then(|d| d.child_text("remarks"))
            .map(|r| cut(r.to_owned(), MAX_REMARKS_BYTES));
        let sensor = match detail.and_then(|d| d.child("sensor")) {
            None => None,
            Some(s) => match (number(s, "azimuth")?, number(s, "fov")?) {
                (Some(azimuth_deg), fov) => Some(Sensor {
                    azimuth_deg,
                    fov_deg: fov.unwrap_or(0.0),
                    elevation_deg: number(s, "elevation")?,
                    range_m: number(s, "range")?,
                }),
                (None, _) => None,
            },
        };
        let links = detail
            .map(|d| {
                d.children
                    .iter()
                    .filter(|c| c.name == "link")
                    .take(MAX_LINKS)
                    .filter_map(|l| {
                        Some(Link {
                            uid: l.attribute("uid")?.to_owned(),
                            relation: l.attribute("relation").unwrap_or("").to_owned(),
                            kind: l.attribute("type").unwrap_or("").to_owned(),
                        })
                    })
                    .collect()
            })
            .unwrap_or_default();
        let bearing =
            detail.map(|d| bearing_line(d, lat_deg, lon_deg, &number)).transpose()?.flatten();
        Ok(Self {
            uid,
            kind,
            how,
            time_s,
            start_s,
            stale_s,
            lat_deg,
            lon_deg,
            hae_m,
            ce_m,
            le_m,
            callsign,
            remarks,
            sensor,
            links,
            bearing,
        })
    }

    /// The event as TAK's XML (with the XML declaration, as ATAK writes it). Characters
    /// XML 1.0 forbids (control characters other than tab and line breaks; U+FFFE,
    /// U+FFFF) become U+FFFD: a callsign typed with one would make every reader refuse
    /// the event.
    #[must_use]
    pub fn to_xml(&self) -> String {
        let esc = |s: &str| quick_xml::escape::escape(xml_chars(s)).into_owned();
        // CoT's "unknown" for a value not known, or not a number.
        let num = |v: Option<f64>| {
            v.filter(|v| v.is_finite()).map_or_else(|| "9999999.0".to_owned(), |v| format!("{v}"))
        };
        let mut x = String::with_capacity(512);
        x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\" standalone=\"yes\"?>");
        let _ = write!(
            x,
            "<event version=\"2.0\" uid=\"{}\" type=\"{}\" how=\"{}\" time=\"{}\" start=\"{}\" stale=\"{}\">",
            esc(&self.uid),
            esc(&self.kind),
            esc(&self.how),
            format_time(self.time_s),
            format_time(self.start_s),
            format_time(self.stale_s),
        );
        // A position not known is CoT's 0, 0 with an unknown error.
        let known = self.lat_deg.is_finite() && self.lon_deg.is_finite();
        let (lat, lon, ce) =
            if known { (self.lat_deg, self.lon_deg, self.ce_m) } else { (0.0, 0.0, None) };
        let _ = write!(
            x,
            "<point lat=\"{lat:.8}\" lon=\"{lon:.8}\" hae=\"{}\" ce=\"{}\" le=\"{}\"/><detail>",
            num(self.hae_m.map(|h| (h * 1000.0).round() / 1000.0)),
            num(ce),
            num(self.le_m),
        );
        if let Some(c) = &self.callsign {
            let _ = write!(x, "<contact callsign=\"{}\"/>", esc(c));
        }
        // A sensor or a bearing line whose direction is not a number is left out; an
        // optional value that is not one is too.
        if let Some(s) =
            self.sensor.as_ref().filter(|s| s.azimuth_deg.is_finite() && s.fov_deg.is_finite())
        {
            let _ = write!(x, "<sensor azimuth=\"{:.2}\" fov=\"{:.2}\"", s.azimuth_deg, s.fov_deg);
            if let Some(e) = s.elevation_deg.filter(|e| e.is_finite()) {
                let _ = write!(x, " elevation=\"{e:.2}\"");
            }
            if let Some(r) = s.range_m.filter(|r| r.is_finite()) {
                let _ = write!(x, " range=\"{r:.0}\"");
            }
            x.push_str("/>");
        }
        for l in &self.links {
            let _ = write!(
                x,
                "<link uid=\"{}\" relation=\"{}\" type=\"{}\"/>",
                esc(&l.uid),
                esc(&l.relation),
                esc(&l.kind)
            );
        }
        if let Some(b) = self.bearing.as_ref().filter(|b| {
            b.range_m.is_finite() && b.bearing_deg.is_finite() && b.inclination_deg.is_finite()
        }) {
            let _ = write!(
                x,
                "<range value=\"{:.1}\"/><bearing value=\"{:.3}\"/><inclination value=\"{:.3}\"/><rangeUnits value=\"1\"/><bearingUnits value=\"0\"/><northRef value=\"0\"/>",
                b.range_m, b.bearing_deg, b.inclination_deg
            );
            if let Some(s) = b.sigma_deg.filter(|s| s.is_finite()) {
                let _ = write!(x, "<__sightline sigma_deg=\"{s:.3}\"/>");
            }
        }
        if let Some(r) = &self.remarks {
            let _ = write!(x, "<remarks>{}</remarks>", esc(r));
        }
        x.push_str("</detail></event>");
        x
    }

    /// Whether it has gone stale by `now_s` (Unix seconds).
    #[must_use]
    pub fn is_stale(&self, now_s: f64) -> bool {
        now_s >= self.stale_s
    }
}

/// An attribute of an element as a finite number (`None`: absent), or why not.
type NumberOf<'a> = dyn Fn(&Element, &str) -> Result<Option<f64>, CotError> + 'a;

/// A `<detail>`'s range-and-bearing line, if it has `<range>` and `<bearing>`.
fn bearing_line(
    d: &Element,
    lat_deg: f64,
    lon_deg: f64,
    number: &NumberOf<'_>,
) -> Result<Option<BearingLine>, CotError> {
    let value = |name: &str| d.child(name).map_or(Ok(None), |e| number(e, "value"));
    let (Some(range_m), Some(mut bearing_deg)) = (value("range")?, value("bearing")?) else {
        return Ok(None);
    };
    match d.child("northRef").and_then(|n| n.attribute("value")).map(str::trim) {
        None | Some("0") => {}
        Some("1") => {
            let at = sightline_core::geo::Geodetic::from_degrees(lat_deg, lon_deg, 0.0);
            let Ok(dec) = sightline_core::geo::declination_rad(
                &at,
                sightline_core::geo::CalendarDate::today(),
            ) else {
                return Ok(None);
            };
            bearing_deg += dec.to_degrees();
        }
        // Grid north: not a direction without the grid's convergence.
        Some(_) => return Ok(None),
    }
    let sigma_deg =
        d.child("__sightline").map_or(Ok(None), |e| number(e, "sigma_deg"))?.filter(|s| *s > 0.0);
    Ok(Some(BearingLine {
        bearing_deg: bearing_deg.rem_euclid(360.0),
        inclination_deg: value("inclination")?.unwrap_or(0.0),
        range_m,
        sigma_deg,
    }))
}

/// An ISO 8601 time in UTC (`2020-12-16T19:59:34.911Z`, any number of decimals, or an
/// offset such as `+01:00`) as Unix seconds.
#[must_use]
pub fn parse_time(s: &str) -> Option<f64> {
    let t = time::OffsetDateTime::parse(s.trim(), &time::format_description::well_known::Rfc3339)
        .ok()?;
    Some(t.unix_timestamp() as f64 + f64::from(t.nanosecond()) * 1e-9)
}

/// Unix seconds as CoT writes them: `2026-12-20T10:15:00.250Z` (milliseconds).
#[must_use]
pub fn format_time(unix_s: f64) -> String {
    let ms = (unix_s * 1000.0).round();
    let t = time::OffsetDateTime::from_unix_timestamp((ms / 1000.0).floor() as i64)
        .unwrap_or(time::OffsetDateTime::UNIX_EPOCH);
    let frac = ms.rem_euclid(1000.0) as u32;
    format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}.{frac:03}Z",
        t.year(),
        u8::from(t.month()),
        t.day(),
        t.hour(),
        t.minute(),
        t.second()
    )
}

/// Unix seconds now.
#[must_use]
pub fn now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// `s` with the characters XML 1.0 forbids replaced by U+FFFD.
fn xml_chars(s: &str) -> std::borrow::Cow<'_, str> {
    let bad = |c: char| {
        (c < ' ' && !matches!(c, '\t' | '\n' | '\r')) || matches!(c, '\u{FFFE}' | '\u{FFFF}')
    };
    if s.chars().any(bad) {
        s.chars().map(|c| if bad(c) { '\u{FFFD}' } else { c }).collect::<String>().into()
    } else {
        s.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ATAK's spot marker (as in cot-proto's examples of what ATAK 4 writes).
    const SPOT: &str = r"<?xml version='1.0' encoding='UTF-8' standalone='yes'?>
<event version='2.0' uid='9405e320-9356-41c4-8449-f46990aa17f8' type='b-m-p-s-m' time='2020-12-16T19:59:34.913Z' start='2020-12-16T19:59:34.913Z' stale='2021-01-02T20:40:03.841Z' how='h-g-i-g-o'>
	<point lat='38.85606343062312' lon='-77.0563755018233' hae='9999999.0' ce='9999999.0' le='9999999.0' />
	<detail>
		<status readiness='true'/>
		<link uid='ANDROID-589520ccfcd20f01' production_time='2020-12-16T19:51:09.603Z' type='a-f-G-U-C' parent_callsign='HOPE' relation='p-p'/>
		<contact callsign='R 1'/>
		<remarks></remarks>
		<color argb='-65536'/>
	</detail>
</event>";

    #[test]
    fn an_atak_spot_marker_reads() {
        let e = CotEvent::parse(SPOT.as_bytes(), "test").expect("parses");
        assert_eq!(e.uid, "9405e320-9356-41c4-8449-f46990aa17f8");
        assert_eq!(e.kind, "b-m-p-s-m");
        assert_eq!(e.callsign.as_deref(), Some("R 1"));
        assert_eq!((e.hae_m, e.ce_m, e.le_m), (None, None, None));
        assert!((e.lat_deg - 38.856_063_430_623_12).abs() < 1e-12);
        // 2020-12-16T19:59:34.913Z: 1608148774.913 s (date -d ... +%s).
        assert!((e.time_s - 1_608_148_774.913).abs() < 1e-6, "{}", e.time_s);
        assert_eq!(e.links[0].uid, "ANDROID-589520ccfcd20f01");
        assert_eq!(e.links[0].relation, "p-p");
        assert_eq!(e.remarks, None);
        assert!(!e.is_stale(e.time_s) && e.is_stale(e.stale_s));
    }

    #[test]
    fn an_atak_range_and_bearing_line_reads() {
        // ATAK's R&B line as WinTAK and ATAK send it (true north, metres, degrees).
        let rb = r"<event version='2.0' uid='58df2fcd' type='u-rb-a' time='2026-12-20T10:00:00Z' start='2026-12-20T10:00:00Z' stale='2026-12-20T10:10:00Z' how='h-e'><point lat='38.8208' lon='-77.0549' hae='9999999.0' ce='9999999.0' le='9999999.0' /><detail><range value='886.144457943895'/><bearing value='45.59655671674022'/><inclination value='0.0'/><rangeUnits value='1'/><bearingUnits value='0'/><northRef value='0'/><contact callsign='R&amp;B 1'/></detail></event>";
        let b = CotEvent::parse(rb.as_bytes(), "atak").expect("parses").bearing.expect("a line");
        assert!((b.bearing_deg - 45.596_556_716_740_22).abs() < 1e-9);
        assert!((b.range_m - 886.144_457_943_895).abs() < 1e-9);
        assert_eq!((b.inclination_deg, b.sigma_deg), (0.0, None));
        // Magnetic north: turned true by the declination there (about −11° near
        // Washington in 2026: west).
        let magnetic = rb.replace("<northRef value='0'/>", "<northRef value='1'/>");
        let m =
            CotEvent::parse(magnetic.as_bytes(), "atak").expect("parses").bearing.expect("a line");
        let dec = m.bearing_deg - b.bearing_deg;
        assert!((-13.0..-9.0).contains(&dec), "{dec}");
        let grid = rb.replace("<northRef value='0'/>", "<northRef value='2'/>");
        assert_eq!(CotEvent::parse(grid.as_bytes(), "atak").expect("parses").bearing, None);
    }

    #[test]
    fn an_event_round_trips_through_its_xml() {
        let e = CotEvent {
            uid: "SIGHTLINE-a&b".into(),
            kind: "a-f-G-U-C".into(),
            how: "m-g".into(),
            time_s: 1_797_760_000.25,
            start_s: 1_797_760_000.25,
            stale_s: 1_797_760_030.0,
            lat_deg: 34.045_2,
            lon_deg: -118.693_8,
            hae_m: Some(125.123),
            ce_m: Some(5.0),
            le_m: None,
            callsign: Some("Eye <1>".into()),
            remarks: Some("\"quoted\" & more".into()),
            sensor: Some(Sensor {
                azimuth_deg: 135.5,
                fov_deg: 40.0,
                elevation_deg: Some(-2.0),
                range_m: Some(5000.0),
            }),
            links: vec![Link { uid: "x".into(), relation: "p-p".into(), kind: "a-f".into() }],
            bearing: Some(BearingLine {
                bearing_deg: 45.5,
                inclination_deg: 1.25,
                range_m: 2500.0,
                sigma_deg: Some(0.5),
            }),
        };
        let back = CotEvent::parse(e.to_xml().as_bytes(), "test").expect("parses");
        assert_eq!(back, e);
        assert_eq!(format_time(1_797_760_000.25), "2026-12-20T09:46:40.250Z");
        // A callsign with characters XML 1.0 forbids, a height not a number: the XML is
        // still XML (quick-xml's reader, like TAK's, refuses a control character in it).
        let odd = CotEvent {
            callsign: Some("Eye\u{1}\u{7}\tone".into()),
            hae_m: Some(f64::INFINITY),
            ..e
        };
        let xml = odd.to_xml();
        assert!(!xml.contains('\u{1}') && !xml.contains("inf"), "{xml}");
        let back = CotEvent::parse(xml.as_bytes(), "test").expect("parses");
        // (A tab in an attribute reads back as a space: XML's attribute normalization.)
        assert_eq!(back.callsign.as_deref(), Some("Eye\u{FFFD}\u{FFFD} one"));
        assert_eq!(back.hae_m, None, "unknown, as CoT writes it");
        // Every other number: a position not known is 0, 0 of unknown error; a sensor
        // whose direction is not a number is left out, as is a σ that is not one.
        let mut lost = odd.clone();
        lost.lat_deg = f64::NAN;
        lost.sensor.as_mut().expect("sensor").azimuth_deg = f64::NAN;
        lost.bearing.as_mut().expect("bearing").sigma_deg = Some(f64::INFINITY);
        let xml = lost.to_xml();
        assert!(!xml.to_ascii_lowercase().contains("nan") && !xml.contains("inf"), "{xml}");
        let back = CotEvent::parse(xml.as_bytes(), "test").expect("parses");
        assert_eq!((back.lat_deg, back.lon_deg, back.ce_m), (0.0, 0.0, None));
        assert!(back.sensor.is_none());
        assert_eq!(back.bearing.expect("the bearing line stays").sigma_deg, None);
    }

    #[test]
    fn broken_events_say_what_is_wrong() {
        let ok = r#"<event uid="u" type="a-f" time="2026-01-01T00:00:00Z" stale="2026-01-01T00:01:00Z"><point lat="1" lon="2"/></event>"#;
        assert!(CotEvent::parse(ok.as_bytes(), "x").is_ok());
        for (text, says) in [
            ("<event uid='u'", "x:"),
            ("<other/>", "<other>, not <event>"),
            (&ok.replace("uid=\"u\"", "")[..], "no `uid`"),
            (&ok.replace("2026-01-01T00:00:00Z", "yesterday")[..], "`time` \"yesterday\""),
            (&ok.replace("lat=\"1\"", "lat=\"NaN\"")[..], "`lat` \"NaN\""),
            (&ok.replace("lat=\"1\"", "lat=\"91\"")[..], "not a latitude"),
            (&ok.replace("<point lat=\"1\" lon=\"2\"/>", "")[..], "no <point>"),
        ] {
            let e = CotEvent::parse(text.as_bytes(), "x").expect_err(text).to_string();
            assert!(e.contains(says), "{text}: {e}");
        }
        let huge = format!("{}{}", ok, " ".repeat(MAX_EVENT_BYTES));
        assert!(
            CotEvent::parse(huge.as_bytes(), "x").expect_err("huge").reason.contains("more than")
        );
        assert!(CotEvent::parse(&[0xff, 0xfe], "x").expect_err("bytes").reason.contains("UTF-8"));
        let long = ok.replace("uid=\"u\"", &format!("uid=\"{}\"", "u".repeat(300)));
        assert!(
            CotEvent::parse(long.as_bytes(), "x").expect_err("long").reason.contains("longer than")
        );
        // What a label keeps of an event stuffed with text and links stays small.
        let stuffed = ok.replace(
            "</event>",
            &format!(
                "<detail><contact callsign='{}'/><remarks>{}</remarks>{}</detail></event>",
                "é".repeat(100),
                "r".repeat(5000),
                "<link uid='a' relation='p-p' type='a-f'/>".repeat(100)
            ),
        );
        let e = CotEvent::parse(stuffed.as_bytes(), "x").expect("parses");
        assert_eq!(e.callsign.map(|c| c.len()), Some(MAX_CALLSIGN_BYTES));
        assert_eq!(e.remarks.map(|r| r.len()), Some(MAX_REMARKS_BYTES));
        assert_eq!(e.links.len(), MAX_LINKS);
    }
}
