//! The recorder: serial devices to a session log (`sightline record`).
//!
//! Lines from the device threads arrive slightly out of order (each thread stamps its
//! own line at reception); the device source holds them for
//! [`super::source::REORDER_S`] and hands them out in time order, so the log's times
//! never decrease.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::log::{LogError, LogWriter};
use super::serial::{DeviceConfig, DeviceStatus};
use super::source::{DeviceSource, LineWait};

/// A flag set when standard input closes (Ctrl-D, or the parent process going away):
/// what ends a recording given no duration.
pub fn stop_when_stdin_closes() -> std::io::Result<std::sync::Arc<AtomicBool>> {
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let flag = std::sync::Arc::clone(&stop);
    std::thread::Builder::new().name("sightline-stdin".into()).spawn(move || {
        let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut Vec::new());
        flag.store(true, Ordering::Relaxed);
    })?;
    Ok(stop)
}

/// What a recording did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordSummary {
    /// Records written.
    pub records: u64,
    /// Seconds recorded.
    pub duration_s: f64,
    /// Each device's final status.
    pub devices: Vec<(DeviceConfig, DeviceStatus)>,
}

impl std::fmt::Display for RecordSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} records in {:.1} s", self.records, self.duration_s)
    }
}

/// Record `devices` into `out` until `duration_s` has passed (if given) or `stop` is set.
/// `report` is called about once a second with the devices' status and the session time.
pub fn record(
    devices: &[DeviceConfig],
    out: &Path,
    duration_s: Option<f64>,
    stop: &AtomicBool,
    mut report: impl FnMut(&[(DeviceConfig, DeviceStatus)], f64),
) -> Result<RecordSummary, LogError> {
    let ports: Vec<String> =
        devices.iter().map(|d| format!("{} {} @ {} baud", d.kind.name(), d.port, d.baud)).collect();
    let started = time::OffsetDateTime::now_utc();
    let date = format!(
        "{:04}-{:02}-{:02}T{:02}:{:02}:{:02}Z",
        started.year(),
        u8::from(started.month()),
        started.day(),
        started.hour(),
        started.minute(),
        started.second()
    );
    let mut writer = LogWriter::create(
        out,
        &[("source", "sightline record"), ("date", &date), ("devices", &ports.join(", "))],
    )?;
    let mut source = DeviceSource::start(devices)
        .map_err(|e| LogError::Io { path: out.display().to_string(), source: e })?;
    let mut records = 0u64;
    let mut next_report = 1.0;
    loop {
        let now = source.now_s();
        if stop.load(Ordering::Relaxed) || duration_s.is_some_and(|d| now >= d) {
            break;
        }
        match source.next_line(Instant::now() + Duration::from_millis(10)) {
            LineWait::Line(line) => {
                writer.write(line.t_s, line.stream, &line.payload)?;
                records += 1;
            }
            LineWait::Idle => {}
            LineWait::Ended => break,
        }
        writer.flush_if_due()?;
        if now >= next_report {
            report(&source.status(), now);
            next_report += 1.0;
        }
    }
    let devices_status = source.status();
    let duration_s = source.now_s();
    for line in source.finish() {
        writer.write(line.t_s, line.stream, &line.payload)?;
        records += 1;
    }
    writer.finish()?;
    Ok(RecordSummary { records, duration_s, devices: devices_status })
}
