//! The scratch directory a `command` stage runs in: its declared inputs written read-only
//! where the placeholders say ([`place_inputs`], [`write_inputs`]; never under `outputs/`)
//! and an empty `outputs/` ([`output_paths`]). The directory itself is lent by the run
//! ([`StageContext::scratch_dir`]), made with the directories [`scratch_dirs`] lists.

use super::CommandParams;
use crate::base::scratch::{ScratchLease, Wanted};
use crate::kind::InputSpec;
use crate::kind::context::{StageContext, StageError};
use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

/// Where one input item goes in the scratch directory.
pub(super) struct Placement<'c> {
    /// Its path relative to the scratch directory.
    pub rel: String,
    bytes: &'c [u8],
    /// A directory or glob input, unpacked as a directory at `rel`.
    tree: bool,
}

/// Where each declared input's items go: a file input at its path as written (a relative
/// path inside the workspace), anything else under `inputs/NAME/`. Returns each input's
/// placements, by input name.
pub(super) fn place_inputs<'c>(
    specs: &[InputSpec],
    ctx: &'c StageContext<'_>,
) -> Result<BTreeMap<String, Vec<Placement<'c>>>, StageError> {
    let mut inputs = BTreeMap::new();
    for spec in specs.iter().filter(|s| !s.program) {
        let source = ctx.input_source(spec.name).unwrap_or("").to_string();
        let names = ctx.input_names(spec.name);
        let items = ctx.inputs(spec.name)?;
        let mut placed = Vec::new();
        for (i, bytes) in items.iter().enumerate() {
            let tree = crate::base::tree::is_tree(bytes);
            let at = if tree {
                super::tree::tree_source_path(&source)
            } else {
                source.clone()
            };
            // A file input keeps its path as written: with a `/`, or a plain name (a file
            // input's item is named after the file, a stage output's after its declared
            // file, never `STAGE.OUTPUT`).
            let file_like = at.contains('/') || names.get(i) == Some(&at);
            let rel = if items.len() == 1 && file_like && placeable(at.trim_end_matches('/')) {
                at
            } else {
                let file = names.get(i).cloned().unwrap_or_else(|| format!("item{i}"));
                if items.len() == 1 {
                    format!("inputs/{}/{file}", spec.name)
                } else {
                    format!("inputs/{}/{i:04}-{file}", spec.name)
                }
            };
            placed.push(Placement {
                rel,
                bytes: &bytes[..],
                tree,
            });
        }
        inputs.insert(spec.name.to_string(), placed);
    }
    Ok(inputs)
}

/// The directories a stage's scratch directory starts with: `outputs/` and the directory
/// of every input file (so writing the inputs makes none).
pub(super) fn scratch_dirs(inputs: &BTreeMap<String, Vec<Placement<'_>>>) -> Vec<PathBuf> {
    let mut dirs = vec![PathBuf::from("outputs")];
    for p in inputs.values().flatten().filter(|p| !p.tree) {
        if let Some(d) = Path::new(&p.rel).parent()
            && !d.as_os_str().is_empty()
        {
            dirs.push(d.to_path_buf());
        }
    }
    dirs.sort();
    dirs.dedup();
    dirs
}

/// The input files written as read-only copies (not the unpacked trees): their paths and
/// bytes, which a reused scratch directory may still hold intact.
pub(super) fn wanted_files<'p>(
    inputs: &'p BTreeMap<String, Vec<Placement<'_>>>,
) -> Vec<Wanted<'p>> {
    inputs
        .values()
        .flatten()
        .filter(|p| !p.tree)
        .map(|p| (Path::new(&p.rel), p.bytes))
        .collect()
}

/// Writes the placed inputs into the scratch directory of `lease`, read-only (but for the
/// files it already holds intact); returns each input's paths, relative to it.
pub(super) fn write_inputs(
    inputs: BTreeMap<String, Vec<Placement<'_>>>,
    lease: &ScratchLease<'_>,
) -> Result<BTreeMap<String, Vec<String>>, StageError> {
    let root = lease.path();
    let mut paths = BTreeMap::new();
    for (name, placed) in inputs {
        let mut rels = Vec::with_capacity(placed.len());
        for p in placed {
            if p.tree {
                super::tree::place_tree(p.bytes, &root.join(&p.rel))?;
            } else if !lease.holds(Path::new(&p.rel)) {
                write_read_only(&root.join(&p.rel), p.bytes)?;
            }
            rels.push(p.rel);
        }
        paths.insert(name, rels);
    }
    Ok(paths)
}

/// Each output's path under `outputs/` (which the scratch directory starts with, see
/// [`scratch_dirs`]).
pub(super) fn output_paths(p: &CommandParams) -> BTreeMap<String, String> {
    p.outputs
        .iter()
        .map(|(n, f)| (n.clone(), format!("outputs/{f}")))
        .collect()
}

/// Whether a file input may sit at its path as written: a relative path inside the scratch
/// directory and not under `outputs/` (where it would be taken for the stage's output).
fn placeable(p: &str) -> bool {
    inside(p)
        && Path::new(p)
            .components()
            .find(|c| matches!(c, Component::Normal(_)))
            .is_some_and(|c| !matches!(c.as_os_str().to_str(), Some("outputs")))
}

/// Whether `p` is a relative path that stays inside its directory.
fn inside(p: &str) -> bool {
    let path = Path::new(p);
    !p.is_empty()
        && path.is_relative()
        && path
            .components()
            .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
}

/// Writes `bytes` to `path` read-only: a new file is made with mode 0444 (so no chmod
/// follows), and its directories only when missing.
fn write_read_only(path: &Path, bytes: &[u8]) -> Result<(), StageError> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let err = |e: std::io::Error| StageError::new(format!("scratch {}: {e}", path.display()));
    let create = || {
        std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(0o444)
            .open(path)
    };
    let mut file = match create() {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            if let Some(d) = path.parent() {
                std::fs::create_dir_all(d)
                    .map_err(|e| StageError::new(format!("scratch {}: {e}", d.display())))?;
            }
            create()
        }
        r => r,
    }
    .map_err(err)?;
    file.write_all(bytes).map_err(err)
}
