//! Every row of a store, as stored: what `dusk-coordinator migrate`
//! copies from an embedded farm to PostgreSQL and then compares to verify
//! the copy. Integers are i64 and booleans bool on both stores.

/// A `jobs` row.
#[derive(Debug, Clone, PartialEq)]
pub struct JobRow {
    pub id: i64,
    pub name: String,
    pub priority: i64,
    pub state: String,
    pub error: Option<String>,
    pub max_attempts: i64,
    pub created: f64,
    pub scene: String,
    pub width: i64,
    pub height: i64,
    pub tile: i64,
    pub build: Option<String>,
    pub client_token: Option<String>,
    pub requires: Vec<String>,
    /// Schema 8: first lease, end, the submission's overrides.
    pub started: Option<f64>,
    pub ended: Option<f64>,
    pub overrides: Option<String>,
}

/// A `frames` row.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRow {
    pub job_id: i64,
    pub frame: i64,
    pub time: f64,
    pub tiles_total: i64,
    pub tiles_done: i64,
    pub wall_seconds: f64,
    pub cpu_seconds: f64,
    pub variance: String,
    pub pixels: i64,
    pub passes: i64,
    pub written: bool,
    pub assembly_replica: Option<String>,
    pub assembly_expires: Option<f64>,
    pub generation: i64,
    pub written_generation: Option<i64>,
    /// Schema 8: when the current generation's image was stored.
    pub written_at: Option<f64>,
}

/// A `tasks` row.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRow {
    pub id: i64,
    pub job_id: i64,
    pub frame: i64,
    pub rect: [i64; 4],
    pub rank: i64,
    pub state: String,
    pub epoch: i64,
    pub worker: Option<String>,
    pub lease_expires: Option<f64>,
    pub attempts: i64,
    pub last_error: Option<String>,
}

/// A `failures` row.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct FailureRow {
    pub task_id: i64,
    pub job_id: i64,
    pub worker: String,
}

/// An `acceptances` row.
#[derive(Debug, Clone, PartialEq)]
pub struct AcceptanceRow {
    pub task_id: i64,
    pub epoch: i64,
    pub job_id: i64,
    pub worker: String,
    pub replica: String,
    pub accepted_at: f64,
}

/// The rows of a set of jobs, each table ordered by its key.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    pub jobs: Vec<JobRow>,
    pub frames: Vec<FrameRow>,
    pub tasks: Vec<TaskRow>,
    pub failures: Vec<FailureRow>,
    pub acceptances: Vec<AcceptanceRow>,
    /// The smallest id a new job may take (ids of deleted jobs are never
    /// given again).
    pub next_job_id: i64,
}

/// What an import did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImportCounts {
    /// Jobs copied now, with all their rows.
    pub copied: usize,
    /// Jobs the target had already (a run again): left as they are.
    pub present: usize,
}

impl Snapshot {
    /// The rows of the jobs in `ids` only.
    pub fn only(&self, ids: &std::collections::BTreeSet<i64>) -> Self {
        Self {
            jobs: self
                .jobs
                .iter()
                .filter(|r| ids.contains(&r.id))
                .cloned()
                .collect(),
            frames: self
                .frames
                .iter()
                .filter(|r| ids.contains(&r.job_id))
                .cloned()
                .collect(),
            tasks: self
                .tasks
                .iter()
                .filter(|r| ids.contains(&r.job_id))
                .cloned()
                .collect(),
            failures: self
                .failures
                .iter()
                .filter(|r| ids.contains(&r.job_id))
                .cloned()
                .collect(),
            acceptances: self
                .acceptances
                .iter()
                .filter(|r| ids.contains(&r.job_id))
                .cloned()
                .collect(),
            next_job_id: self.next_job_id,
        }
    }

    /// The first job whose rows differ between `self` and `other`, with a
    /// word on what differs.
    pub fn first_difference(&self, other: &Self) -> Option<(i64, &'static str)> {
        for job in &self.jobs {
            let id = job.id;
            let theirs = other.jobs.iter().find(|r| r.id == id);
            if theirs != Some(job) {
                return Some((id, "the job row"));
            }
            let mine = self.only(&[id].into());
            let theirs = other.only(&[id].into());
            if mine.frames != theirs.frames {
                return Some((id, "its frames"));
            }
            if mine.tasks != theirs.tasks {
                return Some((id, "its tasks"));
            }
            let (mut a, mut b) = (mine.failures, theirs.failures);
            a.sort();
            b.sort();
            if a != b {
                return Some((id, "its failures"));
            }
            if mine.acceptances != theirs.acceptances {
                return Some((id, "its acceptance records"));
            }
        }
        None
    }
}
