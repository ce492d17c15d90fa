//! Label layout: from projected landmarks to at most N non-overlapping label boxes that
//! stay put from frame to frame.
//!
//! Choice: each candidate scores by priority, closeness to the view centre and range;
//! labels shown last frame get a bonus (hysteresis), so near-ties do not flicker.
//! Placement: greedy in score order. A label keeps the offset from its anchor that it had
//! last frame while that offset still fits, so when the view turns, boxes travel with
//! their anchors, continuously; only when a box no longer fits does it look for the
//! nearest free slot (then with a leader line to its anchor), and it glides there.
//!
//! Knows pixels and sizes only: no geodesy, no fonts, no GPU.

use std::collections::HashMap;

use glam::Vec2;

/// An axis-aligned box in pixels: `min` top-left, `max` bottom-right.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Rect {
    /// Top-left corner.
    pub min: Vec2,
    /// Bottom-right corner.
    pub max: Vec2,
}

impl Rect {
    /// A box from its top-left corner and size.
    #[must_use]
    pub fn from_min_size(min: Vec2, size: Vec2) -> Self {
        Self { min, max: min + size }
    }

    /// Width and height.
    #[must_use]
    pub fn size(&self) -> Vec2 {
        self.max - self.min
    }

    /// Whether the two boxes, each grown by `margin` on every side... share any area.
    #[must_use]
    pub fn overlaps(&self, other: &Rect, margin: f32) -> bool {
        self.min.x < other.max.x + margin
            && other.min.x < self.max.x + margin
            && self.min.y < other.max.y + margin
            && other.min.y < self.max.y + margin
    }

    /// Whether `other` lies wholly inside this box.
    #[must_use]
    pub fn contains_rect(&self, other: &Rect) -> bool {
        other.min.x >= self.min.x
            && other.min.y >= self.min.y
            && other.max.x <= self.max.x
            && other.max.y <= self.max.y
    }

    /// The box grown by `margin` on every side.
    #[must_use]
    pub fn grown(&self, margin: f32) -> Self {
        Self { min: self.min - Vec2::splat(margin), max: self.max + Vec2::splat(margin) }
    }

    /// Whether `p` lies inside the box (edges included).
    #[must_use]
    pub fn contains_point(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.y >= self.min.y && p.x <= self.max.x && p.y <= self.max.y
    }

    /// The point of the box nearest to `p` (p itself when inside).
    #[must_use]
    pub fn nearest_point(&self, p: Vec2) -> Vec2 {
        p.clamp(self.min, self.max)
    }

    /// Whether the segment from `a` to `b` passes through the box's inside (touching an
    /// edge or a corner does not count): the slab test, each axis clipping the segment's
    /// parameter range.
    #[must_use]
    pub fn crossed_by(&self, a: Vec2, b: Vec2) -> bool {
        let d = b - a;
        let (mut t0, mut t1) = (0.0f32, 1.0f32);
        for (p, q, lo, hi) in
            [(a.x, d.x, self.min.x, self.max.x), (a.y, d.y, self.min.y, self.max.y)]
        {
            if q.abs() < 1e-6 {
                if p <= lo || p >= hi {
                    return false;
                }
                continue;
            }
            let (mut u, mut v) = ((lo - p) / q, (hi - p) / q);
            if u > v {
                std::mem::swap(&mut u, &mut v);
            }
            t0 = t0.max(u);
            t1 = t1.min(v);
        }
        // A crossing of some length, not a graze.
        t1 - t0 > 1e-4
    }
}

/// A placed label's leader: from its anchor to the nearest point of its box.
fn leader_of(anchor: Vec2, box_px: &Rect) -> (Vec2, Vec2) {
    (anchor, box_px.nearest_point(anchor))
}

/// A landmark that could be labelled this frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Stable identity across frames (the landmark's index).
    pub key: u32,
    /// Where the landmark projects, pixels.
    pub anchor_px: Vec2,
    /// 0..=10, higher wins.
    pub priority: u8,
    /// Distance to the landmark, metres.
    pub range_m: f32,
}

/// A label placed this frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    /// The candidate's key.
    pub key: u32,
    /// The landmark's projection, pixels.
    pub anchor_px: Vec2,
    /// Where the label is drawn.
    pub box_px: Rect,
    /// The box was moved off its natural place: draw a leader line to the anchor.
    pub leader: bool,
}

/// Tunables; every field has its unit and default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LayoutParams {
    /// At most this many labels (10, the paper's figure).
    pub max_labels: usize,
    /// Gap between the anchor and its box, pixels (8).
    pub gap_px: f32,
    /// Least clearance between two boxes, pixels (4).
    pub clearance_px: f32,
    /// Keep boxes this far inside the image edge, pixels (2).
    pub edge_px: f32,
    /// Score bonus for a label shown last frame (0.15 of a 0..1 score).
    pub hysteresis: f32,
    /// Range at which the range term of the score reaches 0, metres (50 km).
    pub far_range_m: f32,
    /// Time constant with which a box glides to a new slot, seconds (0.12).
    pub glide_s: f32,
}

impl Default for LayoutParams {
    fn default() -> Self {
        Self {
            max_labels: 10,
            gap_px: 8.0,
            clearance_px: 4.0,
            edge_px: 2.0,
            hysteresis: 0.15,
            far_range_m: 50_000.0,
            glide_s: 0.12,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Memory {
    /// Box top-left minus anchor, as drawn last frame.
    offset: Vec2,
    /// Where the box is gliding to, when it is moving to a new slot.
    target: Option<Vec2>,
    /// Its place in last frame's placement order.
    rank: usize,
}

/// Half the size of the mark drawn at an anchor, pixels: boxes keep clear of it.
pub const ANCHOR_MARK_PX: f32 = 5.0;

/// The layout and its memory of the previous frame.
#[derive(Debug, Default)]
pub struct LabelLayout {
    /// Tunables.
    pub params: LayoutParams,
    memory: HashMap<u32, Memory>,
    next_memory: HashMap<u32, Memory>,
    order: Vec<(f32, usize)>,
    /// The scores with the bonus of being reserved last frame instead of shown (which
    /// anchors are reserved).
    base: Vec<(f32, usize)>,
    reserved: Vec<(u32, Vec2)>,
}

impl LabelLayout {
    /// A layout with these tunables and no memory.
    #[must_use]
    pub fn new(params: LayoutParams) -> Self {
        Self { params, ..Self::default() }
    }

    /// Forget the previous frame (a cut to an unrelated view).
    pub fn reset(&mut self) {
        self.memory.clear();
    }

    /// Lay out one frame. `area` is the part of the image boxes may use (the image less
    /// any HUD), pixels; `dt_s` the time since
    /// the previous frame, `size_of` a label's box size in pixels by candidate key (asked
    /// only of the candidates that get a chance to be placed, so a frame with thousands
    /// in view measures a few dozen). Writes the placed labels, best first, into `out`.
    pub fn update(
        &mut self,
        candidates: &[Candidate],
        area: Rect,
        dt_s: f32,
        mut size_of: impl FnMut(u32) -> Vec2,
        out: &mut Vec<Placed>,
    ) {
        out.clear();
        let p = self.params;
        let screen =
            Rect { min: area.min + Vec2::splat(p.edge_px), max: area.max - Vec2::splat(p.edge_px) };
        let centre = 0.5 * (area.min + area.max);
        let half_diagonal = (0.5 * area.size()).length().max(1.0);
        let far = (p.far_range_m / 500.0).ln().max(1e-3);
        self.order.clear();
        self.base.clear();
        for (i, c) in candidates.iter().enumerate() {
            if !c.anchor_px.is_finite() {
                continue;
            }
            let centrality = 1.0 - ((c.anchor_px - centre).length() / half_diagonal).min(1.0);
            let nearness = 1.0 - ((c.range_m.max(500.0) / 500.0).ln() / far).clamp(0.0, 1.0);
            let mut score = 0.5 * f32::from(c.priority) / 10.0 + 0.3 * centrality + 0.2 * nearness;
            let was_reserved = self.reserved.iter().any(|&(k, _)| k == c.key);
            self.base.push((score + if was_reserved { p.hysteresis } else { 0.0 }, i));
            if self.memory.contains_key(&c.key) {
                score += p.hysteresis;
            }
            self.order.push((score, i));
        }
        // Best first; ties by key so the order never depends on input order. With
        // thousands in view only the best few dozen are sorted; the rest only if the
        // placement runs through them.
        let best_first = |a: &(f32, usize), b: &(f32, usize)| {
            b.0.total_cmp(&a.0).then(candidates[a.1].key.cmp(&candidates[b.1].key))
        };
        let mut sorted = p.max_labels.saturating_mul(8).max(16).min(self.order.len());
        if sorted < self.order.len() {
            self.order.select_nth_unstable_by(sorted, best_first);
        }
        self.order[..sorted].sort_unstable_by(best_first);
        self.next_memory.clear();
        let glide =
            if p.glide_s > 0.0 && dt_s > 0.0 { 1.0 - (-dt_s / p.glide_s).exp() } else { 1.0 };
        // The anchors of the labels expected to show: no box may cover one of them. Their
        // own hysteresis is being reserved last frame, not shown: with the shown bonus,
        // which anchors are reserved would follow which labels showed, and a box gliding
        // home could hide a label, free an anchor, turn back and show it again, round and
        // round (a six-frame cycle the stability property found).
        let reserve = p.max_labels.min(self.base.len());
        if reserve < self.base.len() {
            self.base.select_nth_unstable_by(reserve, best_first);
        }
        self.reserved.clear();
        self.reserved.extend(
            self.base[..reserve].iter().map(|&(_, i)| (candidates[i].key, candidates[i].anchor_px)),
        );
        // The chosen few are placed with those already on screen first, in last frame's
        // order, so a shift in scores never reshuffles who gets which space; newcomers
        // follow in score order (the sort is stable), then the rest as fallbacks.
        let head = p.max_labels.min(sorted);
        let memory = &self.memory;
        self.order[..head]
            .sort_by_key(|&(_, i)| memory.get(&candidates[i].key).map_or(usize::MAX, |m| m.rank));
        for j in 0..self.order.len() {
            if out.len() >= p.max_labels {
                break;
            }
            if j == sorted {
                self.order[sorted..].sort_unstable_by(best_first);
                sorted = self.order.len();
            }
            let i = self.order[j].1;
            let c = &candidates[i];
            let size_px = size_of(c.key);
            if !size_px.is_finite() {
                continue;
            }
            let natural = Vec2::new(-0.5 * size_px.x, -p.gap_px - size_px.y);
            let reserved = &self.reserved;
            let fits = |offset: Vec2, out: &[Placed]| {
                let rect = Rect::from_min_size(c.anchor_px + offset, size_px);
                let mark = rect.grown(ANCHOR_MARK_PX);
                // A leader never runs through another label's box: neither this one's,
                // where it is moved off its natural place, nor one already drawn.
                let leader =
                    ((offset - natural).length() > 0.5).then(|| leader_of(c.anchor_px, &rect));
                screen.contains_rect(&rect)
                    && out.iter().all(|o| !o.box_px.overlaps(&rect, p.clearance_px))
                    && !mark.contains_point(c.anchor_px)
                    && reserved.iter().all(|&(_, a)| !mark.contains_point(a))
                    && out.iter().all(|o| !mark.contains_point(o.anchor_px))
                    && leader.is_none_or(|(a, b)| out.iter().all(|o| !o.box_px.crossed_by(a, b)))
                    && out.iter().filter(|o| o.leader).all(|o| {
                        let (a, b) = leader_of(o.anchor_px, &o.box_px);
                        !rect.crossed_by(a, b)
                    })
            };
            // A landmark whose anchor already lies under a placed box cannot be shown.
            if out.iter().any(|o| o.box_px.grown(ANCHOR_MARK_PX).contains_point(c.anchor_px)) {
                continue;
            }
            let remembered = self.memory.get(&c.key).copied();
            let chosen = if let Some(m) = remembered {
                // Where it is heading: its glide target, or where it was drawn (so boxes
                // travel with their anchors); home to the natural place once that is free.
                let mut target = m.target.unwrap_or(m.offset);
                if (target - natural).length() > 0.5 && fits(natural, out) {
                    target = natural;
                }
                let target = if fits(target, out) {
                    Some(target)
                } else {
                    best_slot(c.anchor_px, size_px, natural, &screen, Some(m.offset), |o| {
                        fits(o, out)
                    })
                };
                target.map(|target| {
                    let step = m.offset + (target - m.offset) * glide;
                    if (target - step).length() < 0.5 || !fits(step, out) {
                        // Arrived, or the way is blocked: snap.
                        Memory { offset: target, target: None, rank: 0 }
                    } else {
                        Memory { offset: step, target: Some(target), rank: 0 }
                    }
                })
            } else {
                best_slot(c.anchor_px, size_px, natural, &screen, None, |o| fits(o, out))
                    .map(|offset| Memory { offset, target: None, rank: 0 })
            };
            let Some(mut m) = chosen else { continue };
            m.rank = out.len();
            out.push(Placed {
                key: c.key,
                anchor_px: c.anchor_px,
                box_px: Rect::from_min_size(c.anchor_px + m.offset, size_px),
                leader: (m.offset - natural).length() > 0.5,
            });
            self.next_memory.insert(c.key, m);
        }
        std::mem::swap(&mut self.memory, &mut self.next_memory);
    }
}

/// The free slot nearest to the natural one (and to where the box was), or `None`.
fn best_slot(
    anchor_px: Vec2,
    size_px: Vec2,
    natural: Vec2,
    screen: &Rect,
    previous: Option<Vec2>,
    fits: impl Fn(Vec2) -> bool,
) -> Option<Vec2> {
    let (w, h) = (size_px.x, size_px.y);
    let gap = -natural.y - h;
    let step = h + 4.0;
    let mut slots: Vec<Vec2> = Vec::with_capacity(48);
    for k in 0..5 {
        let dy = step * k as f32;
        slots.push(Vec2::new(natural.x, natural.y - dy)); // above, stacked upward
        slots.push(Vec2::new(natural.x, gap + dy)); // below
        for dx in [-0.5 * w - 4.0, 0.5 * w + 4.0, -w, w] {
            slots.push(Vec2::new(natural.x + dx, natural.y - dy));
            slots.push(Vec2::new(natural.x + dx, gap + dy));
        }
    }
    slots.push(Vec2::new(gap, -0.5 * h)); // right of the anchor
    slots.push(Vec2::new(-gap - w, -0.5 * h)); // left of the anchor
    // Each slot also pushed inside the image, for anchors near an edge.
    let n = slots.len();
    for i in 0..n {
        let s = slots[i];
        let min = anchor_px + s;
        let shifted = min.clamp(screen.min, (screen.max - size_px).max(screen.min));
        slots.push(shifted - anchor_px);
    }
    let cost = |s: Vec2| (s - natural).length() + previous.map_or(0.0, |p| 0.5 * (s - p).length());
    slots.into_iter().filter(|s| fits(*s)).min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCREEN: Rect = Rect { min: Vec2::ZERO, max: Vec2::new(1280.0, 720.0) };

    fn size(_: u32) -> Vec2 {
        Vec2::new(120.0, 30.0)
    }

    fn cand(key: u32, x: f32, y: f32, priority: u8) -> Candidate {
        Candidate { key, anchor_px: Vec2::new(x, y), priority, range_m: 2000.0 }
    }

    #[test]
    fn a_segment_crosses_a_box_only_through_its_inside() {
        let r = Rect { min: Vec2::new(10.0, 10.0), max: Vec2::new(20.0, 20.0) };
        assert!(r.crossed_by(Vec2::new(0.0, 15.0), Vec2::new(30.0, 15.0)));
        assert!(r.crossed_by(Vec2::new(0.0, 0.0), Vec2::new(15.0, 15.0)), "ends inside");
        assert!(!r.crossed_by(Vec2::new(0.0, 0.0), Vec2::new(9.0, 30.0)));
        assert!(!r.crossed_by(Vec2::new(0.0, 10.0), Vec2::new(30.0, 10.0)), "along an edge");
        assert!(!r.crossed_by(Vec2::new(15.0, 0.0), Vec2::new(15.0, 10.0)), "up to an edge");
        assert!(r.crossed_by(Vec2::new(15.0, 0.0), Vec2::new(15.0, 30.0)), "vertical, through");
        assert!(!r.crossed_by(Vec2::new(25.0, 0.0), Vec2::new(25.0, 30.0)), "vertical, beside");
    }

    #[test]
    fn a_lone_label_sits_centred_above_its_anchor_without_a_leader() {
        let mut layout = LabelLayout::default();
        let mut out = Vec::new();
        layout.update(&[cand(7, 640.0, 360.0, 5)], SCREEN, 0.0, size, &mut out);
        assert_eq!(out.len(), 1);
        let b = out[0].box_px;
        assert_eq!(b.min, Vec2::new(580.0, 322.0));
        assert_eq!(b.max, Vec2::new(700.0, 352.0));
        assert!(!out[0].leader);
    }

    #[test]
    fn crowded_anchors_get_separate_boxes_and_leaders() {
        let mut layout = LabelLayout::default();
        let mut out = Vec::new();
        let c: Vec<_> = (0..4).map(|i| cand(i, 640.0 + 3.0 * i as f32, 360.0, 5)).collect();
        layout.update(&c, SCREEN, 0.0, size, &mut out);
        assert_eq!(out.len(), 4);
        for (i, a) in out.iter().enumerate() {
            for b in &out[i + 1..] {
                assert!(!a.box_px.overlaps(&b.box_px, 0.0));
            }
        }
        assert_eq!(out.iter().filter(|p| p.leader).count(), 3);
    }

    #[test]
    fn at_most_max_labels_and_the_most_important_win() {
        // 30 landmarks on a ring around the centre at one range: only priority differs.
        let mut layout = LabelLayout::default();
        let mut out = Vec::new();
        let c: Vec<_> = (0..30)
            .map(|i| {
                let a = i as f32 / 30.0 * std::f32::consts::TAU;
                cand(i, 640.0 + 250.0 * a.cos(), 360.0 + 250.0 * a.sin(), (i % 11) as u8)
            })
            .collect();
        layout.update(&c, SCREEN, 0.0, size, &mut out);
        assert_eq!(out.len(), 10);
        let mut shown: Vec<u8> = out.iter().map(|p| c[p.key as usize].priority).collect();
        shown.sort_unstable();
        // Priorities 10, 9, 8 occur twice each among 0..30 (i % 11), 7..=6 three times.
        assert!(shown[0] >= 6, "{shown:?}");
    }

    #[test]
    fn a_box_that_had_to_move_glides_back_when_its_spot_frees() {
        let mut layout = LabelLayout::default();
        let viewport = SCREEN;
        let mut out = Vec::new();
        // (Beside, not under: a box moved below its anchor has no way home above it but
        // across its own anchor, and jumps.)
        let both = [cand(0, 640.0, 360.0, 9), cand(1, 700.0, 360.0, 5)];
        layout.update(&both, viewport, 0.0, size, &mut out);
        let moved = out.iter().find(|p| p.key == 1).expect("placed").box_px;
        assert!(out.iter().find(|p| p.key == 1).expect("placed").leader);
        // The important one leaves the view: the other heads home, not in one jump.
        layout.update(&both[1..], viewport, 1.0 / 60.0, size, &mut out);
        let first_step = out[0].box_px;
        let home = Rect::from_min_size(Vec2::new(640.0, 322.0), Vec2::new(120.0, 30.0));
        assert_ne!(first_step, home);
        assert!((first_step.min - home.min).length() < (moved.min - home.min).length());
        for _ in 0..120 {
            layout.update(&both[1..], viewport, 1.0 / 60.0, size, &mut out);
        }
        assert_eq!(out[0].box_px, home);
        assert!(!out[0].leader);
    }
}
