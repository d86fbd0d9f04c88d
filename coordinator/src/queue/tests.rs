//! Queue behaviour: ordering, leases and fencing, failures, durability.

use super::*;

fn job(frames: u32, split: TileSplit) -> NewJob {
    NewJob {
        name: "shot".into(),
        priority: 0,
        frames: (0..frames).collect(),
        width: 100,
        height: 60,
        split,
        max_attempts: 3,
    }
}

#[test]
fn tiles_cover_the_frame_unevenly_at_the_edges() {
    let t = tiles(100, 60, TileSplit::Tiles(32));
    assert_eq!(t.len(), 4 * 2);
    assert_eq!(t[3], [96, 0, 4, 32]);
    assert_eq!(t[7], [96, 32, 4, 28]);
    let area: u32 = t.iter().map(|[_, _, w, h]| w * h).sum();
    assert_eq!(area, 6000);
    assert_eq!(tiles(100, 60, TileSplit::Frame), vec![[0, 0, 100, 60]]);
}

#[test]
fn frames_are_handed_out_preview_first_then_by_priority() {
    let mut q = Queue::in_memory().unwrap();
    let a = q.create_job(&job(9, TileSplit::Frame)).unwrap();
    let frames: Vec<u32> = (0..4)
        .map(|_| q.lease("w", 0.0, 10.0).unwrap().unwrap().frame)
        .collect();
    assert_eq!(frames, [0, 8, 4, 2]);
    // A higher-priority job jumps the queue; raising the first puts it back in front.
    let b = q
        .create_job(&NewJob {
            priority: 5,
            ..job(3, TileSplit::Frame)
        })
        .unwrap();
    assert_eq!(q.lease("w", 0.0, 10.0).unwrap().unwrap().job, b);
    q.set_priority(a, 9).unwrap();
    assert_eq!(q.lease("w", 0.0, 10.0).unwrap().unwrap().job, a);
}

#[test]
fn stale_epochs_are_refused_and_nothing_is_accepted_twice() {
    let mut q = Queue::in_memory().unwrap();
    let j = q.create_job(&job(1, TileSplit::Frame)).unwrap();
    let first = q.lease("slow", 0.0, 5.0).unwrap().unwrap();
    // The lease expires; the task goes to another worker with a new epoch.
    let second = q.lease("fast", 6.0, 5.0).unwrap().unwrap();
    assert_eq!((second.task, second.epoch), (first.task, first.epoch + 1));
    assert!(matches!(
        q.heartbeat(first.task, first.epoch, 6.5, 5.0),
        Err(QueueError::Stale { .. })
    ));
    assert!(matches!(
        q.complete(first.task, first.epoch),
        Err(QueueError::Stale { .. })
    ));
    q.complete(second.task, second.epoch).unwrap();
    assert!(
        matches!(
            q.complete(second.task, second.epoch),
            Err(QueueError::Stale { .. })
        ),
        "done once"
    );
    assert_eq!(q.status(j).unwrap().state, "done");
    assert!(q.lease("w", 7.0, 5.0).unwrap().is_none());
}

#[test]
fn heartbeats_keep_a_lease_alive() {
    let mut q = Queue::in_memory().unwrap();
    q.create_job(&job(1, TileSplit::Frame)).unwrap();
    let l = q.lease("w", 0.0, 5.0).unwrap().unwrap();
    q.heartbeat(l.task, l.epoch, 4.0, 5.0).unwrap();
    assert!(
        q.lease("other", 8.0, 5.0).unwrap().is_none(),
        "still leased until 9"
    );
    assert_eq!(q.expire(9.5).unwrap(), 1);
    assert!(q.lease("other", 9.5, 5.0).unwrap().is_some());
}

#[test]
fn failures_retry_elsewhere_then_fail_the_job_with_the_message() {
    let mut q = Queue::in_memory().unwrap();
    let j = q.create_job(&job(2, TileSplit::Frame)).unwrap();
    let l = q.lease("a", 0.0, 10.0).unwrap().unwrap();
    q.fail(l.task, l.epoch, "a", "mesh: vertex 3 is not finite")
        .unwrap();
    // Worker a gets the other frame first; b gets the failed one.
    assert_ne!(q.lease("a", 0.0, 10.0).unwrap().unwrap().task, l.task);
    let again = q.lease("b", 0.0, 10.0).unwrap().unwrap();
    assert_eq!(again.task, l.task);
    q.fail(again.task, again.epoch, "b", "mesh: vertex 3 is not finite")
        .unwrap();
    let last = q.lease("c", 0.0, 10.0).unwrap().unwrap();
    q.fail(last.task, last.epoch, "c", "mesh: vertex 3 is not finite")
        .unwrap();
    let s = q.status(j).unwrap();
    assert_eq!(s.state, "failed");
    assert!(s.error.unwrap().contains("failed 3 times: mesh: vertex 3"));
    assert!(
        q.lease("d", 0.0, 10.0).unwrap().is_none(),
        "a failed job hands out nothing"
    );
}

#[test]
fn a_worker_that_keeps_failing_is_kept_off_the_job() {
    let mut q = Queue::in_memory().unwrap();
    q.create_job(&NewJob {
        max_attempts: 10,
        ..job(5, TileSplit::Frame)
    })
    .unwrap();
    for _ in 0..WORKER_FAILURE_LIMIT {
        let l = q.lease("bad", 0.0, 10.0).unwrap().unwrap();
        q.fail(l.task, l.epoch, "bad", "GPU on fire").unwrap();
    }
    assert!(q.lease("bad", 0.0, 10.0).unwrap().is_none());
    assert!(q.lease("good", 0.0, 10.0).unwrap().is_some());
}

#[test]
fn cancelling_fences_running_leases() {
    let mut q = Queue::in_memory().unwrap();
    let j = q.create_job(&job(3, TileSplit::Tiles(50))).unwrap();
    let l = q.lease("w", 0.0, 10.0).unwrap().unwrap();
    q.cancel(j).unwrap();
    assert!(matches!(
        q.complete(l.task, l.epoch),
        Err(QueueError::Stale { .. })
    ));
    assert!(q.lease("w", 0.0, 10.0).unwrap().is_none());
    assert_eq!(q.status(j).unwrap().state, "cancelled");
    assert!(matches!(q.cancel(999), Err(QueueError::NoSuchJob(999))));
}

#[test]
fn state_survives_reopening_the_database() {
    let dir = std::env::temp_dir().join(format!("dusk-queue-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("queue.sqlite");
    let (job_id, lease) = {
        let mut q = Queue::open(&file).unwrap();
        let j = q.create_job(&job(4, TileSplit::Tiles(64))).unwrap();
        let l = q.lease("w", 0.0, 10.0).unwrap().unwrap();
        q.complete(l.task, l.epoch).unwrap();
        (j, q.lease("w", 0.0, 10.0).unwrap().unwrap())
        // Dropped here without any shutdown: as if killed.
    };
    let mut q = Queue::open(&file).unwrap();
    let s = q.status(job_id).unwrap();
    assert_eq!((s.done, s.leased, s.queued), (1, 1, 4 * 2 - 2));
    // The open lease is still valid after the restart.
    q.heartbeat(lease.task, lease.epoch, 1.0, 10.0).unwrap();
    q.complete(lease.task, lease.epoch).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}
