//! The sun's position against an independent ephemeris: pysolar (PyPI; NREL's Solar
//! Position Algorithm, Reda and Andreas 2004, ±0.0003°), run here on the same places and
//! moments. The asked accuracy: 0.02° (a sun sighting's reference for the compass map).

use std::io::Write as _;
use std::process::{Command, Stdio};

use sightline_core::geo::Geodetic;
use sightline_core::sun;

/// pysolar's azimuth (clockwise from north) and geometric elevation (its refraction
/// off: pressure 0), degrees, for each (lat, lon, unix seconds).
const PYSOLAR: &str = r"
import sys, datetime
from pysolar.solar import get_altitude, get_azimuth
for line in sys.stdin:
    lat, lon, t = map(float, line.split())
    when = datetime.datetime.fromtimestamp(t, tz=datetime.timezone.utc)
    print(get_azimuth(lat, lon, when), get_altitude(lat, lon, when, pressure=0))
";

#[test]
fn the_sun_is_where_pysolar_puts_it_within_two_hundredths_of_a_degree() {
    let Ok(mut child) = Command::new("python3")
        .args(["-c", PYSOLAR])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    else {
        sightline_testdata::skip("the_sun_is_where_pysolar_puts_it", "python3");
        return;
    };
    // Places from 60° S to 70° N, moments from 1990 to 2040 at every hour of the day.
    let mut cases = Vec::new();
    let mut k = 0u32;
    for year in (1990..=2040).step_by(5) {
        for (month, day) in [(1u8, 15u8), (3, 21), (6, 21), (9, 1), (12, 13)] {
            for hour in (0..24).step_by(3) {
                let lat = -60.0 + f64::from(k * 37 % 131);
                let lon = -180.0 + f64::from(k * 53 % 360);
                let t = sun::unix_s(year, month, day, f64::from(hour) * 3600.0 + 1234.5)
                    .expect("a date");
                cases.push((lat, lon, t));
                k += 1;
            }
        }
    }
    let mut input = String::new();
    for (a, b, t) in &cases {
        use std::fmt::Write as _;
        let _ = writeln!(input, "{a} {b} {t}");
    }
    child.stdin.take().expect("stdin").write_all(input.as_bytes()).expect("writes");
    let out = child.wait_with_output().expect("runs");
    if !out.status.success() {
        let why = String::from_utf8_lossy(&out.stderr);
        assert!(why.contains("No module named"), "pysolar failed: {why}");
        sightline_testdata::skip(
            "the_sun_is_where_pysolar_puts_it",
            "pysolar (python3 -m pip install pysolar)",
        );
        return;
    }
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let (mut worst, mut compared, mut sum_sq) = (0f64, 0, 0.0);
    for ((lat, lon, t), line) in cases.iter().zip(text.lines()) {
        let v: Vec<f64> = line.split_whitespace().map(|x| x.parse().expect("a number")).collect();
        let (az, el) = (v[0].to_radians(), v[1].to_radians());
        // Above the horizon only (a sighting needs the sun in the sky).
        if el < 0.0 {
            continue;
        }
        let ours = sun::position(&Geodetic::from_degrees(*lat, *lon, 0.0), *t);
        // The angle between the two directions on the sky.
        let dir = |a: f64, e: f64| glam::DVec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
        let d = dir(az, el).angle_between(dir(ours.azimuth_rad, ours.elevation_rad)).to_degrees();
        assert!(
            d < 0.02,
            "{lat}° {lon}° at {t} s: ours {:.4}° / {:.4}°, pysolar {:.4}° / {:.4}° ({d:.4}° apart)",
            ours.azimuth_rad.to_degrees(),
            ours.elevation_rad.to_degrees(),
            v[0],
            v[1]
        );
        worst = worst.max(d);
        sum_sq += d * d;
        compared += 1;
    }
    assert!(compared > 100, "{compared} positions above the horizon");
    let rms = (sum_sq / f64::from(compared)).sqrt();
    println!("{compared} positions, worst {worst:.4}°, RMS {rms:.4}° from pysolar");
}
