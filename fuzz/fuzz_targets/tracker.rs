//! The tracker on any input a log can hold: whatever records decode are fed, in order, to
//! each engine with a profile that models the compass's tilt (leak, lag, tilt terms);
//! nothing panics and every estimate — orientation, its prediction, the position — is
//! finite.
#![no_main]

use std::io::Cursor;

use libfuzzer_sys::fuzz_target;
use sightline_tracker::{DeclinationSource, FilterKind, Mode, Tracker, TrackerConfig};
use sightline_core::profile::Profile;
use sightline_sensors::log::LogReader;

fuzz_target!(|data: &[u8]| {
    let mut bytes = b"#sightline-log 1\n".to_vec();
    bytes.extend_from_slice(data);
    let Ok(mut log) = LogReader::from_reader(Box::new(Cursor::new(bytes)), "fuzz") else {
        return;
    };
    let mut samples = Vec::new();
    while let Some(record) = log.next_record() {
        if let Ok(r) = record
            && let Ok(s) = r.sample()
        {
            samples.push((r.t_s, s));
        }
    }
    let mut profile = Profile::uncalibrated();
    profile.compass.tilt_coupling = 1.4;
    profile.compass.tilt_lag_ms = 150.0;
    profile.compass_map.correction_deg = (0..72).map(|k| 5.0 * (f64::from(k) * 0.09).sin()).collect();
    profile.compass_map.tilt_terms = Some([0.05, -0.02, 0.01, -0.08]);
    for filter in [FilterKind::Paper, FilterKind::Robust, FilterKind::Vqf] {
        let config = TrackerConfig {
            filter,
            profile: profile.clone(),
            declination: DeclinationSource::Fixed(0.2),
            ..TrackerConfig::default()
        };
        let mut tracker = Tracker::new(config);
        for (t, s) in &samples {
            tracker.push(*t, s);
            for mode in [Mode::Raw, Mode::Calibrated, Mode::Stabilized] {
                let e = tracker.estimate_in(mode);
                let q = e.ned_from_sensor;
                assert!(q.is_finite(), "{filter:?} {mode:?}: {q:?}");
                if e.t_s.is_finite() {
                    assert!(e.predict(e.t_s + 0.033).is_finite());
                }
                if let Some(p) = e.position {
                    assert!(p.lat_rad.is_finite() && p.lon_rad.is_finite(), "{p:?}");
                }
            }
        }
    }
});
