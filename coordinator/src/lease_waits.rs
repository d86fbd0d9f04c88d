//! The cap on lease requests waiting for work (long polls) at one replica.
//!
//! A waiting lease request costs little while it sleeps, but it holds a
//! connection the whole time, and connections are bounded
//! (`server::connections`): without a cap of their own, enough idle
//! workers would hold every connection and leave none for heartbeats,
//! uploads and health checks. Past the cap a lease request still gets a
//! task if one is free; it just does not wait, and is answered
//! `503 busy` with `Retry-After` (a worker backs off and asks again,
//! perhaps another replica). A slot is held by a guard, so a wait that
//! ends any way, its client gone included (hyper drops the request's
//! future when the connection closes), gives its slot back.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// How often a cap that bites is logged, at most.
const WARN_EVERY: Duration = Duration::from_secs(10);

/// The lease requests waiting at this replica, and how many may.
#[derive(Debug)]
pub struct LeaseWaits {
    waiting: Arc<AtomicUsize>,
    max: usize,
    /// Refused waits since the last warning, and when it was.
    refused: AtomicUsize,
    warned: Mutex<Option<Instant>>,
}

/// One waiting lease request's place; given back when dropped.
#[derive(Debug)]
pub struct WaitSlot {
    waiting: Arc<AtomicUsize>,
}

impl Drop for WaitSlot {
    fn drop(&mut self) {
        self.waiting.fetch_sub(1, Ordering::AcqRel);
    }
}

impl LeaseWaits {
    /// At most `max` waits at once.
    pub fn new(max: usize) -> Self {
        Self {
            waiting: Arc::default(),
            max,
            refused: AtomicUsize::new(0),
            warned: Mutex::new(None),
        }
    }

    /// A place to wait in, or `None` at the cap (logged, at most once
    /// every ten seconds, with how many were refused).
    pub fn take(&self) -> Option<WaitSlot> {
        let taken = self
            .waiting
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < self.max).then_some(n + 1)
            })
            .is_ok();
        if taken {
            return Some(WaitSlot {
                waiting: self.waiting.clone(),
            });
        }
        self.refused.fetch_add(1, Ordering::Relaxed);
        let mut warned = self.warned.lock().unwrap_or_else(|p| p.into_inner());
        if !warned.is_some_and(|at| at.elapsed() < WARN_EVERY) {
            *warned = Some(Instant::now());
            tracing::warn!(
                max = self.max,
                refused = self.refused.swap(0, Ordering::Relaxed),
                "lease requests waiting at the cap (--max-lease-waits): more are answered \
                 503 busy without waiting"
            );
        }
        None
    }

    /// Waiting now.
    pub fn waiting(&self) -> usize {
        self.waiting.load(Ordering::Acquire)
    }

    /// The cap.
    pub fn max(&self) -> usize {
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_capped_and_given_back_when_dropped() {
        let waits = LeaseWaits::new(2);
        let a = waits.take().unwrap();
        let b = waits.take().unwrap();
        assert!(waits.take().is_none(), "at the cap");
        assert_eq!(waits.waiting(), 2);
        drop(a);
        let c = waits.take().expect("a place freed");
        drop((b, c));
        assert_eq!(waits.waiting(), 0);
    }
}
