//! The egui side of the viewer: the panel (modes, filter and gains, live calibration,
//! playback, sensor status, frame timing, registration error), the live plots of
//! Figures 9–11, the sighting crosshair, and [`Viewer`] — one frame of the
//! whole view (session → pose → labels and world → panel) that the window and the
//! headless renderer both run. egui is drawn over our own pass, into the same target.
//!
//! Keys come through egui's input, so a window and a test drive it alike: Tab shows the
//! panel, 1 / 2 / 3 the modes (the paper's demonstration), Space records a sighting,
//! P pauses, F11 asks for fullscreen, F12 for a screenshot, Escape to quit.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;

use egui::{Color32, RichText};

use crate::display::{Composer, DisplayConfig, ViewPose};
use crate::pacing::FrameStats;
use sightline_core::camera::Camera;
use sightline_core::fusion::{FilterKind, Mode, PaperGains};
use sightline_core::landmarks::LandmarkDb;
use sightline_core::live::{BIAS_CAPTURE_S, Capture, Live, Plots, REST_CAPTURE_S};
use sightline_render::overlay::{HudText, LabelRecord};
use sightline_render::scene::Scene;

/// The panels' backdrop: dark, opaque (sRGB).
const PANEL_BACKDROP: sightline_render::scene::Rgba = [0.07, 0.075, 0.085, 1.0];

/// The panel's own state (what is not the session's).
#[derive(Clone, Debug, PartialEq)]
pub struct PanelState {
    /// The panel is shown (Tab).
    pub visible: bool,
    /// The plots are shown.
    pub plots: bool,
    /// The sighting crosshair is shown.
    pub crosshair: bool,
    /// The landmark to sight (`None`: the one nearest the crosshair).
    pub sighting_target: Option<String>,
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
}

impl Default for PanelState {
    fn default() -> Self {
        Self {
            visible: true,
            plots: true,
            crosshair: false,
            sighting_target: None,
            turntable_deg: 0.0,
            latency_window_s: 60.0,
            profile_path: "sightline-profile.toml".into(),
            seek_s: 0.0,
            messages: VecDeque::new(),
        }
    }
}

impl PanelState {
    fn say(&mut self, text: impl Into<String>) {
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
    /// The crosshair is on this landmark (`None`: the nearest).
    Sighting(Option<String>),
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
    /// Leave.
    Quit,
}

/// The bundled DejaVu fonts for egui (its own are not shipped).
#[must_use]
pub fn fonts() -> egui::FontDefinitions {
    let mut defs = egui::FontDefinitions::empty();
    defs.font_data.insert(
        "DejaVuSans".into(),
        Arc::new(egui::FontData::from_static(
            sightline_render::text::REGULAR_TTF,
        )),
    );
    defs.font_data.insert(
        "DejaVuSans-Bold".into(),
        Arc::new(egui::FontData::from_static(
            sightline_render::text::BOLD_TTF,
        )),
    );
    for family in [egui::FontFamily::Proportional, egui::FontFamily::Monospace] {
        defs.families
            .insert(family, vec!["DejaVuSans".into(), "DejaVuSans-Bold".into()]);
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
        let changed = ui
            .add(egui::Slider::new(&mut gains.compass, 0.0..=0.5).text("g_c (compass)"))
            .changed()
            | ui
                .add(egui::Slider::new(&mut gains.gyro, 0.5..=1.0).text("g_g (gyro)"))
                .changed();
        if changed {
            actions.push(UiAction::SetGains(gains));
        }
        if live.filter != FilterKind::Paper {
            ui.label(RichText::new("gains apply to the paper filter").weak());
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

        let calibration = egui::CollapsingHeader::new(RichText::new("Calibration").strong().size(15.0))
            .default_open(false);
        calibration.show(ui, |ui| {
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
            ui.add(
                egui::DragValue::new(&mut state.turntable_deg)
                    .range(0.0..=360.0)
                    .suffix("°"),
            );
            if ui
                .add_enabled(!calibrating, egui::Button::new("Record step"))
                .on_hover_text(format!("rest {REST_CAPTURE_S} s at this reading"))
                .clicked()
            {
                actions.push(UiAction::TurntableStep(state.turntable_deg));
                state.turntable_deg = (state.turntable_deg + 5.0).rem_euclid(360.0);
            }
        });
        ui.horizontal(|ui| {
            ui.checkbox(&mut state.crosshair, "crosshair");
            let selected = state
                .sighting_target
                .as_deref()
                .and_then(|id| live.site.get(id))
                .map_or_else(
                    || match info.nearest {
                        Some((_, name)) => format!("nearest: {name}"),
                        None => "nearest".to_owned(),
                    },
                    |l| l.name.clone(),
                );
            egui::ComboBox::from_id_salt("sighting target")
                .selected_text(selected)
                .width(170.0)
                .show_ui(ui, |ui| {
                    ui.selectable_value(&mut state.sighting_target, None, "nearest");
                    for l in &live.site.landmarks {
                        ui.selectable_value(
                            &mut state.sighting_target,
                            Some(l.id.clone()),
                            l.name.as_str(),
                        );
                    }
                });
        });
        if ui
            .add_enabled(!calibrating, egui::Button::new("Sight it (Space)"))
            .clicked()
        {
            actions.push(UiAction::Sighting(state.sighting_target.clone()));
        }
        ui.horizontal(|ui| {
            ui.label("latency from last");
            ui.add(
                egui::DragValue::new(&mut state.latency_window_s)
                    .range(10.0..=600.0)
                    .suffix(" s"),
            );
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
            p.declination
                .as_ref()
                .map_or_else(|| "WMM".to_owned(), |d| format!("{:+.2}°", d.deg)),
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
                    .add(
                        egui::Slider::new(&mut speed, 0.125..=8.0)
                            .logarithmic(true)
                            .text("speed"),
                    )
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
    });
    actions
}

fn sensors_ui(ui: &mut egui::Ui, live: &Live) {
    let now = live.now_s;
    let row = |ui: &mut egui::Ui, name: &str, s: &sightline_core::live::StreamStatus| {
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
    let (samples, errors, dropped, ended) = live.worker_counts();
    ui.label(format!(
        "worker: {samples} samples, {errors} bad records, {} unusable words, {} refused samples{}{}",
        st.compass_unusable,
        st.rejected,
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
            if s.connected {
                "connected"
            } else {
                "DISCONNECTED"
            },
            s.lines,
            s.rate_hz,
            s.bad_lines,
            s.reconnects,
            s.last_error
                .as_ref()
                .map_or_else(String::new, |e| format!("; {}", e.message))
        );
        ui.label(if s.connected {
            RichText::new(text)
        } else {
            RichText::new(text).color(Color32::from_rgb(255, 90, 90))
        });
    }
}

/// One series of a strip chart: name, colour, points (time, value), drawn as a line
/// or as dots.
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Colour.
    pub color: Color32,
    /// (t, value) points, in time order.
    pub points: &'a [[f64; 2]],
    /// Dots (the 16 Hz compass) rather than a line.
    pub dots: bool,
}

/// A strip chart of the last `window_s` seconds ending at `t_end_s`: grid, axis
/// labels, the series and a legend, drawn with egui's painter. (egui_plot 0.38 is
/// built against egui 0.37, so using it would put two eguis in the binary.)
pub fn strip_chart_ui(
    ui: &mut egui::Ui,
    title: &str,
    height: f32,
    t_end_s: f64,
    window_s: f64,
    series: &[Series<'_>],
) {
    let (rect, _) = ui.allocate_exact_size(
        egui::vec2(ui.available_width(), height),
        egui::Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    painter.rect_stroke(
        rect,
        2.0,
        egui::Stroke::new(1.0, Color32::from_gray(60)),
        egui::StrokeKind::Inside,
    );
    let t0 = t_end_s - window_s;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for s in series {
        for p in s.points.iter().filter(|p| p[0] >= t0) {
            lo = lo.min(p[1]);
            hi = hi.max(p[1]);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(0.5);
    let (lo, hi) = (lo - pad, hi + pad);
    let plot = rect
        .shrink2(egui::vec2(4.0, 4.0))
        .with_min_x(rect.min.x + 44.0);
    let x = |t: f64| plot.min.x + ((t - t0) / window_s) as f32 * plot.width();
    let y = |v: f64| plot.max.y - ((v - lo) / (hi - lo)) as f32 * plot.height();
    // Grid: about four horizontal lines at round values.
    let step = {
        let raw = (hi - lo) / 4.0;
        let mag = 10f64.powf(raw.log10().floor());
        [1.0, 2.0, 5.0, 10.0]
            .into_iter()
            .map(|m| m * mag)
            .find(|s| *s >= raw)
            .unwrap_or(raw)
    };
    let grid = egui::Stroke::new(1.0, Color32::from_gray(45));
    let font = egui::FontId::proportional(10.0);
    let mut v = (lo / step).ceil() * step;
    while v <= hi {
        painter.line_segment(
            [egui::pos2(plot.min.x, y(v)), egui::pos2(plot.max.x, y(v))],
            grid,
        );
        painter.text(
            egui::pos2(rect.min.x + 2.0, y(v)),
            egui::Align2::LEFT_CENTER,
            format!("{v:.*}", usize::from(step < 1.0)),
            font.clone(),
            Color32::from_gray(150),
        );
        v += step;
    }
    for s in series {
        let visible = s.points.iter().filter(|p| p[0] >= t0 && p[0] <= t_end_s);
        if s.dots {
            // Two triangles a dot: a software rasterizer pays about 2 µs per triangle.
            for p in visible {
                let c = egui::pos2(x(p[0]), y(p[1]));
                painter.rect_filled(
                    egui::Rect::from_center_size(c, egui::vec2(3.0, 3.0)),
                    0.0,
                    s.color,
                );
            }
        } else {
            let pts = decimate(visible.map(|p| egui::pos2(x(p[0]), y(p[1]))));
            if pts.len() > 1 {
                painter.add(egui::Shape::line(pts, egui::Stroke::new(1.5, s.color)));
            }
        }
    }
    let mut lx = plot.min.x + 6.0;
    painter.text(
        egui::pos2(lx, rect.min.y + 4.0),
        egui::Align2::LEFT_TOP,
        title,
        egui::FontId::proportional(11.0),
        Color32::WHITE,
    );
    lx += 8.0 + 7.0 * title.len() as f32;
    for s in series {
        painter.text(
            egui::pos2(lx, rect.min.y + 4.0),
            egui::Align2::LEFT_TOP,
            s.name,
            font.clone(),
            s.color,
        );
        lx += 10.0 + 6.0 * s.name.len() as f32;
    }
}

/// At most two points per pixel column (its first and its extreme), so a line costs
/// what the chart is wide, not what the series is long, and keeps its spikes.
fn decimate(points: impl Iterator<Item = egui::Pos2>) -> Vec<egui::Pos2> {
    let mut out: Vec<egui::Pos2> = Vec::new();
    let mut column: Option<(i32, usize)> = None;
    for p in points {
        let c = p.x.floor() as i32;
        match column {
            Some((col, start)) if col == c => {
                // Keep the column's first point and the one farthest from it.
                let first = out[start];
                if out.len() == start + 1 {
                    out.push(p);
                } else if (p.y - first.y).abs() > (out[start + 1].y - first.y).abs() {
                    out[start + 1] = p;
                }
            }
            _ => {
                column = Some((c, out.len()));
                out.push(p);
            }
        }
    }
    out
}

/// The live plots: heading and roll, compass against the displayed estimate (and the
/// truth), as the paper's Figures 9–11; and the registration error.
pub fn plots_ui(ui: &mut egui::Ui, live: &Live) {
    let plots = &live.plots;
    let reference = plots.fused_heading.back().map_or(0.0, |p| p[1]);
    let unwrap = |s: &VecDeque<[f64; 2]>| -> Vec<[f64; 2]> {
        s.iter()
            .map(|p| [p[0], Plots::near(p[1], reference)])
            .collect()
    };
    let v = |s: &VecDeque<[f64; 2]>| -> Vec<[f64; 2]> { s.iter().copied().collect() };
    let height = (ui.available_height() / 3.0 - 8.0).max(60.0);
    let compass = Color32::from_rgb(255, 150, 40);
    let fused = Color32::from_rgb(80, 170, 255);
    let truth = Color32::from_rgb(120, 220, 120);
    let t_end = plots.fused_heading.back().map_or(live.now_s, |p| p[0]);
    let w = plots.window_s;
    let (ch, fh, th) = (
        unwrap(&plots.compass_heading),
        unwrap(&plots.fused_heading),
        unwrap(&plots.true_heading),
    );
    let heading = [
        Series {
            name: "compass",
            color: compass,
            points: &ch,
            dots: true,
        },
        Series {
            name: "displayed",
            color: fused,
            points: &fh,
            dots: false,
        },
        Series {
            name: "truth",
            color: truth,
            points: &th,
            dots: false,
        },
    ];
    strip_chart_ui(ui, "heading °", height, t_end, w, &heading);
    ui.add_space(6.0);
    let (cr, fr, tr) = (
        v(&plots.compass_roll),
        v(&plots.fused_roll),
        v(&plots.true_roll),
    );
    let roll = [
        Series {
            name: "compass",
            color: compass,
            points: &cr,
            dots: true,
        },
        Series {
            name: "displayed",
            color: fused,
            points: &fr,
            dots: false,
        },
        Series {
            name: "truth",
            color: truth,
            points: &tr,
            dots: false,
        },
    ];
    strip_chart_ui(ui, "roll °", height, t_end, w, &roll);
    ui.add_space(6.0);
    let e = v(&plots.error);
    let error = [Series {
        name: "peak",
        color: Color32::WHITE,
        points: &e,
        dots: false,
    }];
    strip_chart_ui(ui, "registration error °", height, t_end, w, &error);
}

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
}

/// The viewer without its window: the session, the composer and the panel.
pub struct Viewer {
    /// The session.
    pub live: Live,
    /// The display configuration.
    pub display: DisplayConfig,
    /// The panel.
    pub panel: PanelState,
    /// egui.
    pub ctx: egui::Context,
    /// Frame timing.
    pub stats: FrameStats,
    /// The handheld camera's pictures, when the display has them.
    pub camera: Option<crate::display::ImageSequence>,
    /// Who paces frames (for the panel).
    pub pacing: String,
    /// The adapter (for the panel).
    pub adapter: String,
    composer: Composer,
    db: LandmarkDb,
    labels: Vec<LabelRecord>,
    site_name: String,
    /// Where egui's panels were last frame, pixels: labels keep clear of them, and our
    /// pass draws their backdrops.
    panel_rects: Vec<egui::Rect>,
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
        let panel = PanelState {
            visible: display.panel,
            plots: display.plots,
            ..PanelState::default()
        };
        let db = LandmarkDb::new(live.site.landmarks.clone());
        let site_name = live
            .site
            .title
            .clone()
            .unwrap_or_else(|| live.site.source.clone());
        Self {
            composer: Composer::new(display.style.clone(), models, display.world),
            display,
            panel,
            ctx,
            stats: FrameStats::new(1.0 / rate_hz),
            camera: None,
            pacing: "pacing undecided".into(),
            adapter: String::new(),
            db,
            labels: Vec::new(),
            site_name,
            panel_rects: Vec::new(),
            live,
        }
    }

    /// Suit egui to the adapter: on a software rasterizer every triangle costs about
    /// 2 µs to set up, and egui's feathering (anti-aliased edges) doubles the triangles
    /// of every shape, so it is turned off there.
    pub fn adapted_to(&mut self, software: bool) {
        self.ctx
            .tessellation_options_mut(|o| o.feathering = !software);
    }

    /// Show the handheld camera's pictures behind the labels (instead of the world).
    pub fn set_camera(&mut self, camera: crate::display::ImageSequence) {
        self.composer.builder.style.background = sightline_render::scene::BackgroundKind::Camera;
        self.camera = Some(camera);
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

    /// The label records of the last frame.
    #[must_use]
    pub fn labels(&self) -> &[LabelRecord] {
        &self.labels
    }

    fn nearest(&self, width: u32, height: u32) -> Option<(String, String)> {
        let c = glam::DVec2::new(f64::from(width) / 2.0, f64::from(height) / 2.0);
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
        let result: Result<Option<String>, String> = match action {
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
                live.start_capture(Capture::Turntable {
                    reading_deg: *deg,
                    until_s,
                })
                .map(|()| None)
            }
            UiAction::Sighting(target) => {
                let id = target
                    .clone()
                    .or_else(|| self.nearest(width, height).map(|n| n.0));
                let live = &mut self.live;
                match id {
                    Some(id) => {
                        let until_s = live.now_s + REST_CAPTURE_S;
                        live.start_capture(Capture::Sighting { id, until_s })
                            .map(|()| None)
                    }
                    None => Err("no landmark in view to sight".into()),
                }
            }
            UiAction::LatencyFromLast(s) => live.latency_from_last(*s).map(|_| None),
            UiAction::CalibrateAll => {
                let site = live.site.clone();
                live.calibration
                    .calibrate_in_background(&site)
                    .map(|()| Some("calibrating…".into()))
            }
            UiAction::SaveProfile(p) => live
                .save_profile(p)
                .map(|()| Some(format!("saved {}", p.display()))),
            UiAction::LoadProfile(p) => live
                .load_profile(p)
                .map(|()| Some(format!("loaded {}", p.display()))),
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
        let camera = Camera {
            width_px: width.max(1),
            height_px: height.max(1),
            hfov_rad: self.display.hfov_deg.to_radians(),
        };
        let mut actions = Vec::new();
        let ctx = self.ctx.clone();
        ctx.begin_pass(input);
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
        let pose = self.live.frame(&camera);
        let view_pose = ViewPose {
            displayed: pose.displayed,
            position: pose.position,
            truth: pose.truth,
        };
        let hud = HudText {
            mode: self.live.mode.name().to_uppercase(),
            status: format!(
                "{} · {}{}",
                self.site_name,
                self.live.filter.name(),
                if self.live.has_truth() && self.display.world {
                    " · world: truth, labels: tracked"
                } else {
                    ""
                }
            ),
        };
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
            if self.panel.crosshair {
                let c = egui::Pos2::new(
                    width as f32 / 2.0 / ctx.pixels_per_point(),
                    height as f32 / 2.0 / ctx.pixels_per_point(),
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
                    painter
                        .line_segment([c + egui::vec2(a.0, a.1), c + egui::vec2(b.0, b.1)], stroke);
                }
                painter.circle_stroke(c, 3.0, stroke);
            }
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
            camera_image: self
                .camera
                .as_ref()
                .and_then(crate::display::ImageSequence::latest),
        }
    }

    /// The text of the HUD's mode, as shown.
    #[must_use]
    pub fn text(&self) -> &sightline_render::text::Text {
        &self.composer.builder.text
    }
}

/// egui's renderer for our targets.
pub struct EguiPainter {
    renderer: egui_wgpu::Renderer,
}

impl EguiPainter {
    /// For targets of `format`.
    #[must_use]
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Self {
        Self {
            renderer: egui_wgpu::Renderer::new(
                device,
                format,
                egui_wgpu::RendererOptions {
                    dithering: false,
                    ..egui_wgpu::RendererOptions::default()
                },
            ),
        }
    }

    /// Take egui's new and changed textures (before [`EguiPainter::paint`]).
    pub fn upload(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        textures: &egui::TexturesDelta,
    ) {
        for (id, deltas) in &textures.set {
            for delta in deltas {
                self.renderer.update_texture(device, queue, *id, delta);
            }
        }
    }

    /// Let go of the textures egui freed (after painting).
    pub fn free(&mut self, textures: &egui::TexturesDelta) {
        for id in &textures.free {
            self.renderer.free_texture(id);
        }
    }

    /// Record egui's triangles over `target` (loaded, not cleared). Its textures must
    /// have been uploaded.
    pub fn paint(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        size_px: [u32; 2],
        frame: &ViewerFrame,
    ) {
        let screen = egui_wgpu::ScreenDescriptor {
            size_in_pixels: size_px,
            pixels_per_point: frame.pixels_per_point,
        };
        // No paint callbacks are used, so there are no extra command buffers.
        let _ = self
            .renderer
            .update_buffers(device, queue, encoder, &frame.egui, &screen);
        let mut pass = encoder
            .begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("egui"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: target,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Load,
                        store: wgpu::StoreOp::Store,
                    },
                })],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            })
            .forget_lifetime();
        self.renderer.render(&mut pass, &frame.egui, &screen);
    }
}

/// Render viewer frames off-screen (the same path as the window, into a texture):
/// tests, `view --headless`, screenshots of a session without a window.
pub struct HeadlessViewer {
    gpu: sightline_render::Offscreen,
    egui: EguiPainter,
}

impl HeadlessViewer {
    /// A GPU of its own, with the viewer's models uploaded.
    pub fn new(viewer: &mut Viewer) -> Result<Self, sightline_render::RenderError> {
        let mut gpu = sightline_render::Offscreen::new()?;
        viewer.adapted_to(gpu.software);
        gpu.set_models(&viewer.models().meshes);
        let egui = EguiPainter::new(gpu.device_queue().0, sightline_render::OFFSCREEN_FORMAT);
        viewer.adapter = gpu.adapter.clone();
        viewer.pacing = "headless".into();
        Ok(Self { gpu, egui })
    }

    /// One frame with `input`, read back as RGBA8.
    pub fn frame(
        &mut self,
        viewer: &mut Viewer,
        input: egui::RawInput,
        width: u32,
        height: u32,
        dt_s: f32,
    ) -> Result<(ViewerFrame, Vec<u8>), sightline_render::RenderError> {
        let started = std::time::Instant::now();
        let mut frame = viewer.frame(input, width, height, dt_s);
        if let Some(image) = &frame.camera_image {
            self.gpu
                .set_camera_image(image.width, image.height, &image.rgba);
        }
        let (device, queue) = self.gpu.device_queue();
        self.egui.upload(device, queue, &frame.textures);
        let egui = &mut self.egui;
        let rgba = self.gpu.render_rgba_with(
            &frame.scene,
            viewer.text(),
            &mut |device, queue, encoder, target| {
                egui.paint(device, queue, encoder, target, [width, height], &frame);
            },
        );
        self.egui.free(&frame.textures);
        frame.textures.clear();
        let rgba = rgba?;
        let work = started.elapsed().as_secs_f64();
        viewer
            .stats
            .presented(std::time::Instant::now(), frame.sample_age_s + work, work);
        Ok((frame, rgba))
    }
}

/// egui input for a target of `width` × `height` pixels at scale 1, with `events`.
#[must_use]
pub fn raw_input(width: u32, height: u32, time_s: f64, events: Vec<egui::Event>) -> egui::RawInput {
    egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(width as f32, height as f32),
        )),
        time: Some(time_s),
        focused: true,
        events,
        ..egui::RawInput::default()
    }
}

/// A key press (and release) as egui events.
#[must_use]
pub fn key_press(key: egui::Key) -> Vec<egui::Event> {
    [true, false]
        .into_iter()
        .map(|pressed| egui::Event::Key {
            key,
            physical_key: Some(key),
            pressed,
            repeat: false,
            modifiers: egui::Modifiers::NONE,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_two_points_a_column_and_the_spikes() {
        // 1000 points over 100 pixels, a spike at x = 50.5.
        let pts = (0..1000).map(|k| {
            let x = k as f32 * 0.1;
            let y = if k == 505 { 90.0 } else { 10.0 };
            egui::pos2(x, y)
        });
        let out = decimate(pts);
        assert!(out.len() <= 200, "{}", out.len());
        assert!(
            out.iter().any(|p| (p.y - 90.0).abs() < 1e-6),
            "the spike survives"
        );
        assert!(out.windows(2).all(|w| w[0].x <= w[1].x), "in order");
    }
}
