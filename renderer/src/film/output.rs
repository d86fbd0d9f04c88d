//! PNG (8- and 16-bit) and OpenEXR files.
//!
//! Each kind of file goes through one function with fixed settings, so a
//! frame encoded by `dusk-render` and one assembled by the farm from tiles
//! are the same bytes. OpenEXR comes from the `image` crate's encoder (RLE
//! in 64×64 tiles); `image` is built without its `rayon` feature, so the
//! `exr` crate writes the blocks one after another, in order, and the same
//! pixels always give the same file.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use glam::Vec3;
use image::codecs::openexr::OpenExrEncoder;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

/// An image that could not be encoded or written.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("cannot write {}: {source}", file.display())]
    Write {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot encode {what}: {source}")]
    Encode {
        what: &'static str,
        #[source]
        source: image::ImageError,
    },
}

/// Encodes 8-bit RGB pixels (row-major, top row first) as PNG.
pub fn encode_png(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, OutputError> {
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Default, FilterType::Adaptive)
        .write_image(rgb, width, height, ExtendedColorType::Rgb8)
        .map_err(|source| OutputError::Encode {
            what: "PNG",
            source,
        })?;
    Ok(bytes)
}

/// Encodes 16-bit RGB pixels (row-major, top row first) as PNG, with the
/// same settings as [`encode_png`].
pub fn encode_png16(width: u32, height: u32, rgb: &[u16]) -> Result<Vec<u8>, OutputError> {
    let mut bytes = Vec::new();
    PngEncoder::new_with_quality(&mut bytes, CompressionType::Default, FilterType::Adaptive)
        .write_image(
            bytemuck::cast_slice(rgb),
            width,
            height,
            ExtendedColorType::Rgb16,
        )
        .map_err(|source| OutputError::Encode {
            what: "16-bit PNG",
            source,
        })?;
    Ok(bytes)
}

/// Encodes linear RGB radiance (three floats a pixel, row-major, top row
/// first) as a 32-bit float OpenEXR file's bytes.
pub fn encode_exr(width: u32, height: u32, rgb: &[f32]) -> Result<Vec<u8>, OutputError> {
    let mut bytes = Cursor::new(Vec::new());
    OpenExrEncoder::new(&mut bytes)
        .write_image(
            bytemuck::cast_slice(rgb),
            width,
            height,
            ExtendedColorType::Rgb32F,
        )
        .map_err(|source| OutputError::Encode {
            what: "OpenEXR",
            source,
        })?;
    Ok(bytes.into_inner())
}

/// Writes encoded bytes to `file`.
pub fn write_file(file: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    std::fs::write(file, bytes).map_err(|source| OutputError::Write {
        file: file.to_path_buf(),
        source,
    })
}

/// Writes 8-bit RGB pixels as a PNG file.
pub fn write_png(file: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), OutputError> {
    write_file(file, &encode_png(width, height, rgb)?)
}

/// Writes linear radiance as a 32-bit float OpenEXR file.
pub fn write_exr(file: &Path, width: u32, height: u32, pixels: &[Vec3]) -> Result<(), OutputError> {
    let data: Vec<f32> = pixels.iter().flat_map(|p| p.to_array()).collect();
    write_file(file, &encode_exr(width, height, &data)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trips() {
        let rgb: Vec<u8> = (0..4 * 3 * 3).map(|i| (i * 7) as u8).collect();
        let bytes = encode_png(4, 3, &rgb).unwrap();
        let decoded = image::load_from_memory(&bytes).unwrap().to_rgb8();
        assert_eq!(decoded.dimensions(), (4, 3));
        assert_eq!(decoded.into_raw(), rgb);
        assert_eq!(encode_png(4, 3, &rgb).unwrap(), bytes, "deterministic");
    }

    #[test]
    fn png16_round_trips() {
        let rgb: Vec<u16> = (0..4 * 3 * 3).map(|i| (i * 2741) as u16).collect();
        let bytes = encode_png16(4, 3, &rgb).unwrap();
        let decoded = image::load_from_memory(&bytes).unwrap();
        assert_eq!(decoded.color(), image::ColorType::Rgb16);
        assert_eq!(decoded.to_rgb16().into_raw(), rgb);
        assert_eq!(encode_png16(4, 3, &rgb).unwrap(), bytes, "deterministic");
    }

    #[test]
    fn exr_is_deterministic_over_many_blocks() {
        // Several 64×64 blocks, so an encoder writing them out of order
        // would show.
        let rgb: Vec<f32> = (0..200 * 130 * 3)
            .map(|i| (i % 977) as f32 * 0.37)
            .collect();
        let bytes = encode_exr(200, 130, &rgb).unwrap();
        assert_eq!(encode_exr(200, 130, &rgb).unwrap(), bytes);
        let back = image::load_from_memory(&bytes).unwrap().to_rgb32f();
        assert_eq!(back.into_raw(), rgb);
    }

    #[test]
    fn exr_round_trips() {
        let dir = std::env::temp_dir().join(format!("dusk-exr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("t.exr");
        let pixels = vec![Vec3::new(0.5, 2.0, 1e4), Vec3::ZERO];
        write_exr(&file, 2, 1, &pixels).unwrap();
        let back = image::open(&file).unwrap().to_rgb32f();
        assert_eq!(back.get_pixel(0, 0).0, [0.5, 2.0, 1e4]);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
