//! The simulated camera: the simulated world as the rig's camera sees it, with its own
//! latency and exposure, so that video see-through is testable without hardware.
//!
//! The world is a panorama about the eye (the simulated eye does not move): a textured
//! flat ground 1.7 m below the eye, hills on the skyline, a sky with clouds, and a mast
//! under every landmark with a red ball at its apparent top. Texture matters: image
//! motion (`video::motion`) needs something to correlate, and today's viewer world
//! (a sky by elevation, a flat ground) has none. The ground's texture is filtered to the
//! panorama's sampling (octaves finer than two samples' footprint fade out), so it does
//! not alias toward the horizon.
//!
//! A frame `k` arrives at `start_s + k / camera_fps` (the session clock) and shows the
//! moment `camera_latency_s` earlier, averaged over `camera_exposure_s` (three instants,
//! its motion blur).

use glam::{DQuat, DVec2, DVec3};

use crate::RigParams;
use sightline_core::camera::Camera;
use sightline_core::geo::{Geodetic, LocalNed};

use sightline_sensors::video::feed::{Arrival, CameraImage};

/// When the simulated camera's first frame arrives, session s (`simulate --camera-video`
/// and `view --camera sim`).
pub const CAMERA_START_S: f64 = 0.5;

/// Panorama columns (azimuth 0..360°).
const PANO_W: usize = 4096;
/// Panorama rows (elevation +45° at the top to -45°).
const PANO_H: usize = 1024;
/// The panorama's top and bottom elevation, radians.
const EL_SPAN: f64 = std::f64::consts::FRAC_PI_4;
/// The eye above the flat ground, m.
pub const EYE_HEIGHT_M: f64 = 1.7;
/// Sub-exposures a frame averages (its motion blur).
const BLUR_SAMPLES: usize = 3;

/// A value-noise lattice, 256 × 256, periodic.
struct Noise {
    lattice: Vec<f32>,
}

impl Noise {
    fn new(seed: u64) -> Self {
        let mut rng = sightline_core::rng::Rng::new(seed);
        Self { lattice: (0..256 * 256).map(|_| rng.uniform() as f32).collect() }
    }

    /// Smooth noise in [0, 1] at `(x, y)` lattice units.
    fn at(&self, x: f64, y: f64) -> f32 {
        let (fx, fy) = (x.floor(), y.floor());
        let (tx, ty) = ((x - fx) as f32, (y - fy) as f32);
        let (sx, sy) = (tx * tx * (3.0 - 2.0 * tx), ty * ty * (3.0 - 2.0 * ty));
        let (ix, iy) = ((fx as i64).rem_euclid(256) as usize, (fy as i64).rem_euclid(256) as usize);
        let (jx, jy) = ((ix + 1) % 256, (iy + 1) % 256);
        let l = &self.lattice;
        let (a, b) = (l[iy * 256 + ix], l[iy * 256 + jx]);
        let (c, d) = (l[jy * 256 + ix], l[jy * 256 + jx]);
        let top = a + (b - a) * sx;
        let bottom = c + (d - c) * sx;
        top + (bottom - top) * sy
    }
}

/// The world about the eye, as a panorama.
pub struct World {
    pano: Vec<[f32; 3]>,
}

impl World {
    /// The world about `eye` with a mast under each of `landmarks`.
    #[must_use]
    pub fn new(eye: Geodetic, landmarks: &[Geodetic]) -> Self {
        let noise = Noise::new(0x5EED_CA3E);
        let mut rng = sightline_core::rng::Rng::new(0x0000_4111_5000);
        // The skyline: hills 0.3–2.5° high, a sum of sinusoids in azimuth.
        let hills: Vec<(f64, f64, f64)> = [2.0, 3.0, 5.0, 7.0, 11.0, 17.0, 29.0, 43.0, 71.0]
            .iter()
            .map(|&k: &f64| (k, 0.9 / k.powf(0.7), rng.uniform() * std::f64::consts::TAU))
            .collect();
        let skyline = |az: f64| {
            let h: f64 = hills.iter().map(|(k, a, p)| a * (k * az + p).sin()).sum();
            (1.2 + h).clamp(0.3, 2.5).to_radians()
        };
        let step = 2.0 * EL_SPAN / PANO_H as f64;
        let azimuth = |col: usize| (col as f64 + 0.5) / PANO_W as f64 * std::f64::consts::TAU;
        let skyline: Vec<f64> = (0..PANO_W).map(|col| skyline(azimuth(col))).collect();
        let mut pano = vec![[0.0f32; 3]; PANO_W * PANO_H];
        for row in 0..PANO_H {
            let el = EL_SPAN - (row as f64 + 0.5) * step;
            for col in 0..PANO_W {
                let az = azimuth(col);
                pano[row * PANO_W + col] = if el < 0.0 {
                    ground(&noise, az, -el, step)
                } else if el < skyline[col] {
                    hill(&noise, az, el)
                } else {
                    sky(&noise, az, el)
                };
            }
        }
        let mut world = Self { pano };
        world.masts(eye, landmarks, step);
        world
    }

    /// A mast from each landmark's foot (the ground under it) to its apparent top, and a
    /// red ball there.
    fn masts(&mut self, eye: Geodetic, landmarks: &[Geodetic], step: f64) {
        let frame = LocalNed::new(eye);
        let ground_m = eye.height_m - EYE_HEIGHT_M;
        for l in landmarks {
            let top = frame.observe(l, sightline_core::geo::STANDARD_REFRACTION_K);
            let foot = frame.observe(
                &Geodetic { height_m: ground_m.min(l.height_m), ..*l },
                sightline_core::geo::STANDARD_REFRACTION_K,
            );
            if top.range_m < 1.0 {
                continue;
            }
            let half_w = (10.0 / top.range_m).max(0.06f64.to_radians());
            let ball = 0.25f64.to_radians();
            let (az, el_top, el_foot) =
                (top.bearing_rad, top.elevation_rad, foot.elevation_rad.max(-EL_SPAN));
            let rows = |a: f64, b: f64| {
                let r0 = ((EL_SPAN - b) / step).floor().max(0.0) as usize;
                let r1 = ((EL_SPAN - a) / step).ceil().min(PANO_H as f64) as usize;
                r0..r1
            };
            for row in rows(el_foot, el_top + ball) {
                let el = EL_SPAN - (row as f64 + 0.5) * step;
                let reach = if el > el_top - ball { ball.max(half_w) } else { half_w };
                let c0 = ((az - reach) / std::f64::consts::TAU * PANO_W as f64).floor() as i64;
                let c1 = ((az + reach) / std::f64::consts::TAU * PANO_W as f64).ceil() as i64;
                for c in c0..=c1 {
                    let col = c.rem_euclid(PANO_W as i64) as usize;
                    let a = (col as f64 + 0.5) / PANO_W as f64 * std::f64::consts::TAU;
                    let dz = (a - az + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    let in_ball = dz.hypot(el - el_top) <= ball;
                    let in_mast = dz.abs() <= half_w && el <= el_top && el >= el_foot;
                    if in_ball {
                        self.pano[row * PANO_W + col] = [0.80, 0.12, 0.10];
                    } else if in_mast {
                        self.pano[row * PANO_W + col] = [0.16, 0.16, 0.18];
                    }
                }
            }
        }
    }

    /// The panorama's colour toward `d` (NED, unit), linear in [0, 1].
    fn sample(&self, d: DVec3) -> [f32; 3] {
        let az = d.y.atan2(d.x).rem_euclid(std::f64::consts::TAU);
        let el = (-d.z).clamp(-1.0, 1.0).asin();
        let x = az / std::f64::consts::TAU * PANO_W as f64 - 0.5;
        let y = ((EL_SPAN - el) / (2.0 * EL_SPAN) * PANO_H as f64 - 0.5)
            .clamp(0.0, (PANO_H - 1) as f64);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let c0 = (x0 as i64).rem_euclid(PANO_W as i64) as usize;
        let c1 = (c0 + 1) % PANO_W;
        let r0 = y0 as usize;
        let r1 = (r0 + 1).min(PANO_H - 1);
        let p = |r: usize, c: usize| self.pano[r * PANO_W + c];
        let (a, b, c, e) = (p(r0, c0), p(r0, c1), p(r1, c0), p(r1, c1));
        std::array::from_fn(|i| {
            let top = a[i] + (b[i] - a[i]) * fx;
            let bottom = c[i] + (e[i] - c[i]) * fx;
            top + (bottom - top) * fy
        })
    }

    /// The picture through `camera` (its rays in its own FRD frame) averaged over the
    /// orientations `ned_from_camera` (one per sub-exposure), RGBA8 sRGB.
    #[must_use]
    pub fn render(&self, camera: &Camera, ned_from_camera: &[DQuat]) -> Vec<u8> {
        let (w, h) = (camera.width_px as usize, camera.height_px as usize);
        let mut rgba = vec![255u8; 4 * w * h];
        let n = ned_from_camera.len().max(1) as f32;
        // Bands of rows on every core.
        let threads = std::thread::available_parallelism().map_or(1, std::num::NonZero::get);
        let band = h.div_ceil(threads.max(1)).max(1);
        std::thread::scope(|scope| {
            for (b, rows) in rgba.chunks_mut(4 * w * band).enumerate() {
                scope.spawn(move || {
                    for (r, row) in rows.chunks_exact_mut(4 * w).enumerate() {
                        let y = b * band + r;
                        for (x, px) in row.chunks_exact_mut(4).enumerate() {
                            let at = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                            let ray = camera.ray(at).normalize_or_zero();
                            let mut sum = [0.0f32; 3];
                            for q in ned_from_camera {
                                let c = self.sample(*q * ray);
                                for (s, c) in sum.iter_mut().zip(c) {
                                    *s += c;
                                }
                            }
                            for (p, s) in px.iter_mut().zip(sum) {
                                *p = to_srgb(s / n);
                            }
                        }
                    }
                });
            }
        });
        rgba
    }
}

/// Steps of [`to_srgb`]'s table: within half a code value of the exact curve.
const SRGB_STEPS: usize = 8192;

/// Linear [0, 1] to an sRGB byte, from a table (a `powf` per channel per pixel was a
/// third of a frame's time).
fn to_srgb(v: f32) -> u8 {
    static TABLE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..SRGB_STEPS)
            .map(|k| {
                let v = k as f32 / (SRGB_STEPS - 1) as f32;
                let s =
                    if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
                (s * 255.0 + 0.5) as u8
            })
            .collect()
    });
    table[(v.clamp(0.0, 1.0) * (SRGB_STEPS - 1) as f32 + 0.5) as usize]
}

/// The flat ground `depression` below the horizon at `az`: value noise in octaves from
/// 16 m to 0.25 m, each fading out once two panorama samples (`step`, radians) span
/// less than its wavelength on the ground.
fn ground(noise: &Noise, az: f64, depression: f64, step: f64) -> [f32; 3] {
    let d = EYE_HEIGHT_M / depression.tan().max(1e-6);
    let footprint = d * step / depression.sin().max(1e-6);
    let (n, e) = (d * az.cos(), d * az.sin());
    let (mut v, mut total) = (0.0f32, 0.0f32);
    let mut lambda = 16.0f64;
    for k in 0..7 {
        let a = 1.0 / (1.0 + k as f32 * 0.35);
        let w = ((lambda / footprint - 2.0) / 2.0).clamp(0.0, 1.0) as f32;
        v += a * (w * noise.at(n / lambda + 17.0 * f64::from(k), e / lambda) + (1.0 - w) * 0.5);
        total += a;
        lambda *= 0.5;
    }
    let t = v / total;
    // Far ground hazes toward the sky's horizon colour.
    let haze = (1.0 - (-d / 4000.0).exp()) as f32;
    let base = [0.10 + 0.22 * t, 0.13 + 0.24 * t, 0.05 + 0.12 * t];
    let sky = [0.62, 0.70, 0.80];
    std::array::from_fn(|i| base[i] * (1.0 - haze) + sky[i] * haze)
}

/// Distant hills at `el` on the skyline: hazy, textured by angle.
fn hill(noise: &Noise, az: f64, el: f64) -> [f32; 3] {
    let (x, y) = (az.to_degrees() * 3.0, el.to_degrees() * 3.0);
    let t = 0.5 * noise.at(x, y)
        + 0.3 * noise.at(2.3 * x + 40.0, 2.3 * y)
        + 0.2 * noise.at(5.1 * x, 5.1 * y + 80.0);
    [0.22 + 0.16 * t, 0.27 + 0.16 * t, 0.30 + 0.14 * t]
}

/// The sky at `el`: blue overhead, paler at the horizon, soft clouds.
fn sky(noise: &Noise, az: f64, el: f64) -> [f32; 3] {
    let s = (el / EL_SPAN).clamp(0.0, 1.0) as f32;
    let blue = [0.62 - 0.40 * s, 0.70 - 0.30 * s, 0.80 - 0.05 * s];
    let (x, y) = (az.to_degrees() * 0.25, el.to_degrees() * 0.5);
    let c = 0.6 * noise.at(x, y) + 0.4 * noise.at(2.1 * x + 9.0, 2.1 * y);
    let cloud = ((c - 0.55) * 3.0).clamp(0.0, 0.8);
    std::array::from_fn(|i| blue[i] * (1.0 - cloud) + 0.92 * cloud)
}

/// The simulated camera of a rig: the world, its picture and its timing.
pub struct SimCamera {
    world: World,
    /// Its picture (size and field of view).
    pub camera: Camera,
    /// Its attitude in the sensors' frame (the display's: video see-through).
    pub sensor_from_camera: DQuat,
    /// Frames per second.
    pub fps: f64,
    /// Arrival minus mid-exposure, s.
    pub latency_s: f64,
    /// Exposure, s.
    pub exposure_s: f64,
    /// The session time of frame 0's arrival, s.
    pub start_s: f64,
}

impl SimCamera {
    /// The camera of a rig with `params` at `eye` among `landmarks`, its first frame
    /// arriving at `start_s`.
    #[must_use]
    pub fn new(params: &RigParams, eye: Geodetic, landmarks: &[Geodetic], start_s: f64) -> Self {
        let [w, h] = params.camera_size_px;
        Self {
            world: World::new(eye, landmarks),
            camera: Camera {
                width_px: w,
                height_px: h,
                hfov_rad: params.display_hfov_deg.unwrap_or(40.0).to_radians(),
            },
            sensor_from_camera: params.sensor_from_display(),
            fps: params.camera_fps,
            latency_s: params.camera_latency_s,
            exposure_s: params.camera_exposure_s,
            start_s,
        }
    }

    /// Frame `k`'s arrival, session s.
    #[must_use]
    pub fn arrival_s(&self, k: u64) -> f64 {
        self.start_s + k as f64 / self.fps
    }

    /// The newest frame arrived by `t_s`, if any.
    #[must_use]
    pub fn newest_by(&self, t_s: f64) -> Option<u64> {
        let k = ((t_s - self.start_s) * self.fps + 1e-9).floor();
        (k >= 0.0).then_some(k as u64)
    }

    /// Frame `k`, from `ned_from_sensor`, the rig's true orientation at any time.
    pub fn frame(&self, k: u64, mut ned_from_sensor: impl FnMut(f64) -> DQuat) -> CameraImage {
        let t_s = self.arrival_s(k);
        let mid = t_s - self.latency_s;
        let poses: Vec<DQuat> = (0..BLUR_SAMPLES)
            .map(|i| {
                let f = (i as f64 + 0.5) / BLUR_SAMPLES as f64 - 0.5;
                ned_from_sensor(mid + f * self.exposure_s) * self.sensor_from_camera
            })
            .collect();
        CameraImage {
            width: self.camera.width_px,
            height: self.camera.height_px,
            rgba: self.world.render(&self.camera, &poses),
            index: k as usize,
            arrival: Arrival::Session(t_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use sightline_core::attitude::EulerZyx;

    fn eye() -> Geodetic {
        Geodetic::from_degrees(34.0452, -118.6938, 161.7)
    }

    #[test]
    fn a_landmark_ball_is_where_the_camera_model_puts_it() {
        // A landmark 3 km north-east, 80 m above the eye: its red ball's centroid in the
        // picture is its apparent direction's projection.
        let frame = LocalNed::new(eye());
        let mut l = frame.to_geodetic(DVec3::new(2121.0, 2121.0, 0.0));
        l.height_m = eye().height_m + 80.0;
        let world = World::new(eye(), &[l]);
        let o = frame.observe(&l, sightline_core::geo::STANDARD_REFRACTION_K);
        let camera = Camera { width_px: 320, height_px: 180, hfov_rad: 40f64.to_radians() };
        let q =
            EulerZyx { yaw_rad: 40f64.to_radians(), pitch_rad: 0.5f64.to_radians(), roll_rad: 0.0 }
                .to_quat();
        let rgba = world.render(&camera, &[q]);
        let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
        for (k, px) in rgba.chunks_exact(4).enumerate() {
            if px[0] > 150 && u32::from(px[1]) * 2 < u32::from(px[0]) && px[2] < 120 {
                su += (k % 320) as f64 + 0.5;
                sv += (k / 320) as f64 + 0.5;
                n += 1.0;
            }
        }
        assert!(n > 3.0, "the ball is seen ({n} pixels)");
        let want = camera.project(q.inverse() * o.apparent_direction_ned).expect("in view");
        let got = DVec2::new(su / n, sv / n);
        // A pixel is 0.125°; the ball is 0.5° across, drawn from 0.088° samples.
        assert!(got.distance(want) < 1.0, "{got} vs {want}");
    }

    #[test]
    fn frames_arrive_on_time_and_show_the_moment_a_latency_earlier() {
        let p = RigParams { camera_size_px: [64, 36], ..RigParams::default() };
        let cam = SimCamera::new(&p, eye(), &[], 2.0);
        assert_eq!(cam.newest_by(1.99), None);
        assert_eq!(cam.newest_by(2.0), Some(0));
        assert_eq!(cam.newest_by(3.0), Some(30));
        let mut asked = Vec::new();
        let f = cam.frame(3, |t| {
            asked.push(t);
            DQuat::IDENTITY
        });
        let Arrival::Session(t_s) = f.arrival else { panic!("on the session clock") };
        assert!((t_s - 2.1).abs() < 1e-12);
        let mid = asked.iter().sum::<f64>() / asked.len() as f64;
        assert!((mid - (2.1 - 0.05)).abs() < 1e-12, "{asked:?}");
        assert!(asked.iter().all(|t| (t - mid).abs() <= 0.005 + 1e-12), "{asked:?}");
        assert_eq!(f.rgba.len(), 64 * 36 * 4);
    }
}
