//! Checks: accepted tiles rendered again by another worker, to verify the
//! workers (issue 18, "Verification of workers by re-rendering").
//!
//! dusk's pixels depend only on the scene, the time, the settings and
//! the position, so a tile rendered twice on one renderer build is the
//! same bytes. A sample of accepted tiles (`--verify-fraction`) becomes
//! checks: leases of the same tile to a different worker of the job's
//! build. A check's render is compared with the accepted tile's digest,
//! never accepted as a tile, so every tile still has one acceptance
//! record. A mismatch queues a third render (round 2) on a worker that is
//! neither of the two, and it decides: the worker it disagrees with is
//! quarantined, given no more leases, and every frame holding one of its
//! accepted tiles is rendered again (flagged `suspect` until written).
//!
//! To a worker a check is an ordinary lease, so a faulty worker cannot
//! behave only when watched: its task id is one of the checks' ids, which
//! start at [`CHECK_BASE`] so that the worker routes can tell them from
//! tasks' (a worker written to cheat could also tell them apart; the
//! defence is against faulty machines and builds, not a forger holding
//! the worker token, which lease secrets and per-worker identity
//! address).
//!
//! Both stores keep checks in a `checks` table (schema 10) and share the
//! decisions below, so they decide alike.

/// The first check id: above any task id a farm will reach (2^40), and
/// exact in JSON's doubles.
pub const CHECK_BASE: i64 = 1 << 40;

/// Whether a task id from a worker names a check.
pub fn is_check(task: i64) -> bool {
    task >= CHECK_BASE
}

/// The most checks queued at once (over jobs that can still use them):
/// past it, accepted tiles are not sampled. A farm with one worker of a
/// build can never run its checks; this keeps their number, and the
/// lease query's walk over them, small.
pub const MAX_QUEUED_CHECKS: i64 = 256;

/// Failed or lapsed renders of one check after which it is dropped (it
/// says nothing about the tile's worker).
pub const MAX_CHECK_ATTEMPTS: i64 = 3;

/// An accepted tile to check.
#[derive(Debug, Clone, PartialEq)]
pub struct NewCheck {
    pub job: i64,
    pub task: i64,
    pub frame: u32,
    pub rect: [u32; 4],
    /// The worker whose tile was accepted.
    pub origin: String,
    /// The accepted tile's digest ([`crate::pixels::Pixels::digest`]).
    pub expected: String,
    pub now: f64,
}

/// A check's lease as the worker routes need it: who holds it, and where
/// its tile lies.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckLease {
    pub check: i64,
    pub job: i64,
    pub frame: u32,
    pub rect: [u32; 4],
    /// The frame's size.
    pub size: (u32, u32),
    pub epoch: i64,
    /// The worker its last lease went to ("" if never leased).
    pub worker: String,
    pub secret: Option<String>,
    /// Whether lease `epoch` is live: leased, and not lapsed or ended.
    pub live: bool,
}

/// How a leased check ends.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckEnd {
    /// Rendered: the render's digest.
    Rendered(String),
    /// The worker gave it back.
    Released,
    /// The worker could not render it.
    Failed,
}

/// How a check ended: what a round's render showed, or that it was given
/// up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// It matches the accepted tile.
    Match,
    /// It does not: a third render is queued to decide.
    Mismatch,
    /// Round 2 agreed with one of the two: the other's worker is
    /// quarantined, and `requeued` are the jobs whose frames that
    /// requeued (none if it was quarantined already), for their events.
    Convicted { worker: String, requeued: Vec<i64> },
    /// Round 2 matched neither: three different renders of one tile, so
    /// no majority (a renderer that is not deterministic, or two faulty
    /// workers). Recorded; no one is quarantined.
    Undecided,
    /// Failed or lapsed [`MAX_CHECK_ATTEMPTS`] times: dropped, saying
    /// nothing about the tile's worker.
    Dropped,
}

impl Verdict {
    /// The `outcome` column's value.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Match => "match",
            Self::Mismatch => "mismatch",
            Self::Convicted { .. } => "convicted",
            Self::Undecided => "undecided",
            Self::Dropped => "dropped",
        }
    }
}

impl Verdict {
    /// The waiters to wake after a check ended with `verdict` (`None`: it
    /// was queued again): one for a check queued, every one for frames
    /// requeued.
    pub fn freed(verdict: &Option<Self>) -> usize {
        match verdict {
            None | Some(Self::Mismatch) => 1,
            Some(Self::Convicted { .. }) => usize::MAX,
            Some(Self::Match | Self::Undecided | Self::Dropped) => 0,
        }
    }
}

/// A round-2 check's view of the disagreement it decides.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Disagreement {
    /// The worker of the accepted tile and its digest.
    pub origin: String,
    pub expected: String,
    /// The round-1 worker and its digest.
    pub verifier: String,
    pub found: String,
}

/// The verdict on a render with digest `digest`: in round 1 against the
/// accepted tile's `expected`; in round 2 (`disagreement` given) by
/// which of the two it agrees with.
pub fn decide(expected: &str, digest: &str, disagreement: Option<&Disagreement>) -> Verdict {
    match disagreement {
        None if digest == expected => Verdict::Match,
        None => Verdict::Mismatch,
        Some(d) if digest == d.expected => Verdict::Convicted {
            worker: d.verifier.clone(),
            requeued: Vec::new(),
        },
        Some(d) if digest == d.found => Verdict::Convicted {
            worker: d.origin.clone(),
            requeued: Vec::new(),
        },
        Some(_) => Verdict::Undecided,
    }
}

/// Why a worker was quarantined, as `GET /v1/workers` shows it: the tile,
/// the three renders and who made them.
pub fn evidence(
    place: (i64, u32, [u32; 4]),
    d: &Disagreement,
    decider: (&str, &str),
    convicted: &str,
) -> String {
    let (job, frame, rect) = place;
    serde_json::json!({
        "job": job,
        "frame": frame,
        "rect": rect,
        "convicted": convicted,
        "renders": [
            { "role": "accepted", "worker": d.origin, "digest": d.expected },
            { "role": "check", "worker": d.verifier, "digest": d.found },
            { "role": "decider", "worker": decider.0, "digest": decider.1 },
        ],
    })
    .to_string()
}

/// How much of a job was verified.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Verification {
    /// Tiles sampled (round-1 checks), and of those: rendered again and
    /// matching, found different, still waiting, dropped.
    pub sampled: i64,
    pub matched: i64,
    pub mismatched: i64,
    pub pending: i64,
    pub dropped: i64,
    /// Round-2 renders that convicted a worker, and that found no
    /// majority.
    pub convicted: i64,
    pub undecided: i64,
    /// Frames rendered again because a quarantined worker had tiles in
    /// them, not yet written anew.
    pub suspect_frames: i64,
}

impl Verification {
    /// Adds the checks of one round and outcome (`None` while pending).
    pub fn add(&mut self, round: i64, outcome: Option<&str>, n: i64) {
        match (round, outcome) {
            (1, None) => {
                self.sampled += n;
                self.pending += n;
            }
            (1, Some(o)) => {
                self.sampled += n;
                match o {
                    "match" => self.matched += n,
                    "mismatch" => self.mismatched += n,
                    _ => self.dropped += n,
                }
            }
            (_, Some("convicted")) => self.convicted += n,
            (_, Some("undecided")) => self.undecided += n,
            (_, None) => self.pending += n,
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn disagreement() -> Disagreement {
        Disagreement {
            origin: "a".into(),
            expected: "E".into(),
            verifier: "b".into(),
            found: "F".into(),
        }
    }

    #[test]
    fn round_one_compares_with_the_accepted_tile() {
        assert_eq!(decide("E", "E", None), Verdict::Match);
        assert_eq!(decide("E", "F", None), Verdict::Mismatch);
    }

    #[test]
    fn round_two_convicts_the_worker_it_disagrees_with() {
        let d = disagreement();
        assert_eq!(
            decide("E", "E", Some(&d)),
            Verdict::Convicted {
                worker: "b".into(),
                requeued: vec![]
            }
        );
        assert_eq!(
            decide("E", "F", Some(&d)),
            Verdict::Convicted {
                worker: "a".into(),
                requeued: vec![]
            }
        );
        assert_eq!(decide("E", "G", Some(&d)), Verdict::Undecided);
    }

    #[test]
    fn check_ids_lie_above_task_ids() {
        assert!(!is_check(1));
        assert!(!is_check(CHECK_BASE - 1));
        assert!(is_check(CHECK_BASE));
        // Exact as a JSON number (a double).
        assert_eq!(CHECK_BASE as f64 as i64, CHECK_BASE);
    }

    #[test]
    fn evidence_names_the_three_renders() {
        let text = evidence((3, 7, [0, 32, 32, 32]), &disagreement(), ("c", "F"), "a");
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["convicted"], "a");
        assert_eq!(v["renders"][2]["worker"], "c");
        assert_eq!(v["rect"][1], 32);
    }

    #[test]
    fn counts_add_by_round_and_outcome() {
        let mut v = Verification::default();
        v.add(1, None, 2);
        v.add(1, Some("match"), 5);
        v.add(1, Some("mismatch"), 1);
        v.add(2, Some("convicted"), 1);
        v.add(2, None, 1);
        assert_eq!((v.sampled, v.matched, v.mismatched), (8, 5, 1));
        assert_eq!((v.pending, v.convicted), (3, 1));
    }
}
