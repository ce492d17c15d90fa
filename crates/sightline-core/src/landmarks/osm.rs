//! OpenStreetMap features as landmarks: Overpass JSON, what overpass turbo exports (`out
//! center` or `out geom` for ways and relations). Tags map onto the landmark classes;
//! names in a chosen language; heights from `ele` (above sea level) and, for things
//! that stand on the ground, `height` or `building:levels` above it.

use serde_json::Value;

use super::{
    ImportOptions, Landmark, LandmarkClass, LandmarkError, LandmarkSet, Skips, finish_import,
};
use crate::geo::Geodetic;

/// Storey height for `building:levels`, m (a common planning figure).
pub const LEVEL_HEIGHT_M: f64 = 3.0;

/// The landmark class of an OSM feature's tags, or `None` where it is not a kind of
/// landmark worth a label.
#[must_use]
pub fn osm_class(tag: &dyn Fn(&str) -> Option<String>) -> Option<LandmarkClass> {
    let is = |key: &str, values: &[&str]| tag(key).is_some_and(|v| values.contains(&v.as_str()));
    Some(if is("natural", &["peak", "volcano", "hill"]) {
        LandmarkClass::Peak
    } else if is("man_made", &["lighthouse"]) {
        LandmarkClass::Lighthouse
    } else if is("man_made", &["tower", "mast", "communications_tower", "water_tower", "chimney"])
        || tag("tower:type").is_some()
    {
        LandmarkClass::Tower
    } else if is("amenity", &["place_of_worship"])
        || is("building", &["church", "chapel", "cathedral", "mosque", "temple", "synagogue"])
    {
        LandmarkClass::Chapel
    } else if is("man_made", &["pier"]) {
        LandmarkClass::Pier
    } else if is("aeroway", &["aerodrome", "airstrip"]) {
        LandmarkClass::Airfield
    } else if is("aeroway", &["windsock"]) {
        LandmarkClass::Windsock
    } else if is("natural", &["bay", "cape", "water"]) || is("place", &["island", "islet"]) {
        LandmarkClass::Water
    } else if is("place", &["city", "town", "village", "hamlet", "suburb", "locality"]) {
        LandmarkClass::Place
    } else if is("man_made", &["bridge"]) || is("bridge", &["yes", "viaduct", "suspension"]) {
        // No style of its own: the generic one.
        LandmarkClass::Landmark
    } else if tag("building").is_some()
        && (tag("height").is_some() || tag("building:levels").is_some())
    {
        LandmarkClass::Building
    } else if tag("historic").is_some() || is("tourism", &["attraction", "viewpoint"]) {
        LandmarkClass::Landmark
    } else {
        return None;
    })
}

/// A length in metres as OSM writes it: `25`, `25 m`, `25.5m` (other units: `None`).
#[must_use]
pub fn osm_metres(text: &str) -> Option<f64> {
    let t = text.trim();
    let t = t.strip_suffix('m').map_or(t, str::trim_end);
    t.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// The landmarks of an Overpass JSON export; `source` names it in messages. Features
/// the options or the data leave out are counted in the set's warnings, never dropped
/// silently.
pub fn parse_overpass(
    text: &str,
    source: &str,
    options: &ImportOptions,
) -> Result<LandmarkSet, LandmarkError> {
    let root: Value = serde_json::from_str(text).map_err(|e| LandmarkError::json(source, &e))?;
    let Some(elements) = root.get("elements").and_then(Value::as_array) else {
        return Err(LandmarkError::Unrecognized {
            path: source.to_owned(),
            reason: "JSON without an `elements` array is not an Overpass export".to_owned(),
        });
    };
    let mut skips = Skips::default();
    let mut landmarks = Vec::new();
    for element in elements {
        let kind = element.get("type").and_then(Value::as_str).unwrap_or("?");
        let id = element.get("id").and_then(Value::as_i64).unwrap_or(0);
        let tags = element.get("tags").and_then(Value::as_object);
        let tag = |key: &str| -> Option<String> {
            tags.and_then(|t| t.get(key)).and_then(Value::as_str).map(str::to_owned)
        };
        let point = |v: &Value| Some((v.get("lat")?.as_f64()?, v.get("lon")?.as_f64()?));
        let position =
            point(element).or_else(|| element.get("center").and_then(point)).or_else(|| {
                // A way's centroid from its geometry (`out geom`): the mean of its nodes.
                let nodes: Vec<_> =
                    element.get("geometry")?.as_array()?.iter().filter_map(point).collect();
                centroid(&nodes)
            });
        if let Some(l) = landmark(kind, id, &tag, position, options, &mut skips) {
            landmarks.push(l);
        }
    }
    let title = root.get("osm3s").and_then(|o| o.get("copyright")).and_then(Value::as_str);
    let set = LandmarkSet {
        source: source.to_owned(),
        title: Some(format!("OpenStreetMap features from {source}")),
        coordinates_note: Some(
            title.unwrap_or("© OpenStreetMap contributors, ODbL 1.0").to_owned(),
        ),
        ..LandmarkSet::default()
    };
    Ok(finish_import(set, landmarks, skips))
}

/// The mean of `nodes` (lat, lon), a closed way's repeated first node counted once.
fn centroid(nodes: &[(f64, f64)]) -> Option<(f64, f64)> {
    let nodes = match nodes {
        [first, rest @ .., last] if first == last && !rest.is_empty() => &nodes[..nodes.len() - 1],
        _ => nodes,
    };
    let n = nodes.len() as f64;
    (n > 0.0).then(|| {
        let (a, b) = nodes.iter().fold((0.0, 0.0), |s, p| (s.0 + p.0, s.1 + p.1));
        (a / n, b / n)
    })
}

/// One OSM element as a landmark, or `None`: counted in `skips` with the reason, or kept
/// there for the ground's height (no `ele`).
fn landmark(
    kind: &str,
    id: i64,
    tag: &dyn Fn(&str) -> Option<String>,
    position: Option<(f64, f64)>,
    options: &ImportOptions,
    skips: &mut Skips,
) -> Option<Landmark> {
    let what = format!("{kind} {id}");
    let Some(class) = osm_class(tag) else {
        skips.add("not a kind of landmark (no peak, tower, church, ... tag)", &what);
        return None;
    };
    let name = options
        .lang
        .as_ref()
        .and_then(|l| tag(&format!("name:{l}")))
        .or_else(|| tag("name"))
        .filter(|n| !n.trim().is_empty());
    let Some(name) = name else {
        skips.add("no name", &what);
        return None;
    };
    let position =
        position.filter(|(a, b)| (-90.0..=90.0).contains(a) && (-180.0..=180.0).contains(b));
    let Some((lat, lon)) = position else {
        skips.add("no position (export ways with `out center` or `out geom`)", &what);
        return None;
    };
    // Heights: `ele` is above sea level (a summit's, or the ground's under a
    // structure); `height` and `building:levels` are above the ground.
    let ele = tag("ele").as_deref().and_then(osm_metres);
    let above_ground = tag("height")
        .as_deref()
        .and_then(osm_metres)
        .or_else(|| {
            tag("building:levels")
                .and_then(|l| l.trim().parse::<f64>().ok())
                .map(|l| l * LEVEL_HEIGHT_M)
        })
        .filter(|h| *h >= 0.0);
    let height_m = match (ele, above_ground, class) {
        (Some(e), Some(h), class) if class != LandmarkClass::Peak => e + h,
        (Some(e), _, _) => e,
        // Without `ele`: the ground's height from the DEM, plus what stands on it.
        (None, h, class) => {
            let h = if class == LandmarkClass::Peak { 0.0 } else { h.unwrap_or(0.0) };
            let mut l = Landmark::imported(
                format!("osm:{kind}/{id}"),
                name,
                class,
                Geodetic::from_degrees(lat, lon, h),
            );
            l.description = Some(format!("OpenStreetMap {kind} {id}"));
            skips.on_ground(l, &format!("{what} (no `ele`)"));
            return None;
        }
    };
    // Dead Sea shore to above Everest, as in our own files: anything else is a typo.
    if !(-1000.0..=10_000.0).contains(&height_m) {
        skips.add("a height outside [-1000, 10000] m above sea level", &what);
        return None;
    }
    let position = Geodetic::from_degrees(lat, lon, height_m);
    let mut l = Landmark::imported(format!("osm:{kind}/{id}"), name, class, position);
    l.description = Some(format!("OpenStreetMap {kind} {id}"));
    Some(l)
}

/// An element's tags, owned.
type Tags = Vec<(String, String)>;

/// The landmarks of an `.osm.pbf` extract (the `osmpbf` crate): tagged nodes directly;
/// ways at the mean of their nodes, which a second pass over the file looks up (only
/// those). Relations have no position of their own in an extract and are counted out.
pub fn read_pbf(
    path: &std::path::Path,
    options: &ImportOptions,
) -> Result<LandmarkSet, LandmarkError> {
    use osmpbf::{Element, ElementReader};
    let source = path.display().to_string();
    let fail = |e: osmpbf::Error| LandmarkError::Unrecognized {
        path: source.clone(),
        reason: format!("not a readable .osm.pbf extract: {e}"),
    };
    let mut skips = Skips::default();
    let mut landmarks = Vec::new();
    // Ways worth a label, waiting for their nodes: (id, tags, node ids).
    let mut ways: Vec<(i64, Tags, Vec<i64>)> = Vec::new();
    let owned = |tags: &mut dyn Iterator<Item = (&str, &str)>| -> Tags {
        tags.map(|(k, v)| (k.to_owned(), v.to_owned())).collect()
    };
    let mut node = |id: i64, lat: f64, lon: f64, tags: Tags, skips: &mut Skips| {
        if tags.is_empty() {
            return; // an untagged node: a way's vertex, not a feature
        }
        let tag = |key: &str| tags.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
        if let Some(l) = landmark("node", id, &tag, Some((lat, lon)), options, skips) {
            landmarks.push(l);
        }
    };
    ElementReader::from_path(path)
        .map_err(fail)?
        .for_each(|element| match element {
            Element::Node(n) => node(n.id(), n.lat(), n.lon(), owned(&mut n.tags()), &mut skips),
            Element::DenseNode(n) => {
                node(n.id(), n.lat(), n.lon(), owned(&mut n.tags()), &mut skips);
            }
            Element::Way(w) => {
                let tags = owned(&mut w.tags());
                let tag = |key: &str| tags.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
                if osm_class(&tag).is_some() {
                    ways.push((w.id(), tags, w.refs().collect()));
                } else if !tags.is_empty() {
                    skips.add(
                        "not a kind of landmark (no peak, tower, church, ... tag)",
                        &format!("way {}", w.id()),
                    );
                }
            }
            Element::Relation(r) => {
                if r.tags().next().is_some() {
                    skips.add(
                        "a relation (no position of its own in an extract)",
                        &format!("relation {}", r.id()),
                    );
                }
            }
        })
        .map_err(fail)?;
    if !ways.is_empty() {
        let wanted: std::collections::HashSet<i64> =
            ways.iter().flat_map(|w| w.2.iter().copied()).collect();
        let mut at = std::collections::HashMap::with_capacity(wanted.len());
        ElementReader::from_path(path)
            .map_err(fail)?
            .for_each(|element| {
                let (id, lat, lon) = match element {
                    Element::Node(n) => (n.id(), n.lat(), n.lon()),
                    Element::DenseNode(n) => (n.id(), n.lat(), n.lon()),
                    _ => return,
                };
                if wanted.contains(&id) {
                    at.insert(id, (lat, lon));
                }
            })
            .map_err(fail)?;
        for (id, tags, refs) in &ways {
            let nodes: Vec<_> = refs.iter().filter_map(|r| at.get(r).copied()).collect();
            let tag = |key: &str| tags.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
            if let Some(l) = landmark("way", *id, &tag, centroid(&nodes), options, &mut skips) {
                landmarks.push(l);
            }
        }
    }
    let set = LandmarkSet {
        source: source.clone(),
        title: Some(format!("OpenStreetMap features from {source}")),
        coordinates_note: Some("© OpenStreetMap contributors, ODbL 1.0".to_owned()),
        ..LandmarkSet::default()
    };
    Ok(finish_import(set, landmarks, skips))
}
