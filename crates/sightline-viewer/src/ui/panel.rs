//! The panel: modes, filter and gains, live calibration, playback, sensor status,
//! frame timing and registration error; what it asks for comes back as [`UiAction`]s.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;

use egui::{Color32, RichText};

use crate::pacing::FrameStats;
use sightline_live::{BIAS_CAPTURE_S, Capture, Live, REST_CAPTURE_S};
use sightline_render::overlay::Occluded;
use sightline_tracker::{FilterKind, Mode, PaperGains};

/// The panels' backdrop: dark, opaque (sRGB).
pub const PANEL_BACKDROP: sightline_render::scene::Rgba = [0.07, 0.075, 0.085, 1.0];

/// The panel's own state (what is not the session's).
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::struct_excessive_bools)] // independent checkboxes, each named
pub struct PanelState {
    /// The panel is shown (Tab).
    pub visible: bool,
    /// The plots are shown.
    pub plots: bool,
    /// The sighting crosshair is shown.
    pub crosshair: bool,
    /// Each anchor's registration bound is drawn as a ring.
    pub bound_rings: bool,
    /// The landmark to sight (`None`: the one nearest the crosshair).
    pub sighting_target: Option<String>,
    /// The display alignment's guide (SPAAM), where running: the place in the view
    /// (an index into `calib::alignment::PLACES`) the next sighting is clicked at.
    pub align_step: Option<usize>,
    /// The turntable's reading for the next step, degrees.
    pub turntable_deg: f64,
    /// How much recent motion the latency estimate uses, s.
    pub latency_window_s: f64,
    /// Where the profile is saved and loaded.
    pub profile_path: String,
    /// Where a seek goes, source s.
    pub seek_s: f64,
    /// What happened (newest last).
    pub messages: VecDeque<String>,
    /// The terrain, where a DEM was given (`--dem`).
    pub terrain: Option<TerrainPanel>,
    /// The team, where `--cot` was given.
    pub team: Option<TeamPanel>,
}

/// The panel's team section.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TeamPanel {
    /// Our callsign and uid.
    pub me: String,
    /// The links' counts.
    pub counts: String,
    /// What the team shares now: points, members, triangulated points.
    pub shared: String,
    /// A range for the next mark, m (empty: the terrain's, else a bearing line).
    pub mark_range_m: String,
}

/// The panel's terrain section.
#[derive(Clone, Debug, PartialEq)]
pub struct TerrainPanel {
    /// The DEM, as opened.
    pub dem: String,
    /// What becomes of landmarks the terrain hides.
    pub occluded: Occluded,
    /// The terrain's skyline is drawn.
    pub skyline: bool,
}

impl Default for PanelState {
    fn default() -> Self {
        Self {
            visible: true,
            plots: true,
            crosshair: false,
            bound_rings: true,
            sighting_target: None,
            align_step: None,
            turntable_deg: 0.0,
            latency_window_s: 60.0,
            profile_path: "sightline-profile.toml".into(),
            seek_s: 0.0,
            messages: VecDeque::new(),
            terrain: None,
            team: None,
        }
    }
}

impl PanelState {
    pub(super) fn say(&mut self, text: impl Into<String>) {
        self.messages.push_back(text.into());
        while self.messages.len() > 6 {
            self.messages.pop_front();
        }
    }
}

/// What the panel asks for; applied to the session after drawing.
#[derive(Clone, Debug, PartialEq)]
pub enum UiAction {
    /// Show a mode.
    SetMode(Mode),
    /// Stabilize with a filter.
    SetFilter(FilterKind),
    /// The paper filter's gains.
    SetGains(PaperGains),
    /// Hold still: capture the gyro bias.
    CaptureBias,
    /// The rig rests on the turntable at this reading.
    TurntableStep(f64),
    /// The crosshair (or, aligning the display, the guide's cursor) is on this landmark
    /// (`None`: the nearest).
    Sighting(Option<String>),
    /// Start (`true`) or stop the display alignment's guide.
    Align(bool),
    /// The latency from the last this many seconds.
    LatencyFromLast(f64),
    /// Calibrate from everything collected.
    CalibrateAll,
    /// Save the profile.
    SaveProfile(PathBuf),
    /// Load a profile.
    LoadProfile(PathBuf),
    /// Pause or resume the log or simulation.
    Pause(bool),
    /// Jump to a time.
    Seek(f64),
    /// Playback speed.
    Speed(f64),
    /// Write the next frame to a PNG.
    Screenshot,
    /// Toggle fullscreen.
    ToggleFullscreen,
    /// Mark what the crosshair is on (M), for the team.
    Mark,
    /// Leave.
    Quit,
}

/// The bundled DejaVu fonts for egui (its own are not shipped).
#[must_use]
pub fn fonts() -> egui::FontDefinitions {
    let mut defs = egui::FontDefinitions::empty();
    defs.font_data.insert(
        "DejaVuSans".into(),
        Arc::new(egui::FontData::from_static(sightline_render::text::REGULAR_TTF)),
    );
    defs.font_data.insert(
        "DejaVuSans-Bold".into(),
        Arc::new(egui::FontData::from_static(sightline_render::text::BOLD_TTF)),
    );
    for family in [egui::FontFamily::Proportional, egui::FontFamily::Monospace] {
        defs.families.insert(family, vec!["DejaVuSans".into(), "DejaVuSans-Bold".into()]);
    }
    defs
}

/// What the panel shows besides the session.
#[derive(Clone, Copy, Debug)]
pub struct PanelInfo<'a> {
    /// Frame timing.
    pub stats: &'a FrameStats,
    /// Who paces frames, for the timing line.
    pub pacing: &'a str,
    /// The GPU adapter.
    pub adapter: &'a str,
    /// The landmark nearest the crosshair: id and name.
    pub nearest: Option<(&'a str, &'a str)>,
}

fn heading(ui: &mut egui::Ui, text: &str) {
    ui.add_space(4.0);
    ui.label(RichText::new(text).strong().size(15.0));
}

/// Draw the panel; returns what it asks for.
#[allow(clippy::too_many_lines)]
pub fn panel_ui(
    ui: &mut egui::Ui,
    state: &mut PanelState,
    live: &Live,
    info: &PanelInfo<'_>,
) -> Vec<UiAction> {
    let mut actions = Vec::new();
    egui::ScrollArea::vertical().show(ui, |ui| {
        tracking_ui(ui, live, &mut actions);

        if let Some(terrain) = &mut state.terrain {
            heading(ui, "Terrain");
            ui.label(RichText::new(terrain.dem.as_str()).weak());
            ui.horizontal(|ui| {
                ui.label("hidden landmarks");
                for o in [Occluded::Hide, Occluded::Dim] {
                    ui.selectable_value(&mut terrain.occluded, o, o.name());
                }
            });
            ui.checkbox(&mut terrain.skyline, "skyline");
        }

        if let Some(team) = &mut state.team {
            heading(ui, "Team (Cursor-on-Target)");
            ui.label(RichText::new(team.me.as_str()).weak());
            ui.label(team.shared.as_str());
            ui.label(RichText::new(team.counts.as_str()).weak());
            ui.horizontal(|ui| {
                if ui.button("Mark (M)").clicked() {
                    actions.push(UiAction::Mark);
                }
                ui.label("at range, m");
                ui.add(egui::TextEdit::singleline(&mut team.mark_range_m).desired_width(70.0));
            });
        }

        heading(ui, "Registration");
        match &live.registration {
            Some(r) => {
                ui.label(format!(
                    "this frame: typical {:.2}°, peak {:.2}° over {} landmarks",
                    r.frame_typical_deg, r.frame_peak_deg, r.in_view
                ));
                ui.label(format!(
                    "last 10 s: typical {:.2}°, peak {:.2}°",
                    r.recent_typical_deg, r.recent_peak_deg
                ));
            }
            None if live.has_truth() => {
                ui.label("no landmark in the true view");
            }
            None => {
                ui.label("no truth: the error cannot be measured");
            }
        }

        let calibration =
            egui::CollapsingHeader::new(RichText::new("Calibration").strong().size(15.0))
                .default_open(false);
        calibration.show(ui, |ui| {
            calibration_ui(ui, state, live, info, &mut actions);
        });

        if let Some(pb) = live.playback() {
            heading(ui, "Playback");
            ui.horizontal(|ui| {
                let paused = pb.paused();
                if ui.button(if paused { "Resume (P)" } else { "Pause (P)" }).clicked() {
                    actions.push(UiAction::Pause(!paused));
                }
                let mut speed = pb.speed();
                if ui
                    .add(egui::Slider::new(&mut speed, 0.125..=8.0).logarithmic(true).text("speed"))
                    .changed()
                {
                    actions.push(UiAction::Speed(speed));
                }
            });
            ui.horizontal(|ui| {
                ui.label(format!("t = {:.1} s", pb.position_s()));
                ui.add(egui::DragValue::new(&mut state.seek_s).range(0.0..=86_400.0).suffix(" s"));
                if ui.button("Seek").clicked() {
                    actions.push(UiAction::Seek(state.seek_s));
                }
            });
        }

        egui::CollapsingHeader::new(RichText::new("Sensors").strong().size(15.0))
            .default_open(false)
            .show(ui, |ui| sensors_ui(ui, live));

        frames_ui(ui, state, info, &mut actions);
    });
    actions
}

/// Modes, filters and the paper filter's gains.
fn tracking_ui(ui: &mut egui::Ui, live: &Live, actions: &mut Vec<UiAction>) {
    heading(ui, "Tracking");
    ui.horizontal(|ui| {
        for (k, mode) in Mode::ALL.into_iter().enumerate() {
            let label = format!("{} {}", k + 1, mode.name());
            if ui.selectable_label(live.mode == mode, label).clicked() {
                actions.push(UiAction::SetMode(mode));
            }
        }
    });
    ui.horizontal(|ui| {
        ui.label("filter");
        for f in FilterKind::ALL {
            if ui.selectable_label(live.filter == f, f.name()).clicked() {
                actions.push(UiAction::SetFilter(f));
            }
        }
    });
    let mut gains = live.gains;
    let changed =
        ui.add(egui::Slider::new(&mut gains.compass, 0.0..=0.5).text("g_c (compass)")).changed()
            | ui.add(egui::Slider::new(&mut gains.gyro, 0.5..=1.0).text("g_g (gyro)")).changed();
    if changed {
        actions.push(UiAction::SetGains(gains));
    }
    if live.filter != FilterKind::Paper {
        ui.label(RichText::new("gains apply to the paper filter").weak());
    }
}

/// Live calibration: the gyro bias, turntable steps, sightings and the display's
/// alignment, the latency, calibrating from all collected, the profile.
fn calibration_ui(
    ui: &mut egui::Ui,
    state: &mut PanelState,
    live: &Live,
    info: &PanelInfo<'_>,
    actions: &mut Vec<UiAction>,
) {
    let calibrating = live.calibration.capture.is_some();
    ui.horizontal(|ui| {
        if ui
            .add_enabled(!calibrating, egui::Button::new("Hold still: gyro bias"))
            .on_hover_text(format!("averages {BIAS_CAPTURE_S} s of gyro"))
            .clicked()
        {
            actions.push(UiAction::CaptureBias);
        }
    });
    ui.horizontal(|ui| {
        ui.label("turntable");
        ui.add(egui::DragValue::new(&mut state.turntable_deg).range(0.0..=360.0).suffix("°"));
        if ui
            .add_enabled(!calibrating, egui::Button::new("Record step"))
            .on_hover_text(format!("rest {REST_CAPTURE_S} s at this reading"))
            .clicked()
        {
            actions.push(UiAction::TurntableStep(state.turntable_deg));
            state.turntable_deg = (state.turntable_deg + 5.0).rem_euclid(360.0);
        }
    });
    sighting_ui(ui, state, live, info, calibrating, actions);
    ui.horizontal(|ui| {
        ui.label("latency from last");
        ui.add(egui::DragValue::new(&mut state.latency_window_s).range(10.0..=600.0).suffix(" s"));
        if ui.button("Estimate").clicked() {
            actions.push(UiAction::LatencyFromLast(state.latency_window_s));
        }
    });
    if ui
        .add_enabled(
            !live.calibration.calibrating(),
            egui::Button::new("Calibrate from all collected"),
        )
        .clicked()
    {
        actions.push(UiAction::CalibrateAll);
    }
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(&mut state.profile_path).desired_width(170.0));
        if ui.button("Save").clicked() {
            actions.push(UiAction::SaveProfile(PathBuf::from(&state.profile_path)));
        }
        if ui.button("Load").clicked() {
            actions.push(UiAction::LoadProfile(PathBuf::from(&state.profile_path)));
        }
    });
    let p = &live.profile;
    ui.label(format!(
        "profile: bias [{:+.3} {:+.3} {:+.3}] °/s, latency {:.1} ms, declination {}, map {} points",
        p.gyro.bias_dps[0],
        p.gyro.bias_dps[1],
        p.gyro.bias_dps[2],
        p.latency.compass_ms,
        p.declination.as_ref().map_or_else(|| "WMM".to_owned(), |d| format!("{:+.2}°", d.deg)),
        p.compass_map.correction_deg.len()
    ));
    match &live.calibration.capture {
        Some(Capture::Bias { until_s }) => {
            ui.label(format!("holding still… {:.1} s", until_s - live.now_s));
        }
        Some(Capture::Turntable { until_s, .. } | Capture::Sighting { until_s, .. }) => {
            ui.label(format!("resting… {:.1} s", until_s - live.now_s));
        }
        None => {}
    }
    for m in live.calibration.messages.iter().chain(&state.messages) {
        ui.label(RichText::new(m).small());
    }
    if let Some(report) = &live.last_report {
        ui.collapsing("last calibration report", |ui| {
            ui.label(RichText::new(report).monospace().small());
        });
    }
}

/// Sightings: the crosshair and bound rings, the landmark to sight, and the display's
/// alignment (SPAAM).
fn sighting_ui(
    ui: &mut egui::Ui,
    state: &mut PanelState,
    live: &Live,
    info: &PanelInfo<'_>,
    calibrating: bool,
    actions: &mut Vec<UiAction>,
) {
    ui.horizontal(|ui| {
        ui.checkbox(&mut state.crosshair, "crosshair");
        ui.checkbox(&mut state.bound_rings, "bound rings");
        let sun = sightline_calib::compass::SUN;
        let selected = match state.sighting_target.as_deref() {
            // The sun, where the landmark file has no landmark of that id.
            Some(id) if id == sun && live.site.get(id).is_none() => "the sun".to_owned(),
            target => target.and_then(|id| live.site.get(id)).map_or_else(
                || match info.nearest {
                    Some((_, name)) => format!("nearest: {name}"),
                    None => "nearest".to_owned(),
                },
                |l| l.name.clone(),
            ),
        };
        egui::ComboBox::from_id_salt("sighting target")
            .selected_text(selected)
            .width(170.0)
            .show_ui(ui, |ui| {
                ui.selectable_value(&mut state.sighting_target, None, "nearest");
                // Its direction from the ephemeris at the GPS's time: a reference for the
                // compass that needs no landmark file.
                ui.selectable_value(&mut state.sighting_target, Some(sun.to_owned()), "the sun")
                    .on_hover_text(
                        "put the crosshair on the sun's centre (through a filter), hold, Space",
                    );
                for l in &live.site.landmarks {
                    ui.selectable_value(
                        &mut state.sighting_target,
                        Some(l.id.clone()),
                        l.name.as_str(),
                    );
                }
            });
    });
    if ui.add_enabled(!calibrating, egui::Button::new("Sight it (Space)")).clicked() {
        actions.push(UiAction::Sighting(state.sighting_target.clone()));
    }
    // The display's alignment and field of view (SPAAM): a cursor at twelve places
    // across the view; at each, put a landmark under it and sight it.
    let places = sightline_core::camera::ALIGNMENT_PLACES.len();
    match state.align_step {
        None => {
            if ui
                .button("Align the display…")
                .on_hover_text(format!(
                    "a cursor at {places} places across the view: put a landmark under each and press Space; then calibrate"
                ))
                .clicked()
            {
                actions.push(UiAction::Align(true));
            }
        }
        Some(k) => {
            ui.horizontal(|ui| {
                ui.label(format!(
                    "align: {} of {places}: put a landmark under the cyan cursor, hold, Space",
                    k + 1
                ));
                if ui.button("Stop").clicked() {
                    actions.push(UiAction::Align(false));
                }
            });
        }
    }
}

/// The frames' rate, misses and latency; plots, screenshot and fullscreen.
fn frames_ui(
    ui: &mut egui::Ui,
    state: &mut PanelState,
    info: &PanelInfo<'_>,
    actions: &mut Vec<UiAction>,
) {
    heading(ui, "Frames");
    let s = info.stats;
    ui.label(format!(
        "{:.1} Hz, interval mean {:.2} ms, p99 {:.2} ms, max {:.2} ms",
        s.rate_hz(),
        s.mean_interval_s * 1e3,
        s.p99_interval_s * 1e3,
        s.max_interval_s * 1e3
    ));
    ui.label(format!(
        "{} frames, {} missed; sample→present {:.1} ms mean, {:.1} ms max; work {:.2} ms",
        s.frames,
        s.missed,
        s.mean_latency_s * 1e3,
        s.max_latency_s * 1e3,
        s.mean_work_s * 1e3
    ));
    ui.label(RichText::new(format!("{} · {}", info.pacing, info.adapter)).small());
    ui.horizontal(|ui| {
        ui.checkbox(&mut state.plots, "plots");
        if ui.button("Screenshot (F12)").clicked() {
            actions.push(UiAction::Screenshot);
        }
        if ui.button("Fullscreen (F11)").clicked() {
            actions.push(UiAction::ToggleFullscreen);
        }
    });
}

fn sensors_ui(ui: &mut egui::Ui, live: &Live) {
    let now = live.now_s;
    let row = |ui: &mut egui::Ui, name: &str, s: &sightline_live::StreamStatus| {
        let age = s.age_s(now);
        let stale = age.is_none_or(|a| a > 2.0);
        let text = format!(
            "{name}: {:.0} Hz, {} samples, last {}",
            s.rate_hz,
            s.count,
            age.map_or_else(|| "never".to_owned(), |a| format!("{:.0} ms ago", a * 1e3))
        );
        ui.label(if stale && s.count > 0 {
            RichText::new(text).color(Color32::from_rgb(255, 140, 60))
        } else {
            RichText::new(text)
        });
    };
    ui.label(RichText::new(&live.source_name).small());
    let st = &live.status;
    row(ui, "gyro", &st.gyro);
    row(ui, "compass", &st.compass);
    row(ui, "GPS", &st.gps);
    if st.imu.count > 0 {
        row(ui, "accel/mag", &st.imu);
    }
    if st.truth.count > 0 {
        row(ui, "truth", &st.truth);
    }
    if let Some(f) = &st.last_fix {
        ui.label(RichText::new(format!("fix: {f}")).small());
    }
    let c = live.worker_counts();
    let (samples, errors, dropped, ended) = (c.samples, c.source_errors, c.tap_dropped, c.ended);
    ui.label(format!(
        "worker: {samples} samples, {errors} bad records, {} unusable words, {} refused samples{}{}{}",
        st.compass_unusable,
        st.rejected,
        if st.device_time_resets > 0 {
            format!(", the gyro's device clock restarted {} times", st.device_time_resets)
        } else {
            String::new()
        },
        if dropped > 0 {
            format!(", {dropped} dropped from the panel's tap")
        } else {
            String::new()
        },
        if ended { " — source ended" } else { "" }
    ));
    for (config, s) in &st.devices {
        let text = format!(
            "{} {}: {}, {} lines ({:.0}/s), {} bad, {} reconnects{}",
            config.kind.name(),
            config.port,
            if s.connected { "connected" } else { "DISCONNECTED" },
            s.lines,
            s.rate_hz,
            s.bad_lines,
            s.reconnects,
            s.last_error.as_ref().map_or_else(String::new, |e| format!("; {}", e.message))
        );
        ui.label(if s.connected {
            RichText::new(text)
        } else {
            RichText::new(text).color(Color32::from_rgb(255, 90, 90))
        });
    }
}
