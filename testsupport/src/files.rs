//! Files and digests: the BLAKE3 hex the store names objects by, every file below a
//! directory, and a copy of a tree.

use std::path::{Path, PathBuf};

/// The BLAKE3 digest of `bytes` in lowercase hex, as the store and the lock write it.
pub fn blake3_hex(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// Every file below `dir` (recursively; anything that is not a directory), sorted. A
/// directory that cannot be read counts as empty.
pub fn files_below(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(e.path());
            } else {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}

/// Copies the tree `from` into `to` (created), leaving out the entries of `from` itself named
/// in `skip`.
pub fn copy_tree(from: &Path, to: &Path, skip: &[&str]) {
    std::fs::create_dir_all(to).unwrap_or_else(|e| panic!("{}: {e}", to.display()));
    for e in std::fs::read_dir(from)
        .unwrap_or_else(|e| panic!("{}: {e}", from.display()))
        .flatten()
    {
        let name = e.file_name();
        if skip.iter().any(|s| name == *s) {
            continue;
        }
        let target = to.join(&name);
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target, &[]);
        } else {
            std::fs::copy(e.path(), &target)
                .unwrap_or_else(|err| panic!("{}: {err}", e.path().display()));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blake3_hex_is_the_reference_digest() {
        // The BLAKE3 paper's test vector for the empty input.
        assert_eq!(
            blake3_hex(b""),
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
    }

    #[test]
    fn a_copied_tree_has_the_same_files_but_the_skipped_ones() {
        let from = tempfile::tempdir().unwrap();
        for (rel, text) in [("a.txt", "a"), ("d/e/b.txt", "b"), ("skip/c.txt", "c")] {
            let p = from.path().join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        }
        let to = tempfile::tempdir().unwrap();
        let dest = to.path().join("copy");
        copy_tree(from.path(), &dest, &["skip"]);
        let rel = |root: &Path| -> Vec<String> {
            files_below(root)
                .iter()
                .map(|f| f.strip_prefix(root).unwrap().to_string_lossy().into_owned())
                .collect()
        };
        assert_eq!(rel(&dest), ["a.txt", "d/e/b.txt"]);
        assert_eq!(rel(from.path()), ["a.txt", "d/e/b.txt", "skip/c.txt"]);
        assert_eq!(
            std::fs::read_to_string(dest.join("d/e/b.txt")).unwrap(),
            "b"
        );
    }
}
