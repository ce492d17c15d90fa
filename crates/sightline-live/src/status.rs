//! What the panel shows of a session: each stream's rate and age, the devices, the live
//! plots of Figures 9–11 and the registration error.

use std::collections::VecDeque;

use sightline_sensors::serial::{DeviceConfig, DeviceStatus};

/// Counts and rates of one stream, for the status panel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StreamStatus {
    /// Samples seen.
    pub count: u64,
    /// Samples per second over the last whole second of source time.
    pub rate_hz: f64,
    /// Source time of the last one, s.
    pub last_s: Option<f64>,
    window_start_s: f64,
    window_count: u64,
}

impl StreamStatus {
    pub(super) fn saw(&mut self, t_s: f64) {
        self.count += 1;
        self.last_s = Some(t_s);
        if t_s - self.window_start_s >= 1.0 || t_s < self.window_start_s {
            let span = t_s - self.window_start_s;
            self.rate_hz =
                if span > 0.0 && span < 2.0 { self.window_count as f64 / span } else { 0.0 };
            self.window_start_s = t_s;
            self.window_count = 0;
        }
        self.window_count += 1;
    }

    /// Seconds since the last one, at source time `now_s`.
    #[must_use]
    pub fn age_s(&self, now_s: f64) -> Option<f64> {
        self.last_s.map(|t| (now_s - t).max(0.0))
    }
}

/// Per-stream status of the samples the viewer has seen.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorStatus {
    /// Gyro samples.
    pub gyro: StreamStatus,
    /// TCM2 words.
    pub compass: StreamStatus,
    /// NMEA sentences.
    pub gps: StreamStatus,
    /// Accelerometer and magnetometer samples.
    pub imu: StreamStatus,
    /// Truth samples.
    pub truth: StreamStatus,
    /// The last GPS fix's quality and satellites, as text.
    pub last_fix: Option<String>,
    /// TCM2 words marked unusable (E002/E004) or missing fields.
    pub compass_unusable: u64,
    /// Samples the tracker refused as not finite or physically impossible.
    pub rejected: u64,
    /// Times the gyro's device clock stalled, went back or jumped.
    pub device_time_resets: u64,
    /// The serial devices, where the source is devices.
    pub devices: Vec<(DeviceConfig, DeviceStatus)>,
}

/// One point of the live plots: time and degrees.
pub type PlotPoint = [f64; 2];

/// The series of the live plots (Figures 9–11: the compass against the fused
/// estimate), over the last [`Plots::window_s`] seconds of source time.
#[derive(Clone, Debug, PartialEq)]
pub struct Plots {
    /// How much is kept, s.
    pub window_s: f64,
    /// The calibrated compass heading at each word's receipt, degrees (true).
    pub compass_heading: VecDeque<PlotPoint>,
    /// The displayed heading at each frame's display time, degrees.
    pub fused_heading: VecDeque<PlotPoint>,
    /// The true heading at each frame's display time, degrees.
    pub true_heading: VecDeque<PlotPoint>,
    /// The compass roll at each word's receipt, degrees.
    pub compass_roll: VecDeque<PlotPoint>,
    /// The displayed roll per frame, degrees.
    pub fused_roll: VecDeque<PlotPoint>,
    /// The true roll per frame, degrees.
    pub true_roll: VecDeque<PlotPoint>,
    /// The frame's largest registration error, degrees.
    pub error: VecDeque<PlotPoint>,
}

impl Default for Plots {
    fn default() -> Self {
        Self {
            window_s: 20.0,
            compass_heading: VecDeque::new(),
            fused_heading: VecDeque::new(),
            true_heading: VecDeque::new(),
            compass_roll: VecDeque::new(),
            fused_roll: VecDeque::new(),
            true_roll: VecDeque::new(),
            error: VecDeque::new(),
        }
    }
}

impl Plots {
    pub(super) fn push(series: &mut VecDeque<PlotPoint>, t_s: f64, value: f64, window_s: f64) {
        if series.back().is_some_and(|b| b[0] > t_s) {
            series.clear(); // seeked back
        }
        series.push_back([t_s, value]);
        while series.front().is_some_and(|f| f[0] < t_s - window_s) {
            series.pop_front();
        }
    }

    /// Headings unwrapped to lie within 180° of `reference_deg` (so a plot across north
    /// is one line).
    #[must_use]
    pub fn near(value_deg: f64, reference_deg: f64) -> f64 {
        reference_deg + (value_deg - reference_deg + 540.0).rem_euclid(360.0) - 180.0
    }
}

/// The registration error readout.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RegistrationReadout {
    /// This frame's median over the landmarks in the true view, degrees.
    pub frame_typical_deg: f64,
    /// This frame's largest, degrees.
    pub frame_peak_deg: f64,
    /// Landmarks in the true view.
    pub in_view: usize,
    /// Median of the frame medians over the last 10 s, degrees.
    pub recent_typical_deg: f64,
    /// Largest over the last 10 s, degrees.
    pub recent_peak_deg: f64,
}
