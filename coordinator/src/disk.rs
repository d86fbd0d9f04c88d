//! The data folder's disk: telling a full disk from other faults, and
//! how much the folder holds and how much room is left (for `/metrics`).
//!
//! A full disk is not a coordinator fault but a condition that passes:
//! every write that meets it (the SQLite store, the objects in the data
//! folder, the upload spool) is refused with `507 insufficient_storage`
//! and changes nothing, and the coordinator carries on as soon as space
//! returns, without a restart. So it is named apart from other I/O
//! errors ([`is_full`]), and the room left is measured ([`Sampler`]) so
//! that it can be watched and alerted on before it runs out.
//!
//! The folder's size is walked by a background task every
//! [`SAMPLE_SECONDS`], not on every scrape: a data folder of a long job
//! holds thousands of tiles, and a scrape must stay cheap.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

/// How often the data folder is measured, seconds.
pub const SAMPLE_SECONDS: u64 = 5;

/// Whether an I/O error means the disk (or the user's quota) is full.
pub fn is_full(e: &std::io::Error) -> bool {
    const ENOSPC: i32 = 28;
    const EDQUOT: i32 = 122;
    e.kind() == std::io::ErrorKind::StorageFull
        || e.kind() == std::io::ErrorKind::QuotaExceeded
        || matches!(e.raw_os_error(), Some(ENOSPC | EDQUOT))
}

/// The last measure of the data folder, shared with `/metrics`.
#[derive(Debug, Default)]
pub struct Usage {
    /// Bytes the folder's files take on disk (as `du` counts them).
    bytes: AtomicU64,
    /// Bytes free on its filesystem, to an unprivileged writer.
    free: AtomicU64,
}

/// One measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Measure {
    pub bytes: u64,
    pub free: u64,
}

impl Usage {
    /// The latest measure (zeros before the first).
    pub fn get(&self) -> Measure {
        Measure {
            bytes: self.bytes.load(Relaxed),
            free: self.free.load(Relaxed),
        }
    }

    fn set(&self, m: Measure) {
        self.bytes.store(m.bytes, Relaxed);
        self.free.store(m.free, Relaxed);
    }
}

/// Measures `dir` now (blocking: a walk of the folder).
pub fn measure(dir: &Path) -> std::io::Result<Measure> {
    let stat = rustix::fs::statvfs(dir).map_err(std::io::Error::from)?;
    Ok(Measure {
        bytes: walk(dir),
        free: stat.f_bavail.saturating_mul(stat.f_frsize),
    })
}

/// The bytes the files under `dir` take on disk; what vanishes during
/// the walk (a tile deleted by assembly) is skipped.
fn walk(dir: &Path) -> u64 {
    use std::os::unix::fs::MetadataExt;
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut total = 0u64;
    for entry in entries.flatten() {
        let Ok(meta) = entry.metadata() else { continue };
        total = total.saturating_add(if meta.is_dir() {
            meta.blocks() * 512 + walk(&entry.path())
        } else {
            meta.blocks() * 512
        });
    }
    total
}

/// Measures the data folder every [`SAMPLE_SECONDS`] into `usage`.
#[derive(Debug)]
pub struct Sampler {
    pub dir: PathBuf,
    pub usage: std::sync::Arc<Usage>,
}

impl Sampler {
    /// Runs until the process ends.
    pub async fn run(self) {
        let mut tick = tokio::time::interval(Duration::from_secs(SAMPLE_SECONDS));
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tick.tick().await;
            let dir = self.dir.clone();
            match tokio::task::spawn_blocking(move || measure(&dir)).await {
                Ok(Ok(m)) => self.usage.set(m),
                Ok(Err(e)) => tracing::warn!("measuring the data folder: {e}"),
                Err(e) => tracing::warn!("measuring the data folder: {e}"),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_disk_is_told_from_other_faults() {
        assert!(is_full(&std::io::Error::from_raw_os_error(28)));
        assert!(is_full(&std::io::Error::from_raw_os_error(122)));
        assert!(is_full(&std::io::Error::from(
            std::io::ErrorKind::StorageFull
        )));
        assert!(!is_full(&std::io::Error::from_raw_os_error(5)), "EIO");
        assert!(!is_full(&std::io::Error::from(
            std::io::ErrorKind::PermissionDenied
        )));
    }

    #[test]
    fn a_folder_is_measured_with_its_subfolders() {
        let dir = std::env::temp_dir().join(format!("dusk-disk-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("a/b")).unwrap();
        let empty = measure(&dir).unwrap();
        std::fs::write(dir.join("a/b/f"), vec![1u8; 64 << 10]).unwrap();
        let full = measure(&dir).unwrap();
        assert!(full.bytes >= empty.bytes + (64 << 10), "{empty:?} {full:?}");
        assert!(full.free > 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
