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
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::codec::{self, PayloadError};
use super::{Sample, Timed};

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
        reason: LineError,
    },
}

/// What is wrong with one line of a log.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LineError {
    /// Not `<t> <stream> <payload>`.
    #[error("expected `<t> <stream> <payload>`, found {0:?}")]
    Shape(String),
    /// The time is not a number.
    #[error("time {0:?} is not a number of seconds")]
    Time(String),
    /// No stream name after the time.
    #[error("missing stream name")]
    NoStream,
    /// The time goes back.
    #[error("time {t_s} s goes back from {last_s} s (times must not decrease)")]
    Backwards {
        /// This line's time, s.
        t_s: f64,
        /// The last good line's, s.
        last_s: f64,
    },
    /// Bytes that are not UTF-8.
    #[error("not UTF-8 text: {0}")]
    NotUtf8(String),
    /// The payload does not decode.
    #[error(transparent)]
    Payload(#[from] PayloadError),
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

impl Record<'_> {
    /// Decode the payload by its stream (the caller adds the file and line to an error).
    pub fn sample(&self) -> Result<Sample, PayloadError> {
        codec::decode(self.t_s, self.stream, self.payload)
    }
}

/// A gzip decoder over `inner` (multi-member, as `gzip` concatenations produce): what
/// [`LogReader::open`] uses for `.gz` files.
pub fn gzip_decoder<R: Read + Send>(inner: R) -> impl Read + Send {
    flate2::read::MultiGzDecoder::new(inner)
}

/// A file read through it counts its bytes, for progress.
struct Counted<R> {
    inner: R,
    bytes: Arc<AtomicU64>,
}

impl<R: Read> Read for Counted<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.bytes.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

/// Streams a log's records.
pub struct LogReader {
    path: String,
    reader: Box<dyn BufRead + Send>,
    /// Bytes of the file read so far (compressed, for a `.gz`), and its size.
    file_bytes: Arc<AtomicU64>,
    file_size: Option<u64>,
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
        let file =
            File::open(path).map_err(|source| LogError::Io { path: shown.clone(), source })?;
        let size = file.metadata().ok().map(|m| m.len());
        // A MAVLink telemetry log, by its content: read as the session log it makes.
        let mut head = [0u8; 9];
        let n = std::io::Read::read(&mut &file, &mut head).unwrap_or(0);
        if super::mavlink::looks_like_tlog(&head[..n]) {
            let bytes = std::fs::read(path)
                .map_err(|source| LogError::Io { path: shown.clone(), source })?;
            let text = super::mavlink::tlog_as_log(&bytes, &shown);
            let mut log =
                Self::from_reader(Box::new(std::io::Cursor::new(text.into_bytes())), &shown)?;
            log.file_size = size;
            log.file_bytes = Arc::new(AtomicU64::new(size.unwrap_or(0)));
            return Ok(log);
        }
        let file = {
            use std::io::Seek as _;
            let mut file = file;
            file.rewind().map_err(|source| LogError::Io { path: shown.clone(), source })?;
            file
        };
        let bytes = Arc::new(AtomicU64::new(0));
        let file = Counted { inner: file, bytes: Arc::clone(&bytes) };
        let raw: Box<dyn Read + Send> = if path.extension().is_some_and(|e| e == "gz") {
            Box::new(gzip_decoder(file))
        } else {
            Box::new(file)
        };
        let mut log = Self::from_reader(Box::new(BufReader::with_capacity(1 << 16, raw)), &shown)?;
        log.file_bytes = bytes;
        log.file_size = size;
        Ok(log)
    }

    /// How far into its file the reader is: bytes read and the file's size (`None`
    /// for a log read from a stream).
    #[must_use]
    pub fn position(&self) -> (u64, Option<u64>) {
        (self.file_bytes.load(Ordering::Relaxed), self.file_size)
    }

    /// Read a log from any buffered reader; `name` names it in errors.
    pub fn from_reader(reader: Box<dyn BufRead + Send>, name: &str) -> Result<Self, LogError> {
        let mut log = Self {
            path: name.to_owned(),
            reader,
            file_bytes: Arc::new(AtomicU64::new(0)),
            file_size: None,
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
        self.header.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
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
                    reason: LineError::NotUtf8(e.to_string()),
                })
            }
            Err(source) => {
                self.done = true;
                Err(LogError::Io { path: self.path.clone(), source })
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
        Some(decoded.map(|s| (line, t_s, s)).map_err(|reason| LogError::Line {
            path: self.path.clone(),
            line,
            reason: reason.into(),
        }))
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
                Ok((t_s, _, _)) if t_s < self.last_t_s => {
                    LineError::Backwards { t_s, last_s: self.last_t_s }
                }
                Ok((t_s, stream, payload)) => {
                    self.last_t_s = t_s;
                    break (line, t_s, stream, payload);
                }
                Err(reason) => reason,
            };
            return Some(Err(LogError::Line { path: self.path.clone(), line, reason }));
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
fn split_record(text: &str) -> Result<(f64, Span, Span), LineError> {
    let Some((t_text, rest)) = text.split_once(' ') else {
        return Err(LineError::Shape(text.to_owned()));
    };
    let Some(t_s) = t_text.parse::<f64>().ok().filter(|t| t.is_finite()) else {
        return Err(LineError::Time(t_text.to_owned()));
    };
    let stream_start = t_text.len() + 1;
    let (stream_len, payload_start) = match rest.find(' ') {
        Some(k) => (k, stream_start + k + 1),
        None => (rest.len(), text.len()),
    };
    if stream_len == 0 {
        return Err(LineError::NoStream);
    }
    Ok((t_s, (stream_start, stream_start + stream_len), (payload_start, text.len())))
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
    payload: String,
}

impl LogWriter {
    /// Create `path` (gzip when it ends in `.gz`) and write the magic line and `header`.
    pub fn create(path: &Path, header: &[(&str, &str)]) -> Result<Self, LogError> {
        let shown = path.display().to_string();
        let file =
            File::create(path).map_err(|source| LogError::Io { path: shown.clone(), source })?;
        let buffered = BufWriter::with_capacity(1 << 16, file);
        let out = if path.extension().is_some_and(|e| e == "gz") {
            Output::Gzip(flate2::write::GzEncoder::new(buffered, flate2::Compression::fast()))
        } else {
            Output::Plain(buffered)
        };
        let mut w = Self {
            path: shown,
            out,
            last_flush: Instant::now(),
            last_t_s: f64::NEG_INFINITY,
            line: String::with_capacity(256),
            payload: String::with_capacity(256),
        };
        w.raw(&format!("{MAGIC}\n"))?;
        for (k, v) in header {
            if k.contains([':', '\n']) || v.contains('\n') {
                return Err(
                    w.error(format!("header {k:?}: keys take no ':' and neither takes a newline"))
                );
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
            .map_err(|source| LogError::Io { path: self.path.clone(), source })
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

    /// Append one typed sample, encoded as its stream logs it ([`codec::encode`]).
    pub fn write_sample(&mut self, timed: &Timed) -> Result<(), LogError> {
        let mut payload = std::mem::take(&mut self.payload);
        payload.clear();
        codec::encode(&timed.sample, &mut payload);
        let result = self.write(timed.t_s, codec::stream(&timed.sample), &payload);
        self.payload = payload;
        result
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
        self.out.get().flush().map_err(|source| LogError::Io { path: self.path.clone(), source })
    }

    /// Flush and close (writes the gzip trailer).
    pub fn finish(mut self) -> Result<(), LogError> {
        self.flush()?;
        let io = |source| LogError::Io { path: self.path.clone(), source };
        match self.out {
            Output::Plain(mut w) => w.flush().map_err(io),
            Output::Gzip(w) => w.finish().and_then(|mut f| f.flush()).map_err(io),
        }
    }
}
