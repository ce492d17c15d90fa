// Quads: rounded boxes, glyphs from the atlas and line segments, one instance each,
// drawn as a 4-vertex strip by one of three pipelines (fs_box, fs_glyph, fs_line). Colours are sRGB-encoded with straight alpha; the output
// is premultiplied for (One, OneMinusSrcAlpha) blending, which is what the CPU
// reference (tiny-skia, src/render/cpu.rs) does too.

struct Globals {
    viewport_focal_dip: vec4<f32>,
    ned_from_camera_0: vec4<f32>,
    ned_from_camera_1: vec4<f32>,
    ned_from_camera_2: vec4<f32>,
    image_size: vec4<f32>,
    // Columns of the late latch's late_from_built (identity without one).
    late_from_built_0: vec4<f32>,
    late_from_built_1: vec4<f32>,
    late_from_built_2: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;
@group(0) @binding(1) var atlas: texture_2d<f32>;

struct Instance {
    @location(0) a: vec2<f32>,
    @location(1) b: vec2<f32>,
    @location(2) uv: vec2<f32>,
    @location(3) radius_or_width: f32,
    @location(4) border_px: f32,
    @location(5) color: vec4<f32>,
    @location(6) border_color: vec4<f32>,
    @location(7) kind: u32,
    @location(8) anchor: vec2<f32>,
    @location(9) follows_view: u32,
};

struct Varyings {
    @builtin(position) position: vec4<f32>,
    // Box: pixel position. Line: (along, across) in pixels from `a`.
    @location(0) local: vec2<f32>,
    @location(1) @interpolate(flat) a: vec2<f32>,
    @location(2) @interpolate(flat) b: vec2<f32>,
    @location(3) @interpolate(flat) uv: vec2<f32>,
    @location(4) @interpolate(flat) params: vec2<f32>,
    @location(5) @interpolate(flat) color: vec4<f32>,
    @location(6) @interpolate(flat) border_color: vec4<f32>,
    @location(7) @interpolate(flat) kind: u32,
};

const KIND_BOX: u32 = 0u;
const KIND_GLYPH: u32 = 1u;
const KIND_LINE: u32 = 2u;

// The late latch (crates/sightline-render/src/scene.rs, LateLatch::shift: the same sum): a label moves as
// one piece, by whole pixels, to where the latched rotation puts its anchor.
fn latch_shift(anchor: vec2<f32>) -> vec2<f32> {
    let size = globals.viewport_focal_dip.xy;
    let f = globals.viewport_focal_dip.z;
    let c = 0.5 * size;
    let ray = vec3<f32>(1.0, (anchor.x - c.x) / f, (anchor.y - c.y) / f);
    let m = mat3x3<f32>(globals.late_from_built_0.xyz, globals.late_from_built_1.xyz, globals.late_from_built_2.xyz);
    let r = m * ray;
    if r.x <= 1e-6 {
        return vec2<f32>(0.0);
    }
    let moved = c + f * vec2<f32>(r.y, r.z) / r.x;
    return round(moved - anchor);
}

@vertex
fn vs_main(@builtin(vertex_index) index: u32, instance: Instance) -> Varyings {
    var q = instance;
    if q.follows_view == 1u {
        let d = latch_shift(q.anchor);
        q.a = q.a + d;
        q.b = q.b + d;
    }
    let corner = vec2<f32>(f32(index & 1u), f32(index >> 1u));
    var p: vec2<f32>;
    var local: vec2<f32>;
    if q.kind == KIND_LINE {
        let d = q.b - q.a;
        let len = max(length(d), 1e-6);
        let dir = d / len;
        let normal = vec2<f32>(-dir.y, dir.x);
        let half_w = 0.5 * q.radius_or_width + 1.0;
        let along = -1.0 + corner.x * (len + 2.0);
        let across = -half_w + corner.y * 2.0 * half_w;
        p = q.a + dir * along + normal * across;
        local = vec2<f32>(along, across);
    } else if q.kind == KIND_GLYPH {
        p = mix(q.a, q.b, corner);
        local = p;
    } else {
        // One pixel of margin for the anti-aliased edge.
        p = mix(q.a - 1.0, q.b + 1.0, corner);
        local = p;
    }
    var out: Varyings;
    let size = globals.viewport_focal_dip.xy;
    out.position = vec4<f32>(p.x / size.x * 2.0 - 1.0, 1.0 - p.y / size.y * 2.0, 0.0, 1.0);
    out.local = local;
    out.a = q.a;
    out.b = q.b;
    out.uv = q.uv;
    out.params = vec2<f32>(q.radius_or_width, q.border_px);
    out.color = q.color;
    out.border_color = q.border_color;
    out.kind = q.kind;
    return out;
}

// Signed distance to a rounded box (negative inside).
fn rounded_box_sdf(p: vec2<f32>, half_size: vec2<f32>, radius: f32) -> f32 {
    let r = min(radius, min(half_size.x, half_size.y));
    let q = abs(p) - half_size + r;
    return length(max(q, vec2<f32>(0.0))) + min(max(q.x, q.y), 0.0) - r;
}

// One fragment entry point per kind, each its own pipeline: a software rasterizer runs
// every side of a branch, so one shader with three branches would cost all three.

@fragment
fn fs_box(v: Varyings) -> @location(0) vec4<f32> {
    let centre = 0.5 * (v.a + v.b);
    let d = rounded_box_sdf(v.local - centre, 0.5 * (v.b - v.a), v.params.x);
    let outer = clamp(0.5 - d, 0.0, 1.0);
    // Border outside, fill inside; with no border the fill reaches the edge.
    let inner = select(clamp(0.5 - (d + v.params.y), 0.0, 1.0), 1.0, v.params.y <= 0.0);
    let c = mix(v.border_color, v.color, inner);
    let a = c.a * outer;
    return vec4<f32>(c.rgb * a, a);
}

@fragment
fn fs_glyph(v: Varyings) -> @location(0) vec4<f32> {
    // position.xy is the pixel centre; the glyph's box starts on a whole pixel, so this
    // is the atlas texel copied 1:1.
    let texel = vec2<i32>(v.uv + floor(v.position.xy - v.a));
    let a = v.color.a * textureLoad(atlas, texel, 0).r;
    return vec4<f32>(v.color.rgb * a, a);
}

@fragment
fn fs_line(v: Varyings) -> @location(0) vec4<f32> {
    let len = length(v.b - v.a);
    let half_w = 0.5 * v.params.x;
    let coverage = clamp(half_w + 0.5 - abs(v.local.y), 0.0, 1.0)
        * clamp(v.local.x + 0.5, 0.0, 1.0) * clamp(len - v.local.x + 0.5, 0.0, 1.0);
    let a = v.color.a * coverage;
    return vec4<f32>(v.color.rgb * a, a);
}
