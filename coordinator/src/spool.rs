//! Request bodies too large to hold in memory (assets, up to 256 MiB),
//! written to a file in `DATA/spool/` as they arrive and hashed on the
//! way, so that an upload costs a buffer, not its size. The file is
//! removed when the [`Spooled`] is dropped, unless it was handed on
//! ([`Spooled::into_path`]); files a crash left are removed at start
//! ([`clear`]). A full disk refuses the upload with `507` and leaves no
//! partial file (the [`Spooled`] is dropped with its file).

use std::path::{Path, PathBuf};

use axum::body::Body;
use futures_util::StreamExt;
use sha2::{Digest, Sha256};
use tokio::io::AsyncWriteExt;

use crate::error::ApiError;

/// The spool folder of a data folder.
fn folder(data: &Path) -> PathBuf {
    data.join("spool")
}

/// Removes what a previous run left in the spool.
pub fn clear(data: &Path) {
    let _ = std::fs::remove_dir_all(folder(data));
}

/// A request body on disk.
#[derive(Debug)]
pub struct Spooled {
    path: Option<PathBuf>,
    /// Its SHA-256, 64 lowercase hex digits.
    pub sha256: String,
    /// Its length.
    pub bytes: u64,
}

impl Spooled {
    /// Writes `body` to a new spool file, hashing it; `413 too_large`
    /// past `limit` bytes, `400` if the client hangs up first.
    pub async fn receive(data: &Path, body: Body, limit: usize) -> Result<Self, ApiError> {
        let dir = folder(data);
        crate::private::create_dir_all(&dir).map_err(|e| ApiError::io("the spool", &e))?;
        let path = dir.join(format!("{}.part", crate::objects::local::unique()));
        let file =
            crate::private::create_file(&path).map_err(|e| ApiError::io("a spool file", &e))?;
        let mut spooled = Self {
            path: Some(path),
            sha256: String::new(),
            bytes: 0,
        };
        let mut file = tokio::fs::File::from_std(file);
        let mut hash = Sha256::new();
        let mut stream = body.into_data_stream();
        while let Some(chunk) = stream.next().await {
            let chunk = chunk.map_err(|e| {
                ApiError::BadRequest(format!("the request body could not be read whole: {e}"))
            })?;
            spooled.bytes += chunk.len() as u64;
            if spooled.bytes > limit as u64 {
                return Err(ApiError::TooLarge(format!(
                    "the request body is over the {limit}-byte limit"
                )));
            }
            hash.update(&chunk);
            file.write_all(&chunk)
                .await
                .map_err(|e| ApiError::io("writing a spool file", &e))?;
        }
        file.flush()
            .await
            .map_err(|e| ApiError::io("writing a spool file", &e))?;
        spooled.sha256 = hash.finalize().iter().map(|b| format!("{b:02x}")).collect();
        Ok(spooled)
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        self.path.as_deref().unwrap_or(Path::new(""))
    }

    /// Its path, no longer removed when this is dropped (for a mover that
    /// consumes the file).
    pub fn into_path(mut self) -> PathBuf {
        self.path.take().unwrap_or_default()
    }
}

impl Drop for Spooled {
    fn drop(&mut self) {
        if let Some(path) = self.path.take() {
            let _ = std::fs::remove_file(path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tempdir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dusk-spool-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[tokio::test]
    async fn a_body_is_hashed_on_its_way_to_disk_and_removed_when_dropped() {
        let dir = tempdir("hash");
        let spooled = Spooled::receive(&dir, Body::from("hello"), 10)
            .await
            .unwrap();
        assert_eq!(spooled.sha256, crate::objects::sha256_hex(b"hello"));
        assert_eq!(spooled.bytes, 5);
        assert_eq!(std::fs::read(spooled.path()).unwrap(), b"hello");
        let path = spooled.path().to_path_buf();
        drop(spooled);
        assert!(!path.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[tokio::test]
    async fn a_body_past_the_limit_is_refused_and_leaves_nothing() {
        let dir = tempdir("limit");
        let e = Spooled::receive(&dir, Body::from(vec![0u8; 11]), 10)
            .await
            .unwrap_err();
        assert!(matches!(e, ApiError::TooLarge(_)), "{e}");
        assert_eq!(std::fs::read_dir(folder(&dir)).unwrap().count(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
