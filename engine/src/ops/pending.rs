//! What an interrupted command leaves, and how the next command settles it.
//!
//! `exp promote` rewrites `results/`, the lock and the pipeline file: several files, each
//! atomically, but not all at once. It writes a marker (`artifacts/promoting.json`: the
//! experiment, and the pipeline file and lock as they were) before the first write and
//! removes it after the last, so a promote killed in between is visible. The next command
//! that takes the workspace lock (`run`, `exp promote`, `exp rm`) first *settles* it: the
//! promote is finished (it is idempotent: the edits, the plan check and the writes are the
//! same again), or, when it cannot be (the experiment is gone), rolled back to the marker's
//! pipeline file and lock, with `results/` republished from that lock.
//!
//! A write killed before its rename leaves a temp file (`.pipeline-tmp-*`) beside its
//! target; under `results/` a run removes them when it starts, and `verify` reports them.

use crate::base::atomic::{stray_temp_files, write_beside};
use crate::kind::registry::Registry;
use crate::plan::{PlanOptions, plan_from_text};
use crate::record::publish::publish_stage;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::Lock;
use crate::store::workspace::Workspace;
use crate::store::wslock::lock_workspace;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The marker of a promote under way.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct PromoteMarker {
    /// The experiment being promoted.
    pub experiment: String,
    /// The pipeline file's text before the promote.
    pub pipeline_text: String,
    /// The lock's text before the promote (None: there was no lock).
    pub lock_text: Option<String>,
}

/// Where the marker of a promote of `ws`'s pipeline file lives.
pub(crate) fn marker_path(ws: &Workspace) -> PathBuf {
    let base = ws.for_baseline();
    base.store_dir
        .join(format!("promoting-{}.json", base.stem()))
}

/// Writes the marker (before the promote's first write).
pub(crate) fn write_marker(ws: &Workspace, m: &PromoteMarker) -> Result<(), EngineError> {
    let text = serde_json::to_string(m).map_err(|e| EngineError::Failed(e.to_string()))?;
    write_beside(&marker_path(ws), text.as_bytes())?;
    Ok(())
}

/// Removes the marker (after the promote's last write).
pub(crate) fn clear_marker(ws: &Workspace) -> Result<(), EngineError> {
    match std::fs::remove_file(marker_path(ws)) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(EngineError::Failed(format!(
            "removing {}: {e}",
            marker_path(ws).display()
        ))),
    }
}

/// The experiment of an interrupted promote, if one is pending (for `verify`).
pub fn interrupted_promote(ws: &Workspace) -> Option<String> {
    read_marker(ws).map(|m| m.experiment)
}

fn read_marker(ws: &Workspace) -> Option<PromoteMarker> {
    let text = std::fs::read_to_string(marker_path(ws)).ok()?;
    serde_json::from_str(&text).ok()
}

/// The stray temp files under the results of `ws` (its own view and the baseline's).
pub fn stray_results(ws: &Workspace) -> Vec<PathBuf> {
    let mut out = stray_temp_files(&ws.for_baseline().results_dir);
    if ws.experiment.is_some() {
        out.extend(stray_temp_files(&ws.results_dir));
    }
    out
}

/// Settles what an interrupted command left (see the module doc), taking the workspace lock
/// only if there is something to settle.
pub fn settle(
    ws: &Workspace,
    registry: &Registry,
    options: PlanOptions,
    notice: &mut dyn FnMut(&str),
) -> Result<(), EngineError> {
    if !marker_path(ws).exists() && stray_results(ws).is_empty() {
        return Ok(());
    }
    let _lock = lock_workspace(ws, notice)?;
    settle_locked(ws, registry, options, notice)
}

/// [`settle`] for a caller that holds the workspace lock.
pub(crate) fn settle_locked(
    ws: &Workspace,
    registry: &Registry,
    options: PlanOptions,
    notice: &mut dyn FnMut(&str),
) -> Result<(), EngineError> {
    let stray = stray_results(ws);
    for p in &stray {
        std::fs::remove_file(p)
            .map_err(|e| EngineError::Failed(format!("removing {}: {e}", p.display())))?;
    }
    if !stray.is_empty() {
        notice(&format!(
            "removed {} temp file(s) an interrupted write left under results/",
            stray.len()
        ));
    }
    if marker_path(ws).exists() {
        let Some(m) = read_marker(ws) else {
            return Err(EngineError::Failed(format!(
                "{} (an interrupted `exp promote`) cannot be read; check {} and {}, then remove it",
                marker_path(ws).display(),
                ws.pipeline_file_name(),
                ws.lock_file.display()
            )));
        };
        finish_or_roll_back(ws, registry, options, &m, notice)?;
    }
    Ok(())
}

fn finish_or_roll_back(
    ws: &Workspace,
    registry: &Registry,
    options: PlanOptions,
    m: &PromoteMarker,
    notice: &mut dyn FnMut(&str),
) -> Result<(), EngineError> {
    let base = ws.for_baseline();
    match crate::ops::promote::promote_unlocked(&base, registry, &m.experiment, options) {
        Ok(_) => {
            notice(&format!(
                "finished `exp promote {}`, which was interrupted",
                m.experiment
            ));
            Ok(())
        }
        Err(why) => {
            roll_back(&base, registry, options, m)?;
            notice(&format!(
                "rolled back `exp promote {}`, which was interrupted and cannot be finished ({why}): {} and its lock are as they were",
                m.experiment,
                base.pipeline_file_name()
            ));
            Ok(())
        }
    }
}

/// Restores the marker's pipeline file and lock and republishes `results/` from that lock.
fn roll_back(
    ws: &Workspace,
    registry: &Registry,
    options: PlanOptions,
    m: &PromoteMarker,
) -> Result<(), EngineError> {
    write_beside(&ws.pipeline_file, m.pipeline_text.as_bytes())?;
    match &m.lock_text {
        Some(text) => {
            write_beside(&ws.lock_file, text.as_bytes())?;
            let file = ws.pipeline_file_name();
            let lock_name = ws
                .lock_file
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default();
            let lock = Lock::parse(text, &lock_name)?;
            let plan = plan_from_text(&m.pipeline_text, &file, &ws.dir, registry, &[], options)?;
            let store = Store::open(&ws.store_dir);
            for st in plan
                .stages
                .iter()
                .filter(|s| !s.is_matrix() && s.group.is_none())
            {
                if let Some(b) = lock.stage(&st.name) {
                    publish_stage(ws, &st.name, st.kind.outputs(), &b.outputs, &store)?;
                }
            }
        }
        None => {
            let _ = std::fs::remove_file(&ws.lock_file);
        }
    }
    clear_marker(ws)
}
