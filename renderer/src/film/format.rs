//! The output formats a frame (or a tile of one) is written in.
//!
//! | name    | file   | pixels                                              |
//! |---------|--------|-----------------------------------------------------|
//! | `png`   | `.png` | 8-bit sRGB after the tone curve (the default)       |
//! | `png16` | `.png` | 16-bit sRGB after the same tone curve               |
//! | `exr`   | `.exr` | linear radiance, 32-bit float RGB (no tone mapping) |
//!
//! `dusk-render` and the farm's workers both encode through
//! [`Format::encode`], and the farm reassembles tiles into a frame with the
//! same encoders (`encode_png`, `encode_png16`, `encode_exr`), so a frame
//! is the same bytes in every format whoever made it.

use std::fmt;
use std::str::FromStr;

use glam::Vec3;
use rayon::prelude::*;

use super::{OutputError, ToneMapper, encode_exr, encode_png, encode_png16};

/// An output format.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// 8-bit sRGB PNG after the tone curve.
    #[default]
    Png,
    /// 16-bit sRGB PNG after the tone curve.
    Png16,
    /// 32-bit float linear OpenEXR.
    Exr,
}

/// A format name that is none of [`Format::ALL`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown format {0:?}: expected png, png16 or exr")]
pub struct UnknownFormat(pub String);

impl Format {
    pub const ALL: [Self; 3] = [Self::Png, Self::Png16, Self::Exr];

    /// Its name in the API and on command lines.
    pub fn name(self) -> &'static str {
        match self {
            Self::Png => "png",
            Self::Png16 => "png16",
            Self::Exr => "exr",
        }
    }

    /// The file name extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Self::Png | Self::Png16 => "png",
            Self::Exr => "exr",
        }
    }

    /// The HTTP content type.
    pub fn content_type(self) -> &'static str {
        match self {
            Self::Png | Self::Png16 => "image/png",
            Self::Exr => "image/x-exr",
        }
    }

    /// Bytes a decoded pixel takes (three channels).
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Png => 3,
            Self::Png16 => 6,
            Self::Exr => 12,
        }
    }

    /// Encodes linear radiance (row-major, top row first) in this format,
    /// tone-mapped by `tone` for the PNG formats.
    pub fn encode(
        self,
        width: u32,
        height: u32,
        pixels: &[Vec3],
        tone: &ToneMapper,
    ) -> Result<Vec<u8>, OutputError> {
        match self {
            Self::Png => {
                let rgb: Vec<u8> = pixels.par_iter().flat_map_iter(|p| tone.map(*p)).collect();
                encode_png(width, height, &rgb)
            }
            Self::Png16 => {
                let rgb: Vec<u16> = pixels
                    .par_iter()
                    .flat_map_iter(|p| tone.map16(*p))
                    .collect();
                encode_png16(width, height, &rgb)
            }
            Self::Exr => {
                let rgb: Vec<f32> = pixels.iter().flat_map(|p| p.to_array()).collect();
                encode_exr(width, height, &rgb)
            }
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Format {
    type Err = UnknownFormat;
    fn from_str(s: &str) -> Result<Self, UnknownFormat> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == s)
            .ok_or_else(|| UnknownFormat(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::ToneMapSettings;

    #[test]
    fn names_parse_back() {
        for f in Format::ALL {
            assert_eq!(f.name().parse::<Format>(), Ok(f));
            assert_eq!(serde_json::to_string(&f).unwrap(), format!("\"{f}\""));
        }
        let e = "tiff".parse::<Format>().unwrap_err();
        assert!(e.to_string().contains("png, png16 or exr"), "{e}");
        assert_eq!(Format::default(), Format::Png);
    }

    #[test]
    fn every_format_encodes_deterministically_and_decodes_back() {
        let tone = ToneMapper::new(&ToneMapSettings::default(), 1.0);
        let pixels: Vec<Vec3> = (0..6 * 5)
            .map(|i| Vec3::new(i as f32 * 0.1, 1.0 / (i + 1) as f32, 100.0))
            .collect();
        for f in Format::ALL {
            let bytes = f.encode(6, 5, &pixels, &tone).unwrap();
            assert_eq!(f.encode(6, 5, &pixels, &tone).unwrap(), bytes, "{f}");
            let format = match f {
                Format::Exr => image::ImageFormat::OpenExr,
                _ => image::ImageFormat::Png,
            };
            let image = image::load_from_memory_with_format(&bytes, format).unwrap();
            assert_eq!((image.width(), image.height()), (6, 5));
            match f {
                Format::Png => assert_eq!(image.to_rgb8().get_pixel(2, 0).0, tone.map(pixels[2])),
                Format::Png16 => {
                    assert_eq!(image.to_rgb16().get_pixel(2, 0).0, tone.map16(pixels[2]))
                }
                Format::Exr => assert_eq!(
                    image.to_rgb32f().into_raw(),
                    pixels.iter().flat_map(|p| p.to_array()).collect::<Vec<_>>()
                ),
            }
        }
    }
}
