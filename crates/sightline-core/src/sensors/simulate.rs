//! The simulated rig: a physical model of the paper's sensors on a head (or a handheld
//! camera) at a site, written as a session log with truth (`sightline simulate`).
//!
//! - Motion: dwells with wind jitter, pans (minimum-jerk, peak rate up to 100°/s), nods;
//!   the sensor sits `lever_arm_m` in front of the neck's pivot, so turning accelerates it.
//! - Gyros at 1 kHz: bias, bias random walk, white noise, scale error, saturation at
//!   ±500°/s, 16-bit quantization (the paper's GyroChip II and A/D card).
//! - A TCM2-like compass/tilt at 16 Hz: heading distortion (two harmonics of the
//!   heading, 20–30° peak to peak, slowly drifting in the `long` scenario), noise, a
//!   fluid tilt sensor that settles with a time constant and reads specific force (so
//!   accelerations tilt it), E002 beyond its tilt range, delivered about 92 ms late.
//! - DGPS at 1 Hz: GGA and RMC with a slowly wandering 2–3 m error.
//!
//! Deterministic per seed. Every parameter has its unit and default in [`RigParams`],
//! and any of them can be overridden by name (`--param gyro_noise_dps=0.05`).

use std::f64::consts::{PI, TAU};

use glam::{DQuat, DVec3};

use super::CompassReading;
use super::log::{LogError, LogWriter};
use super::tcm2;
use crate::attitude::EulerZyx;
use crate::geo::{Geodetic, LocalFrame};
use crate::landmarks::LandmarkSet;

/// The rig's physical parameters; every field states its unit and default.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigParams {
    /// Gyro sample rate, Hz (1000: the paper samples its gyros at 1 kHz).
    pub gyro_rate_hz: f64,
    /// Initial gyro bias per axis, °/s ([0.3, -0.2, 0.15]: a few tenths, typical of
    /// rate gyros of the GyroChip class after warm-up).
    pub gyro_bias_dps: [f64; 3],
    /// Bias random walk, °/s per √s (0.002).
    pub gyro_bias_walk_dps_per_sqrt_s: f64,
    /// White noise per sample, °/s RMS (0.05).
    pub gyro_noise_dps: f64,
    /// Scale-factor error per axis, fraction ([0.004, -0.003, 0.002]).
    pub gyro_scale_error: [f64; 3],
    /// Measurement range, ±°/s (500: GyroChip II QRS14-500).
    pub gyro_range_dps: f64,
    /// Quantization step, °/s (1000/65536: ±500°/s on a 16-bit A/D).
    pub gyro_lsb_dps: f64,
    /// Compass output rate, Hz (16: the TCM2's rate in the paper).
    pub compass_rate_hz: f64,
    /// Delay from the moment a word describes to its receipt, s (0.092: the paper's
    /// measured compass latency).
    pub compass_latency_s: f64,
    /// Heading distortion, peak to peak, degrees (25: the paper saw 20–30° near
    /// equipment).
    pub compass_distortion_pp_deg: f64,
    /// Drift of the distortion's phase, degrees per hour (0; the `long` scenario sets
    /// 6: a few degrees over hours, as the paper saw at Webster Field).
    pub compass_distortion_drift_deg_per_h: f64,
    /// Heading noise, degrees RMS (0.2).
    pub compass_noise_deg: f64,
    /// Tilt noise, degrees RMS (0.1).
    pub tilt_noise_deg: f64,
    /// The fluid tilt sensor's settling time constant, s (0.15).
    pub tilt_settle_s: f64,
    /// Tilt range beyond which the word carries E002, degrees (50: the TCM2's ±50°).
    pub tilt_range_deg: f64,
    /// Distance of the sensor in front of the neck's pivot, m (0.1).
    pub lever_arm_m: f64,
    /// GPS output rate, Hz (1: the paper's Omnistar DGPS).
    pub gps_rate_hz: f64,
    /// DGPS horizontal error, m RMS (2.5: the paper's 2–3 m).
    pub gps_error_m: f64,
    /// Correlation time of the GPS error, s (60).
    pub gps_error_tau_s: f64,
    /// Truth output rate, Hz (200).
    pub truth_rate_hz: f64,
    /// Magnetic declination at the site, degrees east (11.5: Malibu in 2026, WMM2025).
    pub declination_deg: f64,
    /// Fastest pan, °/s (100: the paper's "moderate head rotation rates").
    pub max_pan_dps: f64,
    /// Wind jitter of the head while dwelling, degrees RMS (0.15).
    pub jitter_deg: f64,
}

impl Default for RigParams {
    fn default() -> Self {
        Self {
            gyro_rate_hz: 1000.0,
            gyro_bias_dps: [0.3, -0.2, 0.15],
            gyro_bias_walk_dps_per_sqrt_s: 0.002,
            gyro_noise_dps: 0.05,
            gyro_scale_error: [0.004, -0.003, 0.002],
            gyro_range_dps: 500.0,
            gyro_lsb_dps: 1000.0 / 65536.0,
            compass_rate_hz: 16.0,
            compass_latency_s: 0.092,
            compass_distortion_pp_deg: 25.0,
            compass_distortion_drift_deg_per_h: 0.0,
            compass_noise_deg: 0.2,
            tilt_noise_deg: 0.1,
            tilt_settle_s: 0.15,
            tilt_range_deg: 50.0,
            lever_arm_m: 0.1,
            gps_rate_hz: 1.0,
            gps_error_m: 2.5,
            gps_error_tau_s: 60.0,
            truth_rate_hz: 200.0,
            declination_deg: 11.5,
            max_pan_dps: 100.0,
            jitter_deg: 0.15,
        }
    }
}

impl RigParams {
    /// Override parameters by name: `["gyro_noise_dps=0.05", "gyro_bias_dps=[0,0,0]"]`.
    /// Values are JSON (numbers, arrays); an unknown name is an error naming it.
    pub fn with_overrides(&self, overrides: &[String]) -> Result<Self, String> {
        let params = crate::params::with_overrides(self, overrides, "rig parameter")?;
        params.validate()?;
        Ok(params)
    }

    /// Check the values make a rig.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("gyro_rate_hz", self.gyro_rate_hz),
            ("compass_rate_hz", self.compass_rate_hz),
            ("gps_rate_hz", self.gps_rate_hz),
            ("truth_rate_hz", self.truth_rate_hz),
            ("gyro_range_dps", self.gyro_range_dps),
            ("tilt_settle_s", self.tilt_settle_s),
            ("gps_error_tau_s", self.gps_error_tau_s),
            ("max_pan_dps", self.max_pan_dps),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} = {v}: must be positive"));
            }
        }
        if !(self.compass_latency_s >= 0.0 && self.compass_latency_s < 1.0) {
            return Err(format!(
                "compass_latency_s = {}: must lie in [0, 1)",
                self.compass_latency_s
            ));
        }
        if self.gyro_rate_hz < self.compass_rate_hz || self.gyro_rate_hz > 10_000.0 {
            return Err(format!(
                "gyro_rate_hz = {}: must lie between the compass rate and 10 kHz",
                self.gyro_rate_hz
            ));
        }
        Ok(())
    }
}

/// Which motion and events.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    /// A still period, a turntable sweep in 5° steps (`turntable` events; the table's
    /// zero is not north), landmark sightings (`sighting` events), head swings.
    Calibration,
    /// Looking around the site's landmarks: pans, dwells, nods.
    Session,
    /// Five hours of looking around with slowly drifting compass distortion (soak).
    Long,
}

crate::choices!(Scenario {
    Calibration => "calibration",
    Session => "session",
    Long => "long",
});

/// A deterministic generator (SplitMix64) with Gaussian draws.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator for `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x5EED_5EED_5EED_5EED)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn gauss(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

/// One stretch of motion: from `from` at `t0_s` to `to` at `t1_s` by minimum jerk.
/// Angles are (yaw, pitch, roll) of `ned_from_sensor`, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    t0_s: f64,
    t1_s: f64,
    from: [f64; 3],
    to: [f64; 3],
    /// Wind jitter on top (a head or a hand, not a table).
    jitter: bool,
    /// Start of the run of segments with this `jitter`, s, and whether the run before it
    /// had jitter: the jitter fades between the two over half a second.
    run_start_s: f64,
    run_from: bool,
}

/// The motion plan and the events of a scenario.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Plan {
    segments: Vec<Segment>,
    /// Events: (time, "word args").
    pub events: Vec<(f64, String)>,
    /// Total length, s.
    pub duration_s: f64,
}

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// An angle wrapped into [−π, π), radians.
fn wrap(d: f64) -> f64 {
    (d + PI).rem_euclid(TAU) - PI
}

struct Planner<'a> {
    plan: Plan,
    /// Moves are a head's (with wind jitter), not a table's.
    head: bool,
    t: f64,
    pose: [f64; 3],
    rng: &'a mut Rng,
    max_rate: f64,
}

impl Planner<'_> {
    /// Move to `to` (yaw wrapped the short way) at most at the peak rate, then hold.
    fn go(&mut self, to: [f64; 3], hold_s: f64) {
        let mut target = to;
        target[0] = self.pose[0] + wrap(to[0] - self.pose[0]);
        let dist = (0..3)
            .map(|k| (target[k] - self.pose[k]).abs())
            .fold(0.0, f64::max);
        // A minimum-jerk move peaks at 1.875 × its mean rate. Heads take a quarter of a
        // second even for small turns (saccade-like head movements, ~0.25–0.5 s), which
        // also bounds the angular acceleration the lever arm turns into tilt error.
        let move_s = (1.875 * dist / self.max_rate).max(0.25);
        let t0 = self.t;
        self.plan.segments.push(Segment {
            t0_s: t0,
            t1_s: t0 + move_s,
            from: self.pose,
            to: target,
            jitter: self.head,
            run_start_s: 0.0,
            run_from: false,
        });
        self.t += move_s;
        self.pose = target;
        self.stay(hold_s, self.head);
    }

    fn stay(&mut self, hold_s: f64, jitter: bool) {
        if hold_s <= 0.0 {
            return;
        }
        self.plan.segments.push(Segment {
            t0_s: self.t,
            t1_s: self.t + hold_s,
            from: self.pose,
            to: self.pose,
            jitter,
            run_start_s: 0.0,
            run_from: false,
        });
        self.t += hold_s;
    }

    /// Hold the pose, with wind jitter (a head or a handheld camera).
    fn hold(&mut self, hold_s: f64) {
        self.stay(hold_s, true);
    }

    /// Hold the pose exactly (the rig rests on a table or a tripod).
    fn rest(&mut self, hold_s: f64) {
        self.stay(hold_s, false);
    }

    fn event(&mut self, text: String) {
        self.plan.events.push((self.t, text));
    }

    /// A pan at a random rate up to the peak, with a random nod.
    fn look_around(&mut self, headings: &[f64]) {
        let h = headings[(self.rng.uniform() * headings.len() as f64) as usize % headings.len()];
        let pitch = (self.rng.gauss() * 4.0).clamp(-12.0, 12.0).to_radians();
        let roll = (self.rng.gauss() * 2.0).to_radians();
        let rate = self.max_rate * (0.3 + 0.7 * self.rng.uniform());
        let saved = self.max_rate;
        self.max_rate = rate;
        let yaw = h + self.rng.gauss() * 0.02;
        let hold_s = 0.5 + 2.5 * self.rng.uniform();
        self.go([yaw, pitch, roll], hold_s);
        self.max_rate = saved;
    }
}

/// The bearings (radians, true) and elevations of a site's landmarks from its standpoint.
fn landmark_directions(site: &LandmarkSet, eye: &Geodetic) -> Vec<(String, f64, f64)> {
    let frame = LocalFrame::new(*eye);
    site.landmarks
        .iter()
        .map(|l| {
            let o = frame.observe(&l.position, crate::geo::STANDARD_REFRACTION_K);
            (l.id.clone(), o.bearing_rad, o.elevation_rad)
        })
        .collect()
}

/// Plan a scenario at a site.
#[must_use]
pub fn plan(
    scenario: Scenario,
    site: &LandmarkSet,
    eye: &Geodetic,
    params: &RigParams,
    rng: &mut Rng,
    duration_s: Option<f64>,
) -> Plan {
    let dirs = landmark_directions(site, eye);
    let headings: Vec<f64> = if dirs.is_empty() {
        (0..12).map(|k| f64::from(k) * 30f64.to_radians()).collect()
    } else {
        dirs.iter().map(|d| d.1).collect()
    };
    let first = headings.first().copied().unwrap_or(0.0);
    let mut p = Planner {
        plan: Plan::default(),
        head: scenario != Scenario::Calibration,
        t: 0.0,
        pose: [first, 0.0, 0.0],
        rng,
        max_rate: params.max_pan_dps.to_radians(),
    };
    match scenario {
        Scenario::Calibration => {
            p.event("still".into());
            p.rest(10.0);
            p.event("moving".into());
            // The turntable: level, 5° steps, its zero at an unknown heading.
            let zero = p.rng.uniform() * TAU;
            p.max_rate = 30f64.to_radians();
            for step in 0..72 {
                let reading = f64::from(step) * 5.0;
                p.go([zero + reading.to_radians(), 0.0, 0.0], 0.0);
                p.rest(0.6);
                p.event(format!("turntable {reading:.1}"));
                p.rest(1.5);
            }
            p.max_rate = params.max_pan_dps.to_radians();
            // Off the table: a head again.
            p.head = true;
            // Sightings: each landmark centred in the crosshair, held still.
            for (id, bearing, elevation) in &dirs {
                p.go([*bearing, *elevation, 0.0], 0.0);
                p.event(format!("sighting {id}"));
                p.hold(2.0);
            }
            // Head swings, for the latency estimate.
            for k in 0..12 {
                let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                p.go([first + side * 40f64.to_radians(), 0.0, 0.0], 0.3);
            }
            p.hold(2.0);
        }
        Scenario::Session | Scenario::Long => {
            let length = duration_s.unwrap_or(if scenario == Scenario::Long {
                5.0 * 3600.0
            } else {
                120.0
            });
            p.hold(2.0);
            while p.t < length {
                p.look_around(&headings);
            }
        }
    }
    let mut plan = p.plan;
    let mut run = (0.0, plan.segments.first().is_some_and(|s| s.jitter));
    let mut previous: Option<bool> = None;
    for seg in &mut plan.segments {
        if previous.is_some_and(|j| j != seg.jitter) {
            run = (seg.t0_s, !seg.jitter);
        } else if previous.is_none() {
            run = (seg.t0_s, seg.jitter);
        }
        (seg.run_start_s, seg.run_from) = run;
        previous = Some(seg.jitter);
    }
    plan.duration_s = duration_s.unwrap_or(plan.segments.last().map_or(0.0, |s| s.t1_s));
    plan
}

impl Plan {
    /// Orientation (yaw, pitch, roll) at `t_s` without jitter, and how much of the wind
    /// jitter applies (0..1). The jitter fades in and out over half a second where a
    /// head meets a table, so the orientation stays smooth (a step would be an
    /// impossible acceleration of the sensor).
    fn pose_at(&self, t_s: f64, cursor: &mut usize) -> ([f64; 3], f64) {
        while *cursor + 1 < self.segments.len() && self.segments[*cursor].t1_s <= t_s {
            *cursor += 1;
        }
        let Some(seg) = self.segments.get(*cursor) else {
            return ([0.0; 3], 0.0);
        };
        let s = if seg.t1_s > seg.t0_s {
            min_jerk((t_s - seg.t0_s) / (seg.t1_s - seg.t0_s))
        } else {
            1.0
        };
        let pose = [0, 1, 2].map(|k| seg.from[k] + (seg.to[k] - seg.from[k]) * s);
        let now = f64::from(u8::from(seg.jitter));
        let before = f64::from(u8::from(seg.run_from));
        let weight = before + (now - before) * min_jerk((t_s - seg.run_start_s) / 0.5);
        (pose, weight)
    }
}

/// Wind jitter: a sum of a few slow sines per axis (deterministic per seed), radians.
struct Jitter {
    waves: Vec<[f64; 3]>,
}

impl Jitter {
    fn new(rng: &mut Rng, rms_rad: f64) -> Self {
        let waves = (0..9)
            .map(|_| {
                [
                    0.3 + 2.5 * rng.uniform(),
                    rng.uniform() * TAU,
                    rms_rad * (2.0f64 / 3.0).sqrt(),
                ]
            })
            .collect();
        Self { waves }
    }

    fn at(&self, t: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (k, w) in self.waves.iter().enumerate() {
            out[k % 3] += w[2] * (TAU * w[0] * t + w[1]).sin();
        }
        out
    }
}

/// What `simulate` wrote.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimSummary {
    /// Seconds simulated.
    pub duration_s: f64,
    /// Gyro samples.
    pub gyro: u64,
    /// Compass words (E002 ones included).
    pub compass: u64,
    /// Compass words with E002.
    pub compass_unusable: u64,
    /// GPS sentences.
    pub gps: u64,
}

/// The compass's heading distortion (measured minus true magnetic), radians, at true
/// magnetic heading `h`: two harmonics scaled to `pp_deg` peak to peak, their phases
/// drifting by `drift_rad`.
#[must_use]
pub fn distortion_rad(h: f64, pp_deg: f64, phases: [f64; 2], drift_rad: f64) -> f64 {
    // 0.8 sin + 0.45 sin 2θ peaks at ±~1.09 (numerically): scale so p-p = pp_deg.
    const PEAK: f64 = 1.0968;
    let a = pp_deg.to_radians() / (2.0 * PEAK);
    a * (0.8 * (h + phases[0] + drift_rad).sin()
        + 0.45 * (2.0 * h + phases[1] + 0.5 * drift_rad).sin())
}

fn ddmm(deg: f64, pos: char, neg: char, width: usize) -> (String, char) {
    let hemi = if deg >= 0.0 { pos } else { neg };
    let d = deg.abs();
    let whole = d.floor();
    let minutes = (d - whole) * 60.0;
    (format!("{whole:0width$.0}{minutes:07.4}"), hemi)
}

/// One record of the simulated rig: (time, stream, payload), as the log stores it.
pub type SimRecord = (f64, &'static str, String);

/// The simulated rig, stepped one gyro sample at a time: what `simulate` writes to a log
/// and what the simulated source hands to the tracker live.
pub struct Rig {
    params: RigParams,
    plan: Plan,
    jitter: Jitter,
    phases: [f64; 2],
    rng: Rng,
    cursor: usize,
    bias_dps: DVec3,
    scale: DVec3,
    /// (time, true orientation, sensor acceleration in the body frame), for the late
    /// compass.
    history: std::collections::VecDeque<(f64, DQuat, DVec3)>,
    tilt: Option<(f64, f64)>,
    next_compass_s: f64,
    next_gps_s: f64,
    next_truth_s: f64,
    gps_error_ned_m: DVec3,
    frame: LocalFrame,
    next_event: usize,
    prev_q: DQuat,
    prev_omega: DVec3,
    step: u64,
    steps: u64,
    truth_cursor: usize,
    /// Counts so far.
    pub summary: SimSummary,
}

impl Rig {
    /// A rig running `scenario` at `site` (the eye at its first standpoint).
    #[must_use]
    pub fn new(
        scenario: Scenario,
        site: &LandmarkSet,
        params: &RigParams,
        seed: u64,
        duration_s: Option<f64>,
    ) -> Self {
        let mut rng = Rng::new(seed);
        let eye = site
            .default_standpoint()
            .map_or(Geodetic::from_degrees(34.0452, -118.6938, 161.7), |s| {
                s.position
            });
        let mut params = params.clone();
        if scenario == Scenario::Long && params.compass_distortion_drift_deg_per_h == 0.0 {
            params.compass_distortion_drift_deg_per_h = 6.0;
        }
        let plan = plan(scenario, site, &eye, &params, &mut rng, duration_s);
        let jitter = Jitter::new(&mut rng, params.jitter_deg.to_radians());
        // The rig's hardware (its compass distortion) depends on the seed alone, not on
        // the scenario, so a calibration log and a session log with the same seed are
        // the same rig, and one's calibration applies to the other.
        let mut hardware = Rng::new(seed ^ 0x5EED_0FC0_4A55);
        let phases = [hardware.uniform() * TAU, hardware.uniform() * TAU];
        let steps = (plan.duration_s * params.gyro_rate_hz).ceil() as u64;
        let mut rig = Self {
            bias_dps: DVec3::from_array(params.gyro_bias_dps),
            scale: DVec3::ONE + DVec3::from_array(params.gyro_scale_error),
            next_compass_s: params.compass_latency_s,
            next_gps_s: 0.5,
            next_truth_s: 0.0,
            params,
            plan,
            jitter,
            phases,
            rng,
            cursor: 0,
            history: std::collections::VecDeque::new(),
            tilt: None,
            gps_error_ned_m: DVec3::ZERO,
            frame: LocalFrame::new(eye),
            next_event: 0,
            prev_q: DQuat::IDENTITY,
            prev_omega: DVec3::ZERO,
            step: 0,
            steps,
            truth_cursor: 0,
            summary: SimSummary {
                duration_s: 0.0,
                ..SimSummary::default()
            },
        };
        rig.prev_q = rig.orientation(0.0);
        rig
    }

    /// The parameters in force (the `long` scenario sets its drift).
    #[must_use]
    pub fn params(&self) -> &RigParams {
        &self.params
    }

    /// The calibration a perfect calibration would find for this rig at its start:
    /// the declination, the initial gyro bias, the inverse of the scale error, the
    /// compass latency and the distortion map (true minus measured, at measured headings
    /// every 5°, found by inverting the distortion). What `calibrate` should approach,
    /// and what tests use to separate the tracker from the calibration.
    #[must_use]
    pub fn ideal_profile(&self) -> crate::profile::Profile {
        let p = &self.params;
        let decl = p.declination_deg.to_radians();
        let correction_deg = (0..72)
            .map(|k| {
                // Measured (after declination) m = true − decl + d(true − decl) + decl;
                // find the magnetic heading h with h + d(h) = m − decl by fixed point.
                let m = f64::from(k) * 5f64.to_radians() - decl;
                let mut h = m;
                for _ in 0..50 {
                    h = m - distortion_rad(h, p.compass_distortion_pp_deg, self.phases, 0.0);
                }
                crate::attitude::wrap_pi(h - m).to_degrees()
            })
            .collect();
        crate::profile::Profile {
            version: 1,
            declination: Some(crate::profile::Declination {
                deg: p.declination_deg,
            }),
            gyro: crate::profile::Gyro {
                bias_dps: p.gyro_bias_dps,
                scale: p.gyro_scale_error.map(|e| 1.0 / (1.0 + e)),
            },
            latency: crate::profile::Latency {
                compass_ms: p.compass_latency_s * 1000.0,
            },
            compass_map: crate::profile::CompassMap {
                step_deg: 5.0,
                correction_deg,
            },
        }
    }

    /// The scenario's length, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.plan.duration_s
    }

    /// The true orientation (`ned_from_sensor`) at any time, forward or back: what the
    /// truth stream samples, for a viewer that draws the world at display time.
    pub fn true_orientation_at(&mut self, t_s: f64) -> DQuat {
        if self
            .plan
            .segments
            .get(self.truth_cursor)
            .is_some_and(|s| s.t0_s > t_s)
        {
            self.truth_cursor = 0;
        }
        let mut cursor = self.truth_cursor;
        let q = Self::pose(&self.plan, &self.jitter, t_s, &mut cursor);
        self.truth_cursor = cursor;
        q
    }

    /// The eye's true position.
    #[must_use]
    pub fn eye(&self) -> Geodetic {
        self.frame.origin
    }

    fn orientation(&mut self, t: f64) -> DQuat {
        Self::pose(&self.plan, &self.jitter, t, &mut self.cursor)
    }

    fn pose(plan: &Plan, jitter: &Jitter, t: f64, cursor: &mut usize) -> DQuat {
        let (pose, weight) = plan.pose_at(t, cursor);
        let j = if weight > 0.0 {
            jitter.at(t).map(|a| a * weight)
        } else {
            [0.0; 3]
        };
        EulerZyx {
            yaw_rad: pose[0] + j[0],
            pitch_rad: pose[1] + 0.5 * j[1],
            roll_rad: pose[2] + 0.3 * j[2],
        }
        .to_quat()
    }

    /// Advance one gyro sample, appending its records (in time order) to `out`. `false`
    /// once the scenario is over (then the remaining events have been appended).
    pub fn step(&mut self, out: &mut Vec<SimRecord>) -> bool {
        let p = &self.params;
        let dt = 1.0 / p.gyro_rate_hz;
        if self.step >= self.steps {
            let end = self.plan.duration_s;
            while let Some((_, text)) = self.plan.events.get(self.next_event) {
                out.push((end, "event", text.clone()));
                self.next_event += 1;
            }
            self.summary.duration_s = end;
            return false;
        }
        let t = self.step as f64 * dt;
        self.step += 1;
        while let Some((te, text)) = self.plan.events.get(self.next_event)
            && *te <= t
        {
            out.push((t, "event", text.clone()));
            self.next_event += 1;
        }
        let q = self.orientation(t + dt);
        let p = &self.params;
        // Body rate over the step, exact for the sampled path.
        let (axis, angle) = (self.prev_q.inverse() * q).to_axis_angle();
        let omega = if angle.is_finite() && angle.abs() > 0.0 {
            axis * (wrap(angle) / dt)
        } else {
            DVec3::ZERO
        };
        // The sensor's acceleration from turning about the neck (lever arm forward).
        let r = DVec3::new(p.lever_arm_m, 0.0, 0.0);
        let alpha = (omega - self.prev_omega) / dt;
        let accel_body = alpha.cross(r) + omega.cross(omega.cross(r));
        self.prev_omega = omega;
        self.history.push_back((t, self.prev_q, accel_body));
        let compass_period = 1.0 / p.compass_rate_hz;
        while self.history.len() > 2
            && self.history[1].0 < t - p.compass_latency_s - 2.0 * compass_period
        {
            self.history.pop_front();
        }
        // Gyro.
        let rng = &mut self.rng;
        self.bias_dps += DVec3::new(rng.gauss(), rng.gauss(), rng.gauss())
            * (p.gyro_bias_walk_dps_per_sqrt_s * dt.sqrt());
        let noise = DVec3::new(rng.gauss(), rng.gauss(), rng.gauss()) * p.gyro_noise_dps;
        let measured = (omega.to_degrees_vec() * self.scale + self.bias_dps + noise).clamp(
            DVec3::splat(-p.gyro_range_dps),
            DVec3::splat(p.gyro_range_dps),
        );
        let lsb = p.gyro_lsb_dps;
        let quantized = if lsb > 0.0 {
            (measured / lsb).round() * lsb
        } else {
            measured
        };
        out.push((
            t,
            "gyro",
            format!("{:.5} {:.5} {:.5}", quantized.x, quantized.y, quantized.z),
        ));
        self.summary.gyro += 1;
        if t >= self.next_truth_s {
            let eye = self.frame.origin;
            let q0 = self.prev_q;
            out.push((
                t,
                "truth",
                format!(
                    "{:.9} {:.9} {:.9} {:.9} {:.8} {:.8} {:.3}",
                    q0.w,
                    q0.x,
                    q0.y,
                    q0.z,
                    eye.lat_deg(),
                    eye.lon_deg(),
                    eye.height_m
                ),
            ));
            self.next_truth_s += 1.0 / p.truth_rate_hz;
        }
        // The compass word received now describes the moment one latency ago.
        if t >= self.next_compass_s {
            out.push((t, "tcm2", self.compass_word(t)));
            self.next_compass_s += compass_period;
        }
        if t >= self.next_gps_s {
            for sentence in self.gps_sentences(t) {
                out.push((t, "nmea", sentence));
            }
            self.next_gps_s += 1.0 / self.params.gps_rate_hz;
        }
        self.prev_q = q;
        true
    }

    fn compass_word(&mut self, t: f64) -> String {
        let p = &self.params;
        let g = 9.806_65;
        let period = 1.0 / p.compass_rate_hz;
        let seen = t - p.compass_latency_s;
        let k = self
            .history
            .partition_point(|h| h.0 < seen)
            .min(self.history.len() - 1);
        let (_, q_seen, accel) = self.history[k];
        let e = EulerZyx::from_quat(q_seen);
        // Fluid tilt sensor: it levels to the apparent vertical (gravity minus the
        // sensor's acceleration), with a first-order lag.
        let down = (q_seen.inverse() * DVec3::new(0.0, 0.0, g)) - accel;
        let roll_apparent = down.y.atan2(down.z);
        let pitch_apparent = (-down.x).atan2(down.y.hypot(down.z));
        let a = 1.0 - (-period / p.tilt_settle_s).exp();
        let (pitch, roll) = match self.tilt {
            None => (pitch_apparent, roll_apparent),
            Some((p0, r0)) => (
                p0 + a * (pitch_apparent - p0),
                r0 + a * wrap(roll_apparent - r0),
            ),
        };
        self.tilt = Some((pitch, roll));
        // TCM2 pitch convention: atan(tan θ / cos φ) (DESIGN.md).
        let tcm2_pitch = (pitch.tan() / roll.cos()).atan();
        let magnetic = e.yaw_rad - p.declination_deg.to_radians();
        let drift = (p.compass_distortion_drift_deg_per_h * seen / 3600.0).to_radians();
        let rng = &mut self.rng;
        let heading = magnetic
            + distortion_rad(magnetic, p.compass_distortion_pp_deg, self.phases, drift)
            + rng.gauss() * p.compass_noise_deg.to_radians();
        let tilt_noise = p.tilt_noise_deg.to_radians();
        let range = p.tilt_range_deg.to_radians();
        let out_of_range = pitch.abs() > range || roll.abs() > range;
        let reading = CompassReading {
            t_s: t,
            heading_rad: Some(heading.rem_euclid(TAU)),
            pitch_rad: Some(tcm2_pitch + rng.gauss() * tilt_noise),
            roll_rad: Some(wrap(roll + rng.gauss() * tilt_noise)),
            field_ut: None,
            temperature_c: Some(21.5),
            error_code: if out_of_range { 0x002 } else { 0 },
            usable: !out_of_range,
        };
        self.summary.compass += 1;
        self.summary.compass_unusable += u64::from(out_of_range);
        tcm2::format(&reading)
    }

    fn gps_sentences(&mut self, t: f64) -> [String; 2] {
        let p = &self.params;
        // A first-order Gauss–Markov error, horizontal and (×1.5) vertical.
        let period = 1.0 / p.gps_rate_hz;
        let phi = (-period / p.gps_error_tau_s).exp();
        let sigma = p.gps_error_m / 2f64.sqrt() * (1.0 - phi * phi).sqrt();
        let rng = &mut self.rng;
        self.gps_error_ned_m = self.gps_error_ned_m * phi
            + DVec3::new(rng.gauss(), rng.gauss(), 1.5 * rng.gauss()) * sigma;
        let pos = self.frame.to_geodetic(self.gps_error_ned_m);
        let utc = 12.0 * 3600.0 + t;
        let hms = format!(
            "{:02}{:02}{:05.2}",
            (utc / 3600.0).floor() as u32 % 24,
            (utc / 60.0).floor() as u32 % 60,
            utc % 60.0
        );
        let (lat, ns) = ddmm(pos.lat_deg(), 'N', 'S', 2);
        let (lon, ew) = ddmm(pos.lon_deg(), 'E', 'W', 3);
        self.summary.gps += 2;
        [
            super::framed(&format!(
                "GPGGA,{hms},{lat},{ns},{lon},{ew},2,08,1.0,{:.1},M,-35.0,M,1.0,0001",
                pos.height_m
            )),
            super::framed(&format!(
                "GPRMC,{hms},A,{lat},{ns},{lon},{ew},0.0,0.0,131226,11.5,E,D"
            )),
        ]
    }
}

/// Simulate `scenario` at `site` (the eye at its first standpoint) into `out`.
pub fn simulate(
    scenario: Scenario,
    site: &LandmarkSet,
    params: &RigParams,
    seed: u64,
    duration_s: Option<f64>,
    out: &std::path::Path,
) -> Result<SimSummary, LogError> {
    let mut rig = Rig::new(scenario, site, params, seed, duration_s);
    let scenario_name = scenario.to_string();
    let mut w = LogWriter::create(
        out,
        &[
            ("source", "sightline simulate"),
            ("scenario", &scenario_name),
            ("seed", &seed.to_string()),
            ("site", site.title.as_deref().unwrap_or(&site.source)),
            (
                "rig",
                &serde_json::to_string(rig.params()).unwrap_or_default(),
            ),
        ],
    )?;
    let mut records = Vec::with_capacity(8);
    loop {
        records.clear();
        let more = rig.step(&mut records);
        for (t, stream, payload) in &records {
            w.write(*t, stream, payload)?;
        }
        if !more {
            break;
        }
    }
    w.finish()?;
    Ok(rig.summary.clone())
}

trait ToDegrees {
    fn to_degrees_vec(self) -> DVec3;
}

impl ToDegrees for DVec3 {
    fn to_degrees_vec(self) -> DVec3 {
        self * (180.0 / PI)
    }
}
