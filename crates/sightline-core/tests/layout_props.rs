//! Properties of the label layout over random scenes (proptest): boxes never overlap and
//! stay on the image, no leader runs through another box; small view motions move boxes with their anchors, without changing
//! which labels show.

use glam::Vec2;
use proptest::prelude::*;
use sightline_core::layout::{ANCHOR_MARK_PX, Candidate, LabelLayout, LayoutParams, Placed, Rect};

const VIEWPORT: Vec2 = Vec2::new(1280.0, 720.0);

type Row = (f32, f32, u8, f32, f32, f32);

/// Anchors spread over a region or bunched in a cluster (a skyline seen from far away),
/// with label widths up to `max_w` and heights up to `max_h`.
fn scenes(
    region: (std::ops::Range<f32>, std::ops::Range<f32>),
    max_w: f32,
    max_h: f32,
) -> impl Strategy<Value = Vec<(Candidate, Vec2)>> {
    let row = move |x: std::ops::Range<f32>, y: std::ops::Range<f32>| {
        (x, y, 0u8..=10, 500.0f32..60_000.0, 60.0f32..max_w, 24.0f32..max_h)
    };
    let (xs, ys) = region;
    let spread = prop::collection::vec(row(xs.clone(), ys.clone()), 1..60);
    let centres = (xs.start + 60.0..xs.end - 60.0, ys.start + 40.0..ys.end - 40.0);
    let clustered = centres.prop_flat_map(move |(cx, cy)| {
        prop::collection::vec(row(cx - 60.0..cx + 60.0, cy - 40.0..cy + 40.0), 2..40)
    });
    prop_oneof![spread, clustered].prop_map(|rows: Vec<Row>| {
        rows.into_iter()
            .enumerate()
            .map(|(i, (x, y, priority, range_m, w, h))| {
                let anchor_px = Vec2::new(x, y);
                (Candidate { key: i as u32, anchor_px, priority, range_m }, Vec2::new(w, h))
            })
            .collect()
    })
}

/// Anywhere on the image, boxes up to wider than half of it.
fn scene() -> impl Strategy<Value = Vec<(Candidate, Vec2)>> {
    scenes((0.0..1280.0, 0.0..720.0), 700.0, 60.0)
}

/// Well inside the image, for the stability property (the edges make boxes yield).
fn central_scene() -> impl Strategy<Value = Vec<(Candidate, Vec2)>> {
    scenes((300.0..980.0, 200.0..600.0), 240.0, 40.0)
}

fn run(layout: &mut LabelLayout, scene: &[(Candidate, Vec2)], shift: Vec2, dt: f32) -> Vec<Placed> {
    let cands: Vec<Candidate> =
        scene.iter().map(|(c, _)| Candidate { anchor_px: c.anchor_px + shift, ..*c }).collect();
    let mut out = Vec::new();
    layout.update(
        &cands,
        Rect { min: Vec2::ZERO, max: VIEWPORT },
        dt,
        |k| scene[k as usize].1,
        &mut out,
    );
    out
}

fn assert_valid(out: &[Placed], params: &LayoutParams) {
    let screen = Rect { min: Vec2::ZERO, max: VIEWPORT };
    assert!(out.len() <= params.max_labels);
    for (i, a) in out.iter().enumerate() {
        assert!(screen.contains_rect(&a.box_px), "{a:?} leaves the image");
        // Boxes keep their clearance from each other.
        for b in &out[i + 1..] {
            assert!(
                !a.box_px.overlaps(&b.box_px, params.clearance_px - 1e-3),
                "{a:?} crowds {b:?}"
            );
        }
        // No box hides an anchor mark, its own included; no leader runs through
        // another label's box (issue 15: in the HMD view at the HRL site one did).
        for b in out {
            assert!(
                !a.box_px.grown(ANCHOR_MARK_PX - 1e-3).contains_point(b.anchor_px),
                "{a:?} hides the anchor of {b:?}"
            );
            if b.leader && b.key != a.key {
                let end = b.box_px.nearest_point(b.anchor_px);
                assert!(
                    !a.box_px.crossed_by(b.anchor_px, end),
                    "{b:?}'s leader runs through {a:?}"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn boxes_never_overlap_and_stay_on_the_image(scene in scene(), frames in 1usize..4) {
        let mut layout = LabelLayout::default();
        for f in 0..frames {
            let out = run(&mut layout, &scene, Vec2::new(3.0 * f as f32, -2.0 * f as f32), 1.0 / 60.0);
            assert_valid(&out, &layout.params);
        }
    }

    #[test]
    fn a_small_turn_moves_boxes_with_their_anchors(
        scene in central_scene(),
        dx in -4.0f32..4.0,
        dy in -4.0f32..4.0,
    ) {
        let mut layout = LabelLayout::default();
        // Let the layout settle (gliding boxes arrive), as it would while the user looks.
        let mut before = run(&mut layout, &scene, Vec2::ZERO, 1.0 / 60.0);
        for _ in 0..120 {
            before = run(&mut layout, &scene, Vec2::ZERO, 1.0 / 60.0);
        }
        let after = run(&mut layout, &scene, Vec2::new(dx, dy), 1.0 / 60.0);
        assert_valid(&after, &layout.params);
        let shift = Vec2::new(dx, dy);
        // Away from the image edges (where a box may have to yield and so push others
        // about), every label stays, and moves exactly as its anchor did: no jumps, no
        // flicker.
        let inner = Rect { min: Vec2::splat(8.0), max: VIEWPORT - Vec2::splat(8.0) };
        let away_from_edges = before.iter().all(|b| {
            inner.contains_rect(&Rect { min: b.box_px.min + shift, max: b.box_px.max + shift })
        });
        prop_assume!(away_from_edges);
        for b in &before {
            let moved = Rect { min: b.box_px.min + shift, max: b.box_px.max + shift };
            let a = after.iter().find(|a| a.key == b.key);
            prop_assert!(a.is_some(), "label {} vanished after a {shift} shift", b.key);
            let a = a.expect("checked");
            prop_assert!((a.box_px.min - moved.min).length() < 1e-3, "label {} jumped: {:?} -> {:?}", b.key, b.box_px, a.box_px);
        }
    }
}
