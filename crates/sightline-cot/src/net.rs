//! The links CoT travels on (`--cot URL`, repeatable): TAK's situational-awareness
//! multicast (`udp://239.2.3.1:6969`), unicast UDP to one peer (`udp://HOST:4242`, ATAK's
//! unicast input; `?listen=PORT` where ours differs), and a TAK server's streaming port,
//! plain (`tcp://HOST:8087`) or TLS with a client certificate (`tls://HOST:8089`, see
//! [`super::tls`]). Blocking sockets on named threads; what arrives comes out of one
//! bounded channel, what goes out waits in a bounded queue per link (dropped, and
//! counted, when a link cannot keep up), so the frame loop never waits on the network.
//!
//! Guards (issue 18, item 5): an event over [`MAX_EVENT_BYTES`] is dropped; each sender
//! may send [`SENDER_RATE_HZ`] events a second on average, [`SENDER_BURST`] at once (a
//! member's position goes out at 1 Hz, ATAK's at most every 2 s; markers now and then)
//! for each uid, on UDP each source address [`ADDRESS_RATE_HZ`] before its datagrams are
//! parsed, and a link as a whole [`LINK_RATE_HZ`] (a busy TAK server's relay; on UDP
//! only events that parse count against it); malformed XML is dropped; a multicast link hears only its group (its socket is bound to the group's
//! address, so datagrams to the port from elsewhere are not delivered), a unicast link
//! only its peer's address, and a TCP or TLS link only its server. Every drop is counted
//! in [`Stats`], none stops a link; a link's failures (refused, a certificate rejected)
//! are printed once each and kept in [`Stats::problems`].

use std::collections::HashMap;
use std::io::{Read as _, Write as _};
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, TcpStream, ToSocketAddrs as _, UdpSocket};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::tls::TlsClient;
use super::{CotEvent, Framer, MAX_EVENT_BYTES};

/// Each sender's sustained rate, events per second.
pub const SENDER_RATE_HZ: f64 = 10.0;
/// Each sender's burst, events.
pub const SENDER_BURST: f64 = 20.0;
/// On UDP, each source address's sustained rate, all its uids together, events per
/// second (a Sightline sends its position up to 5 Hz, each of its marks every 5 s, its
/// crossings together every 5 s), and its burst.
pub const ADDRESS_RATE_HZ: f64 = 50.0;
/// See [`ADDRESS_RATE_HZ`].
pub const ADDRESS_BURST: f64 = 100.0;
/// A whole link's sustained rate, events per second (its burst: one second of it).
pub const LINK_RATE_HZ: f64 = 500.0;
/// Senders remembered for their rate (the least recent forgotten beyond).
const MAX_SENDERS: usize = 4096;
/// Events waiting to be taken, all links together.
const INBOX: usize = 1024;
/// Events waiting to go out, per link.
const OUTBOX: usize = 64;

/// Where CoT goes and comes from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// A multicast group and port (`udp://239.2.3.1:6969`).
    Multicast(SocketAddrV4),
    /// One peer over unicast UDP (`udp://HOST:PORT[?listen=PORT]`): sent to `peer`, heard
    /// on `listen` (by default the same port, ATAK's convention) from `peer`'s address only.
    Unicast {
        /// Where events go.
        peer: SocketAddrV4,
        /// Our port.
        listen: u16,
    },
    /// A TAK server's plain TCP streaming port (`tcp://HOST:8087`).
    Tcp {
        /// Host name or address.
        host: String,
        /// Port.
        port: u16,
    },
    /// A TAK server's TLS streaming port (`tls://HOST:8089`), with `--cot-cert`.
    Tls {
        /// Host name or address (checked against the server's certificate).
        host: String,
        /// Port.
        port: u16,
    },
}

impl FromStr for Endpoint {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (scheme, rest) = s.split_once("://").ok_or_else(|| {
            format!("{s:?}: expected udp://GROUP:PORT, udp://HOST:PORT, tcp://HOST:PORT or tls://HOST:PORT")
        })?;
        let (rest, query) = rest.split_once('?').map_or((rest, None), |(r, q)| (r, Some(q)));
        let (host, port) = rest
            .rsplit_once(':')
            .and_then(|(h, p)| Some((h, p.parse::<u16>().ok().filter(|&p| p > 0)?)))
            .ok_or_else(|| format!("{s:?}: no HOST:PORT after {scheme}://"))?;
        let listen = match query {
            None => None,
            Some(q) if scheme == "udp" => Some(
                q.strip_prefix("listen=")
                    .and_then(|p| p.parse::<u16>().ok().filter(|&p| p > 0))
                    .ok_or_else(|| format!("{s:?}: ?{q}: expected ?listen=PORT"))?,
            ),
            Some(q) => return Err(format!("{s:?}: ?{q}: {scheme}:// takes no options")),
        };
        match scheme {
            "udp" => {
                let ip: Ipv4Addr =
                    host.parse().map_err(|_| format!("{s:?}: {host} is not an IPv4 address"))?;
                if ip.is_multicast() {
                    if listen.is_some() {
                        return Err(format!("{s:?}: a multicast group listens on its own port"));
                    }
                    Ok(Self::Multicast(SocketAddrV4::new(ip, port)))
                } else if ip.is_unspecified() || ip.is_broadcast() {
                    Err(format!("{s:?}: {ip} is not one peer (TAK's multicast is 239.2.3.1:6969)"))
                } else {
                    Ok(Self::Unicast {
                        peer: SocketAddrV4::new(ip, port),
                        listen: listen.unwrap_or(port),
                    })
                }
            }
            "tcp" => Ok(Self::Tcp { host: host.to_owned(), port }),
            "tls" | "ssl" => Ok(Self::Tls { host: host.to_owned(), port }),
            other => Err(format!("{s:?}: {other}:// is not udp://, tcp:// or tls://")),
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Multicast(a) => write!(f, "udp://{a}"),
            Self::Unicast { peer, listen } if *listen == peer.port() => write!(f, "udp://{peer}"),
            Self::Unicast { peer, listen } => write!(f, "udp://{peer}?listen={listen}"),
            Self::Tcp { host, port } => write!(f, "tcp://{host}:{port}"),
            Self::Tls { host, port } => write!(f, "tls://{host}:{port}"),
        }
    }
}

/// What the links have done, since they started.
#[derive(Debug, Default)]
pub struct Stats {
    /// Events passed on.
    pub received: AtomicU64,
    /// Dropped: not a CoT event (broken XML, a missing part).
    pub malformed: AtomicU64,
    /// Dropped: over [`MAX_EVENT_BYTES`].
    pub oversized: AtomicU64,
    /// Dropped: a sender (or the link) over its rate.
    pub rate_limited: AtomicU64,
    /// Dropped: the inbox was full (nobody is taking events).
    pub inbox_full: AtomicU64,
    /// Events sent.
    pub sent: AtomicU64,
    /// Events not sent (a link down, its queue full, a socket error).
    pub unsent: AtomicU64,
    /// What went wrong on the links, each once (`tls://…: the server's certificate …`).
    pub problems: Mutex<Vec<String>>,
}

impl Stats {
    /// Note a link's failure: printed and kept the first time, ignored after (a server
    /// that refuses us is retried every 30 s, and says the same each time).
    fn problem(&self, link: &str, what: &str) {
        let line = format!("{link}: {what}");
        let Ok(mut seen) = self.problems.lock() else { return };
        if seen.len() < 64 && !seen.contains(&line) {
            eprintln!("sightline: cot: {line}");
            seen.push(line);
        }
    }

    /// The counts, in one line.
    #[must_use]
    pub fn summary(&self) -> String {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        format!(
            "{} received, {} malformed, {} oversized, {} over rate, {} unread; {} sent, {} unsent",
            g(&self.received),
            g(&self.malformed),
            g(&self.oversized),
            g(&self.rate_limited),
            g(&self.inbox_full),
            g(&self.sent),
            g(&self.unsent)
        )
    }
}

/// One event as received.
#[derive(Clone, Debug)]
pub struct Received {
    /// The event.
    pub event: CotEvent,
    /// Who sent it (the datagram's source, or the server).
    pub from: String,
}

/// A token bucket.
#[derive(Clone, Copy, Debug)]
struct Bucket {
    tokens: f64,
    at: Instant,
}

impl Bucket {
    fn take(&mut self, now: Instant, rate_hz: f64, burst: f64) -> bool {
        self.tokens =
            (self.tokens + now.duration_since(self.at).as_secs_f64() * rate_hz).min(burst);
        self.at = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// Rates per sender and for the link; parsing; the inbox.
struct Gate {
    senders: HashMap<String, Bucket>,
    link: Bucket,
    inbox: SyncSender<Received>,
    stats: Arc<Stats>,
    /// Events with this uid are our own, heard back (multicast loops them): not passed on.
    own_uid: String,
    /// Whether the link is a server's stream, relaying many members from one address
    /// (TCP, TLS), rather than datagrams, each from its member's own address.
    relay: bool,
}

impl Gate {
    fn new(inbox: SyncSender<Received>, stats: Arc<Stats>, own_uid: String, relay: bool) -> Self {
        let link = Bucket { tokens: LINK_RATE_HZ, at: Instant::now() };
        Self { senders: HashMap::new(), link, inbox, stats, own_uid, relay }
    }

    /// One event's bytes from `sender` (an address). Each uid a sender sends is rated
    /// ([`SENDER_RATE_HZ`]) once parsed. On UDP the address itself is rated first, before
    /// its bytes are parsed ([`ADDRESS_RATE_HZ`]), so neither junk nor a new uid in every
    /// datagram gets one socket far, and only events that parse count against the link,
    /// so a flood of junk does not crowd the others out. A server's stream is one address
    /// for everybody: the link's rate holds it as a whole.
    fn admit(&mut self, bytes: &[u8], sender: &str) {
        let now = Instant::now();
        if self.relay && !self.link.take(now, LINK_RATE_HZ, LINK_RATE_HZ) {
            self.stats.rate_limited.fetch_add(1, Ordering::Relaxed);
            return;
        }
        if !self.relay && !self.may(sender.to_owned(), now, ADDRESS_RATE_HZ, ADDRESS_BURST) {
            return;
        }
        if bytes.len() > MAX_EVENT_BYTES {
            self.stats.oversized.fetch_add(1, Ordering::Relaxed);
            return;
        }
        let Ok(event) = CotEvent::parse(bytes, sender) else {
            self.stats.malformed.fetch_add(1, Ordering::Relaxed);
            return;
        };
        if event.uid == self.own_uid {
            return;
        }
        if !self.may(format!("{sender} {}", event.uid), now, SENDER_RATE_HZ, SENDER_BURST) {
            return;
        }
        if !self.relay && !self.link.take(now, LINK_RATE_HZ, LINK_RATE_HZ) {
            self.stats.rate_limited.fetch_add(1, Ordering::Relaxed);
            return;
        }
        // Counted before it can be taken, so the counts never lag what was taken.
        self.stats.received.fetch_add(1, Ordering::Relaxed);
        if self.inbox.try_send(Received { event, from: sender.to_owned() }).is_err() {
            self.stats.received.fetch_sub(1, Ordering::Relaxed);
            self.stats.inbox_full.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Whether the sender `key` is within `rate_hz` and `burst` (counted where not).
    fn may(&mut self, key: String, now: Instant, rate_hz: f64, burst: f64) -> bool {
        if self.senders.len() >= MAX_SENDERS && !self.senders.contains_key(&key) {
            // Forget the quietest (fullest bucket, longest ago): a flood of new senders
            // cannot grow the table.
            if let Some(k) = self.senders.iter().min_by_key(|(_, b)| b.at).map(|(k, _)| k.clone()) {
                self.senders.remove(&k);
            }
        }
        let bucket = self.senders.entry(key).or_insert(Bucket { tokens: burst, at: now });
        let ok = bucket.take(now, rate_hz, burst);
        if !ok {
            self.stats.rate_limited.fetch_add(1, Ordering::Relaxed);
        }
        ok
    }
}

/// The running links: events in from all, events out to all.
pub struct CotLinks {
    inbox: Receiver<Received>,
    outboxes: Vec<SyncSender<Arc<String>>>,
    /// What they have done.
    pub stats: Arc<Stats>,
    stop: Arc<AtomicBool>,
    /// The endpoints, as given.
    pub endpoints: Vec<Endpoint>,
}

impl std::fmt::Debug for CotLinks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CotLinks").field("endpoints", &self.endpoints).finish_non_exhaustive()
    }
}

impl CotLinks {
    /// Open every endpoint. A UDP socket that cannot be opened (no such interface, the
    /// port taken) is an error now, naming it; a TCP or TLS server that is not up yet, or
    /// refuses us, is retried in the background (every 1 s, then up to every 30 s).
    /// `tls://` endpoints need `tls`. `own_uid`'s events heard back are not passed on.
    pub fn open(
        endpoints: &[Endpoint],
        tls: Option<&TlsClient>,
        own_uid: &str,
    ) -> Result<Self, String> {
        let (inbox_tx, inbox) = sync_channel(INBOX);
        let stats = Arc::new(Stats::default());
        let stop = Arc::new(AtomicBool::new(false));
        let mut outboxes = Vec::new();
        for e in endpoints {
            let (out_tx, out_rx) = sync_channel::<Arc<String>>(OUTBOX);
            let relay = matches!(e, Endpoint::Tcp { .. } | Endpoint::Tls { .. });
            let gate = Gate::new(inbox_tx.clone(), stats.clone(), own_uid.to_owned(), relay);
            match e {
                Endpoint::Multicast(group) => {
                    spawn_multicast(*group, gate, out_rx, stop.clone())
                        .map_err(|err| format!("{e}: {err}"))?;
                }
                Endpoint::Unicast { peer, listen } => {
                    spawn_unicast(*peer, *listen, gate, out_rx, stop.clone())
                        .map_err(|err| format!("{e}: {err}"))?;
                }
                Endpoint::Tcp { host, port } => {
                    spawn_stream(host.clone(), *port, None, gate, out_rx, stop.clone())
                        .map_err(|err| format!("{e}: {err}"))?;
                }
                Endpoint::Tls { host, port } => {
                    let tls = tls.ok_or_else(|| {
                        format!("{e}: a TAK server's TLS port needs our certificate (--cot-cert FILE.p12)")
                    })?;
                    // A host no certificate can name is said now, not retried for ever.
                    tls.connect(host).map_err(|err| format!("{e}: {err}"))?;
                    spawn_stream(
                        host.clone(),
                        *port,
                        Some(tls.clone()),
                        gate,
                        out_rx,
                        stop.clone(),
                    )
                    .map_err(|err| format!("{e}: {err}"))?;
                }
            }
            outboxes.push(out_tx);
        }
        Ok(Self { inbox, outboxes, stats, stop, endpoints: endpoints.to_vec() })
    }

    /// Every event received since the last call.
    pub fn drain(&self) -> impl Iterator<Item = Received> + '_ {
        self.inbox.try_iter()
    }

    /// An event received, waiting up to `timeout` for one.
    #[must_use]
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Received> {
        self.inbox.recv_timeout(timeout).ok()
    }

    /// Send `event` on every link (queued; dropped and counted where a queue is full).
    pub fn send(&self, event: &CotEvent) {
        let xml = Arc::new(event.to_xml());
        for out in &self.outboxes {
            match out.try_send(xml.clone()) {
                Ok(()) => {}
                Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                    self.stats.unsent.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }
}

impl Drop for CotLinks {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// How long a blocking read waits before looking at the stop flag.
const POLL: Duration = Duration::from_millis(200);

fn spawn_multicast(
    group: SocketAddrV4,
    gate: Gate,
    outbox: Receiver<Arc<String>>,
    stop: Arc<AtomicBool>,
) -> std::io::Result<()> {
    use socket2::{Domain, Protocol, Socket, Type};
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP))?;
    // Other TAK clients on this machine listen on the same group and port.
    socket.set_reuse_address(true)?;
    // Bound to the group's address: only datagrams sent to the group arrive.
    socket.bind(&SocketAddr::V4(group).into())?;
    socket.join_multicast_v4(group.ip(), &Ipv4Addr::UNSPECIFIED)?;
    socket.set_read_timeout(Some(POLL))?;
    let rx: UdpSocket = socket.into();
    let tx = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0))?;
    // Our own events loop back (two Sightlines on one machine hear each other), and go
    // no further than the local network.
    tx.set_multicast_loop_v4(true)?;
    tx.set_multicast_ttl_v4(1)?;
    let link = Datagrams { name: format!("udp://{group}"), rx, tx, to: group, only_from: None };
    link.spawn(gate, outbox, stop)
}

/// A datagram link's sockets: heard on `rx` (from `only_from` alone, where given), sent
/// from `tx` to `to`.
struct Datagrams {
    name: String,
    rx: UdpSocket,
    tx: UdpSocket,
    to: SocketAddrV4,
    only_from: Option<Ipv4Addr>,
}

impl Datagrams {
    fn spawn(
        self,
        mut gate: Gate,
        outbox: Receiver<Arc<String>>,
        stop: Arc<AtomicBool>,
    ) -> std::io::Result<()> {
        let Self { name, rx, tx, to, only_from } = self;
        let stats = gate.stats.clone();
        let stop_rx = stop.clone();
        std::thread::Builder::new().name(format!("cot-rx {name}")).spawn(move || {
            let mut buf = vec![0u8; MAX_EVENT_BYTES + 1];
            while !stop_rx.load(Ordering::Relaxed) {
                match rx.recv_from(&mut buf) {
                    Ok((n, from)) => {
                        if only_from.is_none_or(|ip| from.ip() == std::net::IpAddr::V4(ip)) {
                            gate.admit(&buf[..n], &from.to_string());
                        }
                    }
                    Err(e) if idle(&e) => {}
                    // (A unicast peer not up yet answers with ICMP, read here as refused.)
                    Err(_) => std::thread::sleep(POLL),
                }
            }
        })?;
        std::thread::Builder::new().name(format!("cot-tx {name}")).spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let Ok(xml) = outbox.recv_timeout(POLL) else { continue };
                let c = if tx.send_to(xml.as_bytes(), to).is_ok() {
                    &stats.sent
                } else {
                    &stats.unsent
                };
                c.fetch_add(1, Ordering::Relaxed);
            }
        })?;
        Ok(())
    }
}

/// A read that found nothing in its time, rather than a broken link.
fn idle(e: &std::io::Error) -> bool {
    matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut)
}

fn spawn_unicast(
    peer: SocketAddrV4,
    listen: u16,
    gate: Gate,
    outbox: Receiver<Arc<String>>,
    stop: Arc<AtomicBool>,
) -> std::io::Result<()> {
    // A peer on this machine is heard on loopback only; another, on every interface.
    let local = if peer.ip().is_loopback() { Ipv4Addr::LOCALHOST } else { Ipv4Addr::UNSPECIFIED };
    let rx = UdpSocket::bind((local, listen))?;
    rx.set_read_timeout(Some(POLL))?;
    // Sent from the port we listen on, so the peer's replies to its source reach us.
    let tx = rx.try_clone()?;
    let link =
        Datagrams { name: format!("udp://{peer}"), rx, tx, to: peer, only_from: Some(*peer.ip()) };
    link.spawn(gate, outbox, stop)
}

/// How long a stream link's read waits before it sends what is queued (the most an
/// event waits to go out).
const STREAM_POLL: Duration = Duration::from_millis(50);

/// A server's stream, plain or TLS.
trait Stream: std::io::Read + std::io::Write + Send {}
impl<T: std::io::Read + std::io::Write + Send> Stream for T {}

/// Connect to `host:port` (every address the name has — `localhost`: ::1, then
/// 127.0.0.1 — in turn), and over TLS complete the handshake.
fn connect(
    host: &str,
    port: u16,
    tls: Option<&TlsClient>,
    stop: &AtomicBool,
) -> Result<(Box<dyn Stream>, String), String> {
    let addrs = (host, port).to_socket_addrs().map_err(|e| format!("{host}: {e}"))?;
    let mut last = format!("{host}: no address");
    let mut stream = None;
    for a in addrs {
        match TcpStream::connect_timeout(&a, Duration::from_secs(5)) {
            Ok(s) => {
                stream = Some(s);
                break;
            }
            Err(e) => last = format!("{a}: {e}"),
        }
    }
    let mut tcp = stream.ok_or(last)?;
    let from = tcp.peer_addr().map_or_else(|_| format!("{host}:{port}"), |a| a.to_string());
    // A server that stops reading cannot hold our sender for long.
    let _ = tcp.set_write_timeout(Some(Duration::from_secs(2)));
    let _ = tcp.set_nodelay(true);
    let Some(tls) = tls else {
        let _ = tcp.set_read_timeout(Some(STREAM_POLL));
        return Ok((Box::new(tcp), from));
    };
    let mut conn = tls.connect(host)?;
    // The whole handshake within its deadline: a server that trickles bytes cannot hold
    // the link (nor the stop flag) for longer.
    let _ = tcp.set_read_timeout(Some(POLL));
    let deadline = Instant::now() + Duration::from_secs(10);
    while conn.is_handshaking() {
        match conn.complete_io(&mut tcp) {
            Ok(_) => {}
            Err(e) if idle(&e) => {}
            Err(e) => return Err(format!("TLS handshake: {e}")),
        }
        if stop.load(Ordering::Relaxed) {
            return Err("stopped".into());
        }
        if Instant::now() > deadline {
            return Err("TLS handshake: not done within 10 s".into());
        }
    }
    let _ = tcp.set_read_timeout(Some(STREAM_POLL));
    Ok((Box::new(rustls::StreamOwned::new(conn, tcp)), from))
}

/// A TAK server's streaming port, plain or TLS: one thread reads (waiting at most
/// [`STREAM_POLL`]) and sends what is queued in turn, reconnecting with backoff.
fn spawn_stream(
    host: String,
    port: u16,
    tls: Option<TlsClient>,
    mut gate: Gate,
    outbox: Receiver<Arc<String>>,
    stop: Arc<AtomicBool>,
) -> std::io::Result<()> {
    let name = format!("{}://{host}:{port}", if tls.is_some() { "tls" } else { "tcp" });
    let stats = gate.stats.clone();
    std::thread::Builder::new().name(format!("cot {name}")).spawn(move || {
        // While the link is down, what is queued is not sent.
        let unsent = |outbox: &Receiver<Arc<String>>| {
            let n = outbox.try_iter().count() as u64;
            stats.unsent.fetch_add(n, Ordering::Relaxed);
        };
        // Wait `backoff` (what comes meanwhile is not sent), and double it.
        let wait = |backoff: &mut Duration| {
            let until = Instant::now() + *backoff;
            while Instant::now() < until && !stop.load(Ordering::Relaxed) {
                std::thread::sleep(POLL);
                unsent(&outbox);
            }
            *backoff = (*backoff * 2).min(Duration::from_secs(30));
        };
        let mut backoff = Duration::from_secs(1);
        while !stop.load(Ordering::Relaxed) {
            let (mut stream, from) = match connect(&host, port, tls.as_ref(), &stop) {
                Ok(s) => s,
                Err(e) => {
                    // A server that is down is retried quietly; one that refuses us is said.
                    if tls.is_some() && e.starts_with("TLS") {
                        gate.stats.problem(&name, &e);
                    }
                    wait(&mut backoff);
                    continue;
                }
            };
            let mut framer = Framer::default();
            let mut buf = vec![0u8; 16 * 1024];
            let (opened, mut heard, mut sent_here) = (Instant::now(), false, 0u64);
            // Why the link ended, where it ended before anything was heard.
            let mut ended: Option<String> = None;
            'link: while !stop.load(Ordering::Relaxed) {
                match stream.read(&mut buf) {
                    Ok(0) => {
                        ended = (!heard).then(|| "end of stream".to_owned());
                        break;
                    }
                    Ok(n) => {
                        heard = true;
                        framer.push(&buf[..n]);
                        loop {
                            let event = framer.next_event();
                            // Counted before what follows is passed on.
                            let dropped = std::mem::take(&mut framer.oversized);
                            gate.stats.oversized.fetch_add(dropped, Ordering::Relaxed);
                            let Some(event) = event else { break };
                            gate.admit(&event, &from);
                        }
                    }
                    Err(e) if idle(&e) => {}
                    Err(e) => {
                        if heard && tls.is_some() {
                            gate.stats.problem(&name, &format!("TLS: {e}"));
                        }
                        ended = (!heard).then(|| e.to_string());
                        break;
                    }
                }
                for xml in outbox.try_iter() {
                    if stream.write_all(xml.as_bytes()).and_then(|()| stream.flush()).is_err() {
                        stats.unsent.fetch_add(1, Ordering::Relaxed);
                        break 'link;
                    }
                    stats.sent.fetch_add(1, Ordering::Relaxed);
                    sent_here += 1;
                }
            }
            // A TLS server that does not accept our certificate closes the link as soon
            // as it has checked it (TLS 1.3: after the handshake has completed here):
            // what went out meanwhile it threw away.
            let short = opened.elapsed() < Duration::from_secs(2);
            if let (Some(e), Some(tls), true) = (&ended, tls.as_ref(), short) {
                let why = format!(
                    "the server closed the link as soon as it opened ({e}): does it accept our certificate ({}, {})?",
                    tls.subject,
                    tls.cert_path.display()
                );
                stats.problem(&name, &why);
                stats.sent.fetch_sub(sent_here, Ordering::Relaxed);
                stats.unsent.fetch_add(sent_here, Ordering::Relaxed);
            }
            // A link that lasted is tried again at once; one that a server closes soon
            // after it opens (refusing us, or full) backs off as a refused connection does.
            if opened.elapsed() >= Duration::from_secs(10) {
                backoff = Duration::from_secs(1);
            } else if !stop.load(Ordering::Relaxed) {
                wait(&mut backoff);
            }
        }
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse_and_say_what_is_wrong() {
        assert_eq!(
            "udp://239.2.3.1:6969".parse::<Endpoint>(),
            Ok(Endpoint::Multicast(SocketAddrV4::new(Ipv4Addr::new(239, 2, 3, 1), 6969)))
        );
        assert_eq!(
            "tcp://takserver.example:8087".parse::<Endpoint>(),
            Ok(Endpoint::Tcp { host: "takserver.example".into(), port: 8087 })
        );
        assert_eq!(
            "tls://takserver.example:8089".parse::<Endpoint>(),
            Ok(Endpoint::Tls { host: "takserver.example".into(), port: 8089 })
        );
        let unicast = |s: &str| s.parse::<Endpoint>().map(|e| (e.to_string(), e));
        let peer = SocketAddrV4::new(Ipv4Addr::new(10, 0, 0, 7), 4242);
        assert_eq!(
            unicast("udp://10.0.0.7:4242"),
            Ok(("udp://10.0.0.7:4242".into(), Endpoint::Unicast { peer, listen: 4242 }))
        );
        assert_eq!(
            unicast("udp://10.0.0.7:4242?listen=4343"),
            Ok((
                "udp://10.0.0.7:4242?listen=4343".into(),
                Endpoint::Unicast { peer, listen: 4343 }
            ))
        );
        for (s, says) in [
            ("239.2.3.1:6969", "expected udp://"),
            ("udp://0.0.0.0:6969", "not one peer"),
            ("udp://tak:4242", "not an IPv4 address"),
            ("udp://239.2.3.1", "no HOST:PORT"),
            ("udp://239.2.3.1:0", "no HOST:PORT"),
            ("udp://239.2.3.1:6969?listen=1", "its own port"),
            ("udp://127.0.0.1:4242?listen=0", "?listen=PORT"),
            ("udp://127.0.0.1:4242?ttl=3", "?listen=PORT"),
            ("tcp://tak:8087?listen=1", "no options"),
            ("http://x:1", "not udp://, tcp:// or tls://"),
        ] {
            let e = s.parse::<Endpoint>().expect_err(s);
            assert!(e.contains(says), "{s}: {e}");
        }
    }

    /// A gate, its inbox, and a valid event's bytes for `uid`.
    fn gate(relay: bool) -> (Gate, Receiver<Received>) {
        let (tx, rx) = sync_channel(INBOX);
        (Gate::new(tx, Arc::new(Stats::default()), "us".into(), relay), rx)
    }

    fn event(uid: &str) -> Vec<u8> {
        let at = sightline_core::geo::Geodetic::from_degrees(34.04, -118.69, 100.0);
        CotEvent::new(uid.into(), "a-f-G-U-C", "m-g", super::super::now_s(), 60.0, &at)
            .to_xml()
            .into_bytes()
    }

    #[test]
    fn a_datagram_flood_from_one_address_neither_passes_nor_crowds_the_others_out() {
        let (mut g, rx) = gate(false);
        // 10 000 junk datagrams, then 1 000 valid events each with a new uid, all from one
        // socket (the audit's floods: junk had spent the link's budget; new uids had each
        // had their own).
        let flood: Vec<Vec<u8>> = (0..1_000).map(|k| event(&format!("flood-{k}"))).collect();
        let members: Vec<Vec<u8>> = (0..5).map(|k| event(&format!("member-{k}"))).collect();
        let t0 = Instant::now();
        for _ in 0..10_000 {
            g.admit(b"x", "127.0.0.1:5000");
        }
        for e in &flood {
            g.admit(e, "127.0.0.1:5000");
        }
        // Its burst went on the junk: of the flood, what the address's rate refilled
        // while the test ran.
        let taken = rx.try_iter().count();
        let refilled = (t0.elapsed().as_secs_f64() * ADDRESS_RATE_HZ).ceil() as usize;
        assert!(taken <= refilled, "{taken} of the flood's events taken ({refilled} refilled)");
        // A member elsewhere is heard, every event.
        for e in &members {
            g.admit(e, "127.0.0.1:6000");
        }
        assert_eq!(rx.try_iter().count(), 5);
    }

    #[test]
    fn a_servers_stream_is_rated_per_member_not_per_address() {
        let (mut g, rx) = gate(true);
        // A hundred and fifty members relayed by one server (more than one UDP address
        // may send at once): each heard.
        let members: Vec<Vec<u8>> = (0..150).map(|k| event(&format!("member-{k}"))).collect();
        for e in &members {
            g.admit(e, "tak:8087");
        }
        assert_eq!(rx.try_iter().count(), 150);
        // One of them flooding: its burst (one spent above), and what its rate refilled.
        let t0 = Instant::now();
        for _ in 0..100 {
            g.admit(&members[7], "tak:8087");
        }
        let taken = rx.try_iter().count();
        let refilled = (t0.elapsed().as_secs_f64() * SENDER_RATE_HZ).ceil() as usize;
        assert!(taken >= 19 && taken <= 19 + refilled, "{taken}: its burst of {SENDER_BURST}");
    }

    #[test]
    fn a_bucket_allows_its_burst_then_its_rate() {
        let t0 = Instant::now();
        let mut b = Bucket { tokens: SENDER_BURST, at: t0 };
        let burst = (0..100).filter(|_| b.take(t0, SENDER_RATE_HZ, SENDER_BURST)).count();
        assert_eq!(burst, SENDER_BURST as usize);
        // One second later: ten more (10 Hz).
        let t1 = t0 + Duration::from_secs(1);
        let more = (0..100).filter(|_| b.take(t1, SENDER_RATE_HZ, SENDER_BURST)).count();
        assert_eq!(more, SENDER_RATE_HZ as usize);
    }
}
