//! The simulated rig's motion: a plan of minimum-jerk stretches between poses, with the
//! scenario's events, and the wind jitter of a head or a hand; and the rig's generator.

use std::f64::consts::{PI, TAU};

use super::walk::Walk;
use super::{RigParams, Scenario};
use sightline_core::geo::{Geodetic, LocalNed};
use sightline_core::landmarks::LandmarkSet;
use sightline_core::rng::Rng;
use sightline_sensors::Event;

/// One stretch of motion: from `from` at `t0_s` to `to` at `t1_s` by minimum jerk.
/// Angles are (yaw, pitch, roll) of `ned_from_sensor`, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Segment {
    pub(super) t0_s: f64,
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
    pub(super) segments: Vec<Segment>,
    /// The scenario's events, in time order.
    pub events: Vec<Event>,
    /// Pixel sightings: the index of a `sighting` event whose landmark is clicked where
    /// it is seen (the rig fills in the pixel when it happens), and the landmark's true
    /// direction, NED.
    pub(super) pixel_sightings: Vec<(usize, glam::DVec3)>,
    /// Total length, s.
    pub duration_s: f64,
    /// The walker, in the `walk` scenario (elsewhere the eye stays at its standpoint).
    pub walk: Option<Walk>,
}

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// An angle wrapped into [−π, π), radians.
pub(super) fn wrap(d: f64) -> f64 {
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
    /// Spread of the nods (pitch) and of the head's roll, degrees.
    nod_deg: f64,
    roll_deg: f64,
}

impl Planner<'_> {
    /// Move to `to` (yaw wrapped the short way) at most at the peak rate, then hold.
    fn go(&mut self, to: [f64; 3], hold_s: f64) {
        let mut target = to;
        target[0] = self.pose[0] + wrap(to[0] - self.pose[0]);
        let dist = (0..3).map(|k| (target[k] - self.pose[k]).abs()).fold(0.0, f64::max);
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

    fn event(&mut self, kind: &str, args: String) {
        self.plan.events.push(Event { t_s: self.t, kind: kind.to_owned(), args });
    }

    /// A pan at a random rate up to the peak, with a random nod.
    fn look_around(&mut self, headings: &[f64]) {
        let h = headings[(self.rng.uniform() * headings.len() as f64) as usize % headings.len()];
        let pitch =
            (self.rng.gauss() * self.nod_deg).clamp(-3.0 * self.nod_deg, 3.0 * self.nod_deg);
        let (pitch, roll) = (pitch.to_radians(), (self.rng.gauss() * self.roll_deg).to_radians());
        let rate = self.max_rate * (0.3 + 0.7 * self.rng.uniform());
        let saved = self.max_rate;
        self.max_rate = rate;
        let yaw = h + self.rng.gauss() * 0.02;
        let hold_s = 0.5 + 2.5 * self.rng.uniform();
        self.go([yaw, pitch, roll], hold_s);
        self.max_rate = saved;
    }
}

use sightline_core::camera::ALIGNMENT_PLACES as SPAAM_PLACES;

/// The sensor's (yaw, pitch, roll) that puts the display's line of sight along
/// `display` (its ZYX angles), the display sitting in the sensor as `sensor_from_display`.
fn sensor_pose_for(display: [f64; 3], sensor_from_display: glam::DQuat) -> [f64; 3] {
    let q = sightline_core::attitude::EulerZyx {
        yaw_rad: display[0],
        pitch_rad: display[1],
        roll_rad: display[2],
    }
    .to_quat()
        * sensor_from_display.inverse();
    let e = sightline_core::attitude::EulerZyx::from_quat(q);
    [e.yaw_rad, e.pitch_rad, e.roll_rad]
}

/// The bearings (radians, true) and elevations of a site's landmarks from its standpoint.
fn landmark_directions(site: &LandmarkSet, eye: &Geodetic) -> Vec<(String, f64, f64)> {
    let frame = LocalNed::new(*eye);
    let all: Vec<(String, f64, f64)> = site
        .landmarks
        .iter()
        .map(|l| {
            let o = frame.observe(&l.position, sightline_core::geo::STANDARD_REFRACTION_K);
            (l.id.clone(), o.bearing_rad, o.elevation_rad)
        })
        .collect();
    if all.len() <= MAX_SIGHTED {
        return all;
    }
    // Spread over the bearings, in the file's order.
    let mut by_bearing: Vec<usize> = (0..all.len()).collect();
    by_bearing.sort_by(|&a, &b| all[a].1.total_cmp(&all[b].1));
    let mut keep: Vec<usize> =
        (0..MAX_SIGHTED).map(|k| by_bearing[k * all.len() / MAX_SIGHTED]).collect();
    keep.sort_unstable();
    keep.into_iter().map(|k| all[k].clone()).collect()
}

/// The most landmarks a scenario looks at (sighted, in the calibration): spread over
/// their bearings where a site has more. Each sighting holds about 3.7 s: a file of
/// 100 000 landmarks made a calibration run of four days, written as 25 GB.
pub const MAX_SIGHTED: usize = 48;

/// A sighting of the sun from `eye` now (the display's centre held on it 2 s, then a
/// look away); `false` where it is under 5° up at the GPS's time.
fn sun_sighting(p: &mut Planner<'_>, params: &RigParams, eye: &Geodetic) -> bool {
    let d = super::gps::DATE;
    let at =
        sightline_core::sun::unix_s(i32::from(d.year), d.month, d.day, params.utc_start_s + p.t);
    let Some(sun) = at.map(|u| sightline_core::sun::position(eye, u)) else { return false };
    if sun.elevation_rad < 5f64.to_radians() {
        return false;
    }
    let sensor_from_display = params.sensor_from_display();
    let display = [sun.azimuth_rad, sun.apparent_elevation_rad, 0.0];
    p.go(sensor_pose_for(display, sensor_from_display), 0.0);
    p.event("sighting", "sun".to_owned());
    p.hold(2.0);
    // Away, so that each sighting is a look of its own.
    p.go(sensor_pose_for([sun.azimuth_rad + 0.6, 0.0, 0.0], sensor_from_display), 1.0);
    true
}

/// The `walk` scenario's length, s (four minutes).
pub const WALK_S: f64 = 240.0;

/// Where a walker looks: at each pause, around at the landmarks as seen from there; while
/// walking, mostly ahead and a little down, with glances at landmarks within 70° of the
/// way.
fn walk_looks(
    p: &mut Planner<'_>,
    walk: &Walk,
    (site, eye): (&LandmarkSet, &Geodetic),
    params: &RigParams,
) {
    let frame = LocalNed::new(*eye);
    let seen_from = |ne: glam::DVec2| {
        let here = frame.to_geodetic(glam::DVec3::new(ne.x, ne.y, 0.0));
        landmark_directions(site, &here).into_iter().map(|d| d.1).collect::<Vec<f64>>()
    };
    p.event("still", String::new());
    p.hold(super::walk::STILL_S);
    p.event("moving", String::new());
    // Sightings of the sun at the first pauses, one each, where it is up.
    let mut suns = params.sun_sightings;
    for leg in &walk.legs {
        if leg.is_pause() && suns > 0 {
            let here = frame.to_geodetic(glam::DVec3::new(leg.from_ne.x, leg.from_ne.y, 0.0));
            if sun_sighting(p, params, &here) {
                suns -= 1;
            }
        }
        if leg.is_pause() {
            let headings = seen_from(leg.from_ne);
            while p.t < leg.t1_s {
                if headings.is_empty() {
                    let h = p.rng.uniform() * TAU;
                    p.look_around(&[h]);
                } else {
                    p.look_around(&headings);
                }
            }
            continue;
        }
        let dir = glam::DVec2::new(leg.heading_rad.cos(), leg.heading_rad.sin());
        while p.t < leg.t1_s {
            let ahead = leg.heading_rad;
            let walked = leg.length_m * ((p.t - leg.t0_s) / (leg.t1_s - leg.t0_s)).clamp(0.0, 1.0);
            let near: Vec<f64> = seen_from(leg.from_ne + walked * dir)
                .into_iter()
                .filter(|h| wrap(h - ahead).abs() < 70f64.to_radians())
                .collect();
            let glance = !near.is_empty() && p.rng.uniform() < 0.5;
            if glance {
                p.look_around(&near);
            } else {
                let yaw = ahead + p.rng.gauss() * 5f64.to_radians();
                let pitch = (-4.0 + 2.0 * p.rng.gauss()).to_radians();
                let roll = (p.rng.gauss() * p.roll_deg).to_radians();
                let hold_s = 1.0 + 2.0 * p.rng.uniform();
                p.go([yaw, pitch, roll], hold_s);
            }
        }
    }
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
        nod_deg: params.nod_deg,
        roll_deg: params.head_roll_deg,
    };
    match scenario {
        Scenario::Calibration => {
            p.event("still", String::new());
            p.rest(10.0);
            p.event("moving", String::new());
            // The turntable: level, 5° steps, its zero at an unknown heading.
            let zero = p.rng.uniform() * TAU;
            p.max_rate = 30f64.to_radians();
            for step in 0..72 {
                let reading = f64::from(step) * 5.0;
                p.go([zero + reading.to_radians(), 0.0, 0.0], 0.0);
                p.rest(0.6);
                p.event("turntable", format!("{reading:.1}"));
                p.rest(1.5);
            }
            p.max_rate = params.max_pan_dps.to_radians();
            // Off the table: a head again.
            p.head = true;
            // Sightings: each landmark centred in the display's crosshair, held still.
            let sensor_from_display = params.sensor_from_display();
            for (id, bearing, elevation) in &dirs {
                p.go(sensor_pose_for([*bearing, *elevation, 0.0], sensor_from_display), 0.0);
                p.event("sighting", id.clone());
                p.hold(2.0);
            }
            // The sun, its centre in the display's crosshair, where it is up.
            for _ in 0..params.sun_sightings {
                if !sun_sighting(&mut p, params, eye) {
                    break;
                }
            }
            // Pixel sightings (SPAAM): up to four landmarks spread over the list, each
            // put at places across the view and clicked there.
            let places = &SPAAM_PLACES[..(params.spaam_points as usize).min(SPAAM_PLACES.len())];
            if !places.is_empty() && !dirs.is_empty() {
                let camera = params.display_camera();
                let focal = camera.focal_px();
                let half = (0.5 * f64::from(camera.width_px), 0.5 * f64::from(camera.height_px));
                let chosen = dirs.len().min(4);
                for k in 0..chosen {
                    let (id, bearing, elevation) = &dirs[k * dirs.len() / chosen];
                    for &(fu, fv) in places {
                        let (du, dv) = (fu * half.0, fv * half.1);
                        let display =
                            [bearing - (du / focal).atan(), elevation + (dv / focal).atan(), 0.0];
                        p.go(sensor_pose_for(display, sensor_from_display), 0.0);
                        let (ce, se) = (elevation.cos(), elevation.sin());
                        let los = glam::DVec3::new(ce * bearing.cos(), ce * bearing.sin(), -se);
                        p.plan.pixel_sightings.push((p.plan.events.len(), los));
                        p.event("sighting", id.clone());
                        p.hold(2.0);
                    }
                }
            }
            // Head swings, for the latency estimate.
            for k in 0..12 {
                let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                p.go([first + side * 40f64.to_radians(), 0.0, 0.0], 0.3);
            }
            p.hold(2.0);
            // Slow nods and rolls at four headings 90° apart, each tilt held a second,
            // for the tilt sensor's lag and the distortion's change with tilt.
            p.max_rate = 30f64.to_radians();
            for quarter in 0..4 {
                let h = first + f64::from(quarter) * 90f64.to_radians();
                p.go([h, 0.0, 0.0], 1.0);
                for (pitch, roll) in [(15.0f64, 0.0f64), (-15.0, 0.0), (0.0, 10.0), (0.0, -10.0)] {
                    p.go([h, pitch.to_radians(), roll.to_radians()], 1.0);
                }
                p.go([h, 0.0, 0.0], 1.0);
            }
            p.max_rate = params.max_pan_dps.to_radians();
            p.hold(2.0);
        }
        Scenario::Walk => {
            let length = duration_s.unwrap_or(WALK_S);
            let earth = super::compass::Magnetics::new(params).field_ned_ut;
            let walk = Walk::plan(params, earth, length, p.rng);
            walk_looks(&mut p, &walk, (site, eye), params);
            p.plan.walk = Some(walk);
        }
        Scenario::Session | Scenario::Long => {
            let length =
                duration_s.unwrap_or(if scenario == Scenario::Long { 5.0 * 3600.0 } else { 120.0 });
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
    pub(super) fn pose_at(&self, t_s: f64, cursor: &mut usize) -> ([f64; 3], f64) {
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
        let mut pose = [0, 1, 2].map(|k| seg.from[k] + (seg.to[k] - seg.from[k]) * s);
        if let Some(walk) = &self.walk {
            let sway = walk.sway_rad(t_s);
            pose = [0, 1, 2].map(|k| pose[k] + sway[k]);
        }
        let now = f64::from(u8::from(seg.jitter));
        let before = f64::from(u8::from(seg.run_from));
        let weight = before + (now - before) * min_jerk((t_s - seg.run_start_s) / 0.5);
        (pose, weight)
    }
}

/// Wind jitter: a sum of a few slow sines per axis (deterministic per seed), radians.
pub(super) struct Jitter {
    waves: Vec<[f64; 3]>,
}

impl Jitter {
    pub(super) fn new(rng: &mut Rng, rms_rad: f64) -> Self {
        let waves = (0..9)
            .map(|_| {
                [0.3 + 2.5 * rng.uniform(), rng.uniform() * TAU, rms_rad * (2.0f64 / 3.0).sqrt()]
            })
            .collect();
        Self { waves }
    }

    pub(super) fn at(&self, t: f64) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (k, w) in self.waves.iter().enumerate() {
            out[k % 3] += w[2] * (TAU * w[0] * t + w[1]).sin();
        }
        out
    }
}
