//! `sightline import` and `sightline export`: landmark files to and from other formats.

use std::path::PathBuf;

use anyhow::{Context as _, Result};
use sightline_core::landmarks::{self, ImportOptions};
use sightline_core::terrain::Dem;

#[derive(clap::Args)]
pub struct ImportArgs {
    /// The file: an Overpass JSON export of OpenStreetMap, GPX, KML, or a landmark file
    file: PathBuf,
    /// The landmark file to write: GeoJSON (DESIGN.md), or a packed database where the
    /// name ends in `.sldb` (docs/contracts.md: millions of landmarks load in a second)
    #[arg(long)]
    out: PathBuf,
    /// Keep only what lies in this box: S,W,N,E in degrees
    #[arg(long, value_parser = landmarks::parse_bbox)]
    bbox: Option<[f64; 4]>,
    /// Add an observation point: LAT,LON,HEIGHT (height above sea level, m); without one, commands need --lat --lon
    #[arg(long, value_parser = landmarks::parse_standpoint)]
    standpoint: Option<[f64; 3]>,
    /// Names in this language where OpenStreetMap has them (`name:xx`), else `name`
    #[arg(long)]
    lang: Option<String>,
    /// A terrain model (SRTM `.hgt`, a folder of them, a GeoTIFF) for the ground under what
    /// has no height above sea level (`height`/`building:levels` without `ele`, KML
    /// `clampToGround`, GPX without `<ele>`)
    #[arg(long)]
    dem: Option<PathBuf>,
}

pub fn import(args: &ImportArgs) -> Result<()> {
    let dem = args.dem.as_deref().map(Dem::open).transpose()?;
    for w in dem.iter().flat_map(|d| &d.warnings) {
        eprintln!("sightline: {w}");
    }
    let options = ImportOptions {
        lang: args.lang.clone(),
        bbox: args.bbox,
        standpoint: args.standpoint,
        dem: dem.map(std::sync::Arc::new),
    };
    let mut set = landmarks::load_landmarks(&args.file, &options)?;
    for w in &set.warnings {
        eprintln!("sightline: {w}");
    }
    let packed = args.out.extension().is_some_and(|e| e.eq_ignore_ascii_case("sldb"));
    if packed {
        landmarks::write_packed(&args.out, &set.db(), &set)
    } else {
        set.unpack();
        std::fs::write(&args.out, landmarks::to_geojson(&set))
    }
    .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!(
        "sightline: {}: {} landmarks and {} standpoints written to {}",
        args.file.display(),
        set.landmark_count(),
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
