//! When a failed delivery is tried again: exponential backoff from a base
//! delay, doubling per attempt, up to a number of attempts. The default
//! (30 s base, 8 attempts) spreads the attempts over about an hour:
//! 30 s, 1, 2, 4, 8, 16 and 32 min after the first, 63.5 min in all.

use std::time::Duration;

use crate::store::Next;

/// The retry schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    /// The delay after the first failed attempt.
    pub base: Duration,
    /// Attempts in all, the first included.
    pub max_attempts: u32,
}

impl Default for Backoff {
    fn default() -> Self {
        Self {
            base: Duration::from_secs(30),
            max_attempts: 8,
        }
    }
}

impl Backoff {
    /// The delay after failed attempt number `attempt` (1 for the first).
    pub fn delay(&self, attempt: u32) -> Duration {
        let doublings = attempt.saturating_sub(1).min(20);
        self.base.saturating_mul(1 << doublings)
    }

    /// What follows failed attempt number `attempt` made at `now`.
    pub fn after_failure(&self, attempt: i64, now: f64) -> Next {
        let attempt = u32::try_from(attempt.max(1)).unwrap_or(u32::MAX);
        if attempt >= self.max_attempts {
            Next::GiveUp
        } else {
            Next::RetryAt(now + self.delay(attempt).as_secs_f64())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_double_from_the_base() {
        let b = Backoff::default();
        let delays: Vec<u64> = (1..8).map(|a| b.delay(a).as_secs()).collect();
        assert_eq!(delays, [30, 60, 120, 240, 480, 960, 1920]);
        let total: u64 = delays.iter().sum();
        assert!((3600..4000).contains(&total), "{total} s");
    }

    #[test]
    fn the_last_attempt_gives_up() {
        let b = Backoff {
            base: Duration::from_millis(100),
            max_attempts: 3,
        };
        assert_eq!(b.after_failure(1, 10.0), Next::RetryAt(10.1));
        assert_eq!(b.after_failure(2, 10.0), Next::RetryAt(10.2));
        assert_eq!(b.after_failure(3, 10.0), Next::GiveUp);
        assert_eq!(b.after_failure(9, 10.0), Next::GiveUp);
    }

    #[test]
    fn huge_attempt_numbers_do_not_overflow() {
        let b = Backoff {
            base: Duration::from_secs(1),
            max_attempts: u32::MAX,
        };
        assert!(b.delay(u32::MAX) >= Duration::from_secs(1 << 20));
    }
}
