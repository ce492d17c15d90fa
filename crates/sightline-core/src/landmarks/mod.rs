//! The landmark database: what may be labelled, loaded from GeoJSON or a gazetteer, and
//! a spatial index that answers "which landmarks lie in this field of view within this
//! range" cheaply at millions of entries.
//!
//! Knows geodesy and the camera model; knows nothing of layout, pixels on a GPU or sensors.

mod gazetteer;
mod geojson_file;
mod index;

pub use gazetteer::{GazetteerError, SkippedRow, load_gazetteer_csv};
pub use geojson_file::{LandmarkError, load_geojson, parse_geojson};
pub use index::{LandmarkIndex, ViewQuery};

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
}

impl LandmarkClass {
    /// Every class, in the order of their file names.
    pub const ALL: [Self; 12] = [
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
}

impl LandmarkSet {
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

    /// A landmark (or standpoint) by id.
    #[must_use]
    pub fn get(&self, id: &str) -> Option<&Landmark> {
        self.landmarks.iter().chain(&self.standpoints).find(|l| l.id == id)
    }
}

/// Landmarks with their spatial index: what a frame draws from. Owning both keeps the
/// index in step with the landmarks it refers to.
pub struct LandmarkDb {
    landmarks: Vec<Landmark>,
    index: LandmarkIndex,
}

impl LandmarkDb {
    /// Index `landmarks`.
    #[must_use]
    pub fn new(landmarks: Vec<Landmark>) -> Self {
        let index = LandmarkIndex::new(&landmarks);
        Self { landmarks, index }
    }

    /// The landmarks, in the order given.
    #[must_use]
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    /// Their index.
    #[must_use]
    pub fn index(&self) -> &LandmarkIndex {
        &self.index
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

/// The landmarks of `path`, or without one the bundled [`DEFAULT_SITE`].
pub fn load_or_default(path: Option<&std::path::Path>) -> Result<LandmarkSet, LandmarkError> {
    match path {
        Some(p) => load_geojson(p),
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
