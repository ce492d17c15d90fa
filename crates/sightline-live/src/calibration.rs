//! Live calibration: every sample the viewer sees, windowed, as `calib` collects it from
//! a log, with the operator's captures as events; the computations are `calib`'s own.

use std::collections::VecDeque;
use std::sync::mpsc::{Receiver, TryRecvError, sync_channel};

use super::ActionError;
use sightline_calib::{self as calib, Collected};
use sightline_core::landmarks::LandmarkSet;
use sightline_core::profile::Profile;
use sightline_sensors::Sample;

/// A capture the operator started and the calibration waits on.
#[derive(Clone, Debug, PartialEq)]
pub enum Capture {
    /// Hold still until `until_s`: the gyro bias.
    Bias {
        /// Source time it ends, s.
        until_s: f64,
    },
    /// The rig rests on the turntable at a reading until `until_s`.
    Turntable {
        /// The turntable's reading, degrees.
        reading_deg: f64,
        /// Source time it ends, s.
        until_s: f64,
    },
    /// The line of sight rests on a landmark until `until_s` — at the display's centre,
    /// or where `pixel` is (a SPAAM click: the landmark under a cursor there).
    Sighting {
        /// The landmark's id.
        id: String,
        /// Where in the view it is, if not at the centre.
        pixel: Option<calib::Pixel>,
        /// Source time it ends, s.
        until_s: f64,
    },
}

/// How long the rig must rest for each capture, s (the bias average; a turntable step
/// or sighting is averaged by calibration over its rest).
pub const BIAS_CAPTURE_S: f64 = 5.0;
/// See [`BIAS_CAPTURE_S`].
pub const REST_CAPTURE_S: f64 = 2.0;
/// How much gyro and compass data live calibration keeps, s.
pub const CALIBRATION_WINDOW_S: f64 = 900.0;
/// A bias capture is refused when the rig turned more than this during it, °/s RMS
/// about the mean: a held rig is under 0.3 °/s (the sim's jitter, the paper's wind).
pub const STILL_SPREAD_DPS: f64 = 1.0;

/// Live calibration: every sample the viewer sees, windowed, as calibration collects
/// it from a log, with the operator's captures as events; the computations are
/// `calib`'s own.
#[derive(Debug, Default)]
pub struct LiveCalibration {
    /// What calibration would read from a log of the last [`CALIBRATION_WINDOW_S`].
    pub collected: Collected,
    /// The capture in progress.
    pub capture: Option<Capture>,
    /// What happened, newest last (for the panel).
    pub messages: VecDeque<String>,
    events: u64,
    running: Option<Receiver<(Profile, calib::Report)>>,
    /// The field of view the view is drawn with, degrees (`None`: the calibration's
    /// default 40): pixel sightings were clicked through it (the alignment's fit starts
    /// from it, and holds it where it cannot fit it).
    pub display_hfov_deg: Option<f64>,
    /// Where the captures' events are recorded too (`view --record`).
    pub(super) outbox:
        Option<std::sync::mpsc::SyncSender<sightline_sensors::record::RecordedEvent>>,
}

impl LiveCalibration {
    pub(super) fn say(&mut self, text: String) {
        self.messages.push_back(text);
        while self.messages.len() > 8 {
            self.messages.pop_front();
        }
    }

    /// Whether its events also go to a recording.
    pub(super) fn recording(&self) -> bool {
        self.outbox.is_some()
    }

    pub(super) fn event(&mut self, t_s: f64, kind: &str, args: &str) {
        self.events += 1;
        if let Some(outbox) = &self.outbox
            && outbox.try_send((t_s, kind.to_owned(), args.to_owned())).is_err()
        {
            self.say(format!("event {kind} {args} not recorded: the recording fell behind"));
        }
        let sample = Sample::Event(sightline_sensors::Event {
            t_s,
            kind: kind.to_owned(),
            args: args.to_owned(),
        });
        self.collected.push("live", self.events, t_s, &sample, &mut |_| {});
    }

    pub(super) fn push(&mut self, t_s: f64, sample: &Sample) {
        self.collected.push("live", 0, t_s, sample, &mut |_| {});
        // Whatever streams there are (a GNSS compass alone has no gyro), kept for the
        // window and trimmed a minute's worth at a time.
        if self.collected.oldest_s().is_some_and(|t0| t0 < t_s - CALIBRATION_WINDOW_S - 60.0) {
            self.collected.forget_before(t_s - CALIBRATION_WINDOW_S);
        }
    }

    /// Live calibration whose events also go to `outbox` (a recording), where given.
    pub(super) fn recorded_to(
        outbox: Option<std::sync::mpsc::SyncSender<sightline_sensors::record::RecordedEvent>>,
    ) -> Self {
        Self { outbox, ..Self::default() }
    }

    /// Start a capture at source time `now_s` (one at a time).
    pub fn start(&mut self, capture: Capture, now_s: f64) -> Result<(), ActionError> {
        if self.capture.is_some() {
            return Err(ActionError::CaptureRunning);
        }
        match &capture {
            Capture::Bias { .. } => self.event(now_s, "still", ""),
            Capture::Turntable { reading_deg, .. } => {
                if !reading_deg.is_finite() {
                    return Err(ActionError::TurntableReading);
                }
                self.event(now_s, "turntable", &format!("{reading_deg}"));
            }
            Capture::Sighting { id, pixel: None, .. } => self.event(now_s, "sighting", id),
            Capture::Sighting { id, pixel: Some(p), .. } => {
                let args = format!(
                    "{id} {:.1} {:.1} {:.0} {:.0}",
                    p.u_px, p.v_px, p.width_px, p.height_px
                );
                self.event(now_s, "sighting", &args);
            }
        }
        self.capture = Some(capture);
        Ok(())
    }

    /// Advance to source time `now_s`: end a capture that is due. A bias capture
    /// yields its bias (the profile with it), or why not.
    pub(super) fn tick(
        &mut self,
        now_s: f64,
        profile: &Profile,
    ) -> Option<Result<Profile, ActionError>> {
        let until = match &self.capture {
            Some(
                Capture::Bias { until_s }
                | Capture::Turntable { until_s, .. }
                | Capture::Sighting { until_s, .. },
            ) => *until_s,
            None => return None,
        };
        if now_s < until {
            return None;
        }
        let capture = self.capture.take()?;
        self.event(now_s, "moving", "");
        match capture {
            Capture::Bias { .. } => {
                let Some(&period) = self.collected.still.last() else {
                    return Some(Err(ActionError::NoStillPeriod));
                };
                let result = calib::gyro::bias_from_still(&self.collected.gyro, &[period]);
                Some(match result {
                    Ok(b) => {
                        let spread = b.sigma_rps * (b.samples as f64).sqrt();
                        let rms_dps = spread.max_element().to_degrees();
                        if rms_dps > STILL_SPREAD_DPS {
                            Err(ActionError::Moved { rms_dps })
                        } else {
                            let mut p = profile.clone();
                            p.gyro.bias_dps = b.bias_rps.to_array().map(f64::to_degrees);
                            self.say(format!(
                                "gyro bias [{:+.3}, {:+.3}, {:+.3}] °/s over {:.1} s",
                                p.gyro.bias_dps[0],
                                p.gyro.bias_dps[1],
                                p.gyro.bias_dps[2],
                                b.duration_s
                            ));
                            Ok(p)
                        }
                    }
                    Err(e) => Err(e.into()),
                })
            }
            Capture::Turntable { reading_deg, .. } => {
                self.say(format!("turntable step at {reading_deg:.1}° recorded"));
                None
            }
            Capture::Sighting { id, pixel, .. } => {
                let at = pixel
                    .map_or_else(String::new, |p| format!(" at ({:.0}, {:.0})", p.u_px, p.v_px));
                self.say(format!("sighting of {id}{at} recorded"));
                None
            }
        }
    }

    /// The compass latency from the last `seconds` of motion (the paper's method).
    pub fn latency(
        &self,
        seconds: f64,
        now_s: f64,
        profile: &Profile,
    ) -> Result<calib::latency::LatencyEstimate, calib::NotCalibrated> {
        let c = &self.collected;
        let from = now_s - seconds;
        let g = c.gyro.partition_point(|s| s.t_s < from);
        let w = c.words.partition_point(|s| s.t_s < from);
        calib::latency_from(&c.gyro[g..], &c.words[w..], profile)
    }

    /// Calibrate from everything collected, on a thread of its own (it may take a
    /// second); [`LiveCalibration::poll_result`] picks the result up.
    pub fn calibrate_in_background(&mut self, site: &LandmarkSet) -> Result<(), ActionError> {
        if self.running.is_some() {
            return Err(ActionError::CalibrationRunning);
        }
        let mut collected = self.collected.clone();
        collected.finish();
        let (site, hfov) = (site.clone(), self.display_hfov_deg);
        let (tx, rx) = sync_channel(1);
        std::thread::Builder::new()
            .name("calibrate".into())
            .spawn(move || {
                let mut options = calib::Options::default();
                options.hfov_deg = hfov.unwrap_or(options.hfov_deg);
                let result = calib::calibrate(&collected, Some(&site), &options);
                let _ = tx.send(result);
            })
            .map_err(ActionError::Thread)?;
        self.running = Some(rx);
        Ok(())
    }

    /// Whether a background calibration is running.
    #[must_use]
    pub fn calibrating(&self) -> bool {
        self.running.is_some()
    }

    /// A finished background calibration merged into `current`: what the data
    /// calibrated replaces, the rest is kept. With its report.
    pub fn poll_result(&mut self, current: &Profile) -> Option<(Profile, calib::Report)> {
        let rx = self.running.as_ref()?;
        match rx.try_recv() {
            Ok((found, report)) => {
                self.running = None;
                let mut merged = current.clone();
                if report.bias.is_some() {
                    merged.gyro.bias_dps = found.gyro.bias_dps;
                }
                if report.declination.is_some() {
                    merged.declination = found.declination;
                }
                if report.latency.is_some() {
                    merged.latency.compass_ms = found.latency.compass_ms;
                }
                if report.map.is_some() {
                    merged.compass_map = found.compass_map;
                }
                let alignment = report.alignment.as_ref();
                if alignment.is_some() {
                    merged.alignment = found.alignment;
                }
                // A field of view not written is the one drawn: the profile's stays.
                if alignment.is_some_and(|a| a.written.hfov_deg.is_some()) {
                    merged.display = found.display;
                }
                let done: Vec<&str> = [
                    report.bias.is_some().then_some("bias"),
                    report.declination.is_some().then_some("declination"),
                    report.latency.is_some().then_some("latency"),
                    report.map.is_some().then_some("compass map"),
                    alignment.is_some().then_some("display alignment"),
                    alignment.and_then(|a| a.written.hfov_deg).map(|_| "field of view"),
                ]
                .into_iter()
                .flatten()
                .collect();
                self.say(if done.is_empty() {
                    "calibration found nothing to calibrate (see the report)".into()
                } else {
                    format!("calibrated: {}", done.join(", "))
                });
                Some((merged, report))
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                self.running = None;
                self.say("the calibration thread failed".into());
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_compass_without_gyros_is_kept_for_the_window_not_for_ever() {
        // A GNSS compass alone (HDT) at 10 Hz for an hour: what live calibration keeps
        // stays within the window and the minute it is trimmed by.
        let mut live = LiveCalibration::default();
        for k in 0..36_000 {
            let t = f64::from(k) * 0.1;
            let sample =
                sightline_sensors::codec::decode(t, "nmea", "$GPHDT,123.4,T").expect("HDT");
            live.push(t, &sample);
        }
        let kept = live.collected.true_words.len();
        assert!(kept > 9_000 && kept <= 9_600 + 1, "{kept} headings kept");
    }
}
