//! Accepting a tile: validate, store, record, place, and finish its frame.
//!
//! The order is what makes a crash harmless, on any replica. The tile is
//! stored as an object under its lease epoch, then the store records the
//! task done, in one transaction with the lease check (so a stale upload
//! is never recorded, and its object, under another epoch, is never
//! read). Only then is the answer sent. When the frame's last tile is in,
//! the replica that accepted it holds the frame's assembly claim: it
//! encodes and stores the frame, marks it written, then deletes the
//! frame's tiles. Encoding and storing happen after the worker has its
//! answer ([`FinishFrame`]), so a worker never waits for assembly. If the
//! replica dies in between, its claim lapses and any replica's sweep
//! ([`finish_pending`]) finishes the frame; writing it twice would write
//! the same bytes under the same key.
//!
//! A worker whose answer was lost (the replica died after recording the
//! tile) sends the same upload again under the same lease, perhaps to
//! another replica: that is acknowledged as [`TileOutcome::AlreadyAccepted`]
//! and changes nothing, so the worker learns the truth and the tile still
//! counts once.

use bytes::Bytes;
use dusk_renderer::film::Format;

use crate::assembly::Canvas;
use crate::error::ApiError;
use crate::events;
use crate::objects::keys;
use crate::pixels::decode;
use crate::state::{Shared, now};
use crate::store::{
    Acceptor, PendingFrame, Standing, StoreError, TileCost, TileReport, UploadTarget,
};

/// How often a frame whose write met a full disk is tried again, seconds.
const FULL_RETRY_SECONDS: f64 = 2.0;

/// A frame whose last tile is in, to encode and store.
#[derive(Debug)]
pub struct FinishFrame {
    pub job: i64,
    pub frame: u32,
    /// The frame's generation whose tiles these are.
    pub generation: i64,
    canvas: Canvas,
}

/// What became of an uploaded tile.
#[derive(Debug)]
pub enum TileOutcome {
    /// Recorded now; `finish` is the frame to write when it was the last tile.
    Accepted { finish: Option<FinishFrame> },
    /// Recorded earlier under this same lease: a retried upload.
    AlreadyAccepted,
}

/// Runs CPU work (decoding and encoding images) off the async runtime.
pub(crate) async fn cpu<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ApiError::internal("decoding or encoding an image", e))?
}

/// Accepts `bytes` (in the job's format) as task `task`'s tile under
/// lease `epoch`.
pub async fn accept_tile(
    s: &Shared,
    task: i64,
    epoch: i64,
    report: &TileReport,
    bytes: Bytes,
) -> Result<TileOutcome, ApiError> {
    let UploadTarget { place, standing } = s.store.upload_target(task, epoch).await?;
    let [_, _, w, h] = place.rect;
    let max_pixels = u64::from(w) * u64::from(h);
    if report.error.pixels > max_pixels {
        return Err(ApiError::BadRequest(format!(
            "pixels: {} is more than the tile's {max_pixels}",
            report.error.pixels
        )));
    }
    // The lease first: a stale or repeated upload is answered without
    // decoding a byte of it.
    match standing {
        Standing::Live => {}
        Standing::Accepted => return Ok(TileOutcome::AlreadyAccepted),
        Standing::Stale => return Err(StoreError::Stale { task, epoch }.into()),
    }
    let format = s.formats.get(&*s.store, place.job).await?;
    let pixels = {
        let bytes = bytes.clone();
        cpu(move || decode(format, &bytes, w, h)).await?
    };
    s.objects
        .put(
            &keys::tile(
                place.job,
                place.frame,
                place.generation,
                (task, epoch),
                format,
            ),
            bytes,
        )
        .await?;
    let by = Acceptor {
        replica: &s.replica,
        now: now(),
    };
    let accepted = match s.store.accept_tile(task, epoch, report, by).await {
        Ok(a) => a,
        // The same upload, sent twice at once, was recorded by the other.
        Err(StoreError::Stale { .. }) if s.store.accepted_under(task, epoch).await? => {
            return Ok(TileOutcome::AlreadyAccepted);
        }
        Err(e) => return Err(e.into()),
    };
    s.metrics.tile(&accepted.worker, by.now);
    crate::verify::sample(s, &place, &accepted.worker, &pixels).await;
    let at = events::TileAt {
        job: place.job,
        frame: place.frame,
        task,
        epoch,
        rect: place.rect,
    };
    // A `done` tile event also says its attempt ended: no `log` event.
    s.events.publish(events::tile(
        &at,
        "done",
        &accepted.worker,
        Some(TileCost::of(report)),
    ));
    let complete = accepted.accepted.frame_complete;
    let canvas = s.assembler.place(
        (place.job, place.frame),
        place.size,
        (task, epoch, place.rect),
        &pixels,
        complete,
    );
    Ok(TileOutcome::Accepted {
        finish: canvas.map(|canvas| FinishFrame {
            job: place.job,
            frame: place.frame,
            generation: place.generation,
            canvas,
        }),
    })
}

impl FinishFrame {
    /// A frame to finish from its stored tiles (after a restart or on
    /// another replica), using this replica's canvas if it has one.
    pub fn pending(s: &Shared, p: &PendingFrame, format: Format) -> Self {
        let (width, height) = p.size;
        let canvas = s
            .assembler
            .take(p.job, p.frame)
            .unwrap_or_else(|| Canvas::blank(format, width, height));
        Self {
            job: p.job,
            frame: p.frame,
            generation: p.generation,
            canvas,
        }
    }

    /// [`Self::run`], tried again every [`FULL_RETRY_SECONDS`] while the
    /// disk is full, for as long as this replica's assembly claim lasts
    /// (after that any replica's sweep takes the frame over). Each try
    /// after the first reads the tiles back from the objects.
    pub async fn run_retrying(self, s: &Shared) -> Result<(), ApiError> {
        let (job, frame, generation) = (self.job, self.frame, self.generation);
        let (format, size) = (
            self.canvas.pixels.format(),
            (self.canvas.width, self.canvas.height),
        );
        let mut result = self.run(s).await;
        let tries = (crate::store::ASSEMBLY_CLAIM_SECONDS * 0.8 / FULL_RETRY_SECONDS) as u32;
        for _ in 0..tries {
            let Err(ApiError::InsufficientStorage(why)) = &result else {
                break;
            };
            tracing::warn!(job, frame, "writing the frame: {why}; trying again");
            tokio::time::sleep(std::time::Duration::from_secs_f64(FULL_RETRY_SECONDS)).await;
            let again = Self {
                job,
                frame,
                generation,
                canvas: Canvas::blank(format, size.0, size.1),
            };
            result = again.run(s).await;
        }
        result
    }

    /// Reads the tiles the canvas lacks, encodes and stores the frame,
    /// deletes its tiles (and thumbnails of it in progress), marks it
    /// written. Each step can be done again:
    /// a run that stopped after storing the frame (its tiles perhaps
    /// already gone) finds the frame stored and goes on from there, so a
    /// written frame never leaves tiles behind.
    pub async fn run(self, s: &Shared) -> Result<(), ApiError> {
        let Self {
            job,
            frame,
            generation,
            canvas,
        } = self;
        let format = canvas.pixels.format();
        let key = keys::frame(job, frame, generation, format);
        let mut legacy = Vec::new();
        if !s.objects.exists(&key).await? {
            let png = assemble(s, (job, frame, generation), canvas, &mut legacy).await?;
            s.objects.put(&key, png.into()).await?;
        }
        s.objects
            .delete_prefix(&keys::frame_tiles(job, frame, generation))
            .await?;
        // Thumbnails of the frame in progress: the finished frame's is
        // made anew (none is made before the frame is marked written).
        s.objects
            .delete_prefix(&keys::partial_thumbnails(job, frame, generation))
            .await?;
        for old in legacy {
            s.objects.delete(&old).await?;
        }
        let written = s.store.mark_written(job, frame, generation).await?;
        if written.marked {
            s.events.publish(events::frame(job, frame, generation));
        }
        if written.job_ended {
            let state = s.store.job(job).await.ok().map(|r| r.state);
            s.events
                .publish(events::job(job, "ended", state.as_deref()));
        }
        if generation > 0 {
            // The image of the generation before, no longer served, and
            // its thumbnails.
            s.objects
                .delete(&keys::frame(job, frame, generation - 1, format))
                .await?;
            s.objects
                .delete_prefix(&keys::frame_thumbnails(job, frame, generation - 1))
                .await?;
        }
        tracing::info!(job, frame, generation, "frame written");
        Ok(())
    }
}

/// Fills `canvas` with the frame's accepted tiles it lacks (read from the
/// objects) and encodes it; `legacy` gets the old-style keys it read.
async fn assemble(
    s: &Shared,
    (job, frame, generation): (i64, u32, i64),
    mut canvas: Canvas,
    legacy: &mut Vec<String>,
) -> Result<Vec<u8>, ApiError> {
    let format = canvas.pixels.format();
    for tile in s.store.done_tiles(job, frame).await? {
        if canvas.placed.contains(&(tile.task, tile.epoch)) {
            continue;
        }
        let key = keys::tile(job, frame, generation, (tile.task, tile.epoch), format);
        let png = match s.objects.get(&key).await? {
            Some(png) => png,
            // Accepted by a coordinator from before tiles were keyed by
            // frame and epoch (a data folder upgraded mid-job).
            None => {
                let old = keys::legacy_tile(job, tile.task);
                let png = s.objects.get(&old).await?.ok_or_else(|| {
                    ApiError::Internal(format!("accepted tile {key} is missing from the objects"))
                })?;
                legacy.push(old);
                png
            }
        };
        let [_, _, w, h] = tile.rect;
        let pixels = cpu(move || decode(format, &png, w, h)).await?;
        canvas.place((tile.task, tile.epoch), tile.rect, &pixels);
    }
    cpu(move || canvas.encode()).await
}

/// Claims and finishes the frames whose tiles are all in but which no
/// replica is storing (a restart, a replica killed mid-assembly, a store
/// or storage blip, a full disk). Every replica runs it periodically;
/// claims keep two from doing the same frame. At start (`starting`), a
/// replica also takes back the claims its previous run under the same
/// name held. A frame that cannot be finished now (its write met a full
/// disk, say) does not hold up the others; it stays unwritten, its tiles
/// kept, and is claimed again once its claim lapses. The first such
/// error is returned, after every claimed frame was tried.
pub async fn finish_pending(s: &Shared, starting: bool) -> Result<usize, ApiError> {
    let pending = s
        .store
        .claim_pending_frames(&s.replica, now(), starting)
        .await?;
    let mut first_error = None;
    for p in &pending {
        let finished = match s.formats.get(&*s.store, p.job).await {
            Ok(format) => FinishFrame::pending(s, p, format).run(s).await,
            Err(e) => Err(e.into()),
        };
        if let Err(e) = finished {
            tracing::warn!(job = p.job, frame = p.frame, "finishing the frame: {e}");
            first_error.get_or_insert(e);
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(pending.len()),
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::auth::Tokens;
    use crate::objects::{LocalObjects, Objects};
    use crate::state::{AppState, Settings};
    use crate::store::{NewJob, SqliteStore, Store, TileSplit, WorkerId};

    const WORKER: WorkerId<'static> = WorkerId {
        name: "w",
        build: "b",
        tags: &[],
        host: None,
        drains: false,
    };

    /// A coordinator over an in-memory store and a temporary folder, with
    /// a one-frame job of two tiles whose tiles are both accepted (but the
    /// frame not written: the replica that accepted them died).
    async fn farm(name: &str) -> (AppState, i64) {
        let (s, id) = queued(name).await;
        while let Some(l) = s.store.lease(WORKER, 0.0, 60.0).await.unwrap().task() {
            let png = dusk_renderer::film::encode_png(16, 16, &[7; 16 * 16 * 3]).unwrap();
            s.objects
                .put(
                    &keys::tile(id, 0, 0, (l.task, l.epoch), Format::Png),
                    png.into(),
                )
                .await
                .unwrap();
            let by = Acceptor {
                replica: "dead",
                now: 0.0,
            };
            s.store
                .accept_tile(l.task, l.epoch, &report(), by)
                .await
                .unwrap();
        }
        (s, id)
    }

    fn report() -> TileReport {
        TileReport {
            wall_seconds: 0.0,
            cpu_seconds: 0.0,
            error: dusk_renderer::ErrorSums::default(),
            log: None,
        }
    }

    /// The same coordinator with the job's two tiles queued.
    async fn queued(name: &str) -> (AppState, i64) {
        let dir = std::env::temp_dir().join(format!("dusk-accept-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let store: Arc<dyn Store> = Arc::new(SqliteStore::in_memory().unwrap());
        let objects = Objects::Local(LocalObjects::open(&dir).unwrap());
        let tokens = Tokens::new("c".into(), "w".into());
        let s = AppState::new(store, objects, dir, tokens, Settings::default(), "r".into());
        let job = NewJob {
            name: "j".into(),
            priority: 0,
            frames: vec![(0, 12.0)],
            width: 32,
            height: 16,
            split: TileSplit::Tiles(16),
            max_attempts: 3,
            scene: "{}".into(),
            client_token: None,
            created: 0.0,
            requires: Vec::new(),
            notify: None,
            submitted_by: None,
            overrides: None,
        };
        let (id, _) = s.store.create_job(&job).await.unwrap();
        (s, id)
    }

    #[tokio::test]
    async fn the_lease_is_checked_before_a_byte_of_the_tile_is_decoded() {
        let (s, _) = queued("lease-first").await;
        let l = s
            .store
            .lease(WORKER, 0.0, 60.0)
            .await
            .unwrap()
            .task()
            .unwrap();
        let junk = Bytes::from_static(b"\x89PNG\r\n\x1a\n and then nothing a decoder could read");
        let stale = accept_tile(&s, l.task, l.epoch + 1, &report(), junk.clone()).await;
        assert_eq!(stale.unwrap_err().code(), "stale_lease");
        let live = accept_tile(&s, l.task, l.epoch, &report(), junk.clone()).await;
        assert_eq!(live.unwrap_err().code(), "bad_tile");
        let png = dusk_renderer::film::encode_png(16, 16, &[7; 16 * 16 * 3]).unwrap();
        let accepted = accept_tile(&s, l.task, l.epoch, &report(), png.into()).await;
        assert!(matches!(
            accepted,
            Ok(TileOutcome::Accepted { finish: None })
        ));
        let again = accept_tile(&s, l.task, l.epoch, &report(), junk).await;
        assert!(matches!(again, Ok(TileOutcome::AlreadyAccepted)));
    }

    #[tokio::test]
    async fn a_frame_left_unwritten_is_finished_and_its_tiles_deleted() {
        let (s, job) = farm("unwritten").await;
        assert_eq!(finish_pending(&s, false).await.unwrap(), 1);
        let png = s
            .objects
            .get(&keys::frame(job, 0, 0, Format::Png))
            .await
            .unwrap()
            .unwrap();
        let expected = dusk_renderer::film::encode_png(32, 16, &[7; 32 * 16 * 3]).unwrap();
        assert!(png[..] == expected[..]);
        assert!(
            s.objects
                .list(&keys::frame_tiles(job, 0, 0))
                .await
                .unwrap()
                .is_empty()
        );
        assert!(s.store.frame(job, 0).await.unwrap().unwrap().written);
    }

    #[tokio::test]
    async fn a_finish_stopped_after_storing_the_frame_goes_on_without_its_tiles() {
        let (s, job) = farm("stored").await;
        // The run before stored the frame and deleted the tiles, then died.
        let frame = Bytes::from_static(b"the frame as stored");
        s.objects
            .put(&keys::frame(job, 0, 0, Format::Png), frame.clone())
            .await
            .unwrap();
        s.objects
            .delete_prefix(&keys::frame_tiles(job, 0, 0))
            .await
            .unwrap();
        assert_eq!(finish_pending(&s, false).await.unwrap(), 1);
        assert_eq!(
            s.objects
                .get(&keys::frame(job, 0, 0, Format::Png))
                .await
                .unwrap(),
            Some(frame)
        );
        assert!(s.store.frame(job, 0).await.unwrap().unwrap().written);
        assert_eq!(s.store.job(job).await.unwrap().state, "done");
    }

    #[tokio::test]
    async fn lost_tiles_of_an_unstored_frame_are_an_error_not_a_black_frame() {
        let (s, job) = farm("lost").await;
        s.objects
            .delete_prefix(&keys::frame_tiles(job, 0, 0))
            .await
            .unwrap();
        let e = finish_pending(&s, false).await.unwrap_err();
        assert!(e.to_string().contains("missing from the objects"), "{e}");
        assert!(!s.store.frame(job, 0).await.unwrap().unwrap().written);
    }

    #[tokio::test]
    async fn thumbnails_come_from_the_tiles_then_from_the_written_frame() {
        use crate::thumbnail::thumbnail;
        let (s, job) = farm("thumbnails").await;
        let record = s.store.job(job).await.unwrap();
        let in_progress = s.store.frame(job, 0).await.unwrap().unwrap();
        let png = thumbnail(&s, &record, &in_progress, 16).await.unwrap();
        let image = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(image.dimensions(), (16, 8));
        assert!(image.pixels().all(|p| p.0 == [7, 7, 7]));
        let partial = keys::thumbnail(job, 0, 0, 16, Some(2));
        assert_eq!(s.objects.get(&partial).await.unwrap(), Some(png.clone()));

        finish_pending(&s, false).await.unwrap();
        assert!(s.objects.get(&partial).await.unwrap().is_none(), "deleted");
        let written = s.store.frame(job, 0).await.unwrap().unwrap();
        assert_eq!(thumbnail(&s, &record, &written, 16).await.unwrap(), png);
        let full = keys::thumbnail(job, 0, 0, 16, None);
        assert!(s.objects.get(&full).await.unwrap().is_some());
    }

    #[tokio::test]
    async fn a_thumbnail_missing_tiles_is_grey_there_and_not_kept() {
        let (s, job) = farm("grey").await;
        s.objects
            .delete_prefix(&keys::frame_tiles(job, 0, 0))
            .await
            .unwrap();
        let record = s.store.job(job).await.unwrap();
        let frame = s.store.frame(job, 0).await.unwrap().unwrap();
        let png = crate::thumbnail::thumbnail(&s, &record, &frame, 32)
            .await
            .unwrap();
        let image = image::load_from_memory(&png).unwrap().to_rgb8();
        assert!(image.pixels().all(|p| p.0 == [128, 128, 128]));
        let key = keys::thumbnail(job, 0, 0, 32, Some(2));
        assert!(s.objects.get(&key).await.unwrap().is_none());
    }
}
