//! The recorder: serial devices to a session log (`sightline record`).
//!
//! Lines from the device threads arrive slightly out of order (each thread stamps its
//! own line at reception); the device source holds them for
//! [`super::source::REORDER_S`] and hands them out in time order, so the log's times
//! never decrease.

use std::collections::VecDeque;
use std::path::Path;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use super::log::{LogError, LogWriter};
use super::serial::{DeviceConfig, DeviceStatus};
use super::source::{DeviceSource, LineWait, REORDER_S};

/// What the operator typed at the recorder (`sightline record` reads its standard input).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Command {
    /// An event to write now: its kind (`still`, `moving`, `turntable`, `sighting`,
    /// `note`) and arguments.
    Event {
        /// The event's kind.
        kind: &'static str,
        /// Its arguments (the turntable reading, the landmark id, the note's text).
        args: String,
    },
    /// Stop recording (`q`).
    Stop,
}

/// The recorder's commands, as its prompt shows them.
pub const COMMANDS_HELP: &str =
    "s still · m moving · t DEG turntable · g ID sighting · q stop · anything else a note";

impl Command {
    /// One typed line: `s` still, `m` moving, `t <deg>` a turntable step, `g <id>` a
    /// sighting, `q` stop, anything else a note with the line as its text (a `t`
    /// without a finite reading or a `g` without an id too, so nothing typed is lost).
    /// `None` for a blank line.
    #[must_use]
    pub fn parse(line: &str) -> Option<Self> {
        let line = line.trim();
        if line.is_empty() {
            return None;
        }
        let (word, rest) = line.split_once(char::is_whitespace).unwrap_or((line, ""));
        let rest = rest.trim();
        let event = |kind, args: &str| Some(Self::Event { kind, args: args.to_owned() });
        match word {
            "q" if rest.is_empty() => Some(Self::Stop),
            "s" if rest.is_empty() => event("still", ""),
            "m" if rest.is_empty() => event("moving", ""),
            "t" if rest.parse::<f64>().is_ok_and(f64::is_finite) => event("turntable", rest),
            "g" if !rest.is_empty() && !rest.contains(char::is_whitespace) => {
                event("sighting", rest)
            }
            _ => event("note", line),
        }
    }
}

/// What the recorder's input gives: typed lines, then its end.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Input {
    /// A line typed.
    Line(String),
    /// The input closed (Ctrl-D, or the parent process going away).
    End,
}

/// Standard input's lines on a channel, read by a thread of their own.
pub fn stdin_lines() -> std::io::Result<std::sync::mpsc::Receiver<Input>> {
    let (tx, rx) = std::sync::mpsc::sync_channel(64);
    std::thread::Builder::new().name("sightline-stdin".into()).spawn(move || {
        let mut line = String::new();
        loop {
            line.clear();
            match std::io::BufRead::read_line(&mut std::io::stdin().lock(), &mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    if tx.send(Input::Line(line.clone())).is_err() {
                        return;
                    }
                }
            }
        }
        let _ = tx.send(Input::End);
    })?;
    Ok(rx)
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

/// Record `devices` into `out` until `duration_s` has passed (if given), `q` is typed,
/// or — without a duration — the input ends. Each typed line on `input` is an event at
/// the moment it arrives ([`Command::parse`]), kept in time order with the devices'
/// lines; `echo` is told of each. `report` is called about once a second with the
/// devices' status and the session time.
pub fn record(
    devices: &[DeviceConfig],
    out: &Path,
    duration_s: Option<f64>,
    input: &Receiver<Input>,
    mut echo: impl FnMut(&str, &str, f64),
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
    // Events typed and not yet written: each waits for the device lines received before it.
    let mut events: VecDeque<(f64, &'static str, String)> = VecDeque::new();
    let (mut input_open, mut quit) = (true, false);
    loop {
        let now = source.now_s();
        while input_open
            && !quit
            && let Ok(typed) = input.try_recv()
        {
            match typed {
                Input::Line(line) => match Command::parse(&line) {
                    Some(Command::Event { kind, args }) => {
                        echo(kind, &args, now);
                        events.push_back((now, kind, args));
                    }
                    Some(Command::Stop) => quit = true,
                    None => {}
                },
                Input::End => input_open = false,
            }
        }
        // Without a duration, the end of the input ends the recording (as Ctrl-D does).
        let ended = !input_open && duration_s.is_none();
        if quit || ended || duration_s.is_some_and(|d| now >= d) {
            break;
        }
        // Every line received up to here has been handed out once the source is idle.
        let ready = now - REORDER_S;
        match source.next_line(Instant::now() + Duration::from_millis(10)) {
            LineWait::Line(line) => {
                records += write_events(&mut writer, &mut events, line.t_s)?;
                writer.write(line.t_s, line.stream, &line.payload)?;
                records += 1;
            }
            LineWait::Idle => records += write_events(&mut writer, &mut events, ready)?,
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
        records += write_events(&mut writer, &mut events, line.t_s)?;
        writer.write(line.t_s, line.stream, &line.payload)?;
        records += 1;
    }
    records += write_events(&mut writer, &mut events, f64::INFINITY)?;
    writer.finish()?;
    Ok(RecordSummary { records, duration_s, devices: devices_status })
}

/// Write the events typed at or before `t_s`; returns how many.
fn write_events(
    writer: &mut LogWriter,
    events: &mut VecDeque<(f64, &'static str, String)>,
    t_s: f64,
) -> Result<u64, LogError> {
    let mut n = 0;
    while events.front().is_some_and(|e| e.0 <= t_s) {
        if let Some((t, kind, args)) = events.pop_front() {
            let payload = if args.is_empty() { kind.to_owned() } else { format!("{kind} {args}") };
            writer.write(t, "event", &payload)?;
            n += 1;
        }
    }
    Ok(n)
}

/// The events a [`Recording`] is sent (the viewer's calibration captures): source time,
/// kind and arguments.
pub type RecordedEvent = (f64, String, String);

/// Events waiting for a [`Recording`] at most; more are dropped and counted.
pub const EVENT_QUEUE: usize = 256;

/// A source whose every sample is also written to a session log as it is handed out
/// (`view --record FILE`), with events sent on its channel (the panel's calibration
/// captures) written in time order among them. Devices' samples are written as their
/// lines were read ([`super::source::Source::last_raw`]); others (the simulated rig, a
/// log) as decoded, through the log codec's round trip. A write error stops the recording, never the source; [`Source::describe`]
/// names it.
pub struct Recording {
    inner: Box<dyn super::source::Source>,
    writer: Option<LogWriter>,
    path: String,
    events: Receiver<RecordedEvent>,
    last_t_s: f64,
    records: u64,
    failed: Option<String>,
}

impl Recording {
    /// Record `inner` into `out`; events arrive on the returned sender.
    pub fn start(
        inner: Box<dyn super::source::Source>,
        out: &Path,
    ) -> Result<(Self, std::sync::mpsc::SyncSender<RecordedEvent>), LogError> {
        let source = inner.describe();
        let writer =
            LogWriter::create(out, &[("source", "sightline view --record"), ("devices", &source)])?;
        let (tx, events) = std::sync::mpsc::sync_channel(EVENT_QUEUE);
        let path = out.display().to_string();
        let rec = Self {
            inner,
            writer: Some(writer),
            path,
            events,
            last_t_s: 0.0,
            records: 0,
            failed: None,
        };
        Ok((rec, tx))
    }

    fn write(&mut self, f: impl FnOnce(&mut LogWriter) -> Result<(), LogError>) {
        if let Some(w) = self.writer.as_mut()
            && let Err(e) = f(w)
        {
            self.failed = Some(e.to_string());
            self.writer = None;
        }
    }

    /// Write the events sent so far, at their time or the last sample's, whichever is later.
    fn write_events(&mut self) {
        while let Ok((t_s, kind, args)) = self.events.try_recv() {
            let t_s = t_s.max(self.last_t_s);
            let payload = if args.is_empty() { kind } else { format!("{kind} {args}") };
            self.write(|w| w.write(t_s, "event", &payload));
            self.last_t_s = t_s;
            self.records += 1;
        }
    }
}

impl super::source::Source for Recording {
    fn next_sample(&mut self, deadline: Instant) -> super::source::Next {
        let next = self.inner.next_sample(deadline);
        self.write_events();
        match &next {
            super::source::Next::Sample(timed) => {
                self.last_t_s = self.last_t_s.max(timed.t_s);
                let t_s = self.last_t_s;
                // A device's line as read, where the source has it; else the sample (a copy
                // only where its time had to be held back to the last one written).
                let written = match (self.inner.last_raw(), self.writer.as_mut()) {
                    (_, None) => Ok(()),
                    (Some((stream, payload)), Some(w)) => w.write(t_s, stream, payload),
                    (None, Some(w)) if timed.t_s >= t_s => w.write_sample(timed),
                    (None, Some(w)) => w.write_sample(&super::Timed { t_s, ..timed.clone() }),
                };
                if let Err(e) = written {
                    self.failed = Some(e.to_string());
                    self.writer = None;
                }
                self.records += 1;
            }
            _ => self.write(LogWriter::flush_if_due),
        }
        next
    }

    fn describe(&self) -> String {
        let inner = self.inner.describe();
        match &self.failed {
            Some(e) => format!("{inner}; recording to {} stopped: {e}", self.path),
            None => format!("{inner}; recording to {} ({} records)", self.path, self.records),
        }
    }
}

impl Drop for Recording {
    fn drop(&mut self) {
        self.write_events();
        if let Some(w) = self.writer.take() {
            let _ = w.finish();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Command;

    fn event(kind: &'static str, args: &str) -> Command {
        Command::Event { kind, args: args.to_owned() }
    }

    #[test]
    fn typed_lines_become_events() {
        assert_eq!(Command::parse("s\n"), Some(event("still", "")));
        assert_eq!(Command::parse(" m "), Some(event("moving", "")));
        assert_eq!(Command::parse("t -12.5"), Some(event("turntable", "-12.5")));
        assert_eq!(Command::parse("g hrl-tower"), Some(event("sighting", "hrl-tower")));
        assert_eq!(Command::parse("q"), Some(Command::Stop));
        assert_eq!(Command::parse("   "), None);
        // Nothing typed is lost: what is not a command is a note.
        assert_eq!(Command::parse("t nan"), Some(event("note", "t nan")));
        assert_eq!(Command::parse("t"), Some(event("note", "t")));
        assert_eq!(Command::parse("g two words"), Some(event("note", "g two words")));
        assert_eq!(Command::parse("quit now"), Some(event("note", "quit now")));
        assert_eq!(Command::parse("wind picked up"), Some(event("note", "wind picked up")));
    }
}
