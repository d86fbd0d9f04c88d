//! HTTPS served by the coordinator itself (`--tls-cert`, `--tls-key`):
//! PEM files loaded into a rustls configuration (the `ring` provider, the
//! one the rest of the workspace uses). The handshakes are done by the
//! accept loop ([`super::connections`]), each in its connection's own task
//! with a time limit, so a slow or silent client never holds up the
//! connections behind it; one that fails (a client that does not trust the
//! certificate, plain HTTP to the HTTPS port) is logged and dropped, and the
//! service goes on.

use std::io;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rustls::ServerConfig;
use rustls::pki_types::pem::{self, PemObject};
use rustls::pki_types::{CertificateDer, PrivateKeyDer};

/// The certificate and key files HTTPS is served with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// PEM: the server's certificate, then any intermediates.
    pub cert: PathBuf,
    /// PEM: its private key (PKCS#8, PKCS#1 or SEC1).
    pub key: PathBuf,
}

/// A certificate or key that cannot be served with. Every message names
/// the file at fault.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    #[error("cannot read the TLS {what} file {}: {source}", file.display())]
    Read {
        what: &'static str,
        file: PathBuf,
        source: io::Error,
    },
    #[error("the TLS {what} file {} is not usable: {reason}", file.display())]
    Invalid {
        what: &'static str,
        file: PathBuf,
        reason: String,
    },
}

impl TlsFiles {
    /// Reads and checks both files: a configuration for serving HTTPS/1.1.
    pub fn load(&self) -> Result<Arc<ServerConfig>, TlsError> {
        let certs = read_certs(&self.cert)?;
        let key = read_key(&self.key)?;
        let provider = Arc::new(ring_provider());
        let invalid = |what, file: &Path, reason: String| TlsError::Invalid {
            what,
            file: file.to_path_buf(),
            reason,
        };
        // Loaded once here only to blame the key file for a key rustls
        // cannot use, rather than the pair.
        provider
            .key_provider
            .load_private_key(key.clone_key())
            .map_err(|e| {
                invalid(
                    "key",
                    &self.key,
                    format!("not an RSA, ECDSA or Ed25519 private key ({e})"),
                )
            })?;
        let mut config = ServerConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .map_err(|e| invalid("certificate", &self.cert, e.to_string()))?
            .with_no_client_auth()
            .with_single_cert(certs, key)
            .map_err(|e| match e {
                rustls::Error::InconsistentKeys(_) => invalid(
                    "key",
                    &self.key,
                    format!(
                        "it is not the private key of the certificate in {}",
                        self.cert.display()
                    ),
                ),
                other => invalid("certificate", &self.cert, other.to_string()),
            })?;
        // axum serves HTTP/1.1 only (no http2 feature).
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(Arc::new(config))
    }
}

/// rustls's *ring* provider, the one reqwest's `rustls-tls` uses in the
/// worker and in the S3 client: aws-lc-rs (rustls's default) needs cmake
/// and builds slowly. rustls 0.23.48 deprecated it for want of
/// post-quantum key exchange; classical ECDHE (X25519, P-256) is what
/// every client of the farm offers today.
#[allow(deprecated)]
fn ring_provider() -> rustls::crypto::CryptoProvider {
    rustls::crypto::ring::default_provider()
}

fn read(what: &'static str, file: &Path) -> Result<Vec<u8>, TlsError> {
    std::fs::read(file).map_err(|source| TlsError::Read {
        what,
        file: file.to_path_buf(),
        source,
    })
}

fn read_certs(file: &Path) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    let bytes = read("certificate", file)?;
    let invalid = |reason: String| TlsError::Invalid {
        what: "certificate",
        file: file.to_path_buf(),
        reason,
    };
    let certs = CertificateDer::pem_slice_iter(&bytes)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| invalid(format!("not PEM ({e})")))?;
    if certs.is_empty() {
        return Err(invalid(
            "no PEM certificate in it (expected -----BEGIN CERTIFICATE-----)".into(),
        ));
    }
    Ok(certs)
}

fn read_key(file: &Path) -> Result<PrivateKeyDer<'static>, TlsError> {
    let bytes = read("key", file)?;
    PrivateKeyDer::from_pem_slice(&bytes).map_err(|e| TlsError::Invalid {
        what: "key",
        file: file.to_path_buf(),
        reason: match e {
            pem::Error::NoItemsFound => "no PEM private key in it (expected -----BEGIN \
                 PRIVATE KEY-----, RSA PRIVATE KEY or EC PRIVATE KEY)"
                .into(),
            other => format!("not PEM ({other})"),
        },
    })
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use tokio::net::{TcpListener, TcpStream};

    use super::super::connections;
    use super::*;

    fn files(dir: &Path, cert: &str, key: &str) -> TlsFiles {
        let files = TlsFiles {
            cert: dir.join("cert.pem"),
            key: dir.join("key.pem"),
        };
        std::fs::write(&files.cert, cert).unwrap();
        std::fs::write(&files.key, key).unwrap();
        files
    }

    fn message(files: &TlsFiles) -> String {
        files.load().unwrap_err().to_string()
    }

    fn tempdir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("dusk-tls-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// A throwaway CA's certificate, and a certificate it signed for
    /// 127.0.0.1 with its key; all PEM.
    fn pki() -> (String, String, String) {
        use rcgen::{
            BasicConstraints, CertificateParams, CertifiedIssuer, DnType, IsCa, KeyPair,
            KeyUsagePurpose,
        };
        let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(DnType::CommonName, "dusk test CA");
        params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let ca = CertifiedIssuer::self_signed(params, KeyPair::generate().unwrap()).unwrap();
        let key = KeyPair::generate().unwrap();
        let cert = CertificateParams::new(vec!["127.0.0.1".to_string()])
            .unwrap()
            .signed_by(&key, &ca)
            .unwrap();
        (ca.pem(), cert.pem(), key.serialize_pem())
    }

    #[test]
    fn a_key_of_another_certificate_is_refused() {
        let dir = tempdir("mismatch");
        let (_, cert, _) = pki();
        let (_, _, other_key) = pki();
        let m = message(&files(&dir, &cert, &other_key));
        assert!(
            m.contains("TLS key file")
                && m.contains("key.pem")
                && m.contains("not the private key of the certificate in")
                && m.contains("cert.pem"),
            "{m}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[tokio::test]
    async fn serves_https_and_stops_gracefully() {
        let dir = tempdir("serve");
        let (ca, cert, key) = pki();
        let config = files(&dir, &cert, &key).load().unwrap();
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let app = axum::Router::new().route("/", axum::routing::get(|| async { "ok" }));
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let server = tokio::spawn(connections::serve(
            listener,
            Some(tokio_rustls::TlsAcceptor::from(config)),
            app,
            connections::Limits::default(),
            Arc::default(),
            async {
                let _ = stopped.await;
            },
        ));
        let url = format!("https://{addr}/");

        // Plain HTTP and an untrusting client get nowhere, and the
        // service goes on.
        let plain = reqwest::get(format!("http://{addr}/")).await;
        assert!(plain.is_err(), "{plain:?}");
        let untrusting = reqwest::get(&url).await.unwrap_err();
        assert!(
            format!("{untrusting:?}").contains("UnknownIssuer"),
            "{untrusting:?}"
        );

        let trusting = reqwest::Client::builder()
            .add_root_certificate(reqwest::Certificate::from_pem(ca.as_bytes()).unwrap())
            .build()
            .unwrap();
        let answer = trusting.get(&url).send().await.unwrap();
        assert_eq!(answer.status(), 200);
        assert_eq!(answer.text().await.unwrap(), "ok");

        stop.send(()).unwrap();
        tokio::time::timeout(Duration::from_secs(10), server)
            .await
            .expect("stops")
            .unwrap();
        // The port is closed once serving stopped.
        let refused = tokio::time::timeout(Duration::from_secs(5), async {
            loop {
                if TcpStream::connect(addr).await.is_err() {
                    break;
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        });
        refused.await.expect("the port closes");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn unreadable_and_invalid_files_are_named() {
        let dir = tempdir("invalid");
        let missing = TlsFiles {
            cert: dir.join("nope.pem"),
            key: dir.join("key.pem"),
        };
        let m = message(&missing);
        assert!(
            m.starts_with("cannot read the TLS certificate file ") && m.contains("nope.pem"),
            "{m}"
        );

        let key = "-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n";
        let m = message(&files(&dir, "hello\n", key));
        assert!(
            m.contains("certificate file") && m.contains("cert.pem") && m.contains("no PEM"),
            "{m}"
        );

        let cert = "-----BEGIN CERTIFICATE-----\nnot base64!\n-----END CERTIFICATE-----\n";
        let m = message(&files(&dir, cert, key));
        assert!(m.contains("cert.pem") && m.contains("not PEM"), "{m}");

        let cert = "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n";
        let m = message(&files(&dir, cert, "just text"));
        assert!(m.contains("TLS key file") && m.contains("key.pem"), "{m}");
        let m = message(&files(&dir, cert, key));
        assert!(
            m.contains("TLS key file") && m.contains("not an RSA, ECDSA or Ed25519"),
            "{m}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
