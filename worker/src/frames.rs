//! The frames a worker is rendering, each prepared once for all its tiles.
//!
//! A farm job is split into tiles (`--tile 128` makes 64 tasks of a
//! 1024×1024 frame), and a worker gets many tiles of a frame one after
//! another. Everything in a frame that depends on its time but not on the
//! pixel ([`PreparedScene::frame`]: an animated scene's instances placed
//! and their top-level BVH, the sky's tables for that sun) is the same for
//! all of them, so the worker keeps the last [`CACHED_FRAMES`] prepared
//! frames, keyed by job and the frame's exact time (its bits: two times
//! are the same frame only if they are the same number). A tile of a kept
//! frame is byte-identical to one of a frame prepared for it alone.
//!
//! Two are kept: the frame being rendered and the one before it, since
//! tiles of neighbouring frames (and of jobs of equal priority) arrive
//! interleaved. A kept frame costs its sky (the sky-view table, about
//! 0.5 MB; more once the sky has larger tables) and, for an animated
//! scene, its placed instances and their BVH (the meshes are the scene's,
//! shared); a job's frames are dropped with its prepared scene.
//!
//! [`PreparedScene::frame`]: dusk_renderer::PreparedScene::frame

use std::collections::VecDeque;
use std::sync::Arc;

use dusk_renderer::{PreparedFrame, RenderError};

use crate::render::Job;

/// How many prepared frames to keep.
pub const CACHED_FRAMES: usize = 2;

/// Which frame: the job, and the frame's time as exact bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Key {
    job: u64,
    time: u64,
}

/// A prepared frame for a tile, and what getting it cost.
#[derive(Debug, Clone)]
pub struct Held {
    pub frame: Arc<PreparedFrame>,
    /// Seconds spent preparing it for this tile, or `None` if it was kept
    /// from an earlier tile.
    pub built_seconds: Option<f64>,
}

/// The last few prepared frames, most recently used first.
#[derive(Debug)]
pub struct FrameCache {
    capacity: usize,
    entries: VecDeque<(Key, Arc<PreparedFrame>)>,
    /// Frames prepared so far (for the log and tests).
    builds: u64,
}

impl FrameCache {
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            entries: VecDeque::new(),
            builds: 0,
        }
    }

    /// Job `id`'s frame at `time`: kept, or prepared now on `pool` and
    /// kept, dropping the least recently used frame beyond the capacity.
    pub fn get(
        &mut self,
        id: u64,
        job: &Job,
        time: f64,
        pool: &rayon::ThreadPool,
    ) -> Result<Held, RenderError> {
        let key = Key {
            job: id,
            time: time.to_bits(),
        };
        if let Some(i) = self.entries.iter().position(|(k, _)| *k == key) {
            let entry = self.entries.remove(i).expect("the position is in range");
            let frame = Arc::clone(&entry.1);
            self.entries.push_front(entry);
            return Ok(Held {
                frame,
                built_seconds: None,
            });
        }
        // Drop the oldest first, so that at most `capacity` frames are
        // ever held at once.
        self.entries.truncate(self.capacity - 1);
        let frame = Arc::new(pool.install(|| job.prepared.frame(time))?);
        self.builds += 1;
        self.entries.push_front((key, Arc::clone(&frame)));
        Ok(Held {
            built_seconds: Some(frame.prepare_seconds()),
            frame,
        })
    }

    /// Drops job `id`'s frames (its scene is no longer kept).
    pub fn forget_job(&mut self, id: u64) {
        self.entries.retain(|(k, _)| k.job != id);
    }

    /// How many frames have been prepared.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// How many frames are kept.
    pub fn len(&self) -> usize {
        self.entries.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::{parse, prepare};
    use std::path::Path;

    fn job() -> Job {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/keyframes.json");
        let mut scene = parse(&std::fs::read_to_string(file).unwrap()).unwrap();
        scene.render.width = 16;
        scene.render.height = 16;
        scene.validate().unwrap();
        prepare(scene, Path::new(".")).unwrap()
    }

    fn pool() -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
    }

    #[test]
    fn tiles_of_one_frame_prepare_it_once() {
        let (job, pool) = (job(), pool());
        let mut cache = FrameCache::new(CACHED_FRAMES);
        let first = cache.get(1, &job, 17.0, &pool).unwrap();
        let second = cache.get(1, &job, 17.0, &pool).unwrap();
        assert_eq!(cache.builds(), 1);
        assert!(first.built_seconds.is_some() && second.built_seconds.is_none());
        assert!(Arc::ptr_eq(&first.frame, &second.frame));
        cache.get(1, &job, 17.05, &pool).unwrap();
        assert_eq!(cache.builds(), 2, "another time is another frame");
        cache.get(2, &job, 17.0, &pool).unwrap();
        assert_eq!(cache.builds(), 3, "another job is another frame");
    }

    #[test]
    fn times_are_compared_exactly() {
        let (job, pool) = (job(), pool());
        let mut cache = FrameCache::new(CACHED_FRAMES);
        cache.get(1, &job, 0.1 + 0.2, &pool).unwrap();
        cache.get(1, &job, 0.3, &pool).unwrap();
        assert_eq!(cache.builds(), 2);
    }

    #[test]
    fn the_cache_is_bounded_and_keeps_the_most_recent_frames() {
        let (job, pool) = (job(), pool());
        let mut cache = FrameCache::new(2);
        for time in [17.0, 17.1, 17.0, 17.2] {
            cache.get(1, &job, time, &pool).unwrap();
            assert!(cache.len() <= 2);
        }
        assert_eq!(cache.builds(), 3);
        // 17.1 was the least recently used; 17.0 and 17.2 are kept.
        cache.get(1, &job, 17.0, &pool).unwrap();
        cache.get(1, &job, 17.2, &pool).unwrap();
        assert_eq!(cache.builds(), 3);
        cache.get(1, &job, 17.1, &pool).unwrap();
        assert_eq!(cache.builds(), 4);
    }

    #[test]
    fn a_jobs_frames_are_dropped_with_it() {
        let (job, pool) = (job(), pool());
        let mut cache = FrameCache::new(2);
        cache.get(1, &job, 17.0, &pool).unwrap();
        cache.get(2, &job, 17.0, &pool).unwrap();
        cache.forget_job(1);
        assert_eq!(cache.len(), 1);
        cache.get(2, &job, 17.0, &pool).unwrap();
        assert_eq!(cache.builds(), 2);
    }

    #[test]
    fn a_bad_time_is_not_kept() {
        let (job, pool) = (job(), pool());
        let mut cache = FrameCache::new(2);
        assert!(cache.get(1, &job, f64::NAN, &pool).is_err());
        assert_eq!((cache.len(), cache.builds()), (0, 0));
    }
}
