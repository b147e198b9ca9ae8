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
//! target. Whatever writes under a results directory marks it first
//! (`record::publish::Publishing`, `artifacts/publishing`), so a run looks for such files
//! only when a mark (or a promote's marker) was left: then it removes those under its own
//! results, the baseline's and every directory the mark names, and the mark. `verify`
//! always looks, and reports them.

use crate::base::atomic::{stray_temp_files, write_beside};
use crate::kind::registry::Registry;
use crate::plan::{PlanOptions, plan_from_text};
use crate::record::publish::{Publishing, marked_results, publish_stage, publishing_mark};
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

/// Whether a command that wrote under results may have been killed before its last rename:
/// a publishing mark or a promote's marker is there (two `stat`s; see the module doc).
pub fn may_have_strays(ws: &Workspace) -> bool {
    publishing_mark(&ws.store_dir).exists() || marker_path(ws).exists()
}

/// The stray temp files a settle removes: none unless [`may_have_strays`]; then those
/// under the results of `ws` ([`stray_results`]) and under every results directory the
/// publishing mark names, in path order.
pub(crate) fn strays_to_remove(ws: &Workspace) -> Vec<PathBuf> {
    if !may_have_strays(ws) {
        return Vec::new();
    }
    let mut out = stray_results(ws);
    let mark = std::fs::read(publishing_mark(&ws.store_dir)).unwrap_or_default();
    let own = [ws.for_baseline().results_dir, ws.results_dir.clone()];
    for dir in marked_results(&ws.dir, &mark) {
        if !own.contains(&dir) {
            out.extend(stray_temp_files(&dir));
        }
    }
    out.sort();
    out.dedup();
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
    if !may_have_strays(ws) {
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
    let stray = strays_to_remove(ws);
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
    // The strays are gone: so is the mark of the publish that left them.
    let mark = publishing_mark(&ws.store_dir);
    match std::fs::remove_file(&mark) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(EngineError::Failed(format!(
                "removing {}: {e}",
                mark.display()
            )));
        }
        _ => {}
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
            let mut marked = Publishing::new(ws);
            for st in plan
                .stages
                .iter()
                .filter(|s| !s.is_matrix() && s.group.is_none())
            {
                if let Some(b) = lock.stage(&st.name) {
                    publish_stage(
                        ws,
                        &st.name,
                        st.kind.outputs(),
                        &b.outputs,
                        &store,
                        &mut marked,
                    )?;
                }
            }
            marked.done()?;
        }
        None => {
            let _ = std::fs::remove_file(&ws.lock_file);
        }
    }
    clear_marker(ws)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A workspace of `pipeline.yaml` in `dir`, with a temp file under `results/s/` as a
    /// publish killed before its rename leaves it, and one under an experiment's results.
    fn with_strays(dir: &std::path::Path) -> (Workspace, PathBuf, PathBuf) {
        let ws = Workspace::for_pipeline_file(&dir.join("pipeline.yaml"));
        std::fs::create_dir_all(&ws.store_dir).unwrap();
        let stray = ws.results_dir.join("s").join(".pipeline-tmp-killed");
        std::fs::create_dir_all(stray.parent().unwrap()).unwrap();
        std::fs::write(&stray, "part").unwrap();
        let exp = ws.for_experiment("e").unwrap();
        let exp_stray = exp.results_dir.join("t").join(".pipeline-tmp-killed");
        std::fs::create_dir_all(exp_stray.parent().unwrap()).unwrap();
        std::fs::write(&exp_stray, "part").unwrap();
        (ws, stray, exp_stray)
    }

    fn settle_now(ws: &Workspace) -> Vec<String> {
        let mut said = Vec::new();
        settle(ws, &Registry::new(), PlanOptions::default(), &mut |m| {
            said.push(m.to_string())
        })
        .unwrap();
        said
    }

    #[test]
    fn without_a_mark_a_run_does_not_look_for_strays() {
        let dir = tempfile::tempdir().unwrap();
        let (ws, stray, _) = with_strays(dir.path());
        assert!(!may_have_strays(&ws));
        assert!(strays_to_remove(&ws).is_empty());
        assert!(settle_now(&ws).is_empty());
        assert!(stray.exists(), "not looked for");
        // `verify`'s own look still finds it.
        assert_eq!(stray_results(&ws), [stray]);
    }

    #[test]
    fn a_publish_killed_after_its_mark_has_its_strays_removed_by_the_next_run() {
        let dir = tempfile::tempdir().unwrap();
        let (ws, stray, exp_stray) = with_strays(dir.path());
        // An experiment's publish marked, then killed (dropped without `done`).
        let exp = ws.for_experiment("e").unwrap();
        // (`Publishing` has no `Drop`: a killed publish never reaches `done`.)
        Publishing::new(&exp).before_write().unwrap();
        assert_eq!(
            std::fs::read_to_string(publishing_mark(&ws.store_dir)).unwrap(),
            "experiments/e/results\n"
        );
        assert!(may_have_strays(&ws));
        // The baseline's run removes its own and those under the directory the mark names.
        assert_eq!(strays_to_remove(&ws), [exp_stray.clone(), stray.clone()]);
        let said = settle_now(&ws);
        assert_eq!(
            said,
            ["removed 2 temp file(s) an interrupted write left under results/"]
        );
        assert!(!stray.exists() && !exp_stray.exists());
        assert!(!publishing_mark(&ws.store_dir).exists(), "settled");
        assert!(settle_now(&ws).is_empty());
    }

    #[test]
    fn a_promotes_marker_makes_a_run_look_too() {
        let dir = tempfile::tempdir().unwrap();
        let (ws, stray, _) = with_strays(dir.path());
        std::fs::write(marker_path(&ws), "{}").unwrap();
        assert!(may_have_strays(&ws));
        assert_eq!(strays_to_remove(&ws), [stray]);
    }

    #[test]
    fn a_publish_marks_only_when_it_writes_and_removes_only_its_own_mark() {
        let dir = tempfile::tempdir().unwrap();
        let ws = Workspace::for_pipeline_file(&dir.path().join("p.yaml"));
        let mark = publishing_mark(&ws.store_dir);
        // Nothing written: no mark made (the store folder is not even made).
        Publishing::new(&ws).done().unwrap();
        assert!(!mark.exists() && !ws.store_dir.exists());
        // Written: marked once, whatever the number of writes, and removed when done.
        let mut marked = Publishing::new(&ws);
        marked.before_write().unwrap();
        marked.before_write().unwrap();
        assert_eq!(std::fs::read_to_string(&mark).unwrap(), "p.results\n");
        marked.done().unwrap();
        assert!(!mark.exists());
        // A killed command's mark is added to and kept for the next run to settle.
        std::fs::write(&mark, "experiments/x/results\n").unwrap();
        let mut marked = Publishing::new(&ws);
        marked.before_write().unwrap();
        marked.done().unwrap();
        assert_eq!(
            std::fs::read_to_string(&mark).unwrap(),
            "experiments/x/results\np.results\n"
        );
    }

    #[test]
    fn a_mark_names_only_directories_inside_the_workspace() {
        let ws = std::path::Path::new("/w");
        let got = marked_results(
            ws,
            b"results\n/etc\n../x/results\nexperiments/a/results\n\nresults\na/./b\n",
        );
        assert_eq!(
            got,
            [
                PathBuf::from("/w/a/b"),
                PathBuf::from("/w/experiments/a/results"),
                PathBuf::from("/w/results"),
            ]
        );
    }
}
