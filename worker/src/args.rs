//! Command-line arguments, and the defaults that depend on the machine
//! (the worker's name, the asset cache folder).
//!
//! `--coordinator` takes a comma-separated list, so that the same flag (or
//! `DUSK_COORDINATOR`) names one coordinator or every replica of a farm.
//!
//! The token is read from a file rather than taken as a flag so that it
//! never shows in `ps`; `DUSK_WORKER_TOKEN` holds the token itself for
//! containers and service managers that pass secrets as environment.

use std::path::{Path, PathBuf};

use clap::Parser;

/// Where the worker token comes from when `--token-file` is not given.
pub const TOKEN_ENV: &str = "DUSK_WORKER_TOKEN";

#[derive(Debug, Parser)]
#[command(
    name = "dusk-worker",
    version,
    about = "A dusk render farm worker: leases tiles from a coordinator, renders them, uploads PNGs"
)]
pub struct Args {
    /// The coordinator's base URL, e.g. http://farm.local:8470; or several
    /// replicas' URLs separated by commas (http://a:8470,http://b:8470),
    /// tried in order from the one that last answered when one cannot be
    /// reached or answers 5xx.
    #[arg(long, env = "DUSK_COORDINATOR", value_name = "URL[,URL...]")]
    pub coordinator: String,
    /// A file holding the worker token (the coordinator's worker.token)
    /// [default: the token itself from $DUSK_WORKER_TOKEN].
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Act with a credential of this worker's own, kept in FILE: on first
    /// start the worker registers with the shared worker token and writes
    /// the credential there (mode 0600); revoking it shuts out this worker
    /// alone [default: act with the shared worker token].
    #[arg(long, env = "DUSK_WORKER_CREDENTIAL_FILE", value_name = "FILE")]
    pub credential_file: Option<PathBuf>,
    /// A PEM CA certificate (or a bundle of them) to trust for https://
    /// coordinators, added to the built-in web roots: the CA that signed
    /// the coordinator's --tls-cert.
    #[arg(long, env = "DUSK_CA_FILE", value_name = "FILE")]
    pub ca_file: Option<PathBuf>,
    /// Render threads [default: all cores]. Several workers sharing a
    /// machine should split its cores between them.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub threads: Option<u32>,
    /// The name this worker reports to the coordinator [default:
    /// HOSTNAME-PID].
    #[arg(long, value_name = "NAME", value_parser = parse_name)]
    pub name: Option<String>,
    /// The folder downloaded mesh assets are kept in, shared by the
    /// workers of a machine [default: $XDG_CACHE_HOME/dusk/assets, else
    /// ~/.cache/dusk/assets].
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
    /// The size the asset folder is kept under, in MiB: least recently
    /// used assets are deleted past it (none used in the last ten
    /// minutes).
    #[arg(long, value_name = "MIB", default_value_t = 4096)]
    pub cache_limit_mib: u64,
    /// Exit after one task, or as soon as the coordinator has none.
    #[arg(long)]
    pub once: bool,
    /// The pools this worker is in, comma-separated (e.g.
    /// big-memory,fast): it is given only jobs whose required tags
    /// (`dusk submit --requires`) it all has; jobs with none go to any
    /// worker.
    #[arg(long, env = "DUSK_WORKER_TAGS", value_name = "TAG,...", value_parser = parse_tags, default_value = "")]
    pub tags: Tags,
}

/// A worker's tags, sorted, without repeats.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Tags(pub Vec<String>);

/// `a,b,c`: 1 to 32 tags of 1 to 63 lowercase letters, digits, `.`, `_`
/// or `-`, each starting with a letter or digit (as the coordinator
/// checks them); empty for none.
fn parse_tags(text: &str) -> Result<Tags, String> {
    let mut tags = Vec::new();
    for tag in text.split(',').map(str::trim).filter(|t| !t.is_empty()) {
        let ok = tag.len() <= 63
            && tag.bytes().enumerate().all(|(i, b)| {
                b.is_ascii_lowercase()
                    || b.is_ascii_digit()
                    || (i > 0 && matches!(b, b'.' | b'_' | b'-'))
            });
        if !ok {
            return Err(format!(
                "{tag:?}: a tag is 1 to 63 lowercase letters, digits, '.', '_' or '-', starting with a letter or digit"
            ));
        }
        tags.push(tag.to_string());
    }
    tags.sort();
    tags.dedup();
    if tags.len() > 32 {
        return Err(format!("{} tags; at most 32", tags.len()));
    }
    Ok(Tags(tags))
}

/// A configuration the worker cannot start with.
#[derive(Debug, thiserror::Error)]
pub enum ArgsError {
    #[error("cannot read the token file {}: {source}", file.display())]
    TokenFile {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the token file {} is empty", .0.display())]
    EmptyTokenFile(PathBuf),
    #[error("no worker token: pass --token-file FILE or set {TOKEN_ENV}")]
    NoToken,
    #[error("--coordinator {0:?}: {1}")]
    BadUrl(String, String),
    #[error("--coordinator {list:?}: URL {position} of {count} is empty")]
    EmptyUrl {
        list: String,
        position: usize,
        count: usize,
    },
}

impl Args {
    /// The worker token: `--token-file` if given, else `$DUSK_WORKER_TOKEN`.
    pub fn token(&self) -> Result<String, ArgsError> {
        resolve_token(
            self.token_file.as_deref(),
            std::env::var(TOKEN_ENV).ok(),
            |file| std::fs::read_to_string(file),
        )
    }

    /// The coordinator URLs in the order given, without trailing slashes,
    /// each checked to be `http` or `https` with a host.
    pub fn coordinator_urls(&self) -> Result<Vec<String>, ArgsError> {
        base_urls(&self.coordinator)
    }

    /// `--name`, else [`default_name`].
    pub fn worker_name(&self) -> String {
        self.name.clone().unwrap_or_else(default_name)
    }

    /// `--cache`, else [`default_cache_dir`].
    pub fn cache_dir(&self) -> PathBuf {
        self.cache.clone().unwrap_or_else(|| {
            default_cache_dir(
                std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from),
                std::env::var_os("HOME").map(PathBuf::from),
            )
        })
    }
}

/// The token from the file when one is named (the flag beats the
/// environment), else from the environment; surrounding whitespace (the
/// file's newline) is not part of it.
fn resolve_token(
    file: Option<&Path>,
    env: Option<String>,
    read: impl FnOnce(&Path) -> std::io::Result<String>,
) -> Result<String, ArgsError> {
    match file {
        Some(file) => {
            let text = read(file).map_err(|source| ArgsError::TokenFile {
                file: file.to_path_buf(),
                source,
            })?;
            let token = text.trim();
            if token.is_empty() {
                return Err(ArgsError::EmptyTokenFile(file.to_path_buf()));
            }
            Ok(token.to_string())
        }
        None => env
            .map(|t| t.trim().to_string())
            .filter(|t| !t.is_empty())
            .ok_or(ArgsError::NoToken),
    }
}

/// A comma-separated list of base URLs (one URL is a list of one);
/// whitespace around each is not part of it.
fn base_urls(list: &str) -> Result<Vec<String>, ArgsError> {
    let parts: Vec<&str> = list.split(',').map(str::trim).collect();
    let count = parts.len();
    parts
        .iter()
        .enumerate()
        .map(|(i, part)| {
            if part.is_empty() {
                Err(ArgsError::EmptyUrl {
                    list: list.to_string(),
                    position: i + 1,
                    count,
                })
            } else {
                base_url(part)
            }
        })
        .collect()
}

fn base_url(text: &str) -> Result<String, ArgsError> {
    let bad = |why: &str| ArgsError::BadUrl(text.to_string(), why.to_string());
    let url = reqwest::Url::parse(text)
        .map_err(|e| bad(&format!("{e} (write e.g. http://host:8470)")))?;
    if !matches!(url.scheme(), "http" | "https") {
        return Err(bad("the scheme must be http or https"));
    }
    if url.host_str().is_none_or(str::is_empty) {
        return Err(bad("no host"));
    }
    if url.query().is_some() || url.fragment().is_some() {
        return Err(bad("a base URL has no query or fragment"));
    }
    Ok(url.as_str().trim_end_matches('/').to_string())
}

/// Names appear in the coordinator's metrics labels and exclusion lists:
/// keep them printable and short.
fn parse_name(text: &str) -> Result<String, String> {
    let ok = !text.is_empty()
        && text.len() <= 128
        && text.chars().all(|c| c.is_ascii_graphic() && c != '"');
    if ok {
        Ok(text.to_string())
    } else {
        Err("1 to 128 printable ASCII characters without spaces or quotes".into())
    }
}

/// The machine's host name as the kernel has it (what `hostname` prints),
/// else `/etc/hostname`'s or `$HOSTNAME`; sent with lease requests so the
/// farm's list of workers says where each runs.
pub fn host_name() -> Option<String> {
    ["/proc/sys/kernel/hostname", "/etc/hostname"]
        .iter()
        .filter_map(|file| std::fs::read_to_string(file).ok())
        .chain(std::env::var("HOSTNAME").ok())
        .map(|h| {
            h.trim()
                .chars()
                .filter(|c| !c.is_control())
                .take(255)
                .collect::<String>()
        })
        .find(|h| !h.is_empty())
}

/// HOSTNAME-PID: unique among the workers of a farm, and says where to
/// look when one misbehaves.
pub fn default_name() -> String {
    let host = std::fs::read_to_string("/etc/hostname")
        .ok()
        .or_else(|| std::env::var("HOSTNAME").ok());
    name_from(host.as_deref(), std::process::id())
}

fn name_from(host: Option<&str>, pid: u32) -> String {
    let host: String = host
        .unwrap_or("")
        .trim()
        .chars()
        .filter(|c| c.is_ascii_graphic() && *c != '"')
        .take(100)
        .collect();
    let host = if host.is_empty() { "worker" } else { &host };
    format!("{host}-{pid}")
}

/// The per-user cache folder (XDG base directories), falling back to the
/// system temporary folder when there is no home.
fn default_cache_dir(xdg_cache_home: Option<PathBuf>, home: Option<PathBuf>) -> PathBuf {
    // The XDG spec says a relative value is invalid and must be ignored.
    let base = xdg_cache_home
        .filter(|p| p.is_absolute())
        .or_else(|| home.filter(|p| p.is_absolute()).map(|h| h.join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("dusk").join("assets")
}

#[cfg(test)]
mod tests {
    #[test]
    fn tags_are_checked_sorted_and_deduplicated() {
        assert_eq!(parse_tags("").unwrap(), Tags::default());
        assert_eq!(
            parse_tags("fast, big-memory,fast").unwrap().0,
            ["big-memory", "fast"]
        );
        for bad in ["Big", "-x", "a b", "ü"] {
            assert!(parse_tags(bad).is_err(), "{bad}");
        }
        let many: Vec<String> = (0..33).map(|i| format!("t{i}")).collect();
        assert!(parse_tags(&many.join(",")).is_err());
    }

    use super::*;

    #[test]
    fn flags_parse() {
        let args = Args::try_parse_from([
            "dusk-worker",
            "--coordinator",
            "http://farm:8470/",
            "--token-file",
            "/srv/dusk/worker.token",
            "--threads",
            "2",
            "--name",
            "box-a",
            "--cache",
            "/var/cache/dusk",
            "--once",
        ])
        .unwrap();
        assert_eq!(args.coordinator_urls().unwrap(), ["http://farm:8470"]);
        assert_eq!(args.threads, Some(2));
        assert_eq!(args.worker_name(), "box-a");
        assert_eq!(args.cache_dir(), PathBuf::from("/var/cache/dusk"));
        assert!(args.once);
        for bad in [["--threads", "0"], ["--name", "a b"]] {
            let mut argv = vec!["dusk-worker", "--coordinator", "http://x"];
            argv.extend(bad);
            assert!(Args::try_parse_from(argv).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn token_file_beats_environment_and_is_trimmed() {
        let read = |_: &Path| Ok("  abc123\n".to_string());
        let file = Some(Path::new("worker.token"));
        assert_eq!(
            resolve_token(file, Some("env".into()), read).unwrap(),
            "abc123"
        );
        let no_file = |_: &Path| -> std::io::Result<String> { unreachable!() };
        assert_eq!(
            resolve_token(None, Some("env\n".into()), no_file).unwrap(),
            "env"
        );
        assert!(matches!(
            resolve_token(None, Some(" ".into()), no_file),
            Err(ArgsError::NoToken)
        ));
        assert!(matches!(
            resolve_token(file, None, |_| Ok("\n".into())),
            Err(ArgsError::EmptyTokenFile(_))
        ));
        let missing = resolve_token(file, None, |_| {
            Err(std::io::Error::from(std::io::ErrorKind::NotFound))
        })
        .unwrap_err();
        assert!(
            missing
                .to_string()
                .starts_with("cannot read the token file worker.token")
        );
    }

    #[test]
    fn coordinator_urls_are_checked() {
        assert_eq!(
            base_url("http://127.0.0.1:8470").unwrap(),
            "http://127.0.0.1:8470"
        );
        assert_eq!(base_url("https://farm/dusk/").unwrap(), "https://farm/dusk");
        for bad in ["127.0.0.1:8470", "ftp://farm", "farm", "http://farm/?a=1"] {
            assert!(base_url(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn coordinator_lists_keep_their_order_and_name_a_bad_element() {
        assert_eq!(
            base_urls("http://a:8470/, https://b/dusk ,http://c").unwrap(),
            ["http://a:8470", "https://b/dusk", "http://c"]
        );
        assert_eq!(base_urls("http://a").unwrap(), ["http://a"]);
        let empty = base_urls("http://a,,http://b").unwrap_err();
        assert_eq!(
            empty.to_string(),
            r#"--coordinator "http://a,,http://b": URL 2 of 3 is empty"#
        );
        let trailing = base_urls("http://a, ").unwrap_err().to_string();
        assert!(trailing.ends_with("URL 2 of 2 is empty"), "{trailing}");
        assert!(base_urls("").is_err());
        let bad = base_urls("http://a,ftp://b").unwrap_err().to_string();
        assert_eq!(
            bad,
            r#"--coordinator "ftp://b": the scheme must be http or https"#
        );
    }

    #[test]
    fn default_name_is_host_and_pid() {
        assert_eq!(name_from(Some("render-07\n"), 4242), "render-07-4242");
        assert_eq!(name_from(None, 7), "worker-7");
        assert_eq!(name_from(Some(" \n"), 7), "worker-7");
        assert!(parse_name(&default_name()).is_ok());
    }

    #[test]
    fn cache_dir_follows_xdg() {
        let p = PathBuf::from;
        assert_eq!(
            default_cache_dir(Some(p("/x/cache")), Some(p("/home/u"))),
            p("/x/cache/dusk/assets")
        );
        assert_eq!(
            default_cache_dir(Some(p("relative")), Some(p("/home/u"))),
            p("/home/u/.cache/dusk/assets")
        );
        assert_eq!(
            default_cache_dir(None, None),
            std::env::temp_dir().join("dusk/assets")
        );
    }
}
