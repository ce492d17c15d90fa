//! `sightline import` and `sightline export`: landmark files to and from other formats.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use sightline_core::landmarks::{self, ImportOptions};

/// `S,W,N,E` or `LAT,LON,H`: `N` finite numbers, each in its range.
fn numbers<const N: usize>(
    s: &str,
    ranges: [(f64, f64); N],
    what: &str,
) -> Result<[f64; N], String> {
    let bad = || format!("{s:?}: expected {what}");
    let parts: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let values: [f64; N] = parts.try_into().map_err(|_| bad())?;
    let ok = values.iter().zip(ranges).all(|(v, (lo, hi))| v.is_finite() && (lo..=hi).contains(v));
    if ok { Ok(values) } else { Err(bad()) }
}

fn parse_bbox(s: &str) -> Result<[f64; 4], String> {
    let b = numbers(
        s,
        [(-90.0, 90.0), (-180.0, 180.0), (-90.0, 90.0), (-180.0, 180.0)],
        "S,W,N,E in degrees",
    )?;
    if b[0] <= b[2] && b[1] <= b[3] {
        Ok(b)
    } else {
        Err(format!("{s:?}: south must not exceed north, nor west east"))
    }
}

fn parse_standpoint(s: &str) -> Result<[f64; 3], String> {
    numbers(
        s,
        [(-90.0, 90.0), (-180.0, 180.0), (-1000.0, 10_000.0)],
        "LAT,LON,HEIGHT (degrees, metres above sea level)",
    )
}

#[derive(clap::Args)]
pub struct ImportArgs {
    /// The file: an Overpass JSON export of OpenStreetMap, GPX, KML, or a landmark file
    file: PathBuf,
    /// The landmark file to write (GeoJSON, DESIGN.md)
    #[arg(long)]
    out: PathBuf,
    /// Keep only what lies in this box: S,W,N,E in degrees
    #[arg(long, value_parser = parse_bbox)]
    bbox: Option<[f64; 4]>,
    /// Add an observation point: LAT,LON,HEIGHT (height above sea level, m); without one, commands need --lat --lon
    #[arg(long, value_parser = parse_standpoint)]
    standpoint: Option<[f64; 3]>,
    /// Names in this language where OpenStreetMap has them (`name:xx`), else `name`
    #[arg(long)]
    lang: Option<String>,
}

pub fn import(args: &ImportArgs) -> Result<()> {
    let options =
        ImportOptions { lang: args.lang.clone(), bbox: args.bbox, standpoint: args.standpoint };
    let set = landmarks::load_landmarks(&args.file, &options)?;
    for w in &set.warnings {
        eprintln!("sightline: {w}");
    }
    std::fs::write(&args.out, landmarks::to_geojson(&set))
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "sightline: {}: {} landmarks and {} standpoints written to {}",
        args.file.display(),
        set.landmarks.len(),
        set.standpoints.len(),
        args.out.display()
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// The landmark file (any format `import` reads)
    file: PathBuf,
    /// What to write: GPX waypoints, KML Placemarks, or our GeoJSON
    #[arg(long, value_parser = ["gpx", "kml", "geojson"])]
    format: String,
    /// The file to write
    #[arg(long)]
    out: PathBuf,
}

pub fn export(args: &ExportArgs) -> Result<()> {
    let set = crate::site(Some(&args.file))?;
    let text = match args.format.as_str() {
        "gpx" => landmarks::to_gpx(&set),
        "kml" => landmarks::to_kml(&set),
        _ => landmarks::to_geojson(&set),
    };
    std::fs::write(&args.out, text).with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "sightline: {} landmarks and {} standpoints written to {} ({})",
        set.landmarks.len(),
        set.standpoints.len(),
        args.out.display(),
        args.format
    );
    Ok(())
}
