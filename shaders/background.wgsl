// Background: the sky and ground seen along each pixel's ray, meeting at the visible
// horizon (dip included). Mirrors `sky_color` in src/render/scene.rs line by line; the
// per-pixel work is one reciprocal square root and two gradients (llvmpipe runs it on
// the CPU, so it is kept cheap).

struct Globals {
    // x, y: target size in pixels; z: focal length in pixels; w: sine of the horizon dip.
    viewport_focal_dip: vec4<f32>,
    // Columns of ned_from_camera (xyz; w unused).
    ned_from_camera_0: vec4<f32>,
    ned_from_camera_1: vec4<f32>,
    ned_from_camera_2: vec4<f32>,
    // xy: the camera image's size in pixels.
    image_size: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;
// The handheld camera's picture (fs_camera).
@group(0) @binding(2) var camera_image: texture_2d<f32>;

struct Varyings {
    @builtin(position) position: vec4<f32>,
    // The pixel's ray in NED. It is an affine function of the pixel position, so linear
    // interpolation across the one triangle gives it exactly at every pixel centre.
    @location(0) @interpolate(linear) ray: vec3<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) index: u32) -> Varyings {
    // One triangle covering the whole target: corners (-1,-1), (3,-1), (-1,3) in clip space.
    let uv = vec2<f32>(f32((index << 1u) & 2u), f32(index & 2u));
    let clip = uv * 2.0 - 1.0;
    let size = globals.viewport_focal_dip.xy;
    let focal = globals.viewport_focal_dip.z;
    let pixel = vec2<f32>((clip.x + 1.0) * 0.5 * size.x, (1.0 - clip.y) * 0.5 * size.y);
    let ray_camera = vec3<f32>(1.0, (pixel.x - 0.5 * size.x) / focal, (pixel.y - 0.5 * size.y) / focal);
    let m = mat3x3<f32>(globals.ned_from_camera_0.xyz, globals.ned_from_camera_1.xyz, globals.ned_from_camera_2.xyz);
    var out: Varyings;
    out.position = vec4<f32>(clip, 0.0, 1.0);
    out.ray = m * ray_camera;
    return out;
}

// sky_color in src/render/scene.rs: the same arithmetic, on the sine of the elevation.
fn sky_color(sin_elevation: f32, sin_dip: f32) -> vec3<f32> {
    let horizon = vec3<f32>(0.78, 0.85, 0.92);
    let zenith = vec3<f32>(0.22, 0.42, 0.72);
    let shore = vec3<f32>(0.36, 0.40, 0.36);
    let nadir = vec3<f32>(0.12, 0.16, 0.13);
    let s = sin_elevation + sin_dip;
    let up = clamp(s / 0.6, 0.0, 1.0);
    let down = clamp(-s / 0.3, 0.0, 1.0);
    let sky = horizon + (zenith - horizon) * (up * (2.0 - up));
    let ground = shore + (nadir - shore) * (down * (2.0 - down));
    return select(ground, sky, s >= 0.0);
}

@fragment
fn fs_main(v: Varyings) -> @location(0) vec4<f32> {
    let sin_elevation = -v.ray.z * inverseSqrt(dot(v.ray, v.ray));
    return vec4<f32>(sky_color(sin_elevation, globals.viewport_focal_dip.w), 1.0);
}

// The handheld camera's picture, stretched to the target, nearest texel (one load per
// pixel: cheap on a software rasterizer). The image is sRGB-encoded like the target.
@fragment
fn fs_camera(v: Varyings) -> @location(0) vec4<f32> {
    let size = globals.image_size.xy;
    let texel = vec2<i32>(v.position.xy * size / globals.viewport_focal_dip.xy);
    let clamped = clamp(texel, vec2<i32>(0, 0), vec2<i32>(size) - vec2<i32>(1, 1));
    return vec4<f32>(textureLoad(camera_image, clamped, 0).rgb, 1.0);
}
