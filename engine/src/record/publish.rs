//! Publishing: the outputs of the pipeline's own plain stages, copied to
//! `results/<stage>/<file>` (atomically, and only where the content differs), and what
//! publishing leaves there (which the no-op record pins down).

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
use std::path::PathBuf;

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
    for (st, outputs) in publishing(plan, &exec.results) {
        written.extend(publish_stage(
            ws,
            &st.name,
            st.kind.outputs(),
            outputs,
            store,
        )?);
    }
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
/// (relative to the workspace view: `results/...`).
pub fn publish_stage(
    ws: &Workspace,
    stage: &str,
    specs: &[OutputSpec],
    outputs: &BTreeMap<String, Digest>,
    store: &Store,
) -> Result<Vec<String>, EngineError> {
    let mut written = Vec::new();
    for want in wanted_results(ws, stage, specs, outputs)? {
        match want.digest {
            // A stage whose metrics became empty leaves no stale metrics.json behind.
            None => {
                if want.path.exists() {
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
