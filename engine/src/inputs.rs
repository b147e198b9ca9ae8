//! The files a run reads: the file inputs of a plan, the digests the lock recorded for them,
//! and re-pointing them at other copies. Run archives use this to carry a pipeline's input
//! files along and to re-execute the archived pipeline against restored copies elsewhere.

use crate::canonical::Digest;
use crate::lockfile::Lock;
use crate::plan::{Plan, Source};
use crate::status::old_records;
use crate::store::Store;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// One file a plan reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileInput {
    /// The path as the pipeline names it, after `${...}` substitution (relative to the
    /// pipeline file's directory, or absolute).
    pub text: String,
    /// Where the plan reads it.
    pub path: PathBuf,
}

/// Every file input of the given stages (indices into `plan.stages`), once per path text, in
/// the order the plan first reads them (stage order, instance order, input order).
pub fn file_inputs(plan: &Plan, stages: &[usize]) -> Vec<FileInput> {
    let mut seen = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for &s in stages {
        for inst in &plan.instances[plan.stages[s].instances.clone()] {
            for src in inst.inputs.iter().flat_map(|i| &i.sources) {
                if let Source::File { text, path } = src
                    && seen.insert(text.clone())
                {
                    out.push(FileInput {
                        text: text.clone(),
                        path: path.clone(),
                    });
                }
            }
        }
    }
    out
}

/// The content digest the lock records for each file input of the given stages, where it
/// records one: an input wired to exactly one file. Plain stages are read from their lock
/// block, matrix stages from their items object in `store` (skipped when it is missing).
/// Keyed by the path text; when instances disagree, the first one in plan order wins (the
/// caller compares with the file, so any disagreement is reported anyway).
pub fn locked_file_digests(
    plan: &Plan,
    lock: &Lock,
    store: &Store,
    stages: &[usize],
) -> BTreeMap<String, Digest> {
    let mut out = BTreeMap::new();
    for &s in stages {
        let st = &plan.stages[s];
        let (_, records) = old_records(Some(lock), &st.name, store);
        for inst in &plan.instances[st.instances.clone()] {
            let Some(rec) = records.get(&inst.label) else {
                continue;
            };
            for input in &inst.inputs {
                if let [Source::File { text, .. }] = input.sources.as_slice()
                    && let Some(d) = rec.inputs.get(&input.name)
                {
                    out.entry(text.clone()).or_insert(*d);
                }
            }
        }
    }
    out
}

/// Points every file input whose path text is a key of `paths` at the mapped path instead;
/// returns how many sources were changed. Cache keys depend on file contents, not paths, so
/// a plan re-pointed at identical copies computes the same keys and outputs.
pub fn remap_file_inputs(plan: &mut Plan, paths: &BTreeMap<String, PathBuf>) -> usize {
    let mut changed = 0;
    for inst in &mut plan.instances {
        for src in inst.inputs.iter_mut().flat_map(|i| i.sources.iter_mut()) {
            if let Source::File { text, path } = src
                && let Some(p) = paths.get(text.as_str())
            {
                *path = p.clone();
                changed += 1;
            }
        }
    }
    changed
}
