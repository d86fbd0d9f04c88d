//! A job's counts (schema 13: the `job_counts` table, kept by triggers),
//! on both stores: after every kind of change a job goes through they
//! equal a fresh `COUNT(*)` of its tasks and frames, so a missing or
//! wrong trigger fails here; and the migration counts the jobs a
//! database already has.

use super::*;

on_both_stores!(
    a_jobs_counts_follow_every_change_it_goes_through,
    the_migration_counts_the_jobs_already_there,
);

/// The counts as `[queued, leased, done, failed, cancelled, frames,
/// frames written]`.
type Counts = [i64; 7];

/// Runs `sql`, a query of one row of integers, straight on the store's
/// database (no store method: what it counts must not depend on them).
async fn ints(db: &Db, sql: &str) -> Vec<i64> {
    if let Some(path) = db.url.strip_prefix("sqlite:") {
        let c = rusqlite::Connection::open(path).unwrap();
        let mut q = c.prepare(sql).unwrap();
        let n = q.column_count();
        q.query_row([], |r| (0..n).map(|i| r.get(i)).collect())
            .unwrap()
    } else {
        let client = connect(db).await;
        let row = client.query_one(sql, &[]).await.unwrap();
        (0..row.len()).map(|i| row.get(i)).collect()
    }
}

/// Runs `sqlite` or `postgres`, statements, on the store's database.
async fn execute(db: &Db, sqlite: &str, postgres: &str) {
    if let Some(path) = db.url.strip_prefix("sqlite:") {
        let c = rusqlite::Connection::open(path).unwrap();
        c.pragma_update(None, "foreign_keys", "ON").unwrap();
        c.execute_batch(sqlite).unwrap();
    } else {
        connect(db).await.batch_execute(postgres).await.unwrap();
    }
}

async fn connect(db: &Db) -> tokio_postgres::Client {
    let (client, connection) = tokio_postgres::connect(&db.url, tokio_postgres::NoTls)
        .await
        .unwrap();
    tokio::spawn(connection);
    client
}

/// Tasks by state and frames (all, written) where `filter` holds (`job_id
/// = 7`, `1 = 1`), counted afresh: the same SQL on both stores.
fn recount_sql(filter: &str) -> String {
    let tasks = |state: &str| format!("(SELECT COUNT(*) FROM tasks WHERE {filter} AND {state})");
    let columns = [
        tasks("state = 'queued'"),
        tasks("state = 'leased'"),
        tasks("state = 'done'"),
        tasks("state NOT IN ('queued', 'leased', 'done', 'cancelled')"),
        tasks("state = 'cancelled'"),
        format!("(SELECT COUNT(*) FROM frames WHERE {filter})"),
        format!(
            "(SELECT COUNT(*) FROM frames WHERE {filter} AND CASE WHEN written THEN 1 ELSE 0 END = 1)"
        ),
    ];
    format!("SELECT {}", columns.join(", "))
}

async fn recount(db: &Db, filter: &str) -> Counts {
    ints(db, &recount_sql(filter)).await.try_into().unwrap()
}

fn counts_of(r: &JobRecord) -> Counts {
    let t = &r.tasks;
    [
        t.queued,
        t.leased,
        t.done,
        t.failed,
        t.cancelled,
        r.frames_total,
        r.frames_done,
    ]
}

/// Asserts that what the store reports of `job` (its view, its line in
/// the job list) and of the farm (task totals, the overview) equals a
/// fresh count, after `step`.
async fn assert_counted(q: &dyn Store, db: &Db, job: i64, step: &str) {
    let fresh = recount(db, &format!("job_id = {job}")).await;
    let record = q.job(job).await.unwrap();
    assert_eq!(counts_of(&record), fresh, "the job's view after {step}");
    let listed = q.jobs(None, 10).await.unwrap();
    let listed = listed.iter().find(|r| r.id == job).unwrap();
    assert_eq!(counts_of(listed), fresh, "the job list after {step}");

    let farm = recount(db, "1 = 1").await;
    let (totals, _) = q.task_totals().await.unwrap();
    assert_eq!(
        [
            totals.queued,
            totals.leased,
            totals.done,
            totals.failed,
            totals.cancelled
        ],
        farm[..5],
        "the farm's task totals after {step}"
    );
    let overview = q.farm(0.0, 30.0).await.unwrap();
    assert_eq!(
        (overview.queued, overview.leased),
        (farm[0], farm[1]),
        "the farm overview after {step}"
    );
}

/// Leases a task of the job for worker `who` at time 0, for 10 s.
async fn take(q: &dyn Store, who: &str) -> Lease {
    lease(q, who, 0.0, 10.0).await.expect("a task to lease")
}

async fn a_jobs_counts_follow_every_change_it_goes_through(db: Db) {
    let q = db.open().await;
    let q = &*q;
    // Another job, left alone, must not count in the first's.
    let other = create(q, &job(2, TileSplit::Frame)).await;
    q.pause(other).await.unwrap();
    let shot = NewJob {
        max_attempts: 2,
        ..job(3, TileSplit::Tiles(50)) // 4 tiles a frame
    };
    let j = create(q, &shot).await;
    assert_counted(q, &db, j, "submit").await;
    assert_eq!(q.job(j).await.unwrap().tasks.queued, 12);

    let a = take(q, "a").await;
    take(q, "b").await;
    assert_counted(q, &db, j, "two leases").await;
    q.heartbeat(a.task, a.epoch, 1.0, 10.0).await.unwrap();
    assert_counted(q, &db, j, "a heartbeat").await;
    assert_eq!(q.expire(100.0).await.unwrap(), 2);
    assert_counted(q, &db, j, "their expiry").await;

    // The first frame's four tiles, done, and the frame written (claimed
    // by another replica once the first's claim lapsed).
    for _ in 0..4 {
        let l = take(q, "a").await;
        complete(q, l.task, l.epoch).await.unwrap();
    }
    assert_counted(q, &db, j, "four tiles done").await;
    let pending = q.claim_pending_frames("r2", 1.0e6, false).await.unwrap();
    assert_eq!(pending.len(), 1);
    let first = &pending[0];
    q.mark_written(j, first.frame, first.generation)
        .await
        .unwrap();
    assert_counted(q, &db, j, "a frame written").await;

    let l = take(q, "a").await;
    q.fail(l.task, l.epoch, "a", "boom").await.unwrap();
    assert_counted(q, &db, j, "a failure that retries").await;
    let l = take(q, "b").await;
    q.release(l.task, l.epoch, 0.0).await.unwrap();
    assert_counted(q, &db, j, "a release").await;

    take(q, "a").await;
    q.cancel(j).await.unwrap();
    assert_counted(q, &db, j, "cancel").await;
    q.retry(j).await.unwrap();
    assert_counted(q, &db, j, "retry of the cancelled job").await;

    // A task that fails its two attempts (a worker's failed task goes
    // to another first) fails the job.
    let mut failed = Vec::new();
    for who in ["a", "b"] {
        let l = take(q, who).await;
        q.fail(l.task, l.epoch, who, "boom").await.unwrap();
        failed.push(l.task);
    }
    assert_eq!(failed[0], failed[1]);
    assert_eq!(q.job(j).await.unwrap().state, "failed");
    assert_counted(q, &db, j, "a task failed").await;
    assert_eq!(q.job(j).await.unwrap().tasks.failed, 1);
    q.retry(j).await.unwrap();
    assert_counted(q, &db, j, "retry of the failed job").await;

    // The written frame rendered again: its tasks queued, unwritten.
    q.requeue(j, &[first.frame], 0.0).await.unwrap();
    assert_counted(q, &db, j, "requeue").await;
    assert_eq!(q.job(j).await.unwrap().frames_done, 0);

    // Rows deleted by no method of the store (an older binary, a repair
    // by hand) are counted too.
    execute(
        &db,
        &format!(
            "DELETE FROM tasks WHERE id = (SELECT MAX(id) FROM tasks WHERE job_id = {j});
             DELETE FROM frames WHERE job_id = {j} AND frame = (SELECT MAX(frame) FROM frames WHERE job_id = {j});"
        ),
        &format!(
            "DELETE FROM tasks WHERE id = (SELECT MAX(id) FROM tasks WHERE job_id = {j});
             DELETE FROM frames WHERE job_id = {j} AND frame = (SELECT MAX(frame) FROM frames WHERE job_id = {j});"
        ),
    )
    .await;
    assert_counted(q, &db, j, "a task and a frame deleted").await;

    q.delete(j).await.unwrap();
    let left = ints(
        &db,
        &format!("SELECT COUNT(*) FROM job_counts WHERE job_id = {j}"),
    )
    .await;
    assert_eq!(left, [0], "a deleted job's counts go with it");
    assert_counted(q, &db, other, "the other job's, after the delete").await;
    assert_eq!(q.job(other).await.unwrap().tasks.queued, 2);
}

/// Undoes migration 13 on a database, as if it had stopped at schema 12.
async fn back_to_schema_12(db: &Db) {
    execute(
        db,
        "DROP TRIGGER job_counts_open; DROP TRIGGER job_counts_task_inserted;
         DROP TRIGGER job_counts_task_moved; DROP TRIGGER job_counts_task_deleted;
         DROP TRIGGER job_counts_frame_inserted; DROP TRIGGER job_counts_frame_written;
         DROP TRIGGER job_counts_frame_deleted; DROP TABLE job_counts;
         DROP INDEX frames_suspect; DELETE FROM dusk_schema WHERE version = 13;",
        "DROP TABLE job_counts CASCADE;
         DROP FUNCTION job_counts_open, job_counts_tasks_inserted, job_counts_tasks_updated,
            job_counts_tasks_deleted, job_counts_frames_inserted, job_counts_frames_deleted,
            job_counts_frame_written CASCADE;
         DROP INDEX frames_suspect; DELETE FROM dusk_schema WHERE version = 13;",
    )
    .await;
}

async fn the_migration_counts_the_jobs_already_there(db: Db) {
    assert_eq!(schema::SCHEMA_VERSION, 13, "this case undoes migration 13");
    let q = db.open().await;
    let (j, k) = (
        create(&*q, &job(3, TileSplit::Tiles(50))).await,
        create(&*q, &job(2, TileSplit::Frame)).await,
    );
    for _ in 0..4 {
        let l = take(&*q, "a").await;
        complete(&*q, l.task, l.epoch).await.unwrap();
    }
    let pending = q.claim_pending_frames("r2", 1.0e6, false).await.unwrap();
    q.mark_written(j, pending[0].frame, pending[0].generation)
        .await
        .unwrap();
    take(&*q, "a").await;
    q.cancel(k).await.unwrap();
    drop(q);

    back_to_schema_12(&db).await;
    // What a schema-12 binary would do meanwhile, uncounted.
    execute(
        &db,
        &format!("UPDATE tasks SET state = 'failed' WHERE id = (SELECT MIN(id) FROM tasks WHERE job_id = {k})"),
        &format!("UPDATE tasks SET state = 'failed' WHERE id = (SELECT MIN(id) FROM tasks WHERE job_id = {k})"),
    )
    .await;

    let q = db.open().await; // migrates to 12 again
    for id in [j, k] {
        let fresh = recount(&db, &format!("job_id = {id}")).await;
        assert_eq!(counts_of(&q.job(id).await.unwrap()), fresh, "job {id}");
    }
    let r = q.job(j).await.unwrap();
    assert_eq!((r.tasks.done, r.tasks.leased, r.frames_done), (4, 1, 1));
    assert_eq!(q.job(k).await.unwrap().tasks.failed, 1);
    // And the triggers are back.
    let l = take(&*q, "b").await;
    complete(&*q, l.task, l.epoch).await.unwrap();
    assert_counted(&*q, &db, j, "a tile done after the migration").await;
}
