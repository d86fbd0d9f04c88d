//! One queue suite, run on both stores so they cannot drift apart: every
//! case below runs once on SQLite (a temporary file) and once on
//! PostgreSQL (a fresh database on the server `DUSK_TEST_POSTGRES` names;
//! `make unit` starts one). Without that variable the PostgreSQL cases
//! are skipped with a message, unless `DUSK_REQUIRE_SERVICES=1` (as in
//! `make test`), which makes them fail instead.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use super::*;

/// A database the cases open stores on (again, to model a restart).
struct Db {
    url: String,
}

impl Db {
    async fn open(&self) -> Arc<dyn Store> {
        open(&self.url).await.unwrap()
    }
}

static NEXT: AtomicU32 = AtomicU32::new(0);

fn sqlite_db() -> Db {
    let dir = std::env::temp_dir().join(format!("dusk-store-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{}.sqlite", NEXT.fetch_add(1, Ordering::Relaxed)));
    for suffix in ["", "-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", file.display()));
    }
    Db {
        url: format!("sqlite:{}", file.display()),
    }
}

/// A fresh database on the test server, or `None` (skipped) without one.
async fn postgres_db() -> Option<Db> {
    let Ok(base) = std::env::var("DUSK_TEST_POSTGRES") else {
        assert!(
            std::env::var("DUSK_REQUIRE_SERVICES").as_deref() != Ok("1"),
            "DUSK_TEST_POSTGRES is not set but DUSK_REQUIRE_SERVICES=1: run the tests through \
             `python3 deploy/local/services.py run --postgres -- cargo test` (make unit does)"
        );
        eprintln!("skipped: DUSK_TEST_POSTGRES is not set (make unit sets it)");
        return None;
    };
    let name = format!(
        "dusk_test_{}_{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    );
    let (client, connection) = tokio_postgres::connect(&base, tokio_postgres::NoTls)
        .await
        .unwrap();
    tokio::spawn(connection);
    client
        .batch_execute(&format!("CREATE DATABASE {name}"))
        .await
        .unwrap();
    let (prefix, _) = base.rsplit_once('/').unwrap();
    Some(Db {
        url: format!("{prefix}/{name}"),
    })
}

/// Runs each case on both stores.
macro_rules! on_both_stores {
    ($($case:ident),* $(,)?) => {
        mod sqlite {
            $(
                #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
                async fn $case() {
                    super::$case(super::sqlite_db()).await;
                }
            )*
        }
        mod postgres {
            $(
                #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
                async fn $case() {
                    if let Some(db) = super::postgres_db().await {
                        super::$case(db).await;
                    }
                }
            )*
        }
    };
}

on_both_stores!(
    frames_are_paged_in_order_after_a_frame,
    a_lease_names_its_holder_and_secret,
    frames_are_handed_out_preview_first_then_by_priority,
    stale_epochs_are_refused_and_nothing_is_accepted_twice,
    heartbeats_keep_a_lease_alive,
    failures_retry_elsewhere_then_fail_the_job_with_the_message,
    a_worker_that_keeps_failing_is_kept_off_the_job,
    a_task_a_worker_failed_goes_back_to_it_when_nothing_else_is_left,
    cancelling_fences_running_leases,
    a_paused_job_leases_nothing_and_its_leases_finish,
    a_job_paused_before_any_lease_resumes_queued,
    state_survives_reopening_the_database,
    a_retried_submission_returns_the_first_job,
    a_job_runs_on_the_build_that_started_it,
    tile_reports_add_up_exactly_in_their_frame,
    a_released_task_goes_back_without_a_failure,
    retry_requeues_only_unfinished_tasks,
    deleting_a_job_fences_its_leases,
    every_accepted_tile_leaves_one_acceptance_record,
    the_last_tile_claims_the_frame_and_a_lapsed_claim_is_taken_over,
    recent_tiles_and_workers_are_counted_from_the_store,
    concurrent_leases_never_hand_out_a_task_twice,
    tiles_accepted_at_once_complete_their_frame_once,
    freed_tasks_wake_a_waiter_of_any_store_on_the_database,
    a_database_newer_than_the_binary_is_refused,
    a_big_job_is_queued_whole,
    a_snapshot_copies_into_another_store_exactly,
    a_job_goes_only_to_workers_with_every_tag_it_requires,
    a_restarted_replica_takes_back_its_own_claims_at_once,
    a_command_beside_a_running_coordinator_leaves_its_claims,
    workers_are_listed_with_their_task_and_counts_in_pages,
    a_worker_asked_to_drain_is_told_so_and_then_shown_offline,
    every_lease_leaves_an_attempt_with_its_outcome_and_log,
    a_requeued_frame_renders_again_under_a_new_generation,
    jobs_are_listed_newest_first_in_pages_with_their_rates,
);

fn job(frames: u32, split: TileSplit) -> NewJob {
    NewJob {
        name: "shot".into(),
        priority: 0,
        frames: (0..frames)
            .map(|f| (f, 16.0 + f64::from(f) / 10.0))
            .collect(),
        width: 100,
        height: 60,
        split,
        max_attempts: 3,
        scene: "{}".into(),
        client_token: None,
        created: 0.0,
        requires: Vec::new(),
        notify: None,
        submitted_by: Some("ann@host".into()),
        overrides: None,
    }
}

async fn create(q: &dyn Store, job: &NewJob) -> i64 {
    q.create_job(job).await.unwrap().0
}

const BUILD: &str = "dusk-renderer 0.1.0+test";

fn w(name: &str) -> WorkerId<'_> {
    WorkerId {
        name,
        build: BUILD,
        tags: &[],
        host: None,
        drains: false,
    }
}

fn report() -> TileReport {
    TileReport {
        wall_seconds: 1.0,
        cpu_seconds: 2.0,
        error: dusk_renderer::ErrorSums {
            variance: 10,
            pixels: 4,
            passes: 2,
        },
        log: None,
    }
}

const REPLICA: Acceptor<'static> = Acceptor {
    replica: "r1",
    now: 0.0,
};

async fn complete(q: &dyn Store, task: i64, epoch: i64) -> Result<Accepted, StoreError> {
    q.accept_tile(task, epoch, &report(), REPLICA)
        .await
        .map(|a| a.accepted)
}

async fn lease(q: &dyn Store, worker: &str, now: f64, seconds: f64) -> Option<Lease> {
    q.lease(w(worker), now, seconds).await.unwrap().task()
}

#[test]
fn tiles_cover_the_frame_unevenly_at_the_edges() {
    let t = TileSplit::Tiles(32).tiles(100, 60);
    assert_eq!(t.len(), 4 * 2);
    assert_eq!(t[3], [96, 0, 4, 32]);
    assert_eq!(t[7], [96, 32, 4, 28]);
    let area: u32 = t.iter().map(|[_, _, w, h]| w * h).sum();
    assert_eq!(area, 6000);
    assert_eq!(TileSplit::Frame.tiles(100, 60), vec![[0, 0, 100, 60]]);
}

async fn frames_are_handed_out_preview_first_then_by_priority(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let a = create(q, &job(9, TileSplit::Frame)).await;
    let mut frames = Vec::new();
    for _ in 0..4 {
        frames.push(lease(q, "w", 0.0, 10.0).await.unwrap().frame);
    }
    assert_eq!(frames, [0, 8, 4, 2]);
    // A higher-priority job jumps the queue; raising the first puts it back in front.
    let b = create(
        q,
        &NewJob {
            priority: 5,
            ..job(3, TileSplit::Frame)
        },
    )
    .await;
    assert_eq!(lease(q, "w", 0.0, 10.0).await.unwrap().job, b);
    q.update(a, Some(9), None).await.unwrap();
    assert_eq!(lease(q, "w", 0.0, 10.0).await.unwrap().job, a);
}

async fn stale_epochs_are_refused_and_nothing_is_accepted_twice(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(1, TileSplit::Frame)).await;
    let first = lease(q, "slow", 0.0, 5.0).await.unwrap();
    // The lease expires; the task goes to another worker with a new epoch.
    let second = lease(q, "fast", 6.0, 5.0).await.unwrap();
    assert_eq!((second.task, second.epoch), (first.task, first.epoch + 1));
    let standing = |epoch| async move { q.upload_target(first.task, epoch).await.unwrap() };
    let target = standing(second.epoch).await;
    assert_eq!(target.standing, Standing::Live);
    assert_eq!(
        (target.place.task, target.place.job, target.place.frame),
        (first.task, j, 0)
    );
    assert_eq!(target.place.rect, second.rect);
    assert_eq!(standing(first.epoch).await.standing, Standing::Stale);
    assert!(matches!(
        q.upload_target(first.task + 1000, 1).await,
        Err(StoreError::NoSuchTask(_))
    ));
    assert!(matches!(
        q.heartbeat(first.task, first.epoch, 6.5, 5.0).await,
        Err(StoreError::Stale { .. })
    ));
    assert!(matches!(
        complete(q, first.task, first.epoch).await,
        Err(StoreError::Stale { .. })
    ));
    let accepted = complete(q, second.task, second.epoch).await.unwrap();
    assert!(accepted.frame_complete);
    assert!(
        matches!(
            complete(q, second.task, second.epoch).await,
            Err(StoreError::Stale { .. })
        ),
        "done once"
    );
    assert!(q.accepted_under(second.task, second.epoch).await.unwrap());
    assert_eq!(standing(second.epoch).await.standing, Standing::Accepted);
    assert_eq!(standing(first.epoch).await.standing, Standing::Stale);
    assert!(
        !q.accepted_under(first.task, first.epoch).await.unwrap(),
        "the expired lease did not deliver it"
    );
    assert_eq!(q.job(j).await.unwrap().state, "running", "until written");
    q.mark_written(j, 0, 0).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().state, "done");
    assert!(lease(q, "w", 7.0, 5.0).await.is_none());
}

async fn heartbeats_keep_a_lease_alive(db: Db) {
    let q = db.open().await;
    let q = &*q;
    create(q, &job(1, TileSplit::Frame)).await;
    let l = lease(q, "w", 0.0, 5.0).await.unwrap();
    q.heartbeat(l.task, l.epoch, 4.0, 5.0).await.unwrap();
    assert!(
        lease(q, "other", 8.0, 5.0).await.is_none(),
        "still leased until 9"
    );
    assert_eq!(q.expire(9.5).await.unwrap(), 1);
    assert_eq!(q.expire(9.5).await.unwrap(), 0, "expiry is idempotent");
    assert!(lease(q, "other", 9.5, 5.0).await.is_some());
}

async fn failures_retry_elsewhere_then_fail_the_job_with_the_message(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(2, TileSplit::Frame)).await;
    let why = "mesh: vertex 3 is not finite";
    let l = lease(q, "a", 0.0, 10.0).await.unwrap();
    q.fail(l.task, l.epoch, "a", why).await.unwrap();
    // Worker a gets the other frame first; b gets the failed one.
    assert_ne!(lease(q, "a", 0.0, 10.0).await.unwrap().task, l.task);
    let again = lease(q, "b", 0.0, 10.0).await.unwrap();
    assert_eq!(again.task, l.task);
    q.fail(again.task, again.epoch, "b", why).await.unwrap();
    let last = lease(q, "c", 0.0, 10.0).await.unwrap();
    q.fail(last.task, last.epoch, "c", why).await.unwrap();
    let s = q.job(j).await.unwrap();
    assert_eq!(s.state, "failed");
    assert!(s.error.unwrap().contains("failed 3 times: mesh: vertex 3"));
    assert!(
        lease(q, "d", 0.0, 10.0).await.is_none(),
        "a failed job hands out nothing"
    );
}

async fn a_task_a_worker_failed_goes_back_to_it_when_nothing_else_is_left(db: Db) {
    let q = db.open().await;
    let q = &*q;
    create(q, &job(2, TileSplit::Frame)).await;
    let failed = lease(q, "a", 0.0, 10.0).await.unwrap();
    q.fail(failed.task, failed.epoch, "a", "flaky")
        .await
        .unwrap();
    let other = lease(q, "a", 0.0, 10.0).await.unwrap();
    assert_ne!(other.task, failed.task, "first the one a has not failed");
    let again = lease(q, "a", 0.0, 10.0).await.unwrap();
    assert_eq!(
        (again.task, again.epoch),
        (failed.task, failed.epoch + 1),
        "last, not never"
    );
}

async fn a_worker_that_keeps_failing_is_kept_off_the_job(db: Db) {
    let q = db.open().await;
    let q = &*q;
    create(
        q,
        &NewJob {
            max_attempts: 10,
            ..job(5, TileSplit::Frame)
        },
    )
    .await;
    for _ in 0..WORKER_FAILURE_LIMIT {
        let l = lease(q, "bad", 0.0, 10.0).await.unwrap();
        q.fail(l.task, l.epoch, "bad", "GPU on fire").await.unwrap();
    }
    assert!(lease(q, "bad", 0.0, 10.0).await.is_none());
    assert!(lease(q, "good", 0.0, 10.0).await.is_some());
}

async fn cancelling_fences_running_leases(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(3, TileSplit::Tiles(50))).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    q.cancel(j).await.unwrap();
    let r = q.job(j).await.unwrap();
    assert_eq!(
        (r.tasks.cancelled, r.tasks.queued, r.tasks.leased),
        (r.tasks.total(), 0, 0),
        "unfinished tasks show as cancelled"
    );
    assert_eq!(q.task_totals().await.unwrap(), (r.tasks, 0));
    assert!(matches!(
        complete(q, l.task, l.epoch).await,
        Err(StoreError::Stale { .. })
    ));
    assert_eq!(
        q.upload_target(l.task, l.epoch).await.unwrap().standing,
        Standing::Stale
    );
    assert!(lease(q, "w", 0.0, 10.0).await.is_none());
    assert_eq!(q.job(j).await.unwrap().state, "cancelled");
    assert!(matches!(
        q.cancel(999).await,
        Err(StoreError::NoSuchJob(999))
    ));
}

async fn a_paused_job_leases_nothing_and_its_leases_finish(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(3, TileSplit::Frame)).await;
    let first = lease(q, "w", 0.0, 10.0).await.unwrap();
    q.pause(j).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().state, "paused");
    assert!(lease(q, "w", 1.0, 10.0).await.is_none(), "paused");
    assert!(matches!(
        q.pause(j).await,
        Err(StoreError::WrongState { .. })
    ));
    // The lease taken before the pause runs on and its tile is kept.
    q.heartbeat(first.task, first.epoch, 2.0, 10.0)
        .await
        .unwrap();
    assert_eq!(
        q.upload_target(first.task, first.epoch)
            .await
            .unwrap()
            .standing,
        Standing::Live
    );
    let accepted = complete(q, first.task, first.epoch).await.unwrap();
    assert!(accepted.frame_complete);
    q.mark_written(j, first.frame, 0).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().state, "paused");
    q.resume(j).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().state, "running");
    assert!(matches!(
        q.resume(j).await,
        Err(StoreError::WrongState { .. })
    ));
    let mut frames = vec![first.frame];
    while let Some(next) = lease(q, "w", 3.0, 10.0).await {
        frames.push(next.frame);
        complete(q, next.task, next.epoch).await.unwrap();
        q.mark_written(j, next.frame, 0).await.unwrap();
    }
    frames.sort_unstable();
    assert_eq!(frames, [0, 1, 2], "each frame once, nothing lost");
    assert_eq!(q.job(j).await.unwrap().state, "done");
    assert!(matches!(
        q.pause(j).await,
        Err(StoreError::WrongState { .. })
    ));
}

async fn a_job_paused_before_any_lease_resumes_queued(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(2, TileSplit::Frame)).await;
    q.pause(j).await.unwrap();
    assert!(lease(q, "w", 0.0, 10.0).await.is_none());
    q.resume(j).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().state, "queued");
    // Paused, then cancelled, then retried: every task runs again.
    q.pause(j).await.unwrap();
    q.cancel(j).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().tasks.cancelled, 2);
    q.retry(j).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().tasks.queued, 2);
    assert!(lease(q, "w", 0.0, 10.0).await.is_some());
    assert!(matches!(
        q.pause(999).await,
        Err(StoreError::NoSuchJob(999))
    ));
}

async fn state_survives_reopening_the_database(db: Db) {
    let (job_id, leased) = {
        let q = db.open().await;
        let q = &*q;
        let j = create(q, &job(4, TileSplit::Tiles(64))).await;
        let l = lease(q, "w", 0.0, 10.0).await.unwrap();
        complete(q, l.task, l.epoch).await.unwrap();
        (j, lease(q, "w", 0.0, 10.0).await.unwrap())
        // Dropped here without any shutdown: as if killed.
    };
    let q = db.open().await;
    let q = &*q;
    let s = q.job(job_id).await.unwrap();
    assert_eq!(
        (s.tasks.done, s.tasks.leased, s.tasks.queued),
        (1, 1, 4 * 2 - 2)
    );
    // The open lease is still valid after the restart.
    q.heartbeat(leased.task, leased.epoch, 1.0, 10.0)
        .await
        .unwrap();
    complete(q, leased.task, leased.epoch).await.unwrap();
}

async fn a_retried_submission_returns_the_first_job(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let tokened = NewJob {
        client_token: Some("abc".into()),
        ..job(2, TileSplit::Frame)
    };
    let (first, new) = q.create_job(&tokened).await.unwrap();
    assert!(new);
    assert_eq!(q.create_job(&tokened).await.unwrap(), (first, false));
    assert_eq!(q.jobs(None, 10).await.unwrap().len(), 1);
    let (other, new) = q.create_job(&job(2, TileSplit::Frame)).await.unwrap();
    assert!(new && other != first);
}

async fn a_job_runs_on_the_build_that_started_it(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(3, TileSplit::Frame)).await;
    lease(q, "a", 0.0, 10.0).await.unwrap();
    assert_eq!(q.job(j).await.unwrap().build.as_deref(), Some(BUILD));
    let other = WorkerId {
        name: "b",
        build: "dusk-renderer 0.1.0+other",
        ..w("b")
    };
    assert!(q.lease(other, 0.0, 10.0).await.unwrap().task().is_none());
    assert!(lease(q, "b", 0.0, 10.0).await.is_some());
}

async fn tile_reports_add_up_exactly_in_their_frame(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(1, TileSplit::Tiles(50))).await;
    let mut complete_flags = Vec::new();
    while let Some(l) = lease(q, "w", 0.0, 10.0).await {
        complete_flags.push(complete(q, l.task, l.epoch).await.unwrap().frame_complete);
    }
    assert_eq!(complete_flags, [false, false, false, true]);
    let f = q.frame(j, 0).await.unwrap().unwrap();
    assert_eq!((f.tiles_done, f.tiles_total), (4, 4));
    assert_eq!((f.wall_seconds, f.cpu_seconds), (4.0, 8.0));
    assert_eq!(f.error.variance, 40);
    assert_eq!((f.error.pixels, f.error.passes), (16, 2));
    assert_eq!(f.time, 16.0);
    assert_eq!(q.done_tiles(j, 0).await.unwrap().len(), 4);
    assert_eq!(q.frames(j, None, usize::MAX).await.unwrap(), vec![f]);
}

async fn frames_are_paged_in_order_after_a_frame(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(7, TileSplit::Frame)).await;
    let numbers = |fs: Vec<FrameRecord>| fs.iter().map(|f| f.frame).collect::<Vec<_>>();
    assert_eq!(numbers(q.frames(j, None, 3).await.unwrap()), [0, 1, 2]);
    assert_eq!(numbers(q.frames(j, Some(2), 3).await.unwrap()), [3, 4, 5]);
    assert_eq!(numbers(q.frames(j, Some(5), 3).await.unwrap()), [6]);
    assert!(q.frames(j, Some(6), 3).await.unwrap().is_empty());
    assert_eq!(q.frames(j, None, usize::MAX).await.unwrap().len(), 7);
}

async fn a_lease_names_its_holder_and_secret(db: Db) {
    let q = db.open().await;
    let q = &*q;
    create(q, &job(1, TileSplit::Frame)).await;
    let first = lease(q, "w1", 0.0, 10.0).await.unwrap();
    assert_eq!(first.secret.len(), 32);
    let holder = q.lease_holder(first.task).await.unwrap().unwrap();
    assert_eq!(
        (
            holder.epoch,
            holder.worker.as_str(),
            holder.secret.as_deref()
        ),
        (first.epoch, "w1", Some(first.secret.as_str()))
    );
    // Released and leased again: a new epoch, worker and secret.
    q.release(first.task, first.epoch, 1.0).await.unwrap();
    let second = lease(q, "w2", 2.0, 10.0).await.unwrap();
    assert_ne!(second.secret, first.secret);
    let holder = q.lease_holder(second.task).await.unwrap().unwrap();
    assert_eq!((holder.epoch, holder.worker.as_str()), (second.epoch, "w2"));
    assert!(q.lease_holder(second.task + 1000).await.unwrap().is_none());
}

async fn a_released_task_goes_back_without_a_failure(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(1, TileSplit::Frame)).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    q.release(l.task, l.epoch, 0.0).await.unwrap();
    assert!(matches!(
        q.release(l.task, l.epoch, 0.0).await,
        Err(StoreError::Stale { .. })
    ));
    let again = lease(q, "w", 0.0, 10.0).await.unwrap();
    assert_eq!((again.task, again.epoch), (l.task, l.epoch + 1));
    assert_eq!(q.job(j).await.unwrap().tasks.leased, 1);
}

async fn retry_requeues_only_unfinished_tasks(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(3, TileSplit::Frame)).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    complete(q, l.task, l.epoch).await.unwrap();
    assert!(matches!(
        q.retry(j).await,
        Err(StoreError::WrongState { .. })
    ));
    q.cancel(j).await.unwrap();
    assert!(matches!(
        q.cancel(j).await,
        Err(StoreError::WrongState { .. })
    ));
    q.retry(j).await.unwrap();
    let r = q.job(j).await.unwrap();
    assert_eq!(
        (r.state.as_str(), r.tasks.done, r.tasks.queued),
        ("running", 1, 2)
    );
    let mut frames = Vec::new();
    while let Some(next) = lease(q, "w", 0.0, 10.0).await {
        frames.push(next.frame);
        complete(q, next.task, next.epoch).await.unwrap();
    }
    assert_eq!(frames.len(), 2, "the finished frame is not rendered again");
    assert!(!frames.contains(&l.frame));
}

async fn deleting_a_job_fences_its_leases(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(2, TileSplit::Frame)).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    q.delete(j).await.unwrap();
    assert!(matches!(q.job(j).await, Err(StoreError::NoSuchJob(_))));
    assert!(matches!(
        complete(q, l.task, l.epoch).await,
        Err(StoreError::Stale { .. })
    ));
    assert!(matches!(q.delete(j).await, Err(StoreError::NoSuchJob(_))));
    let next = create(q, &job(1, TileSplit::Frame)).await;
    assert!(next > j, "a deleted job's id is not reused");
}

async fn every_accepted_tile_leaves_one_acceptance_record(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(2, TileSplit::Tiles(50))).await;
    let mut tasks = Vec::new();
    while let Some(l) = lease(q, "w", 0.0, 10.0).await {
        let by = Acceptor {
            replica: if l.task % 2 == 0 { "r1" } else { "r2" },
            now: 5.0,
        };
        q.accept_tile(l.task, l.epoch, &report(), by).await.unwrap();
        assert!(q.accept_tile(l.task, l.epoch, &report(), by).await.is_err());
        tasks.push((l.task, l.epoch));
    }
    let records = q.acceptances(j).await.unwrap();
    let got: Vec<(i64, i64)> = records.iter().map(|a| (a.task, a.epoch)).collect();
    tasks.sort_unstable();
    assert_eq!(got, tasks, "one record per tile, none twice");
    assert!(
        records
            .iter()
            .all(|a| a.worker == "w" && a.accepted_at == 5.0)
    );
    assert!(records.iter().any(|a| a.replica == "r2"));
}

async fn the_last_tile_claims_the_frame_and_a_lapsed_claim_is_taken_over(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(2, TileSplit::Frame)).await;
    let first = lease(q, "w", 0.0, 10.0).await.unwrap();
    let by = Acceptor {
        replica: "r1",
        now: 100.0,
    };
    assert!(
        q.accept_tile(first.task, first.epoch, &report(), by)
            .await
            .unwrap()
            .accepted
            .frame_complete
    );
    // r1 holds the claim: no sweep takes the frame while it is live.
    assert!(
        q.claim_pending_frames("r2", 110.0, false)
            .await
            .unwrap()
            .is_empty()
    );
    // r1 died: once its claim lapses, exactly one sweep takes it over.
    let late = 100.0 + ASSEMBLY_CLAIM_SECONDS + 1.0;
    let taken = q.claim_pending_frames("r2", late, false).await.unwrap();
    assert_eq!(
        taken,
        vec![PendingFrame {
            job: j,
            frame: first.frame,
            size: (100, 60),
            generation: 0,
        }]
    );
    assert!(
        q.claim_pending_frames("r3", late, false)
            .await
            .unwrap()
            .is_empty()
    );
    q.mark_written(j, first.frame, 0).await.unwrap();
    let much_later = late + 10.0 * ASSEMBLY_CLAIM_SECONDS;
    assert!(
        q.claim_pending_frames("r3", much_later, false)
            .await
            .unwrap()
            .is_empty(),
        "a written frame is never pending"
    );
    assert_eq!(q.job(j).await.unwrap().frames_done, 1);
}

async fn recent_tiles_and_workers_are_counted_from_the_store(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(5, TileSplit::Frame)).await;
    for i in 0..5 {
        let l = lease(q, "w", 0.0, 10.0).await.unwrap();
        let by = Acceptor {
            replica: "r",
            now: 100.0 + f64::from(i) * 0.5,
        };
        q.accept_tile(l.task, l.epoch, &report(), by).await.unwrap();
    }
    let rate = q.tiles_per_second(j, 102.0).await.unwrap();
    assert!((rate - 2.0).abs() < 1e-9, "{rate}");
    assert_eq!(q.tiles_per_second(j, 500.0).await.unwrap(), 0.0);
    q.worker_seen(w("a"), 100.0).await.unwrap();
    q.worker_seen(
        WorkerId {
            build: "other",
            ..w("b")
        },
        100.0,
    )
    .await
    .unwrap();
    q.worker_seen(w("old"), 10.0).await.unwrap();
    let recent = q.recent_workers(101.0).await.unwrap();
    let names: Vec<&str> = recent.iter().map(|w| w.name.as_str()).collect();
    assert_eq!(names, ["a", "b"], "old is not recent");
    let b = WorkerBuilds::of(&recent, Some(BUILD), &[]);
    assert_eq!((b.compatible, b.other), (1, 1));
    assert_eq!(WorkerBuilds::of(&recent, None, &[]).compatible, 2);
}

async fn concurrent_leases_never_hand_out_a_task_twice(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(40, TileSplit::Frame)).await;
    let mut workers = Vec::new();
    for i in 0..8 {
        let q = q.clone();
        workers.push(tokio::spawn(async move {
            let name = format!("w{i}");
            let mut got = Vec::new();
            while let Some(l) = q.lease(w(&name), 0.0, 60.0).await.unwrap().task() {
                got.push(l.task);
                q.accept_tile(l.task, l.epoch, &report(), REPLICA)
                    .await
                    .unwrap();
            }
            got
        }));
    }
    let mut all = Vec::new();
    for h in workers {
        all.extend(h.await.unwrap());
    }
    all.sort_unstable();
    let len = all.len();
    all.dedup();
    assert_eq!((len, all.len()), (40, 40), "every task once");
    assert_eq!(q.job(j).await.unwrap().tasks.done, 40);
}

async fn freed_tasks_wake_a_waiter_of_any_store_on_the_database(db: Db) {
    let a = db.open().await;
    // Another replica on the same database (SQLite has one coordinator).
    let b = if a.kind() == "postgres" {
        db.open().await
    } else {
        a.clone()
    };
    // Let b's LISTEN connection start, and take the wake-up it gives on
    // connecting, so that only the job's announcement can wake the wait.
    tokio::time::sleep(Duration::from_millis(300)).await;
    let _ = tokio::time::timeout(Duration::from_millis(20), b.waiters().wait()).await;
    let wait = b.waiters().wait();
    tokio::pin!(wait);
    wait.as_mut().enable();
    create(&*a, &job(1, TileSplit::Frame)).await;
    tokio::time::timeout(Duration::from_secs(5), wait)
        .await
        .expect("a job queued on one replica wakes a waiter on the other");
}

async fn a_database_newer_than_the_binary_is_refused(db: Db) {
    let q = db.open().await;
    drop(q);
    let future = schema::SCHEMA_VERSION + 5;
    let mark = format!("INSERT INTO dusk_schema VALUES ({future}, {future}, 0)");
    if let Some(path) = db.url.strip_prefix("sqlite:") {
        rusqlite::Connection::open(path)
            .unwrap()
            .execute_batch(&mark)
            .unwrap();
    } else {
        let (client, connection) = tokio_postgres::connect(&db.url, tokio_postgres::NoTls)
            .await
            .unwrap();
        tokio::spawn(connection);
        client.batch_execute(&mark).await.unwrap();
    }
    let e = open(&db.url).await.unwrap_err();
    assert!(e.to_string().contains("upgrade dusk-coordinator"), "{e}");
}

async fn a_big_job_is_queued_whole(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let big = NewJob {
        width: 1024,
        height: 1024,
        ..job(300, TileSplit::Tiles(32))
    };
    let j = create(q, &big).await;
    let r = q.job(j).await.unwrap();
    assert_eq!((r.frames_total, r.tasks.queued), (300, 300 * 32 * 32));
    assert_eq!(lease(q, "w", 0.0, 10.0).await.unwrap().frame, 0);
}

async fn a_snapshot_copies_into_another_store_exactly(db: Db) {
    // An embedded farm with some history: tiles accepted, a failure, an
    // open lease, a deleted job (whose id must never be given again).
    let source = sqlite_db().open().await;
    let src = &*source;
    let a = create(src, &job(2, TileSplit::Tiles(50))).await;
    let first = lease(src, "w", 0.0, 10.0).await.unwrap();
    complete(src, first.task, first.epoch).await.unwrap();
    let failed = lease(src, "w", 0.0, 10.0).await.unwrap();
    src.fail(failed.task, failed.epoch, "w", "out of memory")
        .await
        .unwrap();
    let open_lease = lease(src, "v", 0.0, 1e9).await.unwrap();
    let gone = create(src, &job(1, TileSplit::Frame)).await;
    src.delete(gone).await.unwrap();
    let b = create(
        src,
        &NewJob {
            overrides: Some(r#"{"aa":1}"#.into()),
            priority: 1,
            ..job(3, TileSplit::Frame)
        },
    )
    .await;
    let written = lease(src, "w", 0.0, 10.0).await.unwrap();
    assert_eq!(written.job, b);
    complete(src, written.task, written.epoch).await.unwrap();
    src.mark_written(b, written.frame, 0).await.unwrap();
    let snapshot = src.export().await.unwrap();
    assert_eq!(snapshot.jobs.len(), 2);
    assert!(snapshot.frames.iter().any(|f| f.written_at.is_some()));

    let target = db.open().await;
    let counts = target.import(&snapshot).await.unwrap();
    assert_eq!((counts.copied, counts.present), (2, 0));
    let again = target.import(&snapshot).await.unwrap();
    assert_eq!(
        (again.copied, again.present),
        (0, 2),
        "a run again copies nothing"
    );
    let ids = [a, b].into();
    let copied = target.export().await.unwrap().only(&ids);
    assert_eq!(snapshot.first_difference(&copied), None);
    assert_eq!(copied.tasks, snapshot.tasks);
    assert_eq!(copied.failures.len(), 1, "not copied twice");

    // The copy carries on: the open lease is still good, ids go on past
    // the deleted job's.
    complete(&*target, open_lease.task, open_lease.epoch)
        .await
        .unwrap();
    let next = create(&*target, &job(1, TileSplit::Frame)).await;
    assert!(next > gone, "{next} > {gone}");
    let r = target.job(a).await.unwrap();
    assert_eq!((r.tasks.done, r.frames_total), (2, 2));
    assert_eq!(r.started, Some(0.0), "the dashboard's times are copied");
    assert_eq!(
        target.overrides(b).await.unwrap().as_deref(),
        Some(r#"{"aa":1}"#)
    );
}

async fn tiles_accepted_at_once_complete_their_frame_once(db: Db) {
    // Two stores on the database (two replicas; SQLite: one, shared).
    let a = db.open().await;
    let b = if a.kind() == "postgres" {
        db.open().await
    } else {
        a.clone()
    };
    let j = create(&*a, &job(4, TileSplit::Tiles(20))).await;
    let mut leases = Vec::new();
    while let Some(l) = lease(&*a, "w", 0.0, 60.0).await {
        leases.push(l);
    }
    assert_eq!(leases.len(), 4 * 15);
    let mut uploads = Vec::new();
    for (i, l) in leases.into_iter().enumerate() {
        let q = if i % 2 == 0 { a.clone() } else { b.clone() };
        uploads.push(tokio::spawn(async move {
            q.accept_tile(l.task, l.epoch, &report(), REPLICA)
                .await
                .unwrap()
                .accepted
        }));
    }
    let mut completed = Vec::new();
    for u in uploads {
        let accepted = u.await.unwrap();
        if accepted.frame_complete {
            completed.push(accepted.frame);
        }
    }
    completed.sort_unstable();
    assert_eq!(completed, [0, 1, 2, 3], "each frame completed exactly once");
    for f in a.frames(j, None, usize::MAX).await.unwrap() {
        assert_eq!(
            (f.tiles_done, f.error.variance, f.error.pixels),
            (15, 150, 60)
        );
    }
}

async fn a_job_goes_only_to_workers_with_every_tag_it_requires(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let big = vec!["big-memory".to_string(), "fast".to_string()];
    let j = create(
        q,
        &NewJob {
            requires: big.clone(),
            ..job(2, TileSplit::Frame)
        },
    )
    .await;
    assert_eq!(q.job(j).await.unwrap().requires, big);
    let some = ["fast".to_string()];
    let all = [
        "big-memory".to_string(),
        "fast".to_string(),
        "gpu".to_string(),
    ];
    let tagged = |name, tags| WorkerId { tags, ..w(name) };
    assert!(lease(q, "plain", 0.0, 10.0).await.is_none());
    assert!(
        q.lease(tagged("fast", &some), 0.0, 10.0)
            .await
            .unwrap()
            .task()
            .is_none()
    );
    let l = q
        .lease(tagged("big", &all), 0.0, 10.0)
        .await
        .unwrap()
        .task()
        .unwrap();
    assert_eq!(l.job, j);
    // A job with no requirements goes to any worker, tagged or not.
    let any = create(q, &job(1, TileSplit::Frame)).await;
    assert_eq!(
        q.lease(tagged("fast", &some), 0.0, 10.0)
            .await
            .unwrap()
            .task()
            .unwrap()
            .job,
        any
    );
    // Tags are kept with the workers.
    q.worker_seen(tagged("fast", &some), 5.0).await.unwrap();
    let seen = q.recent_workers(6.0).await.unwrap();
    assert_eq!(seen[0].tags, some);
    let builds = WorkerBuilds::of(&seen, Some(BUILD), &big);
    assert_eq!((builds.compatible, builds.untagged), (0, 1));
    assert_eq!(builds.missing, ["big-memory"]);
}

/// A one-frame job whose only tile replica r1 accepted at 100, so that
/// r1 holds the claim on the frame's assembly until 130.
async fn accepted_by_r1(q: &dyn Store) -> i64 {
    let j = create(q, &job(1, TileSplit::Frame)).await;
    let l = lease(q, "w", 0.0, 10.0).await.unwrap();
    let by = Acceptor {
        replica: "r1",
        now: 100.0,
    };
    q.accept_tile(l.task, l.epoch, &report(), by).await.unwrap();
    j
}

async fn a_restarted_replica_takes_back_its_own_claims_at_once(db: Db) {
    let j = {
        let q = db.open().await;
        accepted_by_r1(&*q).await
        // r1 dies here, holding the frame's claim until 130.
    };
    let q = db.open().await;
    if q.kind() == "postgres" {
        // (An embedded store has one coordinator: its claims end at open.)
        let others = q.claim_pending_frames("r2", 110.0, true).await.unwrap();
        assert!(
            others.is_empty(),
            "another replica waits for the claim to lapse"
        );
    }
    let back = q.claim_pending_frames("r1", 110.0, true).await.unwrap();
    assert_eq!(
        back.iter().map(|p| p.job).collect::<Vec<_>>(),
        [j],
        "r1 restarted"
    );
}

async fn a_command_beside_a_running_coordinator_leaves_its_claims(db: Db) {
    let q = db.open().await;
    let j = accepted_by_r1(&*q).await;
    // r1 is assembling the frame (its claim lasts until 130) when an
    // operator issues a token: the command opens the store beside it.
    let beside = open_beside(&db.url).await.unwrap();
    beside.credentials().await.unwrap();
    drop(beside);
    assert!(
        q.claim_pending_frames("r2", 110.0, false)
            .await
            .unwrap()
            .is_empty(),
        "the running coordinator's claim stands"
    );
    // The coordinator restarting takes it back at once, as before.
    drop(q);
    let q = db.open().await;
    let back = q.claim_pending_frames("r1", 110.0, true).await.unwrap();
    assert_eq!(back.iter().map(|p| p.job).collect::<Vec<_>>(), [j]);
}

/// A worker that names its host and obeys drain answers.
fn current(name: &str) -> WorkerId<'_> {
    WorkerId {
        host: Some("render-7"),
        drains: true,
        ..w(name)
    }
}

async fn workers_are_listed_with_their_task_and_counts_in_pages(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let j = create(q, &job(2, TileSplit::Tiles(40))).await;
    for name in ["b", "a", "c"] {
        q.worker_seen(current(name), 100.0).await.unwrap();
    }
    // a renders two tiles (1 s each, as `report` says), b fails one.
    for _ in 0..2 {
        let l = q
            .lease(current("a"), 100.0, 30.0)
            .await
            .unwrap()
            .task()
            .unwrap();
        let by = Acceptor {
            replica: "r1",
            now: 101.0,
        };
        q.accept_tile(l.task, l.epoch, &report(), by).await.unwrap();
    }
    let l = q
        .lease(current("b"), 102.0, 30.0)
        .await
        .unwrap()
        .task()
        .unwrap();
    q.fail(l.task, l.epoch, "b", "boom").await.unwrap();
    let held = q
        .lease(current("a"), 103.0, 30.0)
        .await
        .unwrap()
        .task()
        .unwrap();
    assert!(
        !q.heartbeat(held.task, held.epoch, 110.0, 30.0)
            .await
            .unwrap()
    );

    let first = q
        .workers(
            Page {
                after: None,
                limit: 2,
            },
            111.0,
        )
        .await
        .unwrap();
    let names: Vec<&str> = first.iter().map(|w| w.name.as_str()).collect();
    assert_eq!(names, ["a", "b"]);
    let rest = q
        .workers(
            Page {
                after: Some("b"),
                limit: 2,
            },
            111.0,
        )
        .await
        .unwrap();
    assert_eq!(rest.len(), 1);
    assert_eq!(rest[0].name, "c");

    let a = &first[0];
    assert_eq!(a.host.as_deref(), Some("render-7"));
    assert_eq!((a.tiles_done, a.failures), (2, 0));
    assert_eq!(a.recent_tiles, 2);
    assert_eq!(a.recent_seconds_per_tile, Some(1.0));
    let task = a.task.expect("a holds a lease");
    assert_eq!(
        (task.task, task.job, task.frame),
        (held.task, j, held.frame)
    );
    assert_eq!(task.rect, held.rect);
    let split = TileSplit::Tiles(40);
    let index = split
        .tiles(100, 60)
        .iter()
        .position(|r| *r == held.rect)
        .unwrap();
    assert_eq!(task.tile as usize, index);
    assert_eq!(task.since, Some(103.0));
    assert_eq!(task.lease_expires, 140.0);
    assert_eq!(a.heard(30.0), 110.0, "its heartbeat");
    assert_eq!(a.state(111.0, 30.0), WorkerState::Rendering);
    let b = &first[1];
    assert_eq!((b.tiles_done, b.failures), (0, 1));
    assert_eq!(b.recent_seconds_per_tile, None);
    assert!(b.task.is_none());
    assert_eq!(b.state(111.0, 30.0), WorkerState::Idle);
    assert_eq!(b.state(200.0, 30.0), WorkerState::Offline);
    // An hour on, the mean has no tiles; the counts stay.
    let later = q.worker("a", 4000.0).await.unwrap().unwrap();
    assert_eq!(
        (later.recent_tiles, later.recent_seconds_per_tile),
        (0, None)
    );
    assert_eq!(later.tiles_done, 2);
    assert!(later.task.is_none(), "its lease has expired");
    assert!(q.worker("nobody", 111.0).await.unwrap().is_none());
}

async fn a_worker_asked_to_drain_is_told_so_and_then_shown_offline(db: Db) {
    let q = db.open().await;
    let q = &*q;
    create(q, &job(3, TileSplit::Frame)).await;
    q.worker_seen(current("d"), 10.0).await.unwrap();
    q.worker_seen(w("old"), 10.0).await.unwrap();
    let l = q
        .lease(current("d"), 10.0, 30.0)
        .await
        .unwrap()
        .task()
        .unwrap();
    assert!(matches!(
        q.request_drain("nobody", 11.0).await,
        Err(StoreError::NoSuchWorker(_))
    ));
    q.request_drain("d", 11.0).await.unwrap();
    q.request_drain("d", 12.0).await.unwrap();
    let d = q.worker("d", 12.0).await.unwrap().unwrap();
    assert_eq!(d.drain_requested, Some(11.0), "the first ask's time");
    assert_eq!(d.state(12.0, 30.0), WorkerState::Draining);
    // The heartbeat says so; the task in hand is finished and accepted.
    assert!(q.heartbeat(l.task, l.epoch, 13.0, 30.0).await.unwrap());
    complete(q, l.task, l.epoch).await.unwrap();
    // Its next lease request gets the drain, not a task, and delivers it.
    q.worker_seen(current("d"), 14.0).await.unwrap();
    assert_eq!(
        q.lease(current("d"), 14.0, 30.0).await.unwrap(),
        Leased::Drain
    );
    let d = q.worker("d", 15.0).await.unwrap().unwrap();
    assert_eq!((d.drain_requested, d.drained), (None, Some(14.0)));
    assert_eq!(d.state(15.0, 30.0), WorkerState::Offline);
    // Started again under the same name, it works as before.
    q.worker_seen(current("d"), 20.0).await.unwrap();
    assert!(
        q.lease(current("d"), 20.0, 30.0)
            .await
            .unwrap()
            .task()
            .is_some()
    );
    let d = q.worker("d", 21.0).await.unwrap().unwrap();
    assert_eq!(d.state(21.0, 30.0), WorkerState::Rendering);
    // A worker that does not obey drain answers is never sent one.
    q.request_drain("old", 22.0).await.unwrap();
    assert!(lease(q, "old", 22.0, 30.0).await.is_some());
}

async fn every_lease_leaves_an_attempt_with_its_outcome_and_log(db: Db) {
    let q = db.open().await;
    let id = create(&*q, &job(1, TileSplit::Tiles(50))).await; // 2×2 tiles
    let lease = |worker: &'static str, now: f64| {
        let q = Arc::clone(&q);
        async move { q.lease(w(worker), now, 10.0).await.unwrap().task().unwrap() }
    };
    // Tile 0: fails on a, then done on b, with logs.
    let a = lease("a", 1.0).await;
    q.fail_with_log(
        a.task,
        a.epoch,
        "a",
        ("boom", Some("rays: 12 primary")),
        2.0,
    )
    .await
    .unwrap();
    // Then a (which takes the task it failed last) has one released and
    // one lapse (its lease ends at 13).
    let c = lease("a", 3.0).await;
    let d = lease("a", 3.0).await;
    assert_ne!(c.task, a.task);
    assert_ne!(c.task, d.task);
    q.release(c.task, c.epoch, 4.0).await.unwrap();
    q.expire(20.0).await.unwrap();
    // The failed task goes to another worker, then every task runs again.
    let mut done = Vec::new();
    while let Some(l) = q.lease(w("b"), 21.0, 10.0).await.unwrap().task() {
        done.push(l);
    }
    assert_eq!(done.len(), 4);
    let running = done.pop().unwrap();
    for l in &done {
        let mut r = report();
        r.log = Some(format!("tile {}", l.task));
        q.accept_tile(
            l.task,
            l.epoch,
            &r,
            Acceptor {
                replica: "r",
                now: 22.0,
            },
        )
        .await
        .unwrap();
    }

    let tasks = q.attempts(id, 0).await.unwrap();
    assert_eq!(tasks.len(), 4);
    assert_eq!(
        tasks.iter().map(|t| t.index).collect::<Vec<_>>(),
        [0, 1, 2, 3]
    );
    // Row-major from the top left.
    assert_eq!(tasks[0].rect, [0, 0, 50, 50]);
    assert_eq!(tasks[1].rect, [50, 0, 50, 50]);
    assert_eq!(tasks[2].rect[1], 50);
    let of = |task: i64| tasks.iter().find(|t| t.task == task).unwrap();
    let outcomes = |task: i64| {
        of(task)
            .attempts
            .iter()
            .map(|a| (a.worker.as_str(), a.outcome))
            .collect::<Vec<_>>()
    };
    assert_eq!(outcomes(a.task)[0], ("a", Outcome::Failed));
    let failed = &of(a.task).attempts[0];
    assert_eq!((failed.started, failed.ended), (1.0, Some(2.0)));
    assert_eq!(failed.message.as_deref(), Some("boom"));
    assert_eq!(failed.log.as_deref(), Some("rays: 12 primary"));
    assert_eq!(of(a.task).failures, 1);
    assert_eq!(outcomes(c.task)[0], ("a", Outcome::Released));
    assert_eq!(of(c.task).attempts[0].ended, Some(4.0));
    assert_eq!(outcomes(d.task)[0], ("a", Outcome::Lapsed));
    assert_eq!(of(d.task).attempts[0].ended, Some(20.0));
    for l in &done {
        let last = of(l.task).attempts.last().unwrap();
        assert_eq!((last.worker.as_str(), last.outcome), ("b", Outcome::Done));
        assert_eq!(last.log, Some(format!("tile {}", l.task)));
        assert_eq!(last.epoch, l.epoch);
    }
    let live = of(running.task).attempts.last().unwrap();
    assert_eq!((live.outcome, live.ended), (Outcome::Running, None));

    // Cancelling closes the live attempt as cancelled.
    q.cancel(id).await.unwrap();
    let tasks = q.attempts(id, 0).await.unwrap();
    let cancelled = tasks.iter().find(|t| t.task == running.task).unwrap();
    assert_eq!(
        cancelled.attempts.last().unwrap().outcome,
        Outcome::Cancelled
    );
    assert!(cancelled.attempts.last().unwrap().ended.is_some());
    assert!(q.attempts(id, 7).await.unwrap().is_empty());
}

/// Leases and accepts every task `worker` can get; the last accepted
/// frame's claim goes to replica `r`.
async fn render_all(q: &dyn Store, worker: &str, now: f64) -> usize {
    let mut n = 0;
    while let Some(l) = q.lease(w(worker), now, 10.0).await.unwrap().task() {
        q.accept_tile(l.task, l.epoch, &report(), Acceptor { replica: "r", now })
            .await
            .unwrap();
        n += 1;
    }
    n
}

async fn a_requeued_frame_renders_again_under_a_new_generation(db: Db) {
    let q = db.open().await;
    let j = create(&*q, &job(3, TileSplit::Tiles(50))).await;
    assert_eq!(render_all(&*q, "a", 1.0).await, 12);
    for f in 0..3 {
        q.mark_written(j, f, 0).await.unwrap();
    }
    assert_eq!(q.job(j).await.unwrap().state, "done");

    assert!(matches!(
        q.requeue(j, &[1, 9], 2.0).await,
        Err(StoreError::NoSuchFrame { frame: 9, .. })
    ));
    assert_eq!(
        q.frame(j, 1).await.unwrap().unwrap().generation,
        0,
        "nothing changed"
    );
    assert_eq!(q.requeue(j, &[1], 2.0).await.unwrap(), 4);
    let record = q.job(j).await.unwrap();
    assert_eq!(
        (
            record.state.as_str(),
            record.tasks.queued,
            record.frames_done
        ),
        ("running", 4, 2)
    );
    let f = q.frame(j, 1).await.unwrap().unwrap();
    assert_eq!(
        (f.generation, f.written, f.written_generation),
        (1, false, Some(0))
    );
    assert_eq!((f.tiles_done, f.error.pixels), (0, 0));

    // Rendered again: the frame's claim is of generation 1, a late finish
    // of generation 0 changes nothing, and generation 1 ends the job.
    assert_eq!(render_all(&*q, "b", 30.0).await, 4);
    let pending = q.claim_pending_frames("s", 100.0, false).await.unwrap();
    assert_eq!(
        pending
            .iter()
            .map(|p| (p.frame, p.generation))
            .collect::<Vec<_>>(),
        [(1, 1)]
    );
    q.mark_written(j, 1, 0).await.unwrap();
    assert!(!q.frame(j, 1).await.unwrap().unwrap().written);
    assert_eq!(q.job(j).await.unwrap().state, "running");
    q.mark_written(j, 1, 1).await.unwrap();
    let f = q.frame(j, 1).await.unwrap().unwrap();
    assert_eq!((f.written, f.written_generation), (true, Some(1)));
    assert_eq!(q.job(j).await.unwrap().state, "done");

    // A failed job: requeueing the failed frame lets it finish done; a
    // failed job whose requeued frame is done but another still failed
    // ends failed again.
    let k = create(&*q, &job(2, TileSplit::Frame)).await;
    for worker in ["x", "y", "z"] {
        let l = q
            .lease(w(worker), 200.0, 10.0)
            .await
            .unwrap()
            .task()
            .unwrap();
        assert_eq!(l.frame, 0);
        q.fail(l.task, l.epoch, worker, "bad").await.unwrap();
    }
    assert_eq!(q.job(k).await.unwrap().state, "failed");
    q.requeue(k, &[1], 201.0).await.unwrap();
    assert_eq!(render_all(&*q, "b", 202.0).await, 1);
    q.mark_written(k, 1, 1).await.unwrap();
    let again = q.job(k).await.unwrap();
    assert_eq!(again.state, "failed");
    assert!(again.error.unwrap().contains("bad"));
    q.requeue(k, &[0], 203.0).await.unwrap();
    assert_eq!(render_all(&*q, "b", 204.0).await, 1);
    q.mark_written(k, 0, 1).await.unwrap();
    let done = q.job(k).await.unwrap();
    assert_eq!((done.state.as_str(), done.error), ("done", None));
}

async fn jobs_are_listed_newest_first_in_pages_with_their_rates(db: Db) {
    let q = db.open().await;
    let ids = [
        create(&*q, &job(1, TileSplit::Tiles(50))).await,
        create(&*q, &job(1, TileSplit::Frame)).await,
        create(&*q, &job(2, TileSplit::Frame)).await,
    ];
    let page = |before, limit| {
        let q = Arc::clone(&q);
        async move {
            q.jobs(before, limit)
                .await
                .unwrap()
                .iter()
                .map(|j| (j.id, j.tasks.queued))
                .collect::<Vec<_>>()
        }
    };
    assert_eq!(page(None, 2).await, [(ids[2], 2), (ids[1], 1)]);
    assert_eq!(page(Some(ids[1]), 2).await, [(ids[0], 4)]);
    assert!(page(Some(ids[0]), 2).await.is_empty());
    // Two tiles of the oldest job accepted: the batch's rates equal each
    // job's own.
    for now in [10.0, 12.0] {
        let l = q.lease(w("a"), now, 10.0).await.unwrap().task().unwrap();
        assert_eq!(l.job, ids[0], "equal priorities: the oldest job first");
        q.accept_tile(l.task, l.epoch, &report(), Acceptor { replica: "r", now })
            .await
            .unwrap();
    }
    let rates = q.tiles_per_second_of(&ids, 13.0).await.unwrap();
    assert!(
        rates[0] > 0.0 && rates[1] == 0.0 && rates[2] == 0.0,
        "{rates:?}"
    );
    for (id, rate) in ids.iter().zip(&rates) {
        assert_eq!(*rate, q.tiles_per_second(*id, 13.0).await.unwrap());
    }
}

mod checks;
mod counts;
mod credentials;
mod dashboard;
mod deliveries;
mod live;
