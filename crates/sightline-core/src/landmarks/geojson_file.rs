//! GeoJSON landmark files: a FeatureCollection of Points `[lon, lat, height_m]` with
//! properties `name` (required), `id`, `class`, `priority`, `model`, `description`,
//! `approximate`, `uncertainty_m`. A file loads whole or not at all; an error names the file, the line,
//! the feature and the field.

use std::collections::HashMap;
use std::path::Path;

use geojson::{Feature, GeometryValue};
use serde_json::Value;

use super::{DEFAULT_PRIORITY, Landmark, LandmarkClass, LandmarkSet, MAX_PRIORITY};
use crate::geo::Geodetic;

/// Why a landmark file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LandmarkError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not JSON at all.
    #[error("{path}:{line}:{column}: not valid JSON: {message}")]
    Json {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What the parser said.
        message: String,
    },
    /// JSON, but not a FeatureCollection.
    #[error("{path}: not a GeoJSON FeatureCollection: {reason}")]
    NotFeatureCollection {
        /// The file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// XML (GPX, KML) that does not parse.
    #[error("{path}:{line}: not well-formed XML: {message}")]
    Xml {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What the parser said.
        message: String,
    },
    /// Not a format landmarks are read from.
    #[error("{path}: {reason}")]
    Unrecognized {
        /// The file.
        path: String,
        /// What it is not.
        reason: String,
    },
    /// A packed landmark database (`.sldb`) that is not one, or is damaged.
    #[error("{path}: byte {at}: {reason}")]
    Packed {
        /// The file.
        path: String,
        /// The byte offset of what is wrong.
        at: u64,
        /// What is wrong.
        reason: String,
    },
    /// One feature is wrong.
    #[error("{path}{}: feature {index}{}: `{field}`: {reason}", if *line > 0 { format!(":{line}") } else { String::new() }, id.as_ref().map(|i| format!(" ({i})")).unwrap_or_default())]
    Feature {
        /// The file.
        path: String,
        /// 1-based line where the feature starts (0: not known).
        line: usize,
        /// 0-based index in `features`.
        index: usize,
        /// The feature's id or name, where it has one.
        id: Option<String>,
        /// The field at fault, as a JSON path inside the feature.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl LandmarkError {
    /// JSON that does not parse, at the parser's line and column.
    pub(crate) fn json(source: &str, e: &serde_json::Error) -> Self {
        Self::Json {
            path: source.to_owned(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        }
    }
}

/// Load a landmark file.
pub fn load_geojson(path: &Path) -> Result<LandmarkSet, LandmarkError> {
    let text = std::fs::read_to_string(path)
        .map_err(|source| LandmarkError::Io { path: path.display().to_string(), source })?;
    parse_geojson(&text, &path.display().to_string())
}

/// Parse a landmark file's text; `source` names it in errors.
pub fn parse_geojson(text: &str, source: &str) -> Result<LandmarkSet, LandmarkError> {
    let root: Value = serde_json::from_str(text).map_err(|e| LandmarkError::json(source, &e))?;
    let not_fc = |reason: &str| LandmarkError::NotFeatureCollection {
        path: source.to_owned(),
        reason: reason.to_owned(),
    };
    let Value::Object(mut root) = root else {
        return Err(not_fc("the top level is not an object"));
    };
    if root.get("type").and_then(Value::as_str) != Some("FeatureCollection") {
        return Err(not_fc("`type` is not \"FeatureCollection\""));
    }
    let Some(Value::Array(features)) = root.remove("features") else {
        return Err(not_fc("`features` is missing or not an array"));
    };
    let meta = root.get("sightline");
    let meta_str =
        |key: &str| meta.and_then(|m| m.get(key)).and_then(Value::as_str).map(str::to_owned);
    let mut set = LandmarkSet {
        source: source.to_owned(),
        title: meta_str("title")
            .or_else(|| root.get("name").and_then(Value::as_str).map(str::to_owned)),
        coordinates_note: meta_str("coordinates"),
        ..LandmarkSet::default()
    };
    // Lines are a courtesy: if the scanner and the parser disagree on the count (an
    // escaped key, say), say no line rather than a wrong one.
    let mut lines = feature_start_lines(text);
    if lines.len() != features.len() {
        lines.clear();
    }
    let mut seen: HashMap<String, usize> = HashMap::new();
    // Classes no style knows: features, and the first one's line and index.
    let mut unknown: std::collections::BTreeMap<String, (usize, usize, usize)> =
        std::collections::BTreeMap::new();
    for (index, value) in features.into_iter().enumerate() {
        let line = lines.get(index).copied().unwrap_or(0);
        let fail = |id: Option<String>, field: &str, reason: String| LandmarkError::Feature {
            path: source.to_owned(),
            line,
            index,
            id,
            field: field.to_owned(),
            reason,
        };
        let hint = value
            .get("properties")
            .and_then(|p| p.get("id").or_else(|| p.get("name")))
            .and_then(Value::as_str)
            .map(str::to_owned);
        let feature: Feature =
            serde_json::from_value(value).map_err(|e| fail(hint.clone(), "", e.to_string()))?;
        let (mut landmark, unknown_class) =
            landmark_from_feature(&feature).map_err(|(f, r)| fail(hint, f, r))?;
        if let Some(c) = unknown_class {
            let entry = unknown.entry(c).or_insert((0, line, index));
            entry.0 += 1;
        }
        if let Some(&first) = seen.get(&landmark.id) {
            if landmark_has_explicit_id(&feature) {
                return Err(fail(
                    Some(landmark.id.clone()),
                    "properties.id",
                    format!("duplicate id, first used by feature {first}"),
                ));
            }
            // An automatic id: make it unique, whatever ids are already taken.
            let base = std::mem::take(&mut landmark.id);
            let mut n = index;
            landmark.id = format!("{base}-{n}");
            while seen.contains_key(&landmark.id) {
                n += 1;
                landmark.id = format!("{base}-{n}");
            }
        }
        seen.insert(landmark.id.clone(), index);
        if feature_is_on_the_ground(&feature) {
            let at = if line > 0 { format!("line {line}") } else { format!("feature {index}") };
            let what = format!("{:?} at {at}", landmark.id);
            set.needs_ground.push((landmark, what));
        } else if landmark.class == LandmarkClass::Standpoint {
            set.standpoints.push(landmark);
        } else {
            set.landmarks.push(landmark);
        }
    }
    for (class, (count, line, index)) in unknown {
        let at = if line > 0 { format!("line {line}") } else { format!("feature {index}") };
        set.warnings.push(format!(
            "{source}: class {class:?} ({count} feature{}, the first at {at}) is not one of {}: drawn in the generic landmark style",
            if count == 1 { "" } else { "s" },
            LandmarkClass::ALL.map(LandmarkClass::name).join(", ")
        ));
    }
    Ok(set)
}

/// A Point of two coordinates: on the ground, wherever the DEM puts it.
fn feature_is_on_the_ground(feature: &Feature) -> bool {
    matches!(&feature.geometry, Some(g) if matches!(&g.value, GeometryValue::Point { coordinates } if coordinates.len() == 2))
}

fn landmark_has_explicit_id(feature: &Feature) -> bool {
    feature.id.is_some() || feature.properties.as_ref().is_some_and(|p| p.contains_key("id"))
}

/// A landmark from a parsed feature (and its class where no style knows it), or the field
/// at fault and why.
fn landmark_from_feature(
    feature: &Feature,
) -> Result<(Landmark, Option<String>), (&'static str, String)> {
    let geometry = feature
        .geometry
        .as_ref()
        .ok_or(("geometry", "missing (a Point is required)".to_owned()))?;
    let GeometryValue::Point { coordinates } = &geometry.value else {
        return Err((
            "geometry.type",
            format!("{} is not supported; use a Point", geometry.value.type_name()),
        ));
    };
    let c = coordinates.as_slice();
    if c.len() != 3 && c.len() != 2 {
        return Err((
            "geometry.coordinates",
            format!(
                "has {} numbers; [lon, lat, height_m] (or [lon, lat] with a DEM for the ground's height) are required",
                c.len()
            ),
        ));
    }
    // [lon, lat]: on the ground, its height from the DEM (`LandmarkSet::needs_ground`).
    let (lon_deg, lat_deg, height_m) = (c[0], c[1], c.get(2).copied().unwrap_or(0.0));
    if !(lon_deg.is_finite() && (-180.0..=180.0).contains(&lon_deg)) {
        return Err((
            "geometry.coordinates[0]",
            format!("longitude {lon_deg} outside [-180, 180]"),
        ));
    }
    if !(lat_deg.is_finite() && (-90.0..=90.0).contains(&lat_deg)) {
        return Err(("geometry.coordinates[1]", format!("latitude {lat_deg} outside [-90, 90]")));
    }
    // Dead Sea shore to above Everest, with a margin: anything else is a unit mix-up.
    if !(height_m.is_finite() && (-1000.0..=10_000.0).contains(&height_m)) {
        return Err((
            "geometry.coordinates[2]",
            format!("height {height_m} m outside [-1000, 10000] m above sea level"),
        ));
    }
    let empty = serde_json::Map::new();
    let props = feature.properties.as_ref().unwrap_or(&empty);
    let string = |key: &'static str| -> Result<Option<String>, (&'static str, String)> {
        match props.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.clone())),
            Some(other) => Err((key_path(key), format!("expected a string, found {other}"))),
        }
    };
    let name = string("name")?
        .filter(|n| !n.trim().is_empty())
        .ok_or(("properties.name", "missing or empty".to_owned()))?;
    // A class nobody listed ("bridge") is a landmark, in the generic style.
    let (class, unknown_class) = match string("class")? {
        None => (LandmarkClass::Landmark, None),
        Some(c) => match LandmarkClass::from_name(&c) {
            Some(known) => (known, None),
            None => (LandmarkClass::Landmark, Some(c)),
        },
    };
    let priority = match props.get("priority") {
        None | Some(Value::Null) => DEFAULT_PRIORITY,
        Some(v) => v.as_u64().filter(|p| *p <= u64::from(MAX_PRIORITY)).map(|p| p as u8).ok_or(
            ("properties.priority", format!("expected an integer 0..={MAX_PRIORITY}, found {v}")),
        )?,
    };
    let approximate = match props.get("approximate") {
        None | Some(Value::Null) => false,
        Some(Value::Bool(b)) => *b,
        Some(other) => {
            return Err((
                "properties.approximate",
                format!("expected true or false, found {other}"),
            ));
        }
    };
    let uncertainty_m = match props.get("uncertainty_m") {
        None | Some(Value::Null) => None,
        Some(v) => Some(v.as_f64().filter(|u| u.is_finite() && *u >= 0.0).ok_or((
            "properties.uncertainty_m",
            format!("expected a distance in metres, 0 or more, found {v}"),
        ))?),
    };
    let id = match string("id")? {
        Some(id) if id.trim().is_empty() => {
            return Err(("properties.id", "empty".to_owned()));
        }
        Some(id) => id,
        None => match &feature.id {
            Some(geojson::feature::Id::String(s)) => s.clone(),
            Some(geojson::feature::Id::Number(n)) => n.to_string(),
            None => slug(&name),
        },
    };
    let landmark = Landmark {
        id,
        name,
        class,
        priority,
        model: string("model")?,
        description: string("description")?,
        position: Geodetic::from_degrees(lat_deg, lon_deg, height_m),
        approximate,
        uncertainty_m,
    };
    Ok((landmark, unknown_class))
}

fn key_path(key: &'static str) -> &'static str {
    match key {
        "name" => "properties.name",
        "id" => "properties.id",
        "class" => "properties.class",
        "model" => "properties.model",
        "description" => "properties.description",
        _ => "properties",
    }
}

/// `set` (standpoints first) as a landmark file of ours (DESIGN.md): what `sightline
/// import` writes. Loads back as the same set.
#[must_use]
pub fn to_geojson(set: &LandmarkSet) -> String {
    let features: Vec<Value> = set
        .standpoints
        .iter()
        .chain(&set.landmarks)
        .map(|l| {
            let p = l.position;
            let mut props = serde_json::Map::new();
            props.insert("id".into(), l.id.clone().into());
            props.insert("name".into(), l.name.clone().into());
            props.insert("class".into(), l.class.name().into());
            props.insert("priority".into(), l.priority.into());
            if let Some(m) = &l.model {
                props.insert("model".into(), m.clone().into());
            }
            if let Some(d) = &l.description {
                props.insert("description".into(), d.clone().into());
            }
            if l.approximate {
                props.insert("approximate".into(), true.into());
            }
            if let Some(u) = l.uncertainty_m {
                props.insert("uncertainty_m".into(), u.into());
            }
            let round = |v: f64, k: f64| (v * k).round() / k;
            serde_json::json!({
                "type": "Feature",
                "geometry": {"type": "Point", "coordinates": [
                    round(p.lon_deg(), 1e8), round(p.lat_deg(), 1e8), round(p.height_m, 1e3)
                ]},
                "properties": props,
            })
        })
        .collect();
    let mut meta = serde_json::Map::new();
    if let Some(t) = &set.title {
        meta.insert("title".into(), t.clone().into());
    }
    if let Some(c) = &set.coordinates_note {
        meta.insert("coordinates".into(), c.clone().into());
    }
    meta.insert("imported_from".into(), set.source.clone().into());
    let root = serde_json::json!({
        "type": "FeatureCollection",
        "sightline": meta,
        "features": features,
    });
    serde_json::to_string_pretty(&root).unwrap_or_default() + "\n"
}

/// A lowercase kebab-case id made from a name.
#[must_use]
pub fn slug(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for ch in name.chars() {
        if ch.is_alphanumeric() {
            out.extend(ch.to_lowercase());
        } else if !out.ends_with('-') && !out.is_empty() {
            out.push('-');
        }
    }
    while out.ends_with('-') {
        out.pop();
    }
    if out.is_empty() {
        out.push_str("landmark");
    }
    out
}

/// The 1-based line on which each element of the top-level `features` array starts.
///
/// serde_json's `Value` keeps no positions, so a small scanner walks the text: it tracks
/// strings (with escapes) and nesting depth, and notes where each value at depth 2 inside
/// the root's `"features"` array begins. Only called on text that already parsed.
fn feature_start_lines(text: &str) -> Vec<usize> {
    let bytes = text.as_bytes();
    let mut lines = Vec::new();
    let mut line = 1;
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    let mut last_key_at_depth1: Option<(usize, usize)> = None;
    let mut string_start = 0;
    let mut in_features = false;
    let mut expecting_value = false;
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'\n' {
            line += 1;
        }
        if in_string {
            if escaped {
                escaped = false;
            } else if b == b'\\' {
                escaped = true;
            } else if b == b'"' {
                in_string = false;
                if depth == 1 {
                    last_key_at_depth1 = Some((string_start, i));
                }
            }
            continue;
        }
        match b {
            b'"' => {
                if in_features && depth == 2 && expecting_value {
                    lines.push(line);
                    expecting_value = false;
                }
                in_string = true;
                string_start = i + 1;
            }
            b'[' | b'{' => {
                if in_features && depth == 2 && expecting_value {
                    lines.push(line);
                    expecting_value = false;
                }
                if depth == 1
                    && b == b'['
                    && last_key_at_depth1.is_some_and(|(s, e)| &bytes[s..e] == b"features")
                {
                    // A repeated key: the parser keeps the last array, and so do we.
                    lines.clear();
                    in_features = true;
                    expecting_value = true;
                }
                depth += 1;
            }
            b']' | b'}' => {
                depth = depth.saturating_sub(1);
                if depth == 1 {
                    in_features = false;
                }
            }
            b',' if in_features && depth == 2 => expecting_value = true,
            b' ' | b'\t' | b'\r' | b'\n' | b':' | b',' => {}
            _ => {
                if in_features && depth == 2 && expecting_value {
                    lines.push(line);
                    expecting_value = false;
                }
            }
        }
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_lines_are_found_past_strings_with_brackets() {
        let text = "{\"type\":\"FeatureCollection\",\"name\":\"a [x] {y}\",\n\"features\":[\n{\"a\":\"]\\\"\"},\n\n {\"b\":[1,{}]}\n]}";
        assert_eq!(feature_start_lines(text), vec![3, 5]);
        let repeated = "{\"features\": [\n{}],\n\"features\": [\n\n{},\n{}]}";
        assert_eq!(feature_start_lines(repeated), vec![5, 6], "the last array counts");
        assert_eq!(
            feature_start_lines("{\"x\": {\"features\": [{}]}, \"features\": []}"),
            Vec::<usize>::new()
        );
    }

    #[test]
    fn slugs_are_kebab_case() {
        assert_eq!(slug("Serra Retreat Chapel"), "serra-retreat-chapel");
        assert_eq!(slug("  Jon Douglas Realty Bldg. "), "jon-douglas-realty-bldg");
        assert_eq!(slug("***"), "landmark");
    }
}
