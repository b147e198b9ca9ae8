//! `pipeline gc [--dry-run]`: remove store objects and run-cache entries that no lock in the
//! workspace refers to (the lock of every pipeline file beside this one counts, and every
//! experiment's lock under `experiments/` or `<stem>.experiments/`; other tools' `*.lock`
//! files, such as `Cargo.lock`, are not read). [`referenced`] is the
//! one walk of "what do these locks refer to"; `push` and `pull` use it too.

use crate::base::canonical::Digest;
use crate::error::EngineError;
use crate::lockfile::{GroupRecord, ItemsRecord, Lock, LockStage, is_group};
use crate::store::Store;
use crate::workspace::Workspace;
use crate::wslock::WorkspaceLock;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

#[derive(Debug, Clone, Serialize)]
pub struct GcReport {
    pub dry_run: bool,
    pub locks: Vec<String>,
    pub objects_kept: usize,
    pub objects_removed: usize,
    pub runs_kept: usize,
    pub runs_removed: usize,
    pub bytes_removed: u64,
}

/// Every store object and run-cache key that some locks refer to: stage outputs, the items
/// objects of matrix stages and the objects of sweep groups, and every instance key and
/// output those name.
#[derive(Debug, Clone, Default)]
pub struct References {
    /// Every object (outputs and items objects).
    pub objects: BTreeSet<Digest>,
    /// The items and group objects among them (a puller needs these before it can see the
    /// rest; a group names items objects of its own, so a puller reads in rounds).
    pub items: BTreeSet<Digest>,
    /// Every run-cache key, with the outputs the lock records for it.
    pub runs: BTreeMap<Digest, BTreeMap<String, Digest>>,
    /// A name for every object and key, for messages: `stage.output`, `label.output`, `label`.
    pub names: BTreeMap<Digest, String>,
    /// Items objects that could not be read, as `lock: stage: why`; what they name is missing
    /// above. gc refuses to work with any; a pull reports them.
    pub unresolved: Vec<String>,
}

/// The objects and run keys that `locks` (each with its file name, for messages) refer to.
/// `items_object` returns the bytes of an items object (from the local store, or for a pull
/// from the remote), or why it cannot.
pub fn referenced(
    locks: &[(String, Lock)],
    items_object: &mut dyn FnMut(&Digest) -> Result<Vec<u8>, String>,
) -> References {
    let mut r = References::default();
    for (name, lock) in locks {
        // A sweep group's block stands for its member stages' blocks, held in its object.
        let mut blocks: Vec<(String, LockStage)> = Vec::new();
        for (stage, st) in &lock.stages {
            if !is_group(stage) {
                blocks.push((stage.clone(), st.clone()));
                continue;
            }
            let Some(d) = st.items else { continue };
            r.objects.insert(d);
            r.items.insert(d);
            r.names
                .entry(d)
                .or_insert_with(|| format!("{stage} (group)"));
            match items_object(&d).and_then(|b| {
                serde_json::from_slice::<GroupRecord>(&b)
                    .map_err(|e| format!("not a sweep group record: {e}"))
            }) {
                Ok(g) => blocks.extend(g.stages),
                Err(why) => r.unresolved.push(format!(
                    "{name}: sweep group `{stage}`: object {}: {why}",
                    &d.hex()[..12]
                )),
            }
        }
        for (stage, st) in &blocks {
            if let Some(items) = st.items {
                r.objects.insert(items);
                r.items.insert(items);
                r.names
                    .entry(items)
                    .or_insert_with(|| format!("{stage} (items)"));
                let detail = items_object(&items).and_then(|b| {
                    serde_json::from_slice::<ItemsRecord>(&b)
                        .map_err(|e| format!("not an items record: {e}"))
                });
                let detail = match detail {
                    Ok(d) => d,
                    Err(why) => {
                        r.unresolved.push(format!(
                            "{name}: stage `{stage}`: items object {}: {why}",
                            &items.hex()[..12]
                        ));
                        continue;
                    }
                };
                for rec in detail.items {
                    for (o, d) in &rec.outputs {
                        r.objects.insert(*d);
                        r.names
                            .entry(*d)
                            .or_insert_with(|| format!("{}.{o}", rec.label));
                    }
                    r.names.entry(rec.key).or_insert_with(|| rec.label.clone());
                    r.runs.insert(rec.key, rec.outputs);
                }
            } else {
                for (o, d) in &st.outputs {
                    r.objects.insert(*d);
                    r.names.entry(*d).or_insert_with(|| format!("{stage}.{o}"));
                }
                if let Some(k) = st.key {
                    r.names.entry(k).or_insert_with(|| stage.clone());
                    r.runs.insert(k, st.outputs.clone());
                }
            }
        }
    }
    r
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

pub fn gc(
    ws: &Workspace,
    dry_run: bool,
    notice: &mut dyn FnMut(&str),
) -> Result<GcReport, EngineError> {
    let _lock = WorkspaceLock::acquire(&ws.store_dir, notice)
        .map_err(|e| EngineError::Failed(format!("cannot lock workspace: {e}")))?;
    let store = Store::open(&ws.store_dir);
    // Refuse to guess: deleting what an unreadable lock refers to loses work.
    let named = workspace_locks(ws).map_err(|e| {
        EngineError::Failed(format!("{e}\ngc stops: fix or remove this lock first"))
    })?;
    let refs = referenced(&named, &mut |d| store.get(d).map_err(|e| e.to_string()));
    if let Some(first) = refs.unresolved.first() {
        return Err(EngineError::Failed(format!(
            "{first}; gc stops rather than guess"
        )));
    }
    let locks: Vec<String> = named.into_iter().map(|(n, _)| n).collect();
    let objects = refs.objects;
    let keys: BTreeSet<Digest> = refs.runs.into_keys().collect();
    let mut report = GcReport {
        dry_run,
        locks,
        objects_kept: 0,
        objects_removed: 0,
        runs_kept: 0,
        runs_removed: 0,
        bytes_removed: 0,
    };
    for (d, path, size) in store.list_objects() {
        if objects.contains(&d) {
            report.objects_kept += 1;
        } else {
            report.objects_removed += 1;
            report.bytes_removed += size;
            if !dry_run {
                store.remove(&path)?;
            }
        }
    }
    for (k, path, size) in store.list_runs() {
        if keys.contains(&k) {
            report.runs_kept += 1;
        } else {
            report.runs_removed += 1;
            report.bytes_removed += size;
            if !dry_run {
                store.remove(&path)?;
            }
        }
    }
    if !dry_run {
        store.clear_tmp();
        let _ = std::fs::remove_dir_all(ws.store_dir.join("corrupt"));
        store.save_stat_cache()?;
    }
    Ok(report)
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
    let header = crate::lockfile::LOCK_HEADER.as_bytes();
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
