//! What the dashboard reads of the store, the same for every store: the
//! job list's filters, a job's timeline (its frames in dispatch order,
//! when each was first leased and stored), and the farm overview (jobs,
//! tasks and workers by state, tiles a minute, frames just finished).
//!
//! Every read here is a fixed number of statements over index ranges:
//! the job list's state filter walks `jobs_by_state`, the tile counts
//! `acceptances_by_time` over the last hour, the recent frames
//! `frames_by_written_at` (schema 8).

use super::{FrameRecord, WorkerState};

/// The states a job can be in.
pub const JOB_STATES: [&str; 6] = ["queued", "running", "paused", "done", "failed", "cancelled"];

/// How many of the most recently finished frames the farm overview shows.
pub const RECENT_FRAMES: usize = 12;

/// The minutes the farm overview's tile counts cover, the current one
/// last.
pub const TILE_MINUTES: usize = 60;

/// Which jobs a job list shows.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct JobFilter {
    /// Only jobs in this state (one of [`JOB_STATES`]).
    pub state: Option<String>,
    /// Only jobs whose name contains this, ASCII letters compared without
    /// case (other characters exactly, the same on every store).
    pub name: Option<String>,
}

impl JobFilter {
    /// The name filter as the stores compare it: ASCII letters lowered
    /// (each store lowers the names' ASCII letters alike).
    pub fn folded_name(&self) -> Option<String> {
        self.name
            .as_deref()
            .filter(|n| !n.is_empty())
            .map(str::to_ascii_lowercase)
    }
}

/// One frame of a job's timeline.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTimes {
    pub record: FrameRecord,
    /// Its position, from 0, in the preview-first order its job's frames
    /// were queued in (the order of their tasks' ranks).
    pub dispatch: usize,
    /// The first lease of any of its tasks, ever.
    pub first_leased: Option<f64>,
    /// When the image of its current generation was stored.
    pub finished: Option<f64>,
}

impl FrameTimes {
    /// Sets each frame's `dispatch` from the lowest rank of its tasks
    /// (`ranks`, in the frames' order; a frame without tasks goes last).
    pub fn number_dispatch(frames: &mut [Self], ranks: &[Option<i64>]) {
        let mut order: Vec<usize> = (0..frames.len()).collect();
        order.sort_by_key(|&i| (ranks[i].is_none(), ranks[i], frames[i].record.frame));
        for (position, i) in order.into_iter().enumerate() {
            frames[i].dispatch = position;
        }
    }
}

/// Workers by state, as [`super::WorkerRecord::state`] finds them; `drained`
/// are the offline ones that left on a drain answer and have not asked
/// for work since.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WorkerCounts {
    pub idle: i64,
    pub rendering: i64,
    pub draining: i64,
    pub drained: i64,
    pub offline: i64,
    pub quarantined: i64,
}

impl WorkerCounts {
    /// Counts a worker of `state` (`drained`: it left on a drain answer).
    pub fn add(&mut self, state: WorkerState, drained: bool) {
        match state {
            WorkerState::Idle => self.idle += 1,
            WorkerState::Rendering => self.rendering += 1,
            WorkerState::Draining => self.draining += 1,
            WorkerState::Offline if drained => self.drained += 1,
            WorkerState::Offline => self.offline += 1,
            WorkerState::Quarantined => self.quarantined += 1,
        }
    }
}

/// A worker's row as the farm overview reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorkerPulse {
    pub last_seen: f64,
    pub drain_requested: Option<f64>,
    pub drained: Option<f64>,
    /// The expiry of the latest live lease it holds.
    pub lease_expires: Option<f64>,
    /// Whether a check convicted it ([`super::check`]).
    pub quarantined: bool,
}

impl WorkerPulse {
    /// Its state at `now`, by the rule of [`super::WorkerRecord::state`],
    /// and whether it left on a drain answer.
    pub fn state(&self, now: f64, lease_seconds: f64) -> (WorkerState, bool) {
        if self.quarantined {
            return (WorkerState::Quarantined, false);
        }
        let state = WorkerState::of(
            self.last_seen,
            (self.drain_requested, self.drained),
            self.lease_expires,
            (now, lease_seconds),
        );
        let left =
            self.lease_expires.is_none() && self.drained.is_some_and(|d| d >= self.last_seen);
        (state, left)
    }
}

/// A frame whose image was stored lately.
#[derive(Debug, Clone, PartialEq)]
pub struct RecentFrame {
    pub job: i64,
    pub name: String,
    pub frame: u32,
    pub finished: f64,
    /// The generation whose image was stored.
    pub generation: i64,
}

/// The farm at a glance.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FarmOverview {
    /// Jobs by state, every state of [`JOB_STATES`] present.
    pub jobs: Vec<(String, i64)>,
    /// Tasks queued (in any job), queued in runnable jobs, and leased.
    pub queued: i64,
    pub runnable: i64,
    pub leased: i64,
    pub workers: WorkerCounts,
    /// Tiles accepted in each of the last [`TILE_MINUTES`] minutes: the
    /// minute's start (Unix seconds) and the count, oldest first.
    pub tiles_per_minute: Vec<(i64, i64)>,
    /// The last [`RECENT_FRAMES`] frames stored, newest first.
    pub recent_frames: Vec<RecentFrame>,
}

/// The first of the [`TILE_MINUTES`] minutes that end with the one `now`
/// falls in (Unix seconds).
pub fn first_minute(now: f64) -> i64 {
    (now / 60.0).floor() as i64 * 60 - (TILE_MINUTES as i64 - 1) * 60
}

/// The tile counts of the minutes from `first`, zeros included, from the
/// `(minute start, count)` rows a store read.
pub fn tiles_per_minute(first: i64, rows: &[(i64, i64)]) -> Vec<(i64, i64)> {
    (0..TILE_MINUTES as i64)
        .map(|i| {
            let minute = first + i * 60;
            let n = rows
                .iter()
                .filter(|(m, _)| *m == minute)
                .map(|(_, n)| n)
                .sum();
            (minute, n)
        })
        .collect()
}

/// Jobs by state, every state present, from a store's grouped counts.
pub fn job_counts(rows: Vec<(String, i64)>) -> Vec<(String, i64)> {
    let mut out: Vec<(String, i64)> = JOB_STATES.iter().map(|s| (s.to_string(), 0)).collect();
    for (state, n) in rows {
        match out.iter_mut().find(|(s, _)| *s == state) {
            Some(entry) => entry.1 += n,
            None => out.push((state, n)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_last_hour_is_sixty_minutes_with_zeros_and_the_current_one_last() {
        let now = 3600.0 * 10.0 + 75.0;
        let first = first_minute(now);
        let rows = [(first, 2), (first + 59 * 60, 5)];
        let minutes = tiles_per_minute(first, &rows);
        assert_eq!(minutes.len(), 60);
        assert_eq!(minutes[0], (first, 2));
        assert_eq!(minutes[59], (36060, 5));
        assert!(minutes[1..59].iter().all(|(_, n)| *n == 0));
    }

    #[test]
    fn frames_are_numbered_in_the_order_of_their_first_task() {
        let frame = |n| FrameTimes {
            record: FrameRecord {
                frame: n,
                time: 0.0,
                tiles_total: 1,
                tiles_done: 0,
                written: false,
                generation: 0,
                written_generation: None,
                failed: false,
                wall_seconds: 0.0,
                cpu_seconds: 0.0,
                error: dusk_renderer::ErrorSums::default(),
            },
            dispatch: 0,
            first_leased: None,
            finished: None,
        };
        let mut frames: Vec<FrameTimes> = (0..4).map(frame).collect();
        FrameTimes::number_dispatch(&mut frames, &[Some(0), Some(6), Some(3), None]);
        let dispatch: Vec<usize> = frames.iter().map(|f| f.dispatch).collect();
        assert_eq!(dispatch, [0, 2, 1, 3]);
    }
}
