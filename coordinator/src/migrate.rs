//! `dusk-coordinator migrate`: moving an embedded farm onto PostgreSQL and S3.

use std::path::Path;

use crate::objects::S3Options;

/// A failure to migrate.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct MigrateError(String);

/// Copies the farm in `data` to `database` and `objects`.
pub async fn run(
    data: &Path,
    database: &str,
    objects: &str,
    s3: &S3Options,
) -> Result<String, MigrateError> {
    let _ = (data, database, objects, s3);
    Err(MigrateError("migrate is not built yet".into()))
}
