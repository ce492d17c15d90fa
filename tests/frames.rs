//! Rendered frames: golden images on the GPU path (Mesa's software rasterizer here), the
//! GPU against the CPU reference, and pixel properties (labels are drawn where the
//! layout says).

mod support;

use sightline_render::headless::{RendererKind, render_view};
use sightline_render::overlay::{HudText, OverlayStyle};
use sightline_render::scene::BackgroundKind;
use support::{GPU_VS_CPU, check_golden, compare, site_view};

struct Case {
    name: &'static str,
    site: &'static str,
    pose: (f64, f64, f64),
    background: BackgroundKind,
}

const CASES: [Case; 3] = [
    Case {
        name: "hrl-254-civic-center",
        site: "hrl-254",
        pose: (135.0, -4.0, 0.0),
        background: BackgroundKind::Sky,
    },
    Case {
        name: "malibu-bluffs-pepperdine-rolled",
        site: "malibu-bluffs",
        pose: (300.0, 2.0, 8.0),
        background: BackgroundKind::Sky,
    },
    Case {
        name: "webster-field-hmd",
        site: "webster-field",
        pose: (110.0, 1.0, 0.0),
        background: BackgroundKind::Black,
    },
];

const SIZE: (u32, u32) = (480, 270);

fn hud() -> HudText {
    HudText { mode: "TEST".into(), status: "golden".into() }
}

fn render(case: &Case, renderer: RendererKind) -> sightline_render::headless::HeadlessFrame {
    let (set, view) = site_view(case.site, case.pose.0, case.pose.1, case.pose.2, SIZE);
    let style = OverlayStyle { background: case.background, ..OverlayStyle::default() };
    render_view(&set, &view, style, &hud(), renderer)
        .unwrap_or_else(|e| panic!("{}: {e} (CI installs mesa-vulkan-drivers for this)", case.name))
}

#[test]
fn gpu_frames_match_their_goldens() {
    for case in &CASES {
        let frame = render(case, RendererKind::Gpu);
        assert!(
            frame.labels.iter().filter(|l| l.shown).count() >= 2,
            "{}: labels in view",
            case.name
        );
        check_golden(case.name, frame.width_px, frame.height_px, &frame.rgba);
    }
}

#[test]
fn the_gpu_and_the_cpu_reference_agree() {
    for case in &CASES {
        let gpu = render(case, RendererKind::Gpu);
        let cpu = render(case, RendererKind::Cpu);
        assert_eq!(gpu.labels, cpu.labels, "same layout");
        let (fraction, _) = compare(&gpu.rgba, &cpu.rgba, GPU_VS_CPU.per_pixel);
        assert!(
            fraction <= GPU_VS_CPU.max_fraction,
            "{}: {:.2} % of pixels differ by more than {} counts",
            case.name,
            100.0 * fraction,
            GPU_VS_CPU.per_pixel
        );
    }
}

fn pixel(frame: &sightline_render::headless::HeadlessFrame, x: u32, y: u32) -> [u8; 4] {
    let i = ((y * frame.width_px + x) * 4) as usize;
    frame.rgba[i..i + 4].try_into().expect("4 bytes")
}

#[test]
fn every_shown_label_has_white_ink_inside_its_box_and_none_outside_them() {
    for case in &CASES {
        let frame = render(case, RendererKind::Gpu);
        let boxes: Vec<[f32; 4]> = frame.labels.iter().filter_map(|l| l.box_px).collect();
        for b in &boxes {
            let mut ink = 0;
            for y in b[1] as u32..b[3] as u32 {
                for x in b[0] as u32..b[2] as u32 {
                    let p = pixel(&frame, x, y);
                    if p[0] > 230 && p[1] > 230 && p[2] > 230 {
                        ink += 1;
                    }
                }
            }
            // A name in 16 px bold has well over 40 fully inked pixels.
            assert!(ink > 40, "{}: only {ink} ink pixels in {b:?}", case.name);
        }
        // The sky and the black background never reach near-white (sky_color's brightest
        // is (0.78, 0.85, 0.92)), so white outside boxes would be a stray glyph. The HUD's
        // top strip and status line are excluded.
        let inside = |x: f32, y: f32| {
            boxes
                .iter()
                .any(|b| x >= b[0] - 1.0 && x <= b[2] + 1.0 && y >= b[1] - 1.0 && y <= b[3] + 1.0)
        };
        for y in 62..frame.height_px - 24 {
            for x in 0..frame.width_px {
                let p = pixel(&frame, x, y);
                if p[0] > 245 && p[1] > 245 && p[2] > 245 {
                    assert!(
                        inside(x as f32 + 0.5, y as f32 + 0.5),
                        "{}: white pixel at ({x}, {y}) outside every label",
                        case.name
                    );
                }
            }
        }
    }
}

/// The HRL site's view at heading 135°, pitch −4°, built into a draw list: the view, the
/// builder (its glyph atlas) and the scene.
fn hrl_scene() -> (
    sightline_core::camera::View,
    sightline_render::overlay::OverlayBuilder,
    sightline_render::scene::Scene,
) {
    let (set, view) = site_view("hrl-254", 135.0, -4.0, 0.0, SIZE);
    let db = sightline_core::landmarks::LandmarkDb::new(set.landmarks.clone());
    let mut builder = sightline_render::overlay::OverlayBuilder::new(OverlayStyle::default());
    let mut scene = sightline_render::scene::Scene::empty();
    builder.build(&view, &db, &hud(), 0.0, &mut scene, None);
    (view, builder, scene)
}

#[test]
fn a_clipped_scene_draws_only_inside_and_is_its_colour_outside_on_both_paths() {
    use sightline_render::scene::Clip;
    let (_, builder, mut scene) = hrl_scene();
    // The viewer's panels: 100 px on the left, 80 on the right.
    let outside = [0.07, 0.075, 0.085, 1.0];
    scene.clip = Some(Clip { min: [100, 0], max: [SIZE.0 - 80, SIZE.1], outside });
    let mut gpu = sightline_render::Offscreen::new().expect("adapter");
    let g = gpu.render_rgba(&scene, &builder.text).expect("renders");
    let c = sightline_render::cpu::render_rgba(&scene, &builder.text);
    let (fraction, _) = compare(&g, &c, GPU_VS_CPU.per_pixel);
    assert!(fraction <= GPU_VS_CPU.max_fraction, "{fraction}");
    // Outside: exactly the colour (the clear; 0.07 × 255 = 17.85 → 18, and so on).
    let want = [18, 19, 22, 255];
    for y in [0, SIZE.1 / 2, SIZE.1 - 1] {
        for x in [0, 99, SIZE.0 - 80, SIZE.0 - 1] {
            let i = ((y * SIZE.0 + x) * 4) as usize;
            assert_eq!(g[i..i + 4], want, "gpu at {x},{y}");
            assert_eq!(c[i..i + 4], want, "cpu at {x},{y}");
        }
    }
    // Inside, below the heading tape and above the horizon (pitch -4°: about 46 px
    // above the centre): mostly sky, bluer than the backdrop (labels cover some).
    let (mut sky, mut n) = (0, 0);
    for y in 64..80 {
        for x in 100..SIZE.0 - 80 {
            let i = ((y * SIZE.0 + x) * 4) as usize;
            sky += usize::from(g[i + 2] > 150);
            n += 1;
        }
    }
    assert!(sky * 2 > n, "{sky} of {n} sky pixels inside the clip");
}

#[test]
fn a_late_latch_draws_the_frame_it_defines_on_both_paths_and_leaves_the_hud() {
    use glam::{Mat3, Vec2};
    use sightline_render::scene::LateLatch;
    let (view, builder, scene) = hrl_scene();
    // The head turned 0.6° right and 0.3° up between the build and the latch: in the
    // built camera's frame (FRD) the latched camera is yawed +0.6° and pitched +0.3°.
    let (yaw, pitch) = (0.6f32.to_radians(), 0.3f32.to_radians());
    let built_from_late = Mat3::from_rotation_z(yaw) * Mat3::from_rotation_y(pitch);
    let latch = LateLatch {
        late_from_built: built_from_late.transpose(),
        ned_from_camera: scene.background.ned_from_camera * built_from_late,
    };
    let latched = scene.latched(&latch);
    // Each label moves with its anchor to where the core's camera model puts the
    // anchor's ray seen from the latched pose (left and down: the world turns against
    // the head), by whole pixels; the HUD stays.
    let late_from_built = latch.late_from_built.as_dmat3();
    let (mut moved, mut fixed) = (0, 0);
    for (before, after) in scene.quads.iter().zip(&latched.quads) {
        let d = Vec2::from_array(after.a) - Vec2::from_array(before.a);
        if before.follows_view == 1 {
            let anchor = Vec2::from_array(before.anchor).as_dvec2();
            let seen = view.camera.project(late_from_built * view.camera.ray(anchor));
            let want = (seen.expect("in front") - anchor).as_vec2();
            assert!((d - want).abs().max_element() <= 0.5 + 1e-3, "{d} vs {want}");
            assert!(want.x < -3.0 && want.y > 1.0, "{want}");
            assert_eq!(d, d.round(), "whole pixels");
            moved += 1;
        } else {
            assert_eq!(d, Vec2::ZERO, "the HUD does not move");
            fixed += 1;
        }
    }
    assert!(moved > 10 && fixed > 10, "{moved} label quads, {fixed} HUD quads");
    // The GPU latched in its shaders draws what `Scene::latched` defines, and the CPU
    // reference of that agrees.
    let mut gpu = sightline_render::Offscreen::new().expect("adapter");
    let by_latch = gpu
        .render_rgba_latched(&scene, &builder.text, &mut |_, _, _, _| {}, &mut || Some(latch))
        .expect("renders");
    let by_scene = gpu.render_rgba(&latched, &builder.text).expect("renders");
    let unlatched = gpu.render_rgba(&scene, &builder.text).expect("renders");
    let (same, _) = compare(&by_latch, &by_scene, 2);
    assert!(same <= 1e-4, "{:.3} % of pixels differ", 100.0 * same);
    let (changed, _) = compare(&by_latch, &unlatched, GPU_VS_CPU.per_pixel);
    assert!(changed > 0.005, "the latch changed the picture ({changed})");
    let cpu = sightline_render::cpu::render_rgba(&latched, &builder.text);
    let (fraction, _) = compare(&by_latch, &cpu, GPU_VS_CPU.per_pixel);
    assert!(fraction <= GPU_VS_CPU.max_fraction, "{fraction}");
}

/// Issue 15: each anchor shows the tracker's bound as a ring of that angular radius,
/// and each label record carries it (`bound_deg`); a static pose (no bound) draws none,
/// nor does a bound too wide to say anything (a quarter of the image).
#[test]
fn each_anchor_shows_its_bound_as_a_ring_of_that_angular_radius() {
    use sightline_core::bound::{Bound, Source};
    let (set, view) = site_view("hrl-254", 135.0, -4.0, 0.0, SIZE);
    let db = sightline_core::landmarks::LandmarkDb::new(set.landmarks.clone());
    let mut builder = sightline_render::overlay::OverlayBuilder::new(OverlayStyle::default());
    let build = |builder: &mut sightline_render::overlay::OverlayBuilder| {
        let (mut scene, mut labels) = (sightline_render::scene::Scene::empty(), Vec::new());
        builder.build(&view, &db, &hud(), 0.0, &mut scene, Some(&mut labels));
        (scene, labels)
    };
    let (plain, plain_labels) = build(&mut builder);
    assert!(plain_labels.iter().all(|l| l.bound_deg.is_none()), "a static pose has no bound");
    // 0.4° at 1σ (0.98° at 95 %), and a DGPS position.
    let bound = Bound {
        orientation_rad: 0.4f64.to_radians(),
        position_m: Some((1.0, 1.5)),
        dominant: Source::Motion,
    };
    builder.bound = Some(bound);
    let (ringed, labels) = build(&mut builder);
    let shown: Vec<_> = labels.iter().filter(|l| l.shown).collect();
    assert!(shown.len() >= 3, "{} labels shown", shown.len());
    for l in &labels {
        let want = bound.at(l.range_m, None).0;
        assert!(l.bound_deg.is_some_and(|b| (b - want).abs() < 1e-9), "{l:?}");
        assert!(want > 0.97 && want < 1.2, "{want}");
    }
    // Two quads a ring (its shadow and itself) for each label shown.
    assert_eq!(ringed.quads.len(), plain.quads.len() + 2 * shown.len());
    // On the ring, the image changes; the focal length turns the angle into pixels.
    let a = sightline_render::cpu::render_rgba(&plain, &builder.text);
    let b = sightline_render::cpu::render_rgba(&ringed, &builder.text);
    let focal = view.camera.focal_px();
    let mut on_ring = 0;
    for l in &shown {
        let r = l.bound_deg.expect("bound").to_radians().tan() * focal;
        let changed = [(r, 0.0), (-r, 0.0), (0.0, r), (0.0, -r)].iter().any(|(dx, dy)| {
            let (x, y) = ((l.anchor_px[0] + dx).round(), (l.anchor_px[1] + dy).round());
            if x < 0.0 || y < 0.0 || x >= f64::from(SIZE.0) || y >= f64::from(SIZE.1) {
                return false;
            }
            let i = ((y as u32 * SIZE.0 + x as u32) * 4) as usize;
            a[i..i + 3].iter().zip(&b[i..i + 3]).any(|(p, q)| p.abs_diff(*q) > 40)
        });
        on_ring += usize::from(changed);
    }
    assert!(on_ring * 2 >= shown.len(), "{on_ring} of {} rings seen", shown.len());
    // Too wide to help: not drawn (the viewer's HUD says why).
    builder.bound = Some(Bound { orientation_rad: 8f64.to_radians(), ..bound });
    let (wide, _) = build(&mut builder);
    assert_eq!(wide.quads.len(), plain.quads.len());
    builder.style.bound_rings = false;
    builder.bound = Some(bound);
    let (off, _) = build(&mut builder);
    assert_eq!(off.quads.len(), plain.quads.len(), "the panel's toggle");
}
