//! The TCM2 word: any bytes must parse or be refused, never panic; what parses must
//! format back into a word that parses to the same reading (to the format's precision).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sightline_sensors::tcm2;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(reading) = tcm2::parse(&text, 0.0) {
        let word = tcm2::format(&reading);
        let again = tcm2::parse(&word, 0.0).expect("a formatted word parses");
        assert_eq!(reading.usable, again.usable, "{text:?} -> {word:?}");
        assert_eq!(reading.error_code, again.error_code);
    }
});
