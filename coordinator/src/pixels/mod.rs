//! Decoded pixels of a tile or frame in its job's format, and the checks
//! an uploaded tile must pass before anything is stored.
//!
//! A worker's upload is untrusted bytes, so decoding refuses, with a
//! `400 bad_tile` that says why: a file of another format than the job's
//! (a PNG for an EXR job, or the reverse), of a size other than the
//! task's, of the wrong channels or depth (8-bit RGB for `png`, 16-bit RGB
//! for `png16`, float RGB for `exr`), malformed, or (EXR) holding a NaN or
//! an infinity. A PNG's chunks are checked before anything is inflated
//! ([`png_chunks`]: CRCs, RGB at the job's depth, no chunk a tile has no
//! use for), an OpenEXR file's header before a block is read
//! ([`exr_header`]: one part, a few RGB channels, blocks no larger than
//! the tile), its size is read from the header before anything is
//! decompressed, and the decoder's allocations are capped near the
//! decoded size, so a small upload cannot unpack into gigabytes.
//!
//! Pixels stay in their format's own type (no conversion), so placing
//! tiles and encoding the frame with the renderer's encoder gives the
//! bytes a local render would.

use std::io::Cursor;

use dusk_renderer::film::{Format, OutputError, encode_exr, encode_png, encode_png16};
use image::{ColorType, DynamicImage, ImageFormat, ImageReader, Limits};

use crate::error::ApiError;

pub mod exr_header;
pub mod png_chunks;

/// Pixels as three channels each, row-major, top row first.
#[derive(Debug, Clone, PartialEq)]
pub enum Pixels {
    Rgb8(Vec<u8>),
    Rgb16(Vec<u16>),
    Rgb32F(Vec<f32>),
}

impl Pixels {
    /// `width`×`height` black pixels of `format`.
    pub fn blank(format: Format, width: u32, height: u32) -> Self {
        let n = width as usize * height as usize * 3;
        match format {
            Format::Png => Self::Rgb8(vec![0; n]),
            Format::Png16 => Self::Rgb16(vec![0; n]),
            Format::Exr => Self::Rgb32F(vec![0.0; n]),
        }
    }

    pub fn format(&self) -> Format {
        match self {
            Self::Rgb8(_) => Format::Png,
            Self::Rgb16(_) => Format::Png16,
            Self::Rgb32F(_) => Format::Exr,
        }
    }

    /// Copies `tile` (of the same format) into `rect` of these pixels, an
    /// image `width` wide; the rect lies inside it (tasks are made from
    /// the frame's size).
    pub fn place(&mut self, width: u32, rect: [u32; 4], tile: &Pixels) {
        match (self, tile) {
            (Self::Rgb8(to), Self::Rgb8(from)) => copy_rows(to, width, rect, from),
            (Self::Rgb16(to), Self::Rgb16(from)) => copy_rows(to, width, rect, from),
            (Self::Rgb32F(to), Self::Rgb32F(from)) => copy_rows(to, width, rect, from),
            (to, from) => unreachable!(
                "a {} tile placed in a {} frame (decoding checks the job's format)",
                from.format(),
                to.format()
            ),
        }
    }

    /// A digest of the pixels' values (SHA-256 over the format and the
    /// samples, little-endian), what a check compares: the same for any
    /// encoding of the same pixels.
    pub fn digest(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut hash = Sha256::new();
        hash.update(self.format().to_string().as_bytes());
        match self {
            Self::Rgb8(p) => hash.update(p),
            Self::Rgb16(p) => p.iter().for_each(|v| hash.update(v.to_le_bytes())),
            Self::Rgb32F(p) => p.iter().for_each(|v| hash.update(v.to_le_bytes())),
        }
        hash.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Encodes `width`×`height` pixels with the renderer's encoder.
    pub fn encode(&self, width: u32, height: u32) -> Result<Vec<u8>, OutputError> {
        match self {
            Self::Rgb8(p) => encode_png(width, height, p),
            Self::Rgb16(p) => encode_png16(width, height, p),
            Self::Rgb32F(p) => encode_exr(width, height, p),
        }
    }
}

/// Copies the rows of a `rect`-sized tile into an image `width` wide.
fn copy_rows<T: Copy>(to: &mut [T], width: u32, rect: [u32; 4], from: &[T]) {
    let [x, y, w, _] = rect.map(|v| v as usize);
    let row = w * 3;
    for (i, line) in from.chunks_exact(row).enumerate() {
        let start = ((y + i) * width as usize + x) * 3;
        to[start..start + row].copy_from_slice(line);
    }
}

/// What a file's first bytes say it is, for messages.
fn sniff(bytes: &[u8]) -> &'static str {
    if bytes.starts_with(png_chunks::SIGNATURE) {
        "a PNG"
    } else if bytes.starts_with(exr_header::MAGIC) {
        "an OpenEXR file"
    } else {
        "neither PNG nor OpenEXR"
    }
}

/// The most a decoder may allocate for a `width`×`height` image: its
/// decoded size at the widest format, plus room for a compressed block.
fn alloc_cap(width: u32, height: u32) -> u64 {
    u64::from(width) * u64::from(height) * 16 + (16 << 20)
}

/// Decodes a tile (or frame) that must be `format`, exactly
/// `width`×`height`; see the module doc for what is refused.
pub fn decode(format: Format, bytes: &[u8], width: u32, height: u32) -> Result<Pixels, ApiError> {
    let (image_format, kind) = match format {
        Format::Png | Format::Png16 => (ImageFormat::Png, "a PNG"),
        Format::Exr => (ImageFormat::OpenExr, "an OpenEXR file"),
    };
    let found = sniff(bytes);
    if found != kind {
        return Err(ApiError::BadTile(format!(
            "the tile is {found}, but this job's tiles are {format} ({kind})"
        )));
    }
    match format {
        Format::Png => png_chunks::check(bytes, 8)?,
        Format::Png16 => png_chunks::check(bytes, 16)?,
        Format::Exr => exr_header::check(bytes, width, height)?,
    }
    let unreadable = |e: image::ImageError| {
        ApiError::BadTile(format!("the tile is not a readable {format} file: {e}"))
    };
    let mut limits = Limits::default();
    limits.max_alloc = Some(alloc_cap(width, height));
    let reader = |limits: Limits| {
        let mut r = ImageReader::with_format(Cursor::new(bytes), image_format);
        r.limits(limits);
        r
    };
    let size = reader(limits.clone())
        .into_dimensions()
        .map_err(unreadable)?;
    if size != (width, height) {
        return Err(ApiError::BadTile(format!(
            "the tile is {}×{} but the task's tile is {width}×{height}",
            size.0, size.1
        )));
    }
    limits.max_image_width = Some(width);
    limits.max_image_height = Some(height);
    let image = reader(limits).decode().map_err(unreadable)?;
    pixels_of(format, image)
}

/// The decoded image as `format`'s pixels, if it has that format's
/// channels and depth (and, for EXR, only finite values).
fn pixels_of(format: Format, image: DynamicImage) -> Result<Pixels, ApiError> {
    let wanted = match format {
        Format::Png => ColorType::Rgb8,
        Format::Png16 => ColorType::Rgb16,
        Format::Exr => ColorType::Rgb32F,
    };
    if image.color() != wanted {
        return Err(ApiError::BadTile(format!(
            "the tile is {:?}; {format} tiles are {wanted:?}",
            image.color()
        )));
    }
    let width = image.width() as usize;
    Ok(match format {
        Format::Png => Pixels::Rgb8(image.into_rgb8().into_raw()),
        Format::Png16 => Pixels::Rgb16(image.into_rgb16().into_raw()),
        Format::Exr => {
            let values = image.into_rgb32f().into_raw();
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                let pixel = i / 3;
                return Err(ApiError::BadTile(format!(
                    "the tile has {} at pixel ({}, {}): radiance must be finite",
                    values[i],
                    pixel % width,
                    pixel / width
                )));
            }
            Pixels::Rgb32F(values)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encoded(format: Format, w: u32, h: u32) -> Vec<u8> {
        let n = (w * h * 3) as usize;
        match format {
            Format::Png => encode_png(w, h, &vec![7; n]),
            Format::Png16 => encode_png16(w, h, &vec![7000; n]),
            Format::Exr => encode_exr(w, h, &vec![0.25; n]),
        }
        .unwrap()
    }

    fn refusal(format: Format, bytes: &[u8], w: u32, h: u32) -> String {
        let e = decode(format, bytes, w, h).unwrap_err();
        assert_eq!(e.code(), "bad_tile", "{e}");
        e.to_string()
    }

    #[test]
    fn every_format_decodes_to_its_own_pixels() {
        for format in Format::ALL {
            let p = decode(format, &encoded(format, 4, 3), 4, 3).unwrap();
            assert_eq!(p.format(), format);
            assert_eq!(p.encode(4, 3).unwrap(), encoded(format, 4, 3), "{format}");
        }
    }

    #[test]
    fn a_tile_of_another_format_or_size_is_refused() {
        let m = refusal(Format::Exr, &encoded(Format::Png, 4, 3), 4, 3);
        assert!(m.contains("is a PNG") && m.contains("exr"), "{m}");
        let m = refusal(Format::Png, &encoded(Format::Exr, 4, 3), 4, 3);
        assert!(m.contains("OpenEXR"), "{m}");
        let m = refusal(Format::Png16, &encoded(Format::Png, 4, 3), 4, 3);
        assert!(m.contains("Rgb8") && m.contains("Rgb16"), "{m}");
        let m = refusal(Format::Png, &encoded(Format::Png16, 4, 3), 4, 3);
        assert!(m.contains("Rgb16"), "{m}");
        for format in Format::ALL {
            let m = refusal(format, &encoded(format, 4, 3), 3, 4);
            assert!(m.contains("4×3 but the task's tile is 3×4"), "{m}");
        }
        assert!(refusal(Format::Png, b"not a png", 4, 3).contains("neither"));
        let mut cut = encoded(Format::Exr, 64, 64);
        cut.truncate(cut.len() / 2);
        assert!(refusal(Format::Exr, &cut, 64, 64).contains("not a readable exr"));
    }

    #[test]
    fn an_exr_tile_with_a_nan_or_an_infinity_is_refused() {
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let mut values = vec![1.0; 4 * 3 * 3];
            values[3 * 5 + 1] = bad;
            let m = refusal(Format::Exr, &encode_exr(4, 3, &values).unwrap(), 4, 3);
            assert!(m.contains("at pixel (1, 1)") && m.contains("finite"), "{m}");
        }
    }

    #[test]
    fn an_exr_tile_with_alpha_is_refused() {
        let mut bytes = Cursor::new(Vec::new());
        image::Rgba32FImage::new(4, 3)
            .write_to(&mut bytes, ImageFormat::OpenExr)
            .unwrap();
        let m = refusal(Format::Exr, bytes.get_ref(), 4, 3);
        assert!(m.contains("Rgba32F"), "{m}");
    }

    #[test]
    fn tiles_land_where_they_belong_in_every_format() {
        let mut frame = Pixels::blank(Format::Png16, 3, 2);
        frame.place(3, [1, 0, 2, 2], &Pixels::Rgb16(vec![9; 12]));
        frame.place(3, [0, 0, 1, 2], &Pixels::Rgb16(vec![5; 6]));
        assert_eq!(
            frame,
            Pixels::Rgb16(vec![5, 5, 5, 9, 9, 9, 9, 9, 9, 5, 5, 5, 9, 9, 9, 9, 9, 9])
        );
    }
}
