//! Notifications when a job ends (`"notify"` at submission, or the farm's
//! `--notify-default`): the coordinator POSTs a signed JSON event to the
//! job's URL when the job is done, failed or cancelled.
//!
//! Why it is built this way:
//! - The end is queued as a delivery in the store, in the transaction
//!   that ends the job ([`crate::store::delivery`]), so no end is lost
//!   when a replica dies, and every replica sees the queue.
//! - Each replica runs [`run`], which claims due deliveries with a claim
//!   that lapses, sends them concurrently and records the result: a
//!   receiver that is down or slow holds up only its own delivery, for at
//!   most one request timeout, and is tried again with [`backoff`].
//! - Destinations are limited ([`allow`]) at submission and again at
//!   delivery, where the resolved address is checked, so a submitter
//!   cannot make the coordinator call into a private network.
//! - Events are signed ([`sign`]) with a secret kept in the store, made by
//!   the first replica to need it, so every replica signs alike.

pub mod allow;
pub mod backoff;
pub mod event;
pub mod send;
pub mod sign;

use std::sync::Arc;
use std::time::Duration;

use crate::state::{AppState, now};
use crate::store::{AttemptResult, Delivery, Next, Store};
use allow::{AllowError, Allowlist};
use backoff::Backoff;
use send::Sender;

/// Deliveries one replica claims per round.
const BATCH: usize = 32;

/// How notifications are sent (coordinator flags `--notify-*`).
#[derive(Debug, Clone)]
pub struct NotifySettings {
    /// Where jobs that name no URL send their end.
    pub default_url: Option<String>,
    /// Hosts besides loopback that URLs may name.
    pub allow: Arc<Allowlist>,
    pub backoff: Backoff,
    /// The most one attempt may take, connecting and answering.
    pub timeout: Duration,
}

impl Default for NotifySettings {
    fn default() -> Self {
        Self {
            default_url: None,
            allow: Arc::default(),
            backoff: Backoff::default(),
            timeout: Duration::from_secs(10),
        }
    }
}

impl NotifySettings {
    /// The URL a job's end goes to: the one it asked for (`""` for none,
    /// even with a farm default), else the farm's default, checked
    /// against the allowlist.
    pub fn destination(&self, asked: Option<&str>) -> Result<Option<String>, AllowError> {
        let url = match asked {
            Some("") => return Ok(None),
            Some(url) => url,
            None => match &self.default_url {
                Some(url) => url,
                None => return Ok(None),
            },
        };
        Ok(Some(self.allow.check_url(url.trim())?.to_string()))
    }

    /// How long a replica holds a delivery it claimed before another may
    /// take it over: well beyond one attempt.
    fn claim_seconds(&self) -> f64 {
        self.timeout.as_secs_f64() * 3.0 + 10.0
    }

    /// How often a replica looks for due deliveries: each second, or as
    /// often as the retry base delay when it is shorter (tests).
    fn poll(&self) -> Duration {
        self.backoff
            .base
            .clamp(Duration::from_millis(100), Duration::from_secs(1))
    }
}

/// The farm's webhook secret, made and stored if there is none yet.
pub async fn secret(store: &dyn Store) -> Result<String, String> {
    let candidate = sign::new_secret().map_err(|e| format!("no randomness: {e}"))?;
    store
        .webhook_secret(&candidate)
        .await
        .map_err(|e| e.to_string())
}

/// This replica's delivery loop; runs until the process ends.
pub async fn run(state: AppState) {
    let settings = &state.settings.notify;
    let sender = match Sender::new(settings.allow.clone(), settings.timeout) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("notifications are off: cannot make the HTTP client: {e}");
            return;
        }
    };
    let mut secret_cache: Option<Arc<str>> = None;
    let mut tick = tokio::time::interval(settings.poll());
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tick.tick().await;
        if let Err(e) = round(&state, &sender, &mut secret_cache).await {
            tracing::warn!("notifications: {e} (tried again shortly)");
        }
    }
}

/// Claims the due deliveries and makes one attempt of each, at once.
async fn round(
    state: &AppState,
    sender: &Sender,
    secret_cache: &mut Option<Arc<str>>,
) -> Result<(), String> {
    let settings = &state.settings.notify;
    let batch = state
        .store
        .claim_deliveries(&state.replica, now(), settings.claim_seconds(), BATCH)
        .await
        .map_err(|e| e.to_string())?;
    if batch.is_empty() {
        return Ok(());
    }
    let secret = match secret_cache {
        Some(s) => s.clone(),
        None => secret_cache
            .insert(Arc::from(secret(state.store.as_ref()).await?))
            .clone(),
    };
    let mut attempts = tokio::task::JoinSet::new();
    for delivery in batch {
        let (state, sender, secret) = (state.clone(), sender.clone(), secret.clone());
        attempts.spawn(async move { attempt(&state, &sender, &delivery, &secret).await });
    }
    while let Some(done) = attempts.join_next().await {
        if let Ok(Err(e)) = done {
            tracing::warn!("notifications: recording an attempt: {e}");
        }
    }
    Ok(())
}

/// One attempt of `delivery`, recorded.
async fn attempt(
    state: &AppState,
    sender: &Sender,
    delivery: &Delivery,
    secret: &str,
) -> Result<(), crate::store::StoreError> {
    let body = event::body(delivery).to_string().into_bytes();
    let sent = sender.send(&delivery.url, body, secret, now() as i64).await;
    let at = now();
    let next = match &sent.error {
        None => Next::Delivered,
        // The URL is no longer allowed (the flags changed): no retry helps.
        Some(_) if sent.permanent => Next::GiveUp,
        Some(_) => state
            .settings
            .notify
            .backoff
            .after_failure(delivery.attempts, at),
    };
    let result = match next {
        Next::Delivered => "delivered",
        Next::RetryAt(_) => "retry",
        Next::GiveUp => "failed",
    };
    state.metrics.notification(result);
    let (id, job, url) = (delivery.id, delivery.end.job, &delivery.url);
    match &sent.error {
        None => tracing::info!(delivery = id, job, %url, "job end notified"),
        Some(e) => tracing::warn!(
            delivery = id,
            job,
            %url,
            attempt = delivery.attempts,
            result,
            "notifying the job's end: {e}"
        ),
    }
    let record = AttemptResult {
        status: sent.status.map(i64::from),
        error: sent.error,
        now: at,
        next,
    };
    state
        .store
        .record_attempt(id, &state.replica, &record)
        .await?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_job_gets_its_own_url_else_the_default_and_empty_opts_out() {
        let mut s = NotifySettings::default();
        assert_eq!(s.destination(None).unwrap(), None);
        s.default_url = Some("http://127.0.0.1:9/farm".into());
        assert_eq!(
            s.destination(None).unwrap().as_deref(),
            Some("http://127.0.0.1:9/farm")
        );
        assert_eq!(
            s.destination(Some("http://localhost:1/mine"))
                .unwrap()
                .as_deref(),
            Some("http://localhost:1/mine")
        );
        assert_eq!(s.destination(Some("")).unwrap(), None);
        assert!(s.destination(Some("https://example.com/")).is_err());
    }
}
