//! TAK's XML streaming on TCP: events back to back (each with or without its XML
//! declaration, newlines or nothing between), cut at each `</event>`.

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

    /// The next whole event's bytes (from its `<?xml` or `<event` to its `</event>`).
    pub fn next_event(&mut self) -> Option<Vec<u8>> {
        loop {
            let Some(end) = memchr::memmem::find(&self.buf, END) else {
                if self.buf.len() > MAX_EVENT_BYTES {
                    // No end in sight: drop it all but what could begin the next event.
                    self.oversized += 1;
                    let after_start = memchr::memmem::find(&self.buf, START).map_or(0, |i| i + 1);
                    let keep_from = self.resync_from(after_start);
                    self.drop_front(keep_from);
                }
                return None;
            };
            let stop = end + END.len();
            // Where this event begins: its `<event`, or the declaration just before it.
            let Some(open) = memchr::memmem::rfind(&self.buf[..end], START) else {
                // An end without a start: the tail of an event dropped as oversized.
                self.drop_front(stop);
                continue;
            };
            let begin = memchr::memmem::rfind(&self.buf[..open], b"<?xml").unwrap_or(open);
            if stop - begin > MAX_EVENT_BYTES {
                self.oversized += 1;
                self.drop_front(stop);
                continue;
            }
            let event = self.buf[begin..stop].to_vec();
            self.dropped_bytes +=
                self.buf[..begin].iter().filter(|b| !b.is_ascii_whitespace()).count() as u64;
            self.buf.drain(..stop);
            return Some(event);
        }
    }

    /// Where the first `<event` at or after `from` is (the buffer's end if none, less
    /// what could be the start of one split across reads).
    fn resync_from(&self, from: usize) -> usize {
        let from = from.min(self.buf.len());
        memchr::memmem::find(&self.buf[from..], START)
            .map_or(self.buf.len().saturating_sub(START.len()), |i| from + i)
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
            assert_eq!(got.len(), 3, "chunks of {chunk}: {got:?}");
            assert!(
                got.iter().all(|g| g.trim_start().starts_with("<?xml") || g.starts_with("<event"))
            );
            assert!(got.iter().all(|g| g.ends_with("</event>")));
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
}
