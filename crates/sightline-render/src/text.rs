//! Text: the bundled fonts (DejaVu Sans, `assets/fonts`), measurement for layout, and a
//! glyph atlas that rasterizes each (face, size, character) once on the CPU. The
//! renderers upload or read the atlas; this module knows no GPU.

use std::collections::HashMap;

use glam::Vec2;

pub use sightline_core::fonts::{BOLD_TTF, REGULAR_TTF};

/// Which typeface.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Face {
    /// DejaVu Sans.
    Regular,
    /// DejaVu Sans Bold.
    Bold,
}

/// Atlas side, texels. 1024² holds several thousand label-sized glyphs.
pub const ATLAS_SIZE: u32 = 1024;

/// Where one rasterized glyph lives in the atlas and how it sits on the baseline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlyphSlot {
    /// Top-left texel in the atlas.
    pub atlas_min: [u32; 2],
    /// Bitmap size, texels (= pixels on screen).
    pub size: [u32; 2],
    /// Bitmap's left edge relative to the pen, pixels.
    pub left_px: i32,
    /// Bitmap's top edge above the baseline, pixels.
    pub top_px: i32,
}

/// One glyph to draw: an atlas region copied 1:1 to a whole-pixel position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GlyphQuad {
    /// Top-left pixel on the target.
    pub dst_min: Vec2,
    /// The atlas region.
    pub slot: GlyphSlot,
}

/// The bundled fonts, parsed once per process (parsing takes tens of milliseconds).
fn fonts() -> &'static (fontdue::Font, fontdue::Font) {
    static FONTS: std::sync::OnceLock<(fontdue::Font, fontdue::Font)> = std::sync::OnceLock::new();
    FONTS.get_or_init(|| {
        let load = |bytes: &'static [u8]| {
            fontdue::Font::from_bytes(bytes, fontdue::FontSettings::default())
                .expect("the bundled DejaVu fonts parse")
        };
        (load(REGULAR_TTF), load(BOLD_TTF))
    })
}

/// The fonts and the glyph atlas (one R8 coverage image).
pub struct Text {
    regular: &'static fontdue::Font,
    bold: &'static fontdue::Font,
    slots: HashMap<(Face, u16, char), Option<GlyphSlot>>,
    /// Coverage, one byte per texel, row-major, `ATLAS_SIZE` square.
    pixels: Vec<u8>,
    shelf_x: u32,
    shelf_y: u32,
    shelf_h: u32,
    /// Bumped whenever texels change, so renderers know to upload.
    generation: u64,
    overflowed: bool,
}

impl std::fmt::Debug for Text {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Text")
            .field("glyphs", &self.slots.len())
            .field("generation", &self.generation)
            .finish_non_exhaustive()
    }
}

impl Text {
    /// Load the bundled fonts.
    #[must_use]
    pub fn new() -> Self {
        let (regular, bold) = fonts();
        Self {
            regular,
            bold,
            slots: HashMap::new(),
            pixels: vec![0; (ATLAS_SIZE * ATLAS_SIZE) as usize],
            shelf_x: 1,
            shelf_y: 1,
            shelf_h: 0,
            generation: 1,
            overflowed: false,
        }
    }

    fn font(&self, face: Face) -> &fontdue::Font {
        match face {
            Face::Regular => self.regular,
            Face::Bold => self.bold,
        }
    }

    /// Ascent and descent (positive down) of a line at `size_px`, pixels.
    #[must_use]
    pub fn line_metrics(&self, face: Face, size_px: f32) -> (f32, f32) {
        self.font(face)
            .horizontal_line_metrics(size_px)
            .map_or((0.8 * size_px, 0.2 * size_px), |m| (m.ascent, -m.descent))
    }

    /// The advance width of `text` at `size_px`, pixels (kerning included).
    #[must_use]
    pub fn width(&self, face: Face, size_px: f32, text: &str) -> f32 {
        let font = self.font(face);
        let mut width = 0.0;
        let mut prev = None;
        for ch in text.chars() {
            if let Some(p) = prev {
                width += font.horizontal_kern(p, ch, size_px).unwrap_or(0.0);
            }
            width += font.metrics(ch, size_px).advance_width;
            prev = Some(ch);
        }
        width
    }

    /// The atlas texels, `ATLAS_SIZE` × `ATLAS_SIZE`, one coverage byte each.
    #[must_use]
    pub fn atlas_pixels(&self) -> &[u8] {
        &self.pixels
    }

    /// Changes whenever the atlas's texels change.
    #[must_use]
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Whether a glyph found no room in the atlas since the last [`Text::begin_frame`]
    /// (it was left out of the frame).
    #[must_use]
    pub fn overflowed(&self) -> bool {
        self.overflowed
    }

    /// Call between frames: if the atlas ran full during the last one, start it afresh
    /// (the next frame re-rasterizes what it needs).
    pub fn begin_frame(&mut self) {
        if self.overflowed {
            self.slots.clear();
            self.pixels.fill(0);
            (self.shelf_x, self.shelf_y, self.shelf_h) = (1, 1, 0);
            self.generation += 1;
            self.overflowed = false;
        }
    }

    fn slot(&mut self, face: Face, size_px: f32, ch: char) -> Option<GlyphSlot> {
        let key = (face, (size_px * 4.0).round() as u16, ch);
        if let Some(slot) = self.slots.get(&key) {
            return *slot;
        }
        let (metrics, bitmap) = self.font(face).rasterize(ch, size_px);
        let (w, h) = (metrics.width as u32, metrics.height as u32);
        let slot = if w == 0 || h == 0 {
            None
        } else {
            if self.shelf_x + w + 1 > ATLAS_SIZE {
                self.shelf_x = 1;
                self.shelf_y += self.shelf_h + 1;
                self.shelf_h = 0;
            }
            if self.shelf_y + h + 1 > ATLAS_SIZE {
                self.overflowed = true;
                return None;
            }
            let (x0, y0) = (self.shelf_x, self.shelf_y);
            for row in 0..h {
                let dst = ((y0 + row) * ATLAS_SIZE + x0) as usize;
                let src = (row * w) as usize;
                self.pixels[dst..dst + w as usize].copy_from_slice(&bitmap[src..src + w as usize]);
            }
            self.shelf_x += w + 1;
            self.shelf_h = self.shelf_h.max(h);
            self.generation += 1;
            Some(GlyphSlot {
                atlas_min: [x0, y0],
                size: [w, h],
                left_px: metrics.xmin,
                top_px: metrics.ymin + h as i32,
            })
        };
        self.slots.insert(key, slot);
        slot
    }

    /// Lay out `text` with its baseline starting at `pen` (pixels), appending one quad per
    /// visible glyph. Glyphs snap to whole pixels so they stay crisp and identical on the
    /// GPU and CPU paths.
    pub fn layout(
        &mut self,
        face: Face,
        size_px: f32,
        text: &str,
        pen: Vec2,
        out: &mut Vec<GlyphQuad>,
    ) {
        let mut x = pen.x;
        let baseline = pen.y.round();
        let mut prev = None;
        for ch in text.chars() {
            if let Some(p) = prev {
                x += self.font(face).horizontal_kern(p, ch, size_px).unwrap_or(0.0);
            }
            if let Some(slot) = self.slot(face, size_px, ch) {
                out.push(GlyphQuad {
                    dst_min: Vec2::new(
                        x.round() + slot.left_px as f32,
                        baseline - slot.top_px as f32,
                    ),
                    slot,
                });
            }
            x += self.font(face).metrics(ch, size_px).advance_width;
            prev = Some(ch);
        }
    }
}

impl Default for Text {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_atlas_starts_afresh_on_the_next_frame() {
        let mut text = Text::new();
        let mut quads = Vec::new();
        // Ever larger glyphs until the 1024² atlas has no room left.
        let mut size = 20.0;
        while !text.overflowed() && size < 2000.0 {
            text.layout(Face::Bold, size, "MW@", Vec2::ZERO, &mut quads);
            size += 7.0;
        }
        assert!(text.overflowed(), "the atlas filled up");
        text.begin_frame();
        assert!(!text.overflowed());
        quads.clear();
        text.layout(Face::Bold, 16.0, "M", Vec2::ZERO, &mut quads);
        assert_eq!(quads.len(), 1);
        assert_eq!(quads[0].slot.atlas_min, [1, 1], "packing restarted at the corner");
    }

    #[test]
    fn glyphs_are_rasterized_once_and_cover_ink() {
        let mut text = Text::new();
        let mut quads = Vec::new();
        text.layout(Face::Bold, 16.0, "Malibu", Vec2::new(10.0, 40.0), &mut quads);
        assert_eq!(quads.len(), 6);
        let generation = text.generation();
        quads.clear();
        text.layout(Face::Bold, 16.0, "Malibu", Vec2::new(10.0, 80.0), &mut quads);
        assert_eq!(text.generation(), generation, "cached glyphs are reused");
        let m = quads[0].slot;
        let ink: u32 = (0..m.size[1])
            .flat_map(|r| {
                let start = ((m.atlas_min[1] + r) * ATLAS_SIZE + m.atlas_min[0]) as usize;
                text.atlas_pixels()[start..start + m.size[0] as usize].to_vec()
            })
            .map(u32::from)
            .sum();
        assert!(ink > 1000, "'M' has ink in the atlas: {ink}");
        // Layout width and measured width agree to rounding.
        let last = quads.last().expect("glyphs");
        let w = text.width(Face::Bold, 16.0, "Malibu");
        assert!((last.dst_min.x + last.slot.size[0] as f32 - 10.0 - w).abs() < 3.0);
    }
}
