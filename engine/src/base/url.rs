//! URLs in messages: credentials and signed query strings never reach a terminal, a log or
//! another process's view of the workspace lock.
//!
//! A password may hold `/`, `?`, `#` or `@` unescaped (people paste them so); a parser that
//! ends the authority at the first `/` then takes the password's tail for a path and prints
//! it. So the userinfo here runs to the *last* `@` before the path, and further when what
//! precedes that `@` cannot be a plain host (it holds a `:` or another `@`): over-redacting an
//! odd path is harmless, printing a password is not.

/// Where the userinfo of `rest` (a URL without its `scheme://`) ends: the index of the `@`
/// that closes it, if the URL carries any.
fn userinfo_end(rest: &str) -> Option<usize> {
    // A URL never spans whitespace; what follows is not ours to judge.
    let rest = &rest[..rest.find(char::is_whitespace).unwrap_or(rest.len())];
    let at = rest.rfind('@')?;
    let before = &rest[..at];
    let plain_end = before.find(['/', '?', '#']).unwrap_or(before.len());
    // `user:pw@host` (no delimiter before the `@`), or a delimiter inside what can only be a
    // password (`user:p/w@host`, `user@x/y@host`); `host/a@b` is a path holding an `@`.
    let authority = &before[..plain_end];
    (plain_end == before.len() || authority.contains([':', '@'])).then_some(at)
}

/// The URL with any `user:password@` replaced by `***@` and any query string (which may hold a
/// signature or token) replaced by `?***`, so that it can be printed.
pub fn redact_url(url: &str) -> String {
    let (scheme, rest) = match url.find("://") {
        Some(i) => (&url[..i + 3], &url[i + 3..]),
        None => ("", url),
    };
    let (userinfo, rest) = match userinfo_end(rest) {
        Some(at) => ("***@", &rest[at + 1..]),
        None => ("", rest),
    };
    let authority_end = rest.find(['/', '?', '#']).unwrap_or(rest.len());
    let (authority, tail) = rest.split_at(authority_end);
    let tail = match tail.find('?') {
        Some(i) => format!("{}?***", &tail[..i]),
        None => tail.to_string(),
    };
    format!("{scheme}{userinfo}{authority}{tail}")
}

/// What a message shows of a URL that does not parse: its scheme only. Where a parser gave
/// up is unknowable, so no part of the rest (a password, perhaps) may be echoed.
pub fn unparsable_url(url: &str) -> String {
    match url.split_once("://") {
        Some((scheme, _)) if is_url(url) => format!("{scheme}://… (not shown)"),
        _ => "(not shown)".to_string(),
    }
}

/// Whether the URL carries credentials (`user:password@` or a user name).
pub fn has_userinfo(url: &str) -> bool {
    let rest = url.split_once("://").map(|(_, r)| r).unwrap_or(url);
    userinfo_end(rest).is_some()
}

/// Whether `s` looks like `scheme://rest`.
pub fn is_url(s: &str) -> bool {
    match s.split_once("://") {
        Some((scheme, rest)) => {
            !rest.is_empty()
                && scheme.starts_with(|c: char| c.is_ascii_alphabetic())
                && scheme
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "+-.".contains(c))
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credentials_and_queries_are_redacted() {
        assert_eq!(
            redact_url("https://alice:s3cret@cache.example/p/x?sig=abc"),
            "https://***@cache.example/p/x?***"
        );
        assert_eq!(redact_url("s3://bucket/prefix"), "s3://bucket/prefix");
        assert_eq!(redact_url("http://u@h:8080"), "http://***@h:8080");
        // An @ in the path is not userinfo.
        assert_eq!(redact_url("http://h/a@b"), "http://h/a@b");
        assert!(has_userinfo("https://alice:pw@h/x"));
        assert!(!has_userinfo("https://h/a@b"));
    }

    #[test]
    fn passwords_holding_delimiters_are_redacted_whole() {
        for (url, shown) in [
            ("https://bob:pa/ss@h/x", "https://***@h/x"),
            ("https://bob:pa#ss@h/x", "https://***@h/x"),
            ("https://bob:pa?ss@h/x", "https://***@h/x"),
            ("https://bob:p@ss@h:8080/x", "https://***@h:8080/x"),
            ("https://bob:a/b?c#d@h", "https://***@h"),
        ] {
            assert_eq!(redact_url(url), shown, "{url}");
            assert!(has_userinfo(url), "{url}");
            for secret in ["pa", "ss", "a/b"] {
                assert!(!redact_url(url).contains(secret), "{url}");
            }
        }
        // A query holding an `@` is a query (redacted as such), not userinfo.
        assert_eq!(redact_url("https://h/x?mail=a@b"), "https://h/x?***");
        assert!(!has_userinfo("https://h/x?mail=a@b"));
    }

    #[test]
    fn unparsable_urls_show_their_scheme_only() {
        assert_eq!(unparsable_url("http://u:p/w@h"), "http://… (not shown)");
        assert_eq!(unparsable_url("garbage secret"), "(not shown)");
    }
}
