//! The CPU reference renderer: the same [`Scene`] drawn with tiny-skia (boxes and lines
//! by its path rasterizer, glyphs and background per pixel). An independent second
//! implementation that tests compare the GPU against, and a way to get a frame on a
//! machine with no GPU driver at all (`sightline render --renderer cpu`).

use tiny_skia::{FillRule, Paint, PathBuilder, Pixmap, Stroke, Transform};

use crate::scene::{BackgroundKind, QuadKind, Rgba, Scene, sky_color};
use crate::text::{ATLAS_SIZE, Text};

fn paint(color: Rgba) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(
        (color[0] * 255.0).round() as u8,
        (color[1] * 255.0).round() as u8,
        (color[2] * 255.0).round() as u8,
        (color[3] * 255.0).round() as u8,
    );
    p.anti_alias = true;
    p
}

fn push_rounded(pb: &mut PathBuilder, x0: f32, y0: f32, x1: f32, y1: f32, radius: f32) {
    let r = radius.min(0.5 * (x1 - x0)).min(0.5 * (y1 - y0)).max(0.0);
    // Cubic arcs with the usual κ = 0.5523 control distance.
    let k = 0.552_284_8 * r;
    pb.move_to(x0 + r, y0);
    pb.line_to(x1 - r, y0);
    pb.cubic_to(x1 - r + k, y0, x1, y0 + r - k, x1, y0 + r);
    pb.line_to(x1, y1 - r);
    pb.cubic_to(x1, y1 - r + k, x1 - r + k, y1, x1 - r, y1);
    pb.line_to(x0 + r, y1);
    pb.cubic_to(x0 + r - k, y1, x0, y1 - r + k, x0, y1 - r);
    pb.line_to(x0, y0 + r);
    pb.cubic_to(x0, y0 + r - k, x0 + r - k, y0, x0 + r, y0);
    pb.close();
}

/// Draw `scene` into tightly packed RGBA8 rows (opaque where the background is).
#[must_use]
pub fn render_rgba(scene: &Scene, text: &Text) -> Vec<u8> {
    let (w, h) = (scene.width_px, scene.height_px);
    let Some(mut pixmap) = Pixmap::new(w.max(1), h.max(1)) else {
        return Vec::new();
    };
    pixmap.fill(tiny_skia::Color::BLACK);
    let bg = &scene.background;
    if bg.kind == BackgroundKind::Sky {
        let data = pixmap.data_mut();
        for y in 0..h {
            for x in 0..w {
                // Sample at the pixel centre, as the fragment shader does.
                let ray_camera = glam::Vec3::new(
                    1.0,
                    (x as f32 + 0.5 - 0.5 * w as f32) / bg.focal_px,
                    (y as f32 + 0.5 - 0.5 * h as f32) / bg.focal_px,
                );
                let ray = bg.ned_from_camera * ray_camera;
                let c = sky_color(-ray.z / ray.length(), bg.horizon_dip_rad.sin());
                let i = ((y * w + x) * 4) as usize;
                for k in 0..3 {
                    data[i + k] = (c[k].clamp(0.0, 1.0) * 255.0).round() as u8;
                }
                data[i + 3] = 255;
            }
        }
    }
    let atlas = text.atlas_pixels();
    for q in &scene.quads {
        match q.kind {
            k if k == QuadKind::Box as u32 => {
                let [x0, y0] = q.a;
                let [x1, y1] = q.b;
                let r = q.radius_or_width;
                let b = q.border_px;
                if b > 0.0 {
                    // The border ring (even-odd), then the fill inside it, so a
                    // translucent fill does not show the border through it.
                    let mut pb = PathBuilder::new();
                    push_rounded(&mut pb, x0, y0, x1, y1, r);
                    push_rounded(&mut pb, x0 + b, y0 + b, x1 - b, y1 - b, (r - b).max(0.0));
                    if let Some(path) = pb.finish() {
                        pixmap.fill_path(
                            &path,
                            &paint(q.border_color),
                            FillRule::EvenOdd,
                            Transform::identity(),
                            None,
                        );
                    }
                    let mut pb = PathBuilder::new();
                    push_rounded(&mut pb, x0 + b, y0 + b, x1 - b, y1 - b, (r - b).max(0.0));
                    if let Some(path) = pb.finish() {
                        pixmap.fill_path(
                            &path,
                            &paint(q.color),
                            FillRule::Winding,
                            Transform::identity(),
                            None,
                        );
                    }
                } else {
                    let mut pb = PathBuilder::new();
                    push_rounded(&mut pb, x0, y0, x1, y1, r);
                    if let Some(path) = pb.finish() {
                        pixmap.fill_path(
                            &path,
                            &paint(q.color),
                            FillRule::Winding,
                            Transform::identity(),
                            None,
                        );
                    }
                }
            }
            k if k == QuadKind::Line as u32 => {
                let mut pb = PathBuilder::new();
                pb.move_to(q.a[0], q.a[1]);
                pb.line_to(q.b[0], q.b[1]);
                if let Some(path) = pb.finish() {
                    let stroke = Stroke { width: q.radius_or_width, ..Stroke::default() };
                    pixmap.stroke_path(
                        &path,
                        &paint(q.color),
                        &stroke,
                        Transform::identity(),
                        None,
                    );
                }
            }
            _ => {
                // Glyph: coverage texels composited source-over, premultiplied.
                let (gx, gy) = (q.a[0] as i64, q.a[1] as i64);
                let gw = (q.b[0] - q.a[0]) as i64;
                let gh = (q.b[1] - q.a[1]) as i64;
                let (u0, v0) = (q.uv[0] as i64, q.uv[1] as i64);
                let data = pixmap.data_mut();
                for ty in 0..gh {
                    let py = gy + ty;
                    if py < 0 || py >= i64::from(h) {
                        continue;
                    }
                    for tx in 0..gw {
                        let px = gx + tx;
                        if px < 0 || px >= i64::from(w) {
                            continue;
                        }
                        let texel = atlas[((v0 + ty) * i64::from(ATLAS_SIZE) + u0 + tx) as usize];
                        if texel == 0 {
                            continue;
                        }
                        let a = q.color[3] * f32::from(texel) / 255.0;
                        let i = ((py * i64::from(w) + px) * 4) as usize;
                        for k in 0..3 {
                            let dst = f32::from(data[i + k]) / 255.0;
                            data[i + k] =
                                ((q.color[k] * a + dst * (1.0 - a)) * 255.0).round() as u8;
                        }
                        let dst_a = f32::from(data[i + 3]) / 255.0;
                        data[i + 3] = ((a + dst_a * (1.0 - a)) * 255.0).round() as u8;
                    }
                }
            }
        }
    }
    // Outside the clip: its colour (the GPU path clears there and draws nothing).
    if let Some(c) = scene.clip {
        let outside = c.outside.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8);
        let data = pixmap.data_mut();
        for y in 0..h {
            for x in 0..w {
                if x < c.min[0] || x >= c.max[0] || y < c.min[1] || y >= c.max[1] {
                    let i = ((y * w + x) * 4) as usize;
                    data[i..i + 3].copy_from_slice(&outside[..3]);
                    data[i + 3] = 255;
                }
            }
        }
    }
    // Cleared to opaque black, so every pixel stays opaque: premultiplied = straight.
    pixmap.take()
}
