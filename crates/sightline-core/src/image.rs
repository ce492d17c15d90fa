//! PNG files: frames, goldens and camera pictures (RGBA8, sRGB) and the plots (RGB8).

use std::path::Path;

/// A PNG that could not be read or written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct ImageError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub reason: String,
}

fn encode(
    path: &Path,
    width: u32,
    height: u32,
    color: png::ColorType,
    srgb: bool,
    data: &[u8],
) -> Result<(), ImageError> {
    let err = |reason: String| ImageError { path: path.display().to_string(), reason };
    let file = std::fs::File::create(path).map_err(|e| err(e.to_string()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(color);
    encoder.set_depth(png::BitDepth::Eight);
    if srgb {
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    }
    let mut writer = encoder.write_header().map_err(|e| err(e.to_string()))?;
    writer.write_image_data(data).map_err(|e| err(e.to_string()))?;
    writer.finish().map_err(|e| err(e.to_string()))
}

/// Write tightly packed RGBA8 rows (sRGB-encoded) as a PNG.
pub fn write_png(path: &Path, width: u32, height: u32, rgba: &[u8]) -> Result<(), ImageError> {
    encode(path, width, height, png::ColorType::Rgba, true, rgba)
}

/// Write tightly packed RGB8 rows as a PNG (the plots).
pub fn write_rgb_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), ImageError> {
    encode(path, width, height, png::ColorType::Rgb, false, rgb)
}

/// Read a PNG as RGBA8: width, height, pixels.
pub fn read_png(path: &Path) -> Result<(u32, u32, Vec<u8>), ImageError> {
    let err = |reason: String| ImageError { path: path.display().to_string(), reason };
    let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(
        png::Transformations::normalize_to_color8() | png::Transformations::ALPHA,
    );
    let mut reader = decoder.read_info().map_err(|e| err(e.to_string()))?;
    let size = reader.output_buffer_size().ok_or_else(|| err("image too large".into()))?;
    let mut buf = vec![0; size];
    let info = reader.next_frame(&mut buf).map_err(|e| err(e.to_string()))?;
    buf.truncate(info.buffer_size());
    if info.color_type != png::ColorType::Rgba {
        return Err(err(format!("expected RGBA, decoded {:?}", info.color_type)));
    }
    Ok((info.width, info.height, buf))
}
