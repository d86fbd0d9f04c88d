//! The worker's own credential (`--credential-file`).
//!
//! With the shared worker token any worker could act as any other. A
//! worker given `--credential-file` registers once (`POST
//! /v1/workers/register`, with the shared token) and keeps the credential
//! it is given in that file, readable by its owner only; from then on it
//! acts with it, its leases are its own, and revoking it shuts out this
//! worker alone. A coordinator older than credentials has no register
//! route: the worker then goes on with the shared token, and says so.

use std::io::Write;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::client::{BuildError, Client, ClientError};

/// Why the worker has no credential to act with.
#[derive(Debug, thiserror::Error)]
pub enum CredentialError {
    #[error("cannot read the credential file {}: {source}", file.display())]
    Read {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot keep the credential in {}: {source}", file.display())]
    Write {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("registering the worker: {0}")]
    Register(#[source] ClientError),
    #[error(transparent)]
    Token(#[from] BuildError),
}

/// How many times registering is tried while no coordinator answers.
const TRIES: u32 = 30;

/// `shared` (a client with the shared token) acting as worker `name`
/// with the credential kept in `file`, registering for one first if the
/// file does not exist.
pub fn obtain(shared: &Client, name: &str, file: &Path) -> Result<Client, CredentialError> {
    if let Some(token) = read(file)? {
        tracing::info!(file = %file.display(), "acting with this worker's own credential");
        return Ok(shared.with_token(&token)?);
    }
    let Some(token) = register(shared, name)? else {
        tracing::warn!(
            "the coordinator is older than worker credentials: acting with the shared worker token"
        );
        return Ok(shared.clone());
    };
    keep(file, &token)?;
    tracing::info!(file = %file.display(), "registered: this worker has a credential of its own");
    Ok(shared.with_token(&token)?)
}

fn read(file: &Path) -> Result<Option<String>, CredentialError> {
    match std::fs::read_to_string(file) {
        Ok(text) if !text.trim().is_empty() => Ok(Some(text.trim().to_owned())),
        Ok(_) => Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(CredentialError::Read {
            file: file.to_path_buf(),
            source,
        }),
    }
}

fn register(shared: &Client, name: &str) -> Result<Option<String>, CredentialError> {
    let mut tries = 0;
    loop {
        match shared.register(name) {
            Err(e) if e.is_retryable() && tries + 1 < TRIES => {
                tries += 1;
                tracing::warn!("registering the worker: {e}; trying again in 2 s");
                std::thread::sleep(Duration::from_secs(2));
            }
            other => return other.map_err(CredentialError::Register),
        }
    }
}

/// Writes `token` to `file` (mode 0600, its folder made if need be).
fn keep(file: &Path, token: &str) -> Result<(), CredentialError> {
    let failed = |source| CredentialError::Write {
        file: file.to_path_buf(),
        source,
    };
    if let Some(dir) = file.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(failed)?;
    }
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(file)
        .map_err(failed)?;
    f.write_all(token.as_bytes()).map_err(failed)?;
    f.write_all(b"\n").map_err(failed)?;
    f.sync_all().map_err(failed)
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    #[test]
    fn a_kept_credential_is_private_and_read_back() {
        let dir = std::env::temp_dir().join(format!("dusk-credential-{}", std::process::id()));
        let file = dir.join("sub").join("render-1");
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(read(&file).unwrap(), None);
        keep(&file, "ab12").unwrap();
        assert_eq!(read(&file).unwrap().as_deref(), Some("ab12"));
        let mode = std::fs::metadata(&file).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        std::fs::remove_dir_all(dir).unwrap();
    }
}
