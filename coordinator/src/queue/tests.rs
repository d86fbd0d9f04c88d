//! Queue behaviour: ordering, leases and fencing, failures, durability.

use super::*;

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
    }
}

fn create(q: &mut Queue, job: &NewJob) -> i64 {
    q.create_job(job).unwrap().0
}

const BUILD: &str = "dusk-renderer 0.1.0+test";

fn w(name: &str) -> WorkerId<'_> {
    WorkerId { name, build: BUILD }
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
    }
}

impl Queue {
    fn complete(&mut self, task: i64, epoch: i64) -> Result<Accepted, QueueError> {
        self.accept_tile(task, epoch, &report()).map(|a| a.accepted)
    }

    fn status(&self, job: i64) -> Result<JobRecord, QueueError> {
        self.job(job)
    }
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

#[test]
fn frames_are_handed_out_preview_first_then_by_priority() {
    let mut q = Queue::in_memory().unwrap();
    let a = create(&mut q, &job(9, TileSplit::Frame));
    let frames: Vec<u32> = (0..4)
        .map(|_| q.lease(w("w"), 0.0, 10.0).unwrap().unwrap().frame)
        .collect();
    assert_eq!(frames, [0, 8, 4, 2]);
    // A higher-priority job jumps the queue; raising the first puts it back in front.
    let b = create(
        &mut q,
        &NewJob {
            priority: 5,
            ..job(3, TileSplit::Frame)
        },
    );
    assert_eq!(q.lease(w("w"), 0.0, 10.0).unwrap().unwrap().job, b);
    q.set_priority(a, 9).unwrap();
    assert_eq!(q.lease(w("w"), 0.0, 10.0).unwrap().unwrap().job, a);
}

#[test]
fn stale_epochs_are_refused_and_nothing_is_accepted_twice() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(1, TileSplit::Frame));
    let first = q.lease(w("slow"), 0.0, 5.0).unwrap().unwrap();
    // The lease expires; the task goes to another worker with a new epoch.
    let second = q.lease(w("fast"), 6.0, 5.0).unwrap().unwrap();
    assert_eq!((second.task, second.epoch), (first.task, first.epoch + 1));
    assert!(matches!(
        q.heartbeat(first.task, first.epoch, 6.5, 5.0),
        Err(QueueError::Stale { .. })
    ));
    assert!(matches!(
        q.complete(first.task, first.epoch),
        Err(QueueError::Stale { .. })
    ));
    let accepted = q.complete(second.task, second.epoch).unwrap();
    assert!(accepted.frame_complete);
    assert!(
        matches!(
            q.complete(second.task, second.epoch),
            Err(QueueError::Stale { .. })
        ),
        "done once"
    );
    assert!(q.accepted_under(second.task, second.epoch).unwrap());
    assert!(
        !q.accepted_under(first.task, first.epoch).unwrap(),
        "the expired lease did not deliver it"
    );
    assert_eq!(q.status(j).unwrap().state, "running", "until written");
    assert_eq!(q.unwritten_frames().unwrap(), vec![(j, 0)]);
    q.mark_written(j, 0).unwrap();
    assert_eq!(q.status(j).unwrap().state, "done");
    assert!(q.unwritten_frames().unwrap().is_empty());
    assert!(q.lease(w("w"), 7.0, 5.0).unwrap().is_none());
}

#[test]
fn heartbeats_keep_a_lease_alive() {
    let mut q = Queue::in_memory().unwrap();
    create(&mut q, &job(1, TileSplit::Frame));
    let l = q.lease(w("w"), 0.0, 5.0).unwrap().unwrap();
    q.heartbeat(l.task, l.epoch, 4.0, 5.0).unwrap();
    assert!(
        q.lease(w("other"), 8.0, 5.0).unwrap().is_none(),
        "still leased until 9"
    );
    assert_eq!(q.expire(9.5).unwrap(), 1);
    assert!(q.lease(w("other"), 9.5, 5.0).unwrap().is_some());
}

#[test]
fn failures_retry_elsewhere_then_fail_the_job_with_the_message() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(2, TileSplit::Frame));
    let l = q.lease(w("a"), 0.0, 10.0).unwrap().unwrap();
    q.fail(l.task, l.epoch, "a", "mesh: vertex 3 is not finite")
        .unwrap();
    // Worker a gets the other frame first; b gets the failed one.
    assert_ne!(q.lease(w("a"), 0.0, 10.0).unwrap().unwrap().task, l.task);
    let again = q.lease(w("b"), 0.0, 10.0).unwrap().unwrap();
    assert_eq!(again.task, l.task);
    q.fail(again.task, again.epoch, "b", "mesh: vertex 3 is not finite")
        .unwrap();
    let last = q.lease(w("c"), 0.0, 10.0).unwrap().unwrap();
    q.fail(last.task, last.epoch, "c", "mesh: vertex 3 is not finite")
        .unwrap();
    let s = q.status(j).unwrap();
    assert_eq!(s.state, "failed");
    assert!(s.error.unwrap().contains("failed 3 times: mesh: vertex 3"));
    assert!(
        q.lease(w("d"), 0.0, 10.0).unwrap().is_none(),
        "a failed job hands out nothing"
    );
}

#[test]
fn a_worker_that_keeps_failing_is_kept_off_the_job() {
    let mut q = Queue::in_memory().unwrap();
    create(
        &mut q,
        &NewJob {
            max_attempts: 10,
            ..job(5, TileSplit::Frame)
        },
    );
    for _ in 0..WORKER_FAILURE_LIMIT {
        let l = q.lease(w("bad"), 0.0, 10.0).unwrap().unwrap();
        q.fail(l.task, l.epoch, "bad", "GPU on fire").unwrap();
    }
    assert!(q.lease(w("bad"), 0.0, 10.0).unwrap().is_none());
    assert!(q.lease(w("good"), 0.0, 10.0).unwrap().is_some());
}

#[test]
fn cancelling_fences_running_leases() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(3, TileSplit::Tiles(50)));
    let l = q.lease(w("w"), 0.0, 10.0).unwrap().unwrap();
    q.cancel(j).unwrap();
    assert!(matches!(
        q.complete(l.task, l.epoch),
        Err(QueueError::Stale { .. })
    ));
    assert!(q.lease(w("w"), 0.0, 10.0).unwrap().is_none());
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
        let j = create(&mut q, &job(4, TileSplit::Tiles(64)));
        let l = q.lease(w("w"), 0.0, 10.0).unwrap().unwrap();
        q.complete(l.task, l.epoch).unwrap();
        (j, q.lease(w("w"), 0.0, 10.0).unwrap().unwrap())
        // Dropped here without any shutdown: as if killed.
    };
    let mut q = Queue::open(&file).unwrap();
    let s = q.status(job_id).unwrap();
    assert_eq!(
        (s.tasks.done, s.tasks.leased, s.tasks.queued),
        (1, 1, 4 * 2 - 2)
    );
    // The open lease is still valid after the restart.
    q.heartbeat(lease.task, lease.epoch, 1.0, 10.0).unwrap();
    q.complete(lease.task, lease.epoch).unwrap();
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_retried_submission_returns_the_first_job() {
    let mut q = Queue::in_memory().unwrap();
    let tokened = NewJob {
        client_token: Some("abc".into()),
        ..job(2, TileSplit::Frame)
    };
    let (first, new) = q.create_job(&tokened).unwrap();
    assert!(new);
    assert_eq!(q.create_job(&tokened).unwrap(), (first, false));
    assert_eq!(q.jobs().unwrap().len(), 1);
    let (other, new) = q.create_job(&job(2, TileSplit::Frame)).unwrap();
    assert!(new && other != first);
}

#[test]
fn a_job_runs_on_the_build_that_started_it() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(3, TileSplit::Frame));
    q.lease(w("a"), 0.0, 10.0).unwrap().unwrap();
    assert_eq!(q.job(j).unwrap().build.as_deref(), Some(BUILD));
    let other = WorkerId {
        name: "b",
        build: "dusk-renderer 0.1.0+other",
    };
    assert!(q.lease(other, 0.0, 10.0).unwrap().is_none());
    assert!(q.lease(w("b"), 0.0, 10.0).unwrap().is_some());
}

#[test]
fn tile_reports_add_up_exactly_in_their_frame() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(1, TileSplit::Tiles(50)));
    let mut complete = Vec::new();
    while let Some(l) = q.lease(w("w"), 0.0, 10.0).unwrap() {
        complete.push(q.complete(l.task, l.epoch).unwrap().frame_complete);
    }
    assert_eq!(complete, [false, false, false, true]);
    let f = q.frame(j, 0).unwrap().unwrap();
    assert_eq!((f.tiles_done, f.tiles_total), (4, 4));
    assert_eq!((f.wall_seconds, f.cpu_seconds), (4.0, 8.0));
    assert_eq!(f.error.variance, 40);
    assert_eq!((f.error.pixels, f.error.passes), (16, 2));
    assert_eq!(f.time, 16.0);
    assert_eq!(q.done_tiles(j, 0).unwrap().len(), 4);
}

#[test]
fn a_released_task_goes_back_without_a_failure() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(1, TileSplit::Frame));
    let l = q.lease(w("w"), 0.0, 10.0).unwrap().unwrap();
    q.release(l.task, l.epoch).unwrap();
    assert!(matches!(
        q.release(l.task, l.epoch),
        Err(QueueError::Stale { .. })
    ));
    let again = q.lease(w("w"), 0.0, 10.0).unwrap().unwrap();
    assert_eq!((again.task, again.epoch), (l.task, l.epoch + 1));
    assert_eq!(q.job(j).unwrap().tasks.leased, 1);
}

#[test]
fn retry_requeues_only_unfinished_tasks() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(3, TileSplit::Frame));
    let l = q.lease(w("w"), 0.0, 10.0).unwrap().unwrap();
    q.complete(l.task, l.epoch).unwrap();
    assert!(matches!(q.retry(j), Err(QueueError::WrongState { .. })));
    q.cancel(j).unwrap();
    assert!(matches!(q.cancel(j), Err(QueueError::WrongState { .. })));
    q.retry(j).unwrap();
    let r = q.job(j).unwrap();
    assert_eq!(
        (r.state.as_str(), r.tasks.done, r.tasks.queued),
        ("running", 1, 2)
    );
    let mut frames = Vec::new();
    while let Some(l) = q.lease(w("w"), 0.0, 10.0).unwrap() {
        frames.push(l.frame);
        q.complete(l.task, l.epoch).unwrap();
    }
    assert_eq!(frames.len(), 2, "the finished frame is not rendered again");
    assert!(!frames.contains(&l.frame));
}

#[test]
fn deleting_a_job_fences_its_leases() {
    let mut q = Queue::in_memory().unwrap();
    let j = create(&mut q, &job(2, TileSplit::Frame));
    let l = q.lease(w("w"), 0.0, 10.0).unwrap().unwrap();
    q.delete(j).unwrap();
    assert!(matches!(q.job(j), Err(QueueError::NoSuchJob(_))));
    assert!(matches!(
        q.complete(l.task, l.epoch),
        Err(QueueError::Stale { .. })
    ));
    assert!(matches!(q.delete(j), Err(QueueError::NoSuchJob(_))));
    let next = create(&mut q, &job(1, TileSplit::Frame));
    assert!(next > j, "a deleted job's id is not reused");
}
