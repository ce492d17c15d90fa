use super::fields::decimal;
use super::*;

fn ok(line: &str) -> Sentence {
    match parse(line) {
        Ok(s) => s,
        Err(e) => panic!("{line}: {e}"),
    }
}

fn err(line: &str) -> NmeaError {
    match parse(line) {
        Ok(s) => panic!("{line}: accepted as {s:?}"),
        Err(e) => e,
    }
}

/// A sentence that decodes with one field left out: its position stands (where it has
/// one), and the warning names the field.
fn warned(line: &str) -> NmeaError {
    let s = ok(line);
    assert_eq!(s.warnings.len(), 1, "{line}: {:?}", s.warnings);
    if matches!(s.data, Data::Gga(_) | Data::Rmc(_) | Data::Gll(_)) {
        assert!(s.fix(0.0).is_some(), "{line}: the fix is kept");
    }
    s.warnings[0].clone()
}

fn close(a: Option<f64>, b: f64) -> bool {
    a.is_some_and(|a| (a - b).abs() < 1e-9)
}

/// Builds a sentence with a correct checksum from its body.
fn with_checksum(body: &str) -> String {
    crate::framed(body)
}

#[test]
fn gga_from_nmea_rtk() {
    let s = ok(
        "$GNGGA,133900.00,4134.50180323,N,09345.03586581,W,4,19,0.7,280.827,M,-31.442,M,6.0,0002*61\r\n",
    );
    assert_eq!(s.talker, "GN");
    assert!(s.checksum_present);
    let Data::Gga(g) = &s.data else { panic!("{s:?}") };
    assert!(close(g.time_s, 13.0 * 3600.0 + 39.0 * 60.0));
    // Every digit counts: 1e-8 minute is 1.7e-10 degree.
    let lat = g.lat_deg.unwrap_or(f64::NAN);
    assert!((lat - (41.0 + 34.501_803_23 / 60.0)).abs() < 1e-13);
    assert!((lat - (41.0 + 34.501_803_22 / 60.0)).abs() > 1e-10);
    assert!(close(g.lon_deg, -(93.0 + 45.035_865_81 / 60.0)));
    assert_eq!(g.quality, Some(FixQuality::Rtk));
    assert_eq!(g.satellites, Some(19));
    assert!(close(g.hdop, 0.7));
    assert!(close(g.height_m, 280.827));
    assert!(close(g.geoid_sep_m, -31.442));
    assert!(close(g.dgps_age_s, 6.0));
    assert_eq!(g.dgps_station, Some(2));
    let fix = s.fix(12.5).expect("fix");
    assert!((fix.t_s - 12.5).abs() < f64::EPSILON);
    assert_eq!(fix.quality, FixQuality::Rtk);
    assert!((fix.position.height_m - 280.827).abs() < 1e-9);
    assert!((fix.position.lat_deg() - 41.575_030_053_833).abs() < 1e-9);
    let j = s.to_json();
    assert_eq!(j["type"], "GGA");
    assert_eq!(j["quality"], "rtk");
    assert_eq!(j["time"], "13:39:00.000");
    assert_eq!(j["height_m"], 280.827);
}

#[test]
fn gga_quality_digits_and_no_fix() {
    // GPSmap-76S: simulator mode, quality 8.
    let s = ok("$GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,*7F");
    assert_eq!(s.fix(0.0).map(|f| f.quality), Some(FixQuality::Simulated));
    // telit-he910: no fix, all empty.
    let s = ok("$GPGGA,,,,,,0,00,99.99,,,,,,*48");
    let Data::Gga(g) = &s.data else { panic!() };
    assert_eq!((g.time_s, g.lat_deg, g.height_m), (None, None, None));
    assert_eq!(g.quality, Some(FixQuality::None));
    assert!(s.fix(0.0).is_none());
    for (digit, q) in [
        (3, FixQuality::Gps),
        (5, FixQuality::FloatRtk),
        (6, FixQuality::Estimated),
        (7, FixQuality::Manual),
    ] {
        let line = with_checksum(&format!(
            "GPGGA,125106,3854.5087,N,07726.4523,W,{digit},10,2.0,268.8,M,-33.9,M,,"
        ));
        assert_eq!(ok(&line).fix(0.0).map(|f| f.quality), Some(q));
    }
    let e = err(&with_checksum("GPGGA,125106,3854.5087,N,07726.4523,W,9,10,2.0,268.8,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 6, name: "quality", .. }), "{e}");
}

#[test]
fn rmc_from_quectel_with_nmea_411_nav_status() {
    let s = ok("$GPRMC,022021.00,A,3644.759368,S,17444.072860,E,0.0,301.9,071020,18.3,E,A,V*6E");
    let Data::Rmc(r) = &s.data else { panic!() };
    assert!(close(r.time_s, 2.0 * 3600.0 + 20.0 * 60.0 + 21.0));
    assert_eq!(r.status, Some(Status::Valid));
    assert!(close(r.lat_deg, -(36.0 + 44.759_368 / 60.0)));
    assert!(close(r.lon_deg, 174.0 + 44.072_86 / 60.0));
    assert!(close(r.speed_knots, 0.0));
    assert!(close(r.track_deg, 301.9));
    assert_eq!(r.date, Some(Date { year: 2020, month: 10, day: 7 }));
    assert!(close(r.magvar_deg, 18.3));
    assert_eq!(r.mode, Some(Mode::Autonomous));
    assert_eq!(r.nav_status, Some('V'));
    let fix = s.fix(1.0).expect("fix");
    assert!(fix.position.height_m.is_nan());
    assert_eq!(fix.quality, FixQuality::Gps);
    assert_eq!(s.to_json()["time"], "2020-10-07T02:20:21.000Z");
}

#[test]
fn rmc_void_and_old_style_and_1990s_date() {
    // GPSmap-76S: status V, simulator mode, magvar W.
    let s = ok("$GPRMC,125106,V,3854.5087,N,07726.4523,W,0.0,0.0,241011,10.5,W,S*28");
    let Data::Rmc(r) = &s.data else { panic!() };
    assert!(close(r.magvar_deg, -10.5));
    assert!(s.fix(0.0).is_none());
    // An NMEA 2.0 RMC (no mode letter) from 1999.
    let s = ok(&with_checksum("GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,191199,020.3,E"));
    let Data::Rmc(r) = &s.data else { panic!() };
    assert_eq!(r.date, Some(Date { year: 1999, month: 11, day: 19 }));
    assert_eq!(s.fix(0.0).map(|f| f.quality), Some(FixQuality::Gps));
    // Mode N: no fix even with status A.
    let s = ok(&with_checksum("GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,191199,020.3,E,N"));
    assert!(s.fix(0.0).is_none());
    // 30 February is not a date: the position stands, the date is left out and named.
    let line = with_checksum("GPRMC,225446,A,4916.45,N,12311.12,W,000.5,054.7,300299,020.3,E");
    let e = warned(&line);
    assert!(matches!(e, NmeaError::Field { index: 9, name: "date", .. }), "{e}");
    assert!(matches!(ok(&line).data, Data::Rmc(Rmc { date: None, .. })));
}

#[test]
fn gsa_with_beidou_and_system_id() {
    let s = ok("$BDGSA,A,3,214,,,,,,,,,,,,2.1,1.1,1.7*11");
    assert_eq!(s.talker, "BD");
    let Data::Gsa(g) = &s.data else { panic!() };
    assert_eq!(g.selection, Some('A'));
    assert_eq!(g.fix_type, Some(3));
    assert_eq!(g.satellites, vec![214]);
    assert!(close(g.pdop, 2.1) && close(g.hdop, 1.1) && close(g.vdop, 1.7));
    assert_eq!(g.system_id, None);
    let s = ok("$GPGSA,A,2,06,07,11,19,22,28,30,,,,,,1.4,1.1,0.8,1*23");
    let Data::Gsa(g) = &s.data else { panic!() };
    assert_eq!(g.satellites.len(), 7);
    assert_eq!(g.system_id, Some(1));
    assert_eq!(s.to_json()["fix"], "2d");
}

#[test]
fn gll_valid_void_and_empty() {
    let s = ok("$GPGLL,3854.5087,N,07726.4523,W,125106,V,S*55");
    let Data::Gll(g) = &s.data else { panic!() };
    assert_eq!(g.status, Some(Status::Invalid));
    assert_eq!(g.mode, Some(Mode::Simulated));
    assert!(s.fix(0.0).is_none());
    let s = ok("$GPGLL,,,,,,V,N*64");
    let Data::Gll(g) = &s.data else { panic!() };
    assert_eq!((g.lat_deg, g.lon_deg, g.time_s), (None, None, None));
    let s = ok(&with_checksum("GPGLL,5050.4126,N,00420.8228,E,101500.00,A,A"));
    let fix = s.fix(3.0).expect("fix");
    assert!((fix.position.lon_deg() - (4.0 + 20.8228 / 60.0)).abs() < 1e-9);
    assert_eq!(fix.utc_time_s, Some(36900.0));
}

#[test]
fn vtg_both_forms() {
    let s = ok("$GPVTG,301.9,T,283.6,M,0.0,N,0.0,K,A*27");
    let Data::Vtg(v) = &s.data else { panic!() };
    assert!(close(v.track_deg, 301.9) && close(v.track_mag_deg, 283.6));
    assert_eq!(v.mode, Some(Mode::Autonomous));
    let s = ok("$GPVTG,,T,,M,,N,,K,N*2C");
    let Data::Vtg(v) = &s.data else { panic!() };
    assert_eq!((v.track_deg, v.speed_knots), (None, None));
    let s = ok(&with_checksum("GPVTG,054.7,034.4,005.5,010.2"));
    let Data::Vtg(v) = &s.data else { panic!() };
    assert!(close(v.speed_kmh, 10.2));
}

#[test]
fn zda_with_zone() {
    let s = ok("$GPZDA,094737,20,08,2018,-01,00*6B");
    let Data::Zda(z) = &s.data else { panic!() };
    assert!(close(z.time_s, 9.0 * 3600.0 + 47.0 * 60.0 + 37.0));
    assert_eq!(z.date, Some(Date { year: 2018, month: 8, day: 20 }));
    assert_eq!((z.zone_hours, z.zone_minutes), (Some(-1), Some(0)));
    assert_eq!(s.to_json()["time"], "2018-08-20T09:47:37.000Z");
    let e = err(&with_checksum("GPZDA,094737,20,,2018,-01,00"));
    assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
}

#[test]
fn headings() {
    // bundg_zeus_9: HDG with deviation and no variation.
    let s = ok("$SDHDG,228.5,,,1.3,E*3A");
    let Data::Hdg(h) = &s.data else { panic!() };
    assert!(close(h.heading_deg, 228.5));
    assert_eq!(h.deviation_deg, None);
    assert!(close(h.variation_deg, 1.3));
    assert!(close(s.heading_deg(), 228.5));
    assert_eq!(s.heading(), Some((228.5, HeadingRef::Magnetic)));
    let s = ok(&with_checksum("HCHDG,101.1,2.0,W,,"));
    assert!(close(s.heading_deg(), 99.1));
    let s = ok(&with_checksum("HEHDT,274.07,T"));
    assert_eq!(s.heading(), Some((274.07, HeadingRef::True)));
    assert_eq!(s.to_json()["heading_ref"], "true");
    let s = ok(&with_checksum("HCHDM,238.5,M"));
    assert!(close(s.heading_deg(), 238.5));
    let e = err(&with_checksum("HCHDM,238.5,T"));
    assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
    let s = ok("$PTNTHPR,85.9,N,-0.9,N,0.8,N*2C");
    assert_eq!(s.talker, "P");
    let Data::Ptnthpr(h) = &s.data else { panic!("{s:?}") };
    assert!(close(h.heading_deg, 85.9) && close(h.pitch_deg, -0.9) && close(h.roll_deg, 0.8));
    assert_eq!(
        (h.heading_status, h.pitch_status, h.roll_status),
        (Some('N'), Some('N'), Some('N'))
    );
    assert_eq!(s.to_json()["pitch_deg"], -0.9);
    assert!(close(s.heading_deg(), 85.9));
}

#[test]
fn other_and_proprietary_sentences() {
    let s = ok("$PGRME,7.6,M,41.7,M,42.4,M*2F");
    assert_eq!((s.talker.as_str(), s.kind()), ("P", "PGRME"));
    let s = ok("$PTNTHTM,14223,N,169,N,-43,N,13641,2454*15");
    assert_eq!(s.kind(), "PTNTHTM");
    assert!(s.heading_deg().is_none());
    let s = ok("$GPGSV,3,3,10,24,06,166,35,28,09,271,36*7D");
    assert_eq!(s.kind(), "GSV");
    assert_eq!(s.to_json()["fields"][0], "3");
    let s = ok(&with_checksum("AIVDM,1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0").replacen('$', "!", 1));
    assert_eq!((s.talker.as_str(), s.kind()), ("AI", "VDM"));
}

#[test]
fn checksum_mismatch_bad_field_and_absence() {
    let e = err("$GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,*7E");
    assert_eq!(e, NmeaError::Checksum { expected: 0x7F, found: 0x7E });
    assert!(e.to_string().contains("checksum"));
    assert!(matches!(err("$GPGLL,,,,,,V,N*6"), NmeaError::BadChecksumField { .. }));
    assert!(matches!(err("$GPGLL,,,,,,V,N*6G"), NmeaError::BadChecksumField { .. }));
    assert!(matches!(err("$GPGLL,,,,,,V,N*64x"), NmeaError::BadChecksumField { .. }));
    // Lower-case hex is fine; no checksum is fine and reported.
    assert!(ok("$GPGLL,,,,,,V,N*64").checksum_present);
    assert!(ok("$BDGSA,A,3,214,,,,,,,,,,,,2.1,1.1,1.7*11 \r\n").checksum_present);
    let s = ok("$GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,");
    assert!(!s.checksum_present);
    assert!(s.fix(0.0).is_some());
}

#[test]
fn empty_fields_are_none() {
    let s = ok("$GPRMC,,V,,,,,,,,,,N*53");
    let Data::Rmc(r) = &s.data else { panic!() };
    assert_eq!(r.time_s, None);
    assert_eq!(r.lat_deg, None);
    assert_eq!(r.date, None);
    assert_eq!(r.mode, Some(Mode::NoFix));
    let j = s.to_json();
    assert!(j.get("lat_deg").is_none());
    assert_eq!(j["status"], "invalid");
    // A latitude without its hemisphere is an error naming the hemisphere field.
    let e = err(&with_checksum("GPGLL,3854.5087,,07726.4523,W,125106,A,A"));
    assert!(matches!(e, NmeaError::Field { index: 2, name: "N/S", .. }), "{e}");
}

#[test]
fn truncated_sentences() {
    // A GGA cut off after the latitude, no checksum.
    let e = err("$GPGGA,125106,3854.50");
    assert!(matches!(e, NmeaError::TooShort { needed: 9, found: 2, .. }), "{e}");
    assert!(e.to_string().contains("GGA"));
    // A truncated sentence run into the next one.
    let e = err(
        "$GPGGA,125106,3854.5$GPRMC,125106,V,3854.5087,N,07726.4523,W,0.0,0.0,241011,10.5,W,S*28",
    );
    assert!(matches!(e, NmeaError::Checksum { .. } | NmeaError::EmbeddedStart { .. }), "{e}");
    let e = err("$GPGGA,125106,3854.5$GPRMC,125106,V");
    assert!(matches!(e, NmeaError::EmbeddedStart { position: 20 }), "{e}");
    assert!(matches!(err("$"), NmeaError::Field { index: 0, .. }));
    assert!(matches!(err("$GP"), NmeaError::Field { index: 0, .. }));
}

#[test]
fn garbage() {
    assert_eq!(err(""), NmeaError::Empty);
    assert_eq!(err("  \r\n"), NmeaError::Empty);
    assert_eq!(err("hello world"), NmeaError::NotASentence);
    assert_eq!(err("GPGGA,1,2"), NmeaError::NotASentence);
    assert!(matches!(err("$gpgga,1,2"), NmeaError::Field { index: 0, name: "address", .. }));
    assert!(matches!(err("$,,,,"), NmeaError::Field { index: 0, .. }));
    assert!(matches!(err("$GPGGA\t,1"), NmeaError::NonAscii { position: 6 }));
    let e = err(&with_checksum("GPGGA,125106,32x8.91,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,"));
    assert_eq!(e.to_string(), "field 2 (latitude): \"32x8.91\" is not ddmm.mmmm");
    let e =
        warned(&with_checksum("GPGGA,256106,3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 1, name: "UTC time", .. }), "{e}");
    let e = err(&with_checksum("GPGGA,125106,9154.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
    let e = err(&with_checksum("GPGGA,125106,3864.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,"));
    assert!(e.to_string().contains("60 or more minutes"), "{e}");
    let e = err(&with_checksum("GPGGA,125106,3854.5087,N,18126.4523,W,8,10,2.0,268.8,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 4, name: "longitude", .. }), "{e}");
    let e =
        err(&with_checksum("GPGGA,125106,-3854.5087,N,07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
    // Every printable byte pattern of a short line: no panic.
    for a in 0x20u8..0x7f {
        for b in [b'$', b',', b'*', b'.', b'0', b'A', a] {
            let line = format!(
                "${}{}GGA,{}{},*{}{}",
                a as char, b as char, a as char, b as char, b as char, a as char
            );
            let _ = parse(&line);
        }
    }
}

#[test]
fn non_utf8_and_very_long_lines() {
    let bytes = b"$GPGGA,125106,3854.5087,N,\xff\xfe07726.4523,W,8,10,2.0,268.8,M,-33.9,M,,*7F";
    let line = String::from_utf8_lossy(bytes);
    assert!(matches!(parse(&line), Err(NmeaError::NonAscii { position: 26 })));
    assert!(matches!(parse("$GPGGA,é"), Err(NmeaError::NonAscii { position: 7 })));
    let long = format!("$GPGGA,{}", "9".repeat(5000));
    assert!(matches!(parse(&long), Err(NmeaError::TooLong { len: 5007, .. })));
    // Just under the limit: a huge number is an error (the height left out), not infinity.
    let body =
        format!("GPGGA,125106,3854.5087,N,07726.4523,W,8,10,2.0,{},M,-33.9,M,,", "9".repeat(400));
    let e = warned(&with_checksum(&body));
    assert!(matches!(e, NmeaError::Field { index: 9, name: "altitude", .. }), "{e}");
}

#[test]
fn nan_and_other_non_decimals_are_errors() {
    for bad in
        ["nan", "NaN", "inf", "-inf", "infinity", "1e3", "0x10", ".", "-", "1.2.3", " 1", "+-1"]
    {
        let line = with_checksum(&format!(
            "GPGGA,125106,3854.5087,N,07726.4523,W,1,10,2.0,{bad},M,-33.9,M,,"
        ));
        let e = warned(&line);
        assert!(matches!(e, NmeaError::Field { index: 9, name: "altitude", .. }), "{bad}: {e}");
        let line = with_checksum(&format!("HEHDT,{bad},T"));
        assert!(matches!(err(&line), NmeaError::Field { index: 1, .. }), "{bad}");
    }
    let e = warned(&with_checksum("GPGGA,nan,3854.5087,N,07726.4523,W,1,10,2.0,1,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 1, .. }), "{e}");
    let e = err(&with_checksum("GPGGA,125106,nan,N,07726.4523,W,1,10,2.0,1,M,-33.9,M,,"));
    assert!(matches!(e, NmeaError::Field { index: 2, .. }), "{e}");
    assert_eq!(decimal("+1.5"), Some(1.5));
    assert_eq!(decimal(".5"), Some(0.5));
    assert_eq!(decimal("5."), Some(5.0));
}

#[test]
fn time_formatting() {
    assert_eq!(format_time_of_day(0.0), "00:00:00.000");
    assert_eq!(format_time_of_day(13.0 * 3600.0 + 28.0 * 60.0 + 20.6), "13:28:20.600");
    assert_eq!(format_time_of_day(86_399.999_6), "23:59:59.999");
    assert_eq!(format_time_of_day(86_400.5), "23:59:60.500");
    let s = ok(&with_checksum("GPGLL,3854.5087,N,07726.4523,W,235960.50,A,A"));
    assert_eq!(s.utc_time_s(), Some(86_400.5));
}

#[test]
fn compass_readings_from_heading_sentences() {
    // HDG: the sensor heading plus its deviation (magnetic), and the variation apart.
    let c = ok(&with_checksum("HCHDG,101.1,2.0,E,11.5,W")).compass().expect("a compass");
    assert!((c.heading_rad.to_degrees() - 103.1).abs() < 1e-9);
    assert_eq!(c.north, HeadingRef::Magnetic);
    assert!((c.variation_rad.expect("variation").to_degrees() + 11.5).abs() < 1e-9);
    assert!(c.usable && c.pitch_rad.is_none());
    // HDT is true.
    let c = ok(&with_checksum("GPHDT,274.07,T")).compass().expect("a compass");
    assert_eq!(c.north, HeadingRef::True);
    // $PTNTHPR with its tilt; an alarm letter (L: below range) makes it unusable.
    let c = ok(&with_checksum("PTNTHPR,85.9,N,-0.9,N,0.8,N")).compass().expect("a compass");
    assert!(c.usable && (c.pitch_rad.expect("pitch").to_degrees() + 0.9).abs() < 1e-9);
    let c = ok(&with_checksum("PTNTHPR,85.9,N,-55.0,L,0.8,N")).compass().expect("a compass");
    assert!(!c.usable);
    assert!(
        ok(&with_checksum("GPGGA,125106,3854.5087,N,07726.4523,W,1,10,2.0,1,M,-33.9,M,,"))
            .compass()
            .is_none()
    );
}
