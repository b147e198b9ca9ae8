//! Directory artifacts: a directory (or the files a glob matches) as one content-addressed
//! blob, so that the store, the run cache, remotes and run archives carry it like any file.
//!
//! The blob is a sorted manifest followed by the contents:
//!
//! ```text
//! PIPELINE-TREE 1
//! SIZE DIGEST PATH        one line per file, sorted by PATH (relative, `/`-separated)
//!                         an empty line
//! CONTENTS                every file's bytes, in manifest order
//! ```
//!
//! Its digest therefore changes when any file is changed, added, removed or renamed, and
//! [`changed_files`] names which. Only regular files and directories are accepted: a
//! symlink, a socket, a device or a path that would leave the directory is refused with the
//! path named, on packing and on unpacking.

use super::canonical::Digest;
use std::path::{Component, Path};

const MAGIC: &[u8] = b"PIPELINE-TREE 1\n";

/// One file of a tree.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TreeFile {
    pub path: String,
    pub digest: Digest,
    pub size: u64,
}

/// Whether `bytes` is a tree blob.
pub fn is_tree(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

/// Whether an input's path text is a glob (wildcards `*`, `?` in its last component).
pub fn is_glob(text: &str) -> bool {
    text.rsplit('/')
        .next()
        .is_some_and(|last| last.contains(['*', '?']))
}

/// Packs every file under `dir` (see the module doc).
pub fn pack_dir(dir: &Path) -> Result<Vec<u8>, String> {
    let mut files = Vec::new();
    walk(dir, "", &mut files)?;
    pack(dir, files)
}

/// Packs the regular files of one directory whose names match the last component of `glob`
/// (`data/*.csv`: the `.csv` files of `data/`); `base` is where a relative glob starts.
pub fn pack_glob(base: &Path, glob: &str) -> Result<Vec<u8>, String> {
    let (dir, pattern) = glob.rsplit_once('/').unwrap_or(("", glob));
    if dir.contains(['*', '?']) {
        return Err(format!(
            "glob `{glob}`: wildcards only in the last path component (e.g. data/*.csv)"
        ));
    }
    let root = base.join(dir);
    let mut files = Vec::new();
    for e in read_dir(&root)? {
        if matches(pattern, &e) {
            check_kind(&root, &e)?;
            if root.join(&e).is_file() {
                files.push(e);
            }
        }
    }
    pack(&root, files)
}

fn read_dir(dir: &Path) -> Result<Vec<String>, String> {
    let rd = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut names = Vec::new();
    for e in rd {
        let e = e.map_err(|e| format!("{}: {e}", dir.display()))?;
        let name = e
            .file_name()
            .into_string()
            .map_err(|n| format!("{}: file name {n:?} is not UTF-8", dir.display()))?;
        names.push(name);
    }
    names.sort();
    Ok(names)
}

/// Refuses anything but a regular file or a directory at `dir/rel`.
fn check_kind(dir: &Path, rel: &str) -> Result<(), String> {
    let p = dir.join(rel);
    let m = std::fs::symlink_metadata(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    let t = m.file_type();
    if t.is_symlink() {
        return Err(format!(
            "{} is a symlink; a directory artifact holds only regular files (copy the file in instead)",
            p.display()
        ));
    }
    if !t.is_file() && !t.is_dir() {
        return Err(format!(
            "{} is not a regular file (a socket, pipe or device); a directory artifact holds only regular files",
            p.display()
        ));
    }
    Ok(())
}

fn walk(root: &Path, prefix: &str, out: &mut Vec<String>) -> Result<(), String> {
    for name in read_dir(&root.join(prefix))? {
        let rel = if prefix.is_empty() {
            name
        } else {
            format!("{prefix}/{name}")
        };
        check_kind(root, &rel)?;
        if root.join(&rel).is_dir() {
            walk(root, &rel, out)?;
        } else {
            out.push(rel);
        }
    }
    Ok(())
}

fn pack(root: &Path, mut files: Vec<String>) -> Result<Vec<u8>, String> {
    files.sort();
    let mut manifest = MAGIC.to_vec();
    let mut contents = Vec::new();
    for rel in &files {
        if rel.contains('\n') {
            return Err(format!(
                "{}: a file name holds a newline",
                root.join(rel).display()
            ));
        }
        let bytes = std::fs::read(root.join(rel))
            .map_err(|e| format!("{}: {e}", root.join(rel).display()))?;
        manifest.extend_from_slice(
            format!("{} {} {rel}\n", bytes.len(), Digest::of(&bytes).hex()).as_bytes(),
        );
        contents.extend_from_slice(&bytes);
    }
    manifest.push(b'\n');
    manifest.extend_from_slice(&contents);
    Ok(manifest)
}

/// `*` (any run of characters) and `?` (one character) against a file name.
fn matches(pattern: &str, name: &str) -> bool {
    fn go(p: &[char], n: &[char]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some('*'), _) => go(&p[1..], n) || (!n.is_empty() && go(p, &n[1..])),
            (Some('?'), Some(_)) => go(&p[1..], &n[1..]),
            (Some(a), Some(b)) if a == b => go(&p[1..], &n[1..]),
            _ => false,
        }
    }
    let p: Vec<char> = pattern.chars().collect();
    let n: Vec<char> = name.chars().collect();
    !name.starts_with('.') && go(&p, &n)
}

/// The files of a tree blob and where its contents start; the error says what is malformed.
pub fn manifest(bytes: &[u8]) -> Result<(Vec<TreeFile>, usize), String> {
    let rest = bytes
        .strip_prefix(MAGIC)
        .ok_or("not a directory artifact")?;
    let mut at = MAGIC.len();
    let mut files = Vec::new();
    for line in rest.split(|b| *b == b'\n') {
        at += line.len() + 1;
        if line.is_empty() {
            return Ok((files, at));
        }
        let text = std::str::from_utf8(line).map_err(|_| "manifest is not UTF-8")?;
        let mut parts = text.splitn(3, ' ');
        let (Some(size), Some(hex), Some(path)) = (parts.next(), parts.next(), parts.next()) else {
            return Err(format!("bad manifest line `{text}`"));
        };
        let size = size.parse().map_err(|_| format!("bad size in `{text}`"))?;
        let digest = Digest::parse(hex).ok_or_else(|| format!("bad digest in `{text}`"))?;
        files.push(TreeFile {
            path: path.to_string(),
            digest,
            size,
        });
    }
    Err("manifest has no end".into())
}

/// Writes the files of a tree blob under `dest` (created); a path that would leave `dest`,
/// a size or digest that does not match, is refused naming the path.
pub fn unpack(bytes: &[u8], dest: &Path) -> Result<Vec<String>, String> {
    let (files, mut at) = manifest(bytes)?;
    std::fs::create_dir_all(dest).map_err(|e| format!("{}: {e}", dest.display()))?;
    let mut written = Vec::new();
    for f in files {
        let inside = Path::new(&f.path)
            .components()
            .all(|c| matches!(c, Component::Normal(_)));
        if !inside || f.path.is_empty() {
            return Err(format!("path `{}` would leave the directory", f.path));
        }
        let end = at
            .checked_add(f.size as usize)
            .filter(|e| *e <= bytes.len())
            .ok_or_else(|| format!("`{}` is cut short", f.path))?;
        let body = &bytes[at..end];
        if Digest::of(body) != f.digest {
            return Err(format!("`{}` does not match its digest", f.path));
        }
        let p = dest.join(&f.path);
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
        }
        std::fs::write(&p, body).map_err(|e| format!("{}: {e}", p.display()))?;
        written.push(f.path);
        at = end;
    }
    Ok(written)
}

/// The paths that differ between two tree blobs: changed, added (`+`) or removed (`-`).
pub fn changed_files(old: &[u8], new: &[u8]) -> Vec<String> {
    let (Ok((a, _)), Ok((b, _))) = (manifest(old), manifest(new)) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for f in &b {
        match a.iter().find(|o| o.path == f.path) {
            None => out.push(format!("+{}", f.path)),
            Some(o) if o.digest != f.digest => out.push(f.path.clone()),
            Some(_) => {}
        }
    }
    for o in a.iter().filter(|o| !b.iter().any(|f| f.path == o.path)) {
        out.push(format!("-{}", o.path));
    }
    out.sort_by(|x, y| {
        x.trim_start_matches(['+', '-'])
            .cmp(y.trim_start_matches(['+', '-']))
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_packs_sorted_unpacks_equal_and_names_changes() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("data");
        std::fs::create_dir_all(d.join("sub")).unwrap();
        std::fs::write(d.join("b.csv"), "1,2\n").unwrap();
        std::fs::write(d.join("a.csv"), "3\n").unwrap();
        std::fs::write(d.join("sub/c.txt"), "x").unwrap();
        let blob = pack_dir(&d).unwrap();
        assert!(is_tree(&blob));
        let (files, _) = manifest(&blob).unwrap();
        let names: Vec<_> = files.iter().map(|f| f.path.as_str()).collect();
        assert_eq!(names, ["a.csv", "b.csv", "sub/c.txt"]);
        assert_eq!(files[0].digest, Digest::of(b"3\n"));
        let out = dir.path().join("out");
        unpack(&blob, &out).unwrap();
        assert_eq!(std::fs::read_to_string(out.join("sub/c.txt")).unwrap(), "x");
        assert_eq!(pack_dir(&out).unwrap(), blob);
        let globbed = pack_glob(dir.path(), "data/*.csv").unwrap();
        let (g, _) = manifest(&globbed).unwrap();
        assert_eq!(g.len(), 2);
        std::fs::write(d.join("a.csv"), "4\n").unwrap();
        std::fs::remove_file(d.join("b.csv")).unwrap();
        std::fs::write(d.join("d.csv"), "").unwrap();
        let changed = changed_files(&blob, &pack_dir(&d).unwrap());
        assert_eq!(changed, ["a.csv", "-b.csv", "+d.csv"]);
    }

    #[test]
    fn symlinks_and_escaping_paths_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("data");
        std::fs::create_dir_all(&d).unwrap();
        std::os::unix::fs::symlink("/etc/passwd", d.join("link")).unwrap();
        let e = pack_dir(&d).unwrap_err();
        assert!(e.contains("link") && e.contains("symlink"), "{e}");
        let mut evil = MAGIC.to_vec();
        evil.extend_from_slice(format!("1 {} ../x\n\nA", Digest::of(b"A").hex()).as_bytes());
        let e = unpack(&evil, &dir.path().join("o")).unwrap_err();
        assert!(e.contains("../x") && e.contains("leave"), "{e}");
        assert!(matches("*.csv", "a.csv") && !matches("*.csv", "a.txt"));
        assert!(matches("run?.log", "run1.log") && !matches("*", ".hidden"));
        assert!(is_glob("data/*.csv") && !is_glob("data/a.csv"));
    }
}
