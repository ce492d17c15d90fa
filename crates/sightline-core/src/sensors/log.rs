//! The session log, `sightline-log 1` (DESIGN.md): UTF-8 text, one record per line,
//! gzip-compressed when the name ends in `.gz`.
//!
//! ```text
//! #sightline-log 1
//! # key: value
//! <t> <stream> <payload>
//! ```
//!
//! The reader streams (hours of 1 kHz data are never loaded whole), hands out borrowed
//! records without allocating, names the line of every error and goes on after it, and
//! stops quietly at a last line cut off mid-write (a crashed recorder) or a gzip stream
//! without its trailer. The writer flushes whenever 100 ms have passed since its last
//! flush, so a crash loses at most that much.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use glam::{DQuat, DVec3};

use super::{AccelSample, CompassReading, Event, GpsFix, GyroSample, MagSample, Truth, nmea, tcm2};
use crate::geo::Geodetic;

/// The first line of every log.
pub const MAGIC: &str = "#sightline-log 1";

/// How long the writer may hold records before flushing them.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(100);

/// Why a log (or one of its lines) could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the system said.
        source: std::io::Error,
    },
    /// The first line is not `#sightline-log 1`.
    #[error("{path}:1: not a sightline log (the first line must be {MAGIC:?})")]
    NotALog {
        /// The file.
        path: String,
    },
    /// One line is malformed; reading goes on with the next.
    #[error("{path}:{line}: {reason}")]
    Line {
        /// The file.
        path: String,
        /// 1-based line number.
        line: u64,
        /// What is wrong.
        reason: String,
    },
}

/// One record, borrowed from the reader's line buffer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record<'a> {
    /// 1-based line number in the file.
    pub line: u64,
    /// Time, seconds.
    pub t_s: f64,
    /// The stream name (`nmea`, `tcm2`, `gyro`, ...; unknown streams are kept).
    pub stream: &'a str,
    /// The rest of the line.
    pub payload: &'a str,
}

/// A record's payload, decoded by its stream.
#[derive(Clone, Debug, PartialEq)]
pub enum Sample {
    /// An NMEA sentence (and the position fix it carries, if any).
    Nmea(nmea::Sentence, Option<GpsFix>),
    /// A TCM2 compass/tilt word.
    Tcm2(CompassReading),
    /// A gyro sample.
    Gyro(GyroSample),
    /// An accelerometer sample.
    Accel(AccelSample),
    /// A magnetometer sample.
    Mag(MagSample),
    /// Ground truth.
    Truth(Truth),
    /// An event.
    Event(Event),
    /// A stream this version does not know: kept, ignored.
    Unknown,
}

/// Three finite numbers separated by white space (the gyro, accel and mag payloads).
pub fn parse_vec3(payload: &str) -> Result<DVec3, String> {
    let mut it = payload.split_ascii_whitespace();
    let mut v = [0.0; 3];
    for (k, slot) in v.iter_mut().enumerate() {
        let text = it
            .next()
            .ok_or_else(|| format!("expected 3 numbers, found {k}"))?;
        *slot = text
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("value {} {text:?} is not a finite number", k + 1))?;
    }
    if it.next().is_some() {
        return Err("expected 3 numbers, found more".into());
    }
    Ok(DVec3::from_array(v))
}

impl Record<'_> {
    /// Decode the payload by its stream. The error says what is wrong (the caller adds
    /// the file and line).
    pub fn sample(&self) -> Result<Sample, String> {
        let t_s = self.t_s;
        match self.stream {
            "nmea" => {
                let sentence = nmea::parse(self.payload).map_err(|e| e.to_string())?;
                let fix = sentence.fix(t_s);
                Ok(Sample::Nmea(sentence, fix))
            }
            "tcm2" => tcm2::parse(self.payload, t_s)
                .map(Sample::Tcm2)
                .map_err(|e| e.to_string()),
            "gyro" => parse_vec3(self.payload).map(|dps| {
                Sample::Gyro(GyroSample {
                    t_s,
                    rate_rps: dps * std::f64::consts::PI / 180.0,
                })
            }),
            "accel" => parse_vec3(self.payload).map(|a| {
                Sample::Accel(AccelSample {
                    t_s,
                    specific_force_mps2: a,
                })
            }),
            "mag" => parse_vec3(self.payload).map(|b| Sample::Mag(MagSample { t_s, field_ut: b })),
            "truth" => parse_truth(self.payload, t_s).map(Sample::Truth),
            "event" => {
                let text = self.payload.trim();
                let (kind, args) = text.split_once(' ').unwrap_or((text, ""));
                if kind.is_empty() {
                    return Err("an event needs a word".into());
                }
                Ok(Sample::Event(Event {
                    t_s,
                    kind: kind.to_owned(),
                    args: args.trim().to_owned(),
                }))
            }
            _ => Ok(Sample::Unknown),
        }
    }
}

fn parse_truth(payload: &str, t_s: f64) -> Result<Truth, String> {
    let values: Vec<f64> = payload
        .split_ascii_whitespace()
        .map(|v| {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{v:?} is not a finite number"))
        })
        .collect::<Result<_, _>>()?;
    if values.len() != 4 && values.len() != 7 {
        return Err(format!(
            "truth needs qw qx qy qz [lat_deg lon_deg height_m], found {} numbers",
            values.len()
        ));
    }
    let q = DQuat::from_xyzw(values[1], values[2], values[3], values[0]);
    let norm = q.length();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(format!("the quaternion's norm is {norm}, not 1"));
    }
    let position =
        (values.len() == 7).then(|| Geodetic::from_degrees(values[4], values[5], values[6]));
    Ok(Truth {
        t_s,
        ned_from_sensor: q / norm,
        position,
    })
}

/// A gzip decoder over `inner` (multi-member, as `gzip` concatenations produce): what
/// [`LogReader::open`] uses for `.gz` files.
pub fn gzip_decoder<R: Read + Send>(inner: R) -> impl Read + Send {
    flate2::read::MultiGzDecoder::new(inner)
}

/// Streams a log's records.
pub struct LogReader {
    path: String,
    reader: Box<dyn BufRead + Send>,
    buf: String,
    line: u64,
    last_t_s: f64,
    /// Header metadata (`# key: value` lines), in order.
    pub header: Vec<(String, String)>,
    /// The log ended in a cut-off line or a gzip stream without its end.
    pub truncated: bool,
    done: bool,
    pending: Option<String>,
}

impl LogReader {
    /// Open a log (gzip when the name ends in `.gz`) and read its header.
    pub fn open(path: &Path) -> Result<Self, LogError> {
        let shown = path.display().to_string();
        let file = File::open(path).map_err(|source| LogError::Io {
            path: shown.clone(),
            source,
        })?;
        let raw: Box<dyn Read + Send> = if path.extension().is_some_and(|e| e == "gz") {
            Box::new(gzip_decoder(file))
        } else {
            Box::new(file)
        };
        Self::from_reader(Box::new(BufReader::with_capacity(1 << 16, raw)), &shown)
    }

    /// Read a log from any buffered reader; `name` names it in errors.
    pub fn from_reader(reader: Box<dyn BufRead + Send>, name: &str) -> Result<Self, LogError> {
        let mut log = Self {
            path: name.to_owned(),
            reader,
            buf: String::with_capacity(256),
            line: 0,
            last_t_s: f64::NEG_INFINITY,
            header: Vec::new(),
            truncated: false,
            done: false,
            pending: None,
        };
        match log.read_line()? {
            Some(()) if log.buf.trim_end() == MAGIC => {}
            _ => return Err(LogError::NotALog { path: log.path }),
        }
        // Header: `# key: value` lines up to the first record.
        while log.read_line()?.is_some() {
            let text = log.buf.trim_end();
            if let Some(comment) = text.strip_prefix('#') {
                if let Some((k, v)) = comment.split_once(':') {
                    log.header.push((k.trim().to_owned(), v.trim().to_owned()));
                }
                continue;
            }
            log.pending = Some(std::mem::take(&mut log.buf));
            break;
        }
        Ok(log)
    }

    /// The header value for `key`, if any.
    #[must_use]
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.header
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Read the next whole line into `buf`; `None` at the end (or at a cut-off last line).
    fn read_line(&mut self) -> Result<Option<()>, LogError> {
        if self.done {
            return Ok(None);
        }
        self.buf.clear();
        match self.reader.read_line(&mut self.buf) {
            Ok(0) => {
                self.done = true;
                Ok(None)
            }
            Ok(_) if !self.buf.ends_with('\n') => {
                // Cut off mid-line: the recorder died while writing it.
                self.done = true;
                self.truncated = true;
                Ok(None)
            }
            Ok(_) => {
                self.line += 1;
                Ok(Some(()))
            }
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                // A gzip stream without its trailer: everything before it was read.
                self.done = true;
                self.truncated = true;
                Ok(None)
            }
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData && self.buf.is_empty() => {
                Err(LogError::Line {
                    path: self.path.clone(),
                    line: self.line + 1,
                    reason: format!("not UTF-8 text: {e}"),
                })
            }
            Err(source) => {
                self.done = true;
                Err(LogError::Io {
                    path: self.path.clone(),
                    source,
                })
            }
        }
    }

    /// The next record decoded: (line, time, sample). A line that does not parse or
    /// whose payload does not decode is an `Err` naming the file and line; reading can
    /// go on after it.
    pub fn next_sample(&mut self) -> Option<Result<(u64, f64, Sample), LogError>> {
        let (line, t_s, decoded) = match self.next_record()? {
            Ok(r) => (r.line, r.t_s, r.sample()),
            Err(e) => return Some(Err(e)),
        };
        Some(
            decoded
                .map(|s| (line, t_s, s))
                .map_err(|reason| LogError::Line {
                    path: self.path.clone(),
                    line,
                    reason,
                }),
        )
    }

    /// The next record, or `None` at the end. A malformed line is an `Err` naming it;
    /// reading can go on after it. Comments and blank lines are skipped.
    pub fn next_record(&mut self) -> Option<Result<Record<'_>, LogError>> {
        // Find the next record line and where its parts lie in the buffer; the record
        // itself borrows the buffer only once the loop is done.
        let (line, t_s, stream, payload) = loop {
            if let Some(pending) = self.pending.take() {
                self.buf = pending;
            } else {
                match self.read_line() {
                    Ok(Some(())) => {}
                    Ok(None) => return None,
                    Err(LogError::Line { path, line, reason }) => {
                        // `read_line` consumed the undecodable line: count it.
                        self.line += 1;
                        return Some(Err(LogError::Line { path, line, reason }));
                    }
                    Err(e) => return Some(Err(e)),
                }
            }
            let text = self.buf.trim_end_matches(['\n', '\r']);
            if text.is_empty() || text.starts_with('#') {
                continue;
            }
            let line = self.line;
            let reason = match split_record(text) {
                Ok((t_s, _, _)) if t_s < self.last_t_s => format!(
                    "time {t_s} s goes back from {} s (times must not decrease)",
                    self.last_t_s
                ),
                Ok((t_s, stream, payload)) => {
                    self.last_t_s = t_s;
                    break (line, t_s, stream, payload);
                }
                Err(reason) => reason,
            };
            return Some(Err(LogError::Line {
                path: self.path.clone(),
                line,
                reason,
            }));
        };
        Some(Ok(Record {
            line,
            t_s,
            stream: &self.buf[stream.0..stream.1],
            payload: &self.buf[payload.0..payload.1],
        }))
    }
}

/// A byte range in the reader's line buffer.
type Span = (usize, usize);

/// `<t> <stream> <payload>`: the time and the byte ranges of stream and payload.
fn split_record(text: &str) -> Result<(f64, Span, Span), String> {
    let Some((t_text, rest)) = text.split_once(' ') else {
        return Err(format!("expected `<t> <stream> <payload>`, found {text:?}"));
    };
    let Some(t_s) = t_text.parse::<f64>().ok().filter(|t| t.is_finite()) else {
        return Err(format!("time {t_text:?} is not a number of seconds"));
    };
    let stream_start = t_text.len() + 1;
    let (stream_len, payload_start) = match rest.find(' ') {
        Some(k) => (k, stream_start + k + 1),
        None => (rest.len(), text.len()),
    };
    if stream_len == 0 {
        return Err("missing stream name".into());
    }
    Ok((
        t_s,
        (stream_start, stream_start + stream_len),
        (payload_start, text.len()),
    ))
}

enum Output {
    Plain(BufWriter<File>),
    Gzip(flate2::write::GzEncoder<BufWriter<File>>),
}

impl Output {
    fn get(&mut self) -> &mut dyn Write {
        match self {
            Self::Plain(w) => w,
            Self::Gzip(w) => w,
        }
    }
}

/// Writes a log, flushing at least every [`FLUSH_INTERVAL`].
pub struct LogWriter {
    path: String,
    out: Output,
    last_flush: Instant,
    last_t_s: f64,
    line: String,
}

impl LogWriter {
    /// Create `path` (gzip when it ends in `.gz`) and write the magic line and `header`.
    pub fn create(path: &Path, header: &[(&str, &str)]) -> Result<Self, LogError> {
        let shown = path.display().to_string();
        let file = File::create(path).map_err(|source| LogError::Io {
            path: shown.clone(),
            source,
        })?;
        let buffered = BufWriter::with_capacity(1 << 16, file);
        let out = if path.extension().is_some_and(|e| e == "gz") {
            Output::Gzip(flate2::write::GzEncoder::new(
                buffered,
                flate2::Compression::fast(),
            ))
        } else {
            Output::Plain(buffered)
        };
        let mut w = Self {
            path: shown,
            out,
            last_flush: Instant::now(),
            last_t_s: f64::NEG_INFINITY,
            line: String::with_capacity(256),
        };
        w.raw(&format!("{MAGIC}\n"))?;
        for (k, v) in header {
            if k.contains([':', '\n']) || v.contains('\n') {
                return Err(w.error(format!(
                    "header {k:?}: keys take no ':' and neither takes a newline"
                )));
            }
            w.raw(&format!("# {k}: {v}\n"))?;
        }
        w.flush()?;
        Ok(w)
    }

    fn error(&self, reason: String) -> LogError {
        LogError::Io {
            path: self.path.clone(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, reason),
        }
    }

    fn raw(&mut self, text: &str) -> Result<(), LogError> {
        self.out
            .get()
            .write_all(text.as_bytes())
            .map_err(|source| LogError::Io {
                path: self.path.clone(),
                source,
            })
    }

    /// Append one record. Times must not decrease; the payload must be one line.
    pub fn write(&mut self, t_s: f64, stream: &str, payload: &str) -> Result<(), LogError> {
        if !t_s.is_finite() || t_s < self.last_t_s {
            return Err(self.error(format!("time {t_s} after {} s", self.last_t_s)));
        }
        if stream.is_empty() || stream.contains([' ', '\n']) || payload.contains(['\n', '\r']) {
            return Err(self.error(format!("record {stream:?} {payload:?} is not one line")));
        }
        self.last_t_s = t_s;
        self.line.clear();
        let _ = writeln!(self.line, "{t_s:.6} {stream} {payload}");
        let line = std::mem::take(&mut self.line);
        let result = self.raw(&line);
        self.line = line;
        result?;
        self.flush_if_due()
    }

    /// Flush if [`FLUSH_INTERVAL`] has passed since the last flush (a recorder calls this
    /// when it is idle, too).
    pub fn flush_if_due(&mut self) -> Result<(), LogError> {
        if self.last_flush.elapsed() >= FLUSH_INTERVAL {
            self.flush()?;
        }
        Ok(())
    }

    /// Flush everything written so far to the file (a gzip sync flush: the data is
    /// readable even if the process dies before [`LogWriter::finish`]).
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.last_flush = Instant::now();
        self.out.get().flush().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })
    }

    /// Flush and close (writes the gzip trailer).
    pub fn finish(mut self) -> Result<(), LogError> {
        self.flush()?;
        let io = |source| LogError::Io {
            path: self.path.clone(),
            source,
        };
        match self.out {
            Output::Plain(mut w) => w.flush().map_err(io),
            Output::Gzip(w) => w.finish().and_then(|mut f| f.flush()).map_err(io),
        }
    }
}
