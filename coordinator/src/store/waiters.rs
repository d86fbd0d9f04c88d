//! Workers waiting on a lease (long polls), and waking them when tasks
//! are freed.
//!
//! A freed task wakes one waiter, not all of them: each woken waiter runs
//! a lease query, so waking every waiter for one task would cost a query
//! per waiter. The store calls [`Waiters::wake`] with the number of tasks
//! it freed, after its transaction committed; a PostgreSQL store does so
//! from its LISTEN connection, so tasks freed on another replica wake the
//! waiters here too. Waiters also look again on their own after a bounded,
//! jittered pause ([`Waiters::repoll`]), which covers a wake-up lost while
//! a LISTEN connection was being re-established.

use std::time::Duration;

use tokio::sync::Notify;

/// The most waiters one wake-up call wakes (a job of a million tasks need
/// not loop a million times: there are never that many waiters).
const MAX_WAKE: usize = 1024;

/// The waiters of one coordinator process.
#[derive(Debug, Default)]
pub struct Waiters {
    notify: Notify,
}

impl Waiters {
    /// Wakes one waiter per freed task (at most [`MAX_WAKE`]). A wake-up
    /// with no one waiting is kept for the next waiter (one at most).
    pub fn wake(&self, tasks: usize) {
        for _ in 0..tasks.min(MAX_WAKE) {
            self.notify.notify_one();
        }
    }

    /// A future that completes on this process's next wake-up. Create it
    /// before looking for work, so work freed in between is not missed.
    pub fn wait(&self) -> tokio::sync::futures::Notified<'_> {
        self.notify.notified()
    }

    /// How long a waiter sleeps before looking again without a wake-up:
    /// 2 to 4 seconds, jittered so that waiters do not poll in step.
    pub fn repoll() -> Duration {
        let mut byte = [0u8; 1];
        let _ = getrandom::fill(&mut byte);
        Duration::from_millis(2000 + u64::from(byte[0]) * 2000 / 255)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn one_freed_task_wakes_one_waiter() {
        let w = std::sync::Arc::new(Waiters::default());
        let mut waits = Vec::new();
        for _ in 0..3 {
            let w = w.clone();
            let (ready, started) = tokio::sync::oneshot::channel();
            waits.push(tokio::spawn(async move {
                let wait = w.wait();
                tokio::pin!(wait);
                wait.as_mut().enable();
                let _ = ready.send(());
                tokio::time::timeout(Duration::from_millis(300), wait)
                    .await
                    .is_ok()
            }));
            started.await.unwrap();
        }
        w.wake(1);
        let mut woken = 0;
        for h in waits {
            woken += usize::from(h.await.unwrap());
        }
        assert_eq!(woken, 1);
    }

    #[test]
    fn repolls_are_bounded_and_jittered() {
        let pauses: Vec<Duration> = (0..50).map(|_| Waiters::repoll()).collect();
        assert!(
            pauses
                .iter()
                .all(|p| (Duration::from_secs(2)..=Duration::from_secs(4)).contains(p))
        );
        assert!(pauses.iter().any(|p| *p != pauses[0]), "jittered");
    }
}
