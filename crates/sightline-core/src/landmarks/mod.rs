//! The landmark database: what may be labelled, loaded from GeoJSON or a gazetteer, and
//! a spatial index that answers "which landmarks lie in this field of view within this
//! range" cheaply at millions of entries.
//!
//! Knows geodesy and the camera model; knows nothing of layout, pixels on a GPU or sensors.

mod gazetteer;
mod geojson_file;
mod index;
mod osm;
mod packed;
pub mod xml_files;

pub use gazetteer::{GazetteerError, SkippedRow, load_gazetteer_csv};
pub use geojson_file::{LandmarkError, load_geojson, parse_geojson, slug, to_geojson};
pub use index::{DbBuilder, DbError, LandmarkDb, NODE, ViewQuery};
pub use osm::{LEVEL_HEIGHT_M, osm_class, osm_metres, parse_overpass, read_pbf};
pub use packed::{is_packed, read_packed, write_packed};
pub use xml_files::{parse_gpx, parse_kml, to_gpx, to_kml};

use crate::geo::Geodetic;

/// What kind of thing a landmark is; it picks the label's style and the 3D model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LandmarkClass {
    /// An observation point: the default position without GPS, never labelled.
    Standpoint,
    /// A building.
    Building,
    /// A tower, mast or control tower.
    Tower,
    /// A chapel or church.
    Chapel,
    /// A mountain peak or summit.
    Peak,
    /// A lighthouse.
    Lighthouse,
    /// A pier or jetty.
    Pier,
    /// An airfield or airstrip.
    Airfield,
    /// A windsock.
    Windsock,
    /// A body of water, bay, island or cape.
    Water,
    /// A populated place (the gazetteer's entries).
    Place,
    /// Anything else worth a label.
    Landmark,
    /// A team member (a TAK contact: a person, a vehicle; issue 18).
    Member,
}

impl LandmarkClass {
    /// Every class, in the order of their file names.
    pub const ALL: [Self; 13] = [
        Self::Standpoint,
        Self::Building,
        Self::Tower,
        Self::Chapel,
        Self::Peak,
        Self::Lighthouse,
        Self::Pier,
        Self::Airfield,
        Self::Windsock,
        Self::Water,
        Self::Place,
        Self::Landmark,
        Self::Member,
    ];

    /// The class's name in files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Standpoint => "standpoint",
            Self::Building => "building",
            Self::Tower => "tower",
            Self::Chapel => "chapel",
            Self::Peak => "peak",
            Self::Lighthouse => "lighthouse",
            Self::Pier => "pier",
            Self::Airfield => "airfield",
            Self::Windsock => "windsock",
            Self::Water => "water",
            Self::Place => "place",
            Self::Landmark => "landmark",
            Self::Member => "member",
        }
    }

    /// The class of a name in a file.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// Label priority when a file gives none (0 = least, 10 = most important).
pub const DEFAULT_PRIORITY: u8 = 5;
/// Highest label priority.
pub const MAX_PRIORITY: u8 = 10;

/// One labelled (or standpoint) place.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    /// Unique within its database; what `sighting` events name.
    pub id: String,
    /// The label text.
    pub name: String,
    /// What it is.
    pub class: LandmarkClass,
    /// 0..=10, higher wins when labels compete.
    pub priority: u8,
    /// The 3D model to draw it with in the simulated world, if any.
    pub model: Option<String>,
    /// Free text.
    pub description: Option<String>,
    /// Where the label anchors (top of a tower, a summit), height above sea level.
    pub position: Geodetic,
    /// The coordinates are approximate (the file says so).
    pub approximate: bool,
    /// How far off the position may be, m (1σ, horizontal; the file's `uncertainty_m`;
    /// `None`: not said, and calibration takes [`DEFAULT_UNCERTAINTY_M`]).
    pub uncertainty_m: Option<f64>,
}

impl Landmark {
    /// A landmark read from another format: the default priority, no model,
    /// description or stated uncertainty.
    #[must_use]
    pub fn imported(id: String, name: String, class: LandmarkClass, position: Geodetic) -> Self {
        Self {
            id,
            name,
            class,
            priority: DEFAULT_PRIORITY,
            model: None,
            description: None,
            position,
            approximate: false,
            uncertainty_m: None,
        }
    }
}

/// How high an eye is above the ground a standpoint stands on, m (a standing adult's).
pub const EYE_LEVEL_M: f64 = 1.7;

/// The position uncertainty taken for a landmark whose file does not give one, m (1σ):
/// a building or peak placed from a map or an aerial photograph.
pub const DEFAULT_UNCERTAINTY_M: f64 = 30.0;

/// A loaded landmark file or gazetteer: landmarks to label and observation points.
#[derive(Clone, Debug, Default)]
pub struct LandmarkSet {
    /// Where it came from (a path), for messages.
    pub source: String,
    /// A human title, if the file has one.
    pub title: Option<String>,
    /// A note on the coordinates' accuracy, if the file has one.
    pub coordinates_note: Option<String>,
    /// Everything to label, in file order.
    pub landmarks: Vec<Landmark>,
    /// Observation points (class `standpoint`), in file order.
    pub standpoints: Vec<Landmark>,
    /// What was loaded with a caveat, one line each (a class no style knows).
    pub warnings: Vec<String>,
    /// Landmarks whose height is above the ground, not the sea (an OpenStreetMap
    /// building without `ele`, KML `clampToGround`, a `[lon, lat]` Point), each with
    /// where it came from: their `height_m` is the height above the ground until
    /// [`Self::resolve_ground`] adds the DEM's ground to it.
    pub needs_ground: Vec<(Landmark, String)>,
    /// The landmarks of a packed database (`.sldb`), kept as read: not in
    /// [`Self::landmarks`] until [`Self::unpack`]; [`Self::db`] draws from both.
    pub packed: Option<std::sync::Arc<LandmarkDb>>,
}

impl LandmarkSet {
    /// The landmarks waiting for the ground's height, on the ground `dem` gives (into
    /// the landmarks, or the standpoints at [`EYE_LEVEL_M`] above it); without a DEM, or outside it, they are left out
    /// with one warning per reason (a count and the first).
    pub fn resolve_ground(&mut self, dem: Option<&crate::terrain::Dem>) {
        let mut left = Skips::default();
        for (mut l, what) in std::mem::take(&mut self.needs_ground) {
            let ground = dem.map(|d| d.height_m(l.position.lat_deg(), l.position.lon_deg()));
            match ground {
                // Dead Sea shore to above Everest, as for heights given: else a typo.
                Some(Some(g)) if !(-1000.0..=10_000.0).contains(&(l.position.height_m + g)) => {
                    left.add("a height outside [-1000, 10000] m above sea level", &what);
                }
                Some(Some(g)) => {
                    l.position.height_m += g;
                    if l.class == LandmarkClass::Standpoint {
                        // A standpoint on the ground: the eye of someone standing there.
                        l.position.height_m += EYE_LEVEL_M;
                        self.standpoints.push(l);
                    } else {
                        self.landmarks.push(l);
                    }
                }
                Some(None) => left.add("its height is above the ground, and the DEM has no ground there", &what),
                None => left.add(
                    "its height is above the ground, not the sea: give a DEM (--dem) for the ground's",
                    &what,
                ),
            }
        }
        left.reasons_into(&self.source, &mut self.warnings);
    }

    /// The default observation point: the file's first standpoint.
    #[must_use]
    pub fn default_standpoint(&self) -> Option<&Landmark> {
        self.standpoints.first()
    }

    /// Where to stand: each coordinate given, else the default standpoint's; `None` where
    /// one is missing and the set has no standpoint.
    #[must_use]
    pub fn eye(
        &self,
        lat_deg: Option<f64>,
        lon_deg: Option<f64>,
        height_m: Option<f64>,
    ) -> Option<Geodetic> {
        let at = self.default_standpoint().map(|s| s.position);
        let lat = lat_deg.or(at.map(|s| s.lat_deg()))?;
        let lon = lon_deg.or(at.map(|s| s.lon_deg()))?;
        Some(Geodetic::from_degrees(lat, lon, height_m.or(at.map(|s| s.height_m))?))
    }

    /// A landmark (or standpoint) by id, in the packed database too.
    #[must_use]
    pub fn get(&self, id: &str) -> Option<Landmark> {
        let listed = self.landmarks.iter().chain(&self.standpoints).find(|l| l.id == id);
        listed.cloned().or_else(|| {
            let db = self.packed.as_ref()?;
            db.find(id).map(|i| db.landmark(i))
        })
    }

    /// How many landmarks, the packed database's included.
    #[must_use]
    pub fn landmark_count(&self) -> usize {
        self.landmarks.len() + self.packed.as_ref().map_or(0, |db| db.len())
    }

    /// The database a frame draws from: the packed one as read (no copy) when nothing
    /// was added to it, else one built over everything.
    #[must_use]
    pub fn db(&self) -> std::sync::Arc<LandmarkDb> {
        match &self.packed {
            Some(db) if self.landmarks.is_empty() => db.clone(),
            Some(db) => std::sync::Arc::new(LandmarkDb::new(
                db.iter().chain(self.landmarks.iter().cloned()).collect(),
            )),
            None => std::sync::Arc::new(LandmarkDb::new(self.landmarks.clone())),
        }
    }

    /// The packed database's landmarks moved into [`Self::landmarks`], for what works
    /// on the list (export, calibration, evaluation).
    pub fn unpack(&mut self) {
        if let Some(db) = self.packed.take() {
            let added = std::mem::take(&mut self.landmarks);
            self.landmarks = db.iter().chain(added).collect();
        }
    }
}

/// The landmark files built into the binary (the paper's three sites), by site name.
pub const BUNDLED_SITES: [(&str, &str); 3] = [
    ("hrl-254", include_str!("../../../../landmarks/hrl-254.geojson")),
    ("malibu-bluffs", include_str!("../../../../landmarks/malibu-bluffs.geojson")),
    ("webster-field", include_str!("../../../../landmarks/webster-field.geojson")),
];

/// A bundled site by name (`hrl-254`, `malibu-bluffs`, `webster-field`).
#[must_use]
pub fn bundled_site(name: &str) -> Option<Result<LandmarkSet, LandmarkError>> {
    BUNDLED_SITES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(n, text)| parse_geojson(text, &format!("landmarks/{n}.geojson (bundled)")))
}

/// The site commands use when given no landmark file: the HRL Bldg. 254 patio (the
/// paper's Figures 1 and 12).
pub const DEFAULT_SITE: &str = "hrl-254";

/// The landmarks of `path` (any format [`load_landmarks`] reads), or without one the
/// bundled [`DEFAULT_SITE`].
pub fn load_or_default(path: Option<&std::path::Path>) -> Result<LandmarkSet, LandmarkError> {
    load_or_default_with(path, &ImportOptions::default())
}

/// [`load_or_default`] with `options` (a DEM for heights above the ground).
pub fn load_or_default_with(
    path: Option<&std::path::Path>,
    options: &ImportOptions,
) -> Result<LandmarkSet, LandmarkError> {
    match path {
        Some(p) => load_landmarks(p, options),
        None => bundled_site(DEFAULT_SITE).unwrap_or_else(|| {
            Err(LandmarkError::NotFeatureCollection {
                path: DEFAULT_SITE.to_owned(),
                reason: "is not bundled".to_owned(),
            })
        }),
    }
}

impl LandmarkSet {
    /// Add the places of a gazetteer CSV; the rows left out, each with its reason.
    pub fn add_gazetteer(&mut self, path: &std::path::Path) -> Result<Skipped, GazetteerError> {
        let (places, skipped) = load_gazetteer_csv(path)?;
        self.landmarks.extend(places.landmarks);
        Ok(Skipped(skipped))
    }
}

/// The rows an import left out; shown as the first ten, one a line, and a count of the rest.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Skipped(pub Vec<SkippedRow>);

impl std::fmt::Display for Skipped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.iter().take(10).try_for_each(|row| writeln!(f, "skipped {row}"))?;
        match self.0.len() {
            ..=10 => Ok(()),
            n => writeln!(f, "... and {} more rows skipped", n - 10),
        }
    }
}

/// What an import takes besides the file (issue 17): the language of names, an area, a
/// standpoint to add, a DEM for heights above the ground.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// `name:xx` before `name` (OpenStreetMap).
    pub lang: Option<String>,
    /// Keep only what lies in south, west, north, east (degrees).
    pub bbox: Option<[f64; 4]>,
    /// Add an observation point: latitude, longitude (degrees), height above sea level (m).
    pub standpoint: Option<[f64; 3]>,
    /// The ground's height for what stands on it ([`LandmarkSet::needs_ground`]).
    pub dem: Option<std::sync::Arc<crate::terrain::Dem>>,
}

/// `N` comma-separated finite numbers, each in its range (`what` says what was expected).
fn numbers<const N: usize>(
    s: &str,
    ranges: [(f64, f64); N],
    what: &str,
) -> Result<[f64; N], String> {
    let bad = || format!("{s:?}: expected {what}");
    let parts: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let values: [f64; N] = parts.try_into().map_err(|_| bad())?;
    let ok = values.iter().zip(ranges).all(|(v, (lo, hi))| v.is_finite() && (lo..=hi).contains(v));
    if ok { Ok(values) } else { Err(bad()) }
}

/// `--bbox S,W,N,E` (degrees; south not above north, west not east of east).
pub fn parse_bbox(s: &str) -> Result<[f64; 4], String> {
    let lat = (-90.0, 90.0);
    let lon = (-180.0, 180.0);
    let b = numbers(s, [lat, lon, lat, lon], "S,W,N,E in degrees")?;
    if b[0] <= b[2] && b[1] <= b[3] {
        Ok(b)
    } else {
        Err(format!("{s:?}: south must not exceed north, nor west east"))
    }
}

/// `--standpoint LAT,LON,HEIGHT` (degrees, metres above sea level).
pub fn parse_standpoint(s: &str) -> Result<[f64; 3], String> {
    let ranges = [(-90.0, 90.0), (-180.0, 180.0), (-1000.0, 10_000.0)];
    numbers(s, ranges, "LAT,LON,HEIGHT (degrees, metres above sea level)")
}

/// The formats a landmark file may come in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LandmarkFormat {
    /// Ours (DESIGN.md): a FeatureCollection of Points.
    GeoJson,
    /// An Overpass API (overpass turbo) JSON export of OpenStreetMap.
    Overpass,
    /// GPX waypoints.
    Gpx,
    /// KML Placemarks.
    Kml,
}

/// Which format `text` is in, by its content.
#[must_use]
pub fn sniff_format(text: &str) -> Option<LandmarkFormat> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if t.starts_with('{') {
        // Only whether the top level has an `elements` array: scanned, no tree built
        // (the parser that follows builds its own).
        #[derive(serde::Deserialize)]
        struct Probe {
            elements: Option<Vec<serde::de::IgnoredAny>>,
        }
        let overpass = serde_json::from_str::<Probe>(t).is_ok_and(|p| p.elements.is_some());
        return Some(if overpass { LandmarkFormat::Overpass } else { LandmarkFormat::GeoJson });
    }
    if t.starts_with('<') {
        // The first 4 KiB, cut at a character's boundary.
        let mut n = t.len().min(4096);
        while !t.is_char_boundary(n) {
            n -= 1;
        }
        let head = &t[..n];
        if head.contains("<gpx") {
            return Some(LandmarkFormat::Gpx);
        }
        if head.contains("<kml") {
            return Some(LandmarkFormat::Kml);
        }
    }
    None
}

/// A landmark file in any format Sightline reads — ours, Overpass JSON, GPX, KML — told
/// by its content, with `options` applied. What could not be used is in the set's
/// warnings; a file that cannot be read at all is an error naming it (and the line).
pub fn load_landmarks(
    path: &std::path::Path,
    options: &ImportOptions,
) -> Result<LandmarkSet, LandmarkError> {
    let shown = path.display().to_string();
    let io = |source| LandmarkError::Io { path: shown.clone(), source };
    // An .osm.pbf extract (streamed, never read whole): a 4-byte big-endian header
    // length, then "OSMHeader".
    let mut head = [0u8; 32];
    let n =
        std::io::Read::read(&mut std::fs::File::open(path).map_err(io)?, &mut head).map_err(io)?;
    if is_packed(&head[..n]) {
        let (db, mut set) = read_packed(path)?;
        set.packed = Some(std::sync::Arc::new(db));
        if options.bbox.is_some() {
            set.unpack();
        }
        options.apply(&mut set);
        return Ok(set);
    }
    let pbf = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("pbf"));
    if pbf || head[..n].windows(9).any(|w| w == b"OSMHeader") {
        let mut set = read_pbf(path, options)?;
        set.resolve_ground(options.dem.as_deref());
        options.apply(&mut set);
        return Ok(set);
    }
    let bytes = std::fs::read(path).map_err(io)?;
    let text = String::from_utf8(bytes).map_err(|e| LandmarkError::Unrecognized {
        path: shown.clone(),
        reason: format!("not UTF-8 text ({e})"),
    })?;
    let mut set = match sniff_format(&text) {
        Some(LandmarkFormat::GeoJson) => parse_geojson(&text, &shown)?,
        Some(LandmarkFormat::Overpass) => parse_overpass(&text, &shown, options)?,
        Some(LandmarkFormat::Gpx) => parse_gpx(&text, &shown)?,
        Some(LandmarkFormat::Kml) => parse_kml(&text, &shown)?,
        None => {
            return Err(LandmarkError::Unrecognized {
                path: shown,
                reason: "not GeoJSON, Overpass JSON, GPX or KML".to_owned(),
            });
        }
    };
    set.resolve_ground(options.dem.as_deref());
    options.apply(&mut set);
    Ok(set)
}

impl ImportOptions {
    /// The area and the standpoint, applied to a loaded set.
    pub fn apply(&self, set: &mut LandmarkSet) {
        if let Some([s, w, n, e]) = self.bbox {
            let inside = |l: &Landmark| {
                let (lat, lon) = (l.position.lat_deg(), l.position.lon_deg());
                (s..=n).contains(&lat) && (w..=e).contains(&lon)
            };
            let before = set.landmarks.len();
            set.landmarks.retain(inside);
            let out = before - set.landmarks.len();
            if out > 0 {
                set.warnings.push(format!(
                    "{}: {out} landmark{} outside the bounding box {s},{w},{n},{e} left out",
                    set.source,
                    if out == 1 { "" } else { "s" }
                ));
            }
        }
        if let Some([lat, lon, h]) = self.standpoint {
            let position = Geodetic::from_degrees(lat, lon, h);
            let mut standpoint = Landmark::imported(
                "standpoint".to_owned(),
                "Standpoint".to_owned(),
                LandmarkClass::Standpoint,
                position,
            );
            standpoint.description = Some("given with --standpoint".to_owned());
            set.standpoints.insert(0, standpoint);
        }
    }
}

/// What an import left out, by reason: a count and the first one.
#[derive(Debug, Default)]
pub(crate) struct Skips {
    reasons: Vec<(String, usize, String)>,
    classes: std::collections::BTreeMap<String, usize>,
    ground: Vec<(Landmark, String)>,
}

impl Skips {
    pub(crate) fn add(&mut self, reason: &str, what: &str) {
        match self.reasons.iter_mut().find(|r| r.0 == reason) {
            Some(r) => r.1 += 1,
            None => self.reasons.push((reason.to_owned(), 1, what.to_owned())),
        }
    }

    pub(crate) fn note_class(&mut self, class: &str) {
        *self.classes.entry(class.to_owned()).or_default() += 1;
    }

    /// One warning per reason: `SOURCE: N features left out: REASON (the first: …)`.
    fn reasons_into(&self, source: &str, warnings: &mut Vec<String>) {
        for (reason, count, first) in &self.reasons {
            let s = if *count == 1 { "" } else { "s" };
            warnings.push(format!(
                "{source}: {count} feature{s} left out: {reason} (the first: {first})"
            ));
        }
    }

    /// A landmark whose `height_m` is above the ground: kept for the DEM's ground.
    pub(crate) fn on_ground(&mut self, landmark: Landmark, what: &str) {
        self.ground.push((landmark, what.to_owned()));
    }
}

/// An import's landmarks into `set`: ids made unique, standpoints apart, and one warning
/// per reason something was left out (with the first such) and per unknown class.
pub(crate) fn finish_import(
    mut set: LandmarkSet,
    landmarks: Vec<Landmark>,
    skips: Skips,
) -> LandmarkSet {
    let mut seen = std::collections::HashSet::new();
    let mut unique = |l: &mut Landmark| {
        if !seen.insert(l.id.clone()) {
            let base = l.id.clone();
            let mut n = 2;
            while !seen.insert(format!("{base}-{n}")) {
                n += 1;
            }
            l.id = format!("{base}-{n}");
        }
    };
    for mut l in landmarks {
        unique(&mut l);
        if l.class == LandmarkClass::Standpoint {
            set.standpoints.push(l);
        } else {
            set.landmarks.push(l);
        }
    }
    skips.reasons_into(&set.source, &mut set.warnings);
    for (mut l, what) in skips.ground {
        unique(&mut l);
        set.needs_ground.push((l, what));
    }
    for (class, count) in skips.classes {
        set.warnings.push(format!(
            "{}: class {class:?} ({count} feature{}) is not one of {}: drawn in the generic landmark style",
            set.source,
            if count == 1 { "" } else { "s" },
            LandmarkClass::ALL.map(LandmarkClass::name).join(", ")
        ));
    }
    set
}
