//! This replica's counters for `/metrics` (Prometheus text format; scrape
//! every replica). What a job's status shows (its tile rate, the workers
//! that could take it) comes from the store instead, so every replica
//! shows the same.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write;
use std::sync::Mutex;

use crate::store::check::Verdict;

/// The window rates are measured over, seconds.
const WINDOW: f64 = 60.0;
/// A worker not heard from for this long is forgotten, its series with it
/// (leases last 30 s and idle workers ask every few seconds).
pub const WORKER_RETENTION: f64 = 3600.0;
/// The most workers this replica keeps series for; past it the least
/// recently heard from are forgotten first.
pub const MAX_WORKERS: usize = 10_000;

/// What one worker has done.
#[derive(Debug, Default, Clone)]
pub struct WorkerCounts {
    pub leases: u64,
    pub tiles: u64,
    pub failures: u64,
    pub last_seen: f64,
    /// The renderer build it last asked for work with.
    pub build: String,
}

/// What this replica's checks came to ([`crate::verify`]): each is
/// counted once, by the replica whose request or sweep decided it.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct CheckCounts {
    /// Accepted tiles queued for a check.
    pub sampled: u64,
    /// First re-renders that matched the accepted tile, and that did not.
    pub matched: u64,
    pub mismatched: u64,
    /// Checks given up after failing or lapsing too often.
    pub dropped: u64,
    /// Third renders that convicted a worker, quarantining it.
    pub quarantined: u64,
}

#[derive(Debug, Default)]
struct Inner {
    tiles_total: u64,
    checks: CheckCounts,
    /// Notification attempts by result: delivered, retry, failed.
    notifications: BTreeMap<&'static str, u64>,
    recent: VecDeque<f64>,
    workers: BTreeMap<String, WorkerCounts>,
}

/// The coordinator's counters (since it started).
#[derive(Debug, Default)]
pub struct Metrics {
    inner: Mutex<Inner>,
}

fn push(times: &mut VecDeque<f64>, now: f64) {
    times.push_back(now);
    while times.front().is_some_and(|&t| t < now - WINDOW) {
        times.pop_front();
    }
}

/// Events per second over the window's samples.
fn rate(times: Option<&VecDeque<f64>>, now: f64) -> f64 {
    let Some(times) = times else { return 0.0 };
    let recent: Vec<f64> = times
        .iter()
        .copied()
        .filter(|&t| t >= now - WINDOW)
        .collect();
    match (recent.first(), recent.len()) {
        (Some(&first), n) if n >= 2 => (n - 1) as f64 / (now - first).max(1e-3),
        _ => 0.0,
    }
}

impl Inner {
    /// Worker `name`'s counts, heard from at `now`; makes room first if
    /// it is new and the map is full.
    fn worker(&mut self, name: &str, now: f64) -> &mut WorkerCounts {
        if !self.workers.contains_key(name) && self.workers.len() >= MAX_WORKERS {
            self.forget_old(now);
            while self.workers.len() >= MAX_WORKERS {
                let oldest = self
                    .workers
                    .iter()
                    .min_by(|a, b| a.1.last_seen.total_cmp(&b.1.last_seen))
                    .map(|(k, _)| k.clone())
                    .expect("the map is full, so not empty");
                self.workers.remove(&oldest);
            }
        }
        let w = self.workers.entry(name.to_string()).or_default();
        w.last_seen = now;
        w
    }

    /// Forgets the workers not heard from within the retention period.
    fn forget_old(&mut self, now: f64) {
        self.workers
            .retain(|_, w| w.last_seen >= now - WORKER_RETENTION);
    }
}

impl Metrics {
    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn leased(&self, worker: &str, build: &str, now: f64) {
        let mut m = self.lock();
        let w = m.worker(worker, now);
        w.leases += 1;
        build.clone_into(&mut w.build);
    }

    pub fn asked(&self, worker: &str, build: &str, now: f64) {
        let mut m = self.lock();
        build.clone_into(&mut m.worker(worker, now).build);
    }

    pub fn tile(&self, worker: &str, now: f64) {
        let mut m = self.lock();
        m.tiles_total += 1;
        push(&mut m.recent, now);
        m.worker(worker, now).tiles += 1;
    }

    pub fn failed(&self, worker: &str, now: f64) {
        self.lock().worker(worker, now).failures += 1;
    }

    /// Counts a notification attempt by its result (`delivered`, `retry`
    /// or `failed`).
    pub fn notification(&self, result: &'static str) {
        *self.lock().notifications.entry(result).or_default() += 1;
    }

    /// Counts an accepted tile queued for a check.
    pub fn check_sampled(&self) {
        self.lock().checks.sampled += 1;
    }

    /// Counts how a check ended (a round-1 render matching or not, a
    /// conviction, or a drop).
    pub fn check_ended(&self, verdict: &Verdict) {
        let mut m = self.lock();
        let c = &mut m.checks;
        match verdict {
            Verdict::Match => c.matched += 1,
            Verdict::Mismatch => c.mismatched += 1,
            Verdict::Convicted { .. } => c.quarantined += 1,
            Verdict::Dropped => c.dropped += 1,
            Verdict::Undecided => {}
        }
    }

    /// Counts `n` checks dropped by this replica's sweep.
    pub fn checks_dropped(&self, n: usize) {
        self.lock().checks.dropped += n as u64;
    }

    /// This replica's check counters, and the checks pending in the store.
    pub fn render_checks(&self, pending: i64) -> String {
        let c = self.lock().checks;
        render_scalars(&[
            (
                "dusk_checks_sampled_total",
                "counter",
                "Accepted tiles this replica queued for a check (a render by another worker).",
                c.sampled,
            ),
            (
                "dusk_checks_matched_total",
                "counter",
                "Checks whose render matched the accepted tile, decided by this replica.",
                c.matched,
            ),
            (
                "dusk_checks_mismatched_total",
                "counter",
                "Checks whose render differed from the accepted tile (a third render decides), decided by this replica.",
                c.mismatched,
            ),
            (
                "dusk_checks_dropped_total",
                "counter",
                "Checks this replica dropped after they failed or lapsed too often.",
                c.dropped,
            ),
            (
                "dusk_workers_quarantined_total",
                "counter",
                "Workers a third render convicted at this replica (quarantined).",
                c.quarantined,
            ),
            (
                "dusk_checks_pending",
                "gauge",
                "Checks queued or rendering, over the farm (from the store).",
                u64::try_from(pending).unwrap_or(0),
            ),
        ])
    }

    /// The Prometheus text exposition, with the queue's gauges given.
    pub fn render(
        &self,
        now: f64,
        tasks: &[(&str, i64)],
        depth: i64,
        jobs: &[(String, i64)],
    ) -> String {
        let mut m = self.lock();
        m.forget_old(now);
        let mut out = String::new();
        let section = |out: &mut String, name: &str, kind: &str, help: &str, body: String| {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}");
            out.push_str(&body);
        };
        let mut body = String::new();
        for (state, n) in tasks {
            let _ = writeln!(body, "dusk_tasks{{state=\"{state}\"}} {n}");
        }
        section(&mut out, "dusk_tasks", "gauge", "Tasks by state.", body);
        section(
            &mut out,
            "dusk_queue_depth",
            "gauge",
            "Tasks queued in runnable jobs.",
            format!("dusk_queue_depth {depth}\n"),
        );
        let mut body = String::new();
        for (state, n) in jobs {
            let _ = writeln!(body, "dusk_jobs{{state=\"{state}\"}} {n}");
        }
        section(&mut out, "dusk_jobs", "gauge", "Jobs by state.", body);
        section(
            &mut out,
            "dusk_tiles_accepted_total",
            "counter",
            "Tiles accepted since the coordinator started.",
            format!("dusk_tiles_accepted_total {}\n", m.tiles_total),
        );
        section(
            &mut out,
            "dusk_tiles_per_second",
            "gauge",
            "Tiles accepted per second over the last minute.",
            format!("dusk_tiles_per_second {:.3}\n", rate(Some(&m.recent), now)),
        );
        let mut body = String::new();
        for (result, n) in &m.notifications {
            let _ = writeln!(body, "dusk_notifications_total{{result=\"{result}\"}} {n}");
        }
        section(
            &mut out,
            "dusk_notifications_total",
            "counter",
            "Job-end notification attempts by this replica, by result (delivered, retry, failed).",
            body,
        );
        type Field = fn(&WorkerCounts) -> String;
        let per_worker: [(&str, &str, &str, Field); 4] = [
            (
                "dusk_worker_leases_total",
                "counter",
                "Tasks leased, by worker.",
                |w| w.leases.to_string(),
            ),
            (
                "dusk_worker_tiles_total",
                "counter",
                "Tiles accepted, by worker.",
                |w| w.tiles.to_string(),
            ),
            (
                "dusk_worker_failures_total",
                "counter",
                "Failed tasks, by worker.",
                |w| w.failures.to_string(),
            ),
            (
                "dusk_worker_last_seen_seconds",
                "gauge",
                "When the worker was last heard from (unix time).",
                |w| format!("{:.3}", w.last_seen),
            ),
        ];
        for (name, kind, help, field) in per_worker {
            let mut body = String::new();
            for (worker, counts) in &m.workers {
                let label = label_value(worker);
                let _ = writeln!(body, "{name}{{worker=\"{label}\"}} {}", field(counts));
            }
            section(&mut out, name, kind, help, body);
        }
        out
    }
}

/// A label value as the text exposition format writes it: backslash,
/// double quote and line feed escaped (worker names are checked at the
/// door, but a label must never break a line, whatever it holds).
fn label_value(value: &str) -> String {
    let mut out = String::with_capacity(value.len());
    for c in value.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out
}

/// The dashboard's event streams: how many this replica serves now, and
/// the events it dropped.
pub fn render_events(open: usize, dropped: u64) -> String {
    render_scalars(&[
        (
            "dusk_event_streams",
            "gauge",
            "Dashboard event streams this replica serves now.",
            open as u64,
        ),
        (
            "dusk_events_dropped_total",
            "counter",
            "Dashboard events this replica dropped (queue full or the store refusing writes; pages were told to resync).",
            dropped,
        ),
    ])
}

/// Metrics of one unlabelled value each: name, kind, help, value.
fn render_scalars(metrics: &[(&str, &str, &str, u64)]) -> String {
    let mut out = String::new();
    for (name, kind, help, value) in metrics {
        let _ = writeln!(
            out,
            "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}"
        );
    }
    out
}

/// This replica's connections: open now, and those closed or refused at
/// the connection limit (`server::connections`).
pub fn render_connections(counters: &crate::server::connections::Counters) -> String {
    use std::sync::atomic::Ordering::Relaxed;
    render_scalars(&[
        (
            "dusk_connections_open",
            "gauge",
            "HTTP connections this replica has open.",
            counters.open.load(Relaxed),
        ),
        (
            "dusk_connections_evicted_total",
            "counter",
            "Idle connections closed at the connection limit to make room for new ones.",
            counters.evicted.load(Relaxed),
        ),
        (
            "dusk_connections_paused_total",
            "counter",
            "Times accepting paused at the connection limit, every open connection being busy.",
            counters.paused.load(Relaxed),
        ),
    ])
}

/// The data folder: the bytes it holds and the bytes free on its
/// filesystem, as the background sampler last measured them
/// ([`crate::disk`]; zeros until its first measure, moments after start).
pub fn render_data(usage: crate::disk::Measure) -> String {
    render_scalars(&[
        (
            "dusk_data_bytes",
            "gauge",
            "Bytes the data folder's files take on disk (sampled every few seconds).",
            usage.bytes,
        ),
        (
            "dusk_data_free_bytes",
            "gauge",
            "Bytes free on the data folder's filesystem (sampled every few seconds); writes are refused with 507 at 0.",
            usage.free,
        ),
    ])
}

/// The lease requests waiting for work at this replica, and their cap.
pub fn render_lease_waits(waiting: usize, max: usize) -> String {
    render_scalars(&[
        (
            "dusk_lease_waits",
            "gauge",
            "Lease requests waiting for work (long polls) at this replica.",
            waiting as u64,
        ),
        (
            "dusk_lease_waits_max",
            "gauge",
            "The most lease requests this replica lets wait (--max-lease-waits).",
            max as u64,
        ),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_count_the_last_minute() {
        let m = Metrics::default();
        for i in 0..11 {
            m.tile("w", 100.0 + f64::from(i) * 0.5);
        }
        assert!((rate(Some(&m.lock().recent), 105.0) - 2.0).abs() < 1e-9);
        assert_eq!(rate(Some(&m.lock().recent), 500.0), 0.0, "nothing recent");
    }

    #[test]
    fn checks_are_counted_by_how_they_ended() {
        let m = Metrics::default();
        m.check_sampled();
        m.check_sampled();
        m.check_ended(&Verdict::Match);
        m.check_ended(&Verdict::Mismatch);
        m.check_ended(&Verdict::Convicted {
            worker: "w".into(),
            requeued: vec![1],
        });
        m.check_ended(&Verdict::Undecided);
        m.check_ended(&Verdict::Dropped);
        m.checks_dropped(2);
        let text = m.render_checks(4);
        for line in [
            "dusk_checks_sampled_total 2",
            "dusk_checks_matched_total 1",
            "dusk_checks_mismatched_total 1",
            "dusk_checks_dropped_total 3",
            "dusk_workers_quarantined_total 1",
            "dusk_checks_pending 4",
            "# TYPE dusk_checks_pending gauge",
            "# TYPE dusk_checks_dropped_total counter",
        ] {
            assert!(text.lines().any(|l| l == line), "{line} in\n{text}");
        }
    }

    #[test]
    fn a_label_never_breaks_a_line() {
        let m = Metrics::default();
        m.tile("x\ny\\z\"", 1.0);
        let text = m.render(2.0, &[], 0, &[]);
        assert!(
            text.contains(r#"dusk_worker_tiles_total{worker="x\ny\\z\""} 1"#),
            "{text}"
        );
        for line in text.lines().filter(|l| !l.starts_with('#')) {
            let (series, value) = line.rsplit_once(' ').unwrap();
            assert!(series.starts_with("dusk_"), "{line}");
            assert!(value.parse::<f64>().is_ok(), "{line}");
        }
    }

    #[test]
    fn workers_are_forgotten_after_the_retention_and_past_the_cap() {
        let m = Metrics::default();
        m.tile("gone", 0.0);
        m.tile("here", WORKER_RETENTION);
        let text = m.render(WORKER_RETENTION + 1.0, &[], 0, &[]);
        assert!(!text.contains("gone") && text.contains("here"), "{text}");
        for i in 0..MAX_WORKERS + 50 {
            m.asked(&format!("w{i}"), "b", 10_000.0 + i as f64 * 0.01);
        }
        let inner = m.lock();
        assert_eq!(inner.workers.len(), MAX_WORKERS);
        assert!(
            inner
                .workers
                .contains_key(&format!("w{}", MAX_WORKERS + 49))
        );
        assert!(
            !inner.workers.contains_key("w0"),
            "the least recent went first"
        );
    }

    #[test]
    fn the_exposition_has_every_family() {
        let m = Metrics::default();
        m.leased("w\"1", "b", 1.0);
        m.tile("w\"1", 2.0);
        m.notification("delivered");
        let text = m.render(3.0, &[("queued", 4)], 4, &[("running".into(), 1)]);
        for needle in [
            "dusk_tasks{state=\"queued\"} 4",
            "dusk_queue_depth 4",
            "dusk_jobs{state=\"running\"} 1",
            "dusk_tiles_accepted_total 1",
            "dusk_worker_tiles_total{worker=\"w\\\"1\"} 1",
            "# TYPE dusk_tiles_per_second gauge",
            "dusk_notifications_total{result=\"delivered\"} 1",
        ] {
            assert!(text.contains(needle), "{needle} in\n{text}");
        }
    }
}
