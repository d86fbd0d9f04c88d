//! Several coordinator replicas, tried in order, sticking to the one that
//! last answered.
//!
//! A farm may run several coordinators on one database, each serving every
//! route, so a worker that cannot get an answer from one can ask the next
//! instead of waiting for the first to come back. Only failures that say
//! nothing about the request move on: no answer at all (refused, reset,
//! timed out) or a fault of the replica's own (5xx). A 4xx is the farm's
//! answer (`409 stale_lease`, `404`) and every replica would give it, so it
//! is final. A request that no replica answers fails as a single
//! coordinator's would, and the caller's retries and backoff apply to it.
//!
//! Requests start from the replica that last answered, not from the
//! first, so that a dead first replica costs one failed connection per
//! outage rather than one per request. The choice is shared by every clone
//! of the [`Client`](crate::client::Client) (the heartbeat thread, the
//! signal handler), so one of them finding a live replica helps all.

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::chain::full_message;
use crate::client::ClientError;

/// The coordinators' base URLs and the index of the one that last answered.
#[derive(Debug)]
pub struct Coordinators {
    /// Without trailing slashes; never empty.
    bases: Vec<String>,
    last_good: AtomicUsize,
}

impl Coordinators {
    /// `None` for an empty list.
    pub fn new(bases: Vec<String>) -> Option<Self> {
        if bases.is_empty() {
            return None;
        }
        Some(Self {
            bases,
            last_good: AtomicUsize::new(0),
        })
    }

    /// The base URLs, in the order given.
    pub fn bases(&self) -> &[String] {
        &self.bases
    }

    /// Calls `attempt` with each base URL in turn, from the one that last
    /// answered (wrapping around), until one gives a success or a final
    /// error ([`ClientError::fails_over`] is false); that URL is where the
    /// next call starts. When every URL fails, the last failure is
    /// returned and the next call starts where this one did.
    pub fn call<T>(
        &self,
        call: &str,
        mut attempt: impl FnMut(&str) -> Result<T, ClientError>,
    ) -> Result<T, ClientError> {
        let start = self.start();
        let count = self.bases.len();
        let mut tried = 0;
        loop {
            let index = (start + tried) % count;
            let result = attempt(&self.bases[index]);
            tried += 1;
            match result {
                Err(e) if e.fails_over() && tried < count => {
                    let next = &self.bases[(start + tried) % count];
                    tracing::info!(
                        "{}: coordinator {} failed ({}); failing over to {next}",
                        call,
                        self.bases[index],
                        full_message(&e)
                    );
                }
                Err(e) if e.fails_over() => return Err(e),
                answered => {
                    self.last_good.store(index, Ordering::Relaxed);
                    return answered;
                }
            }
        }
    }

    fn start(&self) -> usize {
        self.last_good.load(Ordering::Relaxed) % self.bases.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error(status: u16) -> ClientError {
        ClientError::Unexpected {
            call: "POST /v1/lease".into(),
            status,
            detail: String::new(),
        }
    }

    /// The base URL the next call starts from.
    fn current(c: &Coordinators) -> &str {
        &c.bases[c.start()]
    }

    fn three() -> Coordinators {
        Coordinators::new(vec![
            "http://a".into(),
            "http://b".into(),
            "http://c".into(),
        ])
        .unwrap()
    }

    #[test]
    fn an_empty_list_is_refused() {
        assert!(Coordinators::new(Vec::new()).is_none());
    }

    #[test]
    fn a_5xx_moves_on_and_the_next_call_starts_where_one_answered() {
        let c = three();
        let mut asked = Vec::new();
        let r = c.call("x", |base| {
            asked.push(base.to_string());
            if base == "http://c" {
                Ok(1)
            } else {
                Err(error(503))
            }
        });
        assert_eq!(r.unwrap(), 1);
        assert_eq!(asked, ["http://a", "http://b", "http://c"]);
        assert_eq!(current(&c), "http://c");

        // Sticky, and wrapping around: c, then a.
        let mut asked = Vec::new();
        let r = c.call("x", |base| {
            asked.push(base.to_string());
            if base == "http://a" {
                Ok(2)
            } else {
                Err(error(502))
            }
        });
        assert_eq!(r.unwrap(), 2);
        assert_eq!(asked, ["http://c", "http://a"]);
        assert_eq!(current(&c), "http://a");
    }

    #[test]
    fn a_4xx_is_final_and_counts_as_an_answer() {
        let c = three();
        let mut asked = Vec::new();
        let r: Result<(), _> = c.call("x", |base| {
            asked.push(base.to_string());
            Err(if base == "http://a" {
                error(500)
            } else {
                error(409)
            })
        });
        assert_eq!(r.unwrap_err().status(), Some(409));
        assert_eq!(asked, ["http://a", "http://b"]);
        assert_eq!(current(&c), "http://b");
    }

    #[test]
    fn when_all_fail_the_last_failure_is_returned_and_the_start_kept() {
        let c = three();
        let mut asked = 0;
        let r: Result<(), _> = c.call("x", |_| {
            asked += 1;
            Err(error(500 + asked))
        });
        assert_eq!(r.unwrap_err().status(), Some(503));
        assert_eq!(asked, 3, "each once");
        assert_eq!(current(&c), "http://a");
    }

    #[test]
    fn one_coordinator_is_asked_once() {
        let c = Coordinators::new(vec!["http://a".into()]).unwrap();
        let mut asked = 0;
        let r: Result<(), _> = c.call("x", |_| {
            asked += 1;
            Err(error(503))
        });
        assert!(r.is_err());
        assert_eq!(asked, 1);
    }
}
