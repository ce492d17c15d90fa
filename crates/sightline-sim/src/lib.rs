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

pub mod camera;
mod compass;
pub mod feed;
mod gps;
mod params;
pub(crate) mod plan;
mod preset;
pub mod source;
pub mod walk;

pub use compass::{CompassModel, Magnetics, distortion_rad};
pub use params::RigParams;
use plan::{Jitter, wrap};
pub use plan::{MAX_SIGHTED, Plan, plan};
pub use preset::Preset;
use sightline_core::rng::Rng;

use sightline_core::attitude::EulerZyx;
use sightline_core::geo::{Geodetic, LocalNed};
use sightline_core::landmarks::LandmarkSet;
use sightline_sensors::log::{DisplayHeader, LogError, LogWriter};
use sightline_sensors::progress::Watch;
use sightline_sensors::{CompassReading, Event, GyroSample, Sample, Timed, Truth};

/// The longest run the simulator makes, s (about 11.6 days; the planner lays out every
/// segment at the start: 10¹² s asked for 5 GB).
pub const MAX_DURATION_S: f64 = 1e6;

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
    /// Four minutes of walking at a site: legs at walking speed between pauses to look
    /// around, the head swaying with the steps, the GPS following the walker; with the
    /// `walk` preset, local magnetic anomalies beside the path and a GPS outage.
    Walk,
}

sightline_core::choices!(Scenario {
    Calibration => "calibration",
    Session => "session",
    Long => "long",
    Walk => "walk",
});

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
    /// What a perfect calibration would find for the rig ([`Rig::ideal_profile`] at the
    /// end of the run).
    pub ideal_profile: sightline_core::profile::Profile,
}

impl std::fmt::Display for SimSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (d, g, c, u, n) =
            (self.duration_s, self.gyro, self.compass, self.compass_unusable, self.gps);
        write!(
            f,
            "{d:.0} s simulated: {g} gyro samples, {c} compass words ({u} out of tilt range), {n} GPS sentences"
        )
    }
}

/// A value rounded to the nearest multiple of `step`: what a device's output resolution
/// leaves of it (the TCM2's 0.1°, a receiver's 0.0001′).
fn resolved(v: f64, step: f64) -> f64 {
    (v / step).round() * step
}

/// What a rig is made from: the same spec is the same run.
#[derive(Clone, Debug)]
pub struct RigSpec {
    /// What the rig does.
    pub scenario: Scenario,
    /// The site (the eye at its first standpoint).
    pub site: LandmarkSet,
    /// Its physical parameters.
    pub params: RigParams,
    /// Its seed (hardware and motion).
    pub seed: u64,
    /// Its length, s (`None`: the scenario's own).
    pub duration_s: Option<f64>,
}

/// A point of the rig's past: what the late compass and the fluid tilt sensor see.
#[derive(Clone, Copy, Debug)]
struct Past {
    t_s: f64,
    ned_from_sensor: DQuat,
    /// The fluid tilt sensor's (pitch, roll) then, radians.
    fluid: (f64, f64),
}

/// The simulated rig, stepped one gyro sample at a time: what `simulate` writes to a log
/// and what the simulated source hands to the tracker live.
pub struct Rig {
    spec: RigSpec,
    params: RigParams,
    plan: Plan,
    jitter: Jitter,
    phases: [f64; 2],
    rng: Rng,
    cursor: usize,
    bias_dps: DVec3,
    scale: DVec3,
    /// The recent past, for the late compass.
    history: std::collections::VecDeque<Past>,
    /// The fluid tilt sensor's (pitch, roll), radians: a first-order lag of the apparent
    /// vertical, stepped with the physics.
    tilt: Option<(f64, f64)>,
    next_compass_s: f64,
    next_gps_s: f64,
    next_truth_s: f64,
    gps: gps::Receiver,
    magnetics: Magnetics,
    /// The true gyro bias summed over the still period in progress (°/s, samples), and
    /// its mean over each still period that ended.
    still_bias: Option<(DVec3, u64)>,
    still_means_dps: Vec<[f64; 3]>,
    frame: LocalNed,
    next_event: usize,
    prev_q: DQuat,
    prev_omega: DVec3,
    step: u64,
    steps: u64,
    truth_cursor: usize,
    /// Gyro samples of the burst being gathered, and bursts waiting for delivery.
    burst: Vec<GyroSample>,
    bursts: std::collections::VecDeque<(f64, Vec<GyroSample>)>,
    /// The latest time written (a burst's receipt is stamped no earlier).
    stamped_s: f64,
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
            .map_or(Geodetic::from_degrees(34.0452, -118.6938, 161.7), |s| s.position);
        let mut params = params.drawn(seed);
        if scenario == Scenario::Long && params.compass_distortion_drift_deg_per_h == 0.0 {
            params.compass_distortion_drift_deg_per_h = 6.0;
        }
        // The world's landmarks, where the rig looks and sights: the file's, off by the
        // survey error.
        let world = surveyed_world(site, &eye, params.survey_error_m, seed);
        let plan = plan(scenario, &world, &eye, &params, &mut rng, duration_s);
        let jitter = Jitter::new(&mut rng, params.jitter_deg.to_radians());
        // The rig's hardware (its compass distortion) depends on the seed alone, not on
        // the scenario, so a calibration log and a session log with the same seed are
        // the same rig, and one's calibration applies to the other.
        let mut hardware = Rng::new(seed ^ 0x5EED_0FC0_4A55);
        let phases = [hardware.uniform() * TAU, hardware.uniform() * TAU];
        let steps = (plan.duration_s * params.gyro_rate_hz).ceil() as u64;
        let magnetics = Magnetics::new(&params);
        let spec =
            RigSpec { scenario, site: site.clone(), params: params.clone(), seed, duration_s };
        let mut rig = Self {
            spec,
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
            gps: gps::Receiver::new(seed),
            magnetics,
            still_bias: None,
            still_means_dps: Vec::new(),
            frame: LocalNed::new(eye),
            next_event: 0,
            prev_q: DQuat::IDENTITY,
            prev_omega: DVec3::ZERO,
            step: 0,
            steps,
            truth_cursor: 0,
            burst: Vec::new(),
            bursts: std::collections::VecDeque::new(),
            stamped_s: 0.0,
            summary: SimSummary { duration_s: 0.0, ..SimSummary::default() },
        };
        rig.prev_q = rig.orientation(0.0);
        rig
    }

    /// The same rig from its start (what a seek back replays).
    #[must_use]
    pub fn restarted(&self) -> Self {
        let s = &self.spec;
        Self::new(s.scenario, &s.site, &s.params, s.seed, s.duration_s)
    }

    /// What it was made from.
    #[must_use]
    pub fn spec(&self) -> &RigSpec {
        &self.spec
    }

    /// The time of the next step's samples, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.step as f64 / self.params.gyro_rate_hz
    }

    /// The parameters in force (the `long` scenario sets its drift).
    #[must_use]
    pub fn params(&self) -> &RigParams {
        &self.params
    }

    /// The calibration a perfect calibration would find for this rig: the declination,
    /// the gyro bias (its true mean over the first still period that has ended, else its
    /// initial value), the inverse of the scale error, the
    /// compass latency and the distortion map (true minus measured, at measured headings
    /// every 5°, found by inverting the distortion). What `calibrate` should approach,
    /// and what tests use to separate the tracker from the calibration.
    #[must_use]
    pub fn ideal_profile(&self) -> sightline_core::profile::Profile {
        let p = &self.params;
        let decl = p.declination_deg.to_radians();
        let correction_deg = match p.compass_model {
            CompassModel::Harmonic => (0..72)
                .map(|k| {
                    // Measured (after declination) m = true − decl + d(true − decl) + decl;
                    // find the magnetic heading h with h + d(h) = m − decl by fixed point.
                    let m = f64::from(k) * 5f64.to_radians() - decl;
                    let mut h = m;
                    for _ in 0..50 {
                        h = m - distortion_rad(h, p.compass_distortion_pp_deg, self.phases, 0.0);
                    }
                    sightline_core::attitude::wrap_pi(h - m).to_degrees()
                })
                .collect(),
            CompassModel::Magnetometer => self.magnetics.level_map_deg(decl),
        };
        let mut compass_map = sightline_core::profile::CompassMap {
            step_deg: sightline_core::profile::CompassMap::STEP_DEG,
            correction_deg,
            tilt_terms: None,
        };
        if p.compass_model == CompassModel::Magnetometer {
            compass_map.tilt_terms = Some(self.magnetics.tilt_terms(decl, &compass_map));
        }
        // The bias: its true mean over the first still period, once there has been one.
        let bias_dps = self.still_means_dps.first().copied().unwrap_or(p.gyro_bias_dps);
        sightline_core::profile::Profile {
            version: 1,
            declination: Some(sightline_core::profile::Declination { deg: p.declination_deg }),
            gyro: sightline_core::profile::Gyro {
                bias_dps,
                scale: p.gyro_scale_error.map(|e| 1.0 / (1.0 + e)),
                notch_hz: (p.gyro_spike_dps > 0.0).then_some(p.gyro_spike_hz),
                notch_width_hz: None,
            },
            latency: sightline_core::profile::Latency {
                compass_ms: p.compass_latency_s * 1000.0,
                camera_ms: p.camera_latency_s * 1000.0,
            },
            compass_map,
            compass: sightline_core::profile::Compass {
                convention: p.compass_convention,
                // A magnetometer levelled by its own tilt leaks tilt error × tan(dip);
                // the harmonic model's heading does not see its tilt.
                tilt_coupling: match p.compass_model {
                    CompassModel::Harmonic => 0.0,
                    CompassModel::Magnetometer => p.dip_deg.to_radians().tan(),
                },
                // The fluid settles as a first-order lag of this time constant.
                tilt_lag_ms: p.tilt_settle_s * 1000.0,
            },
            // Known exactly but for what the map's sampling and linear tilt terms leave,
            // and the bias's wander since its still period; the scale exactly.
            bound: sightline_core::profile::BoundInputs {
                map_residual_deg: 0.1,
                latency_sigma_ms: 0.5,
                bias_sigma_dps: 0.005,
                gyro_scale_sigma: 0.0,
            },
            alignment: sightline_core::profile::Alignment {
                display_from_sensor_deg: p.display_from_sensor_deg,
            },
            display: sightline_core::profile::DisplayCal { hfov_deg: p.display_hfov_deg },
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
        if self.plan.segments.get(self.truth_cursor).is_some_and(|s| s.t0_s > t_s) {
            self.truth_cursor = 0;
        }
        let mut cursor = self.truth_cursor;
        let q = Self::pose(&self.plan, &self.jitter, t_s, &mut cursor);
        self.truth_cursor = cursor;
        q
    }

    /// The eye's standpoint: its true position where the rig does not walk, where the
    /// walk begins in `walk`.
    #[must_use]
    pub fn eye(&self) -> Geodetic {
        self.frame.origin
    }

    /// The walker (the `walk` scenario's path, gait and anomalies).
    #[must_use]
    pub fn walk(&self) -> Option<&walk::Walk> {
        self.plan.walk.as_ref()
    }

    /// The eye's position at `t_s`, m NED from its standpoint.
    fn eye_ned(&self, t_s: f64) -> DVec3 {
        self.plan.walk.as_ref().map_or(DVec3::ZERO, |w| w.eye_ned(t_s))
    }

    /// The eye's true position at `t_s` (the standpoint, but for a walker).
    #[must_use]
    pub fn eye_at(&self, t_s: f64) -> Geodetic {
        match &self.plan.walk {
            None => self.frame.origin,
            Some(w) => self.frame.to_geodetic(w.eye_ned(t_s)),
        }
    }

    fn orientation(&mut self, t: f64) -> DQuat {
        Self::pose(&self.plan, &self.jitter, t, &mut self.cursor)
    }

    fn pose(plan: &Plan, jitter: &Jitter, t: f64, cursor: &mut usize) -> DQuat {
        let (pose, weight) = plan.pose_at(t, cursor);
        let j = if weight > 0.0 { jitter.at(t).map(|a| a * weight) } else { [0.0; 3] };
        EulerZyx {
            yaw_rad: pose[0] + j[0],
            pitch_rad: pose[1] + 0.5 * j[1],
            roll_rad: pose[2] + 0.3 * j[2],
        }
        .to_quat()
    }

    /// An event of the plan, received at `t_s`. A still period's end is followed by a
    /// `bias-truth X Y Z` event: the true gyro bias over the period, °/s (what a perfect
    /// calibration finds there; readers that do not know it ignore it).
    fn event(&mut self, t_s: f64, out: &mut Vec<Timed>) {
        let mut e = self.plan.events[self.next_event].clone();
        if let Some(&(_, los_ned)) =
            self.plan.pixel_sightings.iter().find(|(k, _)| *k == self.next_event)
        {
            // Clicked where the landmark is seen now, through the display's own frame
            // and field of view, within the click's error.
            let q = Self::pose(&self.plan, &self.jitter, t_s, &mut 0)
                * self.params.sensor_from_display();
            let camera = self.params.display_camera();
            let mut click =
                Rng::new(self.spec.seed ^ (self.next_event as u64).wrapping_mul(0x9E37));
            let sigma = self.params.click_sigma_px;
            if let Some(px) = camera.project(q.inverse() * los_ned).filter(|p| camera.contains(*p))
            {
                e.args = format!(
                    "{} {:.1} {:.1} {} {}",
                    e.args,
                    px.x + sigma * click.gauss(),
                    px.y + sigma * click.gauss(),
                    camera.width_px,
                    camera.height_px
                );
            } else {
                // Not in the view (a field of view too narrow for the place): a note,
                // not a sighting at the centre.
                e.args = format!("pixel sighting of {} missed: not in the view", e.args);
                "note".clone_into(&mut e.kind);
            }
        }
        self.next_event += 1;
        let kind = e.kind.clone();
        out.push(Timed { t_s, sample: Sample::Event(Event { t_s, ..e }) });
        self.stamped_s = self.stamped_s.max(t_s);
        match kind.as_str() {
            "still" => self.still_bias = Some((DVec3::ZERO, 0)),
            "moving" => {
                if let Some((sum, n)) = self.still_bias.take()
                    && n > 0
                {
                    let mean = (sum / n as f64).to_array();
                    self.still_means_dps.push(mean);
                    let args = format!("{:.6} {:.6} {:.6}", mean[0], mean[1], mean[2]);
                    let kind = "bias-truth".to_owned();
                    out.push(Timed { t_s, sample: Sample::Event(Event { t_s, kind, args }) });
                }
            }
            _ => {}
        }
    }

    /// The true mean gyro bias over each still period that has ended, °/s.
    #[must_use]
    pub fn still_bias_means_dps(&self) -> &[[f64; 3]] {
        &self.still_means_dps
    }

    /// Advance one gyro sample, appending its samples (in time order) to `out`. `false`
    /// once the scenario is over (then the remaining events have been appended).
    pub fn step(&mut self, out: &mut Vec<Timed>) -> bool {
        let dt = 1.0 / self.params.gyro_rate_hz;
        if self.step >= self.steps {
            // What is left of the gyro's bursts arrives at the end.
            let mut end = self.plan.duration_s;
            if !self.burst.is_empty() {
                let last = std::mem::take(&mut self.burst);
                self.bursts.push_back((end, last));
            }
            for (due, samples) in std::mem::take(&mut self.bursts) {
                end = end.max(due);
                for g in samples {
                    out.push(Timed {
                        t_s: end,
                        sample: Sample::Gyro(GyroSample { t_s: end, ..g }),
                    });
                    self.summary.gyro += 1;
                }
            }
            while self.next_event < self.plan.events.len() {
                self.event(end, out);
            }
            self.summary.duration_s = end;
            return false;
        }
        let t = self.step as f64 * dt;
        self.step += 1;
        while self.plan.events.get(self.next_event).is_some_and(|e| e.t_s <= t) {
            self.event(t, out);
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
        // (At the first step there is no rate before: the rig was already turning so.)
        let alpha = if self.step == 1 { DVec3::ZERO } else { (omega - self.prev_omega) / dt };
        let accel_body = alpha.cross(r) + omega.cross(omega.cross(r));
        self.prev_omega = omega;
        // Fluid tilt sensor: it levels to the apparent vertical (gravity minus the
        // sensor's acceleration), with a first-order lag, continuously (as a fluid does,
        // not at the compass's word rate).
        // A walker's own acceleration tilts the apparent vertical as well.
        let walker = self.plan.walk.as_ref().map_or(DVec3::ZERO, |w| w.accel_ned(t, dt));
        let down = (self.prev_q.inverse() * (DVec3::new(0.0, 0.0, 9.806_65) - walker)) - accel_body;
        let roll_apparent = down.y.atan2(down.z);
        let pitch_apparent = (-down.x).atan2(down.y.hypot(down.z));
        let a = 1.0 - (-dt / p.tilt_settle_s.max(1e-6)).exp();
        let fluid = match self.tilt {
            None => (pitch_apparent, roll_apparent),
            Some((p0, r0)) => (p0 + a * (pitch_apparent - p0), r0 + a * wrap(roll_apparent - r0)),
        };
        self.tilt = Some(fluid);
        self.history.push_back(Past { t_s: t, ned_from_sensor: self.prev_q, fluid });
        let compass_period = 1.0 / p.compass_rate_hz;
        while self.history.len() > 2
            && self.history[1].t_s < t - p.compass_latency_s - 2.0 * compass_period
        {
            self.history.pop_front();
        }
        // Gyro.
        let rng = &mut self.rng;
        self.bias_dps += DVec3::new(rng.gauss(), rng.gauss(), rng.gauss())
            * (p.gyro_bias_walk_dps_per_sqrt_s * dt.sqrt());
        let sigma = p.gyro_noise_dps.hypot(p.gyro_noise_density_dps_rthz * p.gyro_rate_hz.sqrt());
        let noise = DVec3::new(rng.gauss(), rng.gauss(), rng.gauss()) * sigma;
        let spike = if p.gyro_spike_dps > 0.0 {
            let phase = TAU * p.gyro_spike_hz * t;
            DVec3::new(phase.sin(), (phase + 2.1).sin(), (phase + 4.2).sin()) * p.gyro_spike_dps
        } else {
            DVec3::ZERO
        };
        if let Some((sum, n)) = &mut self.still_bias {
            *sum += self.bias_dps;
            *n += 1;
        }
        let measured = (omega.to_degrees_vec() * self.scale + self.bias_dps + noise + spike)
            .clamp(DVec3::splat(-p.gyro_range_dps), DVec3::splat(p.gyro_range_dps));
        let lsb = p.gyro_lsb_dps;
        let quantized = if lsb > 0.0 { (measured / lsb).round() * lsb } else { measured };
        let truth_period = 1.0 / p.truth_rate_hz;
        let device_t_s = self.device_time(t);
        self.deliver_gyro(
            t,
            GyroSample { t_s: t, rate_rps: quantized * PI / 180.0, device_t_s },
            out,
        );
        if t >= self.next_truth_s {
            out.push(Timed {
                t_s: t,
                sample: Sample::Truth(Truth {
                    t_s: t,
                    ned_from_sensor: self.prev_q,
                    position: Some(self.eye_at(t)),
                }),
            });
            self.next_truth_s += truth_period;
        }
        // The compass word received now describes the moment one latency ago.
        if t >= self.next_compass_s {
            let word = self.compass_word(t);
            out.push(Timed { t_s: t, sample: Sample::Tcm2(word) });
            self.next_compass_s += compass_period;
        }
        if t >= self.next_gps_s {
            self.summary.gps += 2;
            let at = self.eye_ned(t);
            let velocity = self.plan.walk.as_ref().map_or(DVec3::ZERO, |w| w.velocity_ned(t));
            let fixes =
                self.gps.sentences(&self.params, &mut self.rng, &self.frame, (at, velocity), t);
            for sentence in fixes {
                let fix = sentence.fix(t);
                out.push(Timed { t_s: t, sample: Sample::Nmea(Box::new(sentence), fix) });
            }
            self.next_gps_s += 1.0 / self.params.gps_rate_hz;
        }
        self.prev_q = q;
        true
    }

    /// Hand over the gyro sample taken at `t`: at once, or (`gyro_burst` > 1) with the
    /// rest of its burst, all stamped with one receive time `gyro_burst_delay_s` after
    /// the burst's last sample, as a USB serial adapter delivers them.
    fn deliver_gyro(&mut self, t: f64, sample: GyroSample, out: &mut Vec<Timed>) {
        let (burst, delay) = (self.params.gyro_burst.max(1), self.params.gyro_burst_delay_s);
        self.burst.push(sample);
        if self.burst.len() >= burst as usize {
            // The jitter from its own hash of the burst's time, so that the rig's noise
            // is the same with and without it (a twin differs only in its stamps).
            let jitter = self.params.gyro_burst_jitter_s * unit_hash(t.to_bits());
            let due = (t + delay + jitter).max(self.bursts.back().map_or(0.0, |b| b.0));
            self.bursts.push_back((due, std::mem::take(&mut self.burst)));
        }
        while self.bursts.front().is_some_and(|(due, _)| *due <= t + 1e-9) {
            let Some((due, samples)) = self.bursts.pop_front() else { break };
            // Received when due, not at the next gyro step.
            let rx = due.min(t).max(self.stamped_s);
            self.stamped_s = rx;
            for g in samples {
                out.push(Timed { t_s: rx, sample: Sample::Gyro(GyroSample { t_s: rx, ..g }) });
                self.summary.gyro += 1;
            }
        }
    }

    /// The device's own time of the gyro sample taken at `t`, to the microsecond, where
    /// the rig's lines carry it.
    fn device_time(&self, t: f64) -> Option<f64> {
        let drift = 1.0 + self.params.gyro_device_clock_drift_ppm * 1e-6;
        self.params.gyro_device_clock.then(|| ((100.0 + t * drift) * 1e6).round() / 1e6)
    }

    /// The TCM2's word received at `t`, at its output resolution (0.1°).
    fn compass_word(&mut self, t: f64) -> CompassReading {
        let p = &self.params;
        let seen = t - p.compass_latency_s;
        let k = self.history.partition_point(|h| h.t_s < seen).min(self.history.len() - 1);
        let Past { ned_from_sensor: q_seen, fluid: (pitch, roll), .. } = self.history[k];
        let e = EulerZyx::from_quat(q_seen);
        let tilt_noise = p.tilt_noise_deg.to_radians();
        // The local anomalies' field where the eye was then.
        let anomaly = match &self.plan.walk {
            Some(w) if !w.anomalies.is_empty() => w.anomaly_ut(w.eye_ned(seen)),
            _ => DVec3::ZERO,
        };
        let earth = self.magnetics.field_ned_ut;
        let rng = &mut self.rng;
        let (heading, tcm2_pitch, tcm2_roll) = match p.compass_model {
            CompassModel::Harmonic => {
                // The apparent vertical's Euler tilt, in the compass's convention.
                let apparent = EulerZyx { yaw_rad: 0.0, pitch_rad: pitch, roll_rad: roll };
                let (tp, tr) = p.compass_convention.tilt_of(apparent.to_quat());
                let magnetic = e.yaw_rad - p.declination_deg.to_radians();
                let drift = (p.compass_distortion_drift_deg_per_h * seen / 3600.0).to_radians();
                let heading = magnetic
                    + distortion_rad(magnetic, p.compass_distortion_pp_deg, self.phases, drift)
                    + walk::heading_offset_rad(earth, earth + anomaly)
                    + rng.gauss() * p.compass_noise_deg.to_radians();
                (heading, tp + rng.gauss() * tilt_noise, wrap(tr + rng.gauss() * tilt_noise))
            }
            CompassModel::Magnetometer => {
                // The compass levels its field with the tilt it measures (noise and
                // all), so tilt error leaks into the heading.
                let (pn, rn) = (pitch + rng.gauss() * tilt_noise, roll + rng.gauss() * tilt_noise);
                let field = self.magnetics.measured_in(q_seen, earth + anomaly);
                let heading = Magnetics::heading(field, pn, rn)
                    + rng.gauss() * p.compass_noise_deg.to_radians();
                let apparent = EulerZyx { yaw_rad: 0.0, pitch_rad: pn, roll_rad: rn };
                let (tp, tr) = p.compass_convention.tilt_of(apparent.to_quat());
                (heading, tp, tr)
            }
        };
        let range = p.tilt_range_deg.to_radians();
        let out_of_range = pitch.abs() > range || roll.abs() > range;
        // What the compass's magnetometer sees, where its words say (the harmonic model
        // has no iron: the field as it is), to its output's 0.01 µT.
        let field_ut = p.compass_reports_field.then(|| {
            let b = match p.compass_model {
                CompassModel::Harmonic => q_seen.inverse() * (earth + anomaly),
                CompassModel::Magnetometer => self.magnetics.measured_in(q_seen, earth + anomaly),
            };
            b.map(|v| resolved(v, 0.01))
        });
        let tenth = |rad: f64| resolved(rad.to_degrees(), 0.1).to_radians();
        let reading = CompassReading {
            t_s: t,
            heading_rad: Some(tenth(heading.rem_euclid(TAU)).rem_euclid(TAU)),
            pitch_rad: Some(tenth(tcm2_pitch)),
            roll_rad: Some(tenth(wrap(tcm2_roll))),
            field_ut,
            temperature_c: Some(21.5),
            error_code: if out_of_range { 0x002 } else { 0 },
            usable: !out_of_range,
        };
        self.summary.compass += 1;
        self.summary.compass_unusable += u64::from(out_of_range);
        reading
    }
}

/// The site as the world has it: each landmark moved horizontally by 1/5 to all of
/// `error_m` in a direction of its own (drawn per seed), the standpoints where they are.
fn surveyed_world(site: &LandmarkSet, eye: &Geodetic, error_m: f64, seed: u64) -> LandmarkSet {
    if error_m <= 0.0 {
        return site.clone();
    }
    let mut rng = Rng::new(seed ^ 0x5_0C7E_0000);
    let mut world = site.clone();
    let frame = LocalNed::new(*eye);
    for l in &mut world.landmarks {
        let (r, at) = (error_m * (0.2 + 0.8 * rng.uniform()), rng.uniform() * TAU);
        let ned = frame.to_ned(&l.position) + DVec3::new(r * at.cos(), r * at.sin(), 0.0);
        let mut moved = frame.to_geodetic(ned);
        moved.height_m = l.position.height_m;
        l.position = moved;
    }
    world
}

/// Simulate `scenario` at `site` (the eye at its first standpoint) into `out`.
pub fn simulate(
    scenario: Scenario,
    site: &LandmarkSet,
    params: &RigParams,
    seed: u64,
    duration_s: Option<f64>,
    out: &std::path::Path,
    watch: &mut dyn Watch,
) -> Result<SimSummary, LogError> {
    simulate_with_camera(scenario, site, params, seed, duration_s, out, None, watch)
}

/// [`simulate`], the log also saying where the simulated camera's video is and when its
/// first frame arrived: `camera = (video, start_s)` writes `event camera-start <video>` at
/// `start_s` (`video::sim::SimCamera` renders the frames).
#[allow(clippy::too_many_arguments)]
pub fn simulate_with_camera(
    scenario: Scenario,
    site: &LandmarkSet,
    params: &RigParams,
    seed: u64,
    duration_s: Option<f64>,
    out: &std::path::Path,
    mut camera: Option<(&str, f64)>,
    watch: &mut dyn Watch,
) -> Result<SimSummary, LogError> {
    let mut rig = Rig::new(scenario, site, params, seed, duration_s);
    let scenario_name = scenario.to_string();
    let display = rig.params().display_header().to_json();
    let mut w = LogWriter::create(
        out,
        &[
            ("source", "sightline simulate"),
            ("scenario", &scenario_name),
            ("seed", &seed.to_string()),
            ("site", site.title.as_deref().unwrap_or(&site.source)),
            ("rig", &serde_json::to_string(rig.params()).unwrap_or_default()),
            (DisplayHeader::KEY, &display),
        ],
    )?;
    let mut samples = Vec::with_capacity(8);
    let total_s = rig.duration_s();
    let report_every = rig.params().gyro_rate_hz.round().max(1.0) as u64;
    // A run of a minute or less is over before a bar would say anything.
    let reported = total_s > sightline_sensors::drive::PROGRESS_AFTER_S;
    loop {
        samples.clear();
        let more = rig.step(&mut samples);
        for s in &samples {
            if let Some((video, start_s)) = camera
                && s.t_s >= start_s
            {
                let kind = sightline_sensors::video::CAMERA_START_EVENT.to_owned();
                let event = Event { t_s: start_s, kind, args: video.to_owned() };
                w.write_sample(&Timed { t_s: start_s, sample: Sample::Event(event) })?;
                camera = None;
            }
            w.write_sample(s)?;
        }
        if reported && rig.step.is_multiple_of(report_every) {
            watch.progress(rig.time_s(), total_s);
        }
        if !more {
            break;
        }
    }
    w.finish()?;
    if reported {
        watch.progress(total_s, total_s);
    }
    Ok(SimSummary { ideal_profile: rig.ideal_profile(), ..rig.summary.clone() })
}

trait ToDegrees {
    fn to_degrees_vec(self) -> DVec3;
}

impl ToDegrees for DVec3 {
    fn to_degrees_vec(self) -> DVec3 {
        self * (180.0 / PI)
    }
}

/// A number in [0, 1) from `x` (splitmix64's finalizer).
fn unit_hash(x: u64) -> f64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) as f64 / 2f64.powi(64)
}
