//! Dashboard sessions and the event log, on both stores.

use super::*;

on_both_stores!(
    a_session_is_found_by_its_id_until_it_expires_or_ends,
    events_replay_in_order_after_any_id,
    pruning_keeps_the_window_and_reports_the_gap,
    publishes_from_two_replicas_at_once_are_seen_in_id_order,
    a_publish_on_one_replica_wakes_the_others,
    attempts_keep_what_a_done_tile_cost,
    a_job_keeps_who_submitted_it,
);

fn event(kind: &str, n: usize) -> NewEvent {
    NewEvent {
        kind: kind.into(),
        data: format!("{{\"n\": {n}}}"),
    }
}

async fn a_session_is_found_by_its_id_until_it_expires_or_ends(db: Db) {
    let q = db.open().await;
    let s = Session {
        id: "ab".repeat(32),
        csrf: "cs".into(),
        created: 100.0,
        expires: 200.0,
        credential: None,
    };
    q.create_session(&s).await.unwrap();
    assert_eq!(q.session(&s.id, 150.0).await.unwrap(), Some(s.clone()));
    // A session made with a person's own token keeps the token's hash.
    let theirs = Session {
        id: "cd".repeat(32),
        credential: Some("12".repeat(32)),
        ..s.clone()
    };
    q.create_session(&theirs).await.unwrap();
    assert_eq!(q.session(&theirs.id, 150.0).await.unwrap(), Some(theirs));
    assert_eq!(q.session(&s.id, 200.0).await.unwrap(), None, "expired");
    assert_eq!(q.session("cd", 150.0).await.unwrap(), None, "unknown");
    // Another replica on the database honours it.
    let other = db.open().await;
    assert!(other.session(&s.id, 150.0).await.unwrap().is_some());
    other.delete_session(&s.id).await.unwrap();
    assert_eq!(q.session(&s.id, 150.0).await.unwrap(), None, "signed out");
    // Expired sessions are pruned.
    let old = Session {
        id: "ef".into(),
        expires: 120.0,
        ..s.clone()
    };
    let live = Session {
        id: "gh".into(),
        ..s
    };
    q.create_session(&old).await.unwrap();
    q.create_session(&live).await.unwrap();
    q.prune_live(EventWindow::default(), 130.0).await.unwrap();
    assert!(q.session("gh", 130.0).await.unwrap().is_some());
    assert_eq!(q.session("ef", 100.0).await.unwrap(), None, "pruned");
}

async fn events_replay_in_order_after_any_id(db: Db) {
    let q = db.open().await;
    assert_eq!(q.last_event().await.unwrap(), 0);
    let batch: Vec<NewEvent> = (0..5).map(|n| event("tile", n)).collect();
    q.publish(&batch, 10.0).await.unwrap();
    q.publish(&[event("job", 5)], 11.0).await.unwrap();
    let all = q.events_after(0, 100).await.unwrap();
    assert!(!all.gap);
    assert_eq!(all.events.len(), 6);
    let ids: Vec<i64> = all.events.iter().map(|e| e.id).collect();
    assert!(ids.windows(2).all(|w| w[0] < w[1]), "{ids:?}");
    assert_eq!(
        all.events
            .iter()
            .map(|e| e.data.clone())
            .collect::<Vec<_>>(),
        (0..6)
            .map(|n| format!("{{\"n\": {n}}}"))
            .collect::<Vec<_>>(),
        "in publish order"
    );
    assert_eq!(
        (all.events[5].kind.as_str(), all.events[5].at),
        ("job", 11.0)
    );
    assert_eq!(q.last_event().await.unwrap(), ids[5]);
    let rest = q.events_after(ids[2], 2).await.unwrap();
    assert_eq!(
        rest.events.iter().map(|e| e.id).collect::<Vec<_>>(),
        ids[3..5]
    );
    assert!(q.events_after(ids[5], 10).await.unwrap().events.is_empty());
}

async fn pruning_keeps_the_window_and_reports_the_gap(db: Db) {
    let q = db.open().await;
    for t in 0..10 {
        q.publish(&[event("tile", t)], f64::from(t as u32))
            .await
            .unwrap();
    }
    let ids: Vec<i64> = q
        .events_after(0, 100)
        .await
        .unwrap()
        .events
        .iter()
        .map(|e| e.id)
        .collect();
    // Older than 4 s at t = 10 goes: events at 0..=5.
    let window = EventWindow {
        seconds: 4.0,
        rows: 100,
    };
    q.prune_live(window, 10.0).await.unwrap();
    let kept = q.events_after(0, 100).await.unwrap();
    assert!(kept.gap, "events after 0 were pruned");
    assert_eq!(
        kept.events.iter().map(|e| e.id).collect::<Vec<_>>(),
        ids[6..]
    );
    let covered = q.events_after(ids[5], 100).await.unwrap();
    assert!(
        !covered.gap,
        "a reader that saw the last pruned id missed nothing"
    );
    assert_eq!(covered.events.len(), 4);
    // At most 2 rows.
    q.prune_live(
        EventWindow {
            seconds: 1e9,
            rows: 2,
        },
        10.0,
    )
    .await
    .unwrap();
    let kept = q.events_after(ids[5], 100).await.unwrap();
    assert!(kept.gap);
    assert_eq!(
        kept.events.iter().map(|e| e.id).collect::<Vec<_>>(),
        ids[8..]
    );
    // Everything pruned: the last id is still known, so a new reader
    // starts after it.
    q.prune_live(window, 1e6).await.unwrap();
    assert!(q.events_after(0, 100).await.unwrap().events.is_empty());
    assert_eq!(q.last_event().await.unwrap(), ids[9]);
    q.publish(&[event("job", 10)], 1e6).await.unwrap();
    let after = q.events_after(ids[9], 10).await.unwrap();
    assert!(!after.gap);
    assert_eq!(after.events.len(), 1);
    assert!(after.events[0].id > ids[9], "ids are never reused");
}

async fn publishes_from_two_replicas_at_once_are_seen_in_id_order(db: Db) {
    let a = db.open().await;
    let b = db.open().await;
    let reader = db.open().await;
    let per = 40;
    let publish = |q: Arc<dyn Store>, kind: &'static str| async move {
        for n in 0..per {
            q.publish(&[event(kind, n), event(kind, n)], 1.0)
                .await
                .unwrap();
        }
    };
    // A reader that follows the log as it grows must never see an id
    // below one it has already passed.
    let follow = async {
        let mut last = 0;
        let mut seen = 0;
        while seen < 4 * per {
            let page = reader.events_after(last, 7).await.unwrap();
            for e in &page.events {
                assert!(e.id > last);
                last = e.id;
                seen += 1;
            }
            if page.events.is_empty() {
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
        }
        last
    };
    let ((), (), last) = tokio::join!(publish(a.clone(), "a"), publish(b.clone(), "b"), follow);
    let all = reader.events_after(0, 1000).await.unwrap().events;
    assert_eq!(all.len(), 4 * per);
    assert_eq!(all.last().unwrap().id, last, "the follower saw them all");
    // A batch is contiguous.
    for pair in all.chunks(2) {
        assert_eq!(pair[0].kind, pair[1].kind);
        assert_eq!(pair[0].data, pair[1].data);
    }
}

async fn a_publish_on_one_replica_wakes_the_others(db: Db) {
    let a = db.open().await;
    let b = if a.kind() == "postgres" {
        db.open().await
    } else {
        a.clone()
    };
    // Give the LISTEN connection time to start.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let woken = b.event_signal().notified();
    tokio::pin!(woken);
    woken.as_mut().enable();
    a.publish(&[event("job", 1)], 1.0).await.unwrap();
    tokio::time::timeout(Duration::from_secs(5), woken)
        .await
        .expect("the other replica's streams are woken");
}

async fn attempts_keep_what_a_done_tile_cost(db: Db) {
    let q = db.open().await;
    let q = &*q;
    create(q, &job(1, TileSplit::Frame)).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    let report = TileReport {
        wall_seconds: 1.5,
        cpu_seconds: 2.75,
        ..report()
    };
    let by = Acceptor {
        replica: "r",
        now: 5.0,
    };
    q.accept_tile(l.task, l.epoch, &report, by).await.unwrap();
    let tasks = q.attempts(l.job, l.frame).await.unwrap();
    let cost = tasks[0].attempts[0]
        .cost
        .expect("a done attempt has a cost");
    assert_eq!((cost.wall_seconds, cost.cpu_seconds), (1.5, 2.75));
    let rmse = cost.rmse.expect("two pixels give an estimate");
    assert!(
        (rmse - report.error.rmse().unwrap()).abs() < 1e-12,
        "{rmse}"
    );
}

async fn a_job_keeps_who_submitted_it(db: Db) {
    let q = db.open().await;
    let id = create(&*q, &job(1, TileSplit::Frame)).await;
    assert_eq!(
        q.job(id).await.unwrap().submitted_by.as_deref(),
        Some("ann@host")
    );
    let quiet = create(
        &*q,
        &NewJob {
            submitted_by: None,
            ..job(1, TileSplit::Frame)
        },
    )
    .await;
    assert_eq!(q.job(quiet).await.unwrap().submitted_by, None);
}
