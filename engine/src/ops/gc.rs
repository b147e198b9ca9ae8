//! `pipeline gc [--dry-run]`: remove store objects and run-cache entries that no lock in the
//! workspace refers to (the lock of every pipeline file beside this one counts, and every
//! experiment's lock under `experiments/` or `<stem>.experiments/`; other tools' `*.lock`
//! files, such as `Cargo.lock`, are not read), through [`referenced`], the
//! one walk of "what do these locks refer to" (`push` and `pull` use it too).

use crate::base::canonical::Digest;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::locks::workspace_locks;
use crate::store::references::referenced;
use crate::store::workspace::Workspace;
use crate::store::wslock::WorkspaceLock;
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
