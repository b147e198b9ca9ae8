//! `pipeline gc [--dry-run]`: remove store objects and run-cache entries that no lock in the
//! workspace refers to (every `*.lock` beside the pipeline file counts, and every
//! experiment's lock under `experiments/` or `<stem>.experiments/`).

use crate::canonical::Digest;
use crate::error::EngineError;
use crate::lockfile::{GroupRecord, ItemsRecord, Lock, LockStage, is_group};
use crate::store::Store;
use crate::workspace::Workspace;
use crate::wslock::WorkspaceLock;
use serde::Serialize;
use std::collections::BTreeSet;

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

pub fn gc(
    ws: &Workspace,
    dry_run: bool,
    notice: &mut dyn FnMut(&str),
) -> Result<GcReport, EngineError> {
    let _lock = WorkspaceLock::acquire(&ws.store_dir, notice)
        .map_err(|e| EngineError::Failed(format!("cannot lock workspace: {e}")))?;
    let store = Store::open(&ws.store_dir);
    let locks = workspace_locks(ws)?;
    let Referenced { objects, keys } = referenced(&locks, &store)?;
    let locks: Vec<String> = locks.into_iter().map(|(n, _)| n).collect();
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

/// Every object and run-cache key that some locks refer to.
#[derive(Debug, Default)]
pub struct Referenced {
    pub objects: BTreeSet<Digest>,
    pub keys: BTreeSet<Digest>,
}

/// What `locks` refer to: each stage's outputs and key, a matrix stage's items object and
/// every item's outputs and key, a sweep group's object and everything its member stages
/// refer to. An items or group object that is missing or unreadable is an error naming the
/// lock: callers that delete (gc) must not guess.
pub fn referenced(locks: &[(String, Lock)], store: &Store) -> Result<Referenced, EngineError> {
    let mut r = Referenced::default();
    for (name, lock) in locks {
        let mut blocks: Vec<LockStage> = Vec::new();
        for (stage, st) in &lock.stages {
            if is_group(stage) {
                let Some(d) = st.items else { continue };
                r.objects.insert(d);
                let group = store
                    .get(&d)
                    .ok()
                    .and_then(|b| serde_json::from_slice::<GroupRecord>(&b).ok())
                    .ok_or_else(|| {
                        EngineError::Failed(format!(
                            "{name}: sweep group `{stage}`: its object {} is missing or corrupt; gc stops rather than guess",
                            &d.hex()[..12]
                        ))
                    })?;
                blocks.extend(group.stages.into_iter().map(|(_, s)| s));
            } else {
                blocks.push(st.clone());
            }
        }
        for st in &blocks {
            if let Some(items) = st.items {
                r.objects.insert(items);
                let detail = store
                    .get(&items)
                    .ok()
                    .and_then(|b| serde_json::from_slice::<ItemsRecord>(&b).ok())
                    .ok_or_else(|| EngineError::Failed(format!("{name}: stage items object {} is missing or corrupt; gc stops rather than guess", &items.hex()[..12])))?;
                for rec in detail.items {
                    r.keys.insert(rec.key);
                    r.objects.extend(rec.outputs.values().copied());
                }
            } else {
                r.objects.extend(st.outputs.values().copied());
                r.keys.extend(st.key);
            }
        }
    }
    Ok(r)
}

/// Every lock of the workspace: `*.lock` beside the pipeline file, then every experiment's
/// lock (`experiments/NAME/*.lock`, `experiments/SWEEP/MEMBER/*.lock`, and the same under
/// `<stem>.experiments/`), each with a name for messages. An unreadable lock is an error.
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
            } else if path.extension().and_then(|x| x.to_str()) == Some("lock") {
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
