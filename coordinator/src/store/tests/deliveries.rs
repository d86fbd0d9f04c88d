//! Job-end deliveries and the webhook secret, on both stores.

use super::*;
use crate::state::now;

fn notifying(frames: u32) -> NewJob {
    NewJob {
        notify: Some("http://127.0.0.1:9/hook".into()),
        max_attempts: 1,
        ..job(frames, TileSplit::Frame)
    }
}

/// Renders and writes every frame of job `j`.
async fn finish(q: &dyn Store, j: i64) {
    while let Some(l) = lease(q, "w", 0.0, 10.0).await {
        complete(q, l.task, l.epoch).await.unwrap();
        q.mark_written(j, l.frame, 0).await.unwrap();
    }
}

on_both_stores!(
    a_job_end_is_queued_once_with_the_job_as_it_ended,
    a_delivery_is_claimed_by_one_replica_until_its_claim_lapses,
    replicas_claiming_at_once_take_different_deliveries,
    the_webhook_secret_is_made_once_for_every_replica,
);

async fn a_job_end_is_queued_once_with_the_job_as_it_ended(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let before = now();
    let done = create(q, &notifying(2)).await;
    let quiet = create(q, &job(1, TileSplit::Frame)).await;
    finish(q, done).await;
    finish(q, quiet).await;
    // Writing a frame again (a second assembly) ends nothing again.
    q.mark_written(done, 0, 0).await.unwrap();
    let d = q.deliveries(done).await.unwrap();
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].url, "http://127.0.0.1:9/hook");
    assert_eq!(d[0].outcome, "pending");
    assert_eq!(d[0].attempts, 0);
    let end = &d[0].end;
    assert_eq!(
        (end.job, end.state.as_str(), end.name.as_str()),
        (done, "done", "shot")
    );
    assert_eq!(
        (end.frames_done, end.frames_total, end.error.clone()),
        (2, 2, None)
    );
    assert!(end.finished_at >= before && end.finished_at <= now());
    assert!(
        q.deliveries(quiet).await.unwrap().is_empty(),
        "no URL, no delivery"
    );

    let cancelled = create(q, &notifying(3)).await;
    q.cancel(cancelled).await.unwrap();
    let d = q.deliveries(cancelled).await.unwrap();
    assert_eq!(d.len(), 1);
    assert_eq!(
        (d[0].end.state.as_str(), d[0].end.frames_done),
        ("cancelled", 0)
    );

    let failed = create(q, &notifying(1)).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    q.fail(l.task, l.epoch, "w", "boom").await.unwrap();
    let d = q.deliveries(failed).await.unwrap();
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].end.state, "failed");
    assert!(d[0].end.error.as_deref().unwrap().contains("boom"));
    // A retried job that fails again ends again: a second delivery.
    q.retry(failed).await.unwrap();
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    q.fail(l.task, l.epoch, "w", "boom").await.unwrap();
    let d = q.deliveries(failed).await.unwrap();
    assert_eq!(d.len(), 2);
    assert_ne!(d[0].id, d[1].id);
    // The delivery outlives its job.
    q.delete(failed).await.unwrap();
    assert_eq!(q.deliveries(failed).await.unwrap().len(), 2);
}

async fn a_delivery_is_claimed_by_one_replica_until_its_claim_lapses(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &notifying(1)).await;
    q.cancel(j).await.unwrap();
    let t = now() + 1.0;
    let claimed = q.claim_deliveries("r1", t, 30.0, 10).await.unwrap();
    assert_eq!(claimed.len(), 1);
    let id = claimed[0].id;
    assert_eq!(claimed[0].attempts, 1);
    assert!(
        q.claim_deliveries("r2", t, 30.0, 10)
            .await
            .unwrap()
            .is_empty()
    );
    let retry = |at: f64, next| AttemptResult {
        status: Some(503),
        error: Some("answered 503".into()),
        now: at,
        next,
    };
    assert!(
        !q.record_attempt(id, "r2", &retry(t, Next::GiveUp))
            .await
            .unwrap(),
        "not r2's"
    );
    assert!(
        q.record_attempt(id, "r1", &retry(t, Next::RetryAt(t + 5.0)))
            .await
            .unwrap()
    );
    let d = &q.deliveries(j).await.unwrap()[0];
    assert_eq!(
        (d.outcome.as_str(), d.next_attempt),
        ("pending", Some(t + 5.0))
    );
    assert_eq!(
        (d.last_status, d.last_error.as_deref()),
        (Some(503), Some("answered 503"))
    );
    assert!(
        q.claim_deliveries("r2", t + 4.0, 30.0, 10)
            .await
            .unwrap()
            .is_empty(),
        "not due"
    );
    // r2 claims it when due, and dies: r1 takes it over once the claim lapses.
    assert_eq!(
        q.claim_deliveries("r2", t + 6.0, 30.0, 10)
            .await
            .unwrap()
            .len(),
        1
    );
    assert!(
        q.claim_deliveries("r1", t + 20.0, 30.0, 10)
            .await
            .unwrap()
            .is_empty()
    );
    let again = q.claim_deliveries("r1", t + 37.0, 30.0, 10).await.unwrap();
    assert_eq!((again.len(), again[0].attempts), (1, 3));
    let delivered = AttemptResult {
        status: Some(200),
        error: None,
        now: t + 38.0,
        next: Next::Delivered,
    };
    assert!(
        !q.record_attempt(id, "r2", &delivered).await.unwrap(),
        "r2 lost its claim"
    );
    assert!(q.record_attempt(id, "r1", &delivered).await.unwrap());
    let d = &q.deliveries(j).await.unwrap()[0];
    assert_eq!(d.outcome, "delivered");
    assert_eq!((d.delivered_at, d.next_attempt), (Some(t + 38.0), None));
    assert!(
        q.claim_deliveries("r1", t + 1e6, 30.0, 10)
            .await
            .unwrap()
            .is_empty()
    );
}

async fn replicas_claiming_at_once_take_different_deliveries(db: Db) {
    let (a, b) = (db.open().await, db.open().await);
    let mut jobs = Vec::new();
    for _ in 0..12 {
        let j = create(&*a, &notifying(1)).await;
        a.cancel(j).await.unwrap();
        jobs.push(j);
    }
    let t = now() + 1.0;
    let claim = |s: Arc<dyn Store>, name: &'static str| async move {
        let mut ids = Vec::new();
        for _ in 0..4 {
            ids.extend(
                s.claim_deliveries(name, t, 30.0, 2)
                    .await
                    .unwrap()
                    .iter()
                    .map(|d| d.id),
            );
        }
        ids
    };
    let (x, y) = tokio::join!(
        tokio::spawn(claim(a.clone(), "r1")),
        tokio::spawn(claim(b.clone(), "r2"))
    );
    let mut all: Vec<i64> = x.unwrap().into_iter().chain(y.unwrap()).collect();
    let n = all.len();
    all.sort_unstable();
    all.dedup();
    assert_eq!((all.len(), n), (12, 12), "each claimed once");
}

async fn the_webhook_secret_is_made_once_for_every_replica(db: Db) {
    let (a, b) = (db.open().await, db.open().await);
    let (x, y) = tokio::join!(a.webhook_secret("first"), b.webhook_secret("second"));
    let (x, y) = (x.unwrap(), y.unwrap());
    assert_eq!(x, y);
    assert!(x == "first" || x == "second");
    assert_eq!(db.open().await.webhook_secret("third").await.unwrap(), x);
}
