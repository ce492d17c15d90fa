//! A landmark database in one file (`.sldb`, docs/contracts.md): the columns of a
//! [`LandmarkDb`] in its Hilbert order, read back with one read a column, so ten million
//! landmarks load in about a second; only the tree's boxes are recomputed.
//!
//! Layout, little-endian, every section starting on 8 bytes (zeros between):
//! the magic `SLDB`, a `u32` version (1); `u64` counts: landmarks `n`, text bytes, extras
//! bytes, site bytes; then latitude, longitude, height (`3n` `f64`: radians, radians,
//! metres above sea level); class (`n` `u8`, the index in [`LandmarkClass::ALL`]),
//! priority (`n` `u8`), flags (`n` `u8`: bit 0 approximate); the spans (`2n + 1` `u32`,
//! [`Columns::spans`]); the ids and names (UTF-8); the extras (a JSON array of
//! `{"i", "model", "description", "uncertainty_m"}`); the site (GeoJSON: its title and
//! standpoints).

use std::io::{Read, Write};
use std::path::Path;

use super::index::{Columns, Extras};
use super::{LandmarkClass, LandmarkDb, LandmarkError, LandmarkSet, MAX_PRIORITY, parse_geojson};

/// The file's first four bytes.
pub const MAGIC: &[u8; 4] = b"SLDB";
/// The layout this build writes and reads.
pub const VERSION: u32 = 1;
const HEADER: u64 = 40;
/// The largest height above or below sea level a packed landmark may have, m.
const MAX_HEIGHT_M: f64 = 1e7;

fn padded(len: u64) -> u64 {
    len.div_ceil(8) * 8
}

/// [`padded`] where `len` comes from a file: `None` past `u64::MAX`.
fn padded_checked(len: u64) -> Option<u64> {
    len.checked_next_multiple_of(8)
}

/// Write `db` with `site`'s title and standpoints (its landmarks are `db`'s) to `path`.
pub fn write_packed(path: &Path, db: &LandmarkDb, site: &LandmarkSet) -> std::io::Result<()> {
    let c = db.columns();
    let n = c.geo.len() as u64;
    let extras = serde_json::to_vec(&c.extras).map_err(std::io::Error::other)?;
    let meta = LandmarkSet {
        source: site.source.clone(),
        title: site.title.clone(),
        coordinates_note: site.coordinates_note.clone(),
        standpoints: site.standpoints.clone(),
        ..LandmarkSet::default()
    };
    let site_json = super::to_geojson(&meta).into_bytes();
    let mut w = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(path)?);
    let mut at = 0u64;
    let mut put = |w: &mut std::io::BufWriter<std::fs::File>, bytes: &[u8]| {
        w.write_all(bytes)?;
        at += bytes.len() as u64;
        let pad = padded(at) - at;
        w.write_all(&[0u8; 8][..pad as usize])?;
        at += pad;
        std::io::Result::Ok(())
    };
    let mut head = Vec::with_capacity(HEADER as usize);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&VERSION.to_le_bytes());
    for v in [n, c.text.len() as u64, extras.len() as u64, site_json.len() as u64] {
        head.extend_from_slice(&v.to_le_bytes());
    }
    put(&mut w, &head)?;
    let geo: Vec<u8> = c.geo.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    put(&mut w, &geo)?;
    let class: Vec<u8> = c.class.iter().map(|&k| class_code(k)).collect();
    put(&mut w, &class)?;
    put(&mut w, &c.priority)?;
    let flags: Vec<u8> = c.approximate.iter().map(|&a| u8::from(a)).collect();
    put(&mut w, &flags)?;
    let spans: Vec<u8> = c.spans.iter().flat_map(|v| v.to_le_bytes()).collect();
    put(&mut w, &spans)?;
    put(&mut w, c.text.as_bytes())?;
    put(&mut w, &extras)?;
    put(&mut w, &site_json)?;
    w.flush()
}

fn class_code(k: LandmarkClass) -> u8 {
    LandmarkClass::ALL.iter().position(|&c| c == k).unwrap_or(0) as u8
}

/// Whether `head` (a file's first bytes) is a packed landmark database.
#[must_use]
pub fn is_packed(head: &[u8]) -> bool {
    head.starts_with(MAGIC)
}

/// A packed database and its site (title, standpoints; its `landmarks` empty), checked
/// throughout: a file cut short, a count that does not fit the file, a position out of
/// range, a class or priority out of range, a name that is not UTF-8 — one error naming
/// the file, the byte and what is wrong.
pub fn read_packed(path: &Path) -> Result<(LandmarkDb, LandmarkSet), LandmarkError> {
    let shown = path.display().to_string();
    let io = |source| LandmarkError::Io { path: shown.clone(), source };
    let bad = |at: u64, reason: String| LandmarkError::Packed { path: shown.clone(), at, reason };
    if cfg!(target_endian = "big") {
        return Err(bad(0, "packed landmark files are little-endian; this machine is not".into()));
    }
    let mut f = std::fs::File::open(path).map_err(io)?;
    let file_len = f.metadata().map_err(io)?.len();
    let mut head = [0u8; HEADER as usize];
    f.read_exact(&mut head).map_err(|_| bad(0, format!("{file_len} bytes: no header")))?;
    if !is_packed(&head) {
        return Err(bad(0, "not a Sightline landmark database (no SLDB magic)".into()));
    }
    let version = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    if version != VERSION {
        return Err(bad(4, format!("version {version}; this build reads version {VERSION}")));
    }
    let word =
        |k: usize| u64::from_le_bytes(head[8 + 8 * k..16 + 8 * k].try_into().unwrap_or([0; 8]));
    let (n, text_len, extras_len, site_len) = (word(0), word(1), word(2), word(3));
    // The sizes the header claims must fit the file before anything is allocated.
    let sections = [
        24u64.checked_mul(n),
        Some(n),
        Some(n),
        Some(n),
        n.checked_mul(2).and_then(|m| m.checked_add(1)).and_then(|m| m.checked_mul(4)),
        Some(text_len),
        Some(extras_len),
        Some(site_len),
    ];
    let want = sections
        .iter()
        .try_fold(HEADER, |acc, s| s.and_then(padded_checked).and_then(|s| acc.checked_add(s)));
    match want {
        Some(w) if w == file_len && n <= u64::from(super::index::MAX_LANDMARKS) => {}
        Some(w) if w > file_len => {
            return Err(bad(
                file_len,
                format!("cut short: {file_len} bytes, the header's counts need {w}"),
            ));
        }
        _ => {
            return Err(bad(
                8,
                format!(
                    "the header's counts ({n} landmarks) do not match the file's {file_len} bytes"
                ),
            ));
        }
    }
    let n = n as usize;
    let mut at = HEADER;
    let mut read = |f: &mut std::fs::File, buf: &mut [u8]| {
        f.read_exact(buf).map_err(io)?;
        let len = buf.len() as u64;
        let mut pad = [0u8; 8];
        f.read_exact(&mut pad[..(padded(len) - len) as usize]).map_err(io)?;
        let start = at;
        at += padded(len);
        Ok::<u64, LandmarkError>(start)
    };
    let mut geo = vec![[0f64; 3]; n];
    let geo_at = read(&mut f, bytemuck::cast_slice_mut(&mut geo))?;
    let mut class = vec![0u8; n];
    let class_at = read(&mut f, &mut class)?;
    let mut priority = vec![0u8; n];
    let priority_at = read(&mut f, &mut priority)?;
    let mut flags = vec![0u8; n];
    let flags_at = read(&mut f, &mut flags)?;
    let mut spans = vec![0u32; 2 * n + 1];
    let spans_at = read(&mut f, bytemuck::cast_slice_mut(&mut spans))?;
    let mut text = vec![0u8; text_len as usize];
    let text_at = read(&mut f, &mut text)?;
    let mut extras = vec![0u8; extras_len as usize];
    let extras_at = read(&mut f, &mut extras)?;
    let mut site = vec![0u8; site_len as usize];
    let site_at = read(&mut f, &mut site)?;

    for (i, g) in geo.iter().enumerate() {
        // (A nanoradian over the poles and the antimeridian: degrees turned to radians
        // may land an ulp past them. Heights within ±10,000 km: beyond, the tree's box
        // arithmetic would overflow.)
        let ok = g[0].abs() <= std::f64::consts::FRAC_PI_2 + 1e-9
            && g[1].abs() <= std::f64::consts::PI + 1e-9
            && g[2].abs() <= MAX_HEIGHT_M;
        if !ok {
            return Err(bad(
                geo_at + 24 * i as u64,
                format!("landmark {i}: position {g:?} is not a latitude, longitude and height"),
            ));
        }
    }
    let class: Vec<LandmarkClass> = class
        .iter()
        .enumerate()
        .map(|(i, &k)| {
            LandmarkClass::ALL.get(usize::from(k)).copied().ok_or_else(|| {
                bad(
                    class_at + i as u64,
                    format!(
                        "landmark {i}: class {k} is not one of 0..={}",
                        LandmarkClass::ALL.len() - 1
                    ),
                )
            })
        })
        .collect::<Result<_, _>>()?;
    if let Some(i) = priority.iter().position(|&p| p > MAX_PRIORITY) {
        let p = priority[i];
        return Err(bad(priority_at + i as u64, format!("landmark {i}: priority {p} above 10")));
    }
    if let Some(i) = flags.iter().position(|&f| f > 1) {
        return Err(bad(flags_at + i as u64, format!("landmark {i}: unknown flags {}", flags[i])));
    }
    let text = String::from_utf8(text).map_err(|e| {
        let off = e.utf8_error().valid_up_to();
        bad(text_at + off as u64, "the ids and names are not UTF-8 here".into())
    })?;
    let mut last = 0u32;
    for (k, &s) in spans.iter().enumerate() {
        let fine = (if k == 0 { s == 0 } else { s >= last })
            && (s as usize) <= text.len()
            && text.is_char_boundary(s as usize);
        if !fine || (k == 2 * n && s as usize != text.len()) {
            return Err(bad(
                spans_at + 4 * k as u64,
                format!("landmark {}: its id or name does not lie in the text (offset {s})", k / 2),
            ));
        }
        last = s;
    }
    let extras: Vec<Extras> = serde_json::from_slice(&extras)
        .map_err(|e| bad(extras_at, format!("the extras are not valid JSON: {e}")))?;
    if let Some(w) = extras.windows(2).position(|w| w[0].i >= w[1].i) {
        return Err(bad(extras_at, format!("the extras are not sorted (entry {})", w + 1)));
    }
    if let Some(e) = extras.iter().find(|e| e.i as usize >= n) {
        return Err(bad(extras_at, format!("extras for landmark {}, of {n}", e.i)));
    }
    let site_text =
        std::str::from_utf8(&site).map_err(|_| bad(site_at, "the site is not UTF-8".into()))?;
    let mut set = parse_geojson(site_text, &format!("{shown} (its site, byte {site_at})"))?;
    set.landmarks.clear();
    set.source = shown;
    let approximate = flags.iter().map(|&f| f & 1 == 1).collect();
    let cols = Columns { geo, class, priority, approximate, text, spans, extras };
    Ok((LandmarkDb::from_columns(cols), set))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geo::Geodetic;
    use crate::landmarks::Landmark;

    /// A way to damage a file.
    type Corrupt = fn(&mut Vec<u8>);

    fn site() -> LandmarkSet {
        let mut set = crate::landmarks::bundled_site("hrl-254").expect("bundled").expect("loads");
        set.landmarks[0].model = Some("tower".into());
        set.landmarks[1].uncertainty_m = Some(4.0);
        set.landmarks[2].description = Some("Ω".into());
        set.landmarks[2].approximate = true;
        set
    }

    #[test]
    fn a_packed_file_reads_back_what_was_written() {
        let set = site();
        let db = LandmarkDb::new(set.landmarks.clone());
        let dir = std::env::temp_dir().join(format!("sldb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("hrl.sldb");
        write_packed(&path, &db, &set).expect("writes");
        let (back, meta) = read_packed(&path).expect("reads");
        assert_eq!(back.iter().collect::<Vec<Landmark>>(), db.iter().collect::<Vec<_>>());
        for i in 0..db.len() as u32 {
            assert_eq!(back.position_ecef(i), db.position_ecef(i));
        }
        assert_eq!(meta.standpoints, set.standpoints);
        assert_eq!(meta.title, set.title);
        assert!(meta.landmarks.is_empty());

        // Each corruption is named, at its byte.
        let bytes = std::fs::read(&path).expect("reads");
        let cases: [(&str, Corrupt, &str); 7] = [
            ("cut", |b: &mut Vec<u8>| b.truncate(b.len() - 9), "cut short"),
            ("magic", |b: &mut Vec<u8>| b[0] = b'X', "no SLDB magic"),
            ("version", |b: &mut Vec<u8>| b[4] = 9, "version 9"),
            ("count", |b: &mut Vec<u8>| b[8] += 1, "cut short"),
            ("huge site", |b: &mut Vec<u8>| b[32..40].copy_from_slice(&[0xff; 8]), "do not match"),
            (
                "latitude",
                (|b: &mut Vec<u8>| b[40..48].copy_from_slice(&f64::NAN.to_le_bytes())),
                "byte 40: landmark 0: position",
            ),
            (
                "class",
                (|b: &mut Vec<u8>| {
                    let n = u64::from_le_bytes(b[8..16].try_into().expect("8")) as usize;
                    b[40 + 24 * n] = 200;
                }),
                "class 200",
            ),
        ];
        for (what, corrupt, says) in cases {
            let mut b = bytes.clone();
            corrupt(&mut b);
            let p = dir.join(format!("{what}.sldb"));
            std::fs::write(&p, &b).expect("writes");
            let e = read_packed(&p).expect_err(what).to_string();
            assert!(e.contains(&p.display().to_string()) && e.contains(says), "{what}: {e}");
        }
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn an_empty_database_packs_too() {
        let dir = std::env::temp_dir().join(format!("sldb-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("none.sldb");
        let mut set = LandmarkSet::default();
        set.standpoints.push(Landmark::imported(
            "here".into(),
            "Here".into(),
            LandmarkClass::Standpoint,
            Geodetic::from_degrees(1.0, 2.0, 3.0),
        ));
        write_packed(&path, &LandmarkDb::default(), &set).expect("writes");
        let (db, meta) = read_packed(&path).expect("reads");
        assert!(db.is_empty());
        assert_eq!(meta.standpoints.len(), 1);
        std::fs::remove_dir_all(&dir).ok();
    }
}
