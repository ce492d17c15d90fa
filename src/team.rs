//! `sightline mark`: mark a line of sight for a TAK team from the command line — from a
//! known position along a known bearing (a surveyor's sight, a fixed camera, a test) —
//! as the viewer's M key does from the tracked one.

use anyhow::{Context as _, Result};
use sightline_core::cot::{Identity, Lookout, Team, net::Endpoint};
use sightline_core::geo::Geodetic;

#[derive(clap::Args)]
pub struct MarkArgs {
    /// Where to send it (repeatable): `udp://239.2.3.1:6969` or `tcp://HOST:PORT`
    #[arg(long, value_name = "URL", required = true)]
    cot: Vec<Endpoint>,
    #[arg(long, help = "Our callsign (default Sightline-<pid>)")]
    callsign: Option<String>,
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
    let me = Identity::new(args.callsign.as_deref());
    let mut team = Team::open(&args.cot, me).map_err(anyhow::Error::msg).context("--cot")?;
    let at = Lookout {
        position: Geodetic::from_degrees(args.lat, args.lon, args.height),
        azimuth_deg: args.heading,
        elevation_deg: args.pitch,
        hfov_deg: 0.0,
    };
    let event = team.mark(sightline_core::cot::now_s(), &at, |_, _| None, args.range);
    let start = std::time::Instant::now();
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
    Ok(())
}
