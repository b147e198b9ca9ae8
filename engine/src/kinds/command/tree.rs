//! Directory inputs and outputs of a `command` stage (the blob format is
//! [`crate::base::tree`]).
//!
//! An output declared with a trailing `/` (`outputs: {model: model/}`) is a directory: the
//! program writes files under `outputs/model/`, and they are stored as one tree artifact. A
//! directory or glob input (`data/`, `data/*.csv`), or a tree artifact from another stage,
//! is unpacked into the scratch directory as a directory (read-only files): a directory or
//! glob written as a relative path at that path (a glob at the directory part, holding just
//! the matched files), anything else under `inputs/NAME/`.

use crate::base::tree;
use crate::kind::context::StageError;
use std::path::Path;

/// The name of a declared output without its directory mark: `model/` → `model`.
pub fn file_of(declared: &str) -> &str {
    declared.strip_suffix('/').unwrap_or(declared)
}

/// Whether a declared output is a directory (`model/`).
pub fn is_dir(declared: &str) -> bool {
    declared.ends_with('/') && declared.len() > 1
}

/// Whether `found` (a file under `outputs/`, relative) is a declared output or inside a
/// declared directory output.
pub fn is_declared(found: &str, declared: &[&String]) -> bool {
    declared.iter().any(|d| {
        if is_dir(d) {
            found.starts_with(d.as_str())
        } else {
            found == d.as_str()
        }
    })
}

/// An output's bytes: the file, or the directory packed as a tree. `None`: not written.
pub fn read_output(path: &Path, declared: &str) -> Result<Option<Vec<u8>>, StageError> {
    if is_dir(declared) {
        if !path.is_dir() {
            return Ok(None);
        }
        return tree::pack_dir(path)
            .map(Some)
            .map_err(|m| StageError::new(format!("output directory outputs/{declared}: {m}")));
    }
    Ok(std::fs::read(path).ok())
}

/// Where a directory or glob input given as `source` lies in the scratch directory, if at
/// its path as written: a glob at its directory part.
pub fn tree_source_path(source: &str) -> String {
    if tree::is_glob(source) {
        source
            .rsplit_once('/')
            .map(|(d, _)| format!("{d}/"))
            .unwrap_or_else(|| "./".into())
    } else {
        source.to_string()
    }
}

/// Unpacks a tree artifact at `dest`, its files read-only.
pub fn place_tree(bytes: &[u8], dest: &Path) -> Result<(), StageError> {
    use std::os::unix::fs::PermissionsExt;
    let written = tree::unpack(bytes, dest)
        .map_err(|m| StageError::new(format!("scratch {}: {m}", dest.display())))?;
    for rel in written {
        let p = dest.join(rel);
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o444))
            .map_err(|e| StageError::new(format!("scratch {}: {e}", p.display())))?;
    }
    Ok(())
}
