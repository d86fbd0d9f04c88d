//! Objects in an S3-compatible bucket, through the `object_store` crate
//! (path-style addressing, so any S3 server works, not just AWS).
//!
//! The endpoint comes from `--s3-endpoint` or `AWS_ENDPOINT_URL`;
//! credentials and region from `AWS_ACCESS_KEY_ID`, `AWS_SECRET_ACCESS_KEY`
//! and `AWS_REGION`. Plain http is allowed to a loopback endpoint, and
//! elsewhere only with `--s3-allow-http`. Requests are retried for up to
//! [`RETRY_SECONDS`] on connection errors and 5xx; past that the caller
//! answers 503 and workers retry the upload.

use std::time::Duration;

use bytes::Bytes;
use futures_util::{StreamExt, TryStreamExt};
use object_store::aws::{AmazonS3, AmazonS3Builder};
use object_store::path::Path as ObjectPath;
use object_store::{BackoffConfig, ObjectStore, PutPayload, RetryConfig};

use super::ObjectError;

const STORAGE: &str = "S3";

/// How long one object request is retried before it fails.
const RETRY_SECONDS: u64 = 10;

/// How requests are retried: for [`RETRY_SECONDS`], pausing 0.1 s to 1 s
/// (jittered) between tries. The time limit is the one that binds: the
/// count is only a backstop (with object_store's default backoff, 8 tries
/// ran out after 1.5 to 3 s, so a short outage failed uploads and frames).
fn retry_config() -> RetryConfig {
    RetryConfig {
        backoff: BackoffConfig {
            init_backoff: Duration::from_millis(100),
            max_backoff: Duration::from_secs(1),
            base: 2.0,
        },
        max_retries: 1000,
        retry_timeout: Duration::from_secs(RETRY_SECONDS),
    }
}

/// How S3 is reached (flags and environment).
#[derive(Debug, Clone, Default)]
pub struct S3Options {
    /// `--s3-endpoint`, else `AWS_ENDPOINT_URL`; AWS itself when neither.
    pub endpoint: Option<String>,
    /// `--s3-allow-http`: plain http to a non-loopback endpoint.
    pub allow_http: bool,
}

/// The part size of a multipart upload (S3's minimum is 5 MiB).
const PART: usize = 8 << 20;
/// Parts of one upload sent at once.
const PARTS_IN_FLIGHT: usize = 2;

/// Objects under a prefix of one bucket.
#[derive(Debug)]
pub struct S3Objects {
    store: AmazonS3,
    bucket: String,
    prefix: String,
    endpoint: String,
}

fn unavailable(e: impl std::fmt::Display) -> ObjectError {
    ObjectError::Unavailable {
        storage: STORAGE,
        message: e.to_string(),
    }
}

/// Whether an http(s) URL's host is on this machine.
fn is_loopback(endpoint: &str) -> bool {
    let rest = endpoint.split_once("://").map_or(endpoint, |(_, r)| r);
    let authority = rest.split('/').next().unwrap_or("");
    let host = match authority.strip_prefix('[') {
        Some(v6) => v6.split(']').next().unwrap_or(""),
        None => authority.rsplit_once(':').map_or(authority, |(h, _)| h),
    };
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

impl S3Objects {
    /// Objects at `s3://BUCKET[/PREFIX]`.
    pub fn open(url: &str, options: &S3Options) -> Result<Self, ObjectError> {
        let rest = url.strip_prefix("s3://").unwrap_or(url);
        let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
        if bucket.is_empty() {
            return Err(ObjectError::Config(format!("--objects {url:?}: no bucket")));
        }
        let prefix = prefix.trim_matches('/');
        let endpoint = options
            .endpoint
            .clone()
            .or_else(|| std::env::var("AWS_ENDPOINT_URL").ok())
            .filter(|e| !e.is_empty());
        let mut builder = AmazonS3Builder::new()
            .with_bucket_name(bucket)
            .with_virtual_hosted_style_request(false)
            .with_region(std::env::var("AWS_REGION").unwrap_or_else(|_| "us-east-1".into()))
            .with_retry(retry_config());
        for (var, set) in [
            (
                "AWS_ACCESS_KEY_ID",
                AmazonS3Builder::with_access_key_id as fn(_, String) -> _,
            ),
            (
                "AWS_SECRET_ACCESS_KEY",
                AmazonS3Builder::with_secret_access_key,
            ),
            ("AWS_SESSION_TOKEN", AmazonS3Builder::with_token),
        ] {
            if let Ok(value) = std::env::var(var) {
                builder = set(builder, value);
            }
        }
        let described = endpoint.clone().unwrap_or_else(|| "AWS".into());
        if let Some(endpoint) = &endpoint {
            let http = endpoint.starts_with("http://");
            if http && !is_loopback(endpoint) && !options.allow_http {
                return Err(ObjectError::Config(format!(
                    "--s3-endpoint {endpoint}: plain http is allowed only to a loopback address; \
                     use https, or pass --s3-allow-http"
                )));
            }
            builder = builder.with_endpoint(endpoint).with_allow_http(http);
        }
        let store = builder
            .build()
            .map_err(|e| ObjectError::Config(format!("--objects {url:?}: {e}")))?;
        Ok(Self {
            store,
            bucket: bucket.to_string(),
            prefix: prefix.to_string(),
            endpoint: described,
        })
    }

    fn path(&self, key: &str) -> ObjectPath {
        let key = key.trim_end_matches('/');
        if self.prefix.is_empty() {
            ObjectPath::from(key)
        } else {
            ObjectPath::from(format!("{}/{key}", self.prefix))
        }
    }

    /// The key of a stored path (the prefix taken off).
    fn key(&self, path: &ObjectPath) -> String {
        let full = path.as_ref();
        if self.prefix.is_empty() {
            full.to_string()
        } else {
            full.strip_prefix(&format!("{}/", self.prefix))
                .unwrap_or(full)
                .to_string()
        }
    }

    pub async fn put(&self, key: &str, bytes: Bytes) -> Result<(), ObjectError> {
        self.store
            .put(&self.path(key), PutPayload::from_bytes(bytes))
            .await
            .map(|_| ())
            .map_err(unavailable)
    }

    /// A file of up to [`PART`] bytes in one PUT; a larger one in parts of
    /// [`PART`], at most [`PARTS_IN_FLIGHT`] at once, so memory stays
    /// bounded whatever its size. The file is removed afterwards.
    pub async fn put_file(&self, key: &str, file: &std::path::Path) -> Result<(), ObjectError> {
        let result = self.upload_file(key, file).await;
        let _ = tokio::fs::remove_file(file).await;
        result
    }

    async fn upload_file(&self, key: &str, file: &std::path::Path) -> Result<(), ObjectError> {
        use tokio::io::AsyncReadExt;
        let local = |e: std::io::Error| ObjectError::Unavailable {
            storage: "the spool file",
            message: format!("{}: {e}", file.display()),
        };
        let size = tokio::fs::metadata(file).await.map_err(local)?.len();
        if size <= PART as u64 {
            let bytes = tokio::fs::read(file).await.map_err(local)?;
            return self.put(key, Bytes::from(bytes)).await;
        }
        let upload = self
            .store
            .put_multipart(&self.path(key))
            .await
            .map_err(unavailable)?;
        let mut parts = object_store::WriteMultipart::new_with_chunk_size(upload, PART);
        let mut reader = tokio::fs::File::open(file).await.map_err(local)?;
        let mut buf = vec![0u8; 1 << 20];
        loop {
            let n = reader.read(&mut buf).await.map_err(local)?;
            if n == 0 {
                break;
            }
            parts
                .wait_for_capacity(PARTS_IN_FLIGHT)
                .await
                .map_err(unavailable)?;
            parts.write(&buf[..n]);
        }
        parts.finish().await.map(|_| ()).map_err(unavailable)
    }

    pub async fn get(&self, key: &str) -> Result<Option<Bytes>, ObjectError> {
        match self.store.get(&self.path(key)).await {
            Ok(result) => result.bytes().await.map(Some).map_err(unavailable),
            Err(object_store::Error::NotFound { .. }) => Ok(None),
            Err(e) => Err(unavailable(e)),
        }
    }

    pub async fn exists(&self, key: &str) -> Result<bool, ObjectError> {
        match self.store.head(&self.path(key)).await {
            Ok(_) => Ok(true),
            Err(object_store::Error::NotFound { .. }) => Ok(false),
            Err(e) => Err(unavailable(e)),
        }
    }

    pub async fn delete(&self, key: &str) -> Result<(), ObjectError> {
        match self.store.delete(&self.path(key)).await {
            Ok(()) | Err(object_store::Error::NotFound { .. }) => Ok(()),
            Err(e) => Err(unavailable(e)),
        }
    }

    pub async fn delete_prefix(&self, prefix: &str) -> Result<(), ObjectError> {
        let paths: Vec<ObjectPath> = self
            .store
            .list(Some(&self.path(prefix)))
            .map_ok(|meta| meta.location)
            .try_collect()
            .await
            .map_err(unavailable)?;
        futures_util::stream::iter(paths)
            .map(|path| async move {
                match self.store.delete(&path).await {
                    Ok(()) | Err(object_store::Error::NotFound { .. }) => Ok(()),
                    Err(e) => Err(unavailable(e)),
                }
            })
            .buffer_unordered(8)
            .try_collect::<Vec<()>>()
            .await
            .map(|_| ())
    }

    pub async fn list(&self, prefix: &str) -> Result<Vec<String>, ObjectError> {
        let root = (!prefix.is_empty() || !self.prefix.is_empty()).then(|| self.path(prefix));
        let mut keys: Vec<String> = self
            .store
            .list(root.as_ref())
            .map_ok(|meta| self.key(&meta.location))
            .try_collect()
            .await
            .map_err(unavailable)?;
        keys.sort();
        Ok(keys)
    }

    /// Reaches the bucket: a missing probe object is an answer too.
    pub async fn ping(&self) -> Result<(), ObjectError> {
        self.exists(".dusk-ready").await.map(|_| ())
    }

    pub fn describe(&self) -> String {
        format!("s3://{}/{} at {}", self.bucket, self.prefix, self.endpoint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_are_retried_for_the_whole_retry_time() {
        let c = retry_config();
        assert_eq!(c.retry_timeout, Duration::from_secs(RETRY_SECONDS));
        // Even were every pause the shortest, the tries would outlast the
        // time limit, so the time limit is what ends them.
        let shortest = c.backoff.init_backoff.as_secs_f64() * c.max_retries as f64;
        assert!(shortest > 2.0 * RETRY_SECONDS as f64, "{shortest}");
        assert!(c.backoff.max_backoff <= Duration::from_secs(1));
    }

    #[test]
    fn loopback_endpoints_are_told_apart() {
        for e in [
            "http://127.0.0.1:9000",
            "http://localhost:9000",
            "http://[::1]:9000/",
            "http://127.3.2.1",
        ] {
            assert!(is_loopback(e), "{e}");
        }
        for e in [
            "http://10.0.0.1:9000",
            "http://s3.example:9000",
            "http://[2001:db8::1]:9000",
        ] {
            assert!(!is_loopback(e), "{e}");
        }
    }

    #[test]
    fn plain_http_elsewhere_needs_the_flag() {
        let options = S3Options {
            endpoint: Some("http://10.1.2.3:9000".into()),
            allow_http: false,
        };
        let e = S3Objects::open("s3://bucket/prefix", &options).unwrap_err();
        assert!(e.to_string().contains("--s3-allow-http"), "{e}");
        let allowed = S3Options {
            allow_http: true,
            ..options
        };
        assert!(S3Objects::open("s3://bucket/prefix", &allowed).is_ok());
    }
}
