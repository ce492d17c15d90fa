//! A flight controller as a sensor head over MAVLink (`--mavlink ADDRESS`): the link
//! (`serial:PATH[:BAUD]`, `udpin:HOST:PORT` — listening, where autopilots send by
//! default —, `udpout:HOST:PORT`, `tcpout:HOST:PORT`), reconnected when it fails; frames
//! found in its bytes, checked and decoded (`sensors::mavlink`); the first IMU message
//! type heard also as `gyro` (with its device time), `accel` and `mag` lines and
//! GPS_RAW_INT as the GGA it amounts to, every frame as a `mavlink` line (hex, as
//! received), each stamped at reception. Once a second it sends a
//! HEARTBEAT (as a ground station) and, until the IMU is heard, asks for HIGHRES_IMU at
//! 200 Hz (MAV_CMD_SET_MESSAGE_INTERVAL) and the raw sensors stream at 200 Hz
//! (REQUEST_DATA_STREAM, for older firmware). Frames that do not check are counted as bad
//! lines, never fatal.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::time::{Duration, Instant};

use mavlink::dialects::common as mav;
use mavlink::{MavHeader, MavlinkVersion};

use super::Sample;
use super::mavlink::{MavMessage, decode, frame_len, position, raw_imu_samples, samples, to_hex};
use super::serial::{
    Backoff, DeviceConfig, DeviceError, DeviceStatus, RateWindow, RawLine, ReadOutcome,
    SessionClock, read_outcome, update,
};

/// HIGHRES_IMU's message id, and the interval asked for it (200 Hz), µs.
const HIGHRES_IMU_ID: f32 = 105.0;
const IMU_INTERVAL_US: f32 = 5_000.0;

/// Our system id as a ground station (MAVLink's convention: 255).
const GCS_SYSTEM: u8 = 255;

enum Link {
    Serial(Box<dyn serialport::SerialPort>),
    /// Listening; replies go to the last sender.
    UdpIn(UdpSocket, Option<SocketAddr>),
    UdpOut(UdpSocket),
    Tcp(TcpStream),
}

impl Link {
    fn open(address: &str, baud: u32) -> std::io::Result<Self> {
        let (scheme, rest) = address.split_once(':').unwrap_or((address, ""));
        let timeout = Duration::from_millis(50);
        Ok(match scheme {
            "serial" => {
                let path = rest
                    .rsplit_once(':')
                    .filter(|(_, b)| b.parse::<u32>().is_ok())
                    .map_or(rest, |(p, _)| p);
                Self::Serial(serialport::new(path, baud).timeout(timeout).open()?)
            }
            "udpin" => {
                let socket = UdpSocket::bind(rest)?;
                socket.set_read_timeout(Some(timeout))?;
                Self::UdpIn(socket, None)
            }
            "udpout" => {
                let socket = UdpSocket::bind("0.0.0.0:0")?;
                socket.connect(rest)?;
                socket.set_read_timeout(Some(timeout))?;
                Self::UdpOut(socket)
            }
            _ => {
                let addr =
                    std::net::ToSocketAddrs::to_socket_addrs(rest)?.next().ok_or_else(|| {
                        std::io::Error::new(std::io::ErrorKind::NotFound, "no address")
                    })?;
                let stream = TcpStream::connect_timeout(&addr, Duration::from_secs(1))?;
                stream.set_read_timeout(Some(timeout))?;
                Self::Tcp(stream)
            }
        })
    }

    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        match self {
            Self::Serial(p) => p.read(buf),
            Self::UdpIn(s, peer) => {
                let (n, from) = s.recv_from(buf)?;
                *peer = Some(from);
                Ok(n)
            }
            Self::UdpOut(s) => s.recv(buf),
            Self::Tcp(s) => match s.read(buf)? {
                0 => {
                    Err(std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "connection closed"))
                }
                n => Ok(n),
            },
        }
    }

    fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        match self {
            Self::Serial(p) => p.write_all(frame),
            Self::UdpIn(s, Some(peer)) => s.send_to(frame, *peer).map(|_| ()),
            // Nobody has spoken yet: nobody to answer.
            Self::UdpIn(_, None) => Ok(()),
            Self::UdpOut(s) => s.send(frame).map(|_| ()),
            Self::Tcp(s) => s.write_all(frame),
        }
    }
}

/// The frames we send: a heartbeat, and the stream requests to `target` (system,
/// component) while the IMU is not heard.
fn requests(sequence: u8, target: (u8, u8), imu_heard: bool) -> Vec<u8> {
    let header = MavHeader { system_id: u32::from(GCS_SYSTEM), component_id: 190, sequence };
    let mut out = Vec::new();
    let mut put = |m: &MavMessage| {
        let _ = mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, header, m);
    };
    put(&MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: mav::MavType::MAV_TYPE_GCS,
        autopilot: mav::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: mav::MavModeFlag::empty(),
        system_status: mav::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    }));
    if !imu_heard {
        put(&MavMessage::COMMAND_LONG(mav::COMMAND_LONG_DATA {
            param1: HIGHRES_IMU_ID,
            param2: IMU_INTERVAL_US,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: mav::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            target_system: target.0,
            target_component: target.1,
            confirmation: 0,
        }));
        // REQUEST_DATA_STREAM is deprecated, and still what older ArduPilot firmware
        // answers to.
        #[allow(deprecated)]
        let legacy = MavMessage::REQUEST_DATA_STREAM(mav::REQUEST_DATA_STREAM_DATA {
            req_message_rate: 200,
            target_system: target.0,
            target_component: target.1,
            req_stream_id: mav::MavDataStream::MAV_DATA_STREAM_RAW_SENSORS,
            start_stop: 1,
        });
        put(&legacy);
    }
    out
}

/// The reader thread: (re)open the link, find and decode frames, send lines, ask for
/// the streams.
pub(super) fn run(
    config: &DeviceConfig,
    clock: SessionClock,
    tx: &SyncSender<RawLine>,
    status: &Mutex<DeviceStatus>,
    stop: &AtomicBool,
) {
    let mut rate = RateWindow { start_s: clock.now_s(), lines: 0 };
    let (mut opened_before, mut sequence) = (false, 0u8);
    let mut imu: Option<std::mem::Discriminant<MavMessage>> = None;
    let mut target = (1u8, 1u8);
    let error = |message: String| {
        update(status, |s| s.last_error = Some(DeviceError { t_s: clock.now_s(), message }));
    };
    let mut backoff = Backoff::new();
    while !stop.load(Ordering::Relaxed) {
        let (address, raw_scale) = config.mavlink_address();
        let mut link = match Link::open(address, config.baud) {
            Ok(l) => l,
            Err(e) => {
                error(format!("{}: cannot open: {e}", config.port));
                update(status, |s| s.connected = false);
                Backoff::retry_open(stop);
                continue;
            }
        };
        update(status, |s| {
            s.connected = true;
            s.reconnects += u64::from(opened_before);
        });
        opened_before = true;
        let (mut bytes, mut buf) = (Vec::<u8>::with_capacity(8192), [0u8; 4096]);
        let mut next_request = Instant::now();
        'read: while !stop.load(Ordering::Relaxed) {
            if Instant::now() >= next_request {
                sequence = sequence.wrapping_add(1);
                if let Err(e) = link.send(&requests(sequence, target, imu.is_some())) {
                    error(format!("{}: sending: {e}", config.port));
                }
                next_request += Duration::from_secs(1);
            }
            let n = match read_outcome(link.read(&mut buf), &config.port, false) {
                ReadOutcome::Bytes(n) => {
                    backoff.heard();
                    n
                }
                ReadOutcome::Nothing => {
                    rate.tick(clock.now_s(), status);
                    continue;
                }
                ReadOutcome::Gone(message) => {
                    error(message);
                    break 'read;
                }
            };
            let t_s = clock.now_s();
            bytes.extend_from_slice(&buf[..n]);
            let mut at = 0;
            while at < bytes.len() {
                let Some(len) = frame_len(&bytes[at..]) else {
                    if matches!(bytes[at], 0xFD | 0xFE) && bytes.len() - at < 3 {
                        break; // a header still arriving
                    }
                    at += 1;
                    continue;
                };
                if bytes.len() - at < len {
                    break; // the rest of the frame still arriving
                }
                let frame = &bytes[at..at + len];
                let lines = match decode(frame) {
                    Ok((header, message)) => {
                        if matches!(message, MavMessage::HEARTBEAT(_))
                            && header.system_id != u32::from(GCS_SYSTEM)
                            && let Ok(system) = u8::try_from(header.system_id)
                        {
                            target = (system, header.component_id);
                        }
                        let mut s = samples(t_s, &message);
                        if s.is_empty() {
                            s = raw_imu_samples(t_s, &message, raw_scale);
                        }
                        let kind = std::mem::discriminant(&message);
                        let imu_here = !s.is_empty() && *imu.get_or_insert(kind) == kind;
                        let gps = position(t_s, &message).map(|p| s = vec![p]).is_some();
                        // Every frame is logged as received (hex); the IMU's and the
                        // GPS's also as the samples they are, which the tracker reads.
                        let raw = ("mavlink", to_hex(frame));
                        if gps || imu_here {
                            std::iter::once(raw)
                                .chain(s.iter().map(|sample| {
                                    let mut payload = String::new();
                                    super::codec::encode(sample, &mut payload);
                                    let stream = match sample {
                                        Sample::Gyro(_) => "gyro",
                                        Sample::Accel(_) => "accel",
                                        Sample::Nmea(..) => "nmea",
                                        _ => "mag",
                                    };
                                    (stream, payload)
                                }))
                                .collect()
                        } else {
                            vec![raw]
                        }
                    }
                    Err(reason) => {
                        update(status, |s| {
                            s.bad_lines += 1;
                            s.last_error =
                                Some(DeviceError { t_s, message: format!("MAVLink: {reason}") });
                        });
                        // Resynchronize one byte on: a false start byte is not a frame.
                        at += 1;
                        continue;
                    }
                };
                at += len;
                for (stream, payload) in lines {
                    let line = RawLine { t_s, kind: config.kind, stream, payload };
                    match tx.try_send(line) {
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
            }
            bytes.drain(..at);
            if bytes.len() > 1 << 16 {
                bytes.clear();
            }
            rate.tick(t_s, status);
        }
        update(status, |s| {
            s.connected = false;
            s.rate_hz = 0.0;
        });
        drop(link);
        backoff.wait(stop);
    }
}
