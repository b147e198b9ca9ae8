//! Publishing: the outputs of the pipeline's own plain stages, copied to
//! `results/<stage>/<file>` (atomically, and only where the content differs), and what
//! publishing leaves there (which the no-op record pins down).
//!
//! A publish killed before a rename leaves a temp file (`.pipeline-tmp-*`) under the
//! results. So that the next command need not list every folder of every results directory
//! to find out (an `opendir`, `getdents` and `close` of about 7 µs each on this machine's
//! ext4: 55 µs at 6 stages, about 300 µs at 40, on every run), whatever writes under a
//! results directory first marks it ([`Publishing`]: one line naming the directory in
//! `artifacts/publishing`, made before the first write) and removes the mark after its last
//! rename; `ops::pending::settle` looks for temp files only where a mark was left.

use crate::base::atomic::write_beside;
use crate::base::canonical::Digest;
use crate::exec::InstanceResult;
use crate::exec::runner::Execution;
use crate::kind::{EMPTY_METRICS, METRICS_OUTPUT, OutputSpec, published};
use crate::plan::{Plan, PlanStage};
use crate::store::error::EngineError;
use crate::store::workspace::Workspace;
use crate::store::{ObjectState, Store};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// The name of the publishing mark in the store folder (see the module doc).
pub const PUBLISHING: &str = "publishing";

/// Where the publishing mark of the store at `store_dir` is.
pub fn publishing_mark(store_dir: &Path) -> PathBuf {
    store_dir.join(PUBLISHING)
}

/// The results directories a publishing mark names (relative to the workspace directory
/// `ws_dir`, one a line): those a killed command may have left temp files in. Lines that are
/// not plain relative paths are skipped (nothing outside the workspace is ever looked at).
pub fn marked_results(ws_dir: &Path, mark: &[u8]) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = mark
        .split(|&b| b == b'\n')
        .filter_map(|l| std::str::from_utf8(l).ok())
        .map(Path::new)
        .filter(|p| {
            p.components().next().is_some()
                && p.components().all(|c| matches!(c, Component::Normal(_)))
        })
        .map(|p| ws_dir.join(p))
        .collect();
    out.sort();
    out.dedup();
    out
}

/// A publish into the results directory of a workspace view, marked before its first write
/// (see the module doc). The caller holds the workspace lock. [`Publishing::done`] after the
/// last write removes the mark it made; dropped without it (an error), the mark stays, and
/// the next command looks.
pub struct Publishing<'w> {
    ws: &'w Workspace,
    marked: bool,
    made: bool,
}

impl<'w> Publishing<'w> {
    /// A publish into the results of `ws`, not marked yet (a publish that writes nothing
    /// marks nothing).
    pub fn new(ws: &'w Workspace) -> Publishing<'w> {
        Publishing {
            ws,
            marked: false,
            made: false,
        }
    }

    /// Marks the results directory, once, before the first write. A mark already there (a
    /// killed command's, not yet settled) is added to and left for the next command.
    pub fn before_write(&mut self) -> Result<(), EngineError> {
        if self.marked {
            return Ok(());
        }
        let path = publishing_mark(&self.ws.store_dir);
        let err = |e: std::io::Error| EngineError::Failed(format!("{}: {e}", path.display()));
        let rel = self
            .ws
            .results_dir
            .strip_prefix(&self.ws.dir)
            .unwrap_or(&self.ws.results_dir);
        let mut line = rel.as_os_str().as_encoded_bytes().to_vec();
        line.push(b'\n');
        let open = || {
            std::fs::File::options()
                .write(true)
                .create_new(true)
                .open(&path)
        };
        let made = match open() {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                std::fs::create_dir_all(&self.ws.store_dir).map_err(err)?;
                open()
            }
            r => r,
        };
        match made {
            Ok(mut f) => {
                f.write_all(&line).map_err(err)?;
                self.made = true;
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let mut f = std::fs::File::options()
                    .append(true)
                    .open(&path)
                    .map_err(err)?;
                f.write_all(&line).map_err(err)?;
            }
            Err(e) => return Err(err(e)),
        }
        self.marked = true;
        Ok(())
    }

    /// After the last write: removes the mark this publish made.
    pub fn done(self) -> Result<(), EngineError> {
        if self.made {
            let path = publishing_mark(&self.ws.store_dir);
            std::fs::remove_file(&path)
                .map_err(|e| EngineError::Failed(format!("removing {}: {e}", path.display())))?;
        }
        Ok(())
    }
}

/// The outputs [`publish`] would read from the store (those whose results/ copy is missing
/// or differs) that fail a full re-hash, as `stage.output`; the check quarantines them, so
/// that executing again recomputes them.
pub fn corrupt_to_publish(
    ws: &Workspace,
    plan: &Plan,
    exec: &Execution,
    store: &Store,
) -> Vec<String> {
    let mut out = Vec::new();
    for st in plan
        .stages
        .iter()
        .filter(|s| !s.is_matrix() && s.group.is_none())
    {
        let Some(rec) = &exec.results[st.instances.start].record else {
            continue;
        };
        for (o, d) in published(st.kind.outputs(), &rec.outputs) {
            let Some(path) = ws.result_path(&st.name, o.file) else {
                continue;
            };
            if store.hash_file(&path).ok().as_ref() != Some(&d)
                && store.check(&d, true) == ObjectState::Corrupt
            {
                out.push(format!("{}.{} ({})", st.name, o.name, &d.hex()[..12]));
            }
        }
    }
    out
}

/// Copies the published outputs of the pipeline's own plain stages this run completed to
/// `results/<stage>/<file>`, rewriting only files whose content differs.
pub fn publish(
    ws: &Workspace,
    plan: &Plan,
    exec: &Execution,
    store: &Store,
) -> Result<Vec<String>, EngineError> {
    let mut written = Vec::new();
    let mut marked = Publishing::new(ws);
    for (st, outputs) in publishing(plan, &exec.results) {
        written.extend(publish_stage(
            ws,
            &st.name,
            st.kind.outputs(),
            outputs,
            store,
            &mut marked,
        )?);
    }
    marked.done()?;
    Ok(written)
}

/// The stages whose outputs a run publishes (the plain stages of the pipeline itself that
/// have a result), with those outputs.
pub(crate) fn publishing<'p>(
    plan: &'p Plan,
    results: &'p [InstanceResult],
) -> impl Iterator<Item = (&'p PlanStage<'p>, &'p BTreeMap<String, Digest>)> {
    plan.stages
        .iter()
        .filter(|s| !s.is_matrix() && s.group.is_none())
        .filter_map(|st| {
            let rec = results[st.instances.start].record.as_ref()?;
            Some((st, &rec.outputs))
        })
}

/// Publishes one plain stage's outputs under `results/<stage>/`; returns the paths written
/// (relative to the workspace view: `results/...`). `marked` is marked before the first
/// change (`marked.ws` is `ws`).
pub fn publish_stage(
    ws: &Workspace,
    stage: &str,
    specs: &[OutputSpec],
    outputs: &BTreeMap<String, Digest>,
    store: &Store,
    marked: &mut Publishing,
) -> Result<Vec<String>, EngineError> {
    let mut written = Vec::new();
    for want in wanted_results(ws, stage, specs, outputs)? {
        match want.digest {
            // A stage whose metrics became empty leaves no stale metrics.json behind.
            None => {
                if want.path.exists() {
                    marked.before_write()?;
                    std::fs::remove_file(&want.path).map_err(|e| {
                        EngineError::Failed(format!("removing stale {}: {e}", want.path.display()))
                    })?;
                }
            }
            Some(d) => {
                if store.hash_file(&want.path).ok().as_ref() == Some(&d) {
                    continue;
                }
                let bytes = store.get(&d)?;
                marked.before_write()?;
                if crate::base::tree::is_tree(&bytes) {
                    // A directory output (`NAME/`) is published as the directory.
                    store
                        .unpack_tree(&bytes, &want.path)
                        .map_err(|m| EngineError::Failed(format!("publishing {m}")))?;
                } else {
                    write_beside(&want.path, &bytes)?;
                }
                written.push(format!("results/{stage}/{}", want.file));
            }
        }
    }
    Ok(written)
}

/// One file of `results/` as a run leaves it: holding `digest`, or absent (`None`).
#[derive(Debug, Clone)]
pub(crate) struct WantedResult {
    pub path: PathBuf,
    pub file: &'static str,
    pub digest: Option<Digest>,
}

/// What publishing one plain stage's outputs leaves under `results/<stage>/`.
pub(crate) fn wanted_results(
    ws: &Workspace,
    stage: &str,
    specs: &[OutputSpec],
    outputs: &BTreeMap<String, Digest>,
) -> Result<Vec<WantedResult>, EngineError> {
    let mut out = Vec::new();
    if outputs.get(METRICS_OUTPUT.name) == Some(&Digest::of(EMPTY_METRICS))
        && let Some(path) = ws.result_path(stage, METRICS_OUTPUT.file)
    {
        out.push(WantedResult {
            path,
            file: METRICS_OUTPUT.file,
            digest: None,
        });
    }
    for (o, d) in published(specs, outputs) {
        let Some(path) = ws.result_path(stage, o.file) else {
            return Err(EngineError::Failed(format!(
                "refusing to publish `{stage}`/`{}`: not a plain name",
                o.file
            )));
        };
        out.push(WantedResult {
            path,
            file: o.file,
            digest: Some(d),
        });
    }
    Ok(out)
}
