//! The JSON a client sees of a job (API.md, `GET /v1/jobs/{id}`).

use serde_json::{Value, json};

use crate::formats;
use crate::store::check::Verification;
use crate::store::{Delivery, FrameRecord, JobRecord, TileSplit, WorkerBuilds};

/// What the coordinator knows of a job beyond its record: its recent rate
/// and the workers that could take its tasks.
#[derive(Debug, Clone)]
pub struct Live {
    pub tiles_per_second: f64,
    pub workers: WorkerBuilds,
}

/// Why a job with work left is not moving, if the workers say so.
fn warning(record: &JobRecord, workers: &WorkerBuilds, remaining: i64) -> Option<String> {
    let runnable = record.state == "queued" || record.state == "running";
    if !runnable || remaining == 0 || workers.compatible > 0 {
        return None;
    }
    if workers.untagged > 0 {
        let requires = formats::user_tags(&record.requires);
        let missing = formats::user_tags(&workers.missing);
        if missing.is_empty() {
            // Only the format's reserved tag is lacking.
            return Some(format!(
                "no worker that has asked for work in the last minute can write {} tiles: \
                 {} worker(s) are of a dusk-worker older than output formats; upgrade them",
                formats::of_requires(&record.requires),
                workers.untagged
            ));
        }
        return Some(format!(
            "no worker that has asked for work in the last minute has every tag this job \
             requires ({}): {} worker(s) lack {}; start workers with --tags {}",
            requires.join(", "),
            workers.untagged,
            missing.join(", "),
            requires.join(",")
        ));
    }
    Some(match (&record.build, workers.other) {
        (Some(build), n) if n > 0 => format!(
            "no worker of this job's renderer build ({build}) has asked for work in the last \
             minute; {n} worker(s) of another build have, and a job runs on one build: \
             run workers of this build, or submit the job again"
        ),
        _ => "no worker has asked for work in the last minute".to_string(),
    })
}

/// A job, with its frames when given.
pub fn job(record: &JobRecord, frames: Option<&[FrameRecord]>, live: Live) -> Value {
    let tiles_per_second = live.tiles_per_second;
    let remaining = record.tasks.queued + record.tasks.leased;
    let eta =
        (tiles_per_second > 0.0 && remaining > 0).then(|| remaining as f64 / tiles_per_second);
    let split = match record.split {
        TileSplit::Frame => json!("frame"),
        TileSplit::Tiles(side) => json!({ "tile": side }),
    };
    let mut view = json!({
        "id": record.id,
        "name": record.name,
        "priority": record.priority,
        "state": record.state,
        "error": record.error,
        "notify": record.notify,
        "build": record.build,
        "created": record.created,
        "submitted_by": record.submitted_by,
        "started": record.started,
        "ended": record.ended,
        "duration_seconds": duration(record, crate::state::now()),
        "width": record.width,
        "height": record.height,
        "split": split,
        "frames_total": record.frames_total,
        "frames_done": record.frames_done,
        "tasks": {
            "queued": record.tasks.queued,
            "leased": record.tasks.leased,
            "done": record.tasks.done,
            "failed": record.tasks.failed,
            "cancelled": record.tasks.cancelled,
        },
        "tiles_per_second": tiles_per_second,
        "eta_seconds": eta,
        "workers": {
            "compatible": live.workers.compatible,
            "other_build": live.workers.other,
            "missing_tags": live.workers.untagged,
        },
        "requires": formats::user_tags(&record.requires),
        "format": formats::of_requires(&record.requires).name(),
        "warning": warning(record, &live.workers, remaining),
    });
    if let Some(frames) = frames {
        view["frames"] = self::frames(record, frames);
    }
    view
}

/// How much of a job was verified by re-rendering
/// ([`crate::store::check`]).
pub fn verification(v: &Verification) -> Value {
    json!({
        "sampled": v.sampled,
        "matched": v.matched,
        "mismatched": v.mismatched,
        "pending": v.pending,
        "dropped": v.dropped,
        "convicted": v.convicted,
        "undecided": v.undecided,
        "suspect_frames": v.suspect_frames,
    })
}

/// Frames of a job, as its view and `GET /v1/jobs/{id}/frames` show them.
pub fn frames(record: &JobRecord, frames: &[FrameRecord]) -> Value {
    frames
        .iter()
        .map(|f| frame(record.id, &record.state, f))
        .collect()
}

/// How long a job has run: from its first lease to its end, or to `now`
/// while it can still run; `None` before its first lease.
pub fn duration(record: &JobRecord, now: f64) -> Option<f64> {
    record
        .started
        .map(|started| (record.ended.unwrap_or(now) - started).max(0.0))
}

/// A frame's state: `done` (its image of this generation is stored),
/// `failed` (a tile failed for good), `cancelled` (its job was, before it
/// was done), `rendering` (tiles are in) or `pending`.
pub fn frame_state(job_state: &str, f: &FrameRecord) -> &'static str {
    if f.written {
        "done"
    } else if f.failed {
        "failed"
    } else if job_state == "cancelled" {
        "cancelled"
    } else if f.tiles_done > 0 {
        "rendering"
    } else {
        "pending"
    }
}

fn frame(job: i64, job_state: &str, f: &FrameRecord) -> Value {
    json!({
        "frame": f.frame,
        "time": f.time,
        "state": frame_state(job_state, f),
        "done": f.written,
        "generation": f.generation,
        "tiles_done": f.tiles_done,
        "tiles_total": f.tiles_total,
        "wall_seconds": f.wall_seconds,
        "cpu_seconds": f.cpu_seconds,
        "rmse": if f.tiles_done == f.tiles_total { f.error.rmse() } else { None },
        "url": format!("/v1/jobs/{job}/frames/{}", f.frame),
        // The generation shown: a requeued frame's new image gets a new
        // URL, so no browser shows the old one from its cache.
        "thumbnail_url": format!(
            "/v1/jobs/{job}/frames/{}/thumbnail?generation={}",
            f.frame,
            f.written_generation.unwrap_or(f.generation)
        ),
    })
}

/// One delivery of a job's end, as `GET /v1/jobs/{id}/notifications`
/// shows it.
pub fn delivery(d: &Delivery) -> Value {
    json!({
        "delivery": d.id,
        "url": d.url,
        "state": d.end.state,
        "outcome": d.outcome,
        "attempts": d.attempts,
        "next_attempt": d.next_attempt,
        "last_status": d.last_status,
        "last_error": d.last_error,
        "delivered_at": d.delivered_at,
        "finished_at": d.end.finished_at,
    })
}
