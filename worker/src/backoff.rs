//! How long to wait before asking again: doubling delays up to a cap.
//!
//! There is no jitter: workers desynchronise on their own (they finish
//! tiles at different times), and a fixed schedule keeps behaviour easy to
//! reason about and to test. Two schedules are used: a short one while the
//! queue is empty (so new work is picked up within a couple of seconds) and
//! a longer one while the coordinator cannot be reached (so a farm of
//! workers does not hammer a coordinator that is restarting).

use std::time::Duration;

/// A doubling delay from `first` up to `max`, back to `first` on
/// [`Backoff::reset`].
#[derive(Debug, Clone)]
pub struct Backoff {
    first: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    pub fn new(first: Duration, max: Duration) -> Self {
        Self {
            first,
            max,
            next: first.min(max),
        }
    }

    /// While the coordinator has nothing for us: 0.2 s doubling to 2 s.
    pub fn idle() -> Self {
        Self::new(Duration::from_millis(200), Duration::from_secs(2))
    }

    /// While the coordinator cannot be reached or fails: 0.5 s doubling
    /// to 10 s.
    pub fn network() -> Self {
        Self::new(Duration::from_millis(500), Duration::from_secs(10))
    }

    /// The delay to wait now; the one after it is twice as long (capped).
    pub fn next_delay(&mut self) -> Duration {
        let delay = self.next;
        self.next = self.next.saturating_mul(2).min(self.max);
        delay
    }

    /// Starts the schedule again (after a success).
    pub fn reset(&mut self) {
        self.next = self.first.min(self.max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_schedule_doubles_to_its_cap_and_resets() {
        let mut b = Backoff::idle();
        let ms: Vec<u128> = (0..7).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(ms, [200, 400, 800, 1600, 2000, 2000, 2000]);
        b.reset();
        assert_eq!(b.next_delay(), Duration::from_millis(200));
    }

    #[test]
    fn network_schedule_is_longer() {
        let mut b = Backoff::network();
        let ms: Vec<u128> = (0..7).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(ms, [500, 1000, 2000, 4000, 8000, 10_000, 10_000]);
    }

    #[test]
    fn a_first_delay_over_the_cap_is_capped() {
        let mut b = Backoff::new(Duration::from_secs(5), Duration::from_secs(1));
        assert_eq!(b.next_delay(), Duration::from_secs(1));
        assert_eq!(b.next_delay(), Duration::from_secs(1));
    }
}
