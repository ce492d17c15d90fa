//! Sentences back to text: what the simulated receiver sends and a log stores. The
//! fields are written as common receivers write them (`hhmmss.ss`, `ddmm.mmmm`, one
//! decimal for DOPs, heights, speeds and angles), each value rounded once, so that
//! parsing the text gives the sentence back to that resolution; empty fields stay empty.

use std::fmt::Write as _;

use super::{Data, Date, Mode, Sentence, Status};

/// An optional value through `f`, or an empty field.
fn opt<T: Copy>(out: &mut String, v: Option<T>, f: impl FnOnce(&mut String, T)) {
    out.push(',');
    if let Some(v) = v {
        f(out, v);
    }
}

fn one_decimal(out: &mut String, v: Option<f64>) {
    opt(out, v, |o, v| {
        let _ = write!(o, "{v:.1}");
    });
}

fn letter(out: &mut String, c: Option<char>) {
    opt(out, c, String::push);
}

/// `hhmmss.ss` (a leap second as `235960.xx`).
fn time(out: &mut String, time_s: Option<f64>) {
    opt(out, time_s, |o, t| {
        let cs = (t.max(0.0) * 100.0).round() as u64;
        let (h, m, s) = if cs >= 8_640_000 {
            (23, 59, cs - 8_640_000 + 6_000)
        } else {
            (cs / 360_000, cs / 6_000 % 60, cs % 6_000)
        };
        let _ = write!(o, "{h:02}{m:02}{:02}.{:02}", s / 100, s % 100);
    });
}

/// `ddmm.mmmm,N` or `dddmm.mmmm,E`: the degrees and minutes of one rounding.
fn coordinate(out: &mut String, deg: Option<f64>, lat: bool) {
    let (width, pos, neg) = if lat { (2, 'N', 'S') } else { (3, 'E', 'W') };
    match deg {
        Some(d) => {
            let ten_thousandths = (d.abs() * 600_000.0).round() as u64;
            let (whole, rest) = (ten_thousandths / 600_000, ten_thousandths % 600_000);
            let _ = write!(
                out,
                ",{whole:0width$}{:02}.{:04},{}",
                rest / 10_000,
                rest % 10_000,
                if d < 0.0 { neg } else { pos }
            );
        }
        None => out.push_str(",,"),
    }
}

/// A signed east-positive angle as its size and `E`/`W`.
fn east_west(out: &mut String, v: Option<f64>) {
    match v {
        Some(v) => {
            let _ = write!(out, ",{:.1},{}", v.abs(), if v < 0.0 { 'W' } else { 'E' });
        }
        None => out.push_str(",,"),
    }
}

fn status(out: &mut String, s: Option<Status>) {
    letter(
        out,
        s.map(|s| match s {
            Status::Valid => 'A',
            Status::Invalid => 'V',
            Status::Differential => 'D',
        }),
    );
}

/// The mode letter, appended only where one is given (before NMEA 2.3 there was none).
fn mode(out: &mut String, m: Option<Mode>) {
    if let Some(m) = m {
        out.push(',');
        out.push(match m {
            Mode::Autonomous => 'A',
            Mode::Differential => 'D',
            Mode::Estimated => 'E',
            Mode::FloatRtk => 'F',
            Mode::Manual => 'M',
            Mode::NoFix => 'N',
            Mode::Precise => 'P',
            Mode::Rtk => 'R',
            Mode::Simulated => 'S',
        });
    }
}

fn ddmmyy(out: &mut String, d: Option<Date>) {
    opt(out, d, |o, d| {
        let _ = write!(o, "{:02}{:02}{:02}", d.day, d.month, d.year % 100);
    });
}

impl Sentence {
    /// The sentence as NMEA 0183 text, `$` to the checksum (when it had one).
    #[must_use]
    pub fn to_nmea(&self) -> String {
        let mut b = String::with_capacity(82);
        if self.talker == "P" {
            b.push_str(self.kind());
        } else {
            b.push_str(&self.talker);
            b.push_str(self.kind());
        }
        match &self.data {
            Data::Gga(g) => {
                time(&mut b, g.time_s);
                coordinate(&mut b, g.lat_deg, true);
                coordinate(&mut b, g.lon_deg, false);
                opt(&mut b, g.quality_code, |o, q| {
                    let _ = write!(o, "{q}");
                });
                opt(&mut b, g.satellites, |o, n| {
                    let _ = write!(o, "{n:02}");
                });
                one_decimal(&mut b, g.hdop);
                one_decimal(&mut b, g.height_m);
                b.push_str(",M");
                one_decimal(&mut b, g.geoid_sep_m);
                b.push_str(",M");
                one_decimal(&mut b, g.dgps_age_s);
                opt(&mut b, g.dgps_station, |o, n| {
                    let _ = write!(o, "{n:04}");
                });
            }
            Data::Rmc(r) => {
                time(&mut b, r.time_s);
                status(&mut b, r.status);
                coordinate(&mut b, r.lat_deg, true);
                coordinate(&mut b, r.lon_deg, false);
                one_decimal(&mut b, r.speed_knots);
                one_decimal(&mut b, r.track_deg);
                ddmmyy(&mut b, r.date);
                east_west(&mut b, r.magvar_deg);
                mode(&mut b, r.mode);
                if let Some(c) = r.nav_status {
                    if r.mode.is_none() {
                        b.push(',');
                    }
                    b.push(',');
                    b.push(c);
                }
            }
            Data::Gsa(g) => {
                letter(&mut b, g.selection);
                opt(&mut b, g.fix_type, |o, f| {
                    let _ = write!(o, "{f}");
                });
                for k in 0..12 {
                    opt(&mut b, g.satellites.get(k).copied(), |o, id| {
                        let _ = write!(o, "{id:02}");
                    });
                }
                one_decimal(&mut b, g.pdop);
                one_decimal(&mut b, g.hdop);
                one_decimal(&mut b, g.vdop);
                if let Some(id) = g.system_id {
                    let _ = write!(b, ",{id}");
                }
            }
            Data::Gll(g) => {
                coordinate(&mut b, g.lat_deg, true);
                coordinate(&mut b, g.lon_deg, false);
                time(&mut b, g.time_s);
                status(&mut b, g.status);
                mode(&mut b, g.mode);
            }
            Data::Vtg(v) => {
                one_decimal(&mut b, v.track_deg);
                b.push_str(",T");
                one_decimal(&mut b, v.track_mag_deg);
                b.push_str(",M");
                one_decimal(&mut b, v.speed_knots);
                b.push_str(",N");
                one_decimal(&mut b, v.speed_kmh);
                b.push_str(",K");
                mode(&mut b, v.mode);
            }
            Data::Zda(z) => {
                time(&mut b, z.time_s);
                match z.date {
                    Some(d) => {
                        let _ = write!(b, ",{:02},{:02},{:04}", d.day, d.month, d.year);
                    }
                    None => b.push_str(",,,"),
                }
                opt(&mut b, z.zone_hours, |o, h| {
                    let sign = if h < 0 { "-" } else { "" };
                    let _ = write!(o, "{sign}{:02}", h.unsigned_abs());
                });
                opt(&mut b, z.zone_minutes, |o, m| {
                    let _ = write!(o, "{m:02}");
                });
            }
            Data::Hdt(h) => {
                one_decimal(&mut b, h.heading_deg);
                b.push_str(",T");
            }
            Data::Hdm(h) => {
                one_decimal(&mut b, h.heading_deg);
                b.push_str(",M");
            }
            Data::Hdg(h) => {
                one_decimal(&mut b, h.heading_deg);
                east_west(&mut b, h.deviation_deg);
                east_west(&mut b, h.variation_deg);
            }
            Data::Ptnthpr(h) => {
                one_decimal(&mut b, h.heading_deg);
                letter(&mut b, h.heading_status);
                one_decimal(&mut b, h.pitch_deg);
                letter(&mut b, h.pitch_status);
                one_decimal(&mut b, h.roll_deg);
                letter(&mut b, h.roll_status);
            }
            Data::Other { fields, .. } => {
                for f in fields {
                    b.push(',');
                    b.push_str(f);
                }
            }
        }
        if self.checksum_present { crate::framed(&b) } else { format!("${b}") }
    }
}
