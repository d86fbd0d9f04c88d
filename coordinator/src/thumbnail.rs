//! Thumbnails (`GET /v1/jobs/{id}/frames/{frame}/thumbnail?size=N`): a
//! small 8-bit sRGB PNG of a frame, finished or with the tiles in so far.
//!
//! A thumbnail is of the frame's current generation (a requeued frame
//! shows its new tiles as they come). It is made once and stored as an
//! object, so every replica serves the same one without making it again:
//! a finished frame's under one key for good, a partial frame's under a
//! key that counts its accepted tiles, so it is made again as more arrive
//! (`keys::thumbnail`; those are deleted when the frame is written, and a
//! generation's all when the next one is).
//! Pixels are first made 8-bit sRGB as the PNG output makes them: a PNG
//! frame as it is, a 16-bit one rounded to 8 bits, an EXR one through the
//! scene's own tone mapper (exposure, filmic curve, sRGB). Tiles not yet
//! in are neutral grey. Then each thumbnail pixel is the mean of the
//! frame pixels under it (a box filter, in integers, so the same input
//! always gives the same bytes).

use dusk_renderer::film::{Format, ToneMapper, encode_png};
use dusk_renderer::scene::Scene;

use crate::accept::cpu;
use crate::error::ApiError;
use crate::objects::keys;
use crate::pixels::{Pixels, decode};
use crate::state::Shared;
use crate::store::{FrameRecord, JobRecord};

/// The longest side when the request names none.
pub const DEFAULT_SIZE: u32 = 256;

/// The sizes a request may ask for.
pub const SIZES: std::ops::RangeInclusive<u32> = 16..=1024;

/// The grey of pixels whose tile is not in yet.
const MISSING: u8 = 128;

/// A thumbnail's size: the frame scaled so its longest side is `longest`
/// (never larger than the frame), each side at least 1.
pub fn fit((width, height): (u32, u32), longest: u32) -> (u32, u32) {
    let side = width.max(height);
    let longest = u64::from(longest.min(side));
    let scale = |v: u32| ((u64::from(v) * longest + u64::from(side) / 2) / u64::from(side)).max(1);
    (scale(width) as u32, scale(height) as u32)
}

/// Box-filters 8-bit RGB `from` (`width`×`height`) down to `to` pixels.
pub fn downscale(rgb: &[u8], (width, height): (u32, u32), to: (u32, u32)) -> Vec<u8> {
    let (tw, th) = to;
    // The source span [start, end) under destination pixel i of n.
    let span = |i: u32, n: u32, of: u32| {
        let start = (u64::from(i) * u64::from(of) / u64::from(n)) as usize;
        let end = (u64::from(i + 1) * u64::from(of) / u64::from(n)) as usize;
        start..end.max(start + 1)
    };
    let mut out = Vec::with_capacity(tw as usize * th as usize * 3);
    for j in 0..th {
        let rows = span(j, th, height);
        for i in 0..tw {
            let cols = span(i, tw, width);
            let mut sum = [0u64; 3];
            for y in rows.clone() {
                for x in cols.clone() {
                    let p = (y * width as usize + x) * 3;
                    for (c, s) in sum.iter_mut().enumerate() {
                        *s += u64::from(rgb[p + c]);
                    }
                }
            }
            let n = (rows.len() * cols.len()) as u64;
            out.extend(sum.map(|s| ((s + n / 2) / n) as u8));
        }
    }
    out
}

/// Pixels of any format as 8-bit sRGB, as the PNG output would have them.
pub fn to_srgb8(pixels: &Pixels, tone: Option<&ToneMapper>) -> Vec<u8> {
    match pixels {
        Pixels::Rgb8(p) => p.clone(),
        Pixels::Rgb16(p) => p
            .iter()
            .map(|&v| ((u32::from(v) * 255 + 32_767) / 65_535) as u8)
            .collect(),
        Pixels::Rgb32F(p) => {
            let tone = tone.expect("an EXR frame's thumbnail needs the scene's tone mapper");
            p.chunks_exact(3)
                .flat_map(|c| tone.map(glam::Vec3::new(c[0], c[1], c[2])))
                .collect()
        }
    }
}

/// Where a thumbnail of the frame's current generation is kept: for good
/// once its image is written, else under its count of accepted tiles.
pub fn key(job: i64, frame: &FrameRecord, size: u32) -> String {
    let tiles = (!frame.written).then_some(frame.tiles_done);
    keys::thumbnail(job, frame.frame, frame.generation, size, tiles)
}

/// The scene's tone mapper, for EXR frames.
async fn tone_mapper(s: &Shared, job: i64) -> Result<ToneMapper, ApiError> {
    let text = s.store.scene(job).await?;
    let scene = Scene::from_json(&text)
        .map_err(|e| ApiError::Internal(format!("job {job}'s stored scene: {e}")))?;
    Ok(ToneMapper::new(
        &scene.render.tone_map,
        scene.render.exposure,
    ))
}

/// The frame as 8-bit sRGB, from the stored frame or its tiles so far
/// (grey where a tile is missing); and whether it is complete as of the
/// record (a tile deleted meanwhile, as the frame was written, is grey
/// and the result is not to be kept).
async fn frame_srgb8(
    s: &Shared,
    job: &JobRecord,
    frame: &FrameRecord,
    format: Format,
) -> Result<(Vec<u8>, bool), ApiError> {
    let (w, h) = (job.width, job.height);
    let tone = match format {
        Format::Exr => Some(tone_mapper(s, job.id).await?),
        Format::Png | Format::Png16 => None,
    };
    if frame.written {
        let key = keys::frame(job.id, frame.frame, frame.generation, format);
        let bytes = s.objects.get(&key).await?.ok_or_else(|| {
            ApiError::Internal(format!("frame {key} is missing from the objects"))
        })?;
        let rgb = cpu(move || Ok(to_srgb8(&decode(format, &bytes, w, h)?, tone.as_ref()))).await?;
        return Ok((rgb, true));
    }
    let mut rgb = Pixels::Rgb8(vec![MISSING; w as usize * h as usize * 3]);
    let mut whole = true;
    for tile in s.store.done_tiles(job.id, frame.frame).await? {
        let at = (tile.task, tile.epoch);
        let key = keys::tile(job.id, frame.frame, frame.generation, at, format);
        let Some(bytes) = s.objects.get(&key).await? else {
            whole = false;
            continue;
        };
        let [_, _, tw, th] = tile.rect;
        let part = cpu(move || {
            let pixels = decode(format, &bytes, tw, th)?;
            Ok(Pixels::Rgb8(to_srgb8(&pixels, tone.as_ref())))
        })
        .await?;
        rgb.place(w, tile.rect, &part);
    }
    let Pixels::Rgb8(rgb) = rgb else {
        unreachable!("an 8-bit canvas")
    };
    Ok((rgb, whole))
}

/// The thumbnail of `frame` at `size`: the stored one, or made now and
/// stored (unless a tile vanished while it was made, or the disk is full).
pub async fn thumbnail(
    s: &Shared,
    job: &JobRecord,
    frame: &FrameRecord,
    size: u32,
) -> Result<bytes::Bytes, ApiError> {
    let key = key(job.id, frame, size);
    if let Some(png) = s.objects.get(&key).await? {
        return Ok(png);
    }
    let format = s.formats.get(&*s.store, job.id).await?;
    let (rgb, whole) = frame_srgb8(s, job, frame, format).await?;
    let from = (job.width, job.height);
    let to = fit(from, size);
    let png: bytes::Bytes = cpu(move || {
        encode_png(to.0, to.1, &downscale(&rgb, from, to))
            .map_err(|e| ApiError::internal("encoding a thumbnail", e))
    })
    .await?
    .into();
    if whole {
        match s.objects.put(&key, png.clone()).await {
            Ok(()) => {}
            // A cache: on a full disk the thumbnail is served all the
            // same, and stored by a later request once there is room.
            Err(e @ crate::objects::ObjectError::Full { .. }) => {
                tracing::warn!(
                    job = job.id,
                    frame = frame.frame,
                    "keeping a thumbnail: {e}"
                );
            }
            Err(e) => return Err(e.into()),
        }
    }
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dusk_renderer::scene::ToneMapSettings;

    #[test]
    fn the_longest_side_is_the_size_never_past_the_frame() {
        assert_eq!(fit((1920, 1080), 256), (256, 144));
        assert_eq!(fit((1080, 1920), 256), (144, 256));
        assert_eq!(fit((100, 50), 256), (100, 50));
        assert_eq!(fit((4000, 1), 16), (16, 1));
    }

    #[test]
    fn downscaling_averages_the_pixels_under_each() {
        // 4×2: a black and a white 2×2 block side by side.
        let mut rgb = Vec::new();
        for _ in 0..2 {
            rgb.extend([0u8; 6]);
            rgb.extend([255u8; 6]);
        }
        assert_eq!(downscale(&rgb, (4, 2), (2, 1)), [0, 0, 0, 255, 255, 255]);
        assert_eq!(downscale(&rgb, (4, 2), (1, 1)), [128, 128, 128]);
        assert_eq!(downscale(&rgb, (4, 2), (4, 2)), rgb, "same size: unchanged");
        assert_eq!(
            downscale(&rgb, (4, 2), (3, 1)),
            downscale(&rgb, (4, 2), (3, 1)),
            "deterministic"
        );
    }

    #[test]
    fn every_format_becomes_what_the_png_output_shows() {
        let tone = ToneMapper::new(&ToneMapSettings::default(), 1.0);
        let radiance = glam::Vec3::new(0.05, 0.4, 3.0);
        let exr = Pixels::Rgb32F(radiance.to_array().to_vec());
        assert_eq!(to_srgb8(&exr, Some(&tone)), tone.map(radiance));
        let deep = Pixels::Rgb16(tone.map16(radiance).to_vec());
        assert_eq!(to_srgb8(&deep, None), tone.map(radiance));
        assert_eq!(to_srgb8(&Pixels::Rgb8(vec![1, 2, 3]), None), [1, 2, 3]);
    }
}
