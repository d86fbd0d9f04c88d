//! This replica's counters for `/metrics` (Prometheus text format; scrape
//! every replica). What a job's status shows (its tile rate, the workers
//! that could take it) comes from the store instead, so every replica
//! shows the same.

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write;
use std::sync::Mutex;

/// The window rates are measured over, seconds.
const WINDOW: f64 = 60.0;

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

#[derive(Debug, Default)]
struct Inner {
    tiles_total: u64,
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

impl Metrics {
    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    pub fn leased(&self, worker: &str, build: &str, now: f64) {
        let mut m = self.lock();
        let w = m.workers.entry(worker.to_string()).or_default();
        w.leases += 1;
        w.last_seen = now;
        build.clone_into(&mut w.build);
    }

    pub fn asked(&self, worker: &str, build: &str, now: f64) {
        let mut m = self.lock();
        let w = m.workers.entry(worker.to_string()).or_default();
        w.last_seen = now;
        build.clone_into(&mut w.build);
    }

    pub fn tile(&self, worker: &str, now: f64) {
        let mut m = self.lock();
        m.tiles_total += 1;
        push(&mut m.recent, now);
        let w = m.workers.entry(worker.to_string()).or_default();
        w.tiles += 1;
        w.last_seen = now;
    }

    pub fn failed(&self, worker: &str, now: f64) {
        let mut m = self.lock();
        let w = m.workers.entry(worker.to_string()).or_default();
        w.failures += 1;
        w.last_seen = now;
    }

    /// Counts a notification attempt by its result (`delivered`, `retry`
    /// or `failed`).
    pub fn notification(&self, result: &'static str) {
        *self.lock().notifications.entry(result).or_default() += 1;
    }

    /// The Prometheus text exposition, with the queue's gauges given.
    pub fn render(
        &self,
        now: f64,
        tasks: &[(&str, i64)],
        depth: i64,
        jobs: &[(String, i64)],
    ) -> String {
        let m = self.lock();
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
                let label = worker.replace('\\', "\\\\").replace('"', "\\\"");
                let _ = writeln!(body, "{name}{{worker=\"{label}\"}} {}", field(counts));
            }
            section(&mut out, name, kind, help, body);
        }
        out
    }
}

/// The dashboard's event streams: how many this replica serves now, and
/// the events it dropped.
pub fn render_events(open: usize, dropped: u64) -> String {
    let mut out = String::new();
    for (name, kind, help, value) in [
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
    ] {
        let _ = writeln!(
            out,
            "# HELP {name} {help}\n# TYPE {name} {kind}\n{name} {value}"
        );
    }
    out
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
