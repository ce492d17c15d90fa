//! `sightline devices`: the serial ports and what each speaks — NMEA, TCM2 words, MAVLink,
//! IMU lines — found by listening at the usual baud rates for at most two seconds each.

use std::io::Read as _;
use std::time::{Duration, Instant};

use super::serial::{DeviceKind, classify};
use super::{nmea, tcm2};

/// The rates tried, in order: NMEA's 4800 first, a TCM2's 9600, then the faster ones.
pub const BAUDS: [u32; 9] =
    [4800, 9600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800, 921_600];

/// Lines (or MAVLink frames) of one protocol that settle what a port speaks.
const ENOUGH: usize = 3;

/// What a port was heard to speak.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Protocol {
    /// NMEA 0183 sentences (a GPS, or an NMEA compass).
    Nmea,
    /// TCM2 words.
    Tcm2,
    /// MAVLink 1 or 2 frames (a flight controller).
    Mavlink,
    /// IMU lines (`gyro gx gy gz`, `accel …`, `mag …`).
    ImuLines,
    /// Bytes, but none of these.
    Unknown,
    /// Nothing at all.
    Silent,
}

/// One port: what it is and what it speaks.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PortReport {
    /// The port's path.
    pub port: String,
    /// USB vendor and product ids (`0403:6001`) and names, where the system knows them.
    pub usb: Option<String>,
    /// What it speaks.
    pub speaks: Protocol,
    /// The rate it was heard at, where it speaks something known.
    pub baud: Option<u32>,
    /// An example of what it sent (a line, or a frame's header in hex).
    pub sample: Option<String>,
    /// Why it could not be listened to, where it could not.
    pub error: Option<String>,
}

impl std::fmt::Display for PortReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.port)?;
        if let Some(usb) = &self.usb {
            write!(f, " (USB {usb})")?;
        }
        let speaks = serde_json::to_value(self.speaks).ok();
        let speaks = speaks.as_ref().and_then(|v| v.as_str()).unwrap_or("?");
        if let Some(e) = &self.error {
            return write!(f, ": {e}");
        }
        write!(f, ": {speaks}")?;
        if let Some(b) = self.baud {
            write!(f, " at {b} baud")?;
        }
        if let Some(sample) = &self.sample {
            write!(f, ", e.g. {sample}")?;
        }
        Ok(())
    }
}

/// The serial ports the system lists, with their USB ids where known.
#[must_use]
pub fn ports() -> Vec<(String, Option<String>)> {
    let Ok(ports) = serialport::available_ports() else {
        return Vec::new();
    };
    ports
        .into_iter()
        .map(|p| {
            let usb = match p.port_type {
                serialport::SerialPortType::UsbPort(u) => {
                    let names: Vec<String> =
                        [u.manufacturer, u.product].into_iter().flatten().collect();
                    Some(
                        format!("{:04x}:{:04x} {}", u.vid, u.pid, names.join(" "))
                            .trim()
                            .to_owned(),
                    )
                }
                _ => None,
            };
            (p.port_name, usb)
        })
        .collect()
}

/// Listen to `port` at each of `bauds` for at most `per_baud`, until one protocol is
/// heard [`ENOUGH`] times.
#[must_use]
pub fn sniff(port: &str, usb: Option<String>, bauds: &[u32], per_baud: Duration) -> PortReport {
    let mut report = PortReport {
        port: port.to_owned(),
        usb,
        speaks: Protocol::Silent,
        baud: None,
        sample: None,
        error: None,
    };
    for &baud in bauds {
        let opened = serialport::new(port, baud).timeout(Duration::from_millis(50)).open();
        let mut device = match opened {
            Ok(d) => d,
            Err(e) => {
                report.error = Some(format!("cannot open: {e}"));
                return report;
            }
        };
        let (mut bytes, mut buf) = (Vec::new(), [0u8; 512]);
        let until = Instant::now() + per_baud;
        while Instant::now() < until && bytes.len() < 64 * 1024 {
            match device.read(&mut buf) {
                Ok(n) => bytes.extend_from_slice(&buf[..n]),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => {
                    report.error = Some(format!("reading: {e}"));
                    return report;
                }
            }
            if let Some((speaks, sample)) = heard(&bytes) {
                (report.speaks, report.baud, report.sample) = (speaks, Some(baud), Some(sample));
                return report;
            }
        }
        if !bytes.is_empty() {
            report.speaks = Protocol::Unknown;
        }
    }
    report
}

/// What `bytes` show, once one protocol has been heard [`ENOUGH`] times: it and an example.
#[must_use]
pub fn heard(bytes: &[u8]) -> Option<(Protocol, String)> {
    if let Some(header) = mavlink_frames(bytes) {
        return Some((Protocol::Mavlink, header));
    }
    let text = String::from_utf8_lossy(bytes);
    let mut counts = [0usize; 3];
    let mut lines = text.split(['\n', '\r']).map(str::trim).filter(|l| !l.is_empty());
    // The last piece may be a line still arriving.
    let complete = text.ends_with(['\n', '\r']);
    let all: Vec<&str> = lines.by_ref().collect();
    let whole = if complete { &all[..] } else { &all[..all.len().saturating_sub(1)] };
    for line in whole {
        let (k, protocol) = if tcm2::looks_like(line) {
            (0, tcm2::parse(line, 0.0).is_ok().then_some(Protocol::Tcm2))
        } else if line.starts_with(['$', '!']) {
            (1, nmea::parse(line).is_ok().then_some(Protocol::Nmea))
        } else {
            (2, classify(DeviceKind::Imu, line).is_ok().then_some(Protocol::ImuLines))
        };
        if let Some(p) = protocol {
            counts[k] += 1;
            if counts[k] >= ENOUGH {
                return Some((p, (*line).to_owned()));
            }
        }
    }
    None
}

/// Two MAVLink frames back to back (a start byte where the first frame's length says the
/// next begins, twice over): the first one's header in hex.
fn mavlink_frames(bytes: &[u8]) -> Option<String> {
    let frame_len = |at: usize| -> Option<usize> {
        let len = usize::from(*bytes.get(at + 1)?);
        match bytes[at] {
            // v2: STX, len, incompat flags (bit 0: signed), compat, seq, sys, comp, msgid×3,
            // payload, CRC×2 (+13 signature).
            0xFD => Some(12 + len + if bytes.get(at + 2)? & 1 == 1 { 13 } else { 0 }),
            // v1: STX, len, seq, sys, comp, msgid, payload, CRC×2.
            0xFE => Some(8 + len),
            _ => None,
        }
    };
    (0..bytes.len()).find_map(|start| {
        let mut at = start;
        for _ in 0..ENOUGH {
            let next = at + frame_len(at)?;
            if bytes.get(next)? != &bytes[start] {
                return None;
            }
            at = next;
        }
        let end = (start + 10).min(bytes.len());
        Some(bytes[start..end].iter().map(|b| format!("{b:02x}")).collect::<Vec<_>>().join(" "))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_protocol_is_told_by_its_lines() {
        let gga = "GPGGA,120000.00,3402.7000,N,11841.6000,W,2,08,1.0,160.0,M,-35.0,M,,";
        let text = format!("{}\r\n", crate::framed(gga)).repeat(3);
        assert!(matches!(heard(text.as_bytes()), Some((Protocol::Nmea, _))), "{text}");
        // A half line at the end is not counted.
        assert_eq!(heard(&text.as_bytes()[..text.len() - 10]), None);
        let words = "$C121.3P0.2R-0.3T21.5*0E\r\n".repeat(3);
        assert!(matches!(heard(words.as_bytes()), Some((Protocol::Tcm2, _))));
        let imu = "gyro 0.1 0.2 0.3\naccel 0 0 -9.8\n".repeat(2);
        assert!(matches!(heard(imu.as_bytes()), Some((Protocol::ImuLines, _))));
        assert_eq!(heard(b"hello\nworld\nnoise\nmore\n"), None);
    }

    #[test]
    fn mavlink_frames_are_told_by_their_lengths() {
        // Heartbeats, MAVLink 2 (payload 9), with a byte of noise before them.
        let mut bytes = vec![0x42];
        for seq in 0..4u8 {
            bytes.extend([0xFD, 9, 0, 0, seq, 1, 1, 0, 0, 0]);
            bytes.extend([0u8; 9]);
            bytes.extend([0xAB, 0xCD]);
        }
        assert!(matches!(heard(&bytes), Some((Protocol::Mavlink, h)) if h.starts_with("fd 09")));
        // A start byte without frames after it is not MAVLink.
        assert_eq!(mavlink_frames(&[0xFD, 9, 0, 0, 0, 1, 1, 0, 0, 0, 1, 2, 3]), None);
    }
}
