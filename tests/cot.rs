//! Cursor-on-Target against independent implementations (issue 18): pytak's events read
//! by ours, ours read by ElementTree and by takproto (TAK's protobuf); and on the wire, in
//! a network namespace this test makes with only `lo` in it, `sightline view --headless
//! --cot udp://239.2.3.1:6969` and a pytak peer (tests/fixtures/cot/peer.py): the peer
//! hears our self SA and puts a spot marker and a member along our line of sight, and
//! two members' bearing lines crossing near it; our frames label them (`"source":
//! "cot:<uid>"`) and the crossing (`"triangulated:<uid>"`).

mod support;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use sightline_core::geo::Geodetic;
use sightline_cot::{CotEvent, Identity, Lookout, Team};

fn peer_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cot/peer.py")
}

/// Whether pytak and takproto are installed; where not, `test` says what it skips (or
/// fails under CI, which installs them).
fn pytak(test: &str) -> bool {
    let present = Command::new("python3")
        .args(["-c", "import pytak, takproto"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !present {
        support::skip(test, "pytak and takproto (python3 -m pip install pytak takproto)");
    }
    present
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("sightline-cot-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn json_lines(text: &str) -> Vec<serde_json::Value> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).expect("JSON"))
        .collect()
}

#[test]
fn pytak_reads_ours_and_we_read_pytaks() {
    const TEST: &str = "pytak_reads_ours_and_we_read_pytaks";
    if !pytak(TEST) {
        return;
    }
    // pytak's events, read by us.
    let out = Command::new("python3").arg(peer_script()).arg("gen").output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let cases = json_lines(&String::from_utf8_lossy(&out.stdout));
    assert_eq!(cases.len(), 3);
    for c in &cases {
        let e =
            CotEvent::parse(c["xml"].as_str().expect("xml").as_bytes(), "pytak").expect("parses");
        assert_eq!(e.uid, c["uid"].as_str().expect("uid"));
        assert_eq!(e.kind, c["type"].as_str().expect("type"));
        assert_eq!(e.callsign.as_deref(), c["callsign"].as_str());
        assert!((e.lat_deg - c["lat"].as_f64().expect("lat")).abs() < 1e-9);
        assert!((e.lon_deg - c["lon"].as_f64().expect("lon")).abs() < 1e-9);
        let hae = c["hae"].as_f64().expect("hae");
        assert_eq!(e.hae_m, (hae < 9_999_999.0).then_some(hae), "{c}");
        let stale = sightline_cot::parse_time(c["stale"].as_str().expect("stale")).expect("time");
        assert!((e.stale_s - stale).abs() < 1e-6);
        assert!(e.stale_s > e.time_s);
    }
    // Ours (self SA, with its sensor), read by ElementTree and takproto.
    let team = Team::open(
        &[],
        None,
        Identity { uid: "SIGHTLINE-test".into(), callsign: "Alpha & Ω".into() },
    )
    .expect("no links");
    let here = Geodetic::from_degrees(34.0452, -118.6938, 161.7);
    let at = Lookout { position: here, azimuth_deg: 135.0, elevation_deg: -4.0, hfov_deg: 40.0 };
    let now = sightline_cot::now_s();
    let sa = team.self_sa(now, &at);
    let dir = temp("check");
    let file = dir.join("ours.xml");
    std::fs::write(&file, sa.to_xml() + "\n").expect("writes");
    let out =
        Command::new("python3").arg(peer_script()).arg("check").arg(&file).output().expect("runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let seen = &json_lines(&String::from_utf8_lossy(&out.stdout))[0];
    assert_eq!(seen["uid"], "SIGHTLINE-test");
    assert_eq!(seen["type"], "a-f-G-U-C");
    assert_eq!(seen["callsign"], "Alpha & Ω");
    assert!((seen["lat"].as_f64().expect("lat") - 34.0452).abs() < 1e-7);
    // Our height above sea level, as CoT's height above the ellipsoid: plus EGM96's geoid
    // (−35.6 m here, so about 126 m).
    let n = sightline_core::geoid::undulation_m(34.0452, -118.6938).expect("geoid");
    assert!((n + 35.6).abs() < 1.0, "{n}");
    assert!((seen["hae"].as_f64().expect("hae") - (161.7 + n)).abs() < 0.01);
    assert!((seen["sensor"]["azimuth"].as_f64().expect("az") - 135.0).abs() < 0.01);
    assert!((seen["sensor"]["fov"].as_f64().expect("fov") - 40.0).abs() < 0.01);
    let proto = &seen["proto"];
    assert_eq!(proto["uid"], "SIGHTLINE-test");
    assert_eq!(proto["callsign"], "Alpha & Ω");
    assert!((proto["lat"].as_f64().expect("lat") - 34.0452).abs() < 1e-7);
    assert_eq!(proto["stale_ms"].as_f64().map(f64::round), Some(30_000.0));
    std::fs::remove_dir_all(&dir).ok();
}

/// Whether this machine lets a test make a network namespace of its own.
fn netns(test: &str) -> bool {
    let ok = Command::new("unshare")
        .args(["-rn", "sh", "-c", "ip link set lo up && ip route add 224.0.0.0/4 dev lo"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        support::skip(test, "a network namespace (unshare -rn, and ip from iproute2)");
    }
    ok
}

#[test]
fn a_pytak_peer_and_a_view_share_over_multicast_in_a_namespace_of_their_own() {
    const TEST: &str = "a_pytak_peer_and_a_view_share_over_multicast_in_a_namespace_of_their_own";
    if !pytak(TEST) || !netns(TEST) {
        return;
    }
    let dir = temp("multicast");
    let frames = dir.join("frames");
    let peer_out = dir.join("peer.jsonl");
    let view_err = dir.join("view.stderr");
    // Inside the namespace only `lo` exists, with the multicast route on it: nothing
    // this test sends can leave the machine.
    let script = format!(
        "ip link set lo up && ip route add 224.0.0.0/4 dev lo && \
         {{ python3 {peer} peer udp://239.2.3.1:6969 60 > {out} & }} && P=$! && \
         {bin} view --headless {frames} --cot udp://239.2.3.1:6969 --callsign Alpha \
             --uncalibrated --display handheld --size 640x360 --frame-rate 20 \
             --max-frames 160 2> {err}; s=$?; sleep 1; kill $P; exit $s",
        peer = peer_script().display(),
        out = peer_out.display(),
        bin = env!("CARGO_BIN_EXE_sightline"),
        frames = frames.display(),
        err = view_err.display(),
    );
    let status = Command::new("unshare").args(["-rn", "sh", "-c", &script]).status().expect("runs");
    let stderr = std::fs::read_to_string(&view_err).unwrap_or_default();
    assert!(status.success(), "{stderr}");
    // The peer heard our self SA: our callsign, a line of sight.
    let heard = json_lines(&std::fs::read_to_string(&peer_out).expect("peer's output"));
    let ours: Vec<_> = heard.iter().filter(|h| h["callsign"] == "Alpha").collect();
    assert!(ours.len() >= 5, "self SA at 1 Hz for 8 s: {heard:?}\n{stderr}");
    assert!(ours.iter().all(|h| h["type"] == "a-f-G-U-C" && h["sensor"]["fov"].as_f64().is_some()));
    // Our frames labelled what it put along our line of sight.
    let mut labelled = std::collections::BTreeMap::<String, usize>::new();
    let mut with_source = 0;
    for k in 0..160 {
        let Ok(text) = std::fs::read_to_string(frames.join(format!("frame-{k:05}.json"))) else {
            continue;
        };
        let doc: serde_json::Value = serde_json::from_str(&text).expect("labels JSON");
        for l in doc["labels"].as_array().expect("labels") {
            if let Some(src) = l["source"].as_str() {
                with_source += 1;
                assert_eq!(l["id"].as_str(), Some(src));
                if l["shown"] == true {
                    *labelled.entry(src.to_owned()).or_default() += 1;
                }
            }
        }
    }
    assert!(frames.join("frame-00159.json").exists(), "every frame's labels: {stderr}");
    for uid in ["cot:peer-spot", "cot:peer-walker", "triangulated:peer-line-0"] {
        assert!(
            labelled.get(uid).copied().unwrap_or(0) >= 10,
            "{uid} labelled in {labelled:?} ({with_source} records with a source)\n{stderr}"
        );
    }
    assert!(stderr.contains("cot: ") && stderr.contains("received"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

fn marker(uid: &str, lat: f64) -> CotEvent {
    let now = sightline_cot::now_s();
    CotEvent {
        uid: uid.into(),
        kind: "b-m-p-s-m".into(),
        how: "h-e".into(),
        time_s: now,
        start_s: now,
        stale_s: now + 60.0,
        lat_deg: lat,
        lon_deg: -118.7,
        hae_m: None,
        ce_m: None,
        le_m: None,
        callsign: Some(uid.to_uppercase()),
        remarks: None,
        sensor: None,
        links: Vec::new(),
        bearing: None,
    }
}

/// A TAK server's streaming port on 127.0.0.1, played by the test: events split at odd
/// places, garbage, a broken and an oversized event, a flood; the server going away.
#[test]
fn a_tak_server_link_frames_its_stream_guards_it_and_reconnects() {
    use sightline_cot::net::{CotLinks, Endpoint, SENDER_BURST};
    use std::io::{Read as _, Write as _};
    use std::sync::atomic::Ordering;
    use std::time::{Duration, Instant};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("binds");
    let port = listener.local_addr().expect("addr").port();
    let links = CotLinks::open(&[Endpoint::Tcp { host: "127.0.0.1".into(), port }], None, "me")
        .expect("opens");
    let accept = |what: &str| {
        listener.set_nonblocking(true).expect("nonblocking");
        let until = Instant::now() + Duration::from_secs(10);
        loop {
            match listener.accept() {
                Ok((s, _)) => {
                    s.set_nonblocking(false).expect("blocking");
                    return s;
                }
                Err(_) if Instant::now() < until => std::thread::sleep(Duration::from_millis(20)),
                Err(e) => panic!("{what}: no connection: {e}"),
            }
        }
    };
    let mut server = accept("first");
    let mut stream = Vec::new();
    stream.extend_from_slice(marker("one", 34.0).to_xml().as_bytes());
    stream.extend_from_slice(b"\n  garbage <event uid='broken'><point lat='x'/></event>\n");
    stream
        .extend_from_slice(format!("<event uid='huge'>{}</event>", "x".repeat(70_000)).as_bytes());
    stream.extend_from_slice(marker("two", 34.1).to_xml().as_bytes());
    for chunk in stream.chunks(777) {
        server.write_all(chunk).expect("writes");
    }
    let mut got = Vec::new();
    let until = Instant::now() + Duration::from_secs(5);
    while got.len() < 2 && Instant::now() < until {
        got.extend(links.recv_timeout(Duration::from_millis(100)).map(|r| r.event.uid));
    }
    assert_eq!(got, ["one", "two"]);
    assert_eq!(links.stats.malformed.load(Ordering::Relaxed), 1, "{}", links.stats.summary());
    assert_eq!(links.stats.oversized.load(Ordering::Relaxed), 1, "{}", links.stats.summary());
    // What we send reaches the server, whole.
    links.send(&marker("ours", 34.2));
    server.set_read_timeout(Some(Duration::from_secs(5))).expect("timeout");
    let mut heard = Vec::new();
    let mut buf = [0u8; 4096];
    while !heard.ends_with(b"</event>") {
        let n = server.read(&mut buf).expect("reads our event");
        assert!(n > 0, "closed");
        heard.extend_from_slice(&buf[..n]);
    }
    assert_eq!(CotEvent::parse(&heard, "server").expect("ours parses").uid, "ours");
    // The server goes away and comes back: the link reconnects.
    drop(server);
    let mut server = accept("after the drop");
    // A flood from one sender: its burst passes, the rest is counted.
    let flood: Vec<u8> =
        (0..200).flat_map(|_| marker("flood", 34.3).to_xml().into_bytes()).collect();
    server.write_all(&flood).expect("writes");
    let until = Instant::now() + Duration::from_secs(3);
    let mut passed = 0;
    while Instant::now() < until {
        passed += links.recv_timeout(Duration::from_millis(100)).map_or(0, |_| 1);
    }
    let limited = links.stats.rate_limited.load(Ordering::Relaxed);
    assert!(
        passed >= SENDER_BURST as usize && passed <= SENDER_BURST as usize + 40,
        "{passed} passed"
    );
    assert_eq!(passed as u64 + limited, 200, "{}", links.stats.summary());
}

/// Two members mark the same tower from standpoints 1 km apart (bearing lines: no DEM, no
/// range): each labels the crossing, `triangulated:<uid>` of the earlier line, within its
/// ellipse; only the earlier line's author publishes it. With a range, or a ground, a mark
/// is a spot marker there.
#[test]
fn two_members_marks_triangulate_the_thing_they_marked() {
    use sightline_core::geo::LocalNed;
    use sightline_cot::book::TRIANGULATED_PREFIX;
    let tower = Geodetic::from_degrees(34.07, -118.69, 400.0);
    let look = |from: Geodetic| {
        let o = LocalNed::new(from).observe(&tower, 0.0);
        Lookout {
            position: from,
            azimuth_deg: o.bearing_rad.to_degrees() + 0.3,
            elevation_deg: o.geometric_elevation_rad.to_degrees() - 0.2,
            hfov_deg: 40.0,
        }
    };
    let me = |uid: &str| Identity { uid: uid.into(), callsign: uid.to_uppercase() };
    let mut alpha = Team::open(&[], None, me("alpha")).expect("no links");
    let mut bravo = Team::open(&[], None, me("bravo")).expect("no links");
    let (a, b) = (
        Geodetic::from_degrees(34.0452, -118.6938, 161.7),
        Geodetic::from_degrees(34.0452, -118.6829, 150.0),
    );
    let now = sightline_cot::now_s();
    let mark_a = alpha.mark(now, &look(a), |_, _| None, None);
    let mark_b = bravo.mark(now + 1.0, &look(b), |_, _| None, None);
    assert_eq!(mark_a.kind, "u-rb-a");
    // Each hears the other's line (as the network would carry it: through its XML).
    let heard = |e: &CotEvent| CotEvent::parse(e.to_xml().as_bytes(), "net").expect("parses");
    alpha.book.take(heard(&mark_b), now + 1.0);
    bravo.book.take(heard(&mark_a), now + 1.0);
    for team in [&alpha, &bravo] {
        let fixes = team.fixes(now + 2.0, |_, _| None, 0.0);
        assert_eq!(fixes.len(), 1, "{fixes:?}");
        let f = &fixes[0];
        assert_eq!(f.shared.landmark.id, format!("{TRIANGULATED_PREFIX}{}", mark_a.uid));
        assert!(f.fix.ellipse_contains(&tower), "{:?}", f.fix);
        let shared = team.shared(now + 2.0, |_, _| None, 0.0);
        assert_eq!(shared.len(), 1, "only the crossing is a point: {shared:?}");
    }
    assert_eq!(alpha.publish_fixes(now + 2.0, |_, _| None, 0.0), 1);
    assert_eq!(alpha.publish_fixes(now + 3.0, |_, _| None, 0.0), 0, "again only after 5 s");
    assert_eq!(bravo.publish_fixes(now + 2.0, |_, _| None, 0.0), 0);
    // A line that only claims alpha for its author (alpha's line, sent by someone else
    // under another uid) does not make alpha publish its crossing with bravo's: alpha
    // never sent it.
    let mut charlie = Team::open(&[], None, me("alpha")).expect("no links");
    let forged = CotEvent { uid: "0-forged".into(), ..mark_a.clone() };
    charlie.book.take(heard(&forged), now + 1.0);
    charlie.book.take(heard(&mark_b), now + 1.0);
    let fixes = charlie.fixes(now + 2.0, |_, _| None, 0.0);
    assert_eq!(fixes.len(), 1, "{fixes:?}");
    assert_eq!(fixes[0].lines[0], ("0-forged".to_owned(), "alpha".to_owned()));
    assert_eq!(charlie.publish_fixes(now + 2.0, |_, _| None, 0.0), 0, "a forged author");
    // Nor does a line sent under the uid of one of alpha's own marks replace it.
    let aimed_off =
        CotEvent { lat_deg: mark_a.lat_deg + 0.01, time_s: mark_a.time_s + 1.0, ..mark_a.clone() };
    alpha.hear(heard(&aimed_off), now + 1.5);
    let fixes = alpha.fixes(now + 2.0, |_, _| None, 0.0);
    assert!(fixes[0].fix.ellipse_contains(&tower), "alpha's own line kept: {:?}", fixes[0].fix);
    // A range, or the ground, makes a point.
    let spot = alpha.mark(now, &look(a), |_, _| None, Some(2000.0));
    assert_eq!(spot.kind, "b-m-p-s-m");
    let d = a
        .to_ecef()
        .0
        .distance(Geodetic::from_degrees(spot.lat_deg, spot.lon_deg, a.height_m).to_ecef().0);
    assert!((d - 2000.0).abs() < 100.0, "{d}");
    // Seen from where it was marked, with the view's refraction, the point is where the
    // line of sight was (the lift at 20 km is 0.012°, at 2 km 0.0012°).
    for range_m in [2000.0, 20_000.0] {
        let spot = alpha.mark(now, &look(a), |_, _| None, Some(range_m));
        let hae = spot.hae_m.expect("a height");
        let height =
            sightline_core::geoid::sea_level_height_m(spot.lat_deg, spot.lon_deg, hae).expect("N");
        let at = Geodetic::from_degrees(spot.lat_deg, spot.lon_deg, height);
        let seen = LocalNed::new(a).observe(&at, alpha.refraction_k);
        let (az, el) = (seen.bearing_rad.to_degrees(), seen.elevation_rad.to_degrees());
        assert!((el - look(a).elevation_deg).abs() < 1e-4, "{range_m} m: {el}");
        assert!((az - look(a).azimuth_deg.rem_euclid(360.0)).abs() < 1e-6, "{range_m} m: {az}");
    }
    // Flat ground at 300 m: the line of sight (looking 5° down from 1300 m) meets it
    // about 11.4 km out.
    let high = Lookout {
        position: Geodetic { height_m: 1300.0, ..a },
        azimuth_deg: 0.0,
        elevation_deg: -5.0,
        hfov_deg: 40.0,
    };
    let hit = alpha.mark(now, &high, |_, _| Some(300.0), None);
    assert_eq!(hit.kind, "b-m-p-s-m");
    let north_m = (hit.lat_deg - a.lat_deg()).to_radians() * 6_371_000.0;
    assert!((north_m - 1000.0 / 5f64.to_radians().tan()).abs() < 300.0, "{north_m}");
}

/// FreeTAKServer's Python, where it is installed (`.ci/run` puts it in a venv under
/// `target/fts-venv`; `SIGHTLINE_FTS_PYTHON` names another).
fn freetakserver(test: &str) -> Option<PathBuf> {
    let python = std::env::var_os("SIGHTLINE_FTS_PYTHON").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fts-venv/bin/python"),
        PathBuf::from,
    );
    let present = Command::new(&python)
        .args(["-c", "import FreeTAKServer"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !present {
        support::skip(test, "FreeTAKServer (a venv at target/fts-venv: see .ci/run)");
    }
    present.then_some(python)
}

/// A real TAK server: FreeTAKServer, started by the test in a network namespace with only
/// `lo` (it listens on every address), relays between a pytak peer and `view --headless
/// --cot tcp://127.0.0.1:8087` — the peer hears our self SA through it, and our frames
/// label the peer's points and the crossing of its bearing lines.
#[test]
fn a_freetakserver_relays_between_a_pytak_peer_and_a_view() {
    const TEST: &str = "a_freetakserver_relays_between_a_pytak_peer_and_a_view";
    if !pytak(TEST) || !netns(TEST) {
        return;
    }
    let Some(fts) = freetakserver(TEST) else { return };
    let dir = temp("fts");
    let frames = dir.join("frames");
    let (peer_out, view_err, fts_log) =
        (dir.join("peer.jsonl"), dir.join("view.stderr"), dir.join("fts.log"));
    // FreeTAKServer asks whether to use a YAML file and its address: "no", 127.0.0.1. It
    // runs in a session of its own, so that it and its workers go together at the end.
    let script = format!(
        "ip link set lo up && cd {dir} && export FTS_DATA_PATH={dir}/data FTS_PERSISTENCE_PATH={dir}/data && \
         mkdir -p {dir}/data && \
         {{ printf 'no\\n127.0.0.1\\n\\n\\n\\n\\n\\n' | setsid {fts} -m FreeTAKServer.controllers.services.FTS \
            -CoTPort 8087 -CoTIP 127.0.0.1 -AutoStart True > {log} 2>&1 & }} && F=$! && \
         for i in $(seq 1 90); do sleep 1; (exec 3<>/dev/tcp/127.0.0.1/8087) 2>/dev/null && break; done && \
         {{ python3 {peer} peer tcp://127.0.0.1:8087 60 > {out} & }} && P=$! && \
         {bin} view --headless {frames} --cot tcp://127.0.0.1:8087 --callsign Alpha \
             --uncalibrated --display handheld --size 640x360 --frame-rate 20 \
             --max-frames 200 2> {err}; s=$?; kill $P; kill -- -$F; exit $s",
        dir = dir.display(),
        fts = fts.display(),
        log = fts_log.display(),
        peer = peer_script().display(),
        out = peer_out.display(),
        bin = env!("CARGO_BIN_EXE_sightline"),
        frames = frames.display(),
        err = view_err.display(),
    );
    let status =
        Command::new("unshare").args(["-rn", "bash", "-c", &script]).status().expect("runs");
    let stderr = std::fs::read_to_string(&view_err).unwrap_or_default();
    let log = std::fs::read_to_string(&fts_log).unwrap_or_default();
    let tail: String = log.lines().rev().take(20).collect::<Vec<_>>().join("\n");
    assert!(status.success(), "{stderr}\nFreeTAKServer's log, last lines reversed:\n{tail}");
    let heard = json_lines(&std::fs::read_to_string(&peer_out).unwrap_or_default());
    assert!(heard.iter().filter(|h| h["callsign"] == "Alpha").count() >= 3, "{heard:?}\n{stderr}");
    let mut labelled = std::collections::BTreeMap::<String, usize>::new();
    for k in 0..200 {
        let Ok(text) = std::fs::read_to_string(frames.join(format!("frame-{k:05}.json"))) else {
            continue;
        };
        let doc: serde_json::Value = serde_json::from_str(&text).expect("labels JSON");
        for l in doc["labels"].as_array().expect("labels") {
            if let (Some(src), true) = (l["source"].as_str(), l["shown"] == true) {
                *labelled.entry(src.to_owned()).or_default() += 1;
            }
        }
    }
    for uid in ["cot:peer-spot", "cot:peer-walker", "triangulated:peer-line-0"] {
        assert!(
            labelled.get(uid).copied().unwrap_or(0) >= 10,
            "{uid}: {labelled:?}\n{stderr}\n{tail}"
        );
    }
    assert!(
        !labelled.contains_key("triangulated:peer-line-1"),
        "one name for the crossing: {labelled:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Sightline processes sharing marks on the wire: two `sightline mark` processes 1 km
/// apart sight the same point (bearing lines, over multicast in a namespace with only
/// `lo`), and a third, `view --headless`, labels where their lines cross.
#[test]
fn marks_from_two_sightline_processes_are_triangulated_by_a_third() {
    use sightline_core::geo::LocalNed;
    const TEST: &str = "marks_from_two_sightline_processes_are_triangulated_by_a_third";
    if !netns(TEST) {
        return;
    }
    let site = sightline_core::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
    let eye = site.default_standpoint().expect("standpoint").position;
    // 2.5 km out at 145°, where the simulated head (seed 1) looks for most of its first
    // seconds; the second member 1 km east of the first.
    let frame = LocalNed::new(eye);
    let b145 = 145f64.to_radians();
    let mut target =
        frame.to_geodetic(glam::DVec3::new(2500.0 * b145.cos(), 2500.0 * b145.sin(), 0.0));
    target.height_m = 60.0;
    let bravo = frame.to_geodetic(glam::DVec3::new(0.0, 1000.0, 0.0));
    let bravo = Geodetic { height_m: eye.height_m, ..bravo };
    let mark = |who: &str, from: Geodetic| {
        let o = LocalNed::new(from).observe(&target, 0.0);
        format!(
            "{bin} mark --cot udp://239.2.3.1:6969 --callsign {who} --lat {} --lon {} --height {} \
             --heading {} --pitch {} --for-s 20 2>> {{err}}.{who} &",
            from.lat_deg(),
            from.lon_deg(),
            from.height_m,
            o.bearing_rad.to_degrees(),
            o.geometric_elevation_rad.to_degrees(),
            bin = env!("CARGO_BIN_EXE_sightline"),
        )
    };
    let dir = temp("marks");
    let frames = dir.join("frames");
    let err = dir.join("stderr");
    let script = format!(
        "ip link set lo up && ip route add 224.0.0.0/4 dev lo || exit 1; {ma} {mb} \
         for who in Alpha Bravo; do n=0; until grep -q marking {{err}}.$who 2>/dev/null; do \
             n=$((n+1)); [ $n -gt 600 ] && exit 3; sleep 0.1; done; done; \
         {bin} view --headless {frames} --cot udp://239.2.3.1:6969 --callsign Viewer \
             --uncalibrated --display handheld --size 640x360 --frame-rate 20 \
             --max-frames 160 2>> {{err}}; s=$?; wait; exit $s",
        ma = mark("Alpha", eye),
        mb = mark("Bravo", bravo),
        bin = env!("CARGO_BIN_EXE_sightline"),
        frames = frames.display(),
    )
    .replace("{err}", &err.display().to_string());
    let status = Command::new("unshare").args(["-rn", "sh", "-c", &script]).status().expect("runs");
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    assert!(status.success(), "{stderr}");
    // Each mark process writes its own file: two writers on one file interleave their
    // lines (CI saw "marked marked …" and counted neither). The viewer starts once both
    // are sending (their "marking" line: a loaded machine may take seconds to start
    // them, and the head looks toward the target only in its first seconds).
    for who in ["Alpha", "Bravo"] {
        let said = std::fs::read_to_string(format!("{}.{who}", err.display())).unwrap_or_default();
        assert_eq!(said.matches("(u-rb-a);").count(), 1, "{who} marked a bearing line: {said}");
    }
    let mut crossing = 0;
    let mut worst_m = 0.0f64;
    for k in 0..160 {
        let Ok(text) = std::fs::read_to_string(frames.join(format!("frame-{k:05}.json"))) else {
            continue;
        };
        let doc: serde_json::Value = serde_json::from_str(&text).expect("labels JSON");
        for l in doc["labels"].as_array().expect("labels") {
            if l["source"].as_str().is_some_and(|s| s.starts_with("triangulated:"))
                && l["shown"] == true
            {
                crossing += 1;
                let r = l["range_m"].as_f64().expect("range");
                worst_m = worst_m.max((r - eye.to_ecef().0.distance(target.to_ecef().0)).abs());
            }
        }
    }
    assert!(crossing >= 10, "the crossing labelled in {crossing} frames\n{stderr}");
    // Exact sightings: the crossing is the target (its range from the viewer to a metre).
    assert!(worst_m < 1.0, "{worst_m} m");
    std::fs::remove_dir_all(&dir).ok();
}
