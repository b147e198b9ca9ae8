//! `pipeline gc [--dry-run]`: remove store objects and run-cache entries that no lock in the
//! workspace refers to (every `*.lock` beside the pipeline file counts).

use crate::canonical::Digest;
use crate::error::EngineError;
use crate::lockfile::{ItemsRecord, Lock};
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
    let mut objects: BTreeSet<Digest> = BTreeSet::new();
    let mut keys: BTreeSet<Digest> = BTreeSet::new();
    let mut locks = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(&ws.dir)
        .map_err(|e| EngineError::Failed(format!("{}: {e}", ws.dir.display())))?
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for path in entries {
        if path.extension().and_then(|e| e.to_str()) != Some("lock") {
            continue;
        }
        let name = path
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let lock = match Lock::parse(&text, &name) {
            Ok(l) => l,
            Err(e) => {
                // Refuse to guess: deleting what an unreadable lock refers to loses work.
                return Err(EngineError::Failed(format!(
                    "{e}\ngc stops: fix or remove this lock first"
                )));
            }
        };
        locks.push(name.clone());
        for (_, st) in &lock.stages {
            if let Some(items) = st.items {
                objects.insert(items);
                let detail = store
                    .get(&items)
                    .ok()
                    .and_then(|b| serde_json::from_slice::<ItemsRecord>(&b).ok())
                    .ok_or_else(|| EngineError::Failed(format!("{name}: stage items object {} is missing or corrupt; gc stops rather than guess", &items.hex()[..12])))?;
                for r in detail.items {
                    keys.insert(r.key);
                    objects.extend(r.outputs.values().copied());
                }
            } else {
                objects.extend(st.outputs.values().copied());
                keys.extend(st.key);
            }
        }
    }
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
