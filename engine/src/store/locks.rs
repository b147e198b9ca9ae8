//! The lock files of a workspace: reading and writing a pipeline's lock, finding every lock
//! of the workspace (the pipeline files' and the experiments'), and the previous records of
//! a stage's instances that a lock (with its items objects in the store) holds.

use super::Store;
use super::error::EngineError;
use super::lock::{InstanceRecord, ItemsRecord, LOCK_HEADER, Lock, LockStage};
use super::workspace::Workspace;
use crate::base::atomic::write_beside;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The workspace's lock, if present and readable (an unreadable one is reported and replaced).
pub fn read_lock(ws: &Workspace, notice: &mut dyn FnMut(&str)) -> Option<Lock> {
    let text = std::fs::read_to_string(&ws.lock_file).ok()?;
    let name = ws
        .lock_file
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    match Lock::parse(&text, &name) {
        Ok(l) => Some(l),
        Err(e) => {
            notice(&format!("ignoring unreadable lock: {e}"));
            None
        }
    }
}

/// Writes the lock if its text changed; returns whether it did.
pub fn write_lock(path: &Path, lock: &Lock) -> Result<bool, EngineError> {
    lock.check_names()
        .map_err(|e| EngineError::Failed(format!("{}: not written: {e}", path.display())))?;
    let text = lock.render();
    let changed = std::fs::read_to_string(path).ok().as_deref() != Some(text.as_str());
    if changed {
        write_beside(path, text.as_bytes())?;
    }
    Ok(changed)
}

/// The previous records of a stage's instances, by label (from the lock and, for matrix
/// stages, the items object in the store).
pub fn old_records(
    lock: Option<&Lock>,
    stage: &str,
    store: &Store,
) -> (Option<LockStage>, BTreeMap<String, InstanceRecord>) {
    let Some(entry) = lock.and_then(|l| l.stage(stage)).cloned() else {
        return (None, BTreeMap::new());
    };
    let mut map = BTreeMap::new();
    if entry.is_matrix() {
        if let Some(items) = entry
            .items
            .and_then(|d| store.get(&d).ok())
            .and_then(|b| serde_json::from_slice::<ItemsRecord>(&b).ok())
        {
            for r in items.items {
                map.insert(r.label.clone(), r);
            }
        }
    } else if let Some(r) = entry.plain_record(stage) {
        map.insert(stage.to_string(), r);
    }
    (Some(entry), map)
}

/// Parses the given lock files; the name of each is its file name.
pub fn read_locks(paths: &[PathBuf]) -> Result<Vec<(String, Lock)>, EngineError> {
    let mut out = Vec::new();
    for path in paths {
        let name = path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let text = std::fs::read_to_string(path)
            .map_err(|e| EngineError::Failed(format!("{}: {e}", path.display())))?;
        out.push((name.clone(), Lock::parse(&text, &name)?));
    }
    Ok(out)
}

/// Whether `path` (named `fname`, `depth` directories below the workspace) is a lock the
/// engine writes: beside the pipeline files, `STEM.lock` of a pipeline file `STEM.yaml` (or
/// `.yml`) there, or any `.lock` that starts with the line every pipeline lock starts with
/// (the lock of a pipeline file since removed); in an experiment's directory, the lock of
/// the pipeline file the experiments belong to. Other tools' locks (`Cargo.lock`,
/// `yarn.lock`, ...) are not the pipeline's and are never read.
fn is_pipeline_lock(path: &std::path::Path, fname: &str, depth: usize) -> bool {
    let Some(stem) = fname.strip_suffix(".lock") else {
        return false;
    };
    if stem.is_empty() {
        return false;
    }
    if depth == 0 {
        let dir = path.parent().unwrap_or(std::path::Path::new("."));
        return ["yaml", "yml"]
            .iter()
            .any(|x| dir.join(format!("{stem}.{x}")).is_file())
            || starts_with_lock_header(path);
    }
    // experiments/NAME/pipeline.lock, OTHER.experiments/NAME/OTHER.lock (and one level
    // deeper for sweep members).
    let Some(top) = path
        .ancestors()
        .nth(depth)
        .and_then(|p| p.file_name())
        .and_then(|n| n.to_str())
    else {
        return false;
    };
    let owner = if top == "experiments" {
        "pipeline"
    } else {
        top.strip_suffix(".experiments").unwrap_or("")
    };
    stem == owner
}

/// Whether the file's first line is the one [`Lock::render`] writes.
fn starts_with_lock_header(path: &std::path::Path) -> bool {
    use std::io::Read;
    let header = LOCK_HEADER.as_bytes();
    let mut head = vec![0u8; header.len()];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && head == header
}

/// Every lock of the workspace: the pipeline locks beside the pipeline file, then every
/// experiment's lock (`experiments/NAME/pipeline.lock`, `experiments/SWEEP/MEMBER/`, and the
/// same under `<stem>.experiments/`), each with a name for messages (see
/// [`is_pipeline_lock`]: other tools' `*.lock` files are left alone). An unreadable pipeline
/// lock is an error.
pub fn workspace_locks(ws: &Workspace) -> Result<Vec<(String, Lock)>, EngineError> {
    let mut paths: Vec<std::path::PathBuf> = Vec::new();
    let mut dirs = vec![(ws.dir.clone(), 0usize)];
    while let Some((dir, depth)) = dirs.pop() {
        let Ok(rd) = std::fs::read_dir(&dir) else {
            if depth == 0 {
                return Err(EngineError::Failed(format!(
                    "{}: cannot read the workspace directory",
                    dir.display()
                )));
            }
            continue;
        };
        for e in rd.flatten() {
            let path = e.path();
            let fname = e.file_name().to_string_lossy().into_owned();
            if path.is_dir() {
                let experiments =
                    depth == 0 && (fname == "experiments" || fname.ends_with(".experiments"));
                if experiments || (1..=2).contains(&depth) {
                    dirs.push((path, depth + 1));
                }
            } else if is_pipeline_lock(&path, &fname, depth) {
                paths.push(path);
            }
        }
    }
    paths.sort();
    let mut out = Vec::new();
    for path in paths {
        let name = path
            .strip_prefix(&ws.dir)
            .unwrap_or(&path)
            .display()
            .to_string();
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let lock = Lock::parse(&text, &name).map_err(|e| {
            // Refuse to guess: deleting what an unreadable lock refers to loses work.
            EngineError::Failed(format!("{e}\ngc stops: fix or remove this lock first"))
        })?;
        out.push((name, lock));
    }
    Ok(out)
}
