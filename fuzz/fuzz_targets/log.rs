//! The session log reader: any bytes after the magic line, plain or as a (possibly
//! broken) gzip stream, must read to the end without a panic, every record decoding to
//! a sample or an error.
#![no_main]

use std::io::Cursor;

use libfuzzer_sys::fuzz_target;
use sightline_sensors::log::LogReader;

fuzz_target!(|data: &[u8]| {
    let mut bytes = b"#sightline-log 1\n".to_vec();
    bytes.extend_from_slice(data);
    let Ok(mut log) = LogReader::from_reader(Box::new(Cursor::new(bytes)), "fuzz") else {
        return;
    };
    let mut last = f64::NEG_INFINITY;
    while let Some(record) = log.next_record() {
        if let Ok(r) = record {
            assert!(r.t_s >= last, "times never decrease");
            last = r.t_s;
            let _ = r.sample();
        }
    }
    // The same bytes as a gzip stream (broken, mostly).
    let gz = flate2_like(data);
    let Ok(mut log) = LogReader::from_reader(Box::new(std::io::BufReader::new(gz)), "fuzz.gz") else {
        return;
    };
    while log.next_record().is_some() {}
});

/// The input behind a real gzip decoder, so the reader meets decoder errors too.
fn flate2_like(data: &[u8]) -> impl std::io::Read + Send + use<> {
    sightline_sensors::log::gzip_decoder(Cursor::new(data.to_vec()))
}
