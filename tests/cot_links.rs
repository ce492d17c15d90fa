//! The links real deployments use beyond multicast (issue 18): TLS to a TAK server with a
//! client certificate, against OpenSSL (Python's `ssl` serving, the `openssl` tool making
//! the CA, the certificates and the PKCS#12 files as TAK's own scripts do); and unicast
//! UDP between two headless viewers on 127.0.0.1, each marking what it looks at (a key
//! pressed at a frame) and each labelling the other's mark.

mod support;

use std::collections::BTreeMap;
use std::io::BufRead as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_sightline");
/// TAK's own certificate scripts' default password (never assumed by Sightline).
const PASSWORD: &str = "atakatak";

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-links-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// What each shown label with a `source` was labelled, frames counted, by name.
fn labelled(frames: &Path, count: u64) -> BTreeMap<String, usize> {
    let mut out = BTreeMap::new();
    for k in 0..count {
        let Ok(text) = std::fs::read_to_string(frames.join(format!("frame-{k:05}.json"))) else {
            continue;
        };
        let doc: serde_json::Value = serde_json::from_str(&text).expect("labels JSON");
        for l in doc["labels"].as_array().expect("labels") {
            if let (Some(_), Some(name), true) =
                (l["source"].as_str(), l["name"].as_str(), l["shown"] == true)
            {
                *out.entry(name.to_owned()).or_default() += 1;
            }
        }
    }
    out
}

/// A CA, certificates signed by it, and the PKCS#12 files a TAK server hands out, made
/// by the `openssl` tool in `dir`; `None` (after saying so) where it or pytak is missing.
fn certificates(test: &str, dir: &Path) -> Option<()> {
    let tools = Command::new("openssl").arg("version").output().is_ok_and(|o| o.status.success())
        && Command::new("python3")
            .args(["-c", "import pytak"])
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
    if !tools {
        support::skip(
            test,
            "openssl and pytak (apt install openssl; python3 -m pip install pytak)",
        );
        return None;
    }
    let script = format!(
        r#"set -e; cd {dir}
ca() {{ openssl req -x509 -newkey rsa:2048 -nodes -keyout $1.key -out $1.pem -days 2 -subj "/CN=$2" \
  -addext basicConstraints=critical,CA:TRUE -addext keyUsage=critical,keyCertSign,cRLSign; }}
leaf() {{ openssl req -newkey rsa:2048 -nodes -keyout $1.key -out $1.csr -subj "/CN=$2"; printf "$4" > $1.ext
  openssl x509 -req -in $1.csr -CA $3.pem -CAkey $3.key -CAcreateserial -out $1.pem -days 2 -extfile $1.ext; }}
ca ca "Test TAK CA"; ca rogue "Rogue CA"
leaf server takserver ca "subjectAltName=DNS:takserver,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n"
leaf rogue-server takserver rogue "subjectAltName=DNS:takserver,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n"
leaf client Alpha ca "extendedKeyUsage=clientAuth\n"
leaf mallory Mallory rogue "extendedKeyUsage=clientAuth\n"
P=pass:{PASSWORD}
openssl pkcs12 -export -in client.pem -inkey client.key -name Alpha -out client.p12 -passout $P
openssl pkcs12 -export -in client.pem -inkey client.key -name Alpha -out client-3des.p12 -passout $P \
  -keypbe PBE-SHA1-3DES -certpbe PBE-SHA1-3DES -macalg sha1
openssl pkcs12 -export -in mallory.pem -inkey mallory.key -out mallory.p12 -passout $P
openssl pkcs12 -export -nokeys -in ca.pem -out truststore-root.p12 -passout $P
openssl x509 -in ca.pem -outform DER -out ca.der"#,
        dir = dir.display()
    );
    let out = Command::new("bash").args(["-c", &script]).output().expect("runs bash");
    assert!(out.status.success(), "openssl: {}", String::from_utf8_lossy(&out.stderr));
    Some(())
}

/// A TLS server (tests/fixtures/cot/peer.py tls-server) with `cert`, for `seconds`:
/// the process, its port, and where its lines go.
struct Server {
    child: std::process::Child,
    port: u16,
    lines: std::sync::mpsc::Receiver<serde_json::Value>,
}

impl Server {
    fn start(dir: &Path, cert: &str, seconds: u32) -> Self {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cot/peer.py");
        let mut child = Command::new("python3")
            .arg(script)
            .arg("tls-server")
            .args([format!("{cert}.pem"), format!("{cert}.key"), "ca.pem".into()])
            .arg(seconds.to_string())
            .current_dir(dir)
            .stdout(Stdio::piped())
            .spawn()
            .expect("starts the TLS server");
        // Its lines (a few a second; the test takes them as it goes).
        let (tx, lines) = std::sync::mpsc::sync_channel::<serde_json::Value>(100_000);
        let stdout = child.stdout.take().expect("stdout");
        std::thread::Builder::new()
            .name("tls-server lines".into())
            .spawn(move || {
                for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
                    if let Ok(v) = serde_json::from_str(&line) {
                        let _ = tx.send(v);
                    }
                }
            })
            .expect("a thread");
        let first = lines.recv_timeout(std::time::Duration::from_secs(20)).expect("its port");
        let port = u16::try_from(first["port"].as_u64().expect("port")).expect("a port");
        Self { child, port, lines }
    }

    /// Every line it printed so far.
    fn heard(&self) -> Vec<serde_json::Value> {
        self.lines.try_iter().collect()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `sightline mark` on `url` with `cert` and `ca` (password `password`), marking for
/// 2 s: its exit status and stderr.
fn mark(
    dir: &Path,
    url: &str,
    cert: &str,
    ca: &str,
    password: &str,
    more: &[&str],
) -> (bool, String) {
    let out = Command::new(BIN)
        .args(["mark", "--cot", url, "--cot-cert", cert, "--cot-ca", ca, "--callsign", "Marker"])
        .args(["--lat", "34.0", "--lon", "-118.0", "--height", "100", "--heading", "45"])
        .args(["--for-s", "2"])
        .args(more)
        .env("SIGHTLINE_COT_CERT_PASSWORD", password)
        .current_dir(dir)
        .output()
        .expect("runs sightline mark");
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// `view --headless --cot tls://127.0.0.1:PORT` with TAK's files (the client `.p12`, the
/// truststore `.p12`): the server sees our self SA from the certificate's holder and
/// our frames label the spot marker it puts along our line of sight; and `mark` with a
/// 3DES-encrypted `.p12` (TAK's older files), the CA as PEM and as DER, the server
/// reached by a name its certificate does not list but `--cot-server-name` does.
#[test]
fn tls_to_a_tak_server_with_a_client_certificate() {
    const TEST: &str = "tls_to_a_tak_server_with_a_client_certificate";
    let dir = temp("tls");
    if certificates(TEST, &dir).is_none() {
        return;
    }
    let server = Server::start(&dir, "server", 120);
    let frames = dir.join("frames");
    let url = format!("tls://127.0.0.1:{}", server.port);
    let out = Command::new(BIN)
        .args(["view", "--headless"])
        .arg(&frames)
        .args(["--cot", &url, "--cot-cert", "client.p12", "--cot-ca", "truststore-root.p12"])
        .args(["--callsign", "Alpha", "--uncalibrated", "--display", "handheld"])
        .args(["--size", "640x360", "--frame-rate", "20", "--max-frames", "160"])
        .env("SIGHTLINE_COT_CERT_PASSWORD", PASSWORD)
        .current_dir(&dir)
        .output()
        .expect("runs view");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let heard = server.heard();
    assert!(heard.iter().any(|h| h["client"] == "Alpha"), "{heard:?}\n{stderr}");
    let sa = heard.iter().filter(|h| h["callsign"] == "Alpha" && h["cn"] == "Alpha").count();
    assert!(sa >= 3, "self SA over TLS, from the certificate's holder: {heard:?}\n{stderr}");
    let shown = labelled(&frames, 160);
    assert!(shown.get("TLS Spot").copied().unwrap_or(0) >= 10, "{shown:?}\n{stderr}");

    let port = server.port;
    for (url, cert, ca, more) in [
        (format!("tls://127.0.0.1:{port}"), "client-3des.p12", "ca.pem", &[][..]),
        (
            format!("tls://localhost:{port}"),
            "client.p12",
            "ca.der",
            &["--cot-server-name", "takserver"][..],
        ),
    ] {
        let (ok, stderr) = mark(&dir, &url, cert, ca, PASSWORD, more);
        assert!(ok && stderr.contains("2 sent, 0 unsent"), "{url} {cert} {ca}: {stderr}");
    }
    let marks =
        server.heard().iter().filter(|h| h["type"] == "u-rb-a" && h["cn"] == "Alpha").count();
    assert!(marks >= 4, "two marks sent twice each, heard by the server: {marks}");
    std::fs::remove_dir_all(&dir).ok();
}

/// What TLS must refuse, each said in a line naming the link or the file: a server
/// whose certificate another CA signed, one reached by a name its certificate does not
/// carry, a client certificate the server's CA did not sign (the server closes the
/// link), the wrong password; and a tls:// link without its files.
#[test]
fn tls_refuses_what_it_cannot_trust_and_says_why() {
    const TEST: &str = "tls_refuses_what_it_cannot_trust_and_says_why";
    let dir = temp("tls-refused");
    if certificates(TEST, &dir).is_none() {
        return;
    }
    let good = Server::start(&dir, "server", 60);
    let rogue = Server::start(&dir, "rogue-server", 60);
    let (g, r) = (good.port, rogue.port);
    // (Refused here, before anything is written: nothing is sent. Mallory's events may
    // be written before the server's refusal arrives — TLS 1.3 — but it takes none.)
    for (url, cert, says, checked_here) in [
        (format!("tls://127.0.0.1:{r}"), "client.p12", "UnknownIssuer", true),
        (format!("tls://localhost:{g}"), "client.p12", "not valid for name \"localhost\"", true),
        (
            format!("tls://127.0.0.1:{g}"),
            "mallory.p12",
            "does it accept our certificate (CN=Mallory",
            false,
        ),
    ] {
        let (ok, stderr) = mark(&dir, &url, cert, "ca.pem", PASSWORD, &[]);
        assert!(ok, "a link that fails does not stop the program: {stderr}");
        assert!(stderr.contains(&format!("{url}: ")) && stderr.contains(says), "{url}: {stderr}");
        assert!(!checked_here || stderr.contains(" 0 sent"), "{url}: nothing sent: {stderr}");
    }
    // No event reached either server from anyone.
    for s in [&good, &rogue] {
        let heard = s.heard();
        assert!(heard.iter().all(|h| h.get("uid").is_none()), "{heard:?}");
    }
    let url = format!("tls://127.0.0.1:{g}");
    let (ok, stderr) = mark(&dir, &url, "client.p12", "ca.pem", "wrong", &[]);
    assert!(!ok && stderr.contains("client.p12: ") && stderr.contains("password"), "{stderr}");
    let (ok, stderr) = mark(&dir, &url, "client.p12", "nowhere.pem", PASSWORD, &[]);
    assert!(!ok && stderr.contains("nowhere.pem: "), "{stderr}");
    let (ok, stderr) = mark(&dir, &url, "ca.pem", "ca.pem", PASSWORD, &[]);
    assert!(!ok && stderr.contains("ca.pem: not a PKCS#12 file"), "{stderr}");
    let out = Command::new(BIN)
        .args(["mark", "--cot", &url, "--lat", "34", "--lon", "-118", "--height", "1"])
        .args(["--heading", "0"])
        .output()
        .expect("runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("--cot-cert"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Two headless viewers on unicast UDP to each other (127.0.0.1, each listening on its
/// own port), the same simulated head: Alpha presses M at frame 40, Bravo at frame 60,
/// each with a range entered (a spot marker 2 km along its line of sight); each labels
/// the other's mark, and neither hears anything but its peer.
#[test]
fn two_viewers_on_unicast_udp_label_each_others_marks() {
    let dir = temp("unicast");
    let free = || {
        std::net::UdpSocket::bind("127.0.0.1:0")
            .and_then(|s| s.local_addr())
            .expect("a port")
            .port()
    };
    let (pa, pb) = (free(), free());
    let view = |me: &str, listen: u16, peer: u16, press: &str| {
        Command::new(BIN)
            .args(["view", "--headless"])
            .arg(dir.join(me))
            .args(["--cot", &format!("udp://127.0.0.1:{peer}?listen={listen}"), "--callsign", me])
            .args(["--press", press, "--mark-range", "2000"])
            .args(["--uncalibrated", "--display", "handheld", "--size", "640x360"])
            .args(["--frame-rate", "20", "--max-frames", "200"])
            .stderr(Stdio::piped())
            .spawn()
            .expect("starts view")
    };
    let alpha = view("Alpha", pa, pb, "40:M");
    let bravo = view("Bravo", pb, pa, "60:M");
    for (me, other, child) in [("Alpha", "Bravo", alpha), ("Bravo", "Alpha", bravo)] {
        let out = child.wait_with_output().expect("view ends");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{me}: {stderr}");
        let shown = labelled(&dir.join(me), 200);
        for name in [format!("{me} mark 1"), format!("{other} mark 1")] {
            assert!(
                shown.get(&name).copied().unwrap_or(0) >= 10,
                "{me}: {name}: {shown:?}\n{stderr}"
            );
        }
        assert!(shown.keys().all(|k| k.starts_with(me) || k.starts_with(other)), "{me}: {shown:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Our marks go out again every [`MARK_RESEND_S`] while fresh (a datagram can be lost, a
/// member can join late), on a unicast link to a socket this test holds on 127.0.0.1;
/// once stale, no more.
#[test]
fn marks_are_sent_again_while_fresh() {
    use sightline_cot::team::MARK_RESEND_S;
    use sightline_cot::{CotEvent, Identity, Lookout, Team, net::Endpoint};
    let peer = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    peer.set_read_timeout(Some(std::time::Duration::from_millis(300))).expect("timeout");
    let std::net::SocketAddr::V4(addr) = peer.local_addr().expect("addr") else { panic!("v4") };
    let listen =
        std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| s.local_addr()).expect("port").port();
    let me = Identity { uid: "resender".into(), callsign: "Resender".into() };
    let mut team =
        Team::open(&[Endpoint::Unicast { peer: addr, listen }], None, me).expect("opens");
    let at = Lookout {
        position: sightline_core::geo::Geodetic::from_degrees(34.0, -118.0, 100.0),
        azimuth_deg: 30.0,
        elevation_deg: 0.0,
        hfov_deg: 40.0,
    };
    let t0 = sightline_cot::now_s();
    let mark = team.mark(t0, &at, |_, _| None, Some(2000.0));
    // Marks heard in what arrives within the read timeout.
    let marks_heard = || {
        let mut buf = vec![0u8; 65536];
        let mut n = 0;
        while let Ok((len, _)) = peer.recv_from(&mut buf) {
            let e = CotEvent::parse(&buf[..len], "test").expect("our event parses");
            n += usize::from(e.uid == mark.uid);
        }
        n
    };
    assert_eq!(marks_heard(), 1, "the mark itself");
    // (Self SA is due on each call too; only the mark is counted.)
    let mut heard = Vec::new();
    for dt in [1.0, MARK_RESEND_S - 0.1, MARK_RESEND_S, MARK_RESEND_S + 1.0, 2.0 * MARK_RESEND_S] {
        team.report(t0 + dt, at);
        heard.push(marks_heard());
    }
    assert_eq!(heard, [0, 0, 1, 0, 1], "again every {MARK_RESEND_S} s");
    team.report(mark.stale_s + 1.0, at);
    assert_eq!(marks_heard(), 0, "stale: not again");
}

/// A server that accepts and at once closes (one refusing our certificate, or full) is
/// not reconnected to in a tight loop: the link backs off as from a refused connection
/// (1 s, then 2 s, …), and what was queued meanwhile is counted unsent.
#[test]
fn a_server_that_closes_at_once_is_retried_with_backoff() {
    use sightline_cot::net::{CotLinks, Endpoint};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("a port");
    let port = listener.local_addr().expect("addr").port();
    listener.set_nonblocking(true).expect("nonblocking");
    let links = CotLinks::open(&[Endpoint::Tcp { host: "127.0.0.1".into(), port }], None, "me")
        .expect("opens");
    let start = std::time::Instant::now();
    let mut accepted = 0;
    while start.elapsed() < std::time::Duration::from_millis(3500) {
        if let Ok((s, _)) = listener.accept() {
            accepted += 1;
            drop(s);
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // At 0, 1 and 3 s: three; a tight loop would be hundreds.
    assert!((2..=4).contains(&accepted), "{accepted} connections in 3.5 s");
    drop(links);
}
