//! Walking (the `walk` scenario): the walker's path — legs at walking speed between
//! pauses to look around —, the body's motion at the step frequency, and the local
//! magnetic anomalies beside the path (parked cars, lamp posts, rebar) as point dipoles.
//!
//! The gait follows what trunk and head accelerometry of walking adults shows
//! (Moe-Nilssen and Helbostad, *J. Biomech.* 37, 2004; Menz, Lord and Fitzpatrick,
//! *Gait Posture* 18, 2003): the vertical and fore-aft accelerations repeat once a step,
//! the sideways one once a stride (two steps), about 0.5–1 m/s² fore-aft and 0.4 m/s²
//! sideways at the head; the head turns a little with each stride. The walker's
//! acceleration is the path's second derivative, so what the tilt sensor reads and where
//! the GPS puts the walker come from one motion.

use std::f64::consts::{PI, TAU};

use glam::{DVec2, DVec3};

use super::RigParams;
use sightline_core::rng::Rng;

/// How far below the eye the anomalies' sources lie, m (a car's body, a post's foot, the
/// rebar of a kerb, for an eye 1.6 m above the ground).
const SOURCE_DEPTH_M: f64 = 1.0;
/// The nearest and farthest an anomaly's source lies beside the path, m: its heading
/// offset halves about 0.8 times this along the path and is gone in 3–8 m.
const SOURCE_SIDE_M: (f64, f64) = (1.5, 4.0);
/// The vertical bob of the head, m (3 cm peak to peak: 1.9 m/s² at 1.8 steps a second,
/// about the head's vertical acceleration in walking, Menz et al. 2003).
const BOB_M: f64 = 0.015;
/// How long the walker stands still, the head held, before setting off, s (a `still`
/// period: what calibration takes the gyros' bias from).
pub const STILL_S: f64 = 10.0;
/// Start and stop: the walker reaches walking speed over this long, s.
const RAMP_S: f64 = 1.0;

/// One stretch of the path: walking from `from_ne` along `heading_rad` for `length_m`,
/// or (length 0) standing there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Leg {
    /// Its start and end, s.
    pub t0_s: f64,
    /// Its end, s.
    pub t1_s: f64,
    /// Where it starts, m north and east of the start of the walk.
    pub from_ne: DVec2,
    /// The direction walked, radians from true north.
    pub heading_rad: f64,
    /// How far, m (0: a pause).
    pub length_m: f64,
}

impl Leg {
    /// Whether the walker stands.
    #[must_use]
    pub fn is_pause(&self) -> bool {
        self.length_m <= 0.0
    }

    /// Distance walked at `t_s` (within the leg) and the speed then as a fraction of the
    /// walking speed: a smooth start and stop (the speed a smoothstep over `RAMP_S`).
    fn along(&self, t_s: f64) -> (f64, f64) {
        if self.is_pause() {
            return (0.0, 0.0);
        }
        let total = self.t1_s - self.t0_s;
        let ramp = RAMP_S.min(0.5 * total);
        let speed = self.length_m / (total - ramp);
        let tau = (t_s - self.t0_s).clamp(0.0, total);
        let integral = |x: f64| x * x * x - 0.5 * x * x * x * x;
        let smooth = |x: f64| x * x * (3.0 - 2.0 * x);
        if tau < ramp {
            let x = tau / ramp;
            (speed * ramp * integral(x), smooth(x))
        } else if tau > total - ramp {
            let y = (total - tau) / ramp;
            (self.length_m - speed * ramp * integral(y), smooth(y))
        } else {
            (speed * (0.5 * ramp + tau - ramp), 1.0)
        }
    }
}

/// A local anomaly: a magnetic dipole.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dipole {
    /// Where it is, m NED from the start of the walk (at the eye's height: down 0).
    pub at_ned: DVec3,
    /// Its moment times µ0/4π, µT·m³ (its field at r is `(3(m·r̂)r̂ − m)/r³` µT).
    pub moment_ut_m3: DVec3,
}

impl Dipole {
    /// Its field at `p_ned`, µT.
    #[must_use]
    pub fn field_ut(&self, p_ned: DVec3) -> DVec3 {
        let r = p_ned - self.at_ned;
        let d = r.length();
        if d < 1e-3 {
            return DVec3::ZERO;
        }
        let u = r / d;
        (3.0 * self.moment_ut_m3.dot(u) * u - self.moment_ut_m3) / (d * d * d)
    }
}

/// The heading a compass reads in `field` minus the one it reads in `earth` (both NED,
/// µT): the horizontal field's azimuth turned east by δ reads δ less.
#[must_use]
pub fn heading_offset_rad(earth: DVec3, field: DVec3) -> f64 {
    let azimuth = |b: DVec3| b.y.atan2(b.x);
    -sightline_core::attitude::wrap_pi(azimuth(field) - azimuth(earth))
}

/// The walker: the path, the gait and the anomalies beside the path.
#[derive(Clone, Debug, PartialEq)]
pub struct Walk {
    /// The path's legs in time order, covering the walk.
    pub legs: Vec<Leg>,
    /// Steps per second.
    pub step_hz: f64,
    /// The head's turn with each stride, degrees (its yaw; roll 0.6 and pitch 0.4 of it).
    pub sway_deg: f64,
    /// Fore-aft and sideways acceleration amplitudes, m/s².
    pub fore_aft_mps2: f64,
    /// Sideways.
    pub sideways_mps2: f64,
    /// The gait's phases (per seed), radians.
    phases: [f64; 4],
    /// The anomalies beside the path.
    pub anomalies: Vec<Dipole>,
}

impl Walk {
    /// A walk of `duration_s` from the start, for the rig `p`: legs of 20–60 m at
    /// `walk_speed_mps`, turning 30–120° either way, between pauses of 6–15 s; and
    /// `anomalies_per_100m` anomalies beside it, each turning the heading at its nearest
    /// point on the path by up to `anomaly_max_deg` (either sign) in the earth's field
    /// `earth_ned_ut`.
    #[must_use]
    pub fn plan(p: &RigParams, earth_ned_ut: DVec3, duration_s: f64, rng: &mut Rng) -> Self {
        let mut legs = Vec::new();
        let (mut t, mut at, mut heading) = (0.0, DVec2::ZERO, rng.uniform() * TAU);
        // Standing still where the walk begins (`STILL_S`: the gyros' bias), then a first
        // look around.
        let mut pause = STILL_S + 8.0;
        while t < duration_s {
            legs.push(Leg {
                t0_s: t,
                t1_s: t + pause,
                from_ne: at,
                heading_rad: heading,
                length_m: 0.0,
            });
            t += pause;
            if t >= duration_s {
                break;
            }
            let turn = (30.0 + 90.0 * rng.uniform()).to_radians();
            heading = (heading + if rng.uniform() < 0.5 { turn } else { -turn }).rem_euclid(TAU);
            let length_m = 20.0 + 40.0 * rng.uniform();
            let leg_s = length_m / p.walk_speed_mps + RAMP_S;
            legs.push(Leg {
                t0_s: t,
                t1_s: t + leg_s,
                from_ne: at,
                heading_rad: heading,
                length_m,
            });
            at += length_m * DVec2::new(heading.cos(), heading.sin());
            t += leg_s;
            pause = 6.0 + 9.0 * rng.uniform();
        }
        let phases = [0, 1, 2, 3].map(|_| rng.uniform() * TAU);
        let mut walk = Self {
            legs,
            step_hz: p.walk_step_hz,
            sway_deg: p.walk_sway_deg,
            fore_aft_mps2: p.walk_fore_aft_mps2,
            sideways_mps2: p.walk_sideways_mps2,
            phases,
            anomalies: Vec::new(),
        };
        if p.anomaly_max_deg > 0.0 && p.anomalies_per_100m > 0.0 {
            walk.anomalies = walk.place_anomalies(p, earth_ned_ut, rng);
        }
        walk
    }

    /// Anomalies along the legs walked: a Poisson count per leg, each beside the path
    /// at a random side and distance, its moment's direction random and its size set so
    /// that its heading offset where the path passes nearest is the one drawn.
    fn place_anomalies(&self, p: &RigParams, earth: DVec3, rng: &mut Rng) -> Vec<Dipole> {
        let mut out = Vec::new();
        for leg in self.legs.iter().filter(|l| !l.is_pause()) {
            // Poisson by its inter-arrival distances.
            let mut s = -rng.uniform().max(1e-12).ln() * 100.0 / p.anomalies_per_100m;
            while s < leg.length_m {
                let dir = DVec2::new(leg.heading_rad.cos(), leg.heading_rad.sin());
                let nearest = leg.from_ne + s * dir;
                let side = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
                let off = SOURCE_SIDE_M.0 + (SOURCE_SIDE_M.1 - SOURCE_SIDE_M.0) * rng.uniform();
                let at_ne = nearest + side * off * DVec2::new(-dir.y, dir.x);
                let at_ned = DVec3::new(at_ne.x, at_ne.y, SOURCE_DEPTH_M);
                let m = DVec3::new(rng.gauss(), rng.gauss(), rng.gauss()).normalize_or(DVec3::Z);
                let sign = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
                let target = sign * p.anomaly_max_deg.to_radians() * (0.3 + 0.7 * rng.uniform());
                let pass = self.pass(at_ne);
                if let Some(size) = moment_for(earth, m, at_ned, &pass, target) {
                    out.push(Dipole { at_ned, moment_ut_m3: m * size });
                }
                s += -rng.uniform().max(1e-12).ln() * 100.0 / p.anomalies_per_100m;
            }
        }
        out
    }

    /// The eye's positions on the path (its legs every 0.25 m) within `PASS_M` of `at_ne`.
    #[must_use]
    pub fn pass(&self, at_ne: DVec2) -> Vec<DVec3> {
        let mut out = Vec::new();
        for leg in self.legs.iter().filter(|l| !l.is_pause()) {
            let dir = DVec2::new(leg.heading_rad.cos(), leg.heading_rad.sin());
            let n = (leg.length_m / 0.25).ceil() as u32;
            for k in 0..=n {
                let p = leg.from_ne + (f64::from(k) * 0.25).min(leg.length_m) * dir;
                if (p - at_ne).length() <= PASS_M {
                    out.push(DVec3::new(p.x, p.y, 0.0));
                }
            }
        }
        out
    }

    fn leg_at(&self, t_s: f64) -> Option<&Leg> {
        let k = self.legs.partition_point(|l| l.t1_s <= t_s);
        self.legs.get(k.min(self.legs.len().saturating_sub(1)))
    }

    /// The leg under way at `t_s` (the last one after the walk).
    #[must_use]
    pub fn leg(&self, t_s: f64) -> Option<Leg> {
        self.leg_at(t_s).copied()
    }

    /// Where the path is at `t_s` (m north, east), the direction walked and the speed
    /// as a fraction of walking speed: without the gait.
    fn on_path(&self, t_s: f64) -> (DVec2, f64, f64) {
        let Some(leg) = self.leg_at(t_s) else {
            return (DVec2::ZERO, 0.0, 0.0);
        };
        let (d, w) = leg.along(t_s);
        let dir = DVec2::new(leg.heading_rad.cos(), leg.heading_rad.sin());
        (leg.from_ne + d * dir, leg.heading_rad, w)
    }

    /// The eye's position at `t_s`, m NED from where the walk began: the path, and the
    /// gait's fore-aft, sideways and vertical travel while walking.
    #[must_use]
    pub fn eye_ned(&self, t_s: f64) -> DVec3 {
        let (at, heading, w) = self.on_path(t_s);
        if w <= 0.0 {
            return DVec3::new(at.x, at.y, 0.0);
        }
        let step = TAU * self.step_hz;
        let f = step * t_s;
        // Amplitudes of travel for the accelerations asked: a sine of amplitude A at ω
        // accelerates A ω².
        let fore = self.fore_aft_mps2 / (step * step) * (f + self.phases[0]).sin();
        let side = self.sideways_mps2 / (0.25 * step * step) * (0.5 * f + self.phases[1]).sin();
        // Highest where the step's speed is lowest (the body vaults over the stance leg
        // as an inverted pendulum, its kinetic and potential energy out of phase:
        // Cavagna, Heglund and Taylor, Am. J. Physiol. 233, 1977).
        let bob = BOB_M * (f + self.phases[0]).cos();
        let (c, s) = (heading.cos(), heading.sin());
        DVec3::new(at.x + w * (fore * c - side * s), at.y + w * (fore * s + side * c), w * bob)
    }

    /// The eye's velocity, m/s NED (central difference over a millisecond).
    #[must_use]
    pub fn velocity_ned(&self, t_s: f64) -> DVec3 {
        const H: f64 = 1e-3;
        (self.eye_ned(t_s + H) - self.eye_ned(t_s - H)) / (2.0 * H)
    }

    /// The eye's acceleration, m/s² NED (second central difference over `h_s`: the gyro
    /// period makes it the one the sampled path has).
    #[must_use]
    pub fn accel_ned(&self, t_s: f64, h_s: f64) -> DVec3 {
        (self.eye_ned(t_s + h_s) - 2.0 * self.eye_ned(t_s) + self.eye_ned(t_s - h_s)) / (h_s * h_s)
    }

    /// The head's turn with the gait at `t_s` (yaw, pitch, roll), radians.
    #[must_use]
    pub fn sway_rad(&self, t_s: f64) -> [f64; 3] {
        let (_, _, w) = self.on_path(t_s);
        if w <= 0.0 {
            return [0.0; 3];
        }
        let f = TAU * self.step_hz * t_s;
        let a = w * self.sway_deg.to_radians();
        [
            a * (0.5 * f + self.phases[2]).sin(),
            0.4 * a * (f + self.phases[3]).sin(),
            0.6 * a * (0.5 * f + self.phases[2] + 0.5 * PI).sin(),
        ]
    }

    /// The anomalies' field at `p_ned`, µT NED.
    #[must_use]
    pub fn anomaly_ut(&self, p_ned: DVec3) -> DVec3 {
        self.anomalies.iter().map(|d| d.field_ut(p_ned)).sum()
    }

    /// The walk's length, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.legs.last().map_or(0.0, |l| l.t1_s)
    }
}

/// How far either side of its nearest point an anomaly's pass is searched for its
/// strongest offset, m.
const PASS_M: f64 = 12.0;

/// The signed size of a moment along `m` (a unit vector) at `at` whose strongest heading
/// offset on the path walked near it (`pass`, the eye's positions) is `target_rad` (its
/// sign that of the strongest lobe), in the earth's field `earth`; none where it hardly
/// turns it.
fn moment_for(earth: DVec3, m: DVec3, at: DVec3, pass: &[DVec3], target_rad: f64) -> Option<f64> {
    // The strongest offset on the pass, signed.
    let peak = |size: f64| {
        let dipole = Dipole { at_ned: at, moment_ut_m3: m * size };
        pass.iter()
            .map(|&p| heading_offset_rad(earth, earth + dipole.field_ut(p)))
            .fold(0.0, |best: f64, o| if o.abs() > best.abs() { o } else { best })
    };
    // Small sizes turn the heading in proportion: the sign from a small one.
    let probe = 1e-3 * earth.truncate().length();
    let slope = peak(probe) / probe;
    if slope.abs() < 1e-9 {
        return None;
    }
    let sign = (target_rad * slope).signum();
    // Bisection for |peak| = |target| along the signed size.
    let (mut lo, mut hi) = (0.0, probe);
    while peak(sign * hi).abs() < target_rad.abs() {
        hi *= 2.0;
        if hi > 1e6 {
            return None;
        }
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if peak(sign * mid).abs() < target_rad.abs() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(sign * 0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dipole's field on its axis is 2m/r³ and across it −m/r³ (µ0/4π folded into m):
    /// the textbook's values, not this module's formula.
    #[test]
    fn dipole_field_on_and_across_its_axis() {
        let d = Dipole { at_ned: DVec3::ZERO, moment_ut_m3: DVec3::new(0.0, 0.0, 8.0) };
        let on = d.field_ut(DVec3::new(0.0, 0.0, 2.0));
        assert!((on - DVec3::new(0.0, 0.0, 2.0)).length() < 1e-12, "{on}");
        let across = d.field_ut(DVec3::new(2.0, 0.0, 0.0));
        assert!((across - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12, "{across}");
    }

    #[test]
    fn an_eastward_field_reads_west() {
        let earth = DVec3::new(20.0, 0.0, 40.0);
        let turned = DVec3::new(20.0, 20.0 * 5f64.to_radians().tan(), 40.0);
        let off = heading_offset_rad(earth, turned).to_degrees();
        assert!((off + 5.0).abs() < 1e-9, "{off}");
    }

    #[test]
    fn anomalies_turn_the_heading_as_drawn_and_fall_off() {
        let p = RigParams { anomalies_per_100m: 5.0, anomaly_max_deg: 8.0, ..RigParams::default() };
        let earth = DVec3::new(24.0, 4.9, 40.0);
        let walk = Walk::plan(&p, earth, 300.0, &mut Rng::new(3));
        assert!(walk.anomalies.len() > 5, "{}", walk.anomalies.len());
        let mut signs = [0, 0];
        for a in &walk.anomalies {
            // Where the path passes it: its strongest offset within what was asked, and
            // little of it left 10 m from it.
            let offset = |q: DVec3| heading_offset_rad(earth, earth + a.field_ut(q)).to_degrees();
            let pass = walk.pass(a.at_ned.truncate());
            let peak = pass
                .iter()
                .map(|&q| offset(q))
                .fold(0.0, |b: f64, o| if o.abs() > b.abs() { o } else { b });
            assert!(peak.abs() >= 0.3 * 8.0 * 0.98 && peak.abs() <= 8.0 * 1.02, "{peak}");
            signs[usize::from(peak > 0.0)] += 1;
            for &q in pass.iter().filter(|q| (q.truncate() - a.at_ned.truncate()).length() > 10.0) {
                let far = offset(q);
                assert!(far.abs() < 0.25 * peak.abs(), "{peak:.2}° at the pass, {far:.2}° 10 m on");
            }
        }
        assert!(signs[0] > 0 && signs[1] > 0, "offsets of both signs: {signs:?}");
    }

    #[test]
    fn the_path_is_continuous_and_walks_at_speed() {
        let p = RigParams::default();
        let walk = Walk::plan(&p, DVec3::new(24.0, 0.0, 40.0), 200.0, &mut Rng::new(1));
        let mut prev = walk.eye_ned(0.0);
        let mut t = 0.0;
        while t < 200.0 {
            t += 0.01;
            let now = walk.eye_ned(t);
            assert!((now - prev).length() < 0.03, "a jump at {t}: {prev} {now}");
            prev = now;
        }
        let leg = walk.legs.iter().find(|l| !l.is_pause()).copied().expect("a leg");
        let mid = 0.5 * (leg.t0_s + leg.t1_s);
        let v = (walk.eye_ned(mid + 5.0) - walk.eye_ned(mid - 5.0)).truncate().length() / 10.0;
        assert!((v - p.walk_speed_mps).abs() < 0.05, "{v}");
    }
}
