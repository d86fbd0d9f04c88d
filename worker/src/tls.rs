//! HTTPS to the coordinator: the CA certificates `--ca-file` adds to the
//! built-in roots, and telling a certificate the worker cannot verify from
//! a coordinator that is down.
//!
//! The HTTP client (reqwest with rustls) trusts the web's roots compiled
//! into it (webpki-roots); a farm whose coordinator has a certificate from
//! its own CA names that CA with `--ca-file`, and reqwest's
//! `add_root_certificate` adds it to those roots rather than replacing
//! them, so a coordinator behind a proxy with a public certificate is
//! still trusted.

use std::error::Error;
use std::path::{Path, PathBuf};

use rustls::RootCertStore;
use rustls::pki_types::CertificateDer;
use rustls::pki_types::pem::PemObject;

/// A `--ca-file` the worker cannot use; the message names the file.
#[derive(Debug, thiserror::Error)]
pub enum CaError {
    #[error("cannot read the CA file {}: {source}", file.display())]
    Read {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the CA file {} is not usable: {reason}", file.display())]
    Invalid { file: PathBuf, reason: String },
}

/// The certificates of a PEM file (one CA, or a bundle), each checked to
/// be usable as a trust anchor.
pub fn load_ca_file(file: &Path) -> Result<Vec<reqwest::Certificate>, CaError> {
    let bytes = std::fs::read(file).map_err(|source| CaError::Read {
        file: file.to_path_buf(),
        source,
    })?;
    parse_ca(&bytes).map_err(|reason| CaError::Invalid {
        file: file.to_path_buf(),
        reason,
    })
}

fn parse_ca(pem: &[u8]) -> Result<Vec<reqwest::Certificate>, String> {
    let ders = CertificateDer::pem_slice_iter(pem)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("not PEM ({e})"))?;
    if ders.is_empty() {
        return Err("no PEM certificate in it (expected -----BEGIN CERTIFICATE-----)".into());
    }
    let count = ders.len();
    ders.into_iter()
        .enumerate()
        .map(|(i, der)| {
            // The same check the HTTP client makes when it is built, here
            // to say which certificate is at fault.
            RootCertStore::empty()
                .add(der.clone())
                .map_err(|e| format!("certificate {} of {count}: {e}", i + 1))?;
            reqwest::Certificate::from_der(&der)
                .map_err(|e| format!("certificate {} of {count}: {e}", i + 1))
        })
        .collect()
}

/// rustls's reason when `err` (or a cause) is a TLS certificate the worker
/// refused: an unknown issuer, a name it is not valid for, an expired one.
/// Such a coordinator answers, but cannot be trusted with the token.
pub fn certificate_error(err: &(dyn Error + 'static)) -> Option<rustls::Error> {
    let mut pending = vec![err];
    while let Some(e) = pending.pop() {
        if let Some(tls) = e.downcast_ref::<rustls::Error>()
            && matches!(
                tls,
                rustls::Error::InvalidCertificate(_)
                    | rustls::Error::NoCertificatesPresented
                    | rustls::Error::UnsupportedNameType
            )
        {
            return Some(tls.clone());
        }
        // An io::Error shows the error it wraps, but its `source()` skips
        // over it (to that error's own source): look inside too. (reqwest
        // gives an io::Error holding an io::Error holding rustls's.)
        if let Some(inner) = e
            .downcast_ref::<std::io::Error>()
            .and_then(|io| io.get_ref())
        {
            pending.push(inner);
        }
        if let Some(source) = e.source() {
            pending.push(source);
        }
    }
    None
}

#[cfg(test)]
pub mod tests {
    use super::*;

    /// A throwaway CA, and a certificate and key it signed for 127.0.0.1
    /// and localhost, all PEM.
    pub struct Pki {
        pub ca: String,
        pub cert: String,
        pub key: String,
    }

    pub fn pki(name: &str) -> Pki {
        use rcgen::{
            BasicConstraints, CertificateParams, CertifiedIssuer, DnType, IsCa, KeyPair,
            KeyUsagePurpose,
        };
        let mut params = CertificateParams::new(Vec::<String>::new()).unwrap();
        params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
        params
            .distinguished_name
            .push(DnType::CommonName, format!("{name} CA"));
        params.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let ca = CertifiedIssuer::self_signed(params, KeyPair::generate().unwrap()).unwrap();
        let key = KeyPair::generate().unwrap();
        let params =
            CertificateParams::new(vec!["127.0.0.1".to_string(), "localhost".to_string()]).unwrap();
        let cert = params.signed_by(&key, &ca).unwrap();
        Pki {
            ca: ca.pem(),
            cert: cert.pem(),
            key: key.serialize_pem(),
        }
    }

    #[test]
    fn a_ca_and_a_bundle_load() {
        let (a, b) = (pki("a"), pki("b"));
        assert_eq!(parse_ca(a.ca.as_bytes()).unwrap().len(), 1);
        let bundle = format!("# two CAs\n{}\n{}", a.ca, b.ca);
        assert_eq!(parse_ca(bundle.as_bytes()).unwrap().len(), 2);
        // A key beside the certificate is not one, and not in the way.
        let mixed = format!("{}{}", a.key, a.ca);
        assert_eq!(parse_ca(mixed.as_bytes()).unwrap().len(), 1);
    }

    #[test]
    fn bad_ca_files_are_named_and_explained() {
        let dir = std::env::temp_dir().join(format!("dusk-ca-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let missing = load_ca_file(&dir.join("missing.pem")).unwrap_err();
        assert!(
            missing.to_string().starts_with("cannot read the CA file ")
                && missing.to_string().contains("missing.pem"),
            "{missing}"
        );
        let cases: [(&str, &str); 3] = [
            ("I am not a certificate\n", "no PEM certificate"),
            (
                "-----BEGIN CERTIFICATE-----\n!!!\n-----END CERTIFICATE-----\n",
                "not PEM",
            ),
            (
                "-----BEGIN CERTIFICATE-----\nAAAA\n-----END CERTIFICATE-----\n",
                "certificate 1 of 1",
            ),
        ];
        for (text, expected) in cases {
            let file = dir.join("ca.pem");
            std::fs::write(&file, text).unwrap();
            let e = load_ca_file(&file).unwrap_err().to_string();
            assert!(
                e.starts_with("the CA file ") && e.contains("ca.pem") && e.contains(expected),
                "{e}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn certificate_errors_are_found_inside_io_errors() {
        let tls = rustls::Error::InvalidCertificate(rustls::CertificateError::UnknownIssuer);
        let io = std::io::Error::new(std::io::ErrorKind::InvalidData, tls);
        #[derive(Debug, thiserror::Error)]
        #[error("connect")]
        struct Outer(#[source] std::io::Error);
        let nested = std::io::Error::other(io);
        assert_eq!(
            certificate_error(&Outer(nested)),
            Some(rustls::Error::InvalidCertificate(
                rustls::CertificateError::UnknownIssuer
            ))
        );
        let refused = std::io::Error::from(std::io::ErrorKind::ConnectionRefused);
        assert_eq!(certificate_error(&Outer(refused)), None);
        let alert = std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            rustls::Error::AlertReceived(rustls::AlertDescription::HandshakeFailure),
        );
        assert_eq!(certificate_error(&Outer(alert)), None);
    }
}
