//! Request paths: percent-decoding and the rule that keeps every file the view serves inside
//! the workspace. A path is decoded once; anything that could still climb or escape after
//! that (a `..` or `.` segment, a `%` left over from double encoding, a backslash, a NUL, an
//! absolute or drive-letter path) is refused outright, and what is left is resolved with
//! symbolic links followed and must still lie under the workspace.

use std::path::{Path, PathBuf};

/// Why a path was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PathRefusal {
    #[error("not a valid percent-encoded path")]
    BadEncoding,
    #[error("the path leaves the workspace")]
    Outside,
    #[error("no such file")]
    Missing,
}

/// Percent-decodes `s` (`+` stays a plus: these are paths); None if an escape is malformed
/// or the bytes are not UTF-8.
pub fn percent_decode(s: &str) -> Option<String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = s.get(i + 1..i + 3)?;
            out.push(u8::from_str_radix(hex, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    String::from_utf8(out).ok()
}

/// The segments of a decoded relative path, or a refusal if any could leave the directory
/// it is resolved against.
pub fn safe_segments(decoded: &str) -> Result<Vec<&str>, PathRefusal> {
    let suspicious = |c: char| matches!(c, '\\' | '\0' | '%' | ':');
    if decoded.starts_with('/') || decoded.contains(suspicious) {
        return Err(PathRefusal::Outside);
    }
    let segments: Vec<&str> = decoded.split('/').filter(|s| !s.is_empty()).collect();
    if segments.iter().any(|s| *s == ".." || *s == ".") {
        return Err(PathRefusal::Outside);
    }
    Ok(segments)
}

/// The file `encoded` (as it came in the URL, relative) names under `root`, checked as the
/// module doc says.
pub fn resolve_under(root: &Path, encoded: &str) -> Result<PathBuf, PathRefusal> {
    let decoded = percent_decode(encoded).ok_or(PathRefusal::BadEncoding)?;
    let segments = safe_segments(&decoded)?;
    let root = root.canonicalize().map_err(|_| PathRefusal::Missing)?;
    let mut path = root.clone();
    path.extend(segments);
    let real = path.canonicalize().map_err(|_| PathRefusal::Missing)?;
    if real.starts_with(&root) {
        Ok(real)
    } else {
        Err(PathRefusal::Outside)
    }
}

/// Percent-encodes a path for a URL (keeps `/` and the unreserved characters).
pub fn percent_encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b'~' | b'/') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn climbing_in_any_encoding_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("results")).unwrap();
        std::fs::write(dir.path().join("results/a.csv"), "x\n1\n").unwrap();
        for bad in [
            "../etc/passwd",
            "results/../../etc/passwd",
            "%2e%2e/etc/passwd",
            "%2E%2E%2Fetc%2Fpasswd",
            "%252e%252e/etc/passwd",
            "..%5cetc%5cpasswd",
            "results\\..\\..\\x",
            "/etc/passwd",
            "%2Fetc%2Fpasswd",
            "C:/windows",
            "results/%00",
        ] {
            assert_eq!(
                resolve_under(dir.path(), bad),
                Err(PathRefusal::Outside),
                "{bad}"
            );
        }
        assert_eq!(
            resolve_under(dir.path(), "results/%zz"),
            Err(PathRefusal::BadEncoding)
        );
        let ok = resolve_under(dir.path(), "results/a%2Ecsv").unwrap();
        assert_eq!(std::fs::read_to_string(ok).unwrap(), "x\n1\n");
    }

    #[test]
    fn a_link_out_of_the_workspace_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("secret"), "s").unwrap();
        std::os::unix::fs::symlink(outside.path(), dir.path().join("out")).unwrap();
        assert_eq!(
            resolve_under(dir.path(), "out/secret"),
            Err(PathRefusal::Outside)
        );
    }

    #[test]
    fn encoding_round_trips() {
        let s = "results/fig9/a b[η=0.1].csv";
        assert_eq!(percent_decode(&percent_encode(s)).unwrap(), s);
    }
}
