//! Objects as files under a folder (by default the data folder): each
//! written whole to a temporary name, synced, renamed into place and the
//! folder synced, so a crash leaves the old object or the new, never half
//! of one (nor a temporary: a write that fails, on a full disk say,
//! removes its own). Keys are checked to stay inside the folder.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Component, Path, PathBuf};

use bytes::Bytes;

use super::ObjectError;

const STORAGE: &str = "data folder";

/// Objects under one folder.
#[derive(Debug, Clone)]
pub struct LocalObjects {
    root: PathBuf,
}

fn io(e: impl std::fmt::Display) -> ObjectError {
    ObjectError::Unavailable {
        storage: STORAGE,
        message: e.to_string(),
    }
}

/// An I/O error of a write: [`ObjectError::Full`] when the disk is full.
fn write_error(e: std::io::Error) -> ObjectError {
    if crate::disk::is_full(&e) {
        ObjectError::Full {
            storage: STORAGE,
            message: e.to_string(),
        }
    } else {
        io(e)
    }
}

impl LocalObjects {
    /// Objects under `root`, creating it.
    pub fn open(root: &Path) -> Result<Self, ObjectError> {
        crate::private::create_dir_all(root)
            .map_err(|e| ObjectError::Config(format!("objects folder {}: {e}", root.display())))?;
        remove_temporaries(root);
        Ok(Self {
            root: root.to_path_buf(),
        })
    }

    /// The file of `key`, refusing keys that would leave the folder.
    fn path(&self, key: &str) -> Result<PathBuf, ObjectError> {
        let relative = Path::new(key.trim_end_matches('/'));
        if relative
            .components()
            .all(|c| matches!(c, Component::Normal(_)))
        {
            Ok(self.root.join(relative))
        } else {
            Err(ObjectError::Config(format!(
                "object key {key:?} is not a plain relative path"
            )))
        }
    }

    async fn blocking<T: Send + 'static>(
        f: impl FnOnce() -> Result<T, ObjectError> + Send + 'static,
    ) -> Result<T, ObjectError> {
        tokio::task::spawn_blocking(f).await.map_err(io)?
    }

    pub async fn put(&self, key: &str, bytes: Bytes) -> Result<(), ObjectError> {
        let file = self.path(key)?;
        Self::blocking(move || write_atomic(&file, &bytes).map_err(write_error)).await
    }

    pub async fn put_file(&self, key: &str, source: &Path) -> Result<(), ObjectError> {
        let file = self.path(key)?;
        let source = source.to_path_buf();
        Self::blocking(move || move_atomic(&source, &file).map_err(write_error)).await
    }

    pub async fn get(&self, key: &str) -> Result<Option<Bytes>, ObjectError> {
        let file = self.path(key)?;
        Self::blocking(move || match fs::read(&file) {
            Ok(bytes) => Ok(Some(Bytes::from(bytes))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io(format!("{}: {e}", file.display()))),
        })
        .await
    }

    pub async fn exists(&self, key: &str) -> Result<bool, ObjectError> {
        Ok(self.path(key)?.is_file())
    }

    pub async fn delete(&self, key: &str) -> Result<(), ObjectError> {
        let file = self.path(key)?;
        Self::blocking(move || match fs::remove_file(&file) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io(format!("{}: {e}", file.display()))),
        })
        .await
    }

    pub async fn delete_prefix(&self, prefix: &str) -> Result<(), ObjectError> {
        let dir = self.path(prefix)?;
        Self::blocking(move || match fs::remove_dir_all(&dir) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io(format!("{}: {e}", dir.display()))),
        })
        .await
    }

    pub async fn list(&self, prefix: &str) -> Result<Vec<String>, ObjectError> {
        let (dir, root) = (self.path(prefix)?, self.root.clone());
        Self::blocking(move || {
            let mut keys = Vec::new();
            collect(&dir, &root, &mut keys).map_err(io)?;
            keys.sort();
            Ok(keys)
        })
        .await
    }

    pub async fn ping(&self) -> Result<(), ObjectError> {
        fs::metadata(&self.root)
            .map(|_| ())
            .map_err(|e| io(format!("{}: {e}", self.root.display())))
    }

    pub fn describe(&self) -> String {
        self.root.display().to_string()
    }
}

/// The keys of the files under `dir`, temporaries left out.
fn collect(dir: &Path, root: &Path, keys: &mut Vec<String>) -> std::io::Result<()> {
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e),
    };
    for entry in entries {
        let path = entry?.path();
        if path.is_dir() {
            collect(&path, root, keys)?;
        } else if path.extension().is_none_or(|e| e != "tmp")
            && let Ok(relative) = path.strip_prefix(root)
        {
            keys.push(relative.to_string_lossy().into_owned());
        }
    }
    Ok(())
}

/// Writes `bytes` to `file` atomically and durably.
/// Moves `source` to `file` durably: the source synced, renamed into
/// place (copied first when it is on another filesystem), the folder
/// synced. The source is gone afterwards either way.
pub fn move_atomic(source: &Path, file: &Path) -> std::io::Result<()> {
    File::open(source)?.sync_all()?;
    let (dir, temp) = temp_beside(file)?;
    if fs::rename(source, file).is_err() {
        let copied = (|| {
            let mut from = File::open(source)?;
            let mut to = crate::private::create_file(&temp)?;
            std::io::copy(&mut from, &mut to)?;
            to.sync_all()?;
            fs::rename(&temp, file)
        })();
        let _ = fs::remove_file(source);
        if copied.is_err() {
            let _ = fs::remove_file(&temp);
        }
        copied?;
    }
    File::open(dir)?.sync_all()
}

pub fn write_atomic(file: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let (dir, temp) = temp_beside(file)?;
    let result = (|| {
        let mut f = crate::private::create_file(&temp)?;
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

/// `file`'s folder, created (private) if missing, and a temporary name
/// beside `file` that [`remove_temporaries`] knows.
fn temp_beside(file: &Path) -> std::io::Result<(&Path, PathBuf)> {
    let dir = file
        .parent()
        .ok_or_else(|| std::io::Error::other("a file needs a folder"))?;
    crate::private::create_dir_all(dir)?;
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok((dir, dir.join(format!(".{name}.{}.tmp", unique()))))
}

/// A name part no other write in this process uses at the same time.
pub(crate) fn unique() -> String {
    use std::sync::atomic::{AtomicU64, Ordering};
    static NEXT: AtomicU64 = AtomicU64::new(0);
    format!(
        "{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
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

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dusk-objects-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn atomic_writes_leave_no_temporaries() {
        let dir = temp("atomic");
        let file = dir.join("a/b.png");
        write_atomic(&file, b"one").unwrap();
        write_atomic(&file, b"two").unwrap();
        assert_eq!(fs::read(&file).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.join("a")).unwrap().count(), 1);
        fs::remove_dir_all(dir).unwrap();
    }

    #[tokio::test]
    async fn keys_stay_inside_the_folder() {
        let dir = temp("confined");
        let o = LocalObjects::open(&dir).unwrap();
        for bad in ["../x", "/etc/passwd", "a/../../b", ""] {
            assert!(o.put(bad, Bytes::from_static(b"x")).await.is_err(), "{bad}");
        }
        o.put("jobs/1/frames/0000.png", Bytes::from_static(b"f"))
            .await
            .unwrap();
        assert_eq!(o.list("jobs/1/").await.unwrap(), ["jobs/1/frames/0000.png"]);
        o.delete_prefix("jobs/1/").await.unwrap();
        assert!(o.get("jobs/1/frames/0000.png").await.unwrap().is_none());
        fs::remove_dir_all(dir).unwrap();
    }
}
