//! Verification of workers by re-rendering ([`crate::store::check`]), on
//! both stores.

use super::*;
use crate::store::check::{CheckEnd, NewCheck, Verdict, is_check};

on_both_stores!(
    a_check_goes_to_another_worker_and_a_match_ends_it,
    a_third_render_convicts_and_quarantines_the_faulty_worker,
    a_faulty_checker_is_the_one_convicted,
    a_check_that_keeps_failing_is_dropped_and_says_nothing,
    a_lapsed_check_goes_back_to_the_queue,
    a_check_lapsing_too_often_is_dropped_by_the_sweep,
    a_worker_rendering_a_check_shows_it_and_is_seen_by_its_heartbeats,
    a_quarantine_is_lifted_by_name,
);

/// Leases and accepts every task worker `name` can get, each followed by
/// a check of its tile with digest `digest`; the checks.
async fn render_and_sample(q: &dyn Store, name: &str, digest: &str) -> Vec<NewCheck> {
    let mut sampled = Vec::new();
    while let Some(l) = q.lease(w(name), 1.0, 30.0).await.unwrap().task() {
        q.accept_tile(l.task, l.epoch, &report(), REPLICA)
            .await
            .unwrap();
        let check = NewCheck {
            job: l.job,
            task: l.task,
            frame: l.frame,
            rect: l.rect,
            origin: name.into(),
            expected: digest.into(),
            now: 1.0,
        };
        assert!(q.add_check(&check).await.unwrap());
        sampled.push(check);
    }
    sampled
}

/// The check `name` is given next, if any.
async fn check_for(q: &dyn Store, name: &str, now: f64) -> Option<Lease> {
    match q.lease(w(name), now, 30.0).await.unwrap() {
        Leased::Check(l) => Some(l),
        _ => None,
    }
}

async fn a_check_goes_to_another_worker_and_a_match_ends_it(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(1, TileSplit::Frame)).await;
    let sampled = render_and_sample(&*q, "a", "E").await;
    assert_eq!(sampled.len(), 1);
    assert!(
        check_for(&*q, "a", 2.0).await.is_none(),
        "never its own tile"
    );
    let c = check_for(&*q, "b", 2.0).await.expect("b checks a's tile");
    assert!(is_check(c.task));
    assert_eq!((c.job, c.frame, c.rect), (j, 0, [0, 0, 100, 60]));
    assert_eq!(c.time, 16.0, "the frame's time");
    // Held like a task's lease: its holder, secret and a heartbeat.
    let held = q.check_lease(c.task, c.epoch).await.unwrap().unwrap();
    assert!(held.live);
    assert_eq!(
        (held.worker.as_str(), held.secret.as_deref()),
        ("b", Some(&*c.secret))
    );
    assert!(!q.check_heartbeat(c.task, c.epoch, 3.0, 30.0).await.unwrap());
    assert!(matches!(
        q.check_heartbeat(c.task, c.epoch + 1, 3.0, 30.0).await,
        Err(StoreError::Stale { .. })
    ));
    let v = q
        .end_check(c.task, c.epoch, &CheckEnd::Rendered("E".into()), 4.0)
        .await
        .unwrap();
    assert_eq!(v, Some(Verdict::Match));
    assert!(check_for(&*q, "c", 5.0).await.is_none(), "nothing more");
    let counts = q.verification(j).await.unwrap();
    assert_eq!((counts.sampled, counts.matched, counts.pending), (1, 1, 0));
    // A check's render is never a tile: one acceptance record, and the
    // job's task counts are those of its tasks.
    assert_eq!(q.acceptances(j).await.unwrap().len(), 1);
    assert_eq!(q.job(j).await.unwrap().tasks.done, 1);
    assert!(matches!(
        q.end_check(c.task, c.epoch, &CheckEnd::Rendered("E".into()), 6.0)
            .await,
        Err(StoreError::Stale { .. })
    ));
}

async fn a_third_render_convicts_and_quarantines_the_faulty_worker(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(2, TileSplit::Tiles(50))).await;
    let sampled = render_and_sample(&*q, "bad", "WRONG").await;
    assert_eq!(sampled.len(), 8);
    for f in 0..2 {
        q.mark_written(j, f, 0).await.unwrap();
    }
    assert_eq!(q.job(j).await.unwrap().state, "done");
    // A task leased by the faulty worker when it is convicted is fenced.
    let other = create(&*q, &job(1, TileSplit::Frame)).await;
    let held = lease(&*q, "bad", 2.0, 30.0).await.unwrap();
    assert_eq!(held.job, other);

    // b renders every tile again, and each differs.
    for _ in 0..8 {
        let c = check_for(&*q, "b", 3.0).await.unwrap();
        let v = q
            .end_check(c.task, c.epoch, &CheckEnd::Rendered("RIGHT".into()), 3.0)
            .await
            .unwrap();
        assert_eq!(v, Some(Verdict::Mismatch));
    }
    // The third renders go to neither of the two.
    assert!(check_for(&*q, "b", 4.0).await.is_none());
    let t = check_for(&*q, "c", 5.0).await.unwrap();
    let d = q
        .end_check(t.task, t.epoch, &CheckEnd::Rendered("RIGHT".into()), 5.0)
        .await
        .unwrap();
    assert_eq!(
        d,
        Some(Verdict::Convicted {
            worker: "bad".into(),
            requeued: vec![j],
        }),
        "its frames' job requeued (not the job it held a lease of)"
    );
    // Quarantined: no leases, shown with the evidence.
    assert_eq!(
        q.lease(w("bad"), 6.0, 30.0).await.unwrap(),
        Leased::Quarantined
    );
    let record = q.worker("bad", 6.0).await.unwrap().unwrap();
    assert_eq!(record.state(6.0, 30.0), WorkerState::Quarantined);
    let evidence: serde_json::Value =
        serde_json::from_str(record.quarantine_evidence.as_deref().unwrap()).unwrap();
    assert_eq!(evidence["convicted"], "bad");
    assert_eq!(evidence["renders"][0]["digest"], "WRONG");
    assert_eq!(evidence["renders"][2]["worker"], "c");
    // Its lease was fenced, and every frame with its tiles renders again,
    // flagged until written.
    assert!(matches!(
        q.heartbeat(held.task, held.epoch, 6.0, 30.0).await,
        Err(StoreError::Stale { .. })
    ));
    let record = q.job(j).await.unwrap();
    assert_eq!(record.state, "running");
    assert_eq!(record.tasks.queued, 8);
    for f in 0..2 {
        let frame = q.frame(j, f).await.unwrap().unwrap();
        assert_eq!((frame.generation, frame.written), (1, false));
        assert_eq!(frame.written_generation, Some(0), "the old image is served");
    }
    assert_eq!(q.verification(j).await.unwrap().suspect_frames, 2);
    render_all(&*q, "b", 7.0).await;
    q.mark_written(j, 0, 1).await.unwrap();
    let v = q.verification(j).await.unwrap();
    assert_eq!((v.suspect_frames, v.convicted, v.mismatched), (1, 1, 8));
    assert_eq!(v.pending, 7, "the other third renders wait for a worker");
}

async fn a_faulty_checker_is_the_one_convicted(db: Db) {
    let q = db.open().await;
    create(&*q, &job(1, TileSplit::Frame)).await;
    render_and_sample(&*q, "a", "E").await;
    let c = check_for(&*q, "liar", 2.0).await.unwrap();
    let v = q
        .end_check(c.task, c.epoch, &CheckEnd::Rendered("F".into()), 2.0)
        .await
        .unwrap();
    assert_eq!(v, Some(Verdict::Mismatch));
    assert!(check_for(&*q, "liar", 3.0).await.is_none());
    assert!(check_for(&*q, "a", 3.0).await.is_none());
    let t = check_for(&*q, "c", 3.0).await.unwrap();
    let v = q
        .end_check(t.task, t.epoch, &CheckEnd::Rendered("E".into()), 3.0)
        .await
        .unwrap();
    assert_eq!(
        v,
        Some(Verdict::Convicted {
            worker: "liar".into(),
            requeued: vec![],
        }),
        "none of its tiles were accepted"
    );
    assert_ne!(
        q.lease(w("a"), 4.0, 30.0).await.unwrap(),
        Leased::Quarantined,
        "the tile's worker was right"
    );
    assert_eq!(
        q.lease(w("liar"), 4.0, 30.0).await.unwrap(),
        Leased::Quarantined
    );
}

async fn a_check_that_keeps_failing_is_dropped_and_says_nothing(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(1, TileSplit::Frame)).await;
    render_and_sample(&*q, "a", "E").await;
    for attempt in 1..=check::MAX_CHECK_ATTEMPTS {
        let c = check_for(&*q, "b", 1.0 + attempt as f64).await.unwrap();
        let last = attempt == check::MAX_CHECK_ATTEMPTS;
        assert_eq!(
            q.end_check(c.task, c.epoch, &CheckEnd::Failed, 2.0)
                .await
                .unwrap(),
            last.then_some(Verdict::Dropped),
            "the last failure drops it"
        );
    }
    assert!(check_for(&*q, "b", 9.0).await.is_none());
    let v = q.verification(j).await.unwrap();
    assert_eq!((v.sampled, v.dropped, v.pending), (1, 1, 0));
    // Failing a check is not failing the job.
    assert_eq!(q.job(j).await.unwrap().state, "running");
}

async fn a_lapsed_check_goes_back_to_the_queue(db: Db) {
    let q = db.open().await;
    create(&*q, &job(1, TileSplit::Frame)).await;
    render_and_sample(&*q, "a", "E").await;
    let c = check_for(&*q, "b", 2.0).await.unwrap();
    assert!(check_for(&*q, "c", 10.0).await.is_none(), "still b's");
    assert_eq!(q.expire(40.0).await.unwrap(), 1);
    let again = check_for(&*q, "c", 41.0).await.unwrap();
    assert_eq!(again.task, c.task);
    assert_eq!(again.epoch, c.epoch + 1);
    assert!(matches!(
        q.end_check(c.task, c.epoch, &CheckEnd::Rendered("E".into()), 42.0)
            .await,
        Err(StoreError::Stale { .. })
    ));
}

async fn a_check_lapsing_too_often_is_dropped_by_the_sweep(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(1, TileSplit::Frame)).await;
    render_and_sample(&*q, "a", "E").await;
    assert_eq!(q.checks_pending().await.unwrap(), 1);
    let mut at = 2.0;
    for _ in 1..check::MAX_CHECK_ATTEMPTS {
        check_for(&*q, "b", at).await.unwrap();
        at += 40.0;
        assert_eq!(q.drop_lapsed_checks(at).await.unwrap(), 0, "not yet");
        // A lease request queues the lapsed check again.
    }
    check_for(&*q, "b", at).await.unwrap();
    at += 40.0;
    assert!(
        check_for(&*q, "c", at).await.is_none(),
        "a lease lapsing for the last time is not leased again"
    );
    assert_eq!(q.checks_pending().await.unwrap(), 1, "until the sweep");
    assert_eq!(q.drop_lapsed_checks(at).await.unwrap(), 1);
    assert_eq!(q.drop_lapsed_checks(at).await.unwrap(), 0, "once");
    assert_eq!(q.checks_pending().await.unwrap(), 0);
    let v = q.verification(j).await.unwrap();
    assert_eq!((v.sampled, v.dropped, v.pending), (1, 1, 0));
}

async fn a_worker_rendering_a_check_shows_it_and_is_seen_by_its_heartbeats(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(1, TileSplit::Frame)).await;
    for name in ["a", "b"] {
        q.worker_seen(w(name), 1.0).await.unwrap();
    }
    render_and_sample(&*q, "a", "E").await;
    let c = check_for(&*q, "b", 2.0).await.unwrap();
    let b = q.worker("b", 3.0).await.unwrap().unwrap();
    let held = b.task.expect("the check it holds");
    assert!(held.check);
    assert_eq!((held.task, held.job, held.frame), (c.task, j, 0));
    assert_eq!((held.rect, held.tile, held.since), (c.rect, 0, None));
    assert_eq!(b.state(3.0, 30.0), WorkerState::Rendering);
    // A check longer than a lease period: its heartbeats keep the worker
    // seen, as a task's do.
    q.check_heartbeat(c.task, c.epoch, 50.0, 30.0)
        .await
        .unwrap();
    let b = q.worker("b", 70.0).await.unwrap().unwrap();
    assert_eq!(b.state(70.0, 30.0), WorkerState::Rendering);
    assert_eq!(b.heard(30.0), 50.0);
    let listed = q
        .workers(
            Page {
                after: None,
                limit: 10,
            },
            70.0,
        )
        .await
        .unwrap();
    let b = listed.iter().find(|w| w.name == "b").unwrap();
    assert!(b.task.is_some_and(|t| t.check && t.task == c.task));
    let a = listed.iter().find(|w| w.name == "a").unwrap();
    assert!(a.task.is_none(), "a holds nothing");
}

async fn a_quarantine_is_lifted_by_name(db: Db) {
    let q = db.open().await;
    create(&*q, &job(1, TileSplit::Frame)).await;
    render_and_sample(&*q, "a", "E").await;
    for (name, digest) in [("b", "F"), ("c", "F")] {
        let c = check_for(&*q, name, 2.0).await.unwrap();
        q.end_check(c.task, c.epoch, &CheckEnd::Rendered(digest.into()), 2.0)
            .await
            .unwrap();
    }
    assert!(
        q.worker("a", 3.0)
            .await
            .unwrap()
            .unwrap()
            .quarantined
            .is_some()
    );
    assert!(q.lift_quarantine("a").await.unwrap());
    assert!(!q.lift_quarantine("a").await.unwrap(), "no longer");
    assert!(matches!(
        q.lift_quarantine("nobody").await,
        Err(StoreError::NoSuchWorker(_))
    ));
    assert!(q.lease(w("a"), 4.0, 30.0).await.unwrap().task().is_some());
}
