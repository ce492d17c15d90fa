//! What calibration found: the report (`Report`, printed by `sightline calibrate`) and
//! its numbers (`Summary`, `--json`).

use glam::DVec3;
use sightline_core::attitude::wrap_pi;

use super::{alignment, camera, compass, coupling_in_range, gyro, latency, spectrum, tilt};

/// The declination calibration found, and where from.
#[derive(Clone, Debug, PartialEq)]
pub struct DeclinationFound {
    /// True heading = magnetic heading + this, radians.
    pub rad: f64,
    /// Given, or WMM's at the mean fix on the log's date.
    pub source: String,
}

/// Everything calibration found, and what it could not calibrate and why.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// The gyro bias, if there was a still period.
    pub bias: Option<gyro::BiasEstimate>,
    /// The open-loop check over turntable steps.
    pub scale_check: Option<gyro::ScaleCheck>,
    /// The gyros' noise at rest, if there was a still period.
    pub rest_noise: Option<gyro::RestNoise>,
    /// The strongest line of the gyros' spectrum at rest (a spike gets a notch).
    pub gyro_line: Option<spectrum::Line>,
    /// The declination and where it came from.
    pub declination: Option<DeclinationFound>,
    /// The latency estimate and its curve.
    pub latency: Option<latency::LatencyEstimate>,
    /// The compass map and the sightings.
    pub map: Option<compass::MapEstimate>,
    /// The tilt sensor's lag, the tilt leak and the map's tilt terms.
    pub tilt: Option<tilt::TiltFit>,
    /// The z scale from the turntable's moves.
    pub step_scale: Option<gyro::StepScale>,
    /// The display's alignment to the sensors and its field of view, from the sightings.
    pub alignment: Option<alignment::AlignmentFit>,
    /// The camera's latency, from its video's motion against the gyros.
    pub camera_latency: Option<camera::CameraLatency>,
    /// Things not calibrated (or calibrated with a caveat), each with its reason.
    pub notes: Vec<String>,
    /// Bad lines in the log.
    pub bad_lines: u64,
}

/// What calibration found, in numbers (`sightline calibrate --json`; docs/contracts.md).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Summary {
    /// The gyro bias, °/s per axis (`null`: not calibrated).
    pub bias_dps: Option<[f64; 3]>,
    /// Its standard error per axis, °/s.
    pub bias_sigma_dps: Option<[f64; 3]>,
    /// The still time it was averaged over, s.
    pub still_s: Option<f64>,
    /// The gyros' noise density in heading at rest, °/s/√Hz.
    pub gyro_noise_density_dps_rthz: Option<f64>,
    /// The rest threshold turntable steps were held to, °/s.
    pub rest_threshold_dps: Option<f64>,
    /// A noise spike found in the gyros at rest and notched, Hz.
    pub gyro_spike_hz: Option<f64>,
    /// The declination, degrees east.
    pub declination_deg: Option<f64>,
    /// The compass latency and its standard error, ms.
    pub latency_ms: Option<f64>,
    /// Its standard error, ms.
    pub latency_sigma_ms: Option<f64>,
    /// How far the compass's tilt error leaks into its heading (the profile's
    /// `[compass] tilt_coupling`).
    pub tilt_coupling: Option<f64>,
    /// The tilt sensor's lag, ms (`[compass] tilt_lag_ms`).
    pub tilt_lag_ms: Option<f64>,
    /// The map's tilt terms (`[compass_map] tilt_terms`).
    pub tilt_terms: Option<[f64; 4]>,
    /// `turntable` events in the log.
    pub turntable_steps: usize,
    /// Those the map was made from.
    pub turntable_steps_used: usize,
    /// `sighting` events in the log.
    pub sightings: usize,
    /// Those the map took in.
    pub sightings_used: usize,
    /// How the map was made, in words (`null`: no map).
    pub map: Option<String>,
    /// The display's pitch against the sensors, degrees, and its standard error
    /// (`[alignment] display_from_sensor_deg[1]`; `null`: not fitted).
    pub display_pitch_deg: Option<[f64; 2]>,
    /// Its roll, likewise (`display_from_sensor_deg[2]`; pixel sightings only).
    pub display_roll_deg: Option<[f64; 2]>,
    /// Its horizontal field of view, likewise (`[display] hfov_deg`).
    pub display_hfov_deg: Option<[f64; 2]>,
    /// The alignment's residual, pixels RMS.
    pub alignment_rms_px: Option<f64>,
    /// The camera's latency (`[latency] camera_ms`) and its standard error, ms.
    pub camera_latency_ms: Option<[f64; 2]>,
    /// What could not be calibrated, and why.
    pub notes: Vec<String>,
    /// Bad lines in the log.
    pub bad_lines: u64,
}

impl Summary {
    /// The numbers of `report`, for a log with `turntable_steps` and `sightings` events.
    #[must_use]
    pub fn new(report: &Report, turntable_steps: usize, sightings: usize) -> Self {
        let deg3 = |v: DVec3| v.to_array().map(f64::to_degrees);
        let map = report.map.as_ref();
        Self {
            bias_dps: report.bias.map(|b| deg3(b.bias_rps)),
            bias_sigma_dps: report.bias.map(|b| deg3(b.sigma_rps)),
            still_s: report.bias.map(|b| b.duration_s),
            gyro_noise_density_dps_rthz: report
                .rest_noise
                .map(|n| n.density_rps_rthz().to_degrees()),
            rest_threshold_dps: report.rest_noise.map(|n| n.threshold_rps().to_degrees()),
            gyro_spike_hz: report.gyro_line.filter(spectrum::Line::is_spike).map(|l| l.hz),
            declination_deg: report.declination.as_ref().map(|d| d.rad.to_degrees()),
            latency_ms: report.latency.as_ref().map(|l| l.latency_s * 1000.0),
            latency_sigma_ms: report.latency.as_ref().map(|l| l.sigma_s * 1000.0),
            tilt_coupling: report
                .tilt
                .as_ref()
                .map(|t| t.coupling)
                .or_else(|| report.latency.as_ref().map(|l| l.tilt_coupling))
                .map(coupling_in_range),
            tilt_lag_ms: report.tilt.as_ref().map(|t| t.lag_s * 1000.0),
            tilt_terms: report.tilt.as_ref().and_then(|t| t.terms),
            turntable_steps,
            turntable_steps_used: map.map_or(0, |m| m.turntable_steps),
            sightings,
            sightings_used: map.map_or(0, |m| m.sightings.len()),
            map: map.map(|m| m.source.clone()),
            display_pitch_deg: report
                .alignment
                .as_ref()
                .map(|a| [a.pitch_rad.to_degrees(), a.pitch_sigma_rad.to_degrees()]),
            display_roll_deg: report
                .alignment
                .as_ref()
                .and_then(|a| Some([a.roll_rad?.to_degrees(), a.roll_sigma_rad?.to_degrees()])),
            display_hfov_deg: report
                .alignment
                .as_ref()
                .and_then(|a| Some([a.hfov_rad?.to_degrees(), a.hfov_sigma_rad?.to_degrees()])),
            alignment_rms_px: report.alignment.as_ref().map(|a| a.rms_px),
            camera_latency_ms: report
                .camera_latency
                .as_ref()
                .map(|c| [c.latency_s * 1000.0, c.sigma_s * 1000.0]),
            notes: report.notes.clone(),
            bad_lines: report.bad_lines,
        }
    }
}

impl Report {
    /// The gyros: bias, noise and spectrum at rest, the open-loop scale check.
    fn fmt_gyro(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.bias {
            Some(b) => writeln!(
                f,
                "  gyro bias: [{:+.4}, {:+.4}, {:+.4}] °/s over {:.1} s still ({} samples; ±{:.4} °/s, 1σ)",
                b.bias_rps.x.to_degrees(),
                b.bias_rps.y.to_degrees(),
                b.bias_rps.z.to_degrees(),
                b.duration_s,
                b.samples,
                b.sigma_rps.max_element().to_degrees()
            )?,
            None => writeln!(f, "  gyro bias: not calibrated")?,
        }
        if let Some(n) = &self.rest_noise {
            writeln!(
                f,
                "  gyro noise at rest: {:.4} °/s/√Hz in heading ({:.0} ms means spread {:.3} °/s over {} windows): a rest ends above {:.2} °/s",
                n.density_rps_rthz().to_degrees(),
                gyro::REST_WINDOW_S * 1000.0,
                n.window_sigma_rps.to_degrees(),
                n.windows,
                n.threshold_rps().to_degrees()
            )?;
        }
        if let Some(l) = &self.gyro_line {
            if l.is_spike() {
                writeln!(
                    f,
                    "  gyro spectrum at rest: a spike at {:.1} Hz, {:.0} dB over the floor: notched ([gyro] notch_hz = {:.1})",
                    l.hz, l.over_floor_db, l.hz
                )?;
            } else {
                writeln!(
                    f,
                    "  gyro spectrum at rest: no spike (the strongest line, at {:.1} Hz, is {:.1} dB over the floor; {} segments at {:.0} Hz)",
                    l.hz, l.over_floor_db, l.segments, l.rate_hz
                )?;
            }
        }
        if let Some(c) = &self.scale_check {
            writeln!(
                f,
                "  gyro scale check (open loop over the turntable, {} spans of {:.0}–{:.0} s): error mean {:.3}°, worst {:.3}°; the whole sweep asks the z scale × {:.4}",
                c.spans,
                c.min_span_s,
                c.max_span_s,
                c.mean_abs_error_deg,
                c.max_abs_error_deg,
                c.z_scale_factor
            )?;
        }
        Ok(())
    }

    /// The compass: declination, latency, the z scale from its moves, the tilt sensor.
    fn fmt_compass(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.declination {
            Some(d) => writeln!(f, "  declination: {:+.2}° ({})", d.rad.to_degrees(), d.source)?,
            None => writeln!(f, "  declination: not calibrated")?,
        }
        match &self.latency {
            Some(l) => writeln!(
                f,
                "  compass latency: {:.1} ms ± {:.1} ms (1σ), from {} words in {} windows of motion; residual {:.2}° RMS; tilt error leaking into heading × {:.2}",
                l.latency_s * 1000.0,
                l.sigma_s * 1000.0,
                l.words,
                l.windows,
                l.residual_deg,
                l.tilt_coupling
            )?,
            None => writeln!(f, "  compass latency: not calibrated")?,
        }
        if let Some(z) = &self.step_scale {
            writeln!(
                f,
                "  gyro z scale: × {:.4} ± {:.4} from {} turntable moves (residual {:.3}° RMS)",
                z.z_factor, z.sigma, z.steps, z.residual_deg
            )?;
        }
        if let Some(t) = &self.tilt {
            writeln!(
                f,
                "  tilt sensor: lag {:.0} ms (tilt residual {:.2}° RMS; {:.2}° without the lag), from {} words in {} windows of tilt motion; the gyros' x and y scales by it × {:.4}, × {:.4} (a check, not applied: the head's accelerations move the fluid too)",
                t.lag_s * 1000.0,
                t.tilt_residual_deg,
                t.tilt_residual_unlagged_deg,
                t.lag_words,
                t.lag_windows,
                t.gyro_x_factor,
                t.gyro_y_factor
            )?;
            let terms = t.terms.map_or_else(
                || "not fitted".to_owned(),
                |v| format!("[{:+.3}, {:+.3}, {:+.3}, {:+.3}]", v[0], v[1], v[2], v[3]),
            );
            writeln!(
                f,
                "  heading with tilt: leak × {:.2}, map tilt terms {terms} (°/°: pitch sin, pitch cos, roll sin, roll cos); residual {:.2}° RMS ({:.2}° with the leak alone), {} words",
                t.coupling,
                t.heading_residual_deg,
                t.heading_residual_leak_only_deg,
                t.heading_words
            )?;
        }
        Ok(())
    }

    /// The compass map and its sightings.
    fn fmt_map(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(m) = &self.map {
            writeln!(f, "  compass map: {}", m.source)?;
            let c = &m.map.correction_deg;
            if !c.is_empty() {
                let (lo, hi) =
                    c.iter().fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
                writeln!(
                    f,
                    "    correction from {lo:+.2}° to {hi:+.2}° (peak to peak {:.2}°)",
                    hi - lo
                )?;
                for (k, chunk) in c.chunks(12).enumerate() {
                    let row: Vec<String> = chunk.iter().map(|x| format!("{x:+6.2}")).collect();
                    writeln!(
                        f,
                        "    {:3.0}°: {}",
                        k as f64 * 12.0 * m.map.step_deg,
                        row.join(" ")
                    )?;
                }
            }
            for s in &m.sightings {
                writeln!(
                    f,
                    "    sighting {} (line {}, {:.1} km, ±{:.2}°): true bearing {:.2}°, compass {:.2}° → residual before {:+.2}°, after {:+.2}°{}",
                    s.id,
                    s.line,
                    s.range_m / 1000.0,
                    s.sigma_rad.to_degrees(),
                    s.true_bearing_rad.to_degrees().rem_euclid(360.0),
                    s.measured_rad.to_degrees().rem_euclid(360.0),
                    wrap_pi(s.residual_before_rad).to_degrees(),
                    wrap_pi(s.residual_after_rad).to_degrees(),
                    if s.outlier { " (left out)" } else { "" }
                )?;
            }
        } else {
            writeln!(f, "  compass map: not calibrated")?;
        }
        Ok(())
    }

    /// The display's alignment and its sightings.
    fn fmt_alignment(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(a) = &self.alignment {
            let deg = |v: f64| v.to_degrees();
            let roll = a.roll_rad.zip(a.roll_sigma_rad).map_or_else(
                || "not fitted".to_owned(),
                |(r, s)| format!("{:+.2}° ± {:.2}°", deg(r), deg(s)),
            );
            let hfov = a.hfov_rad.zip(a.hfov_sigma_rad).map_or_else(
                || "not fitted".to_owned(),
                |(h, s)| format!("{:.2}° ± {:.2}°", deg(h), deg(s)),
            );
            writeln!(
                f,
                "  display alignment: pitch {:+.2}° ± {:.2}°, roll {roll}, field of view {hfov}; from {} sightings, residual {:.1} px RMS",
                deg(a.pitch_rad),
                deg(a.pitch_sigma_rad),
                a.residuals.len(),
                a.rms_px
            )?;
            for r in &a.residuals {
                let at = r.aim.pixel.map_or_else(
                    || "the centre".to_owned(),
                    |p| {
                        format!(
                            "({:.0}, {:.0}) of {:.0}x{:.0}",
                            p.u_px, p.v_px, p.width_px, p.height_px
                        )
                    },
                );
                writeln!(
                    f,
                    "    sighting {} (line {}) at {at}: elevation residual {:+.3}° ({:.1} px){}",
                    r.aim.id,
                    r.aim.line,
                    deg(r.elevation_rad),
                    r.px,
                    if r.outlier { " (left out)" } else { "" }
                )?;
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "Calibration report")?;
        self.fmt_gyro(f)?;
        self.fmt_compass(f)?;
        self.fmt_map(f)?;
        self.fmt_alignment(f)?;
        if let Some(c) = &self.camera_latency {
            writeln!(
                f,
                "  camera latency: {:.1} ms ± {:.2} ms (arrival minus mid-exposure) from {} of {} frame pairs, residual {:.2} px RMS, scale {:.3}",
                c.latency_s * 1000.0,
                c.sigma_s * 1000.0,
                c.pairs,
                c.pairs_given,
                c.residual_px,
                c.scale
            )?;
        }
        if self.bad_lines > 0 {
            writeln!(f, "  {} bad lines in the log were skipped", self.bad_lines)?;
        }
        for n in &self.notes {
            writeln!(f, "  note: {n}")?;
        }
        Ok(())
    }
}
