//! A job's output format (`png`, `png16`, `exr`): where the store keeps
//! it, which workers may render it, and each replica's cache of it.
//!
//! The format is kept in the job's `requires` column as a reserved tag,
//! `format:png16` or `format:exr` (a PNG job has none), and a worker whose
//! lease requests list the `formats` feature is given those tags on top of
//! its own. So the lease queries, unchanged, hand a PNG16 or EXR job only
//! to workers that can write it; workers older than formats (which send
//! no such feature) and coordinator replicas older than formats (which
//! never give a worker these tags: `:` is not allowed in a real tag) never
//! take one, and PNG jobs run as before everywhere. No schema migration,
//! and an exported job carries its format with it. The views split the
//! reserved tag back out, so `requires` shows only the user's tags.

use std::collections::HashMap;
use std::sync::Mutex;

use dusk_renderer::film::Format;

use crate::store::{Store, StoreError};

/// The lease-request feature of workers that render every format.
pub const FEATURE: &str = "formats";

/// The prefix of the reserved tags.
const PREFIX: &str = "format:";

/// The reserved tag of a format (none for PNG, which every worker writes).
pub fn requirement(format: Format) -> Option<String> {
    (format != Format::Png).then(|| format!("{PREFIX}{format}"))
}

/// Whether a tag is a reserved format tag, not a user's.
pub fn is_reserved(tag: &str) -> bool {
    tag.starts_with(PREFIX)
}

/// The format a job's stored `requires` names (PNG when none).
pub fn of_requires(requires: &[String]) -> Format {
    requires
        .iter()
        .filter_map(|t| t.strip_prefix(PREFIX)?.parse().ok())
        .next()
        .unwrap_or_default()
}

/// The user's tags of a stored `requires` or a worker's stored tags.
pub fn user_tags(tags: &[String]) -> Vec<String> {
    tags.iter().filter(|t| !is_reserved(t)).cloned().collect()
}

/// The tags a worker is matched with: its own, and the reserved tags of
/// every format when it lists the `formats` feature.
pub fn worker_tags(tags: &[String], features: &[String]) -> Vec<String> {
    let mut out = tags.to_vec();
    if features.iter().any(|f| f == FEATURE) {
        out.extend(Format::ALL.into_iter().filter_map(requirement));
    }
    out
}

/// This replica's cache of job formats: a job's format never changes, so
/// once read from the store it is good for the job's life.
#[derive(Debug, Default)]
pub struct FormatCache {
    formats: Mutex<HashMap<i64, Format>>,
}

/// Entries past which the cache starts again (a bound, never reached by a
/// farm's live jobs).
const MAX_CACHED: usize = 100_000;

impl FormatCache {
    /// Job `job`'s format, from the cache or the store.
    pub async fn get(&self, store: &dyn Store, job: i64) -> Result<Format, StoreError> {
        if let Some(f) = self.lock().get(&job) {
            return Ok(*f);
        }
        let format = of_requires(&store.job(job).await?.requires);
        self.remember(job, format);
        Ok(format)
    }

    /// Records a job's format (known at submission, or from its record).
    pub fn remember(&self, job: i64, format: Format) {
        let mut formats = self.lock();
        if formats.len() >= MAX_CACHED {
            formats.clear();
        }
        formats.insert(job, format);
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<i64, Format>> {
        self.formats.lock().unwrap_or_else(|p| p.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::bad_tag;

    fn strings(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn a_format_round_trips_through_requires() {
        for f in Format::ALL {
            let mut requires = strings(&["gpu"]);
            requires.extend(requirement(f));
            assert_eq!(of_requires(&requires), f);
            assert_eq!(user_tags(&requires), ["gpu"]);
        }
        assert_eq!(requirement(Format::Png), None);
        assert_eq!(of_requires(&[]), Format::Png);
    }

    #[test]
    fn reserved_tags_are_not_tags_a_user_can_give() {
        for f in [Format::Png16, Format::Exr] {
            let tag = requirement(f).unwrap();
            assert!(bad_tag(&tag).is_some(), "{tag}");
            assert!(is_reserved(&tag));
        }
    }

    #[test]
    fn only_workers_with_the_feature_get_the_format_tags() {
        let own = strings(&["big"]);
        assert_eq!(worker_tags(&own, &strings(&["drain"])), own);
        let tags = worker_tags(&own, &strings(&["drain", "formats"]));
        assert_eq!(tags, ["big", "format:png16", "format:exr"]);
    }
}
