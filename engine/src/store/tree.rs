//! Directory and glob inputs, and directory results, as the store sees them: packed into a
//! tree blob ([`crate::base::tree`]) whose digest stands for the whole directory. A plan's
//! file input whose path is a directory (`data/`) or a glob (`data/*.csv`) is read with
//! [`read_input`]; [`Store::hash_file`] hashes it the same way, and keeps the blob as an
//! object so that `status --why` can name the file that changed since the lock
//! ([`Store::changed_in_tree`]). A published directory result is hashed the same way, so
//! an unpacked copy under `results/` compares equal to its object.

use super::Store;
use crate::base::canonical::Digest;
use crate::base::tree;
use std::path::Path;

/// Whether a file input's path is read as a tree: a glob, or an existing directory.
pub fn is_tree_path(path: &Path) -> bool {
    path.to_str().is_some_and(tree::is_glob) || path.is_dir()
}

/// The bytes of a file input: the file, or the directory or glob packed as a tree blob.
pub fn read_input(path: &Path) -> Result<Vec<u8>, std::io::Error> {
    if let Some(text) = path.to_str().filter(|t| tree::is_glob(t)) {
        return tree::pack_glob(Path::new(""), text).map_err(std::io::Error::other);
    }
    if path.is_dir() {
        return tree::pack_dir(path).map_err(std::io::Error::other);
    }
    std::fs::read(path)
}

impl Store {
    /// The digest of a directory or glob (see the module doc), its blob kept as an object.
    pub(crate) fn hash_tree(&self, path: &Path) -> Result<Digest, std::io::Error> {
        let blob = read_input(path)?;
        self.put(&blob).map_err(std::io::Error::other)
    }

    /// The files of the tree at `path` that differ from the stored tree `old` (`+` added,
    /// `-` removed); empty when either is not a tree or `old` is not in the store.
    pub fn changed_in_tree(&self, old: &Digest, path: &Path) -> Vec<String> {
        let (Ok(before), Ok(now)) = (self.get(old), read_input(path)) else {
            return Vec::new();
        };
        tree::changed_files(&before, &now)
    }

    /// Writes a tree object's files as the directory `dest`, replacing what was there
    /// (through a sibling temp directory, renamed into place).
    pub fn unpack_tree(&self, bytes: &[u8], dest: &Path) -> Result<(), String> {
        let parent = dest.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        let tmp = tempfile::Builder::new()
            .prefix(".pipeline-tree-")
            .tempdir_in(parent)
            .map_err(|e| format!("{}: {e}", parent.display()))?;
        tree::unpack(bytes, tmp.path())?;
        if dest.exists() {
            let old = std::fs::symlink_metadata(dest).map_err(|e| e.to_string())?;
            if old.is_dir() {
                std::fs::remove_dir_all(dest)
            } else {
                std::fs::remove_file(dest)
            }
            .map_err(|e| format!("replacing {}: {e}", dest.display()))?;
        }
        let kept = tmp.keep();
        std::fs::rename(&kept, dest).map_err(|e| format!("{}: {e}", dest.display()))
    }
}
