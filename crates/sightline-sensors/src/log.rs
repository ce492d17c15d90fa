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
use std::io::{BufWriter, Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use super::codec::{self, PayloadError};
use super::mavlink;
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
    #[error("time {t_s:?} s goes back from {last_s:?} s (times must not decrease)")]
    Backwards {
        /// This line's time, s.
        t_s: f64,
        /// The last good line's, s.
        last_s: f64,
    },
    /// Bytes that are not UTF-8.
    #[error("not UTF-8 text: {0}")]
    NotUtf8(String),
    /// Longer than any record ([`MAX_LINE_BYTES`]): skipped to its end, not held.
    #[error("a line of more than {MAX_LINE_BYTES} bytes: not a record (skipped to its end)")]
    TooLong,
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
/// [`LogReader::open`] uses for `.gz` files (zlib-rs, flate2's fastest Rust inflater).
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

/// How much a [`Prefetch`] thread reads ahead: blocks of this size, this many queued.
const PREFETCH_BLOCK: usize = 1 << 18;
const PREFETCH_QUEUE: usize = 4;

/// A reader whose source is read on its own thread, a few blocks ahead: a gzip log
/// inflates on one core while the tracker runs on another. The thread ends when the
/// source does, at its first error (handed on as it was), or when this is dropped.
struct Prefetch {
    blocks: std::sync::mpsc::Receiver<std::io::Result<Vec<u8>>>,
    spent: std::sync::mpsc::SyncSender<Vec<u8>>,
    block: Vec<u8>,
    pos: usize,
}

impl Prefetch {
    fn start(mut src: Box<dyn Read + Send>, name: &str) -> std::io::Result<Self> {
        let (send, blocks) = std::sync::mpsc::sync_channel(PREFETCH_QUEUE);
        let (spent, spent_rx) = std::sync::mpsc::sync_channel::<Vec<u8>>(PREFETCH_QUEUE + 2);
        std::thread::Builder::new().name(format!("inflate {name}")).spawn(move || {
            loop {
                let mut block = spent_rx.try_recv().unwrap_or_else(|_| vec![0; PREFETCH_BLOCK]);
                block.resize(PREFETCH_BLOCK, 0);
                let mut n = 0;
                let outcome = loop {
                    match src.read(&mut block[n..]) {
                        Ok(0) => break Ok(true),
                        Ok(k) => {
                            n += k;
                            if n == block.len() {
                                break Ok(false);
                            }
                        }
                        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                        Err(e) => break Err(e),
                    }
                };
                block.truncate(n);
                if n > 0 && send.send(Ok(block)).is_err() {
                    return;
                }
                match outcome {
                    Ok(false) => {}
                    Ok(true) => return,
                    Err(e) => {
                        let _ = send.send(Err(e));
                        return;
                    }
                }
            }
        })?;
        Ok(Self { blocks, spent, block: Vec::new(), pos: 0 })
    }
}

impl Read for Prefetch {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.pos == self.block.len() {
            match self.blocks.recv() {
                Ok(Ok(block)) => {
                    let old = std::mem::replace(&mut self.block, block);
                    let _ = self.spent.try_send(old);
                    self.pos = 0;
                }
                Ok(Err(e)) => return Err(e),
                Err(_) => return Ok(0),
            }
        }
        let n = buf.len().min(self.block.len() - self.pos);
        buf[..n].copy_from_slice(&self.block[self.pos..self.pos + n]);
        self.pos += n;
        Ok(n)
    }
}

/// One line from [`Lines`].
enum Line {
    /// A whole line (without its `\n`): where it lies in the buffer.
    Whole(Span),
    /// The end of the input.
    End,
    /// The input ended inside a line (a recorder that died mid-write, or a gzip stream
    /// without its end): what came before it was read.
    Cut,
    /// A line longer than [`MAX_LINE_BYTES`], passed over to its end.
    Long,
}

/// The longest line a log's reader holds, bytes: a record is a few hundred (a MAVLink
/// frame in hex, 560); a longer line is passed over to its end rather than held (a 1 GB
/// line without a newline, gzipped to 1 MB, was held whole and scanned again at every
/// block: 50 s).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The lines of a byte stream, read in large blocks and handed out in place: no copy or
/// allocation per line.
struct Lines {
    src: Box<dyn Read + Send>,
    buf: Vec<u8>,
    /// The unread bytes are `buf[start..end]`.
    start: usize,
    end: usize,
    eof: bool,
    /// The source ended before its own end (a gzip stream without its trailer).
    cut: bool,
    /// How much of the partial line `buf[start..end]` has been searched for its end.
    scanned: usize,
    /// Passing over a line longer than [`MAX_LINE_BYTES`].
    skipping: bool,
}

impl Lines {
    fn new(src: Box<dyn Read + Send>) -> Self {
        Self {
            src,
            buf: vec![0; 1 << 16],
            start: 0,
            end: 0,
            eof: false,
            cut: false,
            scanned: 0,
            skipping: false,
        }
    }

    /// The next line; an error from the source ends the input.
    fn next(&mut self) -> Result<Line, std::io::Error> {
        loop {
            let from = self.start + self.scanned;
            if let Some(k) = memchr::memchr(b'\n', &self.buf[from..self.end]) {
                let span = (self.start, from + k);
                self.start = from + k + 1;
                self.scanned = 0;
                if std::mem::take(&mut self.skipping) || span.1 - span.0 > MAX_LINE_BYTES {
                    return Ok(Line::Long);
                }
                return Ok(Line::Whole(span));
            }
            self.scanned = self.end - self.start;
            if self.eof {
                let cut = self.cut || self.start < self.end || self.skipping;
                self.start = self.end;
                self.scanned = 0;
                self.skipping = false;
                return Ok(if cut { Line::Cut } else { Line::End });
            }
            if self.scanned > MAX_LINE_BYTES {
                // Not a record: let go of it, and look only for its end.
                self.skipping = true;
                self.start = self.end;
                self.scanned = 0;
            }
            // Keep the partial line, make room, read more.
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
            if self.end == self.buf.len() {
                self.buf.resize(self.buf.len() * 2, 0);
            }
            match self.src.read(&mut self.buf[self.end..]) {
                Ok(0) => self.eof = true,
                Ok(n) => self.end += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    self.eof = true;
                    self.cut = true;
                }
                Err(e) => {
                    self.eof = true;
                    self.start = self.end;
                    return Err(e);
                }
            }
        }
    }
}

/// Streams a log's records.
pub struct LogReader {
    path: String,
    lines: Lines,
    /// The current line in `lines`' buffer.
    current: Span,
    /// Bytes of the file read so far (compressed, for a `.gz`), and its size.
    file_bytes: Arc<AtomicU64>,
    file_size: Option<u64>,
    line: u64,
    last_t_s: f64,
    /// Header metadata (`# key: value` lines), in order.
    pub header: Vec<(String, String)>,
    /// The log ended in a cut-off line or a gzip stream without its end.
    pub truncated: bool,
    done: bool,
    /// The current line is the first record, read with the header and not yet handed out.
    pending: bool,
    /// A line error met while reading the header, for the first `next_record`.
    header_error: Option<LogError>,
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
            let text = tlog_as_log(&bytes, &shown);
            let mut log = Self::from_reader(std::io::Cursor::new(text.into_bytes()), &shown)?;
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
        let mut log = if path.extension().is_some_and(|e| e == "gz") {
            let inflated = Prefetch::start(Box::new(gzip_decoder(file)), &shown)
                .map_err(|source| LogError::Io { path: shown.clone(), source })?;
            Self::from_reader(inflated, &shown)?
        } else {
            Self::from_reader(file, &shown)?
        };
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

    /// Read a log from any reader (it is read in large blocks); `name` names it in errors.
    pub fn from_reader(reader: impl Read + Send + 'static, name: &str) -> Result<Self, LogError> {
        let mut log = Self {
            path: name.to_owned(),
            lines: Lines::new(Box::new(reader)),
            current: (0, 0),
            file_bytes: Arc::new(AtomicU64::new(0)),
            file_size: None,
            line: 0,
            last_t_s: f64::NEG_INFINITY,
            header: Vec::new(),
            truncated: false,
            done: false,
            pending: false,
            header_error: None,
        };
        let magic = matches!(log.read_line(), Ok(Some(text)) if text.trim_end() == MAGIC);
        if !magic {
            return Err(LogError::NotALog { path: log.path });
        }
        // Header: `# key: value` lines up to the first record; a line error there (a
        // line past the limit) is the first record's to report, and the header goes on.
        loop {
            let span = match log.next_line() {
                Ok(Some(span)) => span,
                Ok(None) => break,
                Err(e @ LogError::Line { .. }) => {
                    log.header_error.get_or_insert(e);
                    continue;
                }
                Err(e) => return Err(e),
            };
            let bytes = &log.lines.buf[span.0..span.1];
            if bytes.first() != Some(&b'#') {
                log.pending = true;
                break;
            }
            let text = String::from_utf8_lossy(&bytes[1..]);
            if let Some((k, v)) = text.split_once(':') {
                log.header.push((k.trim().to_owned(), v.trim().to_owned()));
            }
        }
        Ok(log)
    }

    /// The header value for `key`, if any.
    #[must_use]
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.header.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// The next whole line, without its line ending (`\n` or `\r\n`), as text.
    fn read_line(&mut self) -> Result<Option<&str>, LogError> {
        let Some((a, b)) = self.next_line()? else { return Ok(None) };
        std::str::from_utf8(&self.lines.buf[a..b]).map(Some).map_err(|e| LogError::Line {
            path: self.path.clone(),
            line: self.line,
            reason: LineError::NotUtf8(e.to_string()),
        })
    }

    /// Where the next whole line lies in the buffer, without its line ending; `None` at
    /// the end (or at a cut-off last line).
    fn next_line(&mut self) -> Result<Option<Span>, LogError> {
        if self.done {
            return Ok(None);
        }
        match self.lines.next() {
            Ok(Line::Whole((a, mut b))) => {
                self.line += 1;
                if b > a && self.lines.buf[b - 1] == b'\r' {
                    b -= 1;
                }
                self.current = (a, b);
                Ok(Some((a, b)))
            }
            Ok(Line::End) => {
                self.done = true;
                Ok(None)
            }
            Ok(Line::Cut) => {
                self.done = true;
                self.truncated = true;
                Ok(None)
            }
            Ok(Line::Long) => {
                self.line += 1;
                Err(LogError::Line {
                    path: self.path.clone(),
                    line: self.line,
                    reason: LineError::TooLong,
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
        if let Some(e) = self.header_error.take() {
            return Some(Err(e));
        }
        let (t_s, stream, payload) = loop {
            let span = if std::mem::take(&mut self.pending) {
                self.current
            } else {
                match self.next_line() {
                    Ok(Some(span)) => span,
                    Ok(None) => return None,
                    Err(e) => return Some(Err(e)),
                }
            };
            let bytes = &self.lines.buf[span.0..span.1];
            if bytes.is_empty() || bytes[0] == b'#' {
                continue;
            }
            let reason = match split_record(bytes) {
                Ok((t_s, _, _)) if t_s < self.last_t_s => {
                    LineError::Backwards { t_s, last_s: self.last_t_s }
                }
                Ok((t_s, stream, payload)) => {
                    self.last_t_s = t_s;
                    let at = |(a, b): Span| (span.0 + a, span.0 + b);
                    break (t_s, at(stream), at(payload));
                }
                // A line that is not text says so rather than what it lacks.
                Err(reason) => match std::str::from_utf8(bytes) {
                    Err(e) => LineError::NotUtf8(e.to_string()),
                    Ok(_) => reason,
                },
            };
            return Some(Err(LogError::Line { path: self.path.clone(), line: self.line, reason }));
        };
        // The time is ASCII, so the line is UTF-8 when its stream and payload are.
        let buf = &self.lines.buf;
        match (
            std::str::from_utf8(&buf[stream.0..stream.1]),
            std::str::from_utf8(&buf[payload.0..payload.1]),
        ) {
            (Ok(stream), Ok(payload)) => Some(Ok(Record { line: self.line, t_s, stream, payload })),
            (Err(e), _) | (_, Err(e)) => Some(Err(LogError::Line {
                path: self.path.clone(),
                line: self.line,
                reason: LineError::NotUtf8(e.to_string()),
            })),
        }
    }
}

/// One decoded record: (line, time, sample), or the error naming its line.
pub type Decoded = Result<(u64, f64, Sample), LogError>;

/// How many decoded records a [`DecodeAhead`] thread sends at once, and how many such
/// batches may wait.
const DECODE_BATCH: usize = 1024;
const DECODE_QUEUE: usize = 4;

/// A log read and decoded on its own thread, a few thousand records ahead of its reader:
/// the tracker runs on one core while the next records are parsed (and, for a `.gz`,
/// inflated) on another. The same records, in the same order, as
/// [`LogReader::next_sample`] gives; the thread ends with the log or when this is dropped.
pub struct DecodeAhead {
    batches: std::sync::mpsc::Receiver<Vec<Decoded>>,
    spent: std::sync::mpsc::SyncSender<Vec<Decoded>>,
    /// The current batch, reversed (taken from the back).
    batch: Vec<Decoded>,
    file_bytes: Arc<AtomicU64>,
    file_size: Option<u64>,
    truncated: Arc<std::sync::atomic::AtomicBool>,
}

impl DecodeAhead {
    /// The next record decoded, as [`LogReader::next_sample`].
    pub fn next_sample(&mut self) -> Option<Decoded> {
        if self.batch.is_empty() {
            let next = self.batches.recv().ok()?;
            let spent = std::mem::replace(&mut self.batch, next);
            let _ = self.spent.try_send(spent);
        }
        self.batch.pop()
    }

    /// As [`LogReader::position`] (the reading thread's, so a little ahead).
    #[must_use]
    pub fn position(&self) -> (u64, Option<u64>) {
        (self.file_bytes.load(Ordering::Relaxed), self.file_size)
    }

    /// As [`LogReader::truncated`], once the last record has been taken.
    #[must_use]
    pub fn truncated(&self) -> bool {
        self.truncated.load(Ordering::Acquire)
    }
}

impl LogReader {
    /// Read and decode the rest of the log on a thread of its own ([`DecodeAhead`]).
    pub fn decode_ahead(mut self) -> Result<DecodeAhead, LogError> {
        let (send, batches) = std::sync::mpsc::sync_channel(DECODE_QUEUE);
        let (spent, spent_rx) = std::sync::mpsc::sync_channel::<Vec<Decoded>>(DECODE_QUEUE + 2);
        let truncated = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let ahead = DecodeAhead {
            batches,
            spent,
            batch: Vec::new(),
            file_bytes: Arc::clone(&self.file_bytes),
            file_size: self.file_size,
            truncated: Arc::clone(&truncated),
        };
        let path = self.path.clone();
        std::thread::Builder::new()
            .name(format!("decode {path}"))
            .spawn(move || {
                loop {
                    let mut batch = spent_rx.try_recv().unwrap_or_default();
                    batch.clear();
                    batch.reserve(DECODE_BATCH);
                    while batch.len() < DECODE_BATCH {
                        match self.next_sample() {
                            Some(item) => batch.push(item),
                            None => break,
                        }
                    }
                    let last = batch.len() < DECODE_BATCH;
                    if last {
                        truncated.store(self.truncated, Ordering::Release);
                    }
                    batch.reverse();
                    if send.send(batch).is_err() || last {
                        return;
                    }
                }
            })
            .map_err(|source| LogError::Io { path, source })?;
        Ok(ahead)
    }
}

/// A byte range in the reader's line buffer.
type Span = (usize, usize);

/// `<t> <stream> <payload>`: the time and the byte ranges of stream and payload in `line`.
fn split_record(line: &[u8]) -> Result<(f64, Span, Span), LineError> {
    let lossy = |bytes: &[u8]| String::from_utf8_lossy(bytes).into_owned();
    let Some(k) = memchr::memchr(b' ', line) else {
        return Err(LineError::Shape(lossy(line)));
    };
    let t_text = &line[..k];
    let Some(t_s) = codec::parse_number_bytes(t_text) else {
        return Err(LineError::Time(lossy(t_text)));
    };
    let stream_start = k + 1;
    let rest = &line[stream_start..];
    let (stream_len, payload_start) = match memchr::memchr(b' ', rest) {
        Some(k) => (k, stream_start + k + 1),
        None => (rest.len(), line.len()),
    };
    if stream_len == 0 {
        return Err(LineError::NoStream);
    }
    Ok((t_s, (stream_start, stream_start + stream_len), (payload_start, line.len())))
}

enum Output {
    Plain(BufWriter<File>),
    Gzip(Box<flate2::write::GzEncoder<BufWriter<File>>>),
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
            Output::Gzip(Box::new(flate2::write::GzEncoder::new(
                buffered,
                flate2::Compression::fast(),
            )))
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
/// A `.tlog` as the text of a session log (what [`super::log::LogReader`] reads): every
/// frame as a `mavlink` record (hex; one that does not decode is counted where it is
/// read), and each IMU message of the first IMU type in the log (an autopilot streams one
/// per IMU) also as `gyro` (with its device time), `accel` and `mag` records, each
/// GPS_RAW_INT as the GGA it amounts to; times in seconds since the first frame's
/// receipt. A cut last frame is named in a comment.
#[must_use]
fn tlog_as_log(bytes: &[u8], name: &str) -> String {
    let mut out = format!("#sightline-log 1\n# source: MAVLink telemetry log {name}\n");
    let mut first_us = None;
    let mut text = String::new();
    let mut imu: Option<std::mem::Discriminant<mavlink::MavMessage>> = None;
    for frame in mavlink::tlog_frames(bytes) {
        let (us, frame) = match frame {
            Ok(f) => f,
            Err(e) => {
                let _ = writeln!(out, "# {e}");
                break;
            }
        };
        let t0 = *first_us.get_or_insert(us);
        let t_s = us.saturating_sub(t0) as f64 * 1e-6;
        let samples = mavlink::decode(frame).map_or_else(
            |_| Vec::new(),
            |(_, m)| {
                let s = mavlink::samples(t_s, &m);
                let kind = std::mem::discriminant(&m);
                if let Some(p) = mavlink::position(t_s, &m) {
                    vec![p]
                } else if s.is_empty() || *imu.get_or_insert(kind) != kind {
                    Vec::new()
                } else {
                    s
                }
            },
        );
        // Every frame as received, as the live link logs it; the IMU's and the GPS's also
        // as the samples they are.
        let _ = writeln!(out, "{t_s:.6} mavlink {}", mavlink::to_hex(frame));
        for s in &samples {
            text.clear();
            codec::encode(s, &mut text);
            let _ = writeln!(out, "{t_s:.6} {} {text}", codec::stream(s));
        }
    }
    out
}

/// What a log's header says of the display its rig had, where it says: the display's
/// attitude on the sensors and its field of view, the truth that `eval` and the viewer
/// turn the eye by. The simulator writes it as the `display` key, and a real rig's log may
/// carry it too; a log written before that key says it in the same fields of its `rig`
/// key (a simulated rig's parameters).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DisplayHeader {
    /// The display's attitude on the sensors (the profile's `[alignment]
    /// display_from_sensor_deg`): yaw, pitch, roll, degrees.
    #[serde(default)]
    pub display_from_sensor_deg: [f64; 3],
    /// Its horizontal field of view, degrees, where it is known.
    #[serde(default)]
    pub display_hfov_deg: Option<f64>,
}

impl DisplayHeader {
    /// The header key it is written under.
    pub const KEY: &str = "display";

    /// What `log`'s header says (the `display` key, else the `rig` key's fields); `None`
    /// where it says nothing of the display.
    #[must_use]
    pub fn of(log: &LogReader) -> Option<Self> {
        let text = log.meta(Self::KEY).or_else(|| log.meta("rig"))?;
        serde_json::from_str(text).ok()
    }

    /// The header as written (JSON).
    #[must_use]
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// `sensor_from_display`.
    #[must_use]
    pub fn sensor_from_display(&self) -> glam::DQuat {
        sightline_core::profile::Alignment { display_from_sensor_deg: self.display_from_sensor_deg }
            .sensor_from_display()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_tlog_becomes_a_log_of_every_frame_and_one_imus_samples() {
        let tlog = std::fs::read(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/mavlink/imu.tlog"
        ))
        .expect("fixture");
        let text = super::tlog_as_log(&tlog, "imu.tlog");
        assert_eq!(text.lines().filter(|l| l.contains(" gyro ")).count(), 200, "one IMU kept");
        assert_eq!(
            text.lines().filter(|l| l.contains(" mavlink ")).count(),
            203,
            "every frame kept as hex"
        );
    }
}
