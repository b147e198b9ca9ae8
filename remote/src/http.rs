//! The Bazel HTTP remote-cache layout over HTTP(S): `GET`, `HEAD` and `PUT` of
//! `<url>/cas/<hex>` (objects) and `<url>/ac/<hex>` (run-cache entries).
//!
//! This is what nginx with WebDAV (`dav_methods PUT`), Apache `mod_dav`, most object servers
//! and Bazel's own remote caches speak. Answers: 200 with the bytes, 404 when absent; a `PUT`
//! answered 2xx has landed whole (the servers write to a temp file and rename). 401/403, and
//! 405 on a `PUT` (a server that serves files but accepts no uploads) mean we may not:
//! [`RemoteError::Forbidden`]. Connection failures and 5xx/408/429 answers are retried with
//! exponential backoff; a request that times out is not (a stalled server would only stall
//! again), it fails at once as [`RemoteError::Unreachable`]. Every request has a deadline;
//! a body is streamed into the caller's sink under a size cap and a minimum rate
//! ([`crate::bounded`]), so a server that drips or floods is given up in seconds.

use crate::bounded::{Bounds, Download};
use crate::runtime::runtime;
use crate::{OpenError, Settings, scrub, unreachable};
use engine::base::url::{redact_url, unparsable_url};
use engine::remote::{RemoteCache, RemoteError, RemoteKey};
use reqwest::{Method, StatusCode};
use std::io::Write;

/// How requests authenticate.
#[derive(Clone)]
enum Auth {
    None,
    Basic(String, Option<String>),
    Bearer(String),
}

/// A remote cache at an HTTP(S) URL.
pub struct HttpCache {
    /// The URL without credentials and without a trailing slash.
    base: String,
    /// The URL for messages.
    shown: String,
    client: reqwest::Client,
    auth: Auth,
    settings: Settings,
}

impl HttpCache {
    /// A cache rooted at `url` (`http(s)://host[:port][/prefix]`). Credentials: `user:pw@` in
    /// the URL, else `PIPELINE_HTTP_TOKEN` (a bearer token), else `PIPELINE_HTTP_USER` and
    /// `PIPELINE_HTTP_PASSWORD` (basic).
    pub fn new(url: &str, settings: Settings) -> Result<HttpCache, OpenError> {
        // reqwest panics when it builds a TLS client with no crypto provider installed.
        crate::runtime::install_crypto();
        let shown = redact_url(url);
        let invalid = |message: String| OpenError::Invalid {
            url: shown.clone(),
            message,
        };
        let mut u = url::Url::parse(url).map_err(|e| OpenError::Invalid {
            // Where the parser stopped is unknown: nothing past the scheme is echoed.
            url: unparsable_url(url),
            message: format!("not a URL: {e}"),
        })?;
        if u.host_str().is_none_or(str::is_empty) {
            return Err(invalid("no host".into()));
        }
        if u.query().is_some() || u.fragment().is_some() {
            return Err(invalid(
                "a remote URL has no query or fragment: objects are stored below its path".into(),
            ));
        }
        let decode = |s: &str| {
            url::form_urlencoded::parse(format!("x={s}").as_bytes())
                .next()
                .map(|(_, v)| v.into_owned())
                .unwrap_or_default()
        };
        let auth = if !u.username().is_empty() {
            let auth = Auth::Basic(decode(u.username()), u.password().map(decode));
            // Requests (and so the error texts that quote them) never carry the credentials.
            let _ = u.set_username("");
            let _ = u.set_password(None);
            auth
        } else if let Some(token) = env("PIPELINE_HTTP_TOKEN") {
            Auth::Bearer(token)
        } else if let Some(user) = env("PIPELINE_HTTP_USER") {
            Auth::Basic(user, env("PIPELINE_HTTP_PASSWORD"))
        } else {
            Auth::None
        };
        let client = reqwest::Client::builder()
            .connect_timeout(settings.timeout)
            .read_timeout(settings.timeout)
            .pool_max_idle_per_host(settings.parallelism)
            .user_agent(concat!("pipeline/", env!("CARGO_PKG_VERSION")))
            .build()
            .map_err(|e| invalid(scrub(&format!("cannot set up an HTTP client: {e}"))))?;
        Ok(HttpCache {
            base: u.as_str().trim_end_matches('/').to_string(),
            shown,
            client,
            auth,
            settings,
        })
    }

    fn url_of(&self, key: &RemoteKey) -> String {
        format!("{}/{}", self.base, key.path())
    }

    /// Sends one request with retries, within the deadline; the status and, for a 2xx
    /// `GET` with a `sink`, how many bytes of the body were streamed into it (bounded, see
    /// [`Download`]).
    fn send(
        &self,
        method: Method,
        key: &RemoteKey,
        body: Option<&[u8]>,
        sink: Option<&mut dyn Write>,
    ) -> Result<(StatusCode, u64), RemoteError> {
        let rt = runtime().map_err(RemoteError::Other)?;
        let what = format!(
            "{method} {}/{}",
            self.shown.trim_end_matches('/'),
            key.short()
        );
        let bounds = Bounds::of(&self.settings, matches!(key, RemoteKey::Object(_)));
        let dl = Download::new(bounds, &what);
        let attempts = self.attempts(&method, key, body, sink, &what);
        rt.block_on(async {
            tokio::time::timeout(self.settings.deadline, attempts)
                .await
                .unwrap_or_else(|_| Err(dl.past_deadline()))
        })
        .and_then(|(status, bytes)| {
            if is_transient(status) {
                return Err(RemoteError::Unreachable(format!(
                    "{what}: answered {} (after {} retries)",
                    status_text(status),
                    self.settings.retries
                )));
            }
            Ok((status, bytes))
        })
    }

    /// The attempts of one request: retried on connection failures and transient answers,
    /// not on a timeout (a stalled server would only stall again) nor once part of a body
    /// has reached the sink.
    async fn attempts(
        &self,
        method: &Method,
        key: &RemoteKey,
        body: Option<&[u8]>,
        mut sink: Option<&mut dyn Write>,
        what: &str,
    ) -> Result<(StatusCode, u64), RemoteError> {
        let url = self.url_of(key);
        let bounds = Bounds::of(&self.settings, matches!(key, RemoteKey::Object(_)));
        let mut attempt = 0;
        loop {
            let mut rb = self.client.request(method.clone(), &url);
            rb = match &self.auth {
                Auth::None => rb,
                Auth::Basic(u, p) => rb.basic_auth(u, p.as_ref()),
                Auth::Bearer(t) => rb.bearer_auth(t),
            };
            if let Some(b) = body {
                rb = rb.body(b.to_vec());
            }
            let retry = attempt < self.settings.retries;
            let failure = match rb.send().await {
                Ok(resp) => {
                    let status = resp.status();
                    if is_transient(status) && retry {
                        tokio::time::sleep(self.settings.backoff_before(attempt)).await;
                        attempt += 1;
                        continue;
                    }
                    let Some(sink) = sink
                        .as_deref_mut()
                        .filter(|_| status.is_success() && *method == Method::GET)
                    else {
                        return Ok((status, 0));
                    };
                    let mut dl = Download::new(bounds, what);
                    match stream_body(resp, &mut dl, sink).await {
                        Ok(()) => return Ok((status, dl.bytes)),
                        Err(BodyError::Bounds(e)) => return Err(e),
                        Err(BodyError::Http(e)) if dl.bytes > 0 => {
                            return Err(unreachable(what, failure_text(&e)));
                        }
                        Err(BodyError::Http(e)) => e,
                    }
                }
                Err(e) => e,
            };
            if failure.is_timeout() {
                return Err(unreachable(
                    what,
                    format!("no answer within {:?}", self.settings.timeout),
                ));
            }
            if !retry {
                return Err(unreachable(what, failure_text(&failure)));
            }
            tokio::time::sleep(self.settings.backoff_before(attempt)).await;
            attempt += 1;
        }
    }
}

/// Why streaming a body stopped.
enum BodyError {
    /// It broke the bounds (too large, too slow, or the sink failed).
    Bounds(RemoteError),
    Http(reqwest::Error),
}

/// Streams `resp`'s body into `sink` chunk by chunk, within `dl`'s bounds: an announced
/// length over the cap is refused before a byte is read, and a wait for the next chunk never
/// outlasts the moment the minimum rate would fail.
async fn stream_body(
    mut resp: reqwest::Response,
    dl: &mut Download<'_>,
    sink: &mut dyn Write,
) -> Result<(), BodyError> {
    dl.announce(resp.content_length())
        .map_err(BodyError::Bounds)?;
    loop {
        match tokio::time::timeout(dl.patience(), resp.chunk()).await {
            Err(_) => dl.check_rate().map_err(BodyError::Bounds)?,
            Ok(Ok(Some(c))) => dl.chunk(sink, &c).map_err(BodyError::Bounds)?,
            Ok(Ok(None)) => return Ok(()),
            Ok(Err(e)) => return Err(BodyError::Http(e)),
        }
    }
}

/// A 5xx, 408 or 429 answer: the server may answer better on a retry.
fn is_transient(status: StatusCode) -> bool {
    status.is_server_error()
        || status == StatusCode::REQUEST_TIMEOUT
        || status == StatusCode::TOO_MANY_REQUESTS
}

/// What went wrong, and its causes (reqwest's own text is just "error sending request for
/// url (...)"; the causes say "Connection refused" and the like).
fn failure_text(e: &reqwest::Error) -> String {
    let mut s = if e.is_connect() {
        "cannot connect"
    } else if e.is_body() || e.is_decode() {
        "the answer broke off"
    } else {
        "the request failed"
    }
    .to_string();
    let mut src = std::error::Error::source(e);
    while let Some(c) = src {
        s.push_str(": ");
        s.push_str(&c.to_string());
        src = c.source();
    }
    scrub(&s)
}

fn status_text(s: StatusCode) -> String {
    match s.canonical_reason() {
        Some(r) => format!("{} {r}", s.as_u16()),
        None => s.as_u16().to_string(),
    }
}

fn env(name: &str) -> Option<String> {
    std::env::var(name).ok().filter(|v| !v.is_empty())
}

impl HttpCache {
    fn refused(&self, what: &str, status: StatusCode) -> RemoteError {
        let why = if status == StatusCode::METHOD_NOT_ALLOWED {
            "the server takes no uploads here (read-only, or WebDAV PUT not enabled)"
        } else if status == StatusCode::UNAUTHORIZED {
            "credentials are missing or wrong (PIPELINE_HTTP_TOKEN, PIPELINE_HTTP_USER/PASSWORD)"
        } else {
            "the server does not allow it (read-only, or these credentials may not)"
        };
        RemoteError::Forbidden(format!(
            "{what} {}/…: answered {}: {why}",
            self.shown.trim_end_matches('/'),
            status_text(status)
        ))
    }

    fn unexpected(&self, what: &str, key: &RemoteKey, status: StatusCode) -> RemoteError {
        RemoteError::Other(format!(
            "{what} {}/{}: unexpected answer {}",
            self.shown.trim_end_matches('/'),
            key.short(),
            status_text(status)
        ))
    }
}

impl RemoteCache for HttpCache {
    fn url(&self) -> &str {
        &self.shown
    }

    fn get(&self, key: &RemoteKey) -> Result<Option<Vec<u8>>, RemoteError> {
        let mut bytes = Vec::new();
        Ok(self.get_into(key, &mut bytes)?.map(|_| bytes))
    }

    fn get_into(&self, key: &RemoteKey, sink: &mut dyn Write) -> Result<Option<u64>, RemoteError> {
        let (status, n) = self.send(Method::GET, key, None, Some(sink))?;
        match status {
            s if s.is_success() => Ok(Some(n)),
            StatusCode::NOT_FOUND => Ok(None),
            s @ (StatusCode::UNAUTHORIZED | StatusCode::FORBIDDEN) => Err(self.refused("GET", s)),
            s => Err(self.unexpected("GET", key, s)),
        }
    }

    fn contains(&self, key: &RemoteKey) -> Result<bool, RemoteError> {
        let (status, _) = self.send(Method::HEAD, key, None, None)?;
        match status {
            s if s.is_success() => Ok(true),
            StatusCode::NOT_FOUND => Ok(false),
            s @ (StatusCode::UNAUTHORIZED | StatusCode::FORBIDDEN) => Err(self.refused("HEAD", s)),
            s => Err(self.unexpected("HEAD", key, s)),
        }
    }

    fn put(&self, key: &RemoteKey, bytes: &[u8]) -> Result<(), RemoteError> {
        let (status, _) = self.send(Method::PUT, key, Some(bytes), None)?;
        match status {
            s if s.is_success() => Ok(()),
            s @ (StatusCode::UNAUTHORIZED
            | StatusCode::FORBIDDEN
            | StatusCode::METHOD_NOT_ALLOWED) => Err(self.refused("PUT", s)),
            s => Err(self.unexpected("PUT", key, s)),
        }
    }

    fn parallelism(&self) -> usize {
        self.settings.parallelism
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credentials_leave_the_url_and_the_messages() {
        let c = HttpCache::new(
            "http://alice:p%40ss@127.0.0.1:9/cache/",
            Settings::default(),
        )
        .unwrap();
        assert_eq!(c.base, "http://127.0.0.1:9/cache");
        assert_eq!(c.url(), "http://***@127.0.0.1:9/cache/");
        assert!(matches!(&c.auth, Auth::Basic(u, Some(p)) if u == "alice" && p == "p@ss"));
        assert_eq!(
            c.url_of(&RemoteKey::Run(engine::Digest::of(b"k"))),
            format!("http://127.0.0.1:9/cache/ac/{}", engine::Digest::of(b"k"))
        );
    }

    #[test]
    fn bad_urls_are_refused_with_reasons() {
        for (url, why) in [
            ("http://h/x?token=1", "no query"),
            ("http://:8080/x", "not a URL"),
            ("http://[::1", "not a URL"),
        ] {
            let e = HttpCache::new(url, Settings::default())
                .err()
                .unwrap()
                .to_string();
            assert!(e.contains(why), "{url}: {e}");
            assert!(!e.contains("token=1"), "{e}");
        }
    }

    #[test]
    fn a_closed_port_is_unreachable_quickly() {
        // Port 9 (discard) on loopback: nothing listens there in a test environment.
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = listener.local_addr().unwrap().port();
        drop(listener);
        let s = Settings {
            retries: 1,
            backoff: std::time::Duration::from_millis(10),
            ..Settings::default()
        };
        let c = HttpCache::new(&format!("http://127.0.0.1:{port}/c"), s).unwrap();
        let t0 = std::time::Instant::now();
        let e = c
            .get(&RemoteKey::Object(engine::Digest::of(b"x")))
            .unwrap_err();
        assert!(matches!(e, RemoteError::Unreachable(_)), "{e:?}");
        assert!(e.to_string().contains("cannot connect"), "{e}");
        assert!(t0.elapsed() < std::time::Duration::from_secs(5));
    }
}
