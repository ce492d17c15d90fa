//! NMEA 0183: any bytes, as a line, must parse or be refused, never panic; what parses
//! must serialize to JSON and answer `fix` and `heading_deg`.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(sentence) = sightline_sensors::nmea::parse(&text) {
        let _ = sentence.to_json().to_string();
        if let Some(fix) = sentence.fix(0.0) {
            assert!(fix.position.lat_rad.abs() <= std::f64::consts::FRAC_PI_2);
        }
        let _ = sentence.heading_deg();
    }
});
