//! Atomic writes of workspace files (`results/`, locks, experiment files): the bytes go to a
//! temp file in the same directory, which is then renamed over the target, so a reader (or a
//! kill at any moment) sees the old file or the new one, never a part. [`Beside`] does the
//! same for a file written in pieces.

use std::io::Write;
use std::path::{Path, PathBuf};

/// A file could not be written; the message names it.
#[derive(Debug, thiserror::Error)]
#[error("writing {}: {source}", path.display())]
pub struct WriteError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// Writes `bytes` to `path` through a temp file in the same directory and a rename.
pub fn write_beside(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let mut file = Beside::create(path)?;
    file.file().write_all(bytes).map_err(|e| file.error(e))?;
    file.persist()
}

/// A file written in pieces beside its target (a temp file in the same directory, as
/// [`write_beside`] writes), renamed over the target by [`Beside::persist`]; dropped before
/// that, it is removed. For outputs too large to hold in memory first (`pipeline archive`).
pub struct Beside {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl Beside {
    /// The temp file for `path` (its directory created if need be).
    pub fn create(path: &Path) -> Result<Beside, WriteError> {
        let io = |source: std::io::Error| WriteError {
            path: path.to_path_buf(),
            source,
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).map_err(io)?;
        // 0666 filtered by the umask, as any other program's new file (tempfile's default 0600
        // would make every result private).
        let tmp = tempfile::Builder::new()
            .prefix(TEMP_PREFIX)
            .permissions(std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .tempfile_in(dir)
            .map_err(io)?;
        Ok(Beside {
            tmp,
            path: path.to_path_buf(),
        })
    }

    /// The temp file, to write (and seek in).
    pub fn file(&mut self) -> &mut std::fs::File {
        self.tmp.as_file_mut()
    }

    /// An I/O error of writing the temp file, named by the target.
    pub fn error(&self, source: std::io::Error) -> WriteError {
        WriteError {
            path: self.path.clone(),
            source,
        }
    }

    /// Renames the temp file over the target.
    pub fn persist(self) -> Result<(), WriteError> {
        let Beside { tmp, path } = self;
        tmp.persist(&path).map_err(|e| WriteError {
            path,
            source: e.error,
        })?;
        Ok(())
    }
}

/// The prefix of [`write_beside`]'s temp files.
pub const TEMP_PREFIX: &str = ".pipeline-tmp-";

/// Every temp file of [`write_beside`] below `dir` (recursively, in path order): what a
/// write killed before its rename leaves behind. Symlinks are not followed.
pub fn stray_temp_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let Ok(t) = e.file_type() else { continue };
            if t.is_dir() {
                todo.push(e.path());
            } else if e.file_name().to_string_lossy().starts_with(TEMP_PREFIX) {
                out.push(e.path());
            }
        }
    }
    out.sort();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_replaces_the_file_and_leaves_no_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("sub").join("x.txt");
        write_beside(&path, b"one").unwrap();
        write_beside(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        let names: Vec<_> = std::fs::read_dir(dir.path().join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["x.txt"]);
        let e = write_beside(&dir.path().join("sub/x.txt/y"), b"z").unwrap_err();
        assert!(e.to_string().starts_with("writing "), "{e}");
    }

    #[test]
    fn a_file_written_in_pieces_appears_whole_on_persist_and_not_at_all_when_dropped() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.mcap");
        write_beside(&path, b"old").unwrap();
        let mut f = Beside::create(&path).unwrap();
        f.file().write_all(b"ne").unwrap();
        f.file().write_all(b"w").unwrap();
        assert_eq!(
            std::fs::read(&path).unwrap(),
            b"old",
            "not before the rename"
        );
        f.persist().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        let mut dropped = Beside::create(&path).unwrap();
        dropped.file().write_all(b"part").unwrap();
        drop(dropped);
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert!(stray_temp_files(dir.path()).is_empty());
    }
}
