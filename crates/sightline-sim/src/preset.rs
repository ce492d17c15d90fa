//! Rig presets: sets of parameters drawn per seed within ranges, so that calibration and
//! tracking are tried on many rigs rather than the one they were written against.
//! `--param preset=hard` draws every parameter below that is not given by name; the
//! values drawn are what the log's header records (`rig`), so a log says what made it.
//!
//! | parameter | `hard` draws | why |
//! |---|---|---|
//! | `gyro_noise_density_dps_rthz` | 0.01–0.1 °/s/√Hz | ordinary MEMS gyros (the paper's GyroChips: ≤ 0.05) |
//! | `gyro_bias_dps` | ±0.5 °/s per axis | MEMS turn-on bias |
//! | `gyro_bias_walk_dps_per_sqrt_s` | 0.001–0.01 | bias instability, uncompensated temperature |
//! | `gyro_scale_error` | ±1 % per axis | datasheet scale tolerance |
//! | `compass_latency_s` | 0.05–0.15 s | the paper's 92 ms, other compasses' filters |
//! | `compass_model` | `magnetometer` | a tilt-compensated magnetometer: distortion that depends on tilt, tilt error leaking into heading × tan(dip) |
//! | `hard_iron_ut` | horizontal: 20–30° of heading distortion peak to peak; vertical ±20 % of that | equipment near the compass, seen tilted |
//! | `soft_iron` | diagonal 1 ± 5 %, horizontal cross terms ±3 %, vertical ±1 % | |
//! | `dip_deg`, `field_ut` | 45–65°, 40–55 µT | mid latitudes |
//! | `compass_noise_deg`, `tilt_noise_deg` | 0.1–0.3°, 0.05–0.2° | |
//! | `tilt_settle_s` | 0.08–0.3 s | fluid tilt sensors |
//! | `lever_arm_m` | 0.05–0.15 m | head-worn to handheld |
//! | `max_pan_dps`, `nod_deg`, `head_roll_deg`, `jitter_deg` | 60–150 °/s, 3–8°, 1–4°, 0.1–0.3° | other heads |
//! | `survey_error_m` | 50 (each landmark 10–50 m off) | landmark files from maps |
//! | `gyro_burst`, `gyro_burst_delay_s` | 16, 0–2 ms | USB serial adapters |
//! | `gps_dropouts_per_min`, `gps_dropout_s`, `gps_quality_changes_per_min` | 1, 2–8 s, 1 | a receiver under trees |
//!
//! `--param preset=walk` draws what `hard` draws (the same values for the same seed) and,
//! for the `walk` scenario, the walker and the street:
//!
//! | parameter | `walk` draws | why |
//! |---|---|---|
//! | `walk_speed_mps`, `walk_step_hz` | 1.2–1.6 m/s, 1.7–2 Hz | adults' preferred walking |
//! | `walk_sway_deg`, `walk_fore_aft_mps2`, `walk_sideways_mps2` | 0.5–1.2°, 0.5–1 m/s², 0.3–0.5 m/s² | the head while walking |
//! | `anomalies_per_100m`, `anomaly_max_deg` | 3–6, 8° | parked cars, lamp posts, rebar |
//! | `gps_outage_at_s`, `gps_outage_s` | 60–120 s, 20 s | a street canyon, an underpass |
//! | `compass_reports_field` | true | the TCM2's X/Y/Z |

use super::RigParams;
use super::compass::CompassModel;
use sightline_core::rng::Rng;

/// A preset of rig parameters.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Every effect at once, each drawn per seed within its range (module docs).
    Hard,
    /// `Hard`, and a walker through local anomalies with a GPS outage (module docs).
    Walk,
}

sightline_core::choices!(Preset { Hard => "hard", Walk => "walk" });

impl RigParams {
    /// The parameters with their preset's values drawn for `seed`, except those given by
    /// name; without a preset, the parameters as they are. The result has no preset
    /// left (`preset_drawn` says which was drawn), so drawing again changes nothing.
    #[must_use]
    pub fn drawn(&self, seed: u64) -> Self {
        let Some(preset) = self.preset else {
            return self.clone();
        };
        let mut rng = Rng::new(seed ^ 0x0000_4A4D_0000_0BAD);
        let mut range = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
        let mut d = self.clone();
        let given = |name: &str| self.given.iter().any(|g| g == name);
        macro_rules! draw {
            ($field:ident = $value:expr) => {{
                let v = $value;
                if !given(stringify!($field)) {
                    d.$field = v;
                }
            }};
        }
        draw!(gyro_noise_density_dps_rthz = range(0.01, 0.1));
        draw!(gyro_bias_dps = [range(-0.5, 0.5), range(-0.5, 0.5), range(-0.5, 0.5)]);
        draw!(gyro_bias_walk_dps_per_sqrt_s = range(0.001, 0.01));
        draw!(gyro_scale_error = [range(-0.01, 0.01), range(-0.01, 0.01), range(-0.01, 0.01)]);
        draw!(compass_latency_s = range(0.05, 0.15));
        draw!(compass_model = CompassModel::Magnetometer);
        draw!(dip_deg = range(45.0, 65.0));
        draw!(field_ut = range(40.0, 55.0));
        // Hard iron for 20–30° peak to peak at level: a horizontal part of B_h sin(pp/2),
        // less a little for the soft iron's share.
        let horizontal_ut = d.field_ut * d.dip_deg.to_radians().cos();
        let pp_deg = range(20.0, 30.0);
        let h = 0.9 * horizontal_ut * (0.5 * pp_deg).to_radians().sin();
        let at = range(0.0, std::f64::consts::TAU);
        draw!(hard_iron_ut = [h * at.cos(), h * at.sin(), h * range(-0.2, 0.2)]);
        let (diag, cross, vertical) = (0.05, 0.03, 0.01);
        let mut soft = [0.0; 9];
        for (k, s) in soft.iter_mut().enumerate() {
            let (row, col) = (k / 3, k % 3);
            *s = match (row == col, row == 2 || col == 2) {
                (true, _) => 1.0 + range(-diag, diag),
                (false, false) => range(-cross, cross),
                (false, true) => range(-vertical, vertical),
            };
        }
        draw!(soft_iron = soft);
        draw!(compass_noise_deg = range(0.1, 0.3));
        draw!(tilt_noise_deg = range(0.05, 0.2));
        draw!(tilt_settle_s = range(0.08, 0.3));
        draw!(lever_arm_m = range(0.05, 0.15));
        draw!(max_pan_dps = range(60.0, 150.0));
        draw!(nod_deg = range(3.0, 8.0));
        draw!(head_roll_deg = range(1.0, 4.0));
        draw!(jitter_deg = range(0.1, 0.3));
        draw!(survey_error_m = 50.0);
        draw!(gyro_burst = 16);
        draw!(gyro_burst_delay_s = range(0.0, 0.002));
        draw!(gps_dropouts_per_min = 1.0);
        draw!(gps_dropout_s = range(2.0, 8.0));
        draw!(gps_quality_changes_per_min = 1.0);
        if preset == Preset::Walk {
            // A generator of its own: `hard`'s values stay what they are for the seed.
            let mut rng = Rng::new(seed ^ 0x0000_3A1C_0000_57EE);
            let mut range = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
            draw!(walk_speed_mps = range(1.2, 1.6));
            draw!(walk_step_hz = range(1.7, 2.0));
            draw!(walk_sway_deg = range(0.5, 1.2));
            draw!(walk_fore_aft_mps2 = range(0.5, 1.0));
            draw!(walk_sideways_mps2 = range(0.3, 0.5));
            draw!(anomalies_per_100m = range(3.0, 6.0));
            draw!(anomaly_max_deg = 8.0);
            draw!(gps_outage_at_s = range(60.0, 120.0));
            draw!(gps_outage_s = 20.0);
            draw!(compass_reports_field = true);
        }
        d.preset = None;
        let name = match preset {
            Preset::Hard => "hard",
            Preset::Walk => "walk",
        };
        d.preset_drawn = Some(format!("{name}, seed {seed}"));
        d
    }
}
