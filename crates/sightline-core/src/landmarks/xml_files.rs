//! GPX waypoints and KML Placemarks (as Google Earth and TAK write them) as landmarks,
//! and the other way: a landmark set as GPX or KML for other apps.
//!
//! GPX: `<wpt lat lon>` with `<ele>` (above sea level), `<name>`, `<desc>`, `<type>` (our
//! class, where it is one). KML: `<Placemark>` with a `<Point>`; `<altitudeMode>`
//! `absolute` heights are above sea level; `clampToGround` (KML's default) and
//! `relativeToGround` (and a GPX waypoint without `<ele>`) take the ground's height from
//! a DEM (`LandmarkSet::needs_ground`: left out with a warning without one), and
//! Placemarks that are not points (lines, polygons, 3D models) are left out with a warning.

use std::fmt::Write as _;

use quick_xml::events::Event;

use super::{
    DEFAULT_PRIORITY, Landmark, LandmarkClass, LandmarkError, LandmarkSet, Skips, finish_import,
};
use crate::geo::Geodetic;

/// One element of a parsed document: its local name, attributes, text and children.
#[derive(Debug, Default)]
pub struct Element {
    /// Its local name (without a namespace prefix).
    pub name: String,
    /// Its attributes, by local name, in document order.
    pub attributes: Vec<(String, String)>,
    /// Its text, unescaped.
    pub text: String,
    /// Its child elements, in document order.
    pub children: Vec<Element>,
    /// The 1-based line its start tag is on.
    pub line: usize,
}

impl Element {
    /// The first child named `name`.
    #[must_use]
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    /// The trimmed text of the first child named `name`, where it has any.
    #[must_use]
    pub fn child_text(&self, name: &str) -> Option<&str> {
        self.child(name).map(|c| c.text.trim()).filter(|t| !t.is_empty())
    }

    /// The attribute named `name`.
    #[must_use]
    pub fn attribute(&self, name: &str) -> Option<&str> {
        self.attributes.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }

    /// Every descendant named `name`, depth first.
    fn descendants<'a>(&'a self, name: &str, out: &mut Vec<&'a Element>) {
        for c in &self.children {
            if c.name == name {
                out.push(c);
            } else {
                c.descendants(name, out);
            }
        }
    }
}

/// The deepest nesting a document may have (GPX, KML and CoT nest a few levels; a tree
/// much deeper is freed and walked recursively, and would overflow the stack).
pub const MAX_DEPTH: usize = 256;

/// Parse a whole document into its root element, or the file, line and reason.
pub fn parse_xml(text: &str, source: &str) -> Result<Element, LandmarkError> {
    let line_of = |pos: u64| {
        let pos = usize::try_from(pos).unwrap_or(usize::MAX).min(text.len());
        memchr::memchr_iter(b'\n', &text.as_bytes()[..pos]).count() + 1
    };
    let mut reader = quick_xml::Reader::from_str(text);
    let fail = |line: usize, message: String| LandmarkError::Xml {
        path: source.to_owned(),
        line,
        message,
    };
    let mut stack: Vec<Element> = vec![Element::default()];
    // The line of each token, counted on from the last (the reader only moves forward):
    // linear in the document, where counting from its start each time was quadratic.
    let (mut counted_to, mut line) = (0usize, 1usize);
    loop {
        let pos = usize::try_from(reader.buffer_position()).unwrap_or(usize::MAX).min(text.len());
        if pos >= counted_to {
            line += memchr::memchr_iter(b'\n', &text.as_bytes()[counted_to..pos]).count();
            counted_to = pos;
        }
        let at = line;
        let event = reader
            .read_event()
            .map_err(|e| fail(line_of(reader.error_position()), e.to_string()))?;
        let open = |e: &quick_xml::events::BytesStart<'_>| -> Result<Element, LandmarkError> {
            let name = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
            let mut attributes = Vec::new();
            for a in e.attributes() {
                let a = a.map_err(|e| fail(at, e.to_string()))?;
                let key = String::from_utf8_lossy(a.key.local_name().as_ref()).into_owned();
                let value = a
                    .normalized_value(quick_xml::XmlVersion::Implicit1_0)
                    .map_err(|e| fail(at, e.to_string()))?;
                attributes.push((key, value.into_owned()));
            }
            Ok(Element { name, attributes, line: at, ..Element::default() })
        };
        let top = stack.last_mut().ok_or_else(|| fail(at, "unbalanced tags".to_owned()))?;
        match event {
            Event::Start(e) => {
                if stack.len() > MAX_DEPTH {
                    return Err(fail(at, format!("elements nested deeper than {MAX_DEPTH}")));
                }
                let element = open(&e)?;
                stack.push(element);
            }
            Event::Empty(e) => {
                let element = open(&e)?;
                top.children.push(element);
            }
            Event::End(_) => {
                let done = stack.pop().ok_or_else(|| fail(at, "unbalanced tags".to_owned()))?;
                let parent =
                    stack.last_mut().ok_or_else(|| fail(at, "an end tag too many".to_owned()))?;
                parent.children.push(done);
            }
            Event::Text(t) => top.text.push_str(&t.decode().map_err(|e| fail(at, e.to_string()))?),
            Event::CData(t) => top.text.push_str(&t.decode().map_err(|e| fail(at, e.to_string()))?),
            Event::GeneralRef(r) => {
                let resolved = if r.is_char_ref() {
                    r.resolve_char_ref().map_err(|e| fail(at, e.to_string()))?.map(String::from)
                } else {
                    let name = r.decode().map_err(|e| fail(at, e.to_string()))?;
                    quick_xml::escape::unescape(&format!("&{name};"))
                        .ok()
                        .map(std::borrow::Cow::into_owned)
                };
                let text = resolved.ok_or_else(|| fail(at, "an unknown entity".to_owned()))?;
                top.text.push_str(&text);
            }
            Event::Eof => break,
            _ => {}
        }
    }
    let mut document = stack.pop().filter(|_| stack.is_empty()).ok_or_else(|| {
        fail(line_of(text.len() as u64), "the document ends inside an element".to_owned())
    })?;
    document
        .children
        .pop()
        .filter(|_| document.children.is_empty())
        .ok_or_else(|| fail(1, "not one root element".to_owned()))
}

/// [`parse_xml`], refused unless the root element is `<name>`.
fn parse_root(text: &str, source: &str, name: &str) -> Result<Element, LandmarkError> {
    let root = parse_xml(text, source)?;
    if root.name == name {
        return Ok(root);
    }
    Err(LandmarkError::Unrecognized {
        path: source.to_owned(),
        reason: format!("the root element is <{}>, not <{name}>", root.name),
    })
}

fn number(text: Option<&str>) -> Option<f64> {
    text.and_then(|t| t.trim().parse::<f64>().ok()).filter(|v| v.is_finite())
}

fn in_range(lat: f64, lon: f64, height_m: f64) -> bool {
    (-90.0..=90.0).contains(&lat)
        && (-180.0..=180.0).contains(&lon)
        && (-1000.0..=10_000.0).contains(&height_m)
}

/// A class name (ours) from free text, else the generic class and the name to warn of.
fn class_of(text: Option<&str>) -> (LandmarkClass, Option<String>) {
    match text.map(str::trim).filter(|t| !t.is_empty()) {
        None => (LandmarkClass::Landmark, None),
        Some(t) => match LandmarkClass::from_name(&t.to_lowercase()) {
            Some(c) => (c, None),
            None => (LandmarkClass::Landmark, Some(t.to_owned())),
        },
    }
}

/// The landmarks of a GPX file's waypoints.
pub fn parse_gpx(text: &str, source: &str) -> Result<LandmarkSet, LandmarkError> {
    let root = parse_root(text, source, "gpx")?;
    let mut skips = Skips::default();
    let mut landmarks = Vec::new();
    for w in root.children.iter().filter(|c| c.name == "wpt") {
        let what = format!("the waypoint at line {}", w.line);
        let (Some(lat), Some(lon)) = (number(w.attribute("lat")), number(w.attribute("lon")))
        else {
            skips.add("no lat and lon", &what);
            continue;
        };
        let Some(name) = w.child_text("name") else {
            skips.add("no name", &what);
            continue;
        };
        // Without <ele>: on the ground, at the DEM's height.
        let ele = number(w.child_text("ele"));
        if !in_range(lat, lon, ele.unwrap_or(0.0)) {
            skips.add("coordinates out of range", &what);
            continue;
        }
        let (class, unknown) = class_of(w.child_text("type"));
        if let Some(u) = unknown {
            skips.note_class(&u);
        }
        let position = Geodetic::from_degrees(lat, lon, ele.unwrap_or(0.0));
        let mut l = Landmark::imported(super::slug(name), name.to_owned(), class, position);
        l.description = w.child_text("desc").map(str::to_owned);
        if ele.is_some() {
            landmarks.push(l);
        } else {
            skips.on_ground(l, &format!("{what} (no <ele>)"));
        }
    }
    let title = root.child("metadata").and_then(|m| m.child_text("name")).map(str::to_owned);
    let set = LandmarkSet { source: source.to_owned(), title, ..LandmarkSet::default() };
    Ok(finish_import(set, landmarks, skips))
}

/// The landmarks of a KML file's point Placemarks.
pub fn parse_kml(text: &str, source: &str) -> Result<LandmarkSet, LandmarkError> {
    let root = parse_root(text, source, "kml")?;
    let mut placemarks = Vec::new();
    root.descendants("Placemark", &mut placemarks);
    let mut skips = Skips::default();
    let mut landmarks = Vec::new();
    for p in placemarks {
        let what = format!("the Placemark at line {}", p.line);
        let Some(name) = p.child_text("name") else {
            skips.add("no name", &what);
            continue;
        };
        let Some(point) = p.child("Point") else {
            skips.add("not a point (a line, polygon or 3D model)", &what);
            continue;
        };
        let mode = point.child_text("altitudeMode").unwrap_or("clampToGround");
        let coords: Vec<f64> = point
            .child_text("coordinates")
            .unwrap_or_default()
            .split(',')
            .filter_map(|v| v.trim().parse::<f64>().ok())
            .collect();
        // Clamped to the ground, a Placemark's height may be left out (and is ignored).
        let (lon, lat, h) = match (&coords[..], mode) {
            (&[lon, lat, h], _) => (lon, lat, h),
            (&[lon, lat], "clampToGround") => (lon, lat, 0.0),
            _ => {
                skips.add("<coordinates> is not lon,lat,height", &what);
                continue;
            }
        };
        let on_ground = match mode {
            "absolute" => None,
            "clampToGround" => Some(0.0),
            "relativeToGround" => Some(h),
            _ => {
                skips.add(
                    "an altitudeMode other than absolute, clampToGround, relativeToGround",
                    &what,
                );
                continue;
            }
        };
        if !in_range(lat, lon, h) {
            skips.add("coordinates out of range", &what);
            continue;
        }
        // Our own export writes the class and priority as ExtendedData.
        let mut data = Vec::new();
        p.descendants("Data", &mut data);
        let datum = |key: &str| {
            data.iter()
                .find(|d| d.attribute("name") == Some(key))
                .and_then(|d| d.child_text("value"))
        };
        let (class, unknown) = class_of(datum("class"));
        if let Some(u) = unknown {
            skips.note_class(&u);
        }
        let priority = datum("priority")
            .and_then(|v| v.parse::<u8>().ok())
            .filter(|v| *v <= super::MAX_PRIORITY)
            .unwrap_or(DEFAULT_PRIORITY);
        let id = p.attribute("id").map_or_else(|| super::slug(name), str::to_owned);
        let position = Geodetic::from_degrees(lat, lon, on_ground.unwrap_or(h));
        let mut l = Landmark::imported(id, name.to_owned(), class, position);
        l.priority = priority;
        l.description = p.child_text("description").map(str::to_owned);
        if on_ground.is_some() {
            skips.on_ground(l, &format!("{what} ({mode})"));
        } else {
            landmarks.push(l);
        }
    }
    let title = root.child("Document").and_then(|d| d.child_text("name")).map(str::to_owned);
    let set = LandmarkSet { source: source.to_owned(), title, ..LandmarkSet::default() };
    Ok(finish_import(set, landmarks, skips))
}

fn escape(text: &str) -> std::borrow::Cow<'_, str> {
    quick_xml::escape::escape(text)
}

/// `set` (standpoints first) as GPX 1.1 waypoints.
#[must_use]
pub fn to_gpx(set: &LandmarkSet) -> String {
    let mut out = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<gpx version=\"1.1\" creator=\"sightline\" xmlns=\"http://www.topografix.com/GPX/1/1\">\n",
    );
    if let Some(t) = &set.title {
        let _ = writeln!(out, "  <metadata><name>{}</name></metadata>", escape(t));
    }
    for l in set.standpoints.iter().chain(&set.landmarks) {
        let p = l.position;
        let _ = write!(
            out,
            "  <wpt lat=\"{:.8}\" lon=\"{:.8}\"><ele>{:.3}</ele><name>{}</name>",
            p.lat_deg(),
            p.lon_deg(),
            p.height_m,
            escape(&l.name)
        );
        if let Some(d) = &l.description {
            let _ = write!(out, "<desc>{}</desc>", escape(d));
        }
        let _ = writeln!(out, "<type>{}</type></wpt>", l.class.name());
    }
    out.push_str("</gpx>\n");
    out
}

/// `set` (standpoints first) as KML 2.2 point Placemarks, heights absolute (above sea
/// level), class and priority as ExtendedData.
#[must_use]
pub fn to_kml(set: &LandmarkSet) -> String {
    let mut out = String::from(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n",
    );
    if let Some(t) = &set.title {
        let _ = writeln!(out, "  <name>{}</name>", escape(t));
    }
    for l in set.standpoints.iter().chain(&set.landmarks) {
        let p = l.position;
        let _ =
            write!(out, "  <Placemark id=\"{}\"><name>{}</name>", escape(&l.id), escape(&l.name));
        if let Some(d) = &l.description {
            let _ = write!(out, "<description>{}</description>", escape(d));
        }
        let _ = writeln!(
            out,
            "<ExtendedData><Data name=\"class\"><value>{}</value></Data><Data name=\"priority\"><value>{}</value></Data></ExtendedData><Point><altitudeMode>absolute</altitudeMode><coordinates>{:.8},{:.8},{:.3}</coordinates></Point></Placemark>",
            l.class.name(),
            l.priority,
            p.lon_deg(),
            p.lat_deg(),
            p.height_m
        );
    }
    out.push_str("</Document>\n</kml>\n");
    out
}
