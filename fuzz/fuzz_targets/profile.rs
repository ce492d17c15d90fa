//! Calibration profiles from anywhere: any text must load or be refused with an error
//! naming the file, never panic; whatever loads is valid, writes out as TOML that loads
//! back as the same profile, and gives finite headings for finite readings.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sightline_core::profile::Profile;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match Profile::from_toml(text, "fuzz.toml") {
        Err(e) => assert!(e.to_string().contains("fuzz.toml"), "{e}"),
        Ok(p) => {
            assert!(p.validate().is_ok());
            let back = Profile::from_toml(&p.to_toml(), "back.toml").expect("our own TOML loads");
            assert_eq!(back, p);
            for h in [0.0f64, 1.0, 3.0, 6.2] {
                let heading = p.heading(h, 0.2);
                assert!(heading.calibrated_rad.is_finite() && heading.raw_rad.is_finite());
                let t = p.compass_map.tilt_correction_rad(heading.raw_rad, 0.3, -0.2);
                assert!(t.is_finite());
            }
        }
    }
});
