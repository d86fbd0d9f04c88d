//! Notifications of a job's end as the store keeps them: one delivery per
//! end (done, failed or cancelled) of a job that names a URL, queued in
//! the transaction that ends the job, so no end is lost when a replica
//! dies; claimed by one replica at a time with a claim that lapses (like
//! a frame's assembly claim), so a replica that dies mid-send leaves the
//! delivery to another.

/// What ended: the job as it stood when it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct JobEnd {
    pub job: i64,
    pub name: String,
    /// `done`, `failed` or `cancelled`.
    pub state: String,
    pub error: Option<String>,
    pub frames_done: i64,
    pub frames_total: i64,
    pub finished_at: f64,
}

/// One delivery of a job's end to its URL, and how it stands.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivery {
    /// Unique in the farm: receivers drop a repeat with the same id.
    pub id: i64,
    pub url: String,
    pub end: JobEnd,
    /// `pending`, `delivered` or `failed` (every attempt used up).
    pub outcome: String,
    /// Attempts begun (counted when claimed, so a replica dying mid-send
    /// still uses one up).
    pub attempts: i64,
    /// When a pending delivery is due next.
    pub next_attempt: Option<f64>,
    /// The last answer's HTTP status, if there was an answer.
    pub last_status: Option<i64>,
    pub last_error: Option<String>,
    pub delivered_at: Option<f64>,
}

/// How an attempt went, to record.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptResult {
    /// The receiver's HTTP status, if it answered.
    pub status: Option<i64>,
    /// Why the attempt failed, if it did.
    pub error: Option<String>,
    pub now: f64,
    pub next: Next,
}

/// What follows an attempt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Next {
    /// The receiver took the event.
    Delivered,
    /// Try again at this time.
    RetryAt(f64),
    /// Every attempt is used up.
    GiveUp,
}

impl Next {
    /// The delivery's outcome column after this.
    pub fn outcome(self) -> &'static str {
        match self {
            Self::Delivered => "delivered",
            Self::RetryAt(_) => "pending",
            Self::GiveUp => "failed",
        }
    }

    /// The delivery's next attempt column after this.
    pub fn next_attempt(self) -> Option<f64> {
        match self {
            Self::RetryAt(at) => Some(at),
            _ => None,
        }
    }
}

/// The name of the webhook signing secret in the `settings` table.
pub const WEBHOOK_SECRET: &str = "webhook_secret";

/// The columns [`Delivery`] is read from, in order (both dialects).
pub(crate) const DELIVERY_COLUMNS: &str = "id, url, job_id, job_name, state, error, frames_done, \
    frames_total, finished_at, outcome, attempts, next_attempt, last_status, last_error, delivered_at";
