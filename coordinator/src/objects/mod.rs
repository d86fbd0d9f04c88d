//! The farm's objects: uploaded assets, accepted tiles and assembled
//! frames. One seam, [`Objects`], with two implementations side by side:
//! the data folder ([`LocalObjects`], the default) and any S3-compatible
//! bucket ([`S3Objects`], `--objects s3://BUCKET/PREFIX`), so that
//! replicas on several machines share one set of objects.
//!
//! Every write is atomic, an object whole or absent (a renamed temporary
//! file; an S3 PUT), and keys are deterministic ([`keys`]): a frame always
//! lands under the same key, so writing it again after a crash writes the
//! same bytes to the same place. A tile's key carries the lease epoch it
//! was uploaded under, so a stale upload can never overwrite an accepted
//! tile, whichever replica receives it.
//!
//! Workers fetch assets through the coordinator (`GET /v1/assets/…`), not
//! through presigned URLs: workers then need to reach only the coordinator
//! and never hold storage credentials, every asset read is checked against
//! the worker token, and the same route serves both kinds of storage.
//! Assets are read once per worker machine (the worker caches them), so
//! the extra hop costs little.

pub mod local;
mod s3;

use bytes::Bytes;

pub use local::LocalObjects;
pub use s3::{S3Objects, S3Options};

/// What can go wrong with an object operation.
#[derive(Debug, thiserror::Error)]
pub enum ObjectError {
    /// The storage cannot be reached or refused to work (retried by the
    /// caller: a 503 to workers, who retry).
    #[error("{storage}: {message}")]
    Unavailable {
        storage: &'static str,
        message: String,
    },
    /// The storage's disk is full: the object was not written (a `507`;
    /// workers retry, and the sweep retries a frame's assembly).
    #[error("{storage}: the disk is full: {message}")]
    Full {
        storage: &'static str,
        message: String,
    },
    /// The storage's configuration is wrong (at start).
    #[error("{0}")]
    Config(String),
}

/// Object keys: one function a kind of object.
pub mod keys {
    use dusk_renderer::film::Format;

    /// An uploaded asset, by its SHA-256.
    pub fn asset(sha256: &str) -> String {
        format!("assets/{sha256}")
    }

    /// Everything a job stored.
    pub fn job(job: i64) -> String {
        format!("jobs/{job}/")
    }

    /// The tiles of a frame in progress, of its `generation` (a requeued
    /// frame's tiles go in a folder of their own, so a late finish of the
    /// generation before, which deletes its folder, cannot touch them;
    /// generation 0 keeps the name it always had).
    pub fn frame_tiles(job: i64, frame: u32, generation: i64) -> String {
        match generation {
            0 => format!("jobs/{job}/tiles/{frame:04}/"),
            g => format!("jobs/{job}/tiles/{frame:04}-g{g}/"),
        }
    }

    /// A tile, as uploaded under lease `epoch`, in its job's format.
    pub fn tile(
        job: i64,
        frame: u32,
        generation: i64,
        (task, epoch): (i64, i64),
        format: Format,
    ) -> String {
        let ext = format.extension();
        format!(
            "{}{task}-{epoch}.{ext}",
            frame_tiles(job, frame, generation)
        )
    }

    /// A tile as a coordinator from before per-frame tile folders stored
    /// it (read when finishing a frame such a coordinator left).
    pub fn legacy_tile(job: i64, task: i64) -> String {
        format!("jobs/{job}/tiles/{task}.png")
    }

    /// An assembled frame of `generation` in its job's format (each
    /// requeue's image has its own key, so the one before is served until
    /// the new one is stored).
    pub fn frame(job: i64, frame: u32, generation: i64, format: Format) -> String {
        let ext = format.extension();
        match generation {
            0 => format!("jobs/{job}/frames/{frame:04}.{ext}"),
            g => format!("jobs/{job}/frames/{frame:04}-g{g}.{ext}"),
        }
    }

    /// The thumbnails of a frame's `generation`.
    pub fn frame_thumbnails(job: i64, frame: u32, generation: i64) -> String {
        match generation {
            0 => format!("jobs/{job}/thumbnails/{frame:04}/"),
            g => format!("jobs/{job}/thumbnails/{frame:04}-g{g}/"),
        }
    }

    /// A thumbnail of a frame's `generation`, `size` pixels on its longest
    /// side: of the finished image (`tiles` is `None`) or of its first
    /// `tiles` accepted tiles (so a partial one is made again as more
    /// arrive).
    pub fn thumbnail(
        job: i64,
        frame: u32,
        generation: i64,
        size: u32,
        tiles: Option<u32>,
    ) -> String {
        match tiles {
            None => format!("{}{size}.png", frame_thumbnails(job, frame, generation)),
            Some(n) => format!(
                "{}{size}-{n}.png",
                partial_thumbnails(job, frame, generation)
            ),
        }
    }

    /// The thumbnails of a frame's generation in progress (deleted once
    /// its image is written).
    pub fn partial_thumbnails(job: i64, frame: u32, generation: i64) -> String {
        format!("{}partial/", frame_thumbnails(job, frame, generation))
    }
}

/// Where the farm's objects live.
#[derive(Debug)]
pub enum Objects {
    Local(LocalObjects),
    S3(S3Objects),
}

impl Objects {
    /// The storage an `--objects` value names: `None` for the data folder,
    /// or `s3://BUCKET[/PREFIX]`.
    pub fn open(
        url: Option<&str>,
        data: &std::path::Path,
        s3: &S3Options,
    ) -> Result<Self, ObjectError> {
        match url {
            None => Ok(Self::Local(LocalObjects::open(data)?)),
            Some(url) if url.starts_with("s3://") => Ok(Self::S3(S3Objects::open(url, s3)?)),
            Some(url) => match url.strip_prefix("file:") {
                Some(path) => Ok(Self::Local(LocalObjects::open(std::path::Path::new(path))?)),
                None => Err(ObjectError::Config(format!(
                    "--objects {url:?}: expected s3://BUCKET/PREFIX or file:DIR (default: the data folder)"
                ))),
            },
        }
    }

    /// Stores `bytes` under `key`, replacing any object there.
    pub async fn put(&self, key: &str, bytes: Bytes) -> Result<(), ObjectError> {
        match self {
            Self::Local(o) => o.put(key, bytes).await,
            Self::S3(o) => o.put(key, bytes).await,
        }
    }

    /// Stores the file at `file` under `key`, replacing any object there,
    /// without holding it in memory: moved into place in a data folder,
    /// uploaded in parts to S3. The file is consumed (moved or removed).
    pub async fn put_file(&self, key: &str, file: &std::path::Path) -> Result<(), ObjectError> {
        match self {
            Self::Local(o) => o.put_file(key, file).await,
            Self::S3(o) => o.put_file(key, file).await,
        }
    }

    /// The object under `key`, or `None` if there is none.
    pub async fn get(&self, key: &str) -> Result<Option<Bytes>, ObjectError> {
        match self {
            Self::Local(o) => o.get(key).await,
            Self::S3(o) => o.get(key).await,
        }
    }

    /// Whether there is an object under `key`.
    pub async fn exists(&self, key: &str) -> Result<bool, ObjectError> {
        match self {
            Self::Local(o) => o.exists(key).await,
            Self::S3(o) => o.exists(key).await,
        }
    }

    /// Deletes the object under `key`, if any.
    pub async fn delete(&self, key: &str) -> Result<(), ObjectError> {
        match self {
            Self::Local(o) => o.delete(key).await,
            Self::S3(o) => o.delete(key).await,
        }
    }

    /// Deletes every object whose key starts with `prefix` (a folder, `/`
    /// at the end).
    pub async fn delete_prefix(&self, prefix: &str) -> Result<(), ObjectError> {
        match self {
            Self::Local(o) => o.delete_prefix(prefix).await,
            Self::S3(o) => o.delete_prefix(prefix).await,
        }
    }

    /// The keys under `prefix`, sorted (for `migrate`'s copy and checks).
    pub async fn list(&self, prefix: &str) -> Result<Vec<String>, ObjectError> {
        match self {
            Self::Local(o) => o.list(prefix).await,
            Self::S3(o) => o.list(prefix).await,
        }
    }

    /// Whether the storage answers (for `/v1/ready`).
    pub async fn ping(&self) -> Result<(), ObjectError> {
        match self {
            Self::Local(o) => o.ping().await,
            Self::S3(o) => o.ping().await,
        }
    }

    /// Where the objects are, for logs.
    pub fn describe(&self) -> String {
        match self {
            Self::Local(o) => o.describe(),
            Self::S3(o) => o.describe(),
        }
    }
}

/// The SHA-256 of `bytes` as 64 lowercase hex digits (an asset's name).
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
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
    fn keys_are_deterministic_and_nested() {
        use dusk_renderer::film::Format::{Exr, Png};
        assert_eq!(keys::frame(3, 7, 0, Png), "jobs/3/frames/0007.png");
        assert_eq!(keys::frame(3, 7, 2, Png), "jobs/3/frames/0007-g2.png");
        assert_eq!(keys::frame(3, 7, 2, Exr), "jobs/3/frames/0007-g2.exr");
        let tile = |g| keys::tile(3, 7, g, (41, 2), Png);
        assert_eq!(tile(0), "jobs/3/tiles/0007/41-2.png");
        assert_eq!(tile(1), "jobs/3/tiles/0007-g1/41-2.png");
        assert_eq!(
            keys::tile(3, 7, 0, (41, 2), Exr),
            "jobs/3/tiles/0007/41-2.exr"
        );
        for g in [0, 1] {
            assert!(tile(g).starts_with(&keys::frame_tiles(3, 7, g)));
            assert!(keys::frame_tiles(3, 7, g).starts_with(&keys::job(3)));
        }
        // One generation's folder is not a prefix of another's.
        assert!(!keys::frame_tiles(3, 7, 1).starts_with(&keys::frame_tiles(3, 7, 0)));
        let partial = keys::thumbnail(3, 7, 0, 256, Some(5));
        assert_eq!(partial, "jobs/3/thumbnails/0007/partial/256-5.png");
        assert!(partial.starts_with(&keys::partial_thumbnails(3, 7, 0)));
        let full = keys::thumbnail(3, 7, 0, 256, None);
        assert_eq!(full, "jobs/3/thumbnails/0007/256.png");
        assert!(!full.starts_with(&keys::partial_thumbnails(3, 7, 0)));
        let next = keys::thumbnail(3, 7, 1, 256, None);
        assert_eq!(next, "jobs/3/thumbnails/0007-g1/256.png");
        assert!(keys::thumbnail(3, 7, 0, 256, None).starts_with(&keys::job(3)));
    }
}
