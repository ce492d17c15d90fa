//! `sightline decode`: every record of a raw NMEA or TCM2 capture, or of a session log,
//! as one JSON object: `{"line", "ok", "stream", "type", ...decoded fields..., "error"}`.

use std::io::Write;

use serde_json::{Map, Value, json};

use super::Sample;
use super::log::{LogError, LogReader, Record};
use super::{CompassReading, nmea, tcm2};

/// What a file holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamKind {
    /// Raw NMEA 0183 sentences, one per line.
    Nmea,
    /// Raw TCM2 words, one per line.
    Tcm2,
    /// A session log.
    Log,
}

sightline_core::choices!(StreamKind {
    Nmea => "nmea",
    Tcm2 => "tcm2",
    Log => "log",
});

fn vec3(v: glam::DVec3) -> Value {
    json!([v.x, v.y, v.z])
}

/// A TCM2 reading's fields.
#[must_use]
pub fn compass_json(r: &CompassReading) -> Map<String, Value> {
    let mut m = Map::new();
    m.insert("type".into(), "tcm2".into());
    let deg = |v: Option<f64>| v.map_or(Value::Null, |x| json!(x.to_degrees()));
    m.insert("heading_deg".into(), deg(r.heading_rad));
    m.insert("pitch_deg".into(), deg(r.pitch_rad));
    m.insert("roll_deg".into(), deg(r.roll_rad));
    if let Some(b) = r.field_ut {
        m.insert("field_ut".into(), vec3(b));
    }
    if let Some(t) = r.temperature_c {
        m.insert("temperature_c".into(), json!(t));
    }
    m.insert("error_code".into(), json!(format!("{:03X}", r.error_code)));
    m.insert("usable".into(), json!(r.usable));
    m
}

fn result_json<E: std::fmt::Display>(
    line: u64,
    stream: &str,
    fields: Result<Map<String, Value>, E>,
) -> Value {
    let mut out = Map::new();
    out.insert("line".into(), json!(line));
    out.insert("ok".into(), json!(fields.is_ok()));
    out.insert("stream".into(), json!(stream));
    match fields {
        Ok(fields) => {
            if !fields.contains_key("type") {
                out.insert("type".into(), Value::Null);
            }
            out.extend(fields);
            out.insert("error".into(), Value::Null);
        }
        Err(e) => {
            out.insert("type".into(), Value::Null);
            out.insert("error".into(), json!(e.to_string()));
        }
    }
    Value::Object(out)
}

fn object(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        other => {
            let mut m = Map::new();
            m.insert("value".into(), other);
            m
        }
    }
}

/// One raw line of a capture, decoded as `stream` (`None`: TCM2 words are told from
/// NMEA sentences by their look).
#[must_use]
pub fn decode_raw_line(line: u64, text: &str, stream: Option<StreamKind>) -> Value {
    let tcm2 = match stream {
        Some(StreamKind::Tcm2) => true,
        Some(StreamKind::Nmea) => false,
        _ => tcm2::looks_like(text),
    };
    if tcm2 {
        let fields = tcm2::parse(text, 0.0).map(|r| compass_json(&r));
        result_json(line, "tcm2", fields.map_err(|e| e.to_string()))
    } else {
        let fields = nmea::parse(text).map(|s| object(s.to_json()));
        result_json(line, "nmea", fields.map_err(|e| e.to_string()))
    }
}

/// One session-log record, decoded by its stream.
#[must_use]
pub fn decode_record(record: &Record<'_>) -> Value {
    let fields = record.sample().map(|sample| {
        let mut m = match &sample {
            Sample::Nmea(sentence, _) => object(sentence.to_json()),
            Sample::Tcm2(r) => compass_json(r),
            Sample::Gyro(g) => object(json!({"type": "gyro", "rate_dps": vec3(g.rate_rps * (180.0 / std::f64::consts::PI))})),
            Sample::Accel(a) => object(json!({"type": "accel", "specific_force_mps2": vec3(a.specific_force_mps2)})),
            Sample::Mag(b) => object(json!({"type": "mag", "field_ut": vec3(b.field_ut)})),
            Sample::Truth(t) => {
                let q = t.ned_from_sensor;
                let mut m = object(json!({"type": "truth", "q_wxyz": [q.w, q.x, q.y, q.z]}));
                if let Some(p) = t.position {
                    m.insert("lat_deg".into(), json!(p.lat_deg()));
                    m.insert("lon_deg".into(), json!(p.lon_deg()));
                    m.insert("height_m".into(), json!(p.height_m));
                }
                m
            }
            Sample::Event(e) => object(json!({"type": "event", "event": e.kind, "args": e.args})),
            Sample::Unknown { .. } => object(json!({"type": null, "payload": record.payload})),
        };
        m.insert("t_s".into(), json!(record.t_s));
        m
    });
    result_json(record.line, record.stream, fields)
}

/// What `decode` found in a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecodeCounts {
    /// Records (lines that are not comments or blank).
    pub records: u64,
    /// Records that did not decode (each printed with its error).
    pub errors: u64,
    /// Well-formed NMEA sentences of a type not decoded here (GSV, `$STI`, ...).
    pub unknown: u64,
    /// Well-formed proprietary NMEA sentences not decoded here (`$PGRME`, ...).
    pub proprietary: u64,
    /// Records that decoded with a malformed field left out (each named in `warnings`).
    pub warnings: u64,
}

impl std::fmt::Display for DecodeCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} records, {} not decoded, {} of unknown type, {} proprietary, {} with a field left out",
            self.records, self.errors, self.unknown, self.proprietary, self.warnings
        )
    }
}

/// Why `decode` stopped.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The file could not be read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The output could not be written.
    #[error("writing the records: {0}")]
    Output(#[source] std::io::Error),
}

/// Decode a whole file to JSON lines on `out` (buffered here). `stream` None: a session
/// log if the file starts with the log's magic line, else raw lines (NMEA, with TCM2
/// words recognised). Returns what it found, or `None` where whoever reads `out` closed
/// it first (`| head`), which is not an error.
pub fn decode_file(
    path: &std::path::Path,
    stream: Option<StreamKind>,
    out: impl Write,
) -> Result<Option<DecodeCounts>, DecodeError> {
    let mut out = std::io::BufWriter::new(out);
    let done = decode_into(path, stream, &mut out)
        .and_then(|counts| out.flush().map(|()| counts).map_err(DecodeError::Output));
    match done {
        Ok(counts) => Ok(Some(counts)),
        Err(DecodeError::Output(e)) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(None),
        Err(e) => Err(e),
    }
}

/// Read one line (with its `\n`) into `buf`, holding at most
/// [`super::log::MAX_LINE_BYTES`] of it and passing over the rest to its end: the bytes
/// read, and whether the line was longer.
fn read_line_capped(
    reader: &mut impl std::io::BufRead,
    buf: &mut Vec<u8>,
) -> std::io::Result<(usize, bool)> {
    let (mut n, mut long) = (0, false);
    loop {
        let chunk = match reader.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            return Ok((n, long));
        }
        let (take, done) = match memchr::memchr(b'\n', chunk) {
            Some(k) => (k + 1, true),
            None => (chunk.len(), false),
        };
        // The limit is the log reader's: the line's bytes without its `\n`.
        let content = if done { take - 1 } else { take };
        if !long && buf.len() + content <= super::log::MAX_LINE_BYTES {
            buf.extend_from_slice(&chunk[..take]);
        } else if !long {
            long = true;
            buf.clear();
        }
        reader.consume(take);
        n += take;
        if done {
            return Ok((n, long));
        }
    }
}

fn decode_into(
    path: &std::path::Path,
    stream: Option<StreamKind>,
    out: &mut dyn Write,
) -> Result<DecodeCounts, DecodeError> {
    let io = |source| LogError::Io { path: path.display().to_string(), source };
    // A MAVLink telemetry log, by its content.
    let tlog = stream.is_none() && {
        let mut head = [0u8; 9];
        let n = std::fs::File::open(path)
            .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
            .map_err(io)?;
        super::mavlink::looks_like_tlog(&head[..n])
    };
    let is_log = match stream {
        Some(StreamKind::Log) => true,
        Some(_) => false,
        None if tlog => false,
        None => match LogReader::open(path) {
            Ok(_) => true,
            Err(LogError::NotALog { .. }) => false,
            Err(e) => return Err(e.into()),
        },
    };
    let mut counts = DecodeCounts::default();
    let mut emit = |v: Value, out: &mut dyn Write| -> Result<(), DecodeError> {
        counts.records += 1;
        counts.errors += u64::from(v["ok"] == false);
        counts.unknown += u64::from(v["class"] == "unknown");
        counts.proprietary += u64::from(v["class"] == "proprietary");
        counts.warnings += u64::from(v.get("warnings").is_some());
        serde_json::to_writer(&mut *out, &v).map_err(|e| DecodeError::Output(e.into()))?;
        out.write_all(b"\n").map_err(DecodeError::Output)
    };
    if tlog {
        let bytes = std::fs::read(path).map_err(io)?;
        for (k, frame) in super::mavlink::tlog_frames(&bytes).enumerate() {
            let line = k as u64 + 1;
            let v = match frame {
                Ok((us, frame)) => {
                    let fields = super::mavlink::decode(frame).map(|(header, message)| {
                        let mut m = object(serde_json::to_value(&message).unwrap_or(Value::Null));
                        m.insert("t_s".into(), json!(us as f64 * 1e-6));
                        m.insert("system".into(), json!(header.system_id));
                        m.insert("component".into(), json!(header.component_id));
                        // MAVLink 2 signing (incompat flag 1): read, its signature not
                        // verified (there is no key here).
                        m.insert(
                            "signed".into(),
                            json!(
                                frame.first() == Some(&0xFD)
                                    && frame.get(2).is_some_and(|f| f & 1 == 1)
                            ),
                        );
                        m
                    });
                    result_json(line, "mavlink", fields)
                }
                Err(e) => result_json(line, "mavlink", Err(e)),
            };
            emit(v, out)?;
        }
    } else if is_log {
        let mut log = LogReader::open(path)?;
        while let Some(r) = log.next_record() {
            let v = match r {
                Ok(record) => decode_record(&record),
                Err(LogError::Line { line, reason, .. }) => result_json(line, "log", Err(reason)),
                Err(e) => return Err(e.into()),
            };
            emit(v, out)?;
        }
    } else {
        let file = std::fs::File::open(path).map_err(io)?;
        // A raw capture gzipped (`.gz`), as a log may be.
        let file: Box<dyn std::io::Read + Send> = if path.extension().is_some_and(|e| e == "gz") {
            Box::new(super::log::gzip_decoder(file))
        } else {
            Box::new(file)
        };
        let mut reader = std::io::BufReader::new(file);
        let mut bytes = Vec::new();
        let mut line = 0;
        loop {
            bytes.clear();
            let (n, long) = read_line_capped(&mut reader, &mut bytes).map_err(io)?;
            if n == 0 {
                break;
            }
            line += 1;
            if long {
                let v = result_json(line, "raw", Err("a line of more than 1 MiB: not a record"));
                emit(v, out)?;
                continue;
            }
            let v = match std::str::from_utf8(&bytes) {
                Ok(text) => {
                    let text = text.trim_end_matches(['\n', '\r']);
                    if text.trim().is_empty() || text.starts_with('#') {
                        continue;
                    }
                    decode_raw_line(line, text, stream)
                }
                Err(_) => result_json(line, "raw", Err("not UTF-8 text")),
            };
            emit(v, out)?;
        }
    }
    Ok(counts)
}
