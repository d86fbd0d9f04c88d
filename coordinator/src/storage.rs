//! The data folder: the database, assets by hash, and each job's tiles and
//! frames. Every file is written whole to a temporary name, synced, and
//! renamed into place (then the folder synced), so a crash leaves either
//! the old state or the new, never half a file.
//!
//! ```text
//! DATA/dusk.sqlite            jobs, frames, tasks (queue.rs)
//! DATA/client.token, worker.token, address
//! DATA/assets/<sha256>        uploaded meshes
//! DATA/jobs/<id>/tiles/<task>.png    accepted tiles of unfinished frames
//! DATA/jobs/<id>/frames/<frame>.png  assembled frames (4-digit numbers)
//! ```

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// The coordinator's data folder.
#[derive(Debug, Clone)]
pub struct DataDir {
    root: PathBuf,
}

impl DataDir {
    /// Opens `root`, creating its folders.
    pub fn open(root: &Path) -> std::io::Result<Self> {
        fs::create_dir_all(root.join("assets"))?;
        fs::create_dir_all(root.join("jobs"))?;
        Ok(Self {
            root: root.to_path_buf(),
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn database(&self) -> PathBuf {
        self.root.join("dusk.sqlite")
    }

    pub fn asset(&self, sha256: &str) -> PathBuf {
        self.root.join("assets").join(sha256)
    }

    pub fn job(&self, job: i64) -> PathBuf {
        self.root.join("jobs").join(job.to_string())
    }

    pub fn tile(&self, job: i64, task: i64) -> PathBuf {
        self.job(job).join("tiles").join(format!("{task}.png"))
    }

    pub fn frame(&self, job: i64, frame: u32) -> PathBuf {
        self.job(job).join("frames").join(format!("{frame:04}.png"))
    }
}

/// Writes `bytes` to `file` atomically and durably.
pub fn write_atomic(file: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = file
        .parent()
        .ok_or_else(|| std::io::Error::other("a file needs a folder"))?;
    fs::create_dir_all(dir)?;
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let temp = dir.join(format!(".{name}.{}.tmp", unique()));
    let result = (|| {
        let mut f = File::create(&temp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&temp, file)?;
        File::open(dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = fs::remove_file(&temp);
    }
    result
}

/// A name part no other write in this process uses at the same time.
fn unique() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    format!(
        "{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// The SHA-256 of `bytes` as 64 lowercase hex digits.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Whether `name` looks like a SHA-256 in lowercase hex.
pub fn is_sha256(name: &str) -> bool {
    name.len() == 64
        && name
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
}

/// Removes temporary files a crash left behind under `dir`.
pub fn remove_temporaries(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            remove_temporaries(&path);
        } else if path.extension().is_some_and(|e| e == "tmp") {
            let _ = fs::remove_file(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_are_lowercase_hex() {
        let h = sha256_hex(b"abc");
        assert_eq!(
            h,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert!(is_sha256(&h));
        assert!(!is_sha256(&h.to_uppercase()));
        assert!(!is_sha256("../etc/passwd"));
    }

    #[test]
    fn atomic_writes_leave_no_temporaries() {
        let dir = std::env::temp_dir().join(format!("dusk-storage-{}", std::process::id()));
        let file = dir.join("a/b.png");
        write_atomic(&file, b"one").unwrap();
        write_atomic(&file, b"two").unwrap();
        assert_eq!(fs::read(&file).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.join("a")).unwrap().count(), 1);
        fs::remove_dir_all(dir).unwrap();
    }
}
