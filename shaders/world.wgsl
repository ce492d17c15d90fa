// The simulated world's landmark models: flat-shaded triangles placed in the eye's NED
// frame and seen through the same pinhole as everything else (DESIGN.md's camera
// model), drawn with the background's pose (the TRUE pose when the truth is known).
// Depth is reversed (near / forward distance), so precision is best far away, where
// every landmark is.

struct Globals {
    // x, y: target size in pixels; z: focal length in pixels; w: sine of the horizon dip.
    viewport_focal_dip: vec4<f32>,
    // Columns of ned_from_camera (xyz; w unused).
    ned_from_camera_0: vec4<f32>,
    ned_from_camera_1: vec4<f32>,
    ned_from_camera_2: vec4<f32>,
};

@group(0) @binding(0) var<uniform> globals: Globals;

struct Vertex {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec4<f32>,
};

struct Instance {
    @location(3) ned_from_model_0: vec3<f32>,
    @location(4) ned_from_model_1: vec3<f32>,
    @location(5) ned_from_model_2: vec3<f32>,
    @location(6) origin_ned: vec3<f32>,
};

struct Varyings {
    @builtin(position) position: vec4<f32>,
    @location(0) color: vec4<f32>,
};

// Nearest depth kept, metres.
const NEAR_M: f32 = 1.0;
// Sunlight from the south-south-west, 40 degrees up (NED: toward the sun).
const SUN_NED: vec3<f32> = vec3<f32>(-0.7198, -0.2620, -0.6428);
// Haze: the fraction of the horizon colour mixed in grows as 1 - exp(-range / this).
const HAZE_M: f32 = 30000.0;

@vertex
fn vs_main(v: Vertex, i: Instance) -> Varyings {
    let ned_from_model = mat3x3<f32>(i.ned_from_model_0, i.ned_from_model_1, i.ned_from_model_2);
    let p_ned = i.origin_ned + ned_from_model * v.position;
    let ned_from_camera = mat3x3<f32>(globals.ned_from_camera_0.xyz, globals.ned_from_camera_1.xyz, globals.ned_from_camera_2.xyz);
    // camera_from_ned is the transpose: a row-vector product.
    let p = p_ned * ned_from_camera;
    let size = globals.viewport_focal_dip.xy;
    let focal = globals.viewport_focal_dip.z;
    // u = W/2 + f y / x, v = H/2 + f z / x; clip w = x (forward distance).
    var out: Varyings;
    out.position = vec4<f32>(p.y * focal / (0.5 * size.x), -p.z * focal / (0.5 * size.y), NEAR_M, p.x);
    // Two-sided: light the side that faces the eye.
    var n = normalize(ned_from_model * v.normal);
    if (dot(n, p_ned) > 0.0) {
        n = -n;
    }
    let light = 0.45 + 0.55 * max(dot(n, SUN_NED), 0.0);
    let haze = 1.0 - exp(-length(p_ned) / HAZE_M);
    let horizon = vec3<f32>(0.78, 0.85, 0.92);
    out.color = vec4<f32>(mix(v.color.rgb * light, horizon, haze), v.color.a);
    return out;
}

@fragment
fn fs_main(v: Varyings) -> @location(0) vec4<f32> {
    return vec4<f32>(v.color.rgb * v.color.a, v.color.a);
}
