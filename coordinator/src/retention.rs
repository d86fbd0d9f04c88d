//! Retention: finished jobs removed after a period (`--retain-days`).
//!
//! A farm that renders every day fills its disk or bucket with frames
//! nobody fetches any more. With `--retain-days D`, every replica's sweep
//! removes jobs that ended (done, failed or cancelled) more than D days
//! ago, with their frames, tiles and records, as `dusk delete` does by
//! hand (`dusk delete --older-than DAYS`). Replicas may sweep at once: a
//! job another replica removed first is skipped. Jobs still queued,
//! running or paused are never touched.

use crate::error::ApiError;
use crate::events;
use crate::objects::keys;
use crate::state::AppState;

/// Jobs one sweep removes at most (the next sweep takes the rest).
const PER_SWEEP: usize = 16;

/// Deletes job `id`: its record, frames, tasks and objects.
pub async fn delete_job(state: &AppState, id: i64) -> Result<(), ApiError> {
    state.store.delete(id).await?;
    state.assembler.forget(id);
    state.plans.forget(id);
    state.objects.delete_prefix(&keys::job(id)).await?;
    state.events.publish(events::job(id, "deleted", None));
    Ok(())
}

/// Removes up to [`PER_SWEEP`] jobs that ended over `days` days before
/// `now`; how many it removed.
pub async fn sweep(state: &AppState, days: f64, now: f64) -> Result<usize, ApiError> {
    let before = now - days * 86_400.0;
    let mut removed = 0;
    for id in state.store.jobs_ended_before(before, PER_SWEEP).await? {
        match delete_job(state, id).await {
            Ok(()) => {
                removed += 1;
                tracing::info!(job = id, days, "job removed: ended over --retain-days ago");
            }
            // Another replica removed it first.
            Err(ApiError::NotFound(_)) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(removed)
}
