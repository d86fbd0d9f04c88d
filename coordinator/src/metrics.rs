//! Counters for `/metrics` (Prometheus text format) and for the rates a
//! job's status shows (tiles per second, hence an ETA).

use std::collections::{BTreeMap, HashMap, VecDeque};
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

/// Workers that asked for work in the last minute, by whether their
/// build can take a job's tasks.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct WorkerBuilds {
    pub compatible: usize,
    pub other: usize,
}

#[derive(Debug, Default)]
struct Inner {
    tiles_total: u64,
    recent: VecDeque<f64>,
    recent_by_job: HashMap<i64, VecDeque<f64>>,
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

    /// Workers heard from in the last minute that can (`build` is the
    /// job's, or the job has none yet) and cannot take a job's tasks.
    pub fn builds(&self, build: Option<&str>, now: f64) -> WorkerBuilds {
        let m = self.lock();
        let mut out = WorkerBuilds::default();
        for w in m.workers.values().filter(|w| w.last_seen >= now - WINDOW) {
            if w.build.is_empty() {
                continue;
            }
            match build {
                Some(b) if b != w.build => out.other += 1,
                _ => out.compatible += 1,
            }
        }
        out
    }

    pub fn tile(&self, job: i64, worker: &str, now: f64) {
        let mut m = self.lock();
        m.tiles_total += 1;
        push(&mut m.recent, now);
        push(m.recent_by_job.entry(job).or_default(), now);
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

    /// Tiles a second accepted for `job` over the last minute.
    pub fn job_rate(&self, job: i64, now: f64) -> f64 {
        rate(self.lock().recent_by_job.get(&job), now)
    }

    pub fn forget_job(&self, job: i64) {
        self.lock().recent_by_job.remove(&job);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_count_the_last_minute() {
        let m = Metrics::default();
        for i in 0..11 {
            m.tile(1, "w", 100.0 + f64::from(i) * 0.5);
        }
        assert!((m.job_rate(1, 105.0) - 2.0).abs() < 1e-9);
        assert_eq!(m.job_rate(1, 500.0), 0.0, "nothing recent");
        assert_eq!(m.job_rate(2, 105.0), 0.0);
    }

    #[test]
    fn workers_are_told_apart_by_build() {
        let m = Metrics::default();
        m.asked("a", "build-1", 100.0);
        m.leased("b", "build-2", 100.0);
        m.asked("old", "build-1", 10.0);
        let b = m.builds(Some("build-1"), 101.0);
        assert_eq!((b.compatible, b.other), (1, 1), "old is not recent");
        assert_eq!(m.builds(None, 101.0).compatible, 2);
    }

    #[test]
    fn the_exposition_has_every_family() {
        let m = Metrics::default();
        m.leased("w\"1", "b", 1.0);
        m.tile(1, "w\"1", 2.0);
        let text = m.render(3.0, &[("queued", 4)], 4, &[("running".into(), 1)]);
        for needle in [
            "dusk_tasks{state=\"queued\"} 4",
            "dusk_queue_depth 4",
            "dusk_jobs{state=\"running\"} 1",
            "dusk_tiles_accepted_total 1",
            "dusk_worker_tiles_total{worker=\"w\\\"1\"} 1",
            "# TYPE dusk_tiles_per_second gauge",
        ] {
            assert!(text.contains(needle), "{needle} in\n{text}");
        }
    }
}
