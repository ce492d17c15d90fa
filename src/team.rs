//! `sightline mark`: mark a line of sight for a TAK team from the command line — from a
//! known position along a known bearing (a surveyor's sight, a fixed camera, a test) —
//! as the viewer's M key does from the tracked one.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use sightline_core::geo::Geodetic;
use sightline_cot::tls::{PASSWORD_ENV, TlsClient};
use sightline_cot::{Identity, Lookout, Team, net::Endpoint};

/// The team's links, for `view` and `mark`.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct CotArgs {
    /// Share with a TAK team over Cursor-on-Target (repeatable): `udp://239.2.3.1:6969`
    /// (TAK's multicast), `udp://HOST:4242[?listen=PORT]` (one peer, unicast),
    /// `tcp://HOST:8087` or `tls://HOST:8089` (a TAK server; TLS with --cot-cert and
    /// --cot-ca). Received points and members are labelled; our position and line of
    /// sight go out.
    #[arg(long, value_name = "URL")]
    pub cot: Vec<Endpoint>,
    #[arg(long, help = "Our callsign on --cot (default Sightline-<pid>)")]
    pub callsign: Option<String>,
    /// Our client certificate and key for tls:// (PKCS#12, as a TAK server issues them;
    /// the password in $SIGHTLINE_COT_CERT_PASSWORD)
    #[arg(long, value_name = "FILE.p12")]
    pub cot_cert: Option<PathBuf>,
    /// The CA certificates the TAK server's certificate must be signed by: its
    /// truststore (`truststore-root.p12`, the same password), or PEM or DER
    #[arg(long, value_name = "FILE")]
    pub cot_ca: Option<PathBuf>,
    /// The name the server's certificate must carry, where it is not the host in the
    /// tls:// URL (a server reached by an address its certificate does not list)
    #[arg(long, value_name = "NAME")]
    pub cot_server_name: Option<String>,
}

impl CotArgs {
    /// The TLS identity, where a `tls://` link needs one: loaded now, so a wrong
    /// password or file is said at start.
    pub fn tls(&self) -> Result<Option<TlsClient>> {
        let wants = self.cot.iter().any(|e| matches!(e, Endpoint::Tls { .. }));
        match (wants, &self.cot_cert, &self.cot_ca) {
            (false, None, None) if self.cot_server_name.is_none() => Ok(None),
            (false, ..) => {
                anyhow::bail!("--cot-cert, --cot-ca, --cot-server-name: only for a tls:// --cot")
            }
            (true, None, _) => {
                anyhow::bail!("--cot tls://…: needs --cot-cert FILE.p12 (our certificate)")
            }
            (true, Some(_), None) => anyhow::bail!(
                "--cot tls://…: needs --cot-ca FILE (the CA that signed the server's certificate: TAK's truststore-root.p12)"
            ),
            (true, Some(cert), Some(ca)) => {
                let password = std::env::var(PASSWORD_ENV).unwrap_or_default();
                TlsClient::load(cert, ca, &password, self.cot_server_name.as_deref())
                    .map(Some)
                    .map_err(|e| anyhow::anyhow!("{e} (the password is ${PASSWORD_ENV})"))
            }
        }
    }
}

#[derive(clap::Args)]
pub struct MarkArgs {
    /// Where to send it: the team's links (at least one --cot)
    #[command(flatten)]
    cot: CotArgs,
    #[arg(long, allow_hyphen_values = true, help = "Where the sight is taken: latitude, degrees")]
    lat: f64,
    #[arg(long, allow_hyphen_values = true, help = "Longitude, degrees")]
    lon: f64,
    #[arg(long, allow_hyphen_values = true, help = "Height of the eye above sea level, m")]
    height: f64,
    #[arg(long, allow_hyphen_values = true, help = "True bearing of the line of sight, degrees")]
    heading: f64,
    #[arg(
        long,
        default_value_t = 0.0,
        allow_hyphen_values = true,
        help = "Its elevation, degrees"
    )]
    pitch: f64,
    /// The range to what is sighted, m: a spot marker there (without: a bearing line)
    #[arg(long)]
    range: Option<f64>,
    /// Send it again every second for this long, s (a datagram sent once can be missed)
    #[arg(long, default_value_t = 0.0)]
    for_s: f64,
}

pub fn mark(args: &MarkArgs) -> Result<()> {
    let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
    anyhow::ensure!(
        ok(args.lat, -90.0, 90.0) && ok(args.lon, -180.0, 180.0) && ok(args.height, -1000.0, 1e5),
        "--lat, --lon, --height: not a position"
    );
    anyhow::ensure!(
        ok(args.pitch, -90.0, 90.0) && args.heading.is_finite(),
        "--heading, --pitch: not a direction"
    );
    anyhow::ensure!(
        args.for_s.is_finite() && (0.0..=3600.0).contains(&args.for_s),
        "--for-s: 0 to 3600"
    );
    let max_range = sightline_cot::team::MAX_MARK_RANGE_M;
    anyhow::ensure!(
        args.range.is_none_or(sightline_cot::team::is_mark_range),
        "--range: a range in (0, {max_range}] m"
    );
    anyhow::ensure!(!args.cot.cot.is_empty(), "--cot URL: where to send the mark");
    let tls = args.cot.tls()?;
    let me = Identity::new(args.cot.callsign.as_deref());
    let mut team =
        Team::open(&args.cot.cot, tls.as_ref(), me).map_err(anyhow::Error::msg).context("--cot")?;
    let at = Lookout {
        position: Geodetic::from_degrees(args.lat, args.lon, args.height),
        azimuth_deg: args.heading,
        elevation_deg: args.pitch,
        hfov_deg: 0.0,
    };
    let event = team.mark(sightline_cot::now_s(), &at, |_, _| None, args.range);
    let start = std::time::Instant::now();
    eprintln!(
        "sightline: marking {} ({}), again every second for {} s",
        event.uid, event.kind, args.for_s
    );
    loop {
        std::thread::sleep(
            std::time::Duration::from_secs(1)
                .min(std::time::Duration::from_secs_f64(args.for_s.max(0.2))),
        );
        if start.elapsed().as_secs_f64() >= args.for_s {
            break;
        }
        team.links.send(&event);
    }
    eprintln!(
        "sightline: marked {} ({}); cot: {}",
        event.uid,
        event.kind,
        team.links.stats.summary()
    );
    // A link that fails does not fail the command (a team's other links may carry the
    // mark), but a mark that went out on none says why it may not have.
    if team.links.stats.sent.load(std::sync::atomic::Ordering::Relaxed) == 0 {
        let said = team.links.stats.problems.lock().map_or(0, |p| p.len());
        eprintln!(
            "sightline: the mark went out on no link{}",
            if said == 0 {
                ": none connected in time (a server that is down is retried quietly; a longer --for-s waits for it)"
            } else {
                " (above: why)"
            }
        );
    }
    Ok(())
}
