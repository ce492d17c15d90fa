//! Agreement of `sensors::nmea` with gpsd's own decodes of twelve real receiver captures
//! (`../shared/data/nmea/*.log`, gpsd's regression suite, BSD-2-Clause).
//!
//! Each `NAME.log.chk` lists every input sentence line followed by the JSON reports gpsd
//! emitted after reading it (TPV, SKY, ATT, ...), up to the next sentence line. Call that
//! group of reports the sentence's *block*.
//!
//! What is checked, per capture:
//!
//! 1. **No panic, only `Result`s.** Every `$`/`!` line of the `.log` goes through
//!    [`nmea::parse`] inside `catch_unwind`; a panic fails the test.
//! 2. **Positions.** For every GGA, RMC and GLL line of the `.chk` whose block holds a TPV
//!    with `mode >= 2` and `lat`/`lon`, that TPV carries the position gpsd decoded from
//!    *this* sentence (a TPV after GSA, VTG or a proprietary sentence at the end of a cycle
//!    repeats earlier data, so only GGA/RMC/GLL blocks are used; that the TPV's position
//!    is the sentence's own is borne out by every one of them agreeing with ours):
//!    - we must accept the sentence (a rejection is a failure: sentence and error are
//!      printed) and [`Sentence::fix`] must give a fix (`mode >= 2` ⇔ a fix);
//!    - our latitude and longitude must equal gpsd's to 2e-9° (+1e-12° float slop):
//!      gpsd prints nine decimals, so its value is the exact one rounded by up to
//!      5e-10°, plus up to ~1e-13° from its different arithmetic (`atof` of the whole
//!      `ddmm.mmmm`, then `fmod`; we split degrees and minutes as text). 2e-9° is 0.2 mm
//!      on the ground; it cannot see the seventh and eighth decimals of the minutes that
//!      the Trimble captures carry (1.7e-9° and 1.7e-10°), and neither can gpsd's output;
//!      the unit tests check those digits exactly;
//!    - the UTC time of day: gpsd's TPV `time` is the cycle's time, which gpsd may take
//!      from another sentence of the same cycle (it merges GGA/RMC/ZDA of one fix, and
//!      keeps the last time when a sentence has none). So the time is compared only when
//!      the sentence has a time and the TPV has one; when the two times of day are less
//!      than 1 s apart they describe the same fix and must agree to 1 ms (gpsd prints
//!      milliseconds; receivers send at most 1e-3 s resolution in these captures, so any
//!      difference above 1 ms is a decoding error); when they are 1 s or more apart gpsd's
//!      time came from another sentence (another cycle), which is counted and printed as
//!      a *time-source mismatch*, not compared, and must stay rare (at most 10% of the
//!      compared times, so that a systematic error of ours in whole seconds cannot hide
//!      there);
//!    - GGA only: our height above mean sea level must equal gpsd's `altMSL` (older gpsd:
//!      `alt`) to 1 mm (gpsd prints four decimals; the sentences have at most three);
//!    - GGA only: our fix quality must match gpsd's `status`: 2 ⇔ [`FixQuality::Dgps`],
//!      3 ⇔ [`FixQuality::Rtk`], 4 ⇔ [`FixQuality::FloatRtk`], 8 ⇔
//!      [`FixQuality::Simulated`]; gpsd leaves `status` out (or 1) for plain GPS.
//! 3. **GGAs of a merged cycle.** Many receivers start a cycle with GGA and gpsd reports
//!    the whole cycle once, after a later sentence (RMC, GSA, VTG, `$PSTI`): then the
//!    GGA's own block has no TPV. For such a GGA with a fix, the first later TPV before
//!    the next GGA whose time of day equals the GGA's (to 1 ms) is gpsd's report of that
//!    cycle; it must have `mode >= 2`, and its `altMSL` and `status` come from the GGA
//!    (the only other altitude source in these captures, skytraq's `$PSTI,030`, repeats
//!    the GGA's): our height must equal it to 1 mm and our quality must match as in (2).
//!    The position is *not* compared there: RMC and GLL of the same cycle overwrite it,
//!    and bundg_zeus_9 stamps RMC, GGA and GLL with the same second but sends three
//!    different positions of a moving boat (the cycle TPV carries the GLL's).
//! 4. **No fix where gpsd says none.** Where a GGA/RMC/GLL block holds a TPV with
//!    `mode <= 1` and no position, gpsd found no fix in that sentence: we must reject the
//!    sentence or give no fix.
//! 5. **`nmea-fuzzy-cases.log`**: a summary of how gpsd (fix TPV, no-fix TPV, no TPV) and
//!    we (rejected, no fix, fix) classify each sentence, with (2) and (4) applied.
//!
//! Per capture the number of position, time and height comparisons must reach a floor
//! set a little under what the captures give, so that a regression that silently skips
//! sentences is caught. The counts are printed (`cargo test -p sightline-tracker --test nmea_gpsd --
//! --nocapture`).

use sightline_testdata as support;

use std::fmt::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};

use serde_json::Value;
use sightline_sensors::FixQuality;
use sightline_sensors::nmea::{self, Data, NmeaError, Sentence};

/// gpsd's captures, or `None` (and a line saying what `test` skips) without the data.
fn captures(test: &str) -> Option<std::path::PathBuf> {
    support::shared_data(test, "nmea")
}

/// Latitude/longitude tolerance, degrees: gpsd's 9 printed decimals (±5e-10°) with
/// margin for its different floating-point arithmetic; 2e-9° is 0.2 mm on the ground.
const LATLON_TOL_DEG: f64 = 2e-9 + 1e-12;
/// Time-of-day tolerance, seconds: gpsd prints milliseconds.
const TIME_TOL_S: f64 = 1e-3 + 1e-9;
/// Beyond this, gpsd's TPV time is that of another sentence (another fix), not ours.
const SAME_FIX_S: f64 = 1.0;
/// Height tolerance, metres: gpsd prints 4 decimals, the sentences carry at most 3.
const HEIGHT_TOL_M: f64 = 1e-3 + 1e-9;

/// Per capture: file name and the minimum numbers of comparisons made: positions and
/// times (check 2), heights (checks 2 and 3) and no-fix agreements (check 4). Set a
/// little under what the captures give (printed by the test), so that a change that
/// silently stops comparing is caught. tnt-revolution is a compass (`$PTNTHTM`, `$HCXDR`)
/// with no GPS sentences: only check 1 applies to it.
const CAPTURES: [(&str, [usize; 4]); 12] = [
    ("GPSmap-76S.log", [1, 0, 1, 13]),
    ("bundg_zeus_9.log", [140, 140, 95, 0]),
    ("cat-ms352.log", [40, 38, 38, 0]),
    ("garmin15x.log", [8, 8, 7, 0]),
    ("nmea-fuzzy-cases.log", [15, 14, 14, 0]),
    ("nmea-rtk.log", [120, 120, 120, 0]),
    ("quectel.log", [50, 48, 32, 15]),
    ("sirfstarv-nmea.log", [60, 58, 58, 0]),
    ("skytraq-dgps.log", [3, 1, 90, 0]),
    ("telit-he910.log", [370, 370, 180, 110]),
    ("tnt-revolution.log", [0, 0, 0, 0]),
    ("ublox-lea-5h.log", [25, 25, 18, 0]),
];

/// One sentence line of a `.chk` and the reports gpsd emitted after it.
struct Block {
    line_no: usize,
    sentence: String,
    reports: Vec<Value>,
}

fn read(name: &str) -> String {
    let path = support::data_dir().join("nmea").join(name);
    match std::fs::read(&path) {
        // The captures are ASCII; a stray byte must not stop the test (parse sees it).
        Ok(bytes) => String::from_utf8_lossy(&bytes).into_owned(),
        Err(e) => panic!("{}: {e}", path.display()),
    }
}

fn is_sentence(line: &str) -> bool {
    line.starts_with('$') || line.starts_with('!')
}

fn blocks(chk: &str) -> Vec<Block> {
    let mut out: Vec<Block> = Vec::new();
    for (i, line) in chk.lines().enumerate() {
        if is_sentence(line) {
            out.push(Block { line_no: i + 1, sentence: line.to_owned(), reports: Vec::new() });
        } else if line.starts_with('{') {
            let v: Value = serde_json::from_str(line)
                .unwrap_or_else(|e| panic!("line {}: bad JSON {e}: {line}", i + 1));
            if let Some(b) = out.last_mut() {
                b.reports.push(v);
            }
        }
    }
    out
}

fn parse_no_panic(line: &str) -> Result<Sentence, NmeaError> {
    catch_unwind(AssertUnwindSafe(|| nmea::parse(line)))
        .unwrap_or_else(|_| panic!("parse panicked on {line:?}"))
}

fn tpvs(b: &Block) -> impl Iterator<Item = &Value> {
    b.reports.iter().filter(|r| r["class"] == "TPV")
}

fn tpv_with_fix(b: &Block) -> Option<&Value> {
    tpvs(b).find(|t| {
        t["mode"].as_i64().is_some_and(|m| m >= 2) && t["lat"].is_f64() && t["lon"].is_f64()
    })
}

/// gpsd's `"time":"2020-03-18T13:28:20.600Z"` as seconds since midnight.
fn gpsd_time_of_day(t: &Value) -> Option<f64> {
    let s = t["time"].as_str()?;
    let tod = s.split_once('T')?.1.trim_end_matches('Z');
    let mut parts = tod.split(':');
    let h: f64 = parts.next()?.parse().ok()?;
    let m: f64 = parts.next()?.parse().ok()?;
    let sec: f64 = parts.next()?.parse().ok()?;
    Some(h * 3600.0 + m * 60.0 + sec)
}

/// The difference of two times of day, across midnight.
fn tod_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(86_400.0);
    d.min(86_400.0 - d)
}

fn position(s: &Sentence) -> Option<(f64, f64)> {
    match &s.data {
        Data::Gga(g) => Some((g.lat_deg?, g.lon_deg?)),
        Data::Rmc(r) => Some((r.lat_deg?, r.lon_deg?)),
        Data::Gll(g) => Some((g.lat_deg?, g.lon_deg?)),
        _ => None,
    }
}

fn gpsd_alt_msl(t: &Value) -> Option<f64> {
    t["altMSL"].as_f64().or_else(|| t["alt"].as_f64())
}

fn is_position_kind(line: &str) -> bool {
    line.get(3..6).is_some_and(|k| matches!(k, "GGA" | "RMC" | "GLL"))
}

/// Comparisons made against one kind of TPV (a sentence's own, or its cycle's).
#[derive(Default, Debug)]
struct Compared {
    positions: usize,
    times: usize,
    time_source_mismatches: usize,
    heights: usize,
    qualities: usize,
}

#[derive(Default, Debug)]
struct Counts {
    lines: usize,
    accepted: usize,
    rejected: usize,
    /// Against the TPV in the sentence's own block (check 2).
    own: Compared,
    /// GGAs against the TPV of their cycle (check 3).
    cycle: Compared,
    /// gpsd said no fix, and so did we (check 4).
    no_fix_agreements: usize,
}

/// gpsd's TPV status for our GGA quality, where gpsd sets a distinct one.
fn gpsd_status(q: FixQuality) -> Option<i64> {
    match q {
        FixQuality::Dgps => Some(2),
        FixQuality::Rtk => Some(3),
        FixQuality::FloatRtk => Some(4),
        FixQuality::Simulated => Some(8),
        _ => None,
    }
}

fn check_capture(name: &str, failures: &mut Vec<String>) -> Counts {
    let mut c = Counts::default();
    let mut fail = |msg: String| failures.push(format!("{name}: {msg}"));

    // 1. Every sentence line of the raw capture: a Result, never a panic.
    for line in read(name).lines().filter(|l| is_sentence(l)) {
        c.lines += 1;
        match parse_no_panic(line) {
            Ok(_) => c.accepted += 1,
            Err(_) => c.rejected += 1,
        }
    }

    let blocks = blocks(&read(&format!("{name}.chk")));
    for (bi, b) in blocks.iter().enumerate() {
        if !is_position_kind(&b.sentence) {
            continue;
        }
        let parsed = parse_no_panic(&b.sentence);
        let at = format!("line {} {:?}", b.line_no, b.sentence);
        let Some(tpv) = tpv_with_fix(b) else {
            // 4. gpsd said "no fix" for this sentence: we must not give one.
            let says_no_fix = tpvs(b).any(|t| t["mode"].as_i64().is_some_and(|m| m <= 1));
            if says_no_fix {
                match parsed.as_ref().ok().and_then(|s| s.fix(0.0)) {
                    None => c.no_fix_agreements += 1,
                    Some(f) => fail(format!("{at}: gpsd reports no fix, we give {f:?}")),
                }
            } else if let Ok(s) = &parsed {
                // 3. A GGA reported later in its cycle.
                if let Some(tpv) = cycle_tpv(s, &blocks[bi + 1..]) {
                    let at = format!("{at} (cycle TPV)");
                    compare(name, s, tpv, &at, false, &mut c.cycle, &mut fail);
                }
            }
            continue;
        };
        // 2. gpsd decoded a position from this sentence.
        match parsed {
            Ok(s) => compare(name, &s, tpv, &at, true, &mut c.own, &mut fail),
            Err(e) => fail(format!("{at}: gpsd reports a fix, we reject it: {e}")),
        }
    }
    c
}

/// Compares our decode of `s` with gpsd's TPV (which has mode >= 2 and a position).
/// `own`: the TPV is in the sentence's own block, so its position and time are this
/// sentence's. Otherwise (a cycle TPV) only the height and the quality are the GGA's
/// alone: later sentences of the cycle (RMC, GLL) overwrite gpsd's position, and some
/// receivers (bundg_zeus_9) stamp RMC, GGA and GLL with one second but send three
/// different positions, so a cycle TPV's position is not the GGA's.
fn compare(
    name: &str,
    s: &Sentence,
    tpv: &Value,
    at: &str,
    own: bool,
    c: &mut Compared,
    fail: &mut impl FnMut(String),
) {
    let Some(fix) = s.fix(0.0) else {
        fail(format!("{at}: gpsd reports mode {}, we give no fix", tpv["mode"]));
        return;
    };
    if own {
        compare_position_and_time(name, s, tpv, at, c, fail);
    }
    if let Data::Gga(g) = &s.data {
        if let (Some(h), Some(gh)) = (g.height_m, gpsd_alt_msl(tpv)) {
            c.heights += 1;
            if (h - gh).abs() > HEIGHT_TOL_M {
                fail(format!("{at}: height {h} m, gpsd altMSL {gh} m"));
            }
        }
        let status = tpv["status"].as_i64();
        let consistent = match (gpsd_status(fix.quality), status) {
            (Some(e), st) => st == Some(e),
            // Plain GPS (or PPS, estimated, manual): gpsd's status must not claim
            // DGPS, RTK or a simulator.
            (None, st) => !matches!(st, Some(2 | 3 | 4 | 8)),
        };
        c.qualities += 1;
        if !consistent {
            fail(format!(
                "{at}: quality {:?}, gpsd status {status:?} mode {}",
                fix.quality, tpv["mode"]
            ));
        }
    }
}

fn compare_position_and_time(
    name: &str,
    s: &Sentence,
    tpv: &Value,
    at: &str,
    c: &mut Compared,
    fail: &mut impl FnMut(String),
) {
    let (lat, lon) = position(s).unwrap_or((f64::NAN, f64::NAN));
    let (glat, glon) =
        (tpv["lat"].as_f64().unwrap_or(f64::NAN), tpv["lon"].as_f64().unwrap_or(f64::NAN));
    c.positions += 1;
    if !((lat - glat).abs() <= LATLON_TOL_DEG && (lon - glon).abs() <= LATLON_TOL_DEG) {
        fail(format!("{at}: we decode ({lat:.12}, {lon:.12}), gpsd ({glat}, {glon})"));
    }
    if let (Some(ours), Some(theirs)) = (s.utc_time_s(), gpsd_time_of_day(tpv)) {
        let d = tod_diff(ours, theirs);
        if d < SAME_FIX_S {
            c.times += 1;
            if d > TIME_TOL_S {
                fail(format!("{at}: time of day {ours} s, gpsd {}", tpv["time"]));
            }
        } else {
            c.time_source_mismatches += 1;
            println!(
                "{name}: time-source mismatch at {at}: ours {}, gpsd {} (from another sentence)",
                nmea::format_time_of_day(ours),
                tpv["time"]
            );
        }
    }
}

/// Check 3: for a GGA with a fix whose own block has no TPV, the first later TPV before
/// the next GGA whose time of day is the GGA's (to 1 ms): gpsd's report of that cycle.
fn cycle_tpv<'a>(s: &Sentence, later: &'a [Block]) -> Option<&'a Value> {
    let Data::Gga(g) = &s.data else { return None };
    let t = g.time_s?;
    s.fix(0.0)?;
    for b in later {
        if b.sentence.get(3..6) == Some("GGA") {
            return None;
        }
        for tpv in tpvs(b) {
            if gpsd_time_of_day(tpv).is_some_and(|gt| tod_diff(t, gt) <= TIME_TOL_S) {
                let has_fix = tpv["mode"].as_i64().is_some_and(|m| m >= 2);
                return has_fix.then_some(tpv);
            }
        }
    }
    None
}

#[test]
fn agrees_with_gpsd_on_every_capture() {
    if captures("agrees_with_gpsd_on_every_capture").is_none() {
        return;
    }
    let mut failures = Vec::new();
    let mut report = String::new();
    for (name, [min_pos, min_time, min_height, min_no_fix]) in CAPTURES {
        let c = check_capture(name, &mut failures);
        let _ = writeln!(report, "{name:24} {c:?}");
        let positions = c.own.positions + c.cycle.positions;
        let times = c.own.times + c.cycle.times;
        let heights = c.own.heights + c.cycle.heights;
        let no_fix = c.no_fix_agreements;
        if positions < min_pos || times < min_time || heights < min_height || no_fix < min_no_fix {
            failures.push(format!(
                "{name}: too few comparisons: {positions} positions (≥ {min_pos}), {times} times (≥ {min_time}), {heights} heights (≥ {min_height}), {no_fix} no-fix agreements (≥ {min_no_fix})",
            ));
        }
        let mismatches = c.own.time_source_mismatches + c.cycle.time_source_mismatches;
        if mismatches * 10 > times {
            failures.push(format!(
                "{name}: {mismatches} time-source mismatches against {times} compared times",
            ));
        }
    }
    println!("{report}");
    for f in failures.iter().take(60) {
        println!("FAIL {f}");
    }
    assert!(failures.is_empty(), "{} disagreements with gpsd (printed above)", failures.len());
}

/// Check 5: the fuzzy-arithmetic cases, sentence by sentence.
#[test]
fn fuzzy_cases_are_classified_consistently_with_gpsd() {
    if captures("fuzzy_cases_are_classified_consistently_with_gpsd").is_none() {
        return;
    }
    let blocks = blocks(&read("nmea-fuzzy-cases.log.chk"));
    // [gpsd fix TPV, gpsd no-fix TPV, gpsd no TPV] × [we reject, we give no fix, we fix]
    let mut table = [[0usize; 3]; 3];
    let mut bad = Vec::new();
    for b in &blocks {
        let ours = match parse_no_panic(&b.sentence) {
            Err(_) => 0,
            Ok(s) if s.fix(0.0).is_none() => 1,
            Ok(_) => 2,
        };
        let gpsd = if tpv_with_fix(b).is_some() {
            0
        } else if tpvs(b).next().is_some() {
            1
        } else {
            2
        };
        table[gpsd][ours] += 1;
        // gpsd fix ⇒ our fix; gpsd explicit no fix ⇒ rejected or no fix. With no TPV
        // gpsd merely deferred its report to the cycle's end: either answer is allowed.
        if (gpsd == 0 && ours != 2) || (gpsd == 1 && ours == 2) {
            bad.push(format!("line {}: {}", b.line_no, b.sentence));
        }
    }
    println!(
        "nmea-fuzzy-cases: rows gpsd fix / no-fix TPV / no TPV; columns we reject / no fix / fix"
    );
    for (label, row) in ["gpsd fix", "gpsd no fix", "gpsd silent"].iter().zip(table) {
        println!("  {label:12} {row:?}");
    }
    assert!(bad.is_empty(), "inconsistent with gpsd: {bad:#?}");
    assert!(table[0][2] > 0, "no fix TPVs compared at all");
}

/// Sentences gpsd could make nothing of (no TPV at all) that we accept are fine; but every
/// line in every capture must parse to a Result, and the well-formed majority must be
/// accepted (a regression that rejects real sentences would show here first).
#[test]
fn most_capture_lines_are_accepted() {
    if captures("most_capture_lines_are_accepted").is_none() {
        return;
    }
    for (name, _) in CAPTURES {
        let text = read(name);
        let lines: Vec<&str> = text.lines().filter(|l| is_sentence(l)).collect();
        let rejected: Vec<(usize, String)> = lines
            .iter()
            .enumerate()
            .filter_map(|(i, l)| parse_no_panic(l).err().map(|e| (i, format!("{l}: {e}"))))
            .collect();
        for (_, r) in rejected.iter().take(10) {
            println!("{name}: rejected {r}");
        }
        assert!(
            rejected.len() * 100 <= lines.len(),
            "{name}: {} of {} lines rejected",
            rejected.len(),
            lines.len()
        );
    }
}

/// The lenient forms of `tests/fixtures/nmea/lenient.log` (issue 14: RMC's NMEA 2.3 short
/// form, status `D`, a malformed date or HDOP, addresses gpsd knows but no standard
/// names), against what gpsd 3.22 made of each (`lenient.log.chk`, written by
/// `make_lenient.py` with gpsd's own `gpsfake`). Shipped with the repository: never
/// skipped.
#[test]
fn lenient_forms_decode_as_gpsd_decodes_them() {
    use sightline_sensors::nmea::SentenceClass;
    let dir = sightline_testdata::fixtures().join("nmea");
    let chk = std::fs::read_to_string(dir.join("lenient.log.chk")).expect("lenient.log.chk");
    let log = std::fs::read_to_string(dir.join("lenient.log")).expect("lenient.log");
    let sentences: Vec<&str> = log.lines().filter(|l| is_sentence(l)).collect();
    let blocks = blocks(&chk);
    assert!(sentences.len() >= 10, "{} sentences", sentences.len());
    let mut compared = 0;
    for line in &sentences {
        let s = parse_no_panic(line).unwrap_or_else(|e| panic!("{line}: rejected: {e}"));
        let block = blocks.iter().find(|b| b.sentence == *line);
        // Where gpsd reported a fix from the sentence, ours is the same place.
        if let Some(tpv) = block.and_then(tpv_with_fix) {
            let fix = s.fix(0.0).unwrap_or_else(|| panic!("{line}: gpsd has a fix, we none"));
            let (lat, lon) = (tpv["lat"].as_f64().expect("lat"), tpv["lon"].as_f64().expect("lon"));
            assert!((fix.position.lat_deg() - lat).abs() <= LATLON_TOL_DEG, "{line}: lat");
            assert!((fix.position.lon_deg() - lon).abs() <= LATLON_TOL_DEG, "{line}: lon");
            if tpv["status"] == 2 {
                assert_eq!(fix.quality, FixQuality::Dgps, "{line}");
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 4, "gpsd's fixes compared");
    let find = |needle: &str| {
        let line = sentences.iter().find(|l| l.contains(needle)).expect(needle);
        parse_no_panic(line).expect(needle)
    };
    // The short form: the mode read from where the direction would be, no variation.
    match find(",181207,0,A*").data {
        Data::Rmc(r) => {
            assert_eq!(r.magvar_deg, None);
            assert_eq!(r.mode, Some(nmea::Mode::Autonomous));
        }
        other => panic!("{other:?}"),
    }
    // A malformed date, a malformed HDOP, an odd variation direction: the position stands
    // (gpsd 3.22 reports no fix for the first two only because its cycle detector needs
    // the time); the field is named.
    for (needle, field) in [("18A207", 9), ("0101-1", 9), (",1.x,", 8), (",3.1,X,", 11)] {
        let s = find(needle);
        assert!(s.fix(0.0).is_some(), "{needle}: the position is kept");
        assert!(
            matches!(s.warnings.as_slice(), [NmeaError::Field { index, .. }] if *index == field),
            "{needle}: {:?}",
            s.warnings
        );
    }
    // Sentences no standard names: counted as unknown or proprietary, not errors.
    assert_eq!(find("$STI,").class(), SentenceClass::Unknown);
    assert_eq!(find("$GPACCURACY").class(), SentenceClass::Unknown);
    assert_eq!(find("$KSXT").class(), SentenceClass::Unknown);
    assert_eq!(find("$PXYZA").class(), SentenceClass::Proprietary);
    assert_eq!(find(",181207,0,A*").class(), SentenceClass::Decoded);
}

/// The position filter (`fusion::position`, issue 13) over the real captures, sentence by
/// sentence at the time each carries: gpsd says what is a fix. Before gpsd's first fix
/// the filter has no position; after each fix it stands near gpsd's position of that fix
/// — a Kalman update leaves it a fraction of the innovation from the fix, so within a
/// few of the fix's own σ (from its quality and HDOP) unless the receiver jumped (the
/// filter then restarts on the fix: distance 0).
#[test]
fn the_position_filter_follows_gpsds_fixes_on_every_capture() {
    use sightline_core::geo::{Geodetic, LocalNed};
    use sightline_tracker::position::{PositionFilter, fix_sigma_m};
    if captures("the_position_filter_follows_gpsds_fixes_on_every_capture").is_none() {
        return;
    }
    let mut failures = Vec::new();
    let mut report = String::new();
    for (name, [floor, ..]) in CAPTURES {
        let blocks = blocks(&read(&format!("{name}.chk")));
        let mut filter = PositionFilter::default();
        let (mut t, mut day) = (None::<f64>, 0.0);
        let mut seen_fix = false;
        let (mut compared, mut worst, mut worst_at) = (0usize, 0f64, String::new());
        let mut ratios = Vec::new();
        for b in &blocks {
            let Ok(s) = parse_no_panic(&b.sentence) else { continue };
            // The sentence's own time of day, unwrapped across midnight; else the last.
            if let Some(tod) = s.utc_time_s() {
                if t.is_some_and(|t0| tod + day < t0 - 43_200.0) {
                    day += 86_400.0;
                }
                t = Some(tod + day);
            }
            let Some(now) = t else { continue };
            let gpsd_fix = tpv_with_fix(b).filter(|_| is_position_kind(&b.sentence));
            if let Some(fix) = s.fix(now) {
                filter.fix(&fix, s.kind());
            }
            if let Some((speed, track)) = s.ground_velocity() {
                filter.velocity(now, speed, track);
            }
            seen_fix |= gpsd_fix.is_some();
            if !seen_fix && filter.position().is_some() {
                failures.push(format!(
                    "{name}: line {}: a position before gpsd's first fix",
                    b.line_no
                ));
            }
            let (Some(tpv), Some(p), Some(fix)) = (gpsd_fix, filter.position(), s.fix(now)) else {
                continue;
            };
            let (Some(lat), Some(lon)) = (tpv["lat"].as_f64(), tpv["lon"].as_f64()) else {
                continue;
            };
            let Some(sigma) = fix_sigma_m(fix.quality, fix.hdop) else { continue };
            let here = LocalNed::new(Geodetic { height_m: 0.0, ..p });
            let there = here.to_ned(&Geodetic::from_degrees(lat, lon, 0.0));
            let d = there.x.hypot(there.y);
            assert!(d.is_finite(), "{name}: line {}: {p:?}", b.line_no);
            compared += 1;
            ratios.push(d / sigma);
            if d / sigma > worst {
                (worst, worst_at) =
                    (d / sigma, format!("line {} ({d:.2} m, σ {sigma:.2} m)", b.line_no));
            }
        }
        ratios.sort_by(f64::total_cmp);
        let median = ratios.get(ratios.len() / 2).copied().unwrap_or(0.0);
        let _ = writeln!(
            report,
            "{name}: {compared} fixes, distance/σ median {median:.2}, worst {worst:.2} at {worst_at}"
        );
        // A posterior is P/(P+R) of the innovation from the fix, and an innovation
        // past 20σ restarts the filter: 5σ is far outside what a working filter leaves.
        if worst > 5.0 {
            failures.push(format!("{name}: {worst:.2}σ from gpsd's fix at {worst_at}"));
        }
        if compared < floor {
            failures.push(format!("{name}: {compared} fixes compared, fewer than {floor}"));
        }
    }
    eprintln!("{report}");
    assert!(failures.is_empty(), "{}\n{report}", failures.join("\n"));
}
