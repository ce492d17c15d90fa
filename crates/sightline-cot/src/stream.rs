//! TAK's XML streaming on TCP: events back to back (each with or without its XML
//! declaration, newlines or nothing between), cut at each `</event>`. Linear in what
//! arrives, and never holding more than [`MAX_EVENT_BYTES`] waiting for an end.

/// The largest event accepted, bytes (issue 18: 64 KiB). A TAK event is a few hundred
/// bytes; one with a drawing or an attachment's description a few kilobytes.
pub const MAX_EVENT_BYTES: usize = 64 * 1024;

const END: &[u8] = b"</event>";
const START: &[u8] = b"<event";

/// Cuts a byte stream into events. What cannot be an event — more than
/// [`MAX_EVENT_BYTES`] without an end — is dropped up to the next `<event` and counted.
#[derive(Debug, Default)]
pub struct Framer {
    buf: Vec<u8>,
    /// Bytes dropped as oversized (or garbage before an event), since the start.
    pub dropped_bytes: u64,
    /// Oversized events dropped, since the start.
    pub oversized: u64,
}

impl Framer {
    /// Add what arrived; call [`Self::next_event`] until it gives `None`.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next whole event's bytes, from its `<event` to its `</event>` (declarations
    /// and whatever else lies between events are dropped).
    pub fn next_event(&mut self) -> Option<Vec<u8>> {
        loop {
            let Some(end) = memchr::memmem::find(&self.buf, END) else {
                self.bound();
                return None;
            };
            let stop = end + END.len();
            // The event this end closes begins at the last `<event` before it (a start
            // cut off by a broken sender is left behind with what precedes it).
            let Some(open) = memchr::memmem::rfind(&self.buf[..end], START) else {
                // An end without a start: the tail of an event dropped as oversized.
                self.drop_front(stop);
                continue;
            };
            self.drop_front(open);
            let len = stop - open;
            if len > MAX_EVENT_BYTES {
                self.oversized += 1;
                self.drop_front(len);
                continue;
            }
            let event = self.buf[..len].to_vec();
            self.buf.drain(..len);
            return Some(event);
        }
    }

    /// With no end in the buffer, keep it within [`MAX_EVENT_BYTES`]: only from the last
    /// `<event` (an event still arriving) when that fits, else only the few bytes that
    /// could begin one. An event whose start is dropped is counted as oversized.
    fn bound(&mut self) {
        if self.buf.len() <= MAX_EVENT_BYTES {
            return;
        }
        let first = memchr::memmem::find(&self.buf, START);
        let keep = match memchr::memmem::rfind(&self.buf, START) {
            Some(last) if self.buf.len() - last <= MAX_EVENT_BYTES => last,
            _ => self.buf.len() - (START.len() - 1),
        };
        if first.is_some_and(|f| f < keep) {
            self.oversized += 1;
        }
        self.drop_front(keep);
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.buf.len());
        self.dropped_bytes += n as u64;
        self.buf.drain(..n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const E: &str = "<event uid='a'><point/></event>";

    #[test]
    fn events_are_cut_wherever_the_reads_split_them() {
        let stream = format!(
            "<?xml version='1.0'?>{E}\n{E}<?xml version=\"1.0\" standalone=\"yes\"?>\r\n{E}"
        );
        for chunk in [1, 3, 7, 1000] {
            let mut f = Framer::default();
            let mut got = Vec::new();
            for c in stream.as_bytes().chunks(chunk) {
                f.push(c);
                while let Some(e) = f.next_event() {
                    got.push(String::from_utf8(e).expect("utf8"));
                }
            }
            assert_eq!(got, [E, E, E], "chunks of {chunk}");
            assert_eq!(f.oversized, 0);
        }
    }

    #[test]
    fn an_endless_event_is_dropped_and_the_stream_goes_on() {
        let mut f = Framer::default();
        // (After whitespace: the drop must not keep its own start.)
        f.push(b"\n  <event uid='huge'>");
        for _ in 0..100 {
            f.push(&[b'x'; 1024]);
            assert!(f.next_event().is_none());
        }
        assert_eq!(f.oversized, 1);
        // Its end arrives: dropped with it, not taken for an event.
        f.push(b"xxxx</event>");
        assert!(f.next_event().is_none());
        f.push(E.as_bytes());
        assert_eq!(f.next_event().as_deref(), Some(E.as_bytes()));
        assert!(f.buf.len() < MAX_EVENT_BYTES);
    }

    #[test]
    fn junk_and_broken_starts_do_not_cost_the_good_event_after_them() {
        let good = format!("<event uid='good'>{}</event>", "y".repeat(30_000));
        // 40 kB of junk, then the event, in 1.4 kB reads: the buffer passes 64 KiB
        // before the event's end arrives.
        let mut f = Framer::default();
        let mut stream = "j".repeat(40_000).into_bytes();
        stream.extend_from_slice(good.as_bytes());
        let mut got = Vec::new();
        for c in stream.chunks(1400) {
            f.push(c);
            got.extend(f.next_event());
        }
        assert_eq!(got, [good.as_bytes()]);
        assert_eq!(f.oversized, 0);
        // A declaration and a start cut off, then a whole event.
        let mut f = Framer::default();
        f.push(format!("<?xml version='1.0'?><event uid='cut'<?xml version='1.0'?>{E}").as_bytes());
        assert_eq!(f.next_event().as_deref(), Some(E.as_bytes()));
    }

    #[test]
    fn an_endless_run_of_starts_stays_bounded() {
        let mut f = Framer::default();
        let chunk = "<event".repeat(16 * 1024 / 6);
        for _ in 0..200 {
            f.push(chunk.as_bytes());
            assert!(f.next_event().is_none());
            assert!(f.buf.len() <= MAX_EVENT_BYTES, "{}", f.buf.len());
        }
        f.push(E.as_bytes());
        assert_eq!(f.next_event().as_deref(), Some(E.as_bytes()));
    }
}
