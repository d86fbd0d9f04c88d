//! The mesh cache: assets named by the SHA-256 of their bytes, kept in one
//! folder that all the workers of a machine share.
//!
//! A job's scene names its meshes by hash (the coordinator rewrote the
//! paths), so a file in the cache is valid for every job that names it and
//! never needs invalidating. Three rules keep sharing safe without locks:
//!
//! - nothing is stored unverified: bytes are hashed before they are given a
//!   name, so a truncated or corrupted download never becomes a cache file;
//! - a file appears under its name only by `rename` from a temporary file
//!   in the same folder, which is atomic: another worker reading it sees
//!   the whole file or none (two workers storing the same asset write the
//!   same bytes, so whichever rename wins is right);
//! - files already there are re-hashed once per process before use, so a
//!   file damaged on disk is replaced rather than rendered.
//!
//! Names are checked to be 64 lowercase hex digits before they touch the
//! file system, so a scene cannot point a mesh outside the cache.
//!
//! The folder is kept under a size limit, least recently used first: a
//! lookup sets the asset's modification time to now, before hashing it,
//! and [`AssetCache::make_room`] (run before a scene's downloads and after
//! the scene is loaded) deletes the oldest assets until the folder fits.
//! It never deletes the scene's own assets, nor any used in the last
//! [`EVICTION_GRACE`], so an asset another worker has just looked up (and
//! is about to load) stays; the folder may exceed the limit by those. A
//! deleted asset is simply downloaded again when a job names it; a render
//! never needs the file after its scene is loaded.

use std::collections::HashSet;
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, SystemTime};

use sha2::{Digest, Sha256};

/// An asset that cannot be used or stored.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    #[error("mesh {0:?} is not an asset name (the 64 lowercase hex digits of a SHA-256)")]
    BadName(String),
    #[error("asset {expected}: the downloaded bytes hash to {actual}")]
    HashMismatch { expected: String, actual: String },
    #[error("asset cache {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
}

impl AssetError {
    /// A fault of this machine (disk full, permissions), not of the job.
    pub fn is_local(&self) -> bool {
        matches!(self, Self::Io { .. })
    }
}

/// How recently used an asset must not be to be deleted for space.
pub const EVICTION_GRACE: Duration = Duration::from_secs(600);
/// How old a temporary file must be to count as a dead download's.
const TEMP_GRACE: Duration = Duration::from_secs(24 * 3600);

/// The folder of verified assets.
#[derive(Debug)]
pub struct AssetCache {
    dir: PathBuf,
    /// The folder's size limit in bytes.
    limit: u64,
    /// Names hashed (or stored) by this process.
    verified: HashSet<String>,
}

/// Makes temporary file names unique within the process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

impl AssetCache {
    /// Opens (creating if needed) the cache folder, kept under `limit`
    /// bytes.
    pub fn open(dir: &Path, limit: u64) -> Result<Self, AssetError> {
        std::fs::create_dir_all(dir).map_err(|source| AssetError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            limit,
            verified: HashSet::new(),
        })
    }

    /// The folder; a scene's `asset_dir` once its meshes are in it.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The asset's file if the cache has it with the right bytes; `None`
    /// when it must be downloaded (missing, deleted for space by another
    /// worker, or damaged: the download then replaces it). Marks the file
    /// used first, so that no worker deletes it for space while this one
    /// hashes and loads it.
    pub fn lookup(&mut self, sha256: &str) -> Result<Option<PathBuf>, AssetError> {
        check_name(sha256)?;
        let path = self.dir.join(sha256);
        match touch(&path) {
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                self.verified.remove(sha256);
                return Ok(None);
            }
            result => warn_untouched(&path, result),
        }
        if self.verified.contains(sha256) {
            return Ok(Some(path));
        }
        let mut file = match File::open(&path) {
            Ok(file) => file,
            Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(AssetError::Io { path, source }),
        };
        let mut hasher = Sha256::new();
        io::copy(&mut file, &mut hasher).map_err(|source| AssetError::Io {
            path: path.clone(),
            source,
        })?;
        if hex(&hasher.finalize()) != sha256 {
            tracing::warn!(
                asset = sha256,
                "cached asset is damaged; downloading it again"
            );
            return Ok(None);
        }
        self.verified.insert(sha256.to_string());
        Ok(Some(path))
    }

    /// Marks assets used now (a job's meshes, whose scene is kept in
    /// memory, are then not the first to go).
    pub fn mark_used<'a>(&self, names: impl IntoIterator<Item = &'a str>) {
        for name in names {
            if check_name(name).is_ok() {
                let path = self.dir.join(name);
                match touch(&path) {
                    Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                    result => warn_untouched(&path, result),
                }
            }
        }
    }

    /// Forgets that this process verified `sha256` (its file went away).
    pub fn forget(&mut self, sha256: &str) {
        self.verified.remove(sha256);
    }

    /// Verifies `bytes` against their name and stores them; the file's path.
    pub fn store(&mut self, sha256: &str, bytes: &[u8]) -> Result<PathBuf, AssetError> {
        check_name(sha256)?;
        let actual = sha256_hex(bytes);
        if actual != sha256 {
            return Err(AssetError::HashMismatch {
                expected: sha256.to_string(),
                actual,
            });
        }
        let path = self.dir.join(sha256);
        let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
        let temp = self
            .dir
            .join(format!(".{sha256}.{}.{n}.tmp", std::process::id()));
        let written = write_new(&temp, bytes).and_then(|()| std::fs::rename(&temp, &path));
        if let Err(source) = written {
            let _ = std::fs::remove_file(&temp);
            return Err(AssetError::Io { path, source });
        }
        self.verified.insert(sha256.to_string());
        Ok(path)
    }

    /// Deletes the least recently used assets until the folder fits its
    /// limit, but none in `keep` (the scene just loaded) and none used
    /// within [`EVICTION_GRACE`]: each file's time is read again just
    /// before it goes, so an asset another worker has looked up since the
    /// listing stays. Temporary files of downloads that died go too. Space is best effort: a failure is
    /// logged, never a task's problem.
    pub fn make_room<'a>(&mut self, keep: impl IntoIterator<Item = &'a str>) {
        let keep: HashSet<&str> = keep.into_iter().collect();
        let Listing {
            mut assets,
            dead_downloads,
        } = match self.listing() {
            Ok(listing) => listing,
            Err(e) => {
                tracing::warn!("asset cache {}: {e}", self.dir.display());
                return;
            }
        };
        for temp in dead_downloads {
            let _ = std::fs::remove_file(temp);
        }
        let mut total: u64 = assets.iter().map(|a| a.bytes).sum();
        assets.sort_by_key(|a| a.used);
        for asset in assets {
            if total <= self.limit {
                break;
            }
            let path = self.dir.join(&asset.name);
            let used = std::fs::metadata(&path).and_then(|m| m.modified());
            if keep.contains(asset.name.as_str()) || used.is_ok_and(|t| within(t, EVICTION_GRACE)) {
                continue;
            }
            match std::fs::remove_file(&path) {
                Ok(()) => {
                    tracing::info!(
                        asset = asset.name,
                        bytes = asset.bytes,
                        "asset deleted for space"
                    );
                }
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => {
                    tracing::warn!(asset = asset.name, "cannot delete the asset: {e}");
                    continue;
                }
            }
            total -= asset.bytes;
            self.verified.remove(&asset.name);
        }
    }

    /// The folder's assets with their sizes and last use, and the
    /// temporary files of downloads that died (killed worker, full disk;
    /// a live one is renamed into place within seconds of its last
    /// write, so one untouched for [`TEMP_GRACE`] is dead). Anything else
    /// is left out.
    fn listing(&self) -> io::Result<Listing> {
        let mut listing = Listing::default();
        for entry in std::fs::read_dir(&self.dir)? {
            let entry = entry?;
            let Some(name) = entry.file_name().to_str().map(str::to_string) else {
                continue;
            };
            let meta = match entry.metadata() {
                Ok(meta) => meta,
                // Deleted by another worker while listing.
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(e) => return Err(e),
            };
            if name.starts_with('.') && name.ends_with(".tmp") {
                if !meta.modified().is_ok_and(|t| within(t, TEMP_GRACE)) {
                    listing.dead_downloads.push(entry.path());
                }
            } else if check_name(&name).is_ok() {
                listing.assets.push(CachedAsset {
                    name,
                    bytes: meta.len(),
                    used: meta.modified()?,
                });
            }
        }
        Ok(listing)
    }
}

/// What [`AssetCache::listing`] finds.
#[derive(Default)]
struct Listing {
    assets: Vec<CachedAsset>,
    dead_downloads: Vec<PathBuf>,
}

/// An asset file, for eviction.
struct CachedAsset {
    name: String,
    bytes: u64,
    used: SystemTime,
}

/// Whether a file time is within `span` of now (or ahead of it).
fn within(time: SystemTime, span: Duration) -> bool {
    match SystemTime::now().duration_since(time) {
        Ok(ago) => ago < span,
        Err(_) => true,
    }
}

/// Marks an asset as used now (its modification time: the cache's
/// last-use clock).
fn touch(path: &Path) -> io::Result<()> {
    File::options()
        .write(true)
        .open(path)?
        .set_modified(SystemTime::now())
}

/// An asset whose use cannot be recorded is still used; it may only be
/// deleted for space sooner than it should.
fn warn_untouched(path: &Path, result: io::Result<()>) {
    if let Err(e) = result {
        tracing::warn!("cannot mark {} as used: {e}", path.display());
    }
}

/// Writes a file that must not exist yet, through to the disk (so that a
/// crash cannot leave a named file with missing bytes).
fn write_new(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut file = File::create_new(path)?;
    file.write_all(bytes)?;
    file.sync_all()
}

/// Refuses anything but 64 lowercase hex digits.
pub fn check_name(name: &str) -> Result<(), AssetError> {
    let ok = name.len() == 64
        && name
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
    if ok {
        Ok(())
    } else {
        Err(AssetError::BadName(name.to_string()))
    }
}

/// The SHA-256 of `bytes` as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

fn hex(digest: &[u8]) -> String {
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder under the system's temporary folder.
    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dusk-worker-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn hashes_are_lowercase_hex_sha256() {
        assert_eq!(
            sha256_hex(b"test"),
            "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08"
        );
    }

    #[test]
    fn stored_assets_are_found_again() {
        let dir = temp_dir("store");
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        let bytes = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        let name = sha256_hex(bytes);
        assert_eq!(cache.lookup(&name).unwrap(), None);
        let path = cache.store(&name, bytes).unwrap();
        assert_eq!(path, dir.join(&name));
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        // A second process (a fresh cache) verifies and uses the file.
        let mut other = AssetCache::open(&dir, u64::MAX).unwrap();
        assert_eq!(other.lookup(&name).unwrap(), Some(path));
        // No temporary files are left behind.
        let entries: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(entries.len(), 1);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn bytes_with_the_wrong_hash_are_refused() {
        let dir = temp_dir("mismatch");
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        let name = sha256_hex(b"what was uploaded");
        let err = cache.store(&name, b"what arrived").unwrap_err();
        assert!(matches!(&err, AssetError::HashMismatch { expected, .. } if *expected == name));
        assert!(!err.is_local());
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "nothing stored"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_damaged_cache_file_is_downloaded_again() {
        let dir = temp_dir("damaged");
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        let bytes = b"the real bytes";
        let name = sha256_hex(bytes);
        std::fs::write(dir.join(&name), b"the real by").unwrap();
        assert_eq!(cache.lookup(&name).unwrap(), None);
        cache.store(&name, bytes).unwrap();
        assert_eq!(cache.lookup(&name).unwrap(), Some(dir.join(&name)));
        assert_eq!(std::fs::read(dir.join(&name)).unwrap(), bytes);
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// Sets a file's last use to `ago` before now.
    fn used_ago(path: &Path, ago: Duration) {
        File::options()
            .write(true)
            .open(path)
            .unwrap()
            .set_modified(SystemTime::now() - ago)
            .unwrap();
    }

    fn names_in(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn the_least_recently_used_assets_go_when_the_folder_is_over_its_limit() {
        let dir = temp_dir("evict");
        let mut cache = AssetCache::open(&dir, 100).unwrap();
        let [a, b, c, d] = [[b'a'; 40], [b'b'; 40], [b'c'; 40], [b'd'; 40]];
        let [na, nb, nc, nd] = [&a, &b, &c, &d].map(|bytes| sha256_hex(bytes));
        for (name, bytes) in [(&na, &a), (&nb, &b), (&nc, &c), (&nd, &d)] {
            cache.store(name, bytes).unwrap();
        }
        // Another worker has verified b.
        let mut other = AssetCache::open(&dir, u64::MAX).unwrap();
        assert!(other.lookup(&nb).unwrap().is_some());
        used_ago(&dir.join(&na), EVICTION_GRACE * 4);
        used_ago(&dir.join(&nb), EVICTION_GRACE * 3);
        used_ago(&dir.join(&nc), EVICTION_GRACE * 2);
        // 160 bytes: a is kept (the scene just loaded), then the oldest
        // others go until it fits: b and c; d is recent.
        cache.make_room([na.as_str()]);
        let mut kept = vec![na.clone(), nd.clone()];
        kept.sort();
        assert_eq!(names_in(&dir), kept);
        // The other worker notices that b is gone.
        assert_eq!(other.lookup(&nb).unwrap(), None);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn recently_used_assets_stay_even_over_the_limit() {
        let dir = temp_dir("grace");
        let mut cache = AssetCache::open(&dir, 10).unwrap();
        for bytes in [b"first asset", b"other asset"] {
            cache.store(&sha256_hex(bytes), bytes).unwrap();
        }
        cache.make_room([]);
        assert_eq!(names_in(&dir).len(), 2);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn an_asset_deleted_by_another_worker_is_downloaded_again() {
        let dir = temp_dir("gone");
        let bytes = b"v 1 2 3\n";
        let name = sha256_hex(bytes);
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        cache.store(&name, bytes).unwrap();
        assert!(cache.lookup(&name).unwrap().is_some(), "verified");
        // Another worker's make_room deletes it.
        std::fs::remove_file(dir.join(&name)).unwrap();
        assert_eq!(cache.lookup(&name).unwrap(), None);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn scenes_in_memory_mark_their_assets_used() {
        let dir = temp_dir("mark");
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        let name = sha256_hex(b"kept in memory");
        cache.store(&name, b"kept in memory").unwrap();
        used_ago(&dir.join(&name), EVICTION_GRACE * 2);
        cache.mark_used([name.as_str(), "not-a-name", &sha256_hex(b"absent")]);
        let used = std::fs::metadata(dir.join(&name))
            .unwrap()
            .modified()
            .unwrap();
        assert!(within(used, EVICTION_GRACE));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn temporary_files_of_dead_downloads_are_cleared() {
        let dir = temp_dir("temps");
        let mut cache = AssetCache::open(&dir, 0).unwrap();
        let (old, live) = (dir.join(".abc.1.0.tmp"), dir.join(".abc.2.0.tmp"));
        std::fs::write(&old, b"half a mesh").unwrap();
        std::fs::write(&live, b"being written").unwrap();
        used_ago(&old, TEMP_GRACE * 2);
        used_ago(&live, EVICTION_GRACE * 2);
        cache.make_room([]);
        assert_eq!(names_in(&dir), vec![".abc.2.0.tmp".to_string()]);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn a_lookup_marks_the_asset_used() {
        let dir = temp_dir("touch");
        let bytes = b"v 0 0 0\n";
        let name = sha256_hex(bytes);
        AssetCache::open(&dir, u64::MAX)
            .unwrap()
            .store(&name, bytes)
            .unwrap();
        let path = dir.join(&name);
        used_ago(&path, EVICTION_GRACE * 2);
        let used = || std::fs::metadata(&path).unwrap().modified().unwrap();
        let before = used();
        let mut fresh = AssetCache::open(&dir, u64::MAX).unwrap();
        fresh.lookup(&name).unwrap().unwrap();
        assert!(used() > before + EVICTION_GRACE, "hashed and marked");
        used_ago(&path, EVICTION_GRACE * 2);
        fresh.lookup(&name).unwrap().unwrap();
        assert!(used() > before + EVICTION_GRACE, "already verified, marked");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn names_that_are_not_hashes_never_reach_the_disk() {
        let dir = temp_dir("names");
        let mut cache = AssetCache::open(&dir, u64::MAX).unwrap();
        let upper = sha256_hex(b"x").to_uppercase();
        for bad in [
            "../../etc/passwd",
            "assets/torus.obj",
            "",
            &upper,
            &"a".repeat(63),
        ] {
            assert!(
                matches!(cache.lookup(bad), Err(AssetError::BadName(_))),
                "{bad}"
            );
            assert!(
                matches!(cache.store(bad, b"x"), Err(AssetError::BadName(_))),
                "{bad}"
            );
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
