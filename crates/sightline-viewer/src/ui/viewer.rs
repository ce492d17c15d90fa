//! [`Viewer`]: one frame of the whole view — keys, session, composition, panel.

use super::recording::VideoRecording;
use super::{PANEL_BACKDROP, PanelInfo, PanelState, UiAction, fonts, panel_ui, plots_ui};

use egui::Color32;

use crate::display::{Composer, DisplayConfig, ViewPose};
use crate::pacing::FrameStats;
use sightline_core::camera::Camera;
use sightline_core::landmarks::LandmarkDb;
use sightline_live::{ActionError, BIAS_CAPTURE_S, Capture, Live, REST_CAPTURE_S};
use sightline_render::overlay::{HudText, LabelRecord};
use sightline_render::scene::{BackgroundKind, LateLatch, Scene};
use sightline_tracker::Mode;

/// What one frame of the viewer produced.
pub struct ViewerFrame {
    /// Our pass: background, world, labels, HUD.
    pub scene: Scene,
    /// egui's triangles, to draw over it.
    pub egui: Vec<egui::ClippedPrimitive>,
    /// egui's texture changes.
    pub textures: egui::TexturesDelta,
    /// egui's scale.
    pub pixels_per_point: f32,
    /// Wall time from the newest sample to this frame, s (the present adds to it).
    pub sample_age_s: f64,
    /// What the frame asks of its window.
    pub requests: Vec<UiAction>,
    /// egui's platform output (cursor, clipboard), for the window.
    pub platform: egui::PlatformOutput,
    /// A new picture from the handheld camera, to upload before drawing.
    pub camera_image: Option<crate::display::CameraImage>,
    /// The tracked pose the labels were laid out with, for the late latch; `None` where
    /// the frame takes none (video see-through: its labels keep the picture's pose).
    pub built_pose: Option<glam::DQuat>,
}

/// The viewer without its window: the session, the composer and the panel.
pub struct Viewer {
    /// The session.
    pub live: Live,
    /// The display configuration.
    pub display: DisplayConfig,
    /// The field of view follows the profile's `[display] hfov_deg` (no `--hfov-deg`):
    /// a live calibration that fits it takes effect at once.
    pub hfov_from_profile: bool,
    /// The panel.
    pub panel: PanelState,
    /// egui.
    pub ctx: egui::Context,
    /// Frame timing.
    pub stats: FrameStats,
    /// The handheld camera's pictures, when the display has them.
    pub camera: Option<Box<dyn crate::display::CameraFeed>>,
    /// The camera picture under the labels now, and when it arrived and shows.
    pub picture: Option<Picture>,
    /// The composed view being written as video (`--record-video`).
    pub view_record: Option<VideoRecording>,
    /// The camera's own pictures being written beside a recorded log (`--record FILE`:
    /// `FILE.camera.mkv`, its `camera-start` event in the log).
    pub camera_record: Option<VideoRecording>,
    /// Who paces frames (for the panel).
    pub pacing: String,
    /// The adapter (for the panel).
    pub adapter: String,
    composer: Composer,
    db: std::sync::Arc<LandmarkDb>,
    labels: Vec<LabelRecord>,
    site_name: String,
    /// Where egui's panels were last frame, pixels: labels keep clear of them, and our
    /// pass draws their backdrops.
    panel_rects: Vec<egui::Rect>,
    /// The team over Cursor-on-Target (`--cot`), and what of it the labels show.
    team: Option<sightline_live::team::TeamSession>,
    /// The DEM, for the ground under shared points without a height.
    dem: Option<std::sync::Arc<sightline_core::terrain::Dem>>,
    /// The registration bound of the last frame drawn.
    last_bound: Option<sightline_core::bound::Bound>,
}

/// The camera picture a frame's labels are drawn over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Picture {
    /// Which picture of the source.
    pub index: usize,
    /// Its arrival on the session clock, s (`None`: an untimed source, an image folder).
    pub arrival_s: Option<f64>,
    /// The moment it shows: its arrival less the profile's `[latency] camera_ms`.
    pub shown_s: Option<f64>,
}

impl Viewer {
    /// A viewer over a running session.
    #[must_use]
    pub fn new(
        live: Live,
        display: DisplayConfig,
        models: sightline_render::world::ModelLibrary,
        rate_hz: f64,
    ) -> Self {
        let ctx = egui::Context::default();
        ctx.set_fonts(fonts());
        ctx.set_visuals(egui::Visuals::dark());
        let panel =
            PanelState { visible: display.panel, plots: display.plots, ..PanelState::default() };
        let db = live.site.db();
        let site_name = live.site.title.clone().unwrap_or_else(|| live.site.source.clone());
        Self {
            composer: Composer::new(display.style.clone(), models, display.world),
            display,
            hfov_from_profile: false,
            panel,
            ctx,
            stats: FrameStats::new(1.0 / rate_hz),
            camera: None,
            picture: None,
            view_record: None,
            camera_record: None,
            pacing: "pacing undecided".into(),
            adapter: String::new(),
            db,
            labels: Vec::new(),
            site_name,
            panel_rects: Vec::new(),
            team: None,
            dem: None,
            last_bound: None,
            live,
        }
    }

    /// Share with `team` from now on.
    pub fn set_team(&mut self, team: sightline_cot::Team) {
        self.panel.team = Some(super::panel::TeamPanel {
            me: format!("{} ({})", team.me.callsign, team.me.uid),
            ..Default::default()
        });
        self.team = Some(sightline_live::team::TeamSession::new(team));
    }

    /// The team's links' counts, if there is a team.
    #[must_use]
    pub fn team_summary(&self) -> Option<String> {
        self.team.as_ref().map(|t| t.team.links.stats.summary())
    }

    /// The ground's height at a latitude and longitude, where the DEM has it.
    fn ground(&self) -> impl Fn(f64, f64) -> Option<f64> + use<> {
        let dem = self.dem.clone();
        move |lat: f64, lon: f64| dem.as_ref().and_then(|d| d.height_m(lat, lon))
    }

    /// Mark what the crosshair is on, for the team (see [`sightline_cot::Team::mark`]).
    fn mark(&mut self) -> String {
        let (refraction_k, ground) = (self.refraction_k(), self.ground());
        // The mark's σ: the tracker's own at the last frame (the bound's 1σ).
        let sigma = self.last_bound.map(|b| b.orientation_rad.to_degrees());
        let typed = self.panel.team.as_ref().map_or("", |p| p.mark_range_m.as_str());
        let Some(tv) = &mut self.team else {
            return "no team to mark for: start with --cot".to_owned();
        };
        tv.mark(sightline_cot::now_s(), typed, sigma, refraction_k, ground)
    }

    /// Take what the team sent, send our self SA, and show what the team shares when it
    /// changed ([`sightline_live::team::TeamSession::update`]).
    fn update_team(&mut self, pose: &crate::display::ViewPose) {
        let (hfov_deg, ground) = (self.hfov_deg(), self.ground());
        let Some(tv) = &mut self.team else { return };
        let e = sightline_core::attitude::EulerZyx::from_quat(pose.displayed);
        let lookout = sightline_cot::Lookout {
            position: pose.position,
            azimuth_deg: e.yaw_rad.to_degrees(),
            elevation_deg: e.pitch_rad.to_degrees(),
            hfov_deg,
        };
        // Without a height or a DEM: on our own ground (most shared points are near).
        let fallback = pose.position.height_m - sightline_core::landmarks::EYE_LEVEL_M;
        let Some(now) = tv.update(sightline_cot::now_s(), lookout, ground, fallback) else {
            return;
        };
        if let Some(p) = &mut self.panel.team {
            p.shared =
                format!("{} shared, {} triangulated", now.shared.len() - now.fixes, now.fixes);
            p.counts = tv.team.links.stats.summary();
        }
        let labels = now
            .shared
            .into_iter()
            .map(|s| sightline_render::overlay::SharedLabel {
                landmark: s.landmark,
                fade: s.fade,
                slot: s.slot,
            })
            .collect();
        self.composer.builder.shared =
            Some(sightline_render::overlay::SharedLandmarks::new(labels));
    }

    /// Suit egui to the adapter: on a software rasterizer every triangle costs about
    /// 2 µs to set up, and egui's feathering (anti-aliased edges) doubles the triangles
    /// of every shape, so it is turned off there.
    pub fn adapted_to(&mut self, software: bool) {
        self.ctx.tessellation_options_mut(|o| o.feathering = !software);
    }

    /// Show the handheld camera's pictures behind the labels (instead of the world).
    pub fn set_camera(&mut self, camera: Box<dyn crate::display::CameraFeed>) {
        self.composer.builder.style.background = sightline_render::scene::BackgroundKind::Camera;
        self.camera = Some(camera);
    }

    /// The camera's newest picture since the last frame, if any; what is under the
    /// labels ([`Viewer::picture`]) follows it.
    fn next_picture(&mut self) -> Option<crate::display::CameraImage> {
        use crate::display::Arrival;
        let now = self.live.session_time_at(std::time::Instant::now());
        let image = self.camera.as_mut()?.latest(now)?;
        let arrival_s = match image.arrival {
            Arrival::Wall(at) => Some(self.live.session_time_at(at)),
            Arrival::Session(t) => Some(t),
            Arrival::Untimed => None,
        };
        let latency_s = self.live.profile.latency.camera_ms / 1000.0;
        self.picture = Some(Picture {
            index: image.index,
            arrival_s,
            shown_s: arrival_s.map(|a| a - latency_s),
        });
        // Recorded with the session: the camera's own pictures beside the log, the
        // first's arrival a `camera-start` event (its exact time in its arguments: the
        // recorder writes events after the samples already written).
        if let (Some(rec), Some(a)) = (self.camera_record.as_mut(), arrival_s)
            && rec.push(&image.rgba, image.width, image.height, a, 30.0)
        {
            let name = rec.path.file_name().map(|n| n.to_string_lossy().into_owned());
            let args = format!("{} {a:.6}", name.unwrap_or_default());
            self.live.record_event(a, sightline_sensors::video::CAMERA_START_EVENT, &args);
        }
        Some(image)
    }

    /// A composed frame into the view's video, where one is recorded (`t_s`: when it
    /// was shown, any clock).
    pub fn record_frame(&mut self, rgba: &[u8], width: u32, height: u32, t_s: f64, fps: f64) {
        if let Some(rec) = self.view_record.as_mut() {
            rec.push(rgba, width, height, t_s, fps);
        }
    }

    /// End the recorded videos and say what they hold.
    pub fn finish_recordings(&mut self) {
        for rec in [self.view_record.as_mut(), self.camera_record.as_mut()].into_iter().flatten() {
            eprintln!("sightline: video {}", rec.finish());
        }
    }

    /// Hide what the terrain of `dem` hides and draw its skyline; `wait`: every frame
    /// waits for the first horizon (headless frames), else labels go unoccluded until it
    /// is built.
    pub fn set_terrain(&mut self, dem: std::sync::Arc<sightline_core::terrain::Dem>, wait: bool) {
        self.dem = Some(dem.clone());
        let style = &self.composer.builder.style;
        let params = sightline_core::terrain::HorizonParams {
            max_range_m: style.max_range_m,
            refraction_k: style.refraction_k,
            ..Default::default()
        };
        self.panel.terrain = Some(super::panel::TerrainPanel {
            dem: dem.source.clone(),
            occluded: style.occluded,
            skyline: style.skyline,
        });
        self.composer.terrain = Some(sightline_core::terrain::HorizonWorker::spawn(dem, params));
        self.composer.terrain_wait = wait;
    }

    /// Scale the world's models (1: true size).
    pub fn set_model_scale(&mut self, scale: f64) {
        self.composer.model_scale = scale;
    }

    /// The models (for uploading to the GPU).
    #[must_use]
    pub fn models(&self) -> &sightline_render::world::ModelLibrary {
        &self.composer.models
    }

    /// The refraction coefficient labels are projected with.
    #[must_use]
    pub fn refraction_k(&self) -> f64 {
        self.composer.builder.style.refraction_k
    }

    /// The label records of the last frame.
    #[must_use]
    pub fn labels(&self) -> &[LabelRecord] {
        &self.labels
    }

    fn nearest(&self, width: u32, height: u32) -> Option<(String, String)> {
        self.nearest_to(glam::DVec2::new(f64::from(width) / 2.0, f64::from(height) / 2.0))
    }

    /// After a sighting: the display alignment's guide on to its next place, or done.
    fn advance_alignment(&mut self) -> Option<String> {
        let k = self.panel.align_step? + 1;
        let places = sightline_core::camera::ALIGNMENT_PLACES.len();
        if k < places {
            self.panel.align_step = Some(k);
            None
        } else {
            self.panel.align_step = None;
            self.panel.visible = true;
            Some(format!(
                "{places} pixel sightings recorded: \"Calibrate from all collected\" fits the display's alignment and field of view"
            ))
        }
    }

    /// The horizontal field of view the view is drawn with, degrees: the profile's where
    /// it follows the profile and has one, else the display's.
    #[must_use]
    pub fn hfov_deg(&self) -> f64 {
        let profile = self.live.profile.display.hfov_deg.filter(|_| self.hfov_from_profile);
        profile.unwrap_or(self.display.hfov_deg)
    }

    /// The landmark whose anchor was drawn nearest `c` (pixels): id and name.
    fn nearest_to(&self, c: glam::DVec2) -> Option<(String, String)> {
        self.labels
            .iter()
            .min_by(|a, b| {
                let d = |l: &LabelRecord| glam::DVec2::from_array(l.anchor_px).distance(c);
                d(a).total_cmp(&d(b))
            })
            .map(|l| (l.id.clone(), l.name.clone()))
    }

    /// Apply what the panel (or a key) asked for, for a view of `width` × `height`
    /// (the crosshair's centre). `true` for requests only the window can serve
    /// (screenshot, fullscreen, quit); the outcome is in the panel's messages.
    pub fn act(&mut self, action: &UiAction, width: u32, height: u32) -> bool {
        let live = &mut self.live;
        let result: Result<Option<String>, ActionError> = match action {
            UiAction::SetMode(m) => {
                live.set_mode(*m);
                Ok(None)
            }
            UiAction::SetFilter(f) => {
                live.set_filter(*f);
                Ok(Some(format!("filter: {} (restarted)", f.name())))
            }
            UiAction::SetGains(g) => {
                live.set_gains(*g);
                Ok(None)
            }
            UiAction::CaptureBias => {
                let until_s = live.now_s + BIAS_CAPTURE_S;
                live.start_capture(Capture::Bias { until_s }).map(|()| None)
            }
            UiAction::TurntableStep(deg) => {
                let until_s = live.now_s + REST_CAPTURE_S;
                live.start_capture(Capture::Turntable { reading_deg: *deg, until_s }).map(|()| None)
            }
            UiAction::Sighting(target) => {
                // Aligning the display: clicked at the guide's cursor.
                let pixel = self.panel.align_step.map(|k| align_cursor(k, width, height));
                let at = pixel.map_or_else(
                    || glam::DVec2::new(f64::from(width) / 2.0, f64::from(height) / 2.0),
                    |p| glam::DVec2::new(p.u_px, p.v_px),
                );
                let id = target.clone().or_else(|| self.nearest_to(at).map(|n| n.0));
                let live = &mut self.live;
                match id {
                    Some(id) => {
                        let until_s = live.now_s + REST_CAPTURE_S;
                        let started = live.start_capture(Capture::Sighting { id, pixel, until_s });
                        started.map(|()| self.advance_alignment())
                    }
                    None => Err(ActionError::NoLandmarkInView),
                }
            }
            UiAction::Align(on) => {
                // The cursor's places reach under the side panels: hidden while aligning
                // (the HUD says what to do; Tab shows them), shown again after.
                self.panel.align_step = on.then_some(0);
                self.panel.visible = !on;
                Ok(on.then(|| {
                    "aligning the display: put a landmark under the cyan cursor, hold still, press Space".to_owned()
                }))
            }
            UiAction::LatencyFromLast(s) => live.latency_from_last(*s).map(|_| None),
            UiAction::CalibrateAll => {
                let site = live.site.clone();
                live.calibration
                    .calibrate_in_background(&site)
                    .map(|()| Some("calibrating…".into()))
            }
            UiAction::SaveProfile(p) => {
                live.save_profile(p).map(|()| Some(format!("saved {}", p.display())))
            }
            UiAction::LoadProfile(p) => {
                live.load_profile(p).map(|()| Some(format!("loaded {}", p.display())))
            }
            UiAction::Pause(paused) => {
                if let Some(pb) = live.playback() {
                    pb.set_paused(*paused);
                }
                Ok(None)
            }
            UiAction::Seek(t) => {
                if let Some(pb) = live.playback() {
                    pb.seek(*t);
                }
                Ok(None)
            }
            UiAction::Speed(s) => {
                if let Some(pb) = live.playback() {
                    pb.set_speed(*s);
                }
                Ok(None)
            }
            UiAction::Mark => Ok(Some(self.mark())),
            UiAction::Screenshot | UiAction::ToggleFullscreen | UiAction::Quit => return true,
        };
        match result {
            Ok(Some(m)) => self.panel.say(m),
            Ok(None) => {}
            Err(e) => self.panel.say(format!("⚠ {e}")),
        }
        false
    }

    /// One frame at `width` × `height` pixels with egui's `input`, `dt_s` after the
    /// last.
    pub fn frame(
        &mut self,
        input: egui::RawInput,
        width: u32,
        height: u32,
        dt_s: f32,
    ) -> ViewerFrame {
        // Update first: the session, then the keys.
        self.live.poll();
        self.live.calibration.display_hfov_deg = Some(self.hfov_deg());
        let camera = Camera {
            width_px: width.max(1),
            height_px: height.max(1),
            hfov_rad: self.hfov_deg().to_radians(),
        };
        let ctx = self.ctx.clone();
        ctx.begin_pass(input);
        let mut actions = self.key_actions(&ctx);
        // Video see-through: the labels are drawn with the pose at the moment the picture
        // under them shows (issue 16), as late as the picture.
        let camera_image = self.next_picture();
        let over_picture = self.composer.builder.style.background == BackgroundKind::Camera;
        let pose = match self.picture.and_then(|p| p.shown_s) {
            Some(shown_s) if over_picture => self.live.begin_picture_frame(&camera, shown_s),
            _ => self.live.begin_frame(&camera),
        };
        let bound = pose.estimate.bound(pose.t_display_s);
        self.last_bound = Some(bound);
        let view_pose = ViewPose {
            displayed: pose.displayed,
            position: pose.position,
            truth: pose.truth,
            bound: Some(bound),
        };
        let hud = self.hud_text(&bound, over_picture);
        self.composer.builder.style.bound_rings = self.panel.bound_rings;
        // Labels keep clear of the panels (where they were last frame).
        let (mut left, mut right) = (0.0f32, 0.0f32);
        for r in &self.panel_rects {
            if r.min.x <= 1.0 {
                left = left.max(r.max.x);
            } else {
                right = right.max(width as f32 - r.min.x);
            }
        }
        self.composer.builder.style.label_inset_px = [left, 0.0, right, 0.0];
        if let Some(t) = &self.panel.terrain {
            self.composer.builder.style.occluded = t.occluded;
            self.composer.builder.style.skyline = t.skyline;
        }
        self.update_team(&view_pose);
        let mut scene = Scene::empty();
        self.composer.compose(
            &self.db,
            camera,
            &view_pose,
            &hud,
            dt_s,
            &mut scene,
            Some(&mut self.labels),
        );
        // Draw the panel.
        let nearest = self.nearest(camera.width_px, camera.height_px);
        let info = PanelInfo {
            stats: &self.stats,
            pacing: &self.pacing,
            adapter: &self.adapter,
            nearest: nearest.as_ref().map(|(a, b)| (a.as_str(), b.as_str())),
        };
        let mut panel_actions = Vec::new();
        let mut panel_rects = Vec::new();
        // egui draws the widgets only; the panels' backdrop is our pass's clear colour
        // outside its clip: on a software rasterizer every pixel egui fills samples its
        // sRGB font texture.
        let frame = egui::Frame::side_top_panel(&ctx.global_style()).fill(Color32::TRANSPARENT);
        ctx.root_ui(|ui| {
            if self.panel.visible {
                let r = egui::Panel::left("sightline panel")
                    .default_size(360.0)
                    .resizable(true)
                    .frame(frame)
                    .show(ui, |ui| {
                        panel_actions = panel_ui(ui, &mut self.panel, &self.live, &info);
                    });
                panel_rects.push(r.response.rect);
                if self.panel.plots {
                    let r = egui::Panel::right("sightline plots")
                        .default_size(380.0)
                        .resizable(true)
                        .frame(frame)
                        .show(ui, |ui| plots_ui(ui, &self.live));
                    panel_rects.push(r.response.rect);
                }
            }
            paint_guides(ui, self.panel.align_step, self.panel.crosshair, (width, height));
        });
        actions.extend(panel_actions);
        let output = ctx.end_pass();
        let ppp = output.pixels_per_point;
        self.panel_rects = panel_rects.iter().map(|r| *r * ppp).collect();
        // The panels cover the sides: the view is drawn only between them, and the
        // clear colour behind them is their backdrop (on a software rasterizer, sky and
        // fills under a panel would cost milliseconds for pixels nobody sees).
        let (mut left, mut right) = (0u32, width);
        for r in &self.panel_rects {
            if r.min.x <= 1.0 {
                left = left.max(r.max.x.ceil() as u32);
            } else {
                right = right.min(r.min.x.floor().max(0.0) as u32);
            }
        }
        scene.clip = (left > 0 || right < width).then_some(sightline_render::scene::Clip {
            min: [left.min(right), 0],
            max: [right, height],
            outside: PANEL_BACKDROP,
        });
        let mut requests = Vec::new();
        for a in &actions {
            if self.act(a, camera.width_px, camera.height_px) {
                requests.push(a.clone());
            }
        }
        let egui = ctx.tessellate(output.shapes, output.pixels_per_point);
        ViewerFrame {
            scene,
            egui,
            textures: output.textures_delta,
            pixels_per_point: output.pixels_per_point,
            sample_age_s: pose.sample_age_s,
            requests,
            platform: output.platform_output,
            camera_image,
            built_pose: (!over_picture).then_some(pose.displayed),
        }
    }

    /// The keys pressed this frame (while egui does not want them), as actions; Tab
    /// shows or hides the panel at once.
    fn key_actions(&mut self, ctx: &egui::Context) -> Vec<UiAction> {
        let mut actions = Vec::new();
        if !ctx.egui_wants_keyboard_input() {
            ctx.input(|i| {
                use egui::Key;
                if i.key_pressed(Key::Tab) {
                    self.panel.visible = !self.panel.visible;
                }
                for (key, mode) in [
                    (Key::Num1, Mode::Raw),
                    (Key::Num2, Mode::Calibrated),
                    (Key::Num3, Mode::Stabilized),
                ] {
                    if i.key_pressed(key) {
                        actions.push(UiAction::SetMode(mode));
                    }
                }
                if i.key_pressed(Key::M) {
                    actions.push(UiAction::Mark);
                }
                if i.key_pressed(Key::Space) {
                    actions.push(UiAction::Sighting(self.panel.sighting_target.clone()));
                }
                if i.key_pressed(Key::P)
                    && let Some(pb) = self.live.playback()
                {
                    actions.push(UiAction::Pause(!pb.paused()));
                }
                if i.key_pressed(Key::F11) {
                    actions.push(UiAction::ToggleFullscreen);
                }
                if i.key_pressed(Key::F12) {
                    actions.push(UiAction::Screenshot);
                }
                if i.key_pressed(Key::Escape) {
                    actions.push(UiAction::Quit);
                }
            });
        }
        actions
    }

    /// The HUD's mode and status line for a frame whose bound is `bound`.
    fn hud_text(&self, bound: &sightline_core::bound::Bound, over_picture: bool) -> HudText {
        HudText {
            mode: self.live.mode.name().to_uppercase(),
            status: format!(
                "{}{}{}{} · {}{}",
                self.live
                    .tracker_died()
                    .map_or_else(String::new, |d| format!("⚠ {d}: labels frozen · ")),
                self.panel.align_step.map_or_else(String::new, |k| format!(
                    "align the display {} of {}: a landmark under the cyan cursor, hold, Space · ",
                    k + 1,
                    sightline_core::camera::ALIGNMENT_PLACES.len()
                )),
                bound_warning(bound).map(|w| w + " · ").unwrap_or_default(),
                self.site_name,
                self.live.filter.name(),
                if self.live.has_truth() && self.display.world && !over_picture {
                    " · world: truth, labels: tracked"
                } else {
                    ""
                },
            ),
        }
    }

    /// The frame's late latch (issue 19), to take after its CPU work, just before it is
    /// submitted: the newest pose, as a change of the view's rotation from the one
    /// `frame` was built with. Counts the newest sample's age at submission in the
    /// statistics (for a frame without a latch, its age when built plus `built_s`, the
    /// wall time since).
    pub fn latch(&mut self, frame: &ViewerFrame, built_s: f64) -> Option<LateLatch> {
        latch(&mut self.live, &mut self.stats, self.display.world, frame, built_s)
    }

    /// The HUD's text (for the renderer) and [`Viewer::latch`], usable while the text is
    /// borrowed: what an off-screen frame needs during its submission.
    pub fn text_and_latch(
        &mut self,
    ) -> (&sightline_render::text::Text, impl FnMut(&ViewerFrame, f64) -> Option<LateLatch> + '_)
    {
        let world = self.display.world;
        let (live, stats) = (&mut self.live, &mut self.stats);
        (&self.composer.builder.text, move |frame: &ViewerFrame, built_s: f64| {
            latch(live, stats, world, frame, built_s)
        })
    }

    /// The text of the HUD's mode, as shown.
    #[must_use]
    pub fn text(&self) -> &sightline_render::text::Text {
        &self.composer.builder.text
    }
}

/// [`Viewer::latch`] over the parts of the viewer it needs.
fn latch(
    live: &mut Live,
    stats: &mut FrameStats,
    world: bool,
    frame: &ViewerFrame,
    built_s: f64,
) -> Option<LateLatch> {
    let Some(built) = frame.built_pose else {
        stats.submitted(frame.sample_age_s + built_s);
        return None;
    };
    let late = live.latch_pose();
    stats.submitted(late.sample_age_s);
    let late_m = glam::DMat3::from_quat(late.displayed);
    let late_from_built = (late_m.transpose() * glam::DMat3::from_quat(built)).as_mat3();
    // The sky and models follow the truth where they were drawn with it, else the
    // tracked pose.
    let ned_from_camera = match (world && live.has_truth(), late.truth) {
        (true, Some(q)) => glam::DMat3::from_quat(q).as_mat3(),
        (true, None) => frame.scene.background.ned_from_camera,
        (false, _) => late_m.as_mat3(),
    };
    Some(LateLatch { late_from_built, ned_from_camera })
}

/// The guides drawn over the view: the display alignment's cursor where the next
/// landmark goes (`align_step`), and the crosshair a mark is made along.
fn paint_guides(
    ui: &egui::Ui,
    align_step: Option<usize>,
    crosshair: bool,
    (width, height): (u32, u32),
) {
    if let Some(k) = align_step {
        // The display alignment's cursor, where the next landmark goes.
        let p = align_cursor(k, width, height);
        let ppp = f64::from(ui.ctx().pixels_per_point());
        let c = egui::Pos2::new((p.u_px / ppp) as f32, (p.v_px / ppp) as f32);
        let painter = ui.ctx().layer_painter(egui::LayerId::new(
            egui::Order::Foreground,
            egui::Id::unique("sightline alignment cursor"),
        ));
        let stroke = egui::Stroke::new(1.5, Color32::from_rgb(60, 230, 255));
        for (a, b) in [((-16.0, 0.0), (16.0, 0.0)), ((0.0, -16.0), (0.0, 16.0))] {
            painter.line_segment([c + egui::vec2(a.0, a.1), c + egui::vec2(b.0, b.1)], stroke);
        }
        painter.circle_stroke(c, 8.0, stroke);
    }
    if crosshair {
        let c = egui::Pos2::new(
            width as f32 / 2.0 / ui.ctx().pixels_per_point(),
            height as f32 / 2.0 / ui.ctx().pixels_per_point(),
        );
        let painter = ui.ctx().layer_painter(egui::LayerId::new(
            egui::Order::Foreground,
            egui::Id::unique("sightline crosshair"),
        ));
        let stroke = egui::Stroke::new(1.5, Color32::from_rgb(255, 230, 60));
        for (a, b) in [
            ((-24.0, 0.0), (-6.0, 0.0)),
            ((6.0, 0.0), (24.0, 0.0)),
            ((0.0, -24.0), (0.0, -6.0)),
            ((0.0, 6.0), (0.0, 24.0)),
        ] {
            painter.line_segment([c + egui::vec2(a.0, a.1), c + egui::vec2(b.0, b.1)], stroke);
        }
        painter.circle_stroke(c, 3.0, stroke);
    }
}

/// Beyond this 95 % bound on the view's orientation, degrees, the HUD says why.
pub const BOUND_WARN_DEG: f64 = 2.0;
/// Beyond this GPS error, m (1σ, horizontal), the HUD says so: at 500 m, the nearest
/// landmarks, 10 m is 1.1°.
pub const POSITION_WARN_M: f64 = 10.0;

/// What the HUD says of the bound, where it is too wide to trust the labels: the
/// orientation's beyond [`BOUND_WARN_DEG`] with its largest source, or a GPS position
/// worse than [`POSITION_WARN_M`].
#[must_use]
pub fn bound_warning(b: &sightline_core::bound::Bound) -> Option<String> {
    let deg = b.orientation_deg();
    if !deg.is_finite() || deg > BOUND_WARN_DEG {
        let shown = if deg.is_finite() { format!("{deg:.1}°") } else { "unknown".to_owned() };
        return Some(format!("⚠ {} (bound {shown})", b.dominant.says()));
    }
    match b.position_m {
        Some((h, _)) if h > POSITION_WARN_M => {
            Some(format!("⚠ {} (±{h:.0} m)", sightline_core::bound::Source::Position.says()))
        }
        _ => None,
    }
}

/// Where the display alignment's guide puts its cursor at step `k` in a `width` ×
/// `height` view: `calib::alignment::PLACES[k]` of the half width and half height from the centre.
#[must_use]
pub fn align_cursor(k: usize, width: u32, height: u32) -> sightline_calib::Pixel {
    let places = &sightline_core::camera::ALIGNMENT_PLACES;
    let (fu, fv) = places[k % places.len()];
    let (w, h) = (f64::from(width), f64::from(height));
    sightline_calib::Pixel {
        u_px: 0.5 * w * (1.0 + fu),
        v_px: 0.5 * h * (1.0 + fv),
        width_px: w,
        height_px: h,
    }
}

#[cfg(test)]
mod tests {
    use super::bound_warning;
    use sightline_core::bound::{Bound, Source};

    #[test]
    fn the_hud_says_why_a_bound_is_too_wide() {
        let fine = Bound {
            orientation_rad: 0.2f64.to_radians(),
            position_m: Some((1.0, 1.5)),
            dominant: Source::Motion,
        };
        assert_eq!(bound_warning(&fine), None);
        // 1σ of 1° is a 2.45° bound: over the 2° the HUD allows, with its largest source.
        let lost =
            Bound { orientation_rad: 1f64.to_radians(), dominant: Source::CompassLost, ..fine };
        let says = bound_warning(&lost).expect("a warning");
        assert!(says.contains("compass disturbed or silent") && says.contains("2.4°"), "{says}");
        let uncalibrated =
            Bound { orientation_rad: 8f64.to_radians(), dominant: Source::CompassMap, ..fine };
        assert!(bound_warning(&uncalibrated).expect("a warning").contains("recalibrate"));
        let gps = Bound { position_m: Some((30.0, 45.0)), ..fine };
        let says = bound_warning(&gps).expect("a warning");
        assert!(says.contains("GPS poor or lost") && says.contains("30 m"), "{says}");
        let none =
            Bound { orientation_rad: f64::INFINITY, dominant: Source::NoOrientation, ..fine };
        assert!(bound_warning(&none).expect("a warning").contains("no orientation yet"));
    }
}
