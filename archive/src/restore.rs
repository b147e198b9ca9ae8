//! Where an archived run's files go when it is restored for re-execution: a pure, lexical
//! mapping from the paths the pipeline names (`datasets/world.yaml`, `../outside/data/x.tsv`,
//! `/data/trials.tsv`) to paths below one restore directory, so that nothing is ever written
//! outside it.
//!
//! The workspace is nested `up/` directories deep, one per level that a relative input climbs
//! above the workspace (`DIR/up/workspace` for `../outside/...`), so relative inputs keep their
//! path text: the restored pipeline file reads them exactly as the original did, and
//! `pipeline run` works in a kept restore. Absolute inputs go below `DIR/absolute/`, where no
//! relative input can reach (every relative input lands below `DIR/up` or
//! `DIR/workspace`); the caller re-points the plan at them.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use crate::error::ArchiveError;
use crate::run_archive::InputFile;

/// Name of the restored workspace directory.
pub const WORKSPACE_DIR: &str = "workspace";
/// Name of each directory level above the workspace that relative inputs climb into.
pub const UP_DIR: &str = "up";
/// Directory (below the restore directory) that holds inputs with absolute paths.
pub const ABSOLUTE_DIR: &str = "absolute";

/// The restore layout, relative to the restore directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RestoreLayout {
    /// The workspace directory, e.g. `workspace` or `up/workspace`.
    pub workspace: PathBuf,
    /// The pipeline file, `<workspace>/<name>`.
    pub pipeline_file: PathBuf,
    /// Input path text -> restored file, one per input in the order given. Paths are
    /// relative, made of plain names only (no `..`, no root), so joining them to the restore
    /// directory can only reach inside it. Two inputs may share a file only when their bytes
    /// are identical (e.g. `data/x` and `./data/x`).
    pub files: Vec<(String, PathBuf)>,
}

fn refuse(path: &str, reason: impl Into<String>) -> ArchiveError {
    ArchiveError::Restore {
        path: path.to_string(),
        reason: reason.into(),
    }
}

/// A path split lexically: how many levels it climbs above its start, then the names below.
struct Lexical {
    absolute: bool,
    ups: usize,
    names: Vec<String>,
}

fn lexical(text: &str) -> Result<Lexical, ArchiveError> {
    if text.is_empty() {
        return Err(refuse(text, "the path is empty"));
    }
    if text.contains('\0') {
        return Err(refuse(text, "the path contains a NUL byte"));
    }
    let mut l = Lexical {
        absolute: false,
        ups: 0,
        names: Vec::new(),
    };
    for c in Path::new(text).components() {
        match c {
            Component::RootDir => l.absolute = true,
            Component::Prefix(_) => {
                return Err(refuse(text, "drive and UNC prefixes cannot be restored"));
            }
            Component::CurDir => {}
            Component::ParentDir => {
                if l.names.pop().is_none() && !l.absolute {
                    l.ups += 1;
                }
                // `/..` is `/`, as the operating system has it.
            }
            Component::Normal(n) => {
                let n = n
                    .to_str()
                    .ok_or_else(|| refuse(text, "the path is not UTF-8"))?;
                l.names.push(n.to_string());
            }
        }
    }
    if l.names.is_empty() {
        return Err(refuse(text, "the path names a directory, not a file"));
    }
    Ok(l)
}

/// Lays out the restore of the pipeline file `pipeline_file` (a plain file name; its bytes
/// hash to `pipeline_blake3`) and its file `inputs`. Fails, naming the input, when a path
/// cannot be restored (empty, a directory, a drive prefix) or when two inputs with different
/// bytes land on the same file (the pipeline file included).
pub fn restore_layout(
    pipeline_file: &str,
    pipeline_blake3: &str,
    inputs: &[InputFile],
) -> Result<RestoreLayout, ArchiveError> {
    let plain = Path::new(pipeline_file).components().count() == 1
        && matches!(
            Path::new(pipeline_file).components().next(),
            Some(Component::Normal(_))
        );
    if !plain {
        return Err(refuse(
            pipeline_file,
            "the pipeline file must be a plain file name",
        ));
    }
    let parsed: Vec<Lexical> = inputs
        .iter()
        .map(|i| lexical(&i.path))
        .collect::<Result<_, _>>()?;
    let depth = parsed
        .iter()
        .filter(|l| !l.absolute)
        .map(|l| l.ups)
        .max()
        .unwrap_or(0);
    // The workspace's own components below the restore directory: `up` x depth, `workspace`.
    let mut ws: Vec<String> = vec![UP_DIR.to_string(); depth];
    ws.push(WORKSPACE_DIR.to_string());
    let workspace: PathBuf = ws.iter().collect();
    let pipeline_path = workspace.join(pipeline_file);

    let mut files = Vec::new();
    // Restored file -> (who put it there, the blake3 of its bytes).
    let mut taken: BTreeMap<PathBuf, (String, &str)> = BTreeMap::new();
    taken.insert(
        pipeline_path.clone(),
        (
            format!("the pipeline file {pipeline_file}"),
            pipeline_blake3,
        ),
    );
    for (input, l) in inputs.iter().zip(parsed) {
        let mut parts: Vec<String> = if l.absolute {
            vec![ABSOLUTE_DIR.to_string()]
        } else {
            ws[..ws.len() - l.ups].to_vec()
        };
        parts.extend(l.names);
        let path: PathBuf = parts.iter().collect();
        match taken.get(&path) {
            Some((who, hash)) if *hash != input.blake3 => {
                return Err(refuse(
                    &input.path,
                    format!(
                        "it lands on the same restored file ({}) as {who}, with different bytes",
                        path.display()
                    ),
                ));
            }
            Some(_) => {}
            None => {
                taken.insert(
                    path.clone(),
                    (format!("input '{}'", input.path), &input.blake3),
                );
            }
        }
        files.push((input.path.clone(), path));
    }
    Ok(RestoreLayout {
        workspace,
        pipeline_file: pipeline_path,
        files,
    })
}
