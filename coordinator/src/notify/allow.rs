//! Which notification URLs the coordinator sends to: http or https only,
//! to a host on `--notify-allow` or on loopback. Checked when a job is
//! submitted (by the URL alone) and again at every delivery, where the
//! name is resolved by [`AllowResolver`] and the connection is made only
//! to the addresses it allowed (so a name cannot be re-pointed, DNS
//! rebinding, between the check and the connection):
//! - a host name on the list is trusted by name, whatever it resolves to;
//! - an IP literal must be on the list, or loopback;
//! - `localhost` (and `*.localhost`) is allowed only while it resolves to
//!   loopback or listed addresses.

use std::collections::BTreeSet;
use std::net::{IpAddr, SocketAddr};

use reqwest::Url;
use reqwest::dns::{Addrs, Name, Resolve, Resolving};

/// Why a notification URL is refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AllowError {
    #[error("notify: {url:?} is not a URL: {why}")]
    NotAUrl { url: String, why: String },
    #[error("notify: only http and https URLs are sent to, not {0}:")]
    Scheme(String),
    #[error("notify: the URL has no host")]
    NoHost,
    #[error("notify: the URL carries a user name or password; put secrets elsewhere")]
    Credentials,
    #[error(
        "notify: host {host} is not allowed: the coordinator sends only to loopback and to the \
         hosts its --notify-allow flag lists ({listed})"
    )]
    Host { host: String, listed: String },
    #[error("notify: {host} resolves to {addrs}, none of them allowed (see --notify-allow)")]
    Resolved { host: String, addrs: String },
}

/// The hosts notifications may go to besides loopback.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Allowlist {
    names: BTreeSet<String>,
    ips: BTreeSet<IpAddr>,
}

/// A host name in the form the list compares: lower case, no final dot.
fn normal(name: &str) -> String {
    name.trim_end_matches('.').to_ascii_lowercase()
}

fn is_localhost(name: &str) -> bool {
    name == "localhost" || name.ends_with(".localhost")
}

impl Allowlist {
    /// `HOST[,HOST…]`: host names and IP addresses (IPv6 with or without
    /// brackets); empty entries are ignored.
    pub fn parse(list: &str) -> Self {
        let mut out = Self::default();
        for entry in list.split(',').map(str::trim).filter(|e| !e.is_empty()) {
            let bare = entry.trim_start_matches('[').trim_end_matches(']');
            match bare.parse::<IpAddr>() {
                Ok(ip) => {
                    out.ips.insert(ip);
                }
                Err(_) => {
                    out.names.insert(normal(entry));
                }
            }
        }
        out
    }

    fn describe(&self) -> String {
        let all: Vec<String> = self
            .names
            .iter()
            .cloned()
            .chain(self.ips.iter().map(IpAddr::to_string))
            .collect();
        if all.is_empty() {
            "none".into()
        } else {
            all.join(", ")
        }
    }

    fn ip_allowed(&self, ip: IpAddr) -> bool {
        ip.is_loopback() || self.ips.contains(&ip) || ip.to_canonical().is_loopback()
    }

    /// Checks a URL by itself (no resolving): what submission does, and
    /// delivery before it resolves.
    pub fn check_url(&self, url: &str) -> Result<Url, AllowError> {
        let parsed = Url::parse(url).map_err(|e| AllowError::NotAUrl {
            url: url.chars().take(200).collect(),
            why: e.to_string(),
        })?;
        if !matches!(parsed.scheme(), "http" | "https") {
            return Err(AllowError::Scheme(parsed.scheme().to_owned()));
        }
        if !parsed.username().is_empty() || parsed.password().is_some() {
            return Err(AllowError::Credentials);
        }
        let host = parsed
            .host_str()
            .filter(|h| !h.is_empty())
            .ok_or(AllowError::NoHost)?;
        let bare = host.trim_start_matches('[').trim_end_matches(']');
        let allowed = match bare.parse::<IpAddr>() {
            Ok(ip) => self.ip_allowed(ip),
            Err(_) => {
                let name = normal(host);
                self.names.contains(&name) || is_localhost(&name)
            }
        };
        if !allowed {
            return Err(AllowError::Host {
                host: host.to_owned(),
                listed: self.describe(),
            });
        }
        Ok(parsed)
    }

    /// Of `host`'s resolved addresses, those a connection may go to.
    pub fn filter(
        &self,
        host: &str,
        addrs: Vec<SocketAddr>,
    ) -> Result<Vec<SocketAddr>, AllowError> {
        if self.names.contains(&normal(host)) {
            return Ok(addrs);
        }
        let kept: Vec<SocketAddr> = addrs
            .iter()
            .copied()
            .filter(|a| self.ip_allowed(a.ip()))
            .collect();
        if kept.is_empty() {
            let shown: Vec<String> = addrs.iter().map(|a| a.ip().to_string()).collect();
            return Err(AllowError::Resolved {
                host: host.to_owned(),
                addrs: if shown.is_empty() {
                    "nothing".into()
                } else {
                    shown.join(", ")
                },
            });
        }
        Ok(kept)
    }
}

/// The delivery client's resolver: the system's, then [`Allowlist::filter`].
#[derive(Debug, Clone)]
pub struct AllowResolver(pub std::sync::Arc<Allowlist>);

impl Resolve for AllowResolver {
    fn resolve(&self, name: Name) -> Resolving {
        let list = self.0.clone();
        let host = name.as_str().to_owned();
        Box::pin(async move {
            let addrs: Vec<SocketAddr> =
                tokio::net::lookup_host((host.as_str(), 0)).await?.collect();
            let kept = list.filter(&host, addrs)?;
            let out: Addrs = Box::new(kept.into_iter());
            Ok(out)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(s: &str) -> SocketAddr {
        SocketAddr::new(s.parse().unwrap(), 0)
    }

    #[test]
    fn loopback_is_allowed_by_default() {
        let list = Allowlist::default();
        for url in [
            "http://127.0.0.1:9000/hook",
            "http://127.1.2.3/",
            "https://[::1]:8443/x",
            "http://localhost:80/",
            "http://LOCALHOST./",
            "http://app.localhost/",
        ] {
            assert!(list.check_url(url).is_ok(), "{url}");
        }
    }

    #[test]
    fn other_hosts_need_the_list_and_the_message_names_host_and_flag() {
        let list = Allowlist::default();
        let e = list.check_url("https://hooks.example.com/x").unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("hooks.example.com") && text.contains("--notify-allow"),
            "{text}"
        );
        assert!(list.check_url("http://10.0.0.5/").is_err());
        let list = Allowlist::parse("Hooks.Example.com, 10.0.0.5,[fd00::1]");
        assert!(list.check_url("https://hooks.example.com/x").is_ok());
        assert!(list.check_url("http://10.0.0.5:81/").is_ok());
        assert!(list.check_url("http://[fd00::1]/").is_ok());
        assert!(list.check_url("http://10.0.0.6/").is_err());
        assert!(list.check_url("http://evil.hooks.example.com/").is_err());
    }

    #[test]
    fn only_http_and_https_without_credentials() {
        let list = Allowlist::default();
        for (url, want) in [
            ("ftp://127.0.0.1/", "not ftp"),
            ("file:///etc/passwd", "not file"),
            ("http://u:p@127.0.0.1/", "user name"),
            ("not a url", "is not a URL"),
        ] {
            let e = list.check_url(url).unwrap_err().to_string();
            assert!(e.contains(want), "{url}: {e}");
        }
    }

    #[test]
    fn a_listed_name_is_trusted_by_name_and_others_by_address() {
        let list = Allowlist::parse("hooks.example.com,192.0.2.7");
        let public = vec![addr("203.0.113.9")];
        assert_eq!(
            list.filter("hooks.example.com", public.clone()).unwrap(),
            public
        );
        // localhost re-pointed at a public address (rebinding) is refused.
        let e = list.filter("localhost", public).unwrap_err().to_string();
        assert!(e.contains("203.0.113.9"), "{e}");
        let mixed = vec![addr("127.0.0.1"), addr("203.0.113.9"), addr("192.0.2.7")];
        assert_eq!(
            list.filter("localhost", mixed).unwrap(),
            vec![addr("127.0.0.1"), addr("192.0.2.7")]
        );
        assert!(list.filter("localhost", Vec::new()).is_err());
    }
}
