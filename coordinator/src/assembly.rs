//! Frames assembled from tiles as they arrive.
//!
//! Every accepted tile is stored as an object (so nothing depends on one
//! replica's memory) and also copied into its frame's canvas in this
//! replica's memory, a cache that saves reading it back. When the frame's
//! last tile is in, whichever replica accepted it reads the tiles its
//! canvas lacks (those other replicas accepted, or all of them after a
//! restart) and encodes the frame with the renderer's own encoder of the
//! job's format ([`crate::pixels`]), so the frame is byte-identical to
//! `dusk-render animate`'s.

use std::collections::{BTreeSet, HashMap};
use std::sync::Mutex;

use dusk_renderer::film::Format;

use crate::error::ApiError;
use crate::pixels::Pixels;

/// The most frames in progress one replica keeps canvases of; past it the
/// least recently touched is dropped (its tiles are read back if this
/// replica finishes it).
const MAX_CANVASES: usize = 16;

/// A frame being assembled, in its job's format, and which tiles it
/// holds, by task and lease epoch (a requeued frame's tiles come under new
/// epochs, so a canvas left from the generation before is painted over).
#[derive(Debug)]
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub pixels: Pixels,
    pub placed: BTreeSet<(i64, i64)>,
}

impl Canvas {
    /// A black canvas.
    pub fn blank(format: Format, width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            pixels: Pixels::blank(format, width, height),
            placed: BTreeSet::new(),
        }
    }

    /// Copies the tile of `task` under lease `epoch` to its place (the
    /// rect lies inside the frame: tasks are made from the frame's size).
    pub fn place(&mut self, (task, epoch): (i64, i64), rect: [u32; 4], tile: &Pixels) {
        self.pixels.place(self.width, rect, tile);
        self.placed.insert((task, epoch));
    }

    /// The frame encoded in its format.
    pub fn encode(&self) -> Result<Vec<u8>, ApiError> {
        self.pixels
            .encode(self.width, self.height)
            .map_err(|e| ApiError::internal("encoding a frame", e))
    }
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
        tile: &Pixels,
        complete: bool,
    ) -> Option<Canvas> {
        let tick = self
            .clock
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut canvases = self.lock();
        let entry = canvases
            .entry((job, frame))
            .or_insert_with(|| (tick, Canvas::blank(tile.format(), width, height)));
        entry.0 = tick;
        entry.1.place((task, epoch), rect, tile);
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

    fn rgb(v: &[u8]) -> Pixels {
        Pixels::Rgb8(v.to_vec())
    }

    #[test]
    fn tiles_land_where_they_belong() {
        let a = Assembler::default();
        assert!(
            a.place((1, 0), (3, 2), (7, 1, [1, 0, 2, 2]), &rgb(&[9; 12]), false)
                .is_none()
        );
        let frame = a
            .place((1, 0), (3, 2), (8, 1, [0, 0, 1, 2]), &rgb(&[5; 6]), true)
            .unwrap();
        assert_eq!(
            frame.pixels,
            rgb(&[5, 5, 5, 9, 9, 9, 9, 9, 9, 5, 5, 5, 9, 9, 9, 9, 9, 9])
        );
        assert_eq!(
            frame.placed.into_iter().collect::<Vec<_>>(),
            [(7, 1), (8, 1)]
        );
        assert!(a.is_empty());
    }

    #[test]
    fn a_canvas_takes_its_first_tiles_format() {
        let a = Assembler::default();
        let tile = Pixels::Rgb32F(vec![0.5; 3]);
        let frame = a
            .place((1, 0), (1, 1), (7, 1, [0, 0, 1, 1]), &tile, true)
            .unwrap();
        assert_eq!(frame.pixels, tile);
        assert_eq!(
            frame.encode().unwrap(),
            dusk_renderer::film::encode_exr(1, 1, &[0.5; 3]).unwrap()
        );
    }

    #[test]
    fn the_cache_keeps_the_most_recent_frames() {
        let a = Assembler::default();
        for frame in 0..(MAX_CANVASES as u32 + 5) {
            a.place(
                (1, frame),
                (1, 1),
                (i64::from(frame), 1, [0, 0, 1, 1]),
                &rgb(&[1; 3]),
                false,
            );
        }
        assert_eq!(a.len(), MAX_CANVASES);
        assert!(a.take(1, 0).is_none(), "the oldest went first");
        assert!(a.take(1, MAX_CANVASES as u32 + 4).is_some());
    }
}
