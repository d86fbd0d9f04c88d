//! `dusk-coordinator migrate`: moving an embedded farm (SQLite and the data
//! folder) onto PostgreSQL and S3, so that a farm that outgrew one machine
//! keeps its history.
//!
//! Rows are copied a job at a time in one transaction: a job the target
//! already has is left as it is, so the command can be run again (after an
//! interruption, say) and copies only what is missing. Objects (assets,
//! accepted tiles of unfinished frames, assembled frames) are copied under
//! the same keys, each read back and compared byte for byte. Finally every
//! copied job's rows are read back from the target and compared with the
//! source's, field by field. Stop the embedded coordinator first; start
//! the replicas on the target after.

use std::collections::BTreeSet;
use std::path::Path;

use crate::objects::{LocalObjects, ObjectError, Objects, S3Options};
use crate::store::{PostgresStore, SqliteStore, Store, StoreError};

/// A failure to migrate, saying which side and what.
#[derive(Debug, thiserror::Error)]
pub enum MigrateError {
    #[error("{0}")]
    Usage(String),
    #[error("the embedded farm's database: {0}")]
    Source(StoreError),
    #[error("the target database: {0}")]
    Target(StoreError),
    #[error("objects: {0}")]
    Objects(#[from] ObjectError),
    #[error("verifying the copy: {0}")]
    Verify(String),
}

/// What a migration did.
#[derive(Debug, Default)]
struct Counts {
    jobs_copied: usize,
    jobs_present: usize,
    frames: usize,
    tasks: usize,
    acceptances: usize,
    objects_copied: usize,
    objects_present: usize,
    bytes_copied: u64,
}

impl std::fmt::Display for Counts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "migrated: {} job(s) copied, {} already there; {} frames, {} tasks, {} acceptance records verified; \
             {} object(s) copied ({} bytes), {} already there, all read back identical",
            self.jobs_copied,
            self.jobs_present,
            self.frames,
            self.tasks,
            self.acceptances,
            self.objects_copied,
            self.bytes_copied,
            self.objects_present
        )
    }
}

/// Copies the farm in `data` to `database` and `objects`, and verifies it.
pub async fn run(
    data: &Path,
    database: &str,
    objects: &str,
    s3: &S3Options,
) -> Result<String, MigrateError> {
    let file = data.join("dusk.sqlite");
    if !file.is_file() {
        return Err(MigrateError::Usage(format!(
            "--data {}: no embedded farm there (no dusk.sqlite)",
            data.display()
        )));
    }
    if !(database.starts_with("postgres://") || database.starts_with("postgresql://")) {
        return Err(MigrateError::Usage(
            "--to-database: expected postgres://USER[:PASS]@HOST:PORT/DB".into(),
        ));
    }
    if !objects.starts_with("s3://") {
        return Err(MigrateError::Usage(
            "--to-objects: expected s3://BUCKET/PREFIX".into(),
        ));
    }
    let source = SqliteStore::open(&file)
        .await
        .map_err(MigrateError::Source)?;
    let source_objects = Objects::Local(LocalObjects::open(data)?);
    let target = PostgresStore::connect(database)
        .await
        .map_err(MigrateError::Target)?;
    let target_objects = Objects::open(Some(objects), data, s3)?;

    let snapshot = source.export().await.map_err(MigrateError::Source)?;
    let imported = target
        .import(&snapshot)
        .await
        .map_err(MigrateError::Target)?;
    let mut counts = Counts {
        jobs_copied: imported.copied,
        jobs_present: imported.present,
        frames: snapshot.frames.len(),
        tasks: snapshot.tasks.len(),
        acceptances: snapshot.acceptances.len(),
        ..Counts::default()
    };
    copy_objects(&source_objects, &target_objects, &mut counts).await?;

    let ids: BTreeSet<i64> = snapshot.jobs.iter().map(|j| j.id).collect();
    let copied = target
        .export()
        .await
        .map_err(MigrateError::Target)?
        .only(&ids);
    if let Some((job, what)) = snapshot.first_difference(&copied) {
        return Err(MigrateError::Verify(format!(
            "job {job}: {what} differ between the embedded farm and the target (has the target \
             farm run this job since an earlier migration? then it has moved on, and the embedded \
             copy is stale)"
        )));
    }
    Ok(counts.to_string())
}

/// Copies every asset and job object missing or different in the target.
async fn copy_objects(
    from: &Objects,
    to: &Objects,
    counts: &mut Counts,
) -> Result<(), MigrateError> {
    let mut keys = from.list("assets/").await?;
    keys.extend(from.list("jobs/").await?);
    for key in keys {
        let Some(bytes) = from.get(&key).await? else {
            continue; // deleted meanwhile (a frame's tiles, once it is written)
        };
        if to.get(&key).await?.as_ref() == Some(&bytes) {
            counts.objects_present += 1;
            continue;
        }
        to.put(&key, bytes.clone()).await?;
        if to.get(&key).await?.as_ref() != Some(&bytes) {
            return Err(MigrateError::Verify(format!(
                "object {key} reads back different from what was written"
            )));
        }
        counts.objects_copied += 1;
        counts.bytes_copied += bytes.len() as u64;
    }
    Ok(())
}
