//! Stopping on SIGINT / SIGTERM without wasting or stranding work.
//!
//! The first signal asks the worker to finish: the task being rendered is
//! completed and uploaded (it may be minutes of CPU), then the worker exits
//! 0; an idle worker (waiting on the coordinator's long poll, or backing
//! off) exits at once, from the signal thread, without waiting for the
//! poll to return. (A lease the coordinator hands out in that very
//! instant is not lost: it expires and the task is queued again.)
//!
//! A second signal means "now": a render
//! cannot be interrupted, so the signal thread itself gives the task back
//! with `release` (so it is re-queued at once instead of when its lease
//! expires, and without counting as a failure) and exits the process.

use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::Duration;

use crate::chain::full_message;
use crate::client::Client;

/// The exit status after a second signal abandoned the task (as a shell
/// reports a process stopped by SIGINT).
pub const ABANDONED_EXIT: i32 = 130;

/// The task the worker holds a lease on.
pub use crate::client::Held as Current;

/// What a signal asks for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Action {
    /// Finish the current task, then exit.
    Finish,
    /// No task held: exit now.
    Exit,
    /// Give the task (if any) back and exit now.
    Abandon(Option<Current>),
}

#[derive(Debug, Default)]
struct State {
    signals: u32,
    current: Option<Current>,
}

/// Shared between the worker loop and the signal thread.
#[derive(Debug, Clone, Default)]
pub struct Shutdown {
    inner: Arc<(Mutex<State>, Condvar)>,
}

impl Shutdown {
    /// Without a signal handler (tests).
    pub fn new() -> Self {
        Self::default()
    }

    /// Handles SIGINT, SIGTERM and SIGHUP from now on.
    pub fn install(client: Client) -> Result<Self, ctrlc::Error> {
        let shutdown = Self::new();
        let handler = shutdown.clone();
        ctrlc::set_handler(move || match handler.signal() {
            Action::Finish => tracing::info!(
                "stopping after the current task (signal again to give it back and stop now)"
            ),
            Action::Exit => {
                tracing::info!("stopped");
                std::process::exit(0);
            }
            Action::Abandon(current) => {
                if let Some(held) = current {
                    let task = held.task;
                    match client.release(&held) {
                        Ok(()) => tracing::info!(task, "released the task; stopping"),
                        Err(e) => tracing::warn!(
                            task,
                            "could not release the task (its lease will expire): {}",
                            full_message(&e)
                        ),
                    }
                }
                std::process::exit(ABANDONED_EXIT);
            }
        })?;
        Ok(shutdown)
    }

    /// Records a signal: what it asks for.
    pub fn signal(&self) -> Action {
        let (lock, wake) = &*self.inner;
        let mut state = lock.lock().unwrap_or_else(PoisonError::into_inner);
        state.signals += 1;
        wake.notify_all();
        if state.signals == 1 {
            if state.current.is_some() {
                Action::Finish
            } else {
                Action::Exit
            }
        } else {
            Action::Abandon(state.current.clone())
        }
    }

    /// Whether a signal has asked the worker to stop.
    pub fn requested(&self) -> bool {
        self.state().signals > 0
    }

    /// Sets (or clears) the task a second signal would give back.
    pub fn set_current(&self, current: Option<Current>) {
        self.state().current = current;
    }

    /// Sleeps for `duration` or until a signal, whichever comes first;
    /// whether a stop was asked for.
    pub fn sleep(&self, duration: Duration) -> bool {
        let (lock, wake) = &*self.inner;
        let state = lock.lock().unwrap_or_else(PoisonError::into_inner);
        let (state, _) = wake
            .wait_timeout_while(state, duration, |s| s.signals == 0)
            .unwrap_or_else(PoisonError::into_inner);
        state.signals > 0
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.inner.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use super::*;

    #[test]
    fn first_signal_finishes_second_abandons_the_task() {
        let s = Shutdown::new();
        assert!(!s.requested());
        let current = Current {
            task: 812,
            epoch: 2,
            secret: None,
        };
        s.set_current(Some(current.clone()));
        assert_eq!(s.signal(), Action::Finish);
        assert!(s.requested());
        assert_eq!(s.signal(), Action::Abandon(Some(current)));
        s.set_current(None);
        assert_eq!(s.signal(), Action::Abandon(None));
    }

    #[test]
    fn an_idle_worker_exits_on_the_first_signal() {
        let s = Shutdown::new();
        assert_eq!(s.signal(), Action::Exit);
        assert!(s.requested());
    }

    #[test]
    fn a_signal_cuts_a_sleep_short() {
        let s = Shutdown::new();
        let started = Instant::now();
        assert!(!s.sleep(Duration::from_millis(20)));
        assert!(started.elapsed() >= Duration::from_millis(20));

        let other = s.clone();
        let signaller = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            other.signal();
        });
        let started = Instant::now();
        assert!(s.sleep(Duration::from_secs(60)));
        assert!(started.elapsed() < Duration::from_secs(30));
        signaller.join().unwrap();
    }
}
