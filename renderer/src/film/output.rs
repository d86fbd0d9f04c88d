//! PNG and OpenEXR files.
//!
//! PNG encoding goes through one function with fixed settings, so a frame
//! encoded by `dusk-render` and one assembled by the farm from tiles are the
//! same bytes.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use glam::Vec3;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, Rgb32FImage};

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

/// Writes 8-bit RGB pixels as a PNG file.
pub fn write_png(file: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), OutputError> {
    let bytes = encode_png(width, height, rgb)?;
    std::fs::write(file, bytes).map_err(|source| OutputError::Write {
        file: file.to_path_buf(),
        source,
    })
}

/// Writes linear radiance as a 32-bit float OpenEXR file.
pub fn write_exr(file: &Path, width: u32, height: u32, pixels: &[Vec3]) -> Result<(), OutputError> {
    let data: Vec<f32> = pixels.iter().flat_map(|p| p.to_array()).collect();
    let image =
        Rgb32FImage::from_raw(width, height, data).expect("pixel count matches width × height");
    let mut bytes = Cursor::new(Vec::new());
    image
        .write_to(&mut bytes, image::ImageFormat::OpenExr)
        .map_err(|source| OutputError::Encode {
            what: "OpenEXR",
            source,
        })?;
    std::fs::write(file, bytes.into_inner()).map_err(|source| OutputError::Write {
        file: file.to_path_buf(),
        source,
    })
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
