//! The JSON body of a job-end notification (coordinator/API.md,
//! "Notifications"): what a receiver needs to act on the end without
//! calling back, and the delivery id to drop a repeat with.

use serde_json::{Value, json};

use crate::store::Delivery;

/// The event for an attempt of `delivery` (its attempt count included,
/// so a receiver can tell a retry).
pub fn body(delivery: &Delivery) -> Value {
    let end = &delivery.end;
    json!({
        "event": "job.ended",
        "delivery": delivery.id,
        "attempt": delivery.attempts,
        "job": end.job,
        "name": end.name,
        "state": end.state,
        "frames_done": end.frames_done,
        "frames_total": end.frames_total,
        "error": end.error,
        "finished_at": end.finished_at,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::JobEnd;

    #[test]
    fn the_event_names_the_job_its_end_and_the_delivery() {
        let d = Delivery {
            id: 7,
            url: "http://127.0.0.1/".into(),
            end: JobEnd {
                job: 3,
                name: "city".into(),
                state: "failed".into(),
                error: Some("frame 0 failed 3 times: boom".into()),
                frames_done: 1,
                frames_total: 4,
                finished_at: 1_700_000_000.5,
            },
            outcome: "pending".into(),
            attempts: 2,
            next_attempt: Some(0.0),
            last_status: None,
            last_error: None,
            delivered_at: None,
        };
        let b = body(&d);
        assert_eq!(b["delivery"], 7);
        assert_eq!(b["attempt"], 2);
        assert_eq!(b["job"], 3);
        assert_eq!(b["state"], "failed");
        assert_eq!(b["frames_done"], 1);
        assert_eq!(b["frames_total"], 4);
        assert_eq!(b["error"], "frame 0 failed 3 times: boom");
        assert_eq!(b["name"], "city");
    }
}
