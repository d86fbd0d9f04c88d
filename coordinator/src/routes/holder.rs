//! Whether a worker request comes from the holder of the lease it names.
//!
//! Epochs fence: an exact epoch match is what lets a heartbeat, upload,
//! failure or release act, and the store checks it in the same statement
//! that acts. But epochs are small counters, so anyone with the worker
//! token could guess one and act under another worker's lease. Each lease
//! therefore carries a random secret (`lease_secret` in the lease answer),
//! and a request under the lease's epoch must carry it too. A request
//! without one is a worker of the protocol before secrets, accepted as
//! before unless the coordinator runs with `--require-lease-secrets` (the
//! documented upgrade's last step). A failure must also name the worker
//! the lease went to, so no one can bar another worker from a job. A
//! check's lease ([`crate::store::check`]) is held the same way.

use crate::error::ApiError;
use crate::state::AppState;
use crate::store::LeaseHolder;
use crate::store::check::is_check;

/// What a request says about the lease it acts under.
#[derive(Debug, Clone, Copy)]
pub struct Claim<'a> {
    pub task: i64,
    pub epoch: i64,
    pub secret: Option<&'a str>,
    /// The worker a failure names.
    pub worker: Option<&'a str>,
    /// The worker whose own credential the request carries (`None`: the
    /// shared worker token).
    pub identity: Option<&'a str>,
}

/// Refuses a request that names lease (`task`, `epoch`) with the wrong
/// secret (or none, where secrets are required) or a failure naming a
/// worker the lease did not go to: `403 not_lease_holder`. A task that
/// does not exist is `404`; an epoch that is not the task's last lease is
/// left to the store's fencing (`409 stale_lease`).
pub async fn check(state: &AppState, claim: Claim<'_>) -> Result<(), ApiError> {
    let holder = if is_check(claim.task) {
        state
            .store
            .check_lease(claim.task, claim.epoch)
            .await?
            .map(|c| LeaseHolder {
                epoch: c.epoch,
                worker: c.worker,
                secret: c.secret,
            })
    } else {
        state.store.lease_holder(claim.task).await?
    };
    let holder = holder.ok_or_else(|| ApiError::NotFound(format!("no task {}", claim.task)))?;
    verdict(&holder, claim, state.settings.require_lease_secrets)
}

fn verdict(holder: &LeaseHolder, claim: Claim<'_>, required: bool) -> Result<(), ApiError> {
    if holder.epoch != claim.epoch {
        return Ok(());
    }
    let refused = |why: &str| {
        ApiError::NotLeaseHolder(format!("task {} lease {}: {why}", claim.task, claim.epoch))
    };
    match (holder.secret.as_deref(), claim.secret) {
        (Some(expected), Some(given)) if !same(expected, given) => {
            return Err(refused("the lease_secret is not this lease's"));
        }
        (Some(_), None) if required => {
            return Err(refused(
                "no lease_secret, and this coordinator requires one (--require-lease-secrets)",
            ));
        }
        _ => {}
    }
    for (who, worker) in [("", claim.worker), ("this credential's ", claim.identity)] {
        if let Some(worker) = worker
            && !holder.worker.is_empty()
            && worker != holder.worker
        {
            return Err(refused(&format!(
                "the lease went to worker {:?}, not {who}{worker:?}",
                holder.worker
            )));
        }
    }
    Ok(())
}

/// Compares two secrets in time independent of where they differ.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn holder(secret: Option<&str>) -> LeaseHolder {
        LeaseHolder {
            epoch: 3,
            worker: "render-1".into(),
            secret: secret.map(str::to_owned),
        }
    }

    fn claim<'a>(epoch: i64, secret: Option<&'a str>, worker: Option<&'a str>) -> Claim<'a> {
        Claim {
            task: 7,
            epoch,
            secret,
            worker,
            identity: None,
        }
    }

    #[test]
    fn a_workers_own_credential_acts_only_under_its_own_leases() {
        let h = holder(Some("ab12"));
        let mine = Claim {
            identity: Some("render-1"),
            ..claim(3, Some("ab12"), None)
        };
        assert!(verdict(&h, mine, true).is_ok());
        let theirs = Claim {
            identity: Some("render-2"),
            ..claim(3, Some("ab12"), None)
        };
        let e = verdict(&h, theirs, true).unwrap_err();
        assert!(
            e.to_string().contains("this credential's \"render-2\""),
            "{e}"
        );
    }

    #[test]
    fn the_holders_secret_passes_and_any_other_is_refused() {
        let h = holder(Some("ab12"));
        assert!(verdict(&h, claim(3, Some("ab12"), None), true).is_ok());
        for wrong in ["ab13", "ab1", "", "ab12ab12"] {
            let e = verdict(&h, claim(3, Some(wrong), None), false).unwrap_err();
            assert!(matches!(e, ApiError::NotLeaseHolder(_)), "{wrong}: {e}");
        }
    }

    #[test]
    fn a_request_without_a_secret_passes_only_where_none_is_required() {
        let h = holder(Some("ab12"));
        assert!(verdict(&h, claim(3, None, None), false).is_ok());
        assert!(verdict(&h, claim(3, None, None), true).is_err());
        // A lease made before secrets is checked by epoch alone.
        assert!(verdict(&holder(None), claim(3, None, None), true).is_ok());
    }

    #[test]
    fn a_failure_must_name_the_leases_worker() {
        let h = holder(Some("ab12"));
        assert!(verdict(&h, claim(3, Some("ab12"), Some("render-1")), true).is_ok());
        let e = verdict(&h, claim(3, None, Some("victim")), false).unwrap_err();
        assert!(e.to_string().contains("\"render-1\""), "{e}");
    }

    #[test]
    fn another_epoch_is_left_to_the_stores_fencing() {
        let h = holder(Some("ab12"));
        assert!(verdict(&h, claim(2, Some("zz"), Some("victim")), true).is_ok());
    }
}
