//! Accepting a tile: validate, store, record, place, and finish its frame.
//!
//! The order is what makes a crash harmless. The tile file is written and
//! synced, then the database records the task done, in one critical
//! section with the lease check (so a stale upload can never overwrite an
//! accepted tile). Only then is the answer sent. When the frame's last tile
//! is in, the frame is encoded and written, then marked written, then its
//! tile files go. Encoding and writing the frame happen after the worker
//! has its answer ([`FinishFrame`]), so a worker never waits for assembly;
//! a restart finishes any frame stopped in between.
//!
//! A worker whose answer was lost (the coordinator died after recording
//! the tile) sends the same upload again under the same lease: that is
//! acknowledged as [`TileOutcome::AlreadyAccepted`] and changes nothing, so
//! the worker learns the truth and the tile still counts once.

use crate::assembly::{Canvas, decode_tile};
use crate::error::ApiError;
use crate::queue::{QueueError, TaskPlace, TileReport};
use crate::state::{Shared, now};
use crate::storage::write_atomic;

/// A frame whose last tile is in, to encode and write.
#[derive(Debug)]
pub struct FinishFrame {
    pub job: i64,
    pub frame: u32,
    canvas: Canvas,
}

impl FinishFrame {
    /// Encodes and writes the frame, marks it, removes its tiles.
    pub fn run(self, s: &Shared) -> Result<(), ApiError> {
        write_frame(s, self.job, self.frame, &self.canvas)
    }
}

/// What became of an uploaded tile.
#[derive(Debug)]
pub enum TileOutcome {
    /// Recorded now; `finish` is the frame to write when it was the last tile.
    Accepted { finish: Option<FinishFrame> },
    /// Recorded earlier under this same lease: a retried upload.
    AlreadyAccepted,
}

/// Accepts `png` as task `task`'s tile under lease `epoch`.
pub fn accept_tile(
    s: &Shared,
    task: i64,
    epoch: i64,
    report: &TileReport,
    png: &[u8],
) -> Result<TileOutcome, ApiError> {
    let place = s.queue().task_place(task)?;
    let [_, _, w, h] = place.rect;
    let max_pixels = u64::from(w) * u64::from(h);
    if report.error.pixels > max_pixels {
        return Err(ApiError::BadRequest(format!(
            "pixels: {} is more than the tile's {max_pixels}",
            report.error.pixels
        )));
    }
    let rgb = decode_tile(png, w, h)?;
    let finished = {
        let mut queue = s.queue();
        match queue.check_live(task, epoch) {
            Ok(()) => {}
            Err(QueueError::Stale { .. }) if queue.accepted_under(task, epoch)? => {
                return Ok(TileOutcome::AlreadyAccepted);
            }
            Err(e) => return Err(e.into()),
        }
        let size = queue.frame_size(place.job)?;
        write_atomic(&s.data.tile(place.job, task), png)
            .map_err(|e| ApiError::internal("storing a tile", e))?;
        let accepted = queue.accept_tile(task, epoch, report)?;
        s.metrics.tile(place.job, &accepted.worker, now());
        let complete = accepted.accepted.frame_complete;
        // The frame's earlier tiles are read back only when its canvas was
        // lost to a restart.
        let queue = &*queue;
        s.assembler.place(
            (place.job, place.frame),
            size,
            place.rect,
            &rgb,
            complete,
            |canvas| load_tiles(s, canvas, &queue.done_tiles(place.job, place.frame)?),
        )?
    };
    Ok(TileOutcome::Accepted {
        finish: finished.map(|canvas| FinishFrame {
            job: place.job,
            frame: place.frame,
            canvas,
        }),
    })
}

/// Fills a canvas from accepted tiles on disk.
fn load_tiles(s: &Shared, canvas: &mut Canvas, tiles: &[TaskPlace]) -> Result<(), ApiError> {
    for tile in tiles {
        let file = s.data.tile(tile.job, tile.task);
        let png = std::fs::read(&file).map_err(|e| {
            ApiError::internal(&format!("reading accepted tile {}", file.display()), e)
        })?;
        let [_, _, w, h] = tile.rect;
        let rgb = decode_tile(&png, w, h)?;
        canvas.place(tile.rect, &rgb);
    }
    Ok(())
}

/// Writes a finished frame, marks it, and removes its tiles.
fn write_frame(s: &Shared, job: i64, frame: u32, canvas: &Canvas) -> Result<(), ApiError> {
    let png = canvas.encode()?;
    write_atomic(&s.data.frame(job, frame), &png)
        .map_err(|e| ApiError::internal("writing a frame", e))?;
    let tiles = {
        let mut queue = s.queue();
        queue.mark_written(job, frame)?;
        queue.done_tiles(job, frame)?
    };
    for tile in tiles {
        let _ = std::fs::remove_file(s.data.tile(job, tile.task));
    }
    tracing::info!(job, frame, "frame written");
    Ok(())
}

/// Finishes frames whose tiles were all accepted before a restart but
/// which were not yet written.
pub fn recover(s: &Shared) -> Result<usize, ApiError> {
    let pending = s.queue().unwritten_frames()?;
    for &(job, frame) in &pending {
        let (record, tiles) = {
            let queue = s.queue();
            (queue.job(job)?, queue.done_tiles(job, frame)?)
        };
        let mut canvas = Canvas::blank(record.width, record.height);
        load_tiles(s, &mut canvas, &tiles)?;
        write_frame(s, job, frame, &canvas)?;
    }
    Ok(pending.len())
}
