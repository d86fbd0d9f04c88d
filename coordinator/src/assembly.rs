//! Frames assembled from tiles as they arrive.
//!
//! Every accepted tile is stored as an object (so nothing depends on one
//! replica's memory) and also copied into its frame's canvas in this
//! replica's memory, a cache that saves reading it back. When the frame's
//! last tile is in, whichever replica accepted it reads the tiles its
//! canvas lacks (those other replicas accepted, or all of them after a
//! restart) and encodes the frame with the renderer's own PNG encoder, so
//! the frame is byte-identical to `dusk-render animate`'s.

use std::collections::{BTreeSet, HashMap};
use std::sync::Mutex;

use image::{ColorType, ImageFormat};

use crate::error::ApiError;

/// The most frames in progress one replica keeps canvases of; past it the
/// least recently touched is dropped (its tiles are read back if this
/// replica finishes it).
const MAX_CANVASES: usize = 16;

/// A frame being assembled: 8-bit sRGB, row-major, and which tiles it
/// holds, by task and lease epoch (a requeued frame's tiles come under new
/// epochs, so a canvas left from the generation before is painted over).
#[derive(Debug)]
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
    pub placed: BTreeSet<(i64, i64)>,
}

impl Canvas {
    /// A black canvas.
    pub fn blank(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            rgb: vec![0; width as usize * height as usize * 3],
            placed: BTreeSet::new(),
        }
    }

    /// Copies the tile of `task` under lease `epoch` to its place (the
    /// rect lies inside the frame: tasks are made from the frame's size).
    pub fn place(&mut self, (task, epoch): (i64, i64), rect: [u32; 4], rgb: &[u8]) {
        let [x, y, w, _] = rect.map(|v| v as usize);
        let row = w * 3;
        for (i, line) in rgb.chunks_exact(row).enumerate() {
            let start = ((y + i) * self.width as usize + x) * 3;
            self.rgb[start..start + row].copy_from_slice(line);
        }
        self.placed.insert((task, epoch));
    }

    /// The frame as PNG bytes.
    pub fn encode(&self) -> Result<Vec<u8>, ApiError> {
        dusk_renderer::film::encode_png(self.width, self.height, &self.rgb)
            .map_err(|e| ApiError::internal("encoding a frame", e))
    }
}

/// Decodes an uploaded tile, refusing anything but an 8-bit RGB PNG of
/// exactly `width`×`height`.
pub fn decode_tile(bytes: &[u8], width: u32, height: u32) -> Result<Vec<u8>, ApiError> {
    let image = image::load_from_memory_with_format(bytes, ImageFormat::Png)
        .map_err(|e| ApiError::BadTile(format!("the tile is not a readable PNG: {e}")))?;
    if (image.width(), image.height()) != (width, height) {
        return Err(ApiError::BadTile(format!(
            "the tile is {}×{} but the task's tile is {width}×{height}",
            image.width(),
            image.height()
        )));
    }
    if image.color() != ColorType::Rgb8 {
        return Err(ApiError::BadTile(format!(
            "the tile is {:?}; tiles are 8-bit RGB",
            image.color()
        )));
    }
    Ok(image.into_rgb8().into_raw())
}

/// The canvases of frames in progress on this replica.
#[derive(Debug, Default)]
pub struct Assembler {
    canvases: Mutex<HashMap<(i64, u32), (u64, Canvas)>>,
    clock: std::sync::atomic::AtomicU64,
}

impl Assembler {
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<(i64, u32), (u64, Canvas)>> {
        self.canvases.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Places the tile of `task` under lease `epoch` into its frame's canvas. Returns the
    /// canvas, taken out of the cache, when `complete` (the frame's last
    /// tile): the caller fills in what it lacks and writes the frame.
    pub fn place(
        &self,
        (job, frame): (i64, u32),
        (width, height): (u32, u32),
        (task, epoch, rect): (i64, i64, [u32; 4]),
        rgb: &[u8],
        complete: bool,
    ) -> Option<Canvas> {
        let tick = self
            .clock
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut canvases = self.lock();
        let entry = canvases
            .entry((job, frame))
            .or_insert_with(|| (tick, Canvas::blank(width, height)));
        entry.0 = tick;
        entry.1.place((task, epoch), rect, rgb);
        if complete {
            return canvases.remove(&(job, frame)).map(|(_, c)| c);
        }
        if canvases.len() > MAX_CANVASES
            && let Some(oldest) = canvases
                .iter()
                .min_by_key(|(_, (t, _))| *t)
                .map(|(k, _)| *k)
        {
            canvases.remove(&oldest);
        }
        None
    }

    /// Takes a frame's canvas out of the cache, if this replica has one.
    pub fn take(&self, job: i64, frame: u32) -> Option<Canvas> {
        self.lock().remove(&(job, frame)).map(|(_, c)| c)
    }

    /// Drops a job's canvases (the job was deleted).
    pub fn forget(&self, job: i64) {
        self.lock().retain(|(j, _), _| *j != job);
    }

    /// Frames in progress.
    pub fn len(&self) -> usize {
        self.lock().len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png(w: u32, h: u32, fill: u8) -> Vec<u8> {
        dusk_renderer::film::encode_png(w, h, &vec![fill; (w * h * 3) as usize]).unwrap()
    }

    #[test]
    fn tiles_of_the_wrong_size_or_kind_are_refused() {
        assert_eq!(decode_tile(&png(4, 3, 7), 4, 3).unwrap().len(), 36);
        assert_eq!(
            decode_tile(&png(4, 3, 7), 3, 4).unwrap_err().code(),
            "bad_tile"
        );
        assert_eq!(
            decode_tile(b"not a png", 4, 3).unwrap_err().code(),
            "bad_tile"
        );
        let mut rgba = Vec::new();
        image::RgbaImage::new(4, 3)
            .write_to(&mut std::io::Cursor::new(&mut rgba), ImageFormat::Png)
            .unwrap();
        assert!(
            decode_tile(&rgba, 4, 3)
                .unwrap_err()
                .to_string()
                .contains("RGB")
        );
    }

    #[test]
    fn tiles_land_where_they_belong() {
        let a = Assembler::default();
        assert!(
            a.place((1, 0), (3, 2), (7, 1, [1, 0, 2, 2]), &[9; 12], false)
                .is_none()
        );
        let frame = a
            .place((1, 0), (3, 2), (8, 1, [0, 0, 1, 2]), &[5; 6], true)
            .unwrap();
        assert_eq!(
            frame.rgb,
            [5, 5, 5, 9, 9, 9, 9, 9, 9, 5, 5, 5, 9, 9, 9, 9, 9, 9]
        );
        assert_eq!(
            frame.placed.into_iter().collect::<Vec<_>>(),
            [(7, 1), (8, 1)]
        );
        assert!(a.is_empty());
    }

    #[test]
    fn the_cache_keeps_the_most_recent_frames() {
        let a = Assembler::default();
        for frame in 0..(MAX_CANVASES as u32 + 5) {
            a.place(
                (1, frame),
                (1, 1),
                (i64::from(frame), 1, [0, 0, 1, 1]),
                &[1; 3],
                false,
            );
        }
        assert_eq!(a.len(), MAX_CANVASES);
        assert!(a.take(1, 0).is_none(), "the oldest went first");
        assert!(a.take(1, MAX_CANVASES as u32 + 4).is_some());
    }
}
