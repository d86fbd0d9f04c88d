//! Frames assembled from tiles as they arrive.
//!
//! Each accepted tile is written to disk (so a restart loses nothing) and
//! copied into its frame's canvas in memory; when the frame's last tile
//! arrives the canvas is encoded with the renderer's own PNG encoder, so
//! the frame is byte-identical to `dusk-render animate`'s. A canvas lost to
//! a restart is rebuilt from the frame's tile files on its next tile.

use std::collections::HashMap;
use std::collections::hash_map::Entry;
use std::sync::Mutex;

use image::{ColorType, ImageFormat};

use crate::error::ApiError;

/// A frame being assembled: 8-bit sRGB, row-major.
#[derive(Debug)]
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

impl Canvas {
    /// A black canvas.
    pub fn blank(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            rgb: vec![0; width as usize * height as usize * 3],
        }
    }

    /// Copies a tile's pixels to its place (the rect lies inside the frame:
    /// tasks are made from the frame's size).
    pub fn place(&mut self, rect: [u32; 4], rgb: &[u8]) {
        let [x, y, w, _] = rect.map(|v| v as usize);
        let row = w * 3;
        for (i, line) in rgb.chunks_exact(row).enumerate() {
            let start = ((y + i) * self.width as usize + x) * 3;
            self.rgb[start..start + row].copy_from_slice(line);
        }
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

/// The canvases of frames in progress.
#[derive(Debug, Default)]
pub struct Assembler {
    canvases: Mutex<HashMap<(i64, u32), Canvas>>,
}

impl Assembler {
    /// Places a tile into its frame's canvas, first rebuilding the canvas
    /// with `earlier` (the frame's accepted tiles on disk) if it is not in
    /// memory. Returns the canvas when `complete` (the frame's last tile).
    pub fn place(
        &self,
        (job, frame): (i64, u32),
        (width, height): (u32, u32),
        rect: [u32; 4],
        rgb: &[u8],
        complete: bool,
        earlier: impl FnOnce(&mut Canvas) -> Result<(), ApiError>,
    ) -> Result<Option<Canvas>, ApiError> {
        let mut canvases = self.canvases.lock().unwrap_or_else(|p| p.into_inner());
        let canvas = match canvases.entry((job, frame)) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => {
                let mut canvas = Canvas::blank(width, height);
                earlier(&mut canvas)?;
                e.insert(canvas)
            }
        };
        canvas.place(rect, rgb);
        Ok(if complete {
            canvases.remove(&(job, frame))
        } else {
            None
        })
    }

    /// Drops a job's canvases (the job was deleted).
    pub fn forget(&self, job: i64) {
        let mut canvases = self.canvases.lock().unwrap_or_else(|p| p.into_inner());
        canvases.retain(|(j, _), _| *j != job);
    }

    /// Frames in progress.
    pub fn len(&self) -> usize {
        self.canvases.lock().map(|c| c.len()).unwrap_or(0)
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
        let done = a
            .place((1, 0), (3, 2), [1, 0, 2, 2], &[9; 12], false, |_| Ok(()))
            .unwrap();
        assert!(done.is_none());
        let frame = a
            .place((1, 0), (3, 2), [0, 0, 1, 2], &[5; 6], true, |_| {
                panic!("the canvas is in memory")
            })
            .unwrap()
            .unwrap();
        assert_eq!(
            frame.rgb,
            [5, 5, 5, 9, 9, 9, 9, 9, 9, 5, 5, 5, 9, 9, 9, 9, 9, 9]
        );
        assert!(a.is_empty());
    }
}
