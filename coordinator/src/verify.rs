//! Verification of workers by re-rendering: the coordinator's half.
//!
//! The store keeps the checks and decides on them
//! ([`crate::store::check`]); this module samples accepted tiles and takes
//! a check's render from its worker. A check's render is decoded, hashed
//! and compared, never stored or placed in a frame: only accepted tiles
//! make frames.

use bytes::Bytes;

use crate::accept::cpu;
use crate::error::ApiError;
use crate::events;
use crate::pixels::{Pixels, decode};
use crate::state::{Shared, now};
use crate::store::check::{CheckEnd, NewCheck, Verdict};
use crate::store::{StoreError, TaskPlace};

/// Whether to check a tile, with probability `fraction`, from the
/// system's random numbers (so no worker can foresee which).
pub fn sampled(fraction: f64) -> bool {
    if fraction <= 0.0 {
        return false;
    }
    let mut bytes = [0u8; 8];
    if getrandom::fill(&mut bytes).is_err() {
        return false;
    }
    // 53 random bits as a double in [0, 1).
    let draw = (u64::from_le_bytes(bytes) >> 11) as f64 / (1u64 << 53) as f64;
    draw < fraction
}

/// After task `place.task`'s tile from `worker` was accepted: a check of
/// it, with probability `--verify-fraction`. A check not queued (the
/// store failed, or the queue of checks is full) is a sample missed,
/// never a failed upload.
pub async fn sample(s: &Shared, place: &TaskPlace, worker: &str, pixels: &Pixels) {
    if !sampled(s.settings.verify_fraction) {
        return;
    }
    let check = NewCheck {
        job: place.job,
        task: place.task,
        frame: place.frame,
        rect: place.rect,
        origin: worker.to_owned(),
        expected: pixels.digest(),
        now: now(),
    };
    match s.store.add_check(&check).await {
        Ok(true) => {
            s.metrics.check_sampled();
            tracing::debug!(task = place.task, "tile sampled for a check");
        }
        Ok(false) => tracing::debug!(task = place.task, "checks queue full: tile not sampled"),
        Err(e) => tracing::warn!(task = place.task, "queuing a check: {e}"),
    }
}

/// Check `check`'s render, uploaded under lease `epoch`: decoded in its
/// job's format, hashed, and judged by the store.
pub async fn take_render(s: &Shared, check: i64, epoch: i64, bytes: Bytes) -> Result<(), ApiError> {
    let lease = s
        .store
        .check_lease(check, epoch)
        .await?
        .ok_or_else(|| ApiError::NotFound(format!("no task {check}")))?;
    if !lease.live {
        return Err(StoreError::Stale { task: check, epoch }.into());
    }
    let format = s.formats.get(&*s.store, lease.job).await?;
    let [_, _, w, h] = lease.rect;
    let digest = cpu(move || decode(format, &bytes, w, h).map(|p| p.digest())).await?;
    let verdict = s
        .store
        .end_check(check, epoch, &CheckEnd::Rendered(digest), now())
        .await?;
    if let Some(verdict) = &verdict {
        s.metrics.check_ended(verdict);
    }
    match verdict {
        Some(Verdict::Mismatch) => tracing::warn!(
            job = lease.job,
            frame = lease.frame,
            worker = %lease.worker,
            "a check's render differs from the accepted tile: a third render decides"
        ),
        Some(Verdict::Convicted { worker, requeued }) => {
            s.events.publish(events::worker(&worker, "quarantined"));
            publish_requeued(s, &requeued).await;
        }
        Some(Verdict::Undecided) => tracing::error!(
            job = lease.job,
            frame = lease.frame,
            "three renders of one tile all differ: no worker quarantined (is the renderer \
             deterministic on this build?)"
        ),
        Some(Verdict::Match | Verdict::Dropped) | None => {}
    }
    Ok(())
}

/// The events a requeue publishes (`POST /v1/jobs/{id}/requeue`), for
/// the jobs a quarantine requeued frames of: open pages reload the job
/// and its tiles.
async fn publish_requeued(s: &Shared, jobs: &[i64]) {
    for &job in jobs {
        let state = s.store.job(job).await.ok().map(|r| r.state);
        s.events
            .publish(events::job(job, "requeued", state.as_deref()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sample_follows_the_fraction() {
        assert!(!(0..1000).any(|_| sampled(0.0)));
        assert!((0..1000).all(|_| sampled(1.0)));
        // 10,000 draws at 0.2: the count is within 6 standard deviations
        // (sd = 40) of 2,000, so this fails by chance about once in 10^9.
        let n = (0..10_000).filter(|_| sampled(0.2)).count();
        assert!((1760..=2240).contains(&n), "{n}");
    }
}
