//! `remote`: the engine's [`RemoteCache`] for real servers, addressed by URL.
//!
//! - `http://` and `https://`: the Bazel HTTP remote-cache layout, `PUT`/`GET`/`HEAD` of
//!   `<url>/cas/<hex>` and `<url>/ac/<hex>` ([`http::HttpCache`]); nginx with WebDAV or any
//!   plain HTTP object server works as it is.
//! - `s3://bucket/prefix`, `gs://bucket/prefix`, `az://container/prefix` (also `azure://`,
//!   `abfs://`) and `file:///dir`: the `object_store` crate ([`objects::ObjectCache`]).
//!
//! Credentials come only from the environment and the providers' usual credential files
//! (`AWS_*` and `~/.aws/`, `GOOGLE_APPLICATION_CREDENTIALS`, `AZURE_*`; for HTTP,
//! `PIPELINE_HTTP_TOKEN` or `PIPELINE_HTTP_USER`/`PIPELINE_HTTP_PASSWORD`, or `user:pw@` in a
//! URL given on the command line or in `PIPELINE_REMOTE`). They are never printed: every
//! URL in a message is redacted ([`engine::base::url::redact_url`]).
//!
//! Every request has a connect and a read timeout, a deadline and (for a download) a minimum
//! rate, and is retried a bounded number of times with exponential backoff ([`Settings`]);
//! then it fails as [`RemoteError::Unreachable`], and the engine gives the remote up for the
//! command. Downloads are streamed into the caller's sink with a size cap, never held whole
//! (`bounded`).

mod bounded;
pub mod http;
pub mod objects;
mod runtime;

use engine::base::url::redact_url;
use engine::remote::{Remote, RemoteCache, RemoteError};
use std::sync::Arc;
use std::time::Duration;

/// A URL that cannot be opened as a remote.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error(
        "`{0}` is not a remote URL; expected http(s)://host/path, s3://bucket/prefix, \
         gs://bucket/prefix, az://container/prefix or file:///directory"
    )]
    Unsupported(String),
    #[error("remote {url}: {message}")]
    Invalid { url: String, message: String },
}

/// Timeouts, bounds, retries and parallelism for remote requests. From the environment:
/// `PIPELINE_REMOTE_TIMEOUT` (seconds; connect and read timeout, default 10),
/// `PIPELINE_REMOTE_DEADLINE` (seconds one request may take at most, default 600),
/// `PIPELINE_REMOTE_MIN_RATE` (bytes per second a download must average once the timeout
/// has passed, default 10240), `PIPELINE_REMOTE_MAX_OBJECT` (bytes; the largest object
/// accepted, default 8 GiB), `PIPELINE_REMOTE_RETRIES` (default 2) and
/// `PIPELINE_REMOTE_JOBS` (requests in flight, default 32).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Connect timeout, and the longest wait for the next bytes of an answer.
    pub timeout: Duration,
    /// The longest one request (with its download) may take.
    pub deadline: Duration,
    /// The least average rate of a download past its first `timeout`, in bytes per second.
    pub min_rate: u64,
    /// The largest object accepted, in bytes (run-cache entries: at most 1 MiB).
    pub max_object: u64,
    /// Retries of a request that failed to connect or got a 5xx/429 answer.
    pub retries: u32,
    /// First backoff; doubled on each retry.
    pub backoff: Duration,
    /// Requests kept in flight at once.
    pub parallelism: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            timeout: Duration::from_secs(10),
            deadline: Duration::from_secs(600),
            min_rate: 10 * 1024,
            max_object: 8 << 30,
            retries: 2,
            backoff: Duration::from_millis(100),
            parallelism: 32,
        }
    }
}

impl Settings {
    /// The defaults, overridden by `PIPELINE_REMOTE_TIMEOUT`, `PIPELINE_REMOTE_RETRIES` and
    /// `PIPELINE_REMOTE_JOBS`; a value that does not parse is an error naming the variable.
    pub fn from_env() -> Result<Settings, String> {
        let mut s = Settings::default();
        let var = |name: &str| std::env::var(name).ok().filter(|v| !v.trim().is_empty());
        let seconds = |name: &str, v: &str| {
            v.trim()
                .parse()
                .ok()
                .and_then(|x: f64| (x > 0.0).then(|| Duration::try_from_secs_f64(x).ok())?)
                .ok_or_else(|| format!("{name}=`{v}`: expected a positive number of seconds"))
        };
        if let Some(v) = var("PIPELINE_REMOTE_TIMEOUT") {
            s.timeout = seconds("PIPELINE_REMOTE_TIMEOUT", &v)?;
        }
        if let Some(v) = var("PIPELINE_REMOTE_DEADLINE") {
            s.deadline = seconds("PIPELINE_REMOTE_DEADLINE", &v)?;
        }
        if let Some(v) = var("PIPELINE_REMOTE_MIN_RATE") {
            s.min_rate = v.trim().parse().map_err(|_| {
                format!("PIPELINE_REMOTE_MIN_RATE=`{v}`: expected bytes per second (0 for none)")
            })?;
        }
        if let Some(v) = var("PIPELINE_REMOTE_MAX_OBJECT") {
            s.max_object = v.trim().parse().ok().filter(|n| *n > 0).ok_or_else(|| {
                format!("PIPELINE_REMOTE_MAX_OBJECT=`{v}`: expected a number of bytes")
            })?;
        }
        if let Some(v) = var("PIPELINE_REMOTE_RETRIES") {
            s.retries = v
                .trim()
                .parse()
                .ok()
                .filter(|n| *n <= 10)
                .ok_or_else(|| format!("PIPELINE_REMOTE_RETRIES=`{v}`: expected 0 to 10"))?;
        }
        if let Some(v) = var("PIPELINE_REMOTE_JOBS") {
            s.parallelism = v
                .trim()
                .parse()
                .ok()
                .filter(|n| (1..=256).contains(n))
                .ok_or_else(|| format!("PIPELINE_REMOTE_JOBS=`{v}`: expected 1 to 256"))?;
        }
        Ok(s)
    }

    /// The wait before retry `n` (0-based): backoff · 2ⁿ, at most 5 s.
    pub fn backoff_before(&self, n: u32) -> Duration {
        (self.backoff * 2u32.saturating_pow(n)).min(Duration::from_secs(5))
    }
}

/// Opens the remote at `url` with [`Settings::from_env`].
pub fn open(url: &str) -> Result<Remote, OpenError> {
    let settings = Settings::from_env().map_err(|message| OpenError::Invalid {
        url: redact_url(url),
        message,
    })?;
    open_with(url, settings)
}

/// Opens the remote at `url`. Nothing is contacted yet: a remote that does not answer shows
/// up on the first request.
pub fn open_with(url: &str, settings: Settings) -> Result<Remote, OpenError> {
    runtime::install_crypto();
    let scheme = url
        .split_once("://")
        .map(|(s, _)| s.to_ascii_lowercase())
        .ok_or_else(|| OpenError::Unsupported(redact_url(url)))?;
    let cache: Arc<dyn RemoteCache> = match scheme.as_str() {
        "http" | "https" => Arc::new(http::HttpCache::new(url, settings)?),
        "s3" | "s3a" | "gs" | "az" | "azure" | "abfs" | "abfss" | "adl" | "file" => {
            Arc::new(objects::ObjectCache::new(url, settings)?)
        }
        _ => return Err(OpenError::Unsupported(redact_url(url))),
    };
    Ok(Remote(cache))
}

/// Replaces every URL inside a message by its redacted form (error texts of HTTP libraries
/// quote the URLs they requested).
pub fn scrub(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(i) = rest.find("://") {
        // The URL starts after the last delimiter before "://".
        let start = rest[..i]
            .rfind(|c: char| c.is_whitespace() || "()<>\"'`,;".contains(c))
            .map(|p| p + 1)
            .unwrap_or(0);
        let end = rest[i..]
            .find(|c: char| c.is_whitespace() || "()<>\"'`,;".contains(c))
            .map(|p| i + p)
            .unwrap_or(rest.len());
        out.push_str(&rest[..start]);
        out.push_str(&redact_url(&rest[start..end]));
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

/// An error for a request that failed: the message is scrubbed of credentials.
pub(crate) fn unreachable(what: &str, e: impl std::fmt::Display) -> RemoteError {
    RemoteError::Unreachable(scrub(&format!("{what}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_scrubbed_of_credentials() {
        assert_eq!(
            scrub("error sending request for url (https://bob:pw@h/x?sig=1): refused"),
            "error sending request for url (https://***@h/x?***): refused"
        );
        assert_eq!(scrub("no url here"), "no url here");
        assert_eq!(
            scrub("a http://u:p@a/b and s3://bucket/p"),
            "a http://***@a/b and s3://bucket/p"
        );
    }

    #[test]
    fn unknown_schemes_are_refused_with_the_valid_ones() {
        let e = open_with("ftp://u:secret@h/x", Settings::default())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("ftp://***@h/x"), "{e}");
        assert!(!e.contains("secret"), "{e}");
        assert!(e.contains("s3://bucket/prefix"), "{e}");
        assert!(open_with("just-a-path", Settings::default()).is_err());
    }

    #[test]
    fn backoff_doubles_and_is_capped() {
        let s = Settings::default();
        assert_eq!(s.backoff_before(0), Duration::from_millis(100));
        assert_eq!(s.backoff_before(3), Duration::from_millis(800));
        assert_eq!(s.backoff_before(30), Duration::from_secs(5));
    }
}
