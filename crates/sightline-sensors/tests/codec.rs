//! The session log's codec: every kind of sample, typed as the simulator makes it, through
//! the text a log stores and back. What comes back is the sample to the codec's stated
//! resolution (`sensors::codec`'s module docs), and the text is a fixed point: encoding
//! what was decoded writes the same line again.

use glam::{DQuat, DVec3};
use proptest::prelude::*;
use serde_json::Value;
use sightline_core::geo::Geodetic;
use sightline_sensors::nmea::{
    Data, Date, Gga, Gll, Gsa, Hdg, Heading, Hpr, Mode, Rmc, Sentence, Status, Vtg, Zda,
};
use sightline_sensors::{
    AccelSample, CompassReading, Event, FixQuality, GyroSample, MagSample, Sample, Truth, codec,
};

/// `v` on a grid of `step` (what a device of that resolution sends).
fn grid(lo: i64, hi: i64, step: f64) -> impl Strategy<Value = f64> {
    (lo..=hi).prop_map(move |k| k as f64 * step)
}

fn maybe<T: std::fmt::Debug + Clone>(
    s: impl Strategy<Value = T>,
) -> impl Strategy<Value = Option<T>> {
    prop::option::weighted(0.8, s)
}

fn vec3(limit: i64, step: f64) -> impl Strategy<Value = DVec3> {
    [grid(-limit, limit, step), grid(-limit, limit, step), grid(-limit, limit, step)]
        .prop_map(DVec3::from_array)
}

fn time_s() -> impl Strategy<Value = f64> {
    (0..8_640_000i64).prop_map(|cs| cs as f64 / 100.0)
}

/// Degrees on the 0.0001′ grid of `ddmm.mmmm`.
fn coordinate(max_deg: i64) -> impl Strategy<Value = f64> {
    (-max_deg * 600_000 + 1..max_deg * 600_000).prop_map(|k| k as f64 / 600_000.0)
}

fn tenth(lo: i64, hi: i64) -> impl Strategy<Value = f64> {
    grid(lo * 10, hi * 10, 0.1)
}

fn date() -> impl Strategy<Value = Date> {
    (1980u16..2080, 1u8..=12, 1u8..=28).prop_map(|(year, month, day)| Date { year, month, day })
}

fn mode() -> impl Strategy<Value = Mode> {
    prop::sample::select(vec![
        Mode::Autonomous,
        Mode::Differential,
        Mode::Estimated,
        Mode::FloatRtk,
        Mode::Manual,
        Mode::NoFix,
        Mode::Precise,
        Mode::Rtk,
        Mode::Simulated,
    ])
}

fn status() -> impl Strategy<Value = Status> {
    prop::sample::select(vec![Status::Valid, Status::Invalid])
}

fn letter(letters: &'static str) -> impl Strategy<Value = char> {
    prop::sample::select(letters.chars().collect::<Vec<_>>())
}

/// The GGA quality a code stands for (NMEA 0183: 3 is PPS, counted as GPS).
fn quality(code: u8) -> FixQuality {
    match code {
        0 => FixQuality::None,
        2 => FixQuality::Dgps,
        4 => FixQuality::Rtk,
        5 => FixQuality::FloatRtk,
        6 => FixQuality::Estimated,
        7 => FixQuality::Manual,
        8 => FixQuality::Simulated,
        _ => FixQuality::Gps,
    }
}

fn gga() -> impl Strategy<Value = Data> {
    (
        (maybe(time_s()), maybe(coordinate(90)), maybe(coordinate(180))),
        (maybe(0u8..=8), maybe(0u8..=99), maybe(tenth(0, 99))),
        (maybe(tenth(-400, 9000)), maybe(tenth(-110, 110))),
        (maybe(tenth(0, 999)), maybe(0u16..=9999)),
    )
        .prop_map(|((t, lat, lon), (q, sats, hdop), (h, geoid), (age, station))| {
            Data::Gga(Gga {
                time_s: t,
                lat_deg: lat,
                lon_deg: lon,
                quality_code: q,
                quality: q.map(quality),
                satellites: sats,
                hdop,
                height_m: h,
                geoid_sep_m: geoid,
                dgps_age_s: age,
                dgps_station: station,
            })
        })
}

fn rmc() -> impl Strategy<Value = Data> {
    (
        (maybe(time_s()), maybe(status()), maybe(coordinate(90)), maybe(coordinate(180))),
        (maybe(tenth(0, 999)), maybe(tenth(0, 359)), maybe(date()), maybe(tenth(-90, 90))),
        (maybe(mode()), maybe(letter("SCUV"))),
    )
        .prop_map(|((t, st, lat, lon), (speed, track, date, var), (m, nav))| {
            Data::Rmc(Rmc {
                time_s: t,
                status: st,
                lat_deg: lat,
                lon_deg: lon,
                speed_knots: speed,
                track_deg: track,
                date,
                magvar_deg: var,
                mode: m,
                nav_status: nav,
            })
        })
}

fn gsa() -> impl Strategy<Value = Data> {
    (
        maybe(letter("AM")),
        maybe(1u8..=3),
        prop::collection::vec(1u16..=999, 0..=12),
        (maybe(tenth(0, 99)), maybe(tenth(0, 99)), maybe(tenth(0, 99))),
        maybe(1u8..=15),
    )
        .prop_map(|(selection, fix_type, satellites, (pdop, hdop, vdop), system_id)| {
            Data::Gsa(Gsa { selection, fix_type, satellites, pdop, hdop, vdop, system_id })
        })
}

fn other_data() -> impl Strategy<Value = (String, Data)> {
    (
        prop::sample::select(vec!["GSV", "TXT", "PGRME", "PUBX"]),
        prop::collection::vec("[A-Z0-9.]{0,6}", 0..8),
    )
        .prop_map(|(kind, fields)| {
            let talker = if kind.starts_with('P') { "P" } else { "GP" };
            (talker.to_owned(), Data::Other { kind: kind.to_owned(), fields })
        })
}

fn sentence() -> impl Strategy<Value = Sentence> {
    let gp = |d: BoxedStrategy<Data>| d.prop_map(|d| ("GP".to_owned(), d)).boxed();
    let data = prop_oneof![
        gp(gga().boxed()),
        gp(rmc().boxed()),
        gp(gsa().boxed()),
        gp((
            maybe(coordinate(90)),
            maybe(coordinate(180)),
            maybe(time_s()),
            maybe(status()),
            maybe(mode())
        )
            .prop_map(|(lat, lon, t, st, m)| Data::Gll(Gll {
                lat_deg: lat,
                lon_deg: lon,
                time_s: t,
                status: st,
                mode: m,
            }))
            .boxed()),
        gp((
            maybe(tenth(0, 359)),
            maybe(tenth(0, 359)),
            maybe(tenth(0, 999)),
            maybe(tenth(0, 999)),
            maybe(mode())
        )
            .prop_map(|(track, mag, kn, kmh, m)| Data::Vtg(Vtg {
                track_deg: track,
                track_mag_deg: mag,
                speed_knots: kn,
                speed_kmh: kmh,
                mode: m,
            }))
            .boxed()),
        gp((maybe(time_s()), maybe(date()), maybe(-13i8..=13), maybe(0u8..=59))
            .prop_map(|(t, date, zh, zm)| Data::Zda(Zda {
                time_s: t,
                date,
                zone_hours: zh,
                zone_minutes: zm,
            }))
            .boxed()),
        maybe(tenth(0, 359))
            .prop_map(|h| ("HE".to_owned(), Data::Hdt(Heading { heading_deg: h })))
            .boxed(),
        maybe(tenth(0, 359))
            .prop_map(|h| ("HC".to_owned(), Data::Hdm(Heading { heading_deg: h })))
            .boxed(),
        (maybe(tenth(0, 359)), maybe(tenth(-30, 30)), maybe(tenth(-90, 90)))
            .prop_map(|(h, dev, var)| (
                "HC".to_owned(),
                Data::Hdg(Hdg { heading_deg: h, deviation_deg: dev, variation_deg: var })
            ))
            .boxed(),
        (
            (maybe(tenth(0, 359)), maybe(letter("CLMNOPV"))),
            (maybe(tenth(-90, 90)), maybe(letter("CLMNOPV"))),
            (maybe(tenth(-180, 180)), maybe(letter("CLMNOPV"))),
        )
            .prop_map(|((h, hs), (p, ps), (r, rs))| (
                "P".to_owned(),
                Data::Ptnthpr(Hpr {
                    heading_deg: h,
                    heading_status: hs,
                    pitch_deg: p,
                    pitch_status: ps,
                    roll_deg: r,
                    roll_status: rs,
                })
            ))
            .boxed(),
        other_data().boxed(),
    ];
    (data, any::<bool>()).prop_map(|((talker, data), checksum_present)| Sentence {
        talker,
        checksum_present,
        data,
        warnings: Vec::new(),
    })
}

fn compass() -> impl Strategy<Value = CompassReading> {
    (
        (maybe(tenth(0, 359)), maybe(tenth(-80, 80)), maybe(tenth(-180, 180))),
        (maybe(vec3(100_000, 0.01)), maybe(tenth(-40, 85))),
        prop::sample::select(vec![0u16, 0x002, 0x004, 0x010]),
    )
        .prop_map(|((h, p, r), (field, temp), code)| CompassReading {
            t_s: 0.0,
            heading_rad: h.map(f64::to_radians),
            pitch_rad: p.map(f64::to_radians),
            roll_rad: r.map(f64::to_radians),
            field_ut: field,
            temperature_c: temp,
            error_code: code,
            // tcm2::parse: no E002/E004, a heading, a pitch within ±90°.
            usable: code & 0x006 == 0 && h.is_some(),
        })
}

fn quaternion() -> impl Strategy<Value = DQuat> {
    [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]
        .prop_filter("not near zero", |v| v.iter().map(|x| x * x).sum::<f64>() > 0.01)
        .prop_map(|[w, x, y, z]| DQuat::from_xyzw(x, y, z, w).normalize())
}

fn sample() -> impl Strategy<Value = Sample> {
    prop_oneof![
        sentence().prop_map(|s| {
            let fix = s.fix(0.0);
            Sample::Nmea(Box::new(s), fix)
        }),
        compass().prop_map(Sample::Tcm2),
        (vec3(50_000_000, 1e-5), maybe(grid(0, 1_000_000_000, 1e-6))).prop_map(|(dps, dev)| {
            Sample::Gyro(GyroSample {
                t_s: 0.0,
                rate_rps: dps * std::f64::consts::PI / 180.0,
                device_t_s: dev,
            })
        }),
        vec3(20_000_000, 1e-5)
            .prop_map(|a| Sample::Accel(AccelSample { t_s: 0.0, specific_force_mps2: a })),
        vec3(10_000_000, 1e-4).prop_map(|b| Sample::Mag(MagSample { t_s: 0.0, field_ut: b })),
        (quaternion(), maybe((coordinate(89), coordinate(180), grid(-500_000, 9_000_000, 0.001))))
            .prop_map(|(q, pos)| Sample::Truth(Truth {
                t_s: 0.0,
                ned_from_sensor: q,
                position: pos.map(|(lat, lon, h)| Geodetic::from_degrees(lat, lon, h)),
            })),
        ("[a-z]{1,10}", "([A-Za-z0-9_.-]+( [A-Za-z0-9_.-]+)*)?")
            .prop_map(|(kind, args)| { Sample::Event(Event { t_s: 0.0, kind, args }) }),
        ("x[a-z]{0,7}", "[ -~]{0,40}").prop_map(|(stream, payload)| Sample::Unknown {
            stream,
            payload: payload.trim().to_owned(),
        }),
    ]
}

fn line(sample: &Sample) -> String {
    let mut payload = String::new();
    codec::encode(sample, &mut payload);
    format!("{} {payload}", codec::stream(sample))
}

/// Numbers within `tol` of each other, everything else equal.
fn json_close(a: &Value, b: &Value, tol: f64) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            (x.as_f64().unwrap_or(f64::NAN) - y.as_f64().unwrap_or(f64::NAN)).abs() <= tol
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| json_close(p, q, tol))
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| json_close(v, w, tol)))
        }
        _ => a == b,
    }
}

/// Whether `back` is `sent` to the codec's resolution.
fn same_to_resolution(sent: &Sample, back: &Sample) -> bool {
    let deg = |r: Option<f64>| r.map(f64::to_degrees);
    let within = |a: Option<f64>, b: Option<f64>, tol: f64| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= tol,
        (a, b) => a.is_none() && b.is_none(),
    };
    match (sent, back) {
        (Sample::Nmea(a, fa), Sample::Nmea(b, fb)) => {
            a.talker == b.talker
                && a.checksum_present == b.checksum_present
                && json_close(&a.to_json(), &b.to_json(), 1e-9)
                && fa.is_some() == fb.is_some()
        }
        (Sample::Tcm2(a), Sample::Tcm2(b)) => {
            within(deg(a.heading_rad), deg(b.heading_rad), 0.05 + 1e-9)
                && within(deg(a.pitch_rad), deg(b.pitch_rad), 0.05 + 1e-9)
                && within(deg(a.roll_rad), deg(b.roll_rad), 0.05 + 1e-9)
                && a.field_ut.is_some() == b.field_ut.is_some()
                && a.field_ut
                    .zip(b.field_ut)
                    .is_none_or(|(x, y)| (x - y).abs().max_element() <= 0.005 + 1e-9)
                && within(a.temperature_c, b.temperature_c, 0.05 + 1e-9)
                && a.error_code == b.error_code
                && a.usable == b.usable
        }
        (Sample::Gyro(a), Sample::Gyro(b)) => {
            ((a.rate_rps - b.rate_rps).abs().max_element()).to_degrees() <= 0.5e-5 + 1e-9
                && within(a.device_t_s, b.device_t_s, 0.5e-6 + 1e-9)
        }
        (Sample::Accel(a), Sample::Accel(b)) => {
            (a.specific_force_mps2 - b.specific_force_mps2).abs().max_element() <= 0.5e-5 + 1e-9
        }
        (Sample::Mag(a), Sample::Mag(b)) => {
            (a.field_ut - b.field_ut).abs().max_element() <= 0.5e-4 + 1e-9
        }
        (Sample::Truth(a), Sample::Truth(b)) => {
            // Each component within half its 1e-9 step, and by about as much again from
            // renormalizing what was read.
            let (p, q) = (a.ned_from_sensor, b.ned_from_sensor);
            let components =
                (p.to_array().iter().zip(q.to_array())).all(|(x, y)| (x - y).abs() <= 2e-9);
            let position = match (a.position, b.position) {
                (Some(p), Some(q)) => {
                    (p.lat_deg() - q.lat_deg()).abs() <= 0.5e-8 + 1e-12
                        && (p.lon_deg() - q.lon_deg()).abs() <= 0.5e-8 + 1e-12
                        && (p.height_m - q.height_m).abs() <= 0.5e-3 + 1e-9
                }
                (p, q) => p.is_none() && q.is_none(),
            };
            components && position
        }
        (a, b) => a == b,
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn every_sample_kind_round_trips_through_the_log_codec(s in sample()) {
        let text = line(&s);
        let (stream, payload) = text.split_once(' ').expect("a stream and a payload");
        let back = codec::decode(0.0, stream, payload);
        prop_assert!(back.is_ok(), "{text:?} does not decode: {back:?}");
        let back = back.expect("decoded");
        prop_assert!(same_to_resolution(&s, &back), "{s:?}\n → {text:?}\n → {back:?}");
        let again = line(&back);
        if matches!(s, Sample::Truth(_)) {
            // A reader renormalizes the truth quaternion it reads, which may move a
            // component's last printed digit (1e-9) once.
            let numbers = |t: &str| -> Vec<f64> {
                t.split_ascii_whitespace().skip(1).map(|x| x.parse().expect("a number")).collect()
            };
            let (a, b) = (numbers(&again), numbers(&text));
            prop_assert!(a.len() == b.len() && a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 1.01e-9), "{again:?} against {text:?}");
        } else {
            prop_assert_eq!(again, text, "the text is a fixed point");
        }
    }
}
