//! What a tile's PNG may hold, checked chunk by chunk before anything is
//! inflated.
//!
//! The image decoder inflates the ancillary chunks it knows (an ICC
//! profile in `iCCP`, compressed text in `zTXt` and `iTXt`) outside the
//! limits that bound the pixels, so a 1 MB tile whose `iCCP` inflated to
//! 1 GiB cost the coordinator a gigabyte an upload. A tile carries pixels
//! and nothing else, as the renderer's encoder writes it, so the chunks
//! are walked first, every CRC is checked, and only these pass:
//!
//! - `IHDR`, first: RGB (colour type 2, so no palette, grey or alpha) at
//!   the job's depth (8 bits for `png`, 16 for `png16`), the standard
//!   compression and filter methods, interlaced or not;
//! - `IDAT`, whose inflated size the decoder bounds by the image's;
//! - `IEND`, last, with nothing after it;
//! - a few fixed-size ancillary chunks that describe the pixels and
//!   inflate nothing (`sRGB`, `gAMA`, `cHRM`, `pHYs`, `sBIT`, `tIME`).
//!
//! Anything else is refused with `400 bad_tile`, naming the chunk.

use crate::error::ApiError;

/// The PNG signature.
pub const SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// Ancillary chunks a tile may carry: fixed in size, never compressed.
const HARMLESS: [&[u8; 4]; 6] = [b"sRGB", b"gAMA", b"cHRM", b"pHYs", b"sBIT", b"tIME"];

/// Checks the chunks of `bytes`, a PNG (its signature already seen), for a
/// tile of `depth`-bit RGB.
pub fn check(bytes: &[u8], depth: u8) -> Result<(), ApiError> {
    let mut rest = bytes
        .strip_prefix(SIGNATURE)
        .ok_or_else(|| bad("no PNG signature"))?;
    let mut index = 0usize;
    loop {
        let (kind, data, after) = chunk(rest, index)?;
        match kind {
            b"IHDR" if index == 0 => header(data, depth)?,
            _ if index == 0 => {
                return Err(bad(&format!("its first chunk is {}, not IHDR", name(kind))));
            }
            b"IHDR" => return Err(bad("it has a second IHDR chunk")),
            b"IDAT" => {}
            b"IEND" => {
                if !after.is_empty() {
                    return Err(bad(&format!("{} bytes follow its IEND chunk", after.len())));
                }
                return Ok(());
            }
            b"PLTE" => return Err(bad("it has a palette (PLTE); tiles are RGB")),
            _ if HARMLESS.contains(&kind) => {}
            _ => {
                return Err(bad(&format!(
                    "it has a {} chunk; tiles carry only their pixels (IHDR, IDAT, IEND)",
                    name(kind)
                )));
            }
        }
        rest = after;
        index += 1;
    }
}

/// A chunk's type, its data, and the bytes after it.
type Chunk<'a> = (&'a [u8; 4], &'a [u8], &'a [u8]);

/// Chunk `index` at the start of `rest`, with its length and CRC checked.
fn chunk(rest: &[u8], index: usize) -> Result<Chunk<'_>, ApiError> {
    let cut = || bad(&format!("it ends inside chunk {index} (no IEND)"));
    let length = rest.get(..4).ok_or_else(cut)?;
    let length = u32::from_be_bytes(length.try_into().expect("4 bytes")) as usize;
    let end = length
        .checked_add(12)
        .filter(|&e| e <= rest.len())
        .ok_or_else(cut)?;
    let kind: &[u8; 4] = rest[4..8].try_into().expect("4 bytes");
    let data = &rest[8..8 + length];
    let stored = u32::from_be_bytes(rest[8 + length..end].try_into().expect("4 bytes"));
    if crc32fast::hash(&rest[4..8 + length]) != stored {
        return Err(bad(&format!(
            "the CRC of its {} chunk is wrong",
            name(kind)
        )));
    }
    Ok((kind, data, &rest[end..]))
}

/// Checks an IHDR chunk's data for `depth`-bit RGB.
fn header(data: &[u8], depth: u8) -> Result<(), ApiError> {
    if data.len() != 13 {
        return Err(bad(&format!(
            "its IHDR chunk is {} bytes, not 13",
            data.len()
        )));
    }
    let (bits, colour) = (data[8], data[9]);
    let (compression, filter, interlace) = (data[10], data[11], data[12]);
    if (colour, bits) != (2, depth) {
        return Err(bad(&format!(
            "it is {}; png{} tiles are Rgb{depth}",
            colour_name(colour, bits),
            if depth == 8 { "" } else { "16" }
        )));
    }
    if compression != 0 || filter != 0 || interlace > 1 {
        return Err(bad(
            "its IHDR names an unknown compression, filter or interlace method",
        ));
    }
    Ok(())
}

/// A colour type and depth as the decoder names them (`Rgb8`, `La16`, ...).
fn colour_name(colour: u8, bits: u8) -> String {
    match colour {
        0 => format!("L{bits}"),
        2 => format!("Rgb{bits}"),
        3 => format!("a palette image ({bits}-bit indices)"),
        4 => format!("La{bits}"),
        6 => format!("Rgba{bits}"),
        other => format!("of unknown colour type {other}"),
    }
}

/// A chunk type as text, escaped if it is not printable.
fn name(kind: &[u8; 4]) -> String {
    kind.escape_ascii().to_string()
}

fn bad(why: &str) -> ApiError {
    ApiError::BadTile(format!("the tile is not a PNG a tile may be: {why}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dusk_renderer::film::{encode_png, encode_png16};

    fn png(w: u32, h: u32) -> Vec<u8> {
        encode_png(w, h, &vec![7; (w * h * 3) as usize]).unwrap()
    }

    /// `bytes` with a chunk of `kind` and `data` inserted after IHDR.
    fn with_chunk(bytes: &[u8], kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
        let at = 8 + 12 + 13;
        let mut chunk = (data.len() as u32).to_be_bytes().to_vec();
        chunk.extend_from_slice(kind);
        chunk.extend_from_slice(data);
        let crc = crc32fast::hash(&chunk[4..]);
        chunk.extend_from_slice(&crc.to_be_bytes());
        [&bytes[..at], &chunk, &bytes[at..]].concat()
    }

    fn refusal(bytes: &[u8], depth: u8) -> String {
        let e = check(bytes, depth).unwrap_err();
        assert_eq!(e.code(), "bad_tile");
        e.to_string()
    }

    #[test]
    fn the_renderers_tiles_pass() {
        check(&png(16, 16), 8).unwrap();
        check(&encode_png16(4, 3, &[9; 36]).unwrap(), 16).unwrap();
        check(&with_chunk(&png(4, 4), b"gAMA", &[0, 0, 0xb1, 0x8f]), 8).unwrap();
    }

    #[test]
    fn chunks_that_inflate_or_mean_nothing_to_a_tile_are_refused() {
        // An ICC profile's data is a zlib stream; it is refused by name,
        // before any of it is read.
        for kind in [b"iCCP", b"zTXt", b"iTXt", b"tEXt", b"abCd", b"ABCD"] {
            let m = refusal(&with_chunk(&png(4, 4), kind, b"x\0\x78\x9c"), 8);
            let shown = std::str::from_utf8(kind).unwrap();
            assert!(m.contains(&format!("a {shown} chunk")), "{m}");
        }
        let m = refusal(&with_chunk(&png(4, 4), b"PLTE", &[0; 6]), 8);
        assert!(m.contains("palette"), "{m}");
    }

    #[test]
    fn only_rgb_at_the_jobs_depth_passes() {
        let m = refusal(&png(4, 4), 16);
        assert!(m.contains("Rgb8") && m.contains("Rgb16"), "{m}");
        let mut grey = png(4, 4);
        // IHDR's colour type is byte 25 of the file; its CRC follows.
        grey[25] = 0;
        let crc = crc32fast::hash(&grey[12..29]);
        grey[29..33].copy_from_slice(&crc.to_be_bytes());
        assert!(refusal(&grey, 8).contains("it is L8"));
        grey[25] = 3;
        let crc = crc32fast::hash(&grey[12..29]);
        grey[29..33].copy_from_slice(&crc.to_be_bytes());
        assert!(refusal(&grey, 8).contains("palette image"));
    }

    #[test]
    fn a_bad_crc_a_cut_file_and_trailing_bytes_are_refused() {
        let good = png(8, 8);
        let mut flipped = good.clone();
        let idat = 8 + 25 + 8; // the first IDAT's first data byte
        flipped[idat] ^= 1;
        assert!(refusal(&flipped, 8).contains("CRC of its IDAT"));
        assert!(refusal(&good[..good.len() - 6], 8).contains("no IEND"));
        assert!(refusal(&good[..20], 8).contains("no IEND"));
        let trailing = [&good[..], b"junk"].concat();
        assert!(refusal(&trailing, 8).contains("4 bytes follow"));
        let mut huge = good.clone();
        huge[33..37].copy_from_slice(&u32::MAX.to_be_bytes());
        assert!(refusal(&huge, 8).contains("no IEND"));
        let headless = [&good[..8], &good[33..]].concat();
        assert!(refusal(&headless, 8).contains("not IHDR"));
    }
}
