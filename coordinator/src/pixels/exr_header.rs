//! What a tile's OpenEXR header may say, checked before the decoder reads
//! a block.
//!
//! The decoder (the `exr` crate, through `image`) sizes its buffer for a
//! block from the header's tile description, before it has read a byte of
//! the block, and outside the limits that bound the pixels: an 818-byte
//! tile of a 4×3 task declaring tiles of 16,776,256×64 pixels made it
//! allocate and zero 1.9 GB (found by `fuzz/`'s `tile` target). So the
//! header is read first, by the decoder's own header reader (a reader of
//! our own would disagree with it on malformed headers, and the decoder's
//! reading is the one that allocates), and only this passes:
//!
//! - one part, of flat (not deep) data;
//! - one to four channels (the decoder then says which: only RGB passes);
//! - blocks (tiles or groups of scan lines) whose pixels, at most 16 bytes
//!   each, fit in the decoder's allocation cap for the tile
//!   ([`super::alloc_cap`]): a 4×3 tile in the encoder's 64×64 blocks is
//!   48 KiB, the refused one 12 GiB.
//!
//! Anything else is refused with `400 bad_tile`, saying what.

use std::io::Cursor;

use exr::meta::{BlockDescription, MetaData};

use crate::error::ApiError;

/// The OpenEXR magic number.
pub const MAGIC: &[u8; 4] = &[0x76, 0x2f, 0x31, 0x01];

/// The most channels a tile's file may have: R, G, B and perhaps A.
const MAX_CHANNELS: usize = 4;

/// Checks the header of `bytes`, an OpenEXR file (its magic already
/// seen), for a tile of `width`×`height` pixels.
pub fn check(bytes: &[u8], width: u32, height: u32) -> Result<(), ApiError> {
    let meta = MetaData::read_from_buffered(Cursor::new(bytes), false)
        .map_err(|e| bad(&format!("its header does not read: {e}")))?;
    let [header] = meta.headers.as_slice() else {
        return Err(bad(&format!(
            "it has {} parts; tiles have one",
            meta.headers.len()
        )));
    };
    if header.deep {
        return Err(bad("it holds deep data; tiles hold one sample a pixel"));
    }
    let channels = &header.channels.list;
    if !(1..=MAX_CHANNELS).contains(&channels.len()) {
        return Err(bad(&format!(
            "it has {} channels; tiles have R, G and B",
            channels.len()
        )));
    }
    let pixel_bytes: u64 = channels
        .iter()
        .map(|c| c.sample_type.bytes_per_sample() as u64)
        .sum();
    let (block_width, block_height) = match header.blocks {
        BlockDescription::Tiles(tiles) => (tiles.tile_size.0, tiles.tile_size.1),
        BlockDescription::ScanLines => (
            header.layer_size.0,
            header.compression.scan_lines_per_block(),
        ),
    };
    let block_bytes = u128::from(pixel_bytes) * block_width as u128 * block_height as u128;
    let cap = super::alloc_cap(width, height);
    if block_bytes > u128::from(cap) {
        return Err(bad(&format!(
            "its blocks are {block_width}×{block_height} pixels ({} MiB), for a tile of \
             {width}×{height} (at most {} MiB)",
            block_bytes >> 20,
            cap >> 20
        )));
    }
    Ok(())
}

fn bad(why: &str) -> ApiError {
    ApiError::BadTile(format!(
        "the tile is not an OpenEXR file a tile may be: {why}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dusk_renderer::film::encode_exr;

    fn exr(w: u32, h: u32) -> Vec<u8> {
        encode_exr(w, h, &vec![0.5; (w * h * 3) as usize]).unwrap()
    }

    /// The offset of attribute `name`'s value in `bytes`.
    fn value_at(bytes: &[u8], name: &[u8]) -> usize {
        let key = [name, b"\0"].concat();
        let at = bytes.windows(key.len()).position(|w| w == key).unwrap() + key.len();
        let kind = bytes[at..].iter().position(|&b| b == 0).unwrap();
        at + kind + 1 + 4
    }

    fn refusal(bytes: &[u8], w: u32, h: u32) -> String {
        let e = check(bytes, w, h).unwrap_err();
        assert_eq!(e.code(), "bad_tile");
        e.to_string()
    }

    #[test]
    fn the_renderers_tiles_pass() {
        for (w, h) in [(1, 1), (4, 3), (64, 64), (300, 17)] {
            check(&exr(w, h), w, h).unwrap();
        }
    }

    #[test]
    fn blocks_larger_than_the_tile_are_refused_before_decoding() {
        // The fuzzer's tile: blocks of 16776256×64 for a 4×3 task.
        let mut huge = exr(4, 3);
        let at = value_at(&huge, b"tiles");
        huge[at..at + 4].copy_from_slice(&0x00ff_fc40u32.to_le_bytes());
        let m = refusal(&huge, 4, 3);
        assert!(
            m.contains("blocks are 16776256×64 pixels (12287 MiB)"),
            "{m}"
        );
        // Blocks of 4096×4096 are 192 MiB: too big for a 4×3 tile, not for
        // a tile of their size.
        let mut big = exr(4, 3);
        big[at..at + 4].copy_from_slice(&4096u32.to_le_bytes());
        big[at + 4..at + 8].copy_from_slice(&4096u32.to_le_bytes());
        assert!(refusal(&big, 4, 3).contains("4096×4096 pixels (192 MiB)"));
        check(&big, 4096, 4096).unwrap();
    }

    #[test]
    fn other_files_and_cut_headers_are_refused() {
        let good = exr(4, 3);
        let mut multipart = good.clone();
        multipart[5] |= 0x10;
        assert!(refusal(&multipart, 4, 3).contains("header does not read"));
        assert!(refusal(&good[..40], 4, 3).contains("header does not read"));
    }
}
