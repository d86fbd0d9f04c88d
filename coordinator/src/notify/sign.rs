//! Signing events: `X-Dusk-Signature: sha256=HEX`, an HMAC-SHA256 with
//! the farm's secret over `"{timestamp}.{body}"`, where the timestamp is
//! the `X-Dusk-Timestamp` header (Unix seconds). Signing the timestamp
//! with the body lets a receiver refuse a replayed old event (Stripe's
//! scheme); coordinator/API.md has a verification snippet.

use hmac::{Hmac, Mac};
use sha2::Sha256;

/// The header carrying the signature.
pub const SIGNATURE_HEADER: &str = "X-Dusk-Signature";
/// The header carrying the signed timestamp.
pub const TIMESTAMP_HEADER: &str = "X-Dusk-Timestamp";

/// `sha256=HEX` for `body` sent at `timestamp` (Unix seconds).
pub fn sign(secret: &str, timestamp: i64, body: &[u8]) -> String {
    let mut mac =
        Hmac::<Sha256>::new_from_slice(secret.as_bytes()).expect("HMAC takes a key of any length");
    mac.update(timestamp.to_string().as_bytes());
    mac.update(b".");
    mac.update(body);
    let digest = mac.finalize().into_bytes();
    let hex: String = digest.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256={hex}")
}

/// A new secret: 32 random bytes as 64 hex digits.
pub fn new_secret() -> Result<String, getrandom::Error> {
    let mut bytes = [0u8; 32];
    getrandom::fill(&mut bytes)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_signature_is_hmac_sha256_over_timestamp_dot_body() {
        // The construction, against a direct HMAC of the joined string.
        let joined = b"1700000000.{\"job\":1}";
        let mut mac = Hmac::<Sha256>::new_from_slice(b"s3cret").unwrap();
        mac.update(joined);
        let hex: String = mac
            .finalize()
            .into_bytes()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(
            sign("s3cret", 1_700_000_000, b"{\"job\":1}"),
            format!("sha256={hex}")
        );
    }

    #[test]
    fn a_known_vector_matches() {
        // HMAC-SHA256, key "key", message "1.x": computed with Python's
        // hmac module, which dusk.verify_signature uses.
        assert_eq!(
            sign("key", 1, b"x"),
            "sha256=fc4913c41a7bf793267e2a384f3261c9436ec2cd097bd745e7b0d99113f510ec"
        );
    }

    #[test]
    fn secrets_are_fresh_and_hex() {
        let (a, b) = (new_secret().unwrap(), new_secret().unwrap());
        assert_eq!(a.len(), 64);
        assert!(a.bytes().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
    }
}
