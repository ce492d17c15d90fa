//! MAVLink framing: any bytes as a `.tlog` must give frames or errors, never panic; every
//! frame found decodes or is refused, and its hex form reads back to the same bytes; the
//! bytes as one frame decode or are refused.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sightline_sensors::mavlink;

fuzz_target!(|data: &[u8]| {
    for frame in mavlink::tlog_frames(data) {
        let Ok((_, frame)) = frame else { break };
        assert_eq!(mavlink::frame_len(frame), Some(frame.len()));
        let _ = mavlink::decode(frame);
        let hex = mavlink::to_hex(frame);
        assert_eq!(mavlink::from_hex(&hex).expect("hex reads back"), frame);
    }
    let _ = mavlink::decode(data);
    let _ = mavlink::tlog_as_log(data, "fuzz");
});
