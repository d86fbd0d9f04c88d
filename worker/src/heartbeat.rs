//! Keeping a lease alive while its task is worked on.
//!
//! A lease expires unless renewed, so that a worker that dies gives its
//! task back by itself. Rendering cannot be interrupted to renew it, so a
//! thread beside the render does: every third of the lease, so that one
//! lost heartbeat never lets the lease lapse. When the coordinator says the
//! lease is stale (expired and re-leased, the job cancelled) the task is no
//! longer ours, and the flag the worker checks says so: its result must be
//! dropped, not uploaded. When an answer says the farm asks this worker to
//! drain (`dusk drain`), another flag says so: the worker finishes the
//! task and takes no more.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::chain::full_message;
use crate::client::{Client, Held};

/// Heartbeats never come faster than this, whatever the lease says.
const MIN_INTERVAL: Duration = Duration::from_millis(50);
/// After a heartbeat that got no answer, try again this soon (if sooner
/// than the regular interval).
const RETRY_INTERVAL: Duration = Duration::from_secs(1);

/// A running heartbeat thread; stopped when dropped.
#[derive(Debug)]
pub struct Heartbeat {
    lost: Arc<AtomicBool>,
    drain: Arc<AtomicBool>,
    stop: Option<mpsc::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Heartbeat {
    /// Starts heartbeating lease `held` for a lease of `lease_seconds`.
    pub fn start(client: Client, held: Held, lease_seconds: f64) -> Self {
        let task = held.task;
        let lost = Arc::new(AtomicBool::new(false));
        let drain = Arc::new(AtomicBool::new(false));
        let (stop, stopped) = mpsc::channel::<()>();
        let flag = Arc::clone(&lost);
        let draining = Arc::clone(&drain);
        let thread = std::thread::Builder::new()
            .name(format!("heartbeat-{task}"))
            .spawn(move || {
                let mut wait = interval(lease_seconds);
                loop {
                    match stopped.recv_timeout(wait) {
                        Err(RecvTimeoutError::Timeout) => {}
                        Ok(()) | Err(RecvTimeoutError::Disconnected) => return,
                    }
                    match client.heartbeat(&held) {
                        Ok(beat) => {
                            wait = interval(beat.lease_seconds);
                            if beat.drain && !draining.swap(true, Ordering::SeqCst) {
                                tracing::info!(
                                    task,
                                    "the farm asks this worker to drain: it finishes this task, \
                                     then takes no more and exits"
                                );
                            }
                        }
                        Err(e) if e.lease_lost() => {
                            // The worker loop says what it does about it.
                            tracing::debug!(task, "lease lost: {}", full_message(&e));
                            flag.store(true, Ordering::SeqCst);
                            return;
                        }
                        Err(e) => {
                            tracing::warn!(task, "heartbeat failed: {}", full_message(&e));
                            wait = interval(lease_seconds).min(RETRY_INTERVAL);
                        }
                    }
                }
            })
            .expect("the system can start a thread");
        Self {
            lost,
            drain,
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    /// Whether the coordinator has said the task is no longer ours.
    pub fn lost(&self) -> bool {
        self.lost.load(Ordering::SeqCst)
    }

    /// Whether a heartbeat's answer asked this worker to drain.
    pub fn drain_asked(&self) -> bool {
        self.drain.load(Ordering::SeqCst)
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// A third of the lease, within sane bounds (a lease of 0 or NaN from a
/// confused coordinator must not spin).
pub fn interval(lease_seconds: f64) -> Duration {
    let third = if lease_seconds.is_finite() {
        lease_seconds / 3.0
    } else {
        0.0
    };
    Duration::from_secs_f64(third.clamp(MIN_INTERVAL.as_secs_f64(), 3600.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heartbeats_come_every_third_of_the_lease() {
        assert_eq!(interval(30.0), Duration::from_secs(10));
        assert_eq!(interval(0.0), MIN_INTERVAL);
        assert_eq!(interval(f64::NAN), MIN_INTERVAL);
        assert_eq!(interval(1e12), Duration::from_secs(3600));
    }

    #[test]
    fn stopping_is_prompt() {
        // A coordinator that is never asked: the first heartbeat is an hour away.
        let client = Client::new(["http://127.0.0.1:9"], "t").unwrap();
        let started = std::time::Instant::now();
        let held = Held {
            task: 1,
            epoch: 1,
            secret: None,
        };
        let beat = Heartbeat::start(client, held, 3.0 * 3600.0);
        assert!(!beat.lost());
        drop(beat);
        assert!(started.elapsed() < Duration::from_secs(5));
    }
}
