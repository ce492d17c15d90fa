//! One frame, from a view and a landmark database to a draw list: cull (spatial index),
//! project (camera model, refraction included), lay out (at most N labels), then the
//! label boxes, leader lines and HUD as quads. The window and headless frames share it.
//! With a terrain horizon ([`OverlayBuilder::horizon`]), landmarks the terrain hides are
//! left unlabelled or dimmed ([`Occluded`]) and the skyline is drawn as a thin line.

use std::sync::Arc;

use glam::{DMat3, DVec3, Mat3, Vec2};

use crate::scene::{Background, BackgroundKind, Quad, Rgba, Scene};
use crate::text::{Face, GlyphQuad, Text};
use sightline_core::attitude::EulerZyx;
use sightline_core::camera::View;
use sightline_core::geo::{self, STANDARD_REFRACTION_K};
use sightline_core::landmarks::{Landmark, LandmarkClass, LandmarkDb, ViewQuery};
use sightline_core::layout::{Candidate, LabelLayout, LayoutParams, Placed, Rect};
use sightline_core::terrain::Horizon;

/// What becomes of a landmark the terrain hides (issue 17).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Occluded {
    /// Not labelled (`"shown": false` in the labels JSON).
    #[default]
    Hide,
    /// Labelled, dimmed and marked "hidden", its priority less
    /// [`OCCLUDED_PRIORITY_PENALTY`] in the competition for places (so a visible
    /// landmark of like priority wins; a much more important hidden one still may not
    /// give way to a minor visible one).
    Dim,
}

sightline_core::choices!(Occluded {
    Hide => "hide",
    Dim => "dim"
});

/// How much priority a dimmed, occluded landmark gives up in the layout (of 0..=10).
pub const OCCLUDED_PRIORITY_PENALTY: u8 = 5;
/// A dimmed label's opacity, of its normal.
const DIM_ALPHA: f32 = 0.55;

/// Look and limits of a frame; every field has its unit and default.
#[derive(Clone, Debug, PartialEq)]
pub struct OverlayStyle {
    /// What lies behind the labels (sky).
    pub background: BackgroundKind,
    /// Label name size, pixels (16).
    pub name_px: f32,
    /// Label distance line size, pixels (12).
    pub detail_px: f32,
    /// Padding inside a label box, pixels (5).
    pub padding_px: f32,
    /// Landmarks nearer than this are not labelled, metres (0).
    pub min_range_m: f64,
    /// Landmarks farther than this are not labelled, metres (100 km).
    pub max_range_m: f64,
    /// Atmospheric refraction coefficient (0.13, standard).
    pub refraction_k: f64,
    /// Draw the heading tape and status line (true).
    pub hud: bool,
    /// Layout tunables.
    pub layout: LayoutParams,
    /// Margins that labels keep clear of (a panel over the view), pixels: left, top,
    /// right, bottom (all 0).
    pub label_inset_px: [f32; 4],
    /// Landmarks the terrain hides: not labelled, or dimmed (hide).
    pub occluded: Occluded,
    /// Draw the terrain's skyline where there is a horizon (true).
    pub skyline: bool,
    /// Draw each anchor's registration bound as a ring of that angular radius, where
    /// the frame has one (true).
    pub bound_rings: bool,
}

impl Default for OverlayStyle {
    fn default() -> Self {
        Self {
            background: BackgroundKind::Sky,
            name_px: 16.0,
            detail_px: 12.0,
            padding_px: 5.0,
            min_range_m: 0.0,
            max_range_m: 100_000.0,
            refraction_k: STANDARD_REFRACTION_K,
            hud: true,
            layout: LayoutParams::default(),
            label_inset_px: [0.0; 4],
            bound_rings: true,
            occluded: Occluded::Hide,
            skyline: true,
        }
    }
}

/// A landmark in view this frame, and its label if shown (the `labels-out` record).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LabelRecord {
    /// The landmark's id.
    pub id: String,
    /// Its name.
    pub name: String,
    /// Exact projection of its apparent line of sight, pixels.
    pub anchor_px: [f64; 2],
    /// Where its label is drawn, `[u0, v0, u1, v1]`; `None` when not shown.
    pub box_px: Option<[f32; 4]>,
    /// True bearing, degrees clockwise from north.
    pub bearing_deg: f64,
    /// Apparent elevation (refraction included), degrees.
    pub elevation_deg: f64,
    /// Slant range, metres.
    pub range_m: f64,
    /// Whether a label was drawn.
    pub shown: bool,
    /// Whether the terrain hides it (false without a DEM, and until the viewer's first
    /// horizon is built).
    pub occluded: bool,
    /// Where a shared landmark came from (`cot:<uid>`); absent for the landmark file's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
    /// A shared landmark's freshness: 1 until its stale time, then falling to 0.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fade: Option<f32>,
    /// The tracker's 95 % bound on its registration error at its range, degrees (the
    /// viewer's; absent where no tracker drew the frame).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bound_deg: Option<f64>,
}

/// A landmark someone else shares (a TAK peer's point): the landmark, its freshness (1
/// fresh, falling to 0 once stale) and its slot, a number below 2³¹ that stays the same
/// from its first event to its last (the layout remembers its label by it).
#[derive(Clone, Debug, PartialEq)]
pub struct SharedLabel {
    /// The landmark (ids `cot:<uid>`).
    pub landmark: Landmark,
    /// 1 while fresh, falling to 0 once stale.
    pub fade: f32,
    /// Its slot.
    pub slot: u32,
}

/// What the team shares, as a small database beside the landmark file's, with each
/// landmark's freshness (1 fresh, falling to 0 once stale) and its book slot (its layout
/// key, the same across rebuilds), by its index there.
#[derive(Clone, Debug, Default)]
pub struct SharedLandmarks {
    /// The landmarks (ids `cot:<uid>`).
    pub db: Arc<LandmarkDb>,
    /// Freshness by index in `db`.
    pub fade: Vec<f32>,
    /// Book slot by index in `db`.
    slot: Vec<u32>,
    /// Index in `db` by book slot.
    index_of: std::collections::HashMap<u32, u32>,
}

impl SharedLandmarks {
    /// The database of `shared`, with their freshness.
    #[must_use]
    pub fn new(shared: Vec<SharedLabel>) -> Self {
        let by_id: std::collections::HashMap<String, (f32, u32)> = shared
            .iter()
            .map(|s| (s.landmark.id.clone(), (s.fade, s.slot & !SHARED_KEY)))
            .collect();
        let db = LandmarkDb::new(shared.into_iter().map(|s| s.landmark).collect());
        let of = |i: u32| by_id.get(db.id(i)).copied().unwrap_or((1.0, i));
        let fade = (0..db.len() as u32).map(|i| of(i).0).collect();
        let slot: Vec<u32> = (0..db.len() as u32).map(|i| of(i).1).collect();
        let index_of = slot.iter().enumerate().map(|(i, &s)| (s, i as u32)).collect();
        Self { db: Arc::new(db), fade, slot, index_of }
    }
}

/// Keys of shared landmarks have this bit set (the database's own are below 2³¹).
const SHARED_KEY: u32 = 1 << 31;

/// The two databases a frame draws from, by layout key.
#[derive(Clone, Copy)]
struct Sources<'a> {
    main: &'a LandmarkDb,
    shared: Option<&'a SharedLandmarks>,
}

impl<'a> Sources<'a> {
    /// The database a key's landmark is in, and its index there. (A shared key comes
    /// only from this frame's query of this database, so its slot is always there.)
    fn at(self, key: u32) -> (&'a LandmarkDb, u32) {
        match self.shared {
            Some(s) if key & SHARED_KEY != 0 => {
                (&s.db, s.index_of.get(&(key & !SHARED_KEY)).copied().unwrap_or(0))
            }
            _ => (self.main, key),
        }
    }

    /// A key's freshness (1 for the database's own).
    fn fade(self, key: u32) -> f32 {
        match self.shared {
            Some(s) if key & SHARED_KEY != 0 => {
                let i = s.index_of.get(&(key & !SHARED_KEY)).copied().unwrap_or(0);
                s.fade.get(i as usize).copied().unwrap_or(1.0)
            }
            _ => 1.0,
        }
    }
}

/// What the HUD says besides the heading.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HudText {
    /// The tracking mode, e.g. "STABILIZED".
    pub mode: String,
    /// Anything else for the status line (site, sources).
    pub status: String,
}

/// Builds frames; keeps the layout's memory, the text atlas and scratch buffers between
/// them so that a frame allocates nothing once warm.
#[derive(Debug)]
pub struct OverlayBuilder {
    /// Look and limits.
    pub style: OverlayStyle,
    /// Fonts and glyph atlas (the renderers read it).
    pub text: Text,
    /// What the terrain hides from (about) here, if a DEM was given: built off the frame
    /// loop ([`sightline_core::terrain::HorizonWorker`]) and set by the caller.
    pub horizon: Option<Arc<Horizon>>,
    /// What the team shares (CoT points and members), drawn beside the database's.
    pub shared: Option<SharedLandmarks>,
    /// The tracker's registration bound for this frame, set by the caller (none: a
    /// static pose).
    pub bound: Option<sightline_core::bound::Bound>,
    layout: LabelLayout,
    selected: Vec<u32>,
    candidates: Vec<Candidate>,
    /// Landmarks in view: index, anchor, range, hidden by the terrain.
    anchors: Vec<(u32, glam::DVec2, f64, bool)>,
    placed: Vec<Placed>,
    /// The skyline's segments this frame.
    segments: Vec<(Vec2, Vec2)>,
    /// Per placed label: its range, whether it is dimmed as hidden, its opacity.
    placed_info: Vec<(f64, bool, f32)>,
    glyphs: Vec<GlyphQuad>,
    scratch: String,
}

fn class_color(class: LandmarkClass) -> Rgba {
    match class {
        LandmarkClass::Building => [0.30, 0.62, 1.00, 1.0],
        LandmarkClass::Tower | LandmarkClass::Airfield => [1.00, 0.62, 0.20, 1.0],
        LandmarkClass::Chapel => [0.78, 0.52, 1.00, 1.0],
        LandmarkClass::Peak => [0.45, 0.85, 0.35, 1.0],
        LandmarkClass::Lighthouse => [1.00, 0.36, 0.36, 1.0],
        LandmarkClass::Pier | LandmarkClass::Water => [0.30, 0.88, 0.90, 1.0],
        LandmarkClass::Windsock => [1.00, 0.90, 0.25, 1.0],
        LandmarkClass::Place | LandmarkClass::Standpoint => [0.80, 0.80, 0.80, 1.0],
        LandmarkClass::Landmark => [0.35, 0.90, 0.70, 1.0],
        // People and vehicles: a colour apart from every kind of place.
        LandmarkClass::Member => [0.98, 0.55, 0.85, 1.0],
    }
}

/// Height of the HUD's heading tape and readout, pixels.
const HUD_TOP_PX: f32 = 62.0;
/// Height of the HUD's status line, pixels.
const HUD_BOTTOM_PX: f32 = 24.0;

const WHITE: Rgba = [1.0, 1.0, 1.0, 1.0];
const INK_SHADOW: Rgba = [0.0, 0.0, 0.0, 0.85];
const PANEL: Rgba = [0.04, 0.05, 0.07, 0.72];

/// "850 m", "4.2 km", "37 km".
#[must_use]
pub fn format_range(range_m: f64) -> String {
    let mut out = String::new();
    push_range(&mut out, range_m);
    out
}

/// [`format_range`] into an existing buffer (no allocation once it has grown).
fn push_range(out: &mut String, range_m: f64) {
    use std::fmt::Write as _;
    let _ = if range_m < 1000.0 {
        write!(out, "{range_m:.0} m")
    } else if range_m < 10_000.0 {
        write!(out, "{:.1} km", range_m / 1000.0)
    } else {
        write!(out, "{:.0} km", range_m / 1000.0)
    };
}

impl OverlayBuilder {
    /// A builder with this style.
    #[must_use]
    pub fn new(style: OverlayStyle) -> Self {
        Self {
            layout: LabelLayout::new(style.layout),
            style,
            text: Text::new(),
            horizon: None,
            shared: None,
            bound: None,
            selected: Vec::new(),
            candidates: Vec::new(),
            anchors: Vec::new(),
            placed: Vec::new(),
            segments: Vec::new(),
            placed_info: Vec::new(),
            glyphs: Vec::new(),
            scratch: String::new(),
        }
    }

    /// The size of a landmark's label box, pixels.
    fn label_size(text: &Text, style: &OverlayStyle, name: &str, range_m: f64) -> Vec2 {
        let name_w = text.width(Face::Bold, style.name_px, name);
        let detail_w = text.width(Face::Regular, style.detail_px, &format_range(range_m));
        Vec2::new(
            (name_w.max(detail_w) + 2.0 * style.padding_px).ceil(),
            (style.name_px + style.detail_px + 2.0 * style.padding_px + 2.0).ceil(),
        )
    }

    /// Build one frame of `view` over `db` into `scene` (replaced) and, if asked, the
    /// records of every landmark in view into `labels` (cleared).
    pub fn build(
        &mut self,
        view: &View,
        db: &LandmarkDb,
        hud: &HudText,
        dt_s: f32,
        scene: &mut Scene,
        labels: Option<&mut Vec<LabelRecord>>,
    ) {
        self.text.begin_frame();
        self.layout.params = self.style.layout;
        self.cull_and_project(view, db);
        let style = &self.style;
        let camera = view.camera;
        let (w, h) = (camera.width_px as f32, camera.height_px as f32);
        let src = Sources { main: db, shared: self.shared.as_ref() };
        // Lay out.
        let text = &self.text;
        // Boxes keep off the HUD: the heading tape and readout on top, the status line below.
        let [left, top, right, bottom] = style.label_inset_px.map(|x| x.max(0.0));
        let area = if style.hud {
            Rect {
                min: Vec2::new(left, HUD_TOP_PX + top),
                max: Vec2::new(w - right, h - HUD_BOTTOM_PX - bottom),
            }
        } else {
            Rect { min: Vec2::new(left, top), max: Vec2::new(w - right, h - bottom) }
        };
        self.layout.update(
            &self.candidates,
            area,
            dt_s,
            |key| {
                let (db, i) = src.at(key);
                let range = db.position_ecef(i).distance(view.frame.origin_ecef.0);
                Self::label_size(text, style, db.name(i), range)
            },
            &mut self.placed,
        );
        if let Some(labels) = labels {
            self.label_records(view, db, labels);
        }

        // Draw list.
        scene.width_px = camera.width_px;
        scene.height_px = camera.height_px;
        scene.background = Background {
            kind: style.background,
            ned_from_camera: Mat3::from_quat(view.ned_from_sensor.as_quat()),
            focal_px: camera.focal_px() as f32,
            horizon_dip_rad: geo::horizon_dip_rad(view.frame.origin.height_m, style.refraction_k)
                as f32,
        };
        scene.quads.clear();
        if let (true, Some(h)) = (style.skyline, &self.horizon) {
            skyline(view, h, &mut self.segments, &mut scene.quads);
        }
        let hud_shown = style.hud;
        self.draw_labels(view, db, scene);
        if hud_shown {
            self.hud(view, hud, scene);
        }
    }

    /// Which landmarks are in view, where their anchors are and how they rank
    /// (`candidates`, `anchors`).
    fn cull_and_project(&mut self, view: &View, db: &LandmarkDb) {
        let style = &self.style;
        let camera = view.camera;
        let w = camera.width_px as f32;
        let src = Sources { main: db, shared: self.shared.as_ref() };
        // Cull: the index's frustum query, widened by 2° so refraction and rounding never
        // drop a landmark on the image edge; the exact test is the projection below.
        self.selected.clear();
        let q = ViewQuery::new(view, style.min_range_m, style.max_range_m, 2f64.to_radians());
        db.query(&q, &mut self.selected);
        if let Some(shared) = &self.shared {
            let first = self.selected.len();
            shared.db.query(&q, &mut self.selected);
            // Keyed by book slot: a shared label keeps its place as the database is rebuilt.
            for k in &mut self.selected[first..] {
                *k = SHARED_KEY | shared.slot[*k as usize];
            }
        }
        // Project: per landmark one matrix product from ECEF into the camera frame, and
        // refraction as a rotation by k·θ/2 toward the zenith in the vertical plane.
        let sensor_from_ned = DMat3::from_quat(view.ned_from_sensor.inverse());
        let sensor_from_ecef = sensor_from_ned * view.frame.ned_from_ecef;
        let up_in_sensor = sensor_from_ned * DVec3::NEG_Z;
        let eye_up = view.frame.origin.up_in_ecef();
        let eye = view.frame.origin_ecef.0;
        let horizon_m = geo::horizon_distance_m(view.frame.origin.height_m, style.refraction_k);
        let projector = camera.projector();
        self.candidates.clear();
        self.anchors.clear();
        for &key in &self.selected {
            let (db, i) = src.at(key);
            let v = sensor_from_ecef * (db.position_ecef(i) - eye);
            let range_m = v.length();
            if range_m < style.min_range_m || range_m > style.max_range_m || range_m == 0.0 {
                continue;
            }
            // Hidden by the earth: farther than the eye's and the landmark's horizon
            // distances together (the bulge of the sea between them, refraction included).
            let target_h = db.position(i).height_m;
            if range_m > horizon_m + geo::horizon_distance_m(target_h, style.refraction_k) {
                continue;
            }
            let dir = v / range_m;
            let up = db.up_ecef(i);
            let (sin_d, cos_d) = geo::refraction_lift_sin_cos(
                eye_up.cross(up).length(),
                eye_up.dot(up),
                style.refraction_k,
            );
            let zenithward = (up_in_sensor - up_in_sensor.dot(dir) * dir).normalize_or_zero();
            let apparent = dir * cos_d + zenithward * sin_d;
            let Some(anchor) = projector.project(apparent) else {
                continue;
            };
            if !camera.contains(anchor) {
                continue;
            }
            // Under a panel: not labelled (its leader would point at nothing visible).
            let [inset_left, _, inset_right, _] = style.label_inset_px;
            if (anchor.x as f32) < inset_left || (anchor.x as f32) > w - inset_right {
                continue;
            }
            let occluded = self
                .horizon
                .as_ref()
                .is_some_and(|h| h.hides(db.position_ecef(i), db.up_ecef(i)).is_some());
            self.anchors.push((key, anchor, range_m, occluded));
            let priority = match (occluded, style.occluded) {
                (false, _) => db.priority(i),
                (true, Occluded::Dim) => db.priority(i).saturating_sub(OCCLUDED_PRIORITY_PENALTY),
                (true, Occluded::Hide) => continue,
            };
            self.candidates.push(Candidate {
                key,
                anchor_px: anchor.as_vec2(),
                priority,
                range_m: range_m as f32,
            });
        }
    }

    /// What each anchor in view became: its label's box, or none (`--labels-out`).
    fn label_records(&self, view: &View, db: &LandmarkDb, labels: &mut Vec<LabelRecord>) {
        let style = &self.style;
        let src = Sources { main: db, shared: self.shared.as_ref() };
        labels.clear();
        for &(key, anchor, _, occluded) in &self.anchors {
            let (db, i) = src.at(key);
            let obs = view.frame.observe(&db.position(i), style.refraction_k);
            let placed = self.placed.iter().find(|p| p.key == key);
            let shared = key & SHARED_KEY != 0;
            labels.push(LabelRecord {
                id: db.id(i).to_owned(),
                name: db.name(i).to_owned(),
                anchor_px: anchor.to_array(),
                box_px: placed
                    .map(|p| [p.box_px.min.x, p.box_px.min.y, p.box_px.max.x, p.box_px.max.y]),
                bearing_deg: obs.bearing_rad.to_degrees(),
                elevation_deg: obs.elevation_rad.to_degrees(),
                range_m: obs.range_m,
                shown: placed.is_some(),
                occluded,
                source: shared.then(|| db.id(i).to_owned()),
                fade: shared.then(|| src.fade(key)),
                bound_deg: self.bound.map(|b| b.at(obs.range_m, None).0),
            });
        }
    }

    /// The labels' quads: leaders, bound rings, anchor marks, boxes, then all text.
    fn draw_labels(&mut self, view: &View, db: &LandmarkDb, scene: &mut Scene) {
        let style = &self.style;
        let camera = view.camera;
        let w = camera.width_px as f32;
        let src = Sources { main: db, shared: self.shared.as_ref() };
        // Leaders and anchor marks first, so boxes cover their ends.
        // In layers, so the renderer draws each kind in one run: leaders, then anchor
        // marks and label boxes, then all text. Label boxes never overlap, so drawing
        // every box before any text paints the same picture as box-then-text per label.
        // Each placed label's range and whether it is dimmed, looked up once.
        self.placed_info.clear();
        let dim_hidden = style.occluded == Occluded::Dim;
        self.placed_info.extend(self.placed.iter().map(|p| {
            let (range, hidden) =
                self.anchors.iter().find(|a| a.0 == p.key).map_or((0.0, false), |a| (a.2, a.3));
            let hidden = hidden && dim_hidden;
            // A stale shared point fades to a quarter, then is gone.
            let fade = 0.25 + 0.75 * src.fade(p.key);
            (range, hidden, if hidden { DIM_ALPHA * fade } else { fade })
        }));
        let tint = |c: Rgba, alpha: f32| [c[0], c[1], c[2], c[3] * alpha];
        let class = |key: u32| {
            let (db, i) = src.at(key);
            class_color(db.class(i))
        };
        for (p, &(_, _, alpha)) in self.placed.iter().zip(&self.placed_info) {
            if p.leader {
                let color = tint(class(p.key), alpha);
                let end = p.box_px.nearest_point(p.anchor_px);
                let a = p.anchor_px;
                scene.quads.push(Quad::line(a, end, 3.0, tint(INK_SHADOW, alpha)).following(a));
                scene.quads.push(Quad::line(a, end, 1.5, color).following(a));
            }
        }
        // Each anchor's bound, a ring of its angular radius (at least the anchor mark's;
        // none wider than a quarter of the image, which says nothing a label can use:
        // the HUD says why instead).
        if let (true, Some(b)) = (style.bound_rings, &self.bound) {
            let focal = camera.focal_px();
            for (p, &(range, _, alpha)) in self.placed.iter().zip(&self.placed_info) {
                let deg = b.at(range, None).0;
                let r = (deg.to_radians().min(1.5).tan() * focal) as f32;
                if !(r.is_finite() && r <= 0.25 * w) {
                    continue;
                }
                let r = r.max(5.0);
                let color = tint(class(p.key), 0.8 * alpha);
                let (a, rv) = (p.anchor_px, Vec2::splat(r));
                let shadow = tint(INK_SHADOW, 0.5 * alpha);
                scene
                    .quads
                    .push(Quad::rounded_box(a - rv, a + rv, r, [0.0; 4], 2.5, shadow).following(a));
                scene
                    .quads
                    .push(Quad::rounded_box(a - rv, a + rv, r, [0.0; 4], 1.0, color).following(a));
            }
        }
        for (p, &(_, _, alpha)) in self.placed.iter().zip(&self.placed_info) {
            let color = tint(class(p.key), alpha);
            let r = Vec2::splat(4.0);
            let shadow = tint(INK_SHADOW, alpha);
            scene.quads.push(
                Quad::rounded_box(p.anchor_px - r, p.anchor_px + r, 4.0, color, 1.5, shadow)
                    .following(p.anchor_px),
            );
        }
        for (p, &(_, _, alpha)) in self.placed.iter().zip(&self.placed_info) {
            let color = tint(class(p.key), alpha);
            let label =
                Quad::rounded_box(p.box_px.min, p.box_px.max, 4.0, tint(PANEL, alpha), 1.5, color);
            scene.quads.push(label.following(p.anchor_px));
        }
        let (ascent, _) = self.text.line_metrics(Face::Bold, style.name_px);
        for (p, &(range, hidden, alpha)) in self.placed.iter().zip(&self.placed_info) {
            let color = tint(class(p.key), alpha);
            let name = {
                let (db, i) = src.at(p.key);
                db.name(i)
            };
            let pen = p.box_px.min + Vec2::new(style.padding_px, style.padding_px + ascent);
            self.glyphs.clear();
            self.text.layout(Face::Bold, style.name_px, name, pen, &mut self.glyphs);
            let name_glyphs = self.glyphs.len();
            self.scratch.clear();
            push_range(&mut self.scratch, range);
            if hidden {
                self.scratch.push_str(" · hidden");
            }
            let pen2 = pen + Vec2::new(0.0, style.detail_px + 4.0);
            self.text.layout(Face::Regular, style.detail_px, &self.scratch, pen2, &mut self.glyphs);
            for (k, g) in self.glyphs.iter().enumerate() {
                let ink = if k < name_glyphs { tint(WHITE, alpha) } else { color };
                scene.quads.push(Quad::glyph(g, ink).following(p.anchor_px));
            }
        }
    }

    /// The heading tape along the top and a status line along the bottom.
    fn hud(&mut self, view: &View, hud: &HudText, scene: &mut Scene) {
        let camera = view.camera;
        let (w, h) = (camera.width_px as f32, camera.height_px as f32);
        let euler = EulerZyx::from_quat(view.ned_from_sensor);
        let heading_deg = euler.yaw_rad.to_degrees();
        let tape_h = 30.0;
        scene.quads.push(Quad::rounded_box(
            Vec2::ZERO,
            Vec2::new(w, tape_h),
            0.0,
            PANEL,
            0.0,
            PANEL,
        ));
        let px_per_deg = w / camera.hfov_rad.to_degrees() as f32;
        let first = ((heading_deg - camera.hfov_rad.to_degrees() / 2.0) / 5.0).floor() as i32 * 5;
        let last = first + camera.hfov_rad.to_degrees() as i32 + 10;
        self.glyphs.clear();
        for deg in (first..=last).step_by(5) {
            // Where that bearing meets the image's horizontal centre line (pinhole, so
            // the tape agrees with the labels at any field of view).
            let off_deg = (f64::from(deg) - heading_deg + 540.0).rem_euclid(360.0) - 180.0;
            if off_deg.abs() >= 89.0 {
                continue;
            }
            let x = 0.5 * w + (camera.focal_px() * off_deg.to_radians().tan()) as f32;
            if !(0.0..=w).contains(&x) {
                continue;
            }
            let major = deg.rem_euclid(10) == 0;
            let len = if major { 9.0 } else { 5.0 };
            scene.quads.push(Quad::line(
                Vec2::new(x, tape_h - len),
                Vec2::new(x, tape_h),
                1.5,
                WHITE,
            ));
            if deg.rem_euclid(30) == 0 || px_per_deg * 10.0 > 60.0 && major {
                let d = deg.rem_euclid(360);
                self.scratch.clear();
                self.scratch.push_str(match d {
                    0 => "N",
                    90 => "E",
                    180 => "S",
                    270 => "W",
                    _ => "",
                });
                if self.scratch.is_empty() {
                    self.scratch = d.to_string();
                }
                let tw = self.text.width(Face::Regular, 12.0, &self.scratch);
                self.text.layout(
                    Face::Regular,
                    12.0,
                    &self.scratch,
                    Vec2::new(x - 0.5 * tw, 14.0),
                    &mut self.glyphs,
                );
            }
        }
        // Centre caret and readout.
        scene.quads.push(Quad::line(
            Vec2::new(0.5 * w, tape_h - 2.0),
            Vec2::new(0.5 * w, tape_h + 8.0),
            2.0,
            [1.0, 0.85, 0.2, 1.0],
        ));
        self.scratch = format!("{heading_deg:05.1}°");
        let tw = self.text.width(Face::Bold, 13.0, &self.scratch);
        let readout = Rect::from_min_size(
            Vec2::new(0.5 * w - 0.5 * tw - 6.0, tape_h + 10.0),
            Vec2::new(tw + 12.0, 20.0),
        );
        scene.quads.push(Quad::rounded_box(readout.min, readout.max, 3.0, PANEL, 0.0, PANEL));
        self.text.layout(
            Face::Bold,
            13.0,
            &self.scratch,
            Vec2::new(readout.min.x + 6.0, readout.min.y + 15.0),
            &mut self.glyphs,
        );
        // Status line, clear of a panel on the left.
        let x0 = self.style.label_inset_px[0].max(0.0);
        self.scratch = format!(
            "{}   pitch {:+.1}°  roll {:+.1}°   {}",
            hud.mode,
            euler.pitch_rad.to_degrees() + 0.0,
            euler.roll_rad.to_degrees() + 0.0,
            hud.status
        );
        let tw = self.text.width(Face::Regular, 12.0, &self.scratch);
        scene.quads.push(Quad::rounded_box(
            Vec2::new(x0, h - 22.0),
            Vec2::new(x0 + tw + 16.0, h),
            0.0,
            PANEL,
            0.0,
            PANEL,
        ));
        self.text.layout(
            Face::Regular,
            12.0,
            &self.scratch,
            Vec2::new(x0 + 8.0, h - 7.0),
            &mut self.glyphs,
        );
        for g in &self.glyphs {
            scene.quads.push(Quad::glyph(g, WHITE));
        }
    }
}

/// The skyline's ink, and its shadow.
pub const SKYLINE: Rgba = [1.0, 0.95, 0.80, 0.85];
const SKYLINE_SHADOW: Rgba = [0.0, 0.0, 0.0, 0.45];

/// The terrain's skyline across the view as thin line segments between the horizon's
/// azimuth bins (each held to its own start by the late latch, like a label).
fn skyline(
    view: &View,
    horizon: &Horizon,
    segments: &mut Vec<(Vec2, Vec2)>,
    quads: &mut Vec<Quad>,
) {
    let camera = view.camera;
    let euler = EulerZyx::from_quat(view.ned_from_sensor);
    // The bins the view can see: its heading ± half the diagonal field, widened as the
    // view pitches (looking up or down, azimuths crowd together); all when steep.
    let half_diag = (0.5 * f64::from(camera.width_px).hypot(f64::from(camera.height_px))
        / camera.focal_px())
    .atan();
    let steep = euler.pitch_rad.abs() + half_diag > 80f64.to_radians();
    let span = if steep {
        std::f64::consts::PI
    } else {
        ((half_diag + 2f64.to_radians()) / euler.pitch_rad.cos()).min(std::f64::consts::PI)
    };
    let bins = horizon.bins() as i64;
    let centre = horizon.bin(euler.yaw_rad) as i64;
    let reach = (span / (std::f64::consts::TAU / bins as f64)).ceil() as i64;
    let (w, h) = (f64::from(camera.width_px), f64::from(camera.height_px));
    let point = |k: i64| -> Option<Vec2> {
        let b = k.rem_euclid(bins) as usize;
        let (elevation, _) = horizon.skyline(b)?;
        let (sin_a, cos_a) = horizon.azimuth_rad(b).sin_cos();
        let (sin_e, cos_e) = elevation.sin_cos();
        let px = view.project_ned(DVec3::new(cos_e * cos_a, cos_e * sin_a, -sin_e))?;
        // Far outside the image a pinhole's coordinates blow up; such ends are cut.
        (px.x.abs() < 4.0 * w + 1.0 && px.y.abs() < 4.0 * h + 1.0).then(|| px.as_vec2())
    };
    let first = (centre - reach).max(centre - bins / 2);
    let last = (centre + reach).min(first + bins);
    segments.clear();
    let mut prev = point(first);
    for k in first + 1..=last {
        let next = point(k);
        if let (Some(a), Some(b)) = (prev, next) {
            let inside = |p: Vec2| p.x >= 0.0 && p.y >= 0.0 && p.x <= w as f32 && p.y <= h as f32;
            if inside(a) || inside(b) {
                segments.push((a, b));
            }
        }
        prev = next;
    }
    // Every shadow under every line, so joints stay bright.
    for &(a, b) in segments.iter() {
        quads.push(Quad::line(a, b, 3.0, SKYLINE_SHADOW).following(a));
    }
    for &(a, b) in segments.iter() {
        quads.push(Quad::line(a, b, 1.25, SKYLINE).following(a));
    }
}

impl Scene {
    /// An empty scene to build into.
    #[must_use]
    pub fn empty() -> Self {
        Self {
            width_px: 0,
            height_px: 0,
            background: Background {
                kind: BackgroundKind::Black,
                ned_from_camera: Mat3::IDENTITY,
                focal_px: 1.0,
                horizon_dip_rad: 0.0,
            },
            models: Vec::new(),
            quads: Vec::new(),
            clip: None,
        }
    }
}
