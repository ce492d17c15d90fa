//! Serial devices: one named reader thread per device, lines timestamped at reception on
//! the session's clock, automatic reconnection when a device is unplugged and comes back,
//! and a status per device (rate, age of the last line, bad lines, last error).
//!
//! A reader never panics on device input: bytes that are not a line of the device's
//! protocol are counted and reported, and the thread goes on. Lines go to the consumer
//! through a bounded channel; when the consumer falls behind, lines are dropped and
//! counted rather than queued without bound.

use std::io::Read;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use super::codec::PayloadError;
use super::{nmea, tcm2};

/// What is on the other end of a port.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DeviceKind {
    /// A GPS receiver speaking NMEA 0183 (4800, 9600 or 38400 baud).
    Gps,
    /// A TCM2 compass/tilt sensor (9600 8N1).
    Compass,
    /// A gyro/IMU microcontroller sending session-log payload lines
    /// (`gyro gx gy gz`, `accel ...`, `mag ...`), up to 921600 baud.
    Imu,
    /// A flight controller speaking MAVLink (`serial:PATH[:BAUD]`, `udpin:HOST:PORT`,
    /// `udpout:HOST:PORT`, `tcpout:HOST:PORT`).
    Mavlink,
}

impl DeviceKind {
    /// The device's usual baud rate.
    #[must_use]
    pub fn default_baud(self) -> u32 {
        match self {
            Self::Gps => 4800,
            Self::Compass => 9600,
            Self::Imu => 115_200,
            Self::Mavlink => 921_600,
        }
    }

    /// A short name for threads and messages.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Gps => "gps",
            Self::Compass => "compass",
            Self::Imu => "imu",
            Self::Mavlink => "mavlink",
        }
    }
}

/// One port to read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeviceConfig {
    /// What it is.
    pub kind: DeviceKind,
    /// The port's path, e.g. `/dev/ttyUSB0`.
    pub port: String,
    /// Baud rate (8 data bits, no parity, 1 stop bit).
    pub baud: u32,
}

/// Why a device's address is not one.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DeviceSpecError {
    /// No port before the `@`.
    #[error("{kind} device {spec:?}: no port (PORT or PORT@BAUD)")]
    NoPort {
        /// The device.
        kind: &'static str,
        /// What was given.
        spec: String,
    },
    /// A gpsd address for a device that is not a GPS.
    #[error("{kind} device {spec:?}: only the GPS may be read through gpsd")]
    GpsdNotGps {
        /// The device.
        kind: &'static str,
        /// What was given.
        spec: String,
    },
    /// A MAVLink address that is not one.
    #[error(
        "mavlink address {spec:?}: expected serial:PATH[:BAUD], udpin:HOST:PORT, udpout:HOST:PORT or tcpout:HOST:PORT"
    )]
    Mavlink {
        /// What was given.
        spec: String,
    },
    /// A baud rate that is not one.
    #[error("{kind} device {spec:?}: {baud:?} is not a serial baud rate (1 to 4000000)")]
    Baud {
        /// The device.
        kind: &'static str,
        /// What was given.
        spec: String,
        /// The rate as given.
        baud: String,
    },
}

impl DeviceConfig {
    /// A device of `kind` at `PORT` or `PORT@BAUD` (without a rate: the device's usual),
    /// or for the GPS `gpsd://HOST[:PORT]` (gpsd's NMEA, 127.0.0.1:2947 by default).
    pub fn parse(kind: DeviceKind, spec: &str) -> Result<Self, DeviceSpecError> {
        if kind == DeviceKind::Mavlink {
            return Self::parse_mavlink(spec);
        }
        if let Some(addr) = spec.strip_prefix("gpsd://") {
            if kind != DeviceKind::Gps {
                return Err(DeviceSpecError::GpsdNotGps {
                    kind: kind.name(),
                    spec: spec.to_owned(),
                });
            }
            let addr = if addr.is_empty() { "127.0.0.1".to_owned() } else { addr.to_owned() };
            let addr = if addr.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) {
                addr
            } else {
                format!("{addr}:2947")
            };
            return Ok(Self { kind, port: format!("gpsd://{addr}"), baud: kind.default_baud() });
        }
        let (port, baud) = match spec.rsplit_once('@') {
            Some((port, baud)) => {
                let bad = || DeviceSpecError::Baud {
                    kind: kind.name(),
                    spec: spec.to_owned(),
                    baud: baud.to_owned(),
                };
                let rate = baud.parse::<u32>().map_err(|_| bad())?;
                if rate == 0 || rate > 4_000_000 {
                    return Err(bad());
                }
                (port, rate)
            }
            None => (spec, kind.default_baud()),
        };
        if port.is_empty() {
            return Err(DeviceSpecError::NoPort { kind: kind.name(), spec: spec.to_owned() });
        }
        Ok(Self { kind, port: port.to_owned(), baud })
    }
}

/// The session's monotonic clock: seconds since it started.
#[derive(Clone, Copy, Debug)]
pub struct SessionClock {
    start: Instant,
}

impl SessionClock {
    /// A clock starting now.
    #[must_use]
    pub fn start() -> Self {
        Self { start: Instant::now() }
    }

    /// Seconds since the start.
    #[must_use]
    pub fn now_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}

/// A line as received.
#[derive(Clone, Debug, PartialEq)]
pub struct RawLine {
    /// Reception time (when its last byte arrived), seconds on the session clock.
    pub t_s: f64,
    /// Which device.
    pub kind: DeviceKind,
    /// The log stream it belongs to (`nmea`, `tcm2`, `gyro`, `accel`, `mag`).
    pub stream: &'static str,
    /// The payload as the log stores it (for IMU lines, without the stream word).
    pub payload: String,
}

/// What a device is doing, for the panel and the recorder's report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DeviceStatus {
    /// The port is open.
    pub connected: bool,
    /// Good lines received.
    pub lines: u64,
    /// Lines that were not the device's protocol (bad checksum, garbage, wrong format).
    pub bad_lines: u64,
    /// Lines dropped because the consumer fell behind.
    pub dropped: u64,
    /// Times the port was reopened after a failure.
    pub reconnects: u64,
    /// Session time of the last good line.
    pub last_line_s: Option<f64>,
    /// Good lines per second over the last second or so.
    pub rate_hz: f64,
    /// The last error (opening, reading, or a bad line).
    pub last_error: Option<DeviceError>,
    /// Gyro lines whose device time (`gyro gx gy gz dev_t_s`) stalled or went back
    /// (kept: the tracker maps device times afresh from such a line).
    pub device_time_faults: u64,
}

/// An error a device reader met.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceError {
    /// Session time, s.
    pub t_s: f64,
    /// What happened, naming the port or the line's fault.
    pub message: String,
}

impl DeviceStatus {
    /// Seconds since the last good line, at session time `now_s`.
    #[must_use]
    pub fn age_s(&self, now_s: f64) -> Option<f64> {
        self.last_line_s.map(|t| now_s - t)
    }

    /// One line for `device` at session time `now_s`, as the recorder prints it.
    #[must_use]
    pub fn line(&self, device: &DeviceConfig, now_s: f64) -> String {
        let age = self.age_s(now_s).map_or_else(|| "never".to_owned(), |a| format!("{a:.2} s ago"));
        let error = self
            .last_error
            .as_ref()
            .map_or_else(String::new, |e| format!(", last error at {:.1} s: {}", e.t_s, e.message));
        let faults = match self.device_time_faults {
            0 => String::new(),
            n => format!(", {n} device-time faults"),
        };
        format!(
            "{:>7} {}: {}, {:.1} lines/s, {} lines, last {age}, {} bad, {} dropped, {} reconnects{faults}{error}",
            device.kind.name(),
            device.port,
            if self.connected { "connected" } else { "DISCONNECTED" },
            self.rate_hz,
            self.lines,
            self.bad_lines,
            self.dropped,
            self.reconnects
        )
    }
}

/// Longest line accepted; longer input is garbage (NMEA allows 82 characters).
pub const MAX_LINE: usize = 1024;

/// Why a received line is not a line of its device's protocol.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LineError {
    /// Longer than [`MAX_LINE`].
    #[error("line longer than {MAX_LINE} bytes")]
    TooLong,
    /// An IMU line whose first word is not a stream the IMU sends.
    #[error("unknown IMU line {0:?}")]
    UnknownImuLine(String),
    /// The payload does not decode.
    #[error("{stream}: {reason}")]
    Payload {
        /// The stream it would be.
        stream: &'static str,
        /// What is wrong.
        reason: PayloadError,
    },
}

/// Classify one received line: its stream and payload, or why it is not the device's.
pub fn classify(kind: DeviceKind, line: &str) -> Result<(&'static str, String), LineError> {
    let bad = |stream, reason| LineError::Payload { stream, reason };
    match kind {
        DeviceKind::Gps => {
            nmea::parse(line).map(|_| ("nmea", line.to_owned())).map_err(|e| bad("nmea", e.into()))
        }
        // TCM2 words or NMEA (HDM, HDG, HDT, `$PTNTHPR`), told apart by their look, line
        // by line: a compass that changes protocol mid-run loses nothing.
        DeviceKind::Compass if tcm2::looks_like(line) => tcm2::parse(line, 0.0)
            .map(|_| ("tcm2", line.to_owned()))
            .map_err(|e| bad("tcm2", e.into())),
        DeviceKind::Compass => {
            nmea::parse(line).map(|_| ("nmea", line.to_owned())).map_err(|e| bad("nmea", e.into()))
        }
        // MAVLink is binary (`sensors::mavlink_link`); as a text line it is nothing.
        DeviceKind::Mavlink => Err(LineError::UnknownImuLine(line.chars().take(16).collect())),
        DeviceKind::Imu => {
            let (word, rest) = line.split_once(' ').unwrap_or((line, ""));
            let stream = match word {
                "gyro" => "gyro",
                "accel" => "accel",
                "mag" => "mag",
                other => return Err(LineError::UnknownImuLine(other.to_owned())),
            };
            if stream == "gyro" {
                super::codec::parse_gyro(rest).map_err(|e| bad(stream, e))?;
            } else {
                super::codec::parse_vec3(rest).map_err(|e| bad(stream, e))?;
            }
            let numbers: Vec<&str> = rest.split_ascii_whitespace().collect();
            Ok((stream, numbers.join(" ")))
        }
    }
}

pub(super) fn update(status: &Mutex<DeviceStatus>, f: impl FnOnce(&mut DeviceStatus)) {
    if let Ok(mut s) = status.lock() {
        f(&mut s);
    }
}

/// Good lines counted over about a second, for the status's rate.
pub(super) struct RateWindow {
    pub(super) start_s: f64,
    pub(super) lines: u64,
}

impl RateWindow {
    /// Publish the rate once a second has passed, and start a new window.
    pub(super) fn tick(&mut self, now_s: f64, status: &Mutex<DeviceStatus>) {
        let span = now_s - self.start_s;
        if span >= 1.0 {
            update(status, |s| s.rate_hz = self.lines as f64 / span);
            (self.start_s, self.lines) = (now_s, 0);
        }
    }
}

/// The reader thread: (re)open, read, split lines, classify, send.
pub(super) fn run(
    config: &DeviceConfig,
    clock: SessionClock,
    tx: &SyncSender<RawLine>,
    status: &Mutex<DeviceStatus>,
    stop: &AtomicBool,
) {
    let mut opened_before = false;
    let mut rate = RateWindow { start_s: clock.now_s(), lines: 0 };
    let gpsd = config.gpsd_address().is_some();
    // The last gyro line's device time, where lines carry one.
    let mut last_device_s = f64::NEG_INFINITY;
    let mut backoff = Backoff::new();
    while !stop.load(Ordering::Relaxed) {
        let mut port = match open(config) {
            Ok(p) => p,
            Err(e) => {
                let msg = format!("{}: cannot open: {e}", config.port);
                update(status, |s| {
                    s.connected = false;
                    s.last_error = Some(DeviceError { t_s: clock.now_s(), message: msg });
                });
                Backoff::retry_open(stop);
                continue;
            }
        };
        update(status, |s| {
            s.connected = true;
            if opened_before {
                s.reconnects += 1;
            }
        });
        opened_before = true;
        let mut line: Vec<u8> = Vec::with_capacity(256);
        let mut buf = [0u8; 4096];
        let mut overlong = false;
        'read: while !stop.load(Ordering::Relaxed) {
            let n = match read_outcome(port.read(&mut buf), &config.port, true) {
                ReadOutcome::Bytes(n) => {
                    backoff.heard();
                    n
                }
                ReadOutcome::Nothing => {
                    rate.tick(clock.now_s(), status);
                    continue;
                }
                ReadOutcome::Gone(message) => {
                    // Unplugged (EIO), the end of input, or worse: close and reopen.
                    update(status, |s| {
                        s.last_error = Some(DeviceError { t_s: clock.now_s(), message });
                    });
                    break 'read;
                }
            };
            let t_s = clock.now_s();
            for &b in &buf[..n] {
                if b != b'\n' {
                    if line.len() < MAX_LINE {
                        line.push(b);
                    } else {
                        overlong = true;
                    }
                    continue;
                }
                let text = String::from_utf8_lossy(&line);
                let text = text.trim_end_matches('\r').trim();
                let result = if overlong {
                    Err(LineError::TooLong)
                } else if text.is_empty() || (gpsd && text.starts_with('{')) {
                    // gpsd's own JSON reports (VERSION, DEVICES, WATCH) are not the GPS's.
                    line.clear();
                    continue;
                } else {
                    classify(config.kind, text)
                };
                line.clear();
                overlong = false;
                match result {
                    Ok((stream, payload)) => {
                        if stream == "gyro"
                            && let Ok((_, Some(device_s))) = super::codec::parse_gyro(&payload)
                        {
                            if device_s <= last_device_s {
                                update(status, |s| {
                                    s.device_time_faults += 1;
                                    s.last_error = Some(DeviceError {
                                        t_s,
                                        message: format!(
                                            "device time {device_s} after {last_device_s}: stalled or went back"
                                        ),
                                    });
                                });
                            }
                            last_device_s = device_s;
                        }
                        let sent = tx.try_send(RawLine { t_s, kind: config.kind, stream, payload });
                        match sent {
                            Ok(()) => {
                                rate.lines += 1;
                                update(status, |s| {
                                    s.lines += 1;
                                    s.last_line_s = Some(t_s);
                                });
                            }
                            Err(TrySendError::Full(_)) => update(status, |s| s.dropped += 1),
                            Err(TrySendError::Disconnected(_)) => return,
                        }
                    }
                    Err(reason) => update(status, |s| {
                        s.bad_lines += 1;
                        s.last_error = Some(DeviceError { t_s, message: reason.to_string() });
                    }),
                }
            }
            rate.tick(t_s, status);
        }
        update(status, |s| {
            s.connected = false;
            s.rate_hz = 0.0;
        });
        drop(port);
        backoff.wait(stop);
    }
}

impl DeviceConfig {
    /// A MAVLink address as MAVLink tools write them; the port keeps the whole address.
    fn parse_mavlink(spec: &str) -> Result<Self, DeviceSpecError> {
        let bad = || DeviceSpecError::Mavlink { spec: spec.to_owned() };
        let (address, keys) = spec.split_once('?').unwrap_or((spec, ""));
        if !keys.is_empty() && raw_imu_scale(keys).is_none() {
            return Err(bad());
        }
        let (scheme, rest) = address.split_once(':').ok_or_else(bad)?;
        let host_port = |r: &str| {
            r.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok())
        };
        let baud = match scheme {
            "serial" => match rest.rsplit_once(':') {
                Some((path, baud)) if !path.is_empty() => baud
                    .parse::<u32>()
                    .ok()
                    .filter(|b| (1..=4_000_000).contains(b))
                    .ok_or_else(bad)?,
                _ if !rest.is_empty() => DeviceKind::Mavlink.default_baud(),
                _ => return Err(bad()),
            },
            "udpin" | "udpout" | "tcpout" if host_port(rest) => DeviceKind::Mavlink.default_baud(),
            _ => return Err(bad()),
        };
        Ok(Self { kind: DeviceKind::Mavlink, port: spec.to_owned(), baud })
    }

    /// A MAVLink device's link address (without its `?` keys) and its RAW_IMU scale
    /// factors, where given (`?raw_imu=G,A,M`: rad/s, m/s² and µT per count of the
    /// board's gyro, accelerometer and magnetometer).
    #[must_use]
    pub fn mavlink_address(&self) -> (&str, Option<[f64; 3]>) {
        let (address, keys) = self.port.split_once('?').unwrap_or((&self.port, ""));
        (address, raw_imu_scale(keys))
    }

    /// The gpsd server's `HOST:PORT`, where the device is read through gpsd.
    #[must_use]
    pub fn gpsd_address(&self) -> Option<&str> {
        self.port.strip_prefix("gpsd://")
    }
}

/// `raw_imu=G,A,M`: three positive scale factors.
fn raw_imu_scale(keys: &str) -> Option<[f64; 3]> {
    let values = keys.strip_prefix("raw_imu=")?;
    let v: Vec<f64> =
        values.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().ok()?;
    let v: [f64; 3] = v.try_into().ok()?;
    v.iter().all(|x| x.is_finite() && *x > 0.0).then_some(v)
}

/// The device's bytes: its serial port at its rate, or a gpsd server asked for the NMEA
/// of its devices (`?WATCH={"enable":true,"nmea":true}`). Reads time out after 50 ms.
fn open(config: &DeviceConfig) -> std::io::Result<Box<dyn Read + Send>> {
    let Some(addr) = config.gpsd_address() else {
        let port = serialport::new(config.port.as_str(), config.baud)
            .timeout(Duration::from_millis(50))
            .open()?;
        return Ok(Box::new(port));
    };
    let mut last = std::io::Error::new(std::io::ErrorKind::NotFound, "no address");
    for a in std::net::ToSocketAddrs::to_socket_addrs(addr)? {
        match std::net::TcpStream::connect_timeout(&a, Duration::from_secs(1)) {
            Ok(mut stream) => {
                stream.set_read_timeout(Some(Duration::from_millis(50)))?;
                std::io::Write::write_all(
                    &mut stream,
                    b"?WATCH={\"enable\":true,\"nmea\":true}\n",
                )?;
                return Ok(Box::new(stream));
            }
            Err(e) => last = e,
        }
    }
    Err(last)
}

/// How long a reader waits before it opens its device again: [`Backoff::MIN`] after a
/// try that could not open it (a device not plugged in, a server not up yet: cheap to
/// try again, and soon is when it appears), doubled after each connection that closed
/// having brought nothing, up to [`Backoff::MAX`] (a gpsd or MAVLink peer that accepts
/// and closes at once is not redialled ten times a second for ever); back to the least
/// once a connection brought bytes.
pub(super) struct Backoff {
    next: Duration,
}

impl Backoff {
    /// The first wait, and the wait after a connection that brought bytes.
    pub(super) const MIN: Duration = Duration::from_millis(200);
    /// The longest.
    pub(super) const MAX: Duration = Duration::from_secs(2);

    pub(super) fn new() -> Self {
        Self { next: Self::MIN }
    }

    /// The connection that just ended brought bytes.
    pub(super) fn heard(&mut self) {
        self.next = Self::MIN;
    }

    /// After a connection that closed: wait, and wait longer next time, until one
    /// brings bytes.
    pub(super) fn wait(&mut self, stop: &AtomicBool) {
        sleep_unless_stopped(self.next, stop);
        self.next = (self.next * 2).min(Self::MAX);
    }

    /// After a try that could not open the device: the least wait.
    pub(super) fn retry_open(stop: &AtomicBool) {
        sleep_unless_stopped(Self::MIN, stop);
    }
}

/// Sleep for `d` in slices, so that a stop is seen within 50 ms.
fn sleep_unless_stopped(d: Duration, stop: &AtomicBool) {
    let until = Instant::now() + d;
    while !stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        if now >= until {
            break;
        }
        std::thread::sleep((until - now).min(Duration::from_millis(50)));
    }
}

/// What one read of a device gave.
pub(super) enum ReadOutcome {
    /// This many bytes.
    Bytes(usize),
    /// Nothing yet: the read timed out or was interrupted.
    Nothing,
    /// The link is gone (unplugged, closed, the end of its input), and why.
    Gone(String),
}

/// A read's result as the reader loops take it; `zero_is_end`: no bytes is the end of
/// input (a serial port or a stream, not a datagram socket).
pub(super) fn read_outcome(
    read: std::io::Result<usize>,
    port: &str,
    zero_is_end: bool,
) -> ReadOutcome {
    use std::io::ErrorKind::{Interrupted, TimedOut, WouldBlock};
    match read {
        Ok(0) if zero_is_end => ReadOutcome::Gone(format!("{port}: end of input")),
        Ok(n) => ReadOutcome::Bytes(n),
        Err(e) if matches!(e.kind(), TimedOut | WouldBlock | Interrupted) => ReadOutcome::Nothing,
        Err(e) => ReadOutcome::Gone(format!("{port}: {e}")),
    }
}

/// A bounded channel for device lines: `capacity` lines of backlog at most.
#[must_use]
pub fn channel(capacity: usize) -> (SyncSender<RawLine>, Receiver<RawLine>) {
    std::sync::mpsc::sync_channel(capacity)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reader_waits_longer_after_each_try_that_heard_nothing_and_least_after_one_that_did() {
        let stop = AtomicBool::new(false);
        let mut b = Backoff::new();
        let t0 = Instant::now();
        b.wait(&stop);
        assert!(t0.elapsed() >= Backoff::MIN);
        // Stopped: no wait, but each connection still counts.
        stop.store(true, Ordering::Relaxed);
        let waits: Vec<Duration> = (0..5)
            .map(|_| {
                let w = b.next;
                b.wait(&stop);
                w
            })
            .collect();
        assert_eq!(
            waits.iter().map(Duration::as_millis).collect::<Vec<_>>(),
            [400, 800, 1600, 2000, 2000]
        );
        b.heard();
        assert_eq!(b.next, Backoff::MIN);
    }

    #[test]
    fn device_addresses() {
        let d = DeviceConfig::parse(DeviceKind::Imu, "/dev/ttyACM0@921600").expect("parses");
        assert_eq!((d.port.as_str(), d.baud, d.gpsd_address()), ("/dev/ttyACM0", 921_600, None));
        let g = |s| DeviceConfig::parse(DeviceKind::Gps, s).expect("parses");
        assert_eq!(g("gpsd://").gpsd_address(), Some("127.0.0.1:2947"));
        assert_eq!(g("gpsd://10.1.2.3").gpsd_address(), Some("10.1.2.3:2947"));
        assert_eq!(g("gpsd://localhost:29470").gpsd_address(), Some("localhost:29470"));
        assert!(matches!(
            DeviceConfig::parse(DeviceKind::Compass, "gpsd://"),
            Err(DeviceSpecError::GpsdNotGps { .. })
        ));
        assert!(matches!(
            DeviceConfig::parse(DeviceKind::Gps, "/dev/x@fast"),
            Err(DeviceSpecError::Baud { .. })
        ));
        // MAVLink addresses as MAVLink tools write them.
        let m = |s| DeviceConfig::parse(DeviceKind::Mavlink, s);
        assert_eq!(m("serial:/dev/ttyACM0:921600").expect("serial").baud, 921_600);
        assert_eq!(m("serial:/dev/ttyACM0").expect("serial").baud, 921_600);
        assert_eq!(m("serial:/dev/ttyUSB0:57600").expect("serial").baud, 57_600);
        for ok in ["udpin:0.0.0.0:14550", "udpout:10.0.0.2:14550", "tcpout:127.0.0.1:5760"] {
            assert_eq!(m(ok).expect(ok).port, ok);
        }
        let raw = m("serial:/dev/ttyACM0:921600?raw_imu=0.001,0.00980665,0.1").expect("keys");
        let want = ("serial:/dev/ttyACM0:921600", Some([0.001, 0.009_806_65, 0.1]));
        assert_eq!(raw.mavlink_address(), want);
        assert_eq!(m("udpin:0.0.0.0:14550").expect("plain").mavlink_address().1, None);
        for bad in [
            "udpin:14550",
            "tcpin:0.0.0.0:5760",
            "/dev/ttyACM0",
            "serial:",
            "udpout:host:port",
            "udpin:0.0.0.0:14550?raw_imu=1,2",
            "udpin:0.0.0.0:14550?raw_imu=1,-2,3",
            "udpin:0.0.0.0:1?x=1",
        ] {
            assert!(matches!(m(bad), Err(DeviceSpecError::Mavlink { .. })), "{bad}");
        }
    }
}
