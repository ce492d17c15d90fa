//! What one pass over a log collects for calibration: the gyro samples, the compass
//! words (TCM2, `$PTNTHPR`, HDM and HDG), the still periods, turntable steps and
//! sightings, and the GPS fixes.

use std::path::Path;

use glam::DVec3;

use super::MAX_GYRO_SAMPLES;
use sightline_core::attitude::TiltConvention;
use sightline_core::geo::{CalendarDate, Ecef, Geodetic};
use sightline_sensors::GyroSample;
use sightline_sensors::Sample;
use sightline_sensors::clock::SampleClock;
use sightline_sensors::codec::PayloadError;
use sightline_sensors::drive::{self, Context, FrameOptions, Record, Visitor};
use sightline_sensors::log::LogError;
use sightline_sensors::progress::Watch;

/// A usable compass word: receipt time and magnetic TCM2 angles as the device reports
/// them, radians ([`Word::paper`] turns them into the paper's convention).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Word {
    /// Receipt time, s.
    pub t_s: f64,
    /// Magnetic heading.
    pub heading_rad: f64,
    /// TCM2 pitch.
    pub pitch_rad: f64,
    /// Roll.
    pub roll_rad: f64,
    /// Whether pitch and roll are measured: a heading-only compass (HDM, HDG) gives 0
    /// for both (the turntable and the sightings hold the rig level), and its words pull
    /// no tilt.
    pub tilt: bool,
}

impl Word {
    /// The word with its tilt in the paper's convention, from the device's `convention`.
    #[must_use]
    pub fn paper(&self, convention: TiltConvention) -> Self {
        let a = convention.angles(self.heading_rad, self.pitch_rad, self.roll_rad);
        Self { pitch_rad: a.pitch_rad, roll_rad: a.roll_rad, ..*self }
    }
}

/// Words with their tilt in the paper's convention.
pub(super) fn paper_words(words: &[Word], convention: TiltConvention) -> Vec<Word> {
    words.iter().map(|w| w.paper(convention)).collect()
}

/// A `still` … `moving` period: the rig held still (the gyro bias).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StillPeriod {
    /// Its `still` event, s.
    pub start_s: f64,
    /// Its `moving` event (or the end of the input), s.
    pub end_s: f64,
}

/// A `turntable <deg>` event: the rig now rests level on the turntable at a reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurntableStep {
    /// When, s.
    pub t_s: f64,
    /// The table's reading, degrees (its zero is not north).
    pub reading_deg: f64,
    /// The log's line, for the report.
    pub line: u64,
}

/// A `sighting <id> [<u_px> <v_px> <width_px> <height_px>]` event: the line of sight is
/// now on a landmark — the display's centre, or where it was clicked in an image of that
/// size (a SPAAM-style alignment of the display).
#[derive(Clone, Debug, PartialEq)]
pub struct Sighting {
    /// When, s.
    pub t_s: f64,
    /// The landmark's id in the landmark file.
    pub id: String,
    /// The log's line, for the report.
    pub line: u64,
    /// Where the landmark was seen in the image, if not at its centre.
    pub pixel: Option<Pixel>,
}

/// A position in an image, pixels ((0, 0) the top-left corner, u right, v down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pixel {
    /// Across.
    pub u_px: f64,
    /// Down.
    pub v_px: f64,
    /// The image's width.
    pub width_px: f64,
    /// Its height.
    pub height_px: f64,
}

impl Sighting {
    /// A sighting from its event's arguments: the id alone, or the id and four numbers
    /// (the position within the image, and the image's size); `None` where they are
    /// neither.
    #[must_use]
    pub fn parse(t_s: f64, line: u64, args: &str) -> Option<Self> {
        let words: Vec<&str> = args.split_whitespace().collect();
        let (id, pixel) = match words.as_slice() {
            [id] => (*id, None),
            [id, u, v, w, h] => {
                let n: Vec<f64> = [u, v, w, h].iter().filter_map(|x| x.parse().ok()).collect();
                let [u_px, v_px, width_px, height_px] = n.as_slice() else { return None };
                let inside = (0.0..=*width_px).contains(u_px) && (0.0..=*height_px).contains(v_px);
                if !(width_px.is_finite()
                    && height_px.is_finite()
                    && *width_px >= 1.0
                    && *height_px >= 1.0
                    && inside)
                {
                    return None;
                }
                (
                    *id,
                    Some(Pixel {
                        u_px: *u_px,
                        v_px: *v_px,
                        width_px: *width_px,
                        height_px: *height_px,
                    }),
                )
            }
            _ => return None,
        };
        Some(Self { t_s, id: id.to_owned(), line, pixel })
    }
}

/// What one pass over a log collects for calibration.
#[derive(Clone, Debug, Default)]
pub struct Collected {
    /// Raw gyro samples.
    pub gyro: Vec<GyroSample>,
    /// Usable compass words.
    pub words: Vec<Word>,
    /// Compass words skipped (E002/E004, missing fields, `$PTNTHPR` alarms).
    pub words_skipped: u64,
    /// True headings (HDT, a GNSS compass): no map or declination to calibrate; the
    /// latency where there is no magnetic compass.
    pub true_words: Vec<Word>,
    /// `still` … `moving` periods.
    pub still: Vec<StillPeriod>,
    /// `turntable <deg>` events.
    pub turntable: Vec<TurntableStep>,
    /// `sighting <id>` events: time, landmark id, log line.
    pub sightings: Vec<Sighting>,
    /// Times of all events (they bound the rest after a turntable step or a sighting).
    pub event_times: Vec<f64>,
    /// Sum of GPS fixes in ECEF and their count.
    pub fix_sum: DVec3,
    /// GPS fixes.
    pub fixes: u64,
    /// RMC's date, where a sentence carried one.
    pub date: Option<CalendarDate>,
    /// The log's clock against UTC: the receipt time of the first RMC with a date and a
    /// time of day, s, and that moment in seconds since 1970-01-01 UTC.
    pub utc: Option<(f64, f64)>,
    /// Lines that did not parse or decode.
    pub bad_lines: u64,
    /// Whether the gyro stream was cut at [`MAX_GYRO_SAMPLES`].
    pub gyro_truncated: bool,
    /// Start of a `still` period not yet ended by `moving`.
    pub still_since: Option<f64>,
    /// Time of the last sample taken, s.
    pub last_t_s: f64,
    /// The gyro samples' times, where they arrive in bursts.
    pub gyro_clock: SampleClock,
}

impl Collected {
    /// Read a log once; bad lines (and bad events) are counted and told to `watch`.
    pub fn from_log(path: &Path, watch: &mut dyn Watch) -> Result<Self, LogError> {
        Self::from_log_with_truth(path, None, watch)
    }

    /// [`Collected::from_log`], with the truth and events (the still periods, turntable
    /// steps, sightings) of a second log merged in (`calibrate --truth LOG`: a `.tlog`
    /// beside the log its session's events were typed into).
    pub fn from_log_with_truth(
        path: &Path,
        truth: Option<&Path>,
        watch: &mut dyn Watch,
    ) -> Result<Self, LogError> {
        /// The walk and the visitor both tell the one watcher, in the log's order.
        struct Shared<'a, 'w>(&'a std::cell::RefCell<&'w mut dyn Watch>);
        impl Watch for Shared<'_, '_> {
            fn bad_line(&mut self, e: &LogError) {
                self.0.borrow_mut().bad_line(e);
            }
            fn progress(&mut self, done: f64, total: f64) {
                self.0.borrow_mut().progress(done, total);
            }
        }
        struct Collecting<'a, 'w> {
            source: String,
            collected: Collected,
            watch: Shared<'a, 'w>,
        }
        impl Visitor for Collecting<'_, '_> {
            type Error = LogError;
            fn record(&mut self, r: &Record<'_>, _: &Context) -> Result<(), LogError> {
                let mut report = |e: &LogError| self.watch.bad_line(e);
                self.collected.push(&self.source, r.line, r.t_s, r.sample, &mut report);
                Ok(())
            }
        }
        let shared = std::cell::RefCell::new(watch);
        let source = path.display().to_string();
        let mut visitor = Collecting { source, collected: Self::default(), watch: Shared(&shared) };
        let options = FrameOptions::default();
        let walk =
            drive::walk_with_truth(path, truth, options, &mut visitor, &mut Shared(&shared))?;
        let mut c = visitor.collected;
        c.bad_lines += walk.bad_lines;
        c.finish();
        Ok(c)
    }

    /// Take one sample (from a log, or live from the viewer), `line` naming it in
    /// errors about `source`. Samples come in time order.
    pub fn push(
        &mut self,
        source: &str,
        line: u64,
        t: f64,
        sample: &Sample,
        on_error: &mut dyn FnMut(&LogError),
    ) {
        self.last_t_s = t;
        match sample {
            Sample::Gyro(g) => {
                let t_s = self.gyro_clock.time(t, g.device_t_s);
                if self.gyro.len() < MAX_GYRO_SAMPLES {
                    self.gyro.push(GyroSample { t_s, ..*g });
                } else {
                    self.gyro_truncated = true;
                }
            }
            Sample::Tcm2(w) => match (w.usable, w.heading_rad, w.pitch_rad, w.roll_rad) {
                (true, Some(h), Some(p), Some(r)) => {
                    let w = Word { t_s: t, heading_rad: h, pitch_rad: p, roll_rad: r, tilt: true };
                    self.words.push(w);
                }
                _ => self.words_skipped += 1,
            },
            Sample::Nmea(sentence, fix) => {
                match sentence.compass() {
                    Some(c) if !(c.usable && c.heading_rad.is_finite()) => self.words_skipped += 1,
                    Some(c) if c.north == sightline_sensors::nmea::HeadingRef::True => {
                        let heading_rad = c.heading_rad.rem_euclid(std::f64::consts::TAU);
                        let (pitch_rad, roll_rad, tilt) = (0.0, 0.0, false);
                        self.true_words.push(Word {
                            t_s: t,
                            heading_rad,
                            pitch_rad,
                            roll_rad,
                            tilt,
                        });
                    }
                    Some(c) => {
                        let tilt = c
                            .pitch_rad
                            .zip(c.roll_rad)
                            .filter(|(p, r)| p.is_finite() && r.is_finite());
                        let (pitch_rad, roll_rad) = tilt.unwrap_or((0.0, 0.0));
                        let heading_rad = c.heading_rad.rem_euclid(std::f64::consts::TAU);
                        let tilt = tilt.is_some();
                        self.words.push(Word { t_s: t, heading_rad, pitch_rad, roll_rad, tilt });
                    }
                    None => {}
                }
                if let Some(date) = sentence.rmc_date() {
                    self.date = Some(date);
                }
                if self.utc.is_none()
                    && let sightline_sensors::nmea::Data::Rmc(r) = &sentence.data
                    && let (Some(d), Some(sod)) = (r.date, r.time_s)
                    && let Some(unix) =
                        sightline_core::sun::unix_s(i32::from(d.year), d.month, d.day, sod)
                {
                    self.utc = Some((t, unix));
                }
                if let Some(f) = fix
                    && f.position.is_valid()
                    && f.position.height_m.is_finite()
                {
                    self.fix_sum += f.position.to_ecef().0;
                    self.fixes += 1;
                }
            }
            Sample::Event(e) => {
                self.event_times.push(t);
                match e.kind.as_str() {
                    "still" => self.still_since = Some(t),
                    "moving" => {
                        if let Some(t0) = self.still_since.take() {
                            self.still.push(StillPeriod { start_s: t0, end_s: t });
                        }
                    }
                    "turntable" => match e.args.trim().parse::<f64>() {
                        Ok(deg) if deg.is_finite() => {
                            self.turntable.push(TurntableStep { t_s: t, reading_deg: deg, line });
                        }
                        _ => {
                            let why = PayloadError::EventArgs {
                                kind: e.kind.clone(),
                                args: e.args.clone(),
                            };
                            self.bad_event(source, line, why, on_error);
                        }
                    },
                    "sighting" => {
                        if let Some(s) = Sighting::parse(t, line, &e.args) {
                            self.sightings.push(s);
                        } else {
                            let why = PayloadError::SightingArgs(e.args.clone());
                            self.bad_event(source, line, why, on_error);
                        }
                    }
                    _ => {}
                }
            }
            Sample::Accel(_) | Sample::Mag(_) | Sample::Truth(_) | Sample::Unknown { .. } => {}
        }
    }

    /// An event whose arguments do not parse: counted and told, the rest goes on.
    fn bad_event(
        &mut self,
        source: &str,
        line: u64,
        why: PayloadError,
        on_error: &mut dyn FnMut(&LogError),
    ) {
        self.bad_lines += 1;
        on_error(&LogError::Line { path: source.to_owned(), line, reason: why.into() });
    }

    /// The end of the input: a still period still open ends with it.
    pub fn finish(&mut self) {
        if let Some(t0) = self.still_since.take() {
            self.still.push(StillPeriod { start_s: t0, end_s: self.last_t_s });
        }
    }

    /// The time of the oldest gyro sample or compass word kept, s (`None`: none kept).
    #[must_use]
    pub fn oldest_s(&self) -> Option<f64> {
        let first = |w: &[Word]| w.first().map(|w| w.t_s);
        [self.gyro.first().map(|g| g.t_s), first(&self.words), first(&self.true_words)]
            .into_iter()
            .flatten()
            .reduce(f64::min)
    }

    /// Forget gyro samples and compass words before `t_s` (a live window); events,
    /// fixes and counts are kept.
    pub fn forget_before(&mut self, t_s: f64) {
        let g = self.gyro.partition_point(|s| s.t_s < t_s);
        self.gyro.drain(..g);
        let w = self.words.partition_point(|s| s.t_s < t_s);
        self.words.drain(..w);
        let w = self.true_words.partition_point(|s| s.t_s < t_s);
        self.true_words.drain(..w);
    }

    /// The moment `t_s` of the log in seconds since 1970-01-01 UTC, from the GPS's date
    /// and time of day (`None`: no RMC gave both).
    #[must_use]
    pub fn unix_s_at(&self, t_s: f64) -> Option<f64> {
        self.utc.map(|(t0, unix)| unix + (t_s - t0))
    }

    /// The mean GPS position, where the log has fixes.
    #[must_use]
    pub fn position(&self) -> Option<Geodetic> {
        (self.fixes > 0).then(|| Ecef(self.fix_sum / self.fixes as f64).to_geodetic())
    }

    /// The first event after `t_s`, if any.
    #[must_use]
    pub fn next_event_after(&self, t_s: f64) -> Option<f64> {
        self.event_times.iter().copied().find(|&e| e > t_s)
    }
}
