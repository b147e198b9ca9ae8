//! What a run knows about an instance before it executes it: the digests of its inputs
//! (file inputs hashed through the stat cache, upstream outputs from their records), its
//! cache key, and whether the run cache (or, reading through, a remote) already has its
//! result.

use super::InstanceResult;
use crate::base::canonical::Digest;
use crate::plan::origin::Origin;
use crate::plan::{Plan, Source};
use crate::remote::entry_fits;
use crate::remote::read_through::ReadThrough;
use crate::store::key::cache_key;
use crate::store::locked::{LockedResults, Verdict};
use crate::store::runs::RunEntry;
use crate::store::{ObjectState, Store};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

/// Digests of every file input of the given stages, through the stat cache. An unreadable
/// file is an error naming the stage, the input and the path.
pub fn hash_file_inputs(
    plan: &Plan,
    store: &Store,
    stages: &[usize],
) -> Result<HashMap<PathBuf, Digest>, String> {
    crate::plan::inputs::check_confined(plan)?;
    let mut out = HashMap::new();
    for &s in stages {
        for inst in &plan.instances[plan.stages[s].instances.clone()] {
            for (input, src) in inst
                .inputs
                .iter()
                .flat_map(|i| i.sources.iter().map(move |s| (i, s)))
            {
                if let Source::File { text, path } = src
                    && !out.contains_key(path)
                {
                    let d = store.hash_file(path).map_err(|e| {
                        let what = format!("cannot read file `{text}` ({}): {e}", path.display());
                        let reader = format!("stage `{}` input `{}`", inst.label, input.name);
                        match crate::plan::origin::file_input(plan, s, &input.name) {
                            Some(Origin {
                                pos,
                                param: Some(name),
                            }) => format!(
                                "{}:{}:{}: params.{name}: {what}; {reader} reads it",
                                plan.file, pos.line, pos.col
                            ),
                            Some(Origin { pos, param: None }) => {
                                format!("{}:{}:{}: {reader}: {what}", plan.file, pos.line, pos.col)
                            }
                            None => format!("{reader}: {what}"),
                        }
                    })?;
                    out.insert(path.clone(), d);
                }
            }
        }
    }
    Ok(out)
}

/// The digest of one source: a file's content digest, a plain stage's output digest, or the
/// list digest over a matrix stage's outputs (in matrix order).
pub fn source_digest(
    plan: &Plan,
    src: &Source,
    files: &HashMap<PathBuf, Digest>,
    results: &[InstanceResult],
) -> Option<Digest> {
    match src {
        Source::File { path, .. } => files.get(path).copied(),
        Source::Stage { stage, output } => {
            let st = &plan.stages[*stage];
            let ds: Vec<Digest> = st
                .instances
                .clone()
                .map(|u| {
                    results[u]
                        .record
                        .as_ref()
                        .and_then(|r| r.outputs.get(output).copied())
                })
                .collect::<Option<_>>()?;
            Some(if st.is_matrix() {
                Digest::of_list(&ds)
            } else {
                ds[0]
            })
        }
    }
}

/// Input name → digest, once every upstream instance has a record.
pub fn input_digests(
    plan: &Plan,
    inst: usize,
    files: &HashMap<PathBuf, Digest>,
    results: &[InstanceResult],
) -> Option<BTreeMap<String, Digest>> {
    let mut out = BTreeMap::new();
    for input in &plan.instances[inst].inputs {
        let ds: Vec<Digest> = input
            .sources
            .iter()
            .map(|src| source_digest(plan, src, files, results))
            .collect::<Option<_>>()?;
        // One source: its digest; a list of sources: the digest over theirs.
        let d = if ds.len() == 1 {
            ds[0]
        } else {
            Digest::of_list(&ds)
        };
        out.insert(input.name.clone(), d);
    }
    Some(out)
}

/// Result of looking a key up in the run cache.
pub enum CacheProbe {
    Hit(RunEntry),
    Miss,
    /// An entry exists but an output object is missing or corrupt (described).
    Damaged(String),
}

/// Looks `key` up in the local run cache. An entry must fit the kind, and (with `locked`)
/// agree with what the lock records for the key: an entry the lock contradicts is
/// [`CacheProbe::Damaged`] (the run says so and computes; a remote may still offer the
/// lock's result).
pub fn probe_cache(
    plan: &Plan,
    inst: usize,
    key: &Digest,
    store: &Store,
    full_check: bool,
    locked: Option<&LockedResults>,
) -> CacheProbe {
    let kind = plan.stages[plan.instances[inst].stage].kind;
    let Some(entry) = store.run_entry(key) else {
        return CacheProbe::Miss;
    };
    if !entry_fits(kind, &entry) {
        return CacheProbe::Miss;
    }
    if let Err(why) = entry.check_names() {
        return CacheProbe::Damaged(refused_entry(key, &why));
    }
    if let Some(Verdict::Disagrees(why)) = locked.map(|l| l.verdict(key, &entry)) {
        return CacheProbe::Damaged(refused_entry(key, &why));
    }
    for (name, d) in &entry.outputs {
        match store.check(d, full_check) {
            ObjectState::Ok => {}
            ObjectState::Missing => {
                return CacheProbe::Damaged(format!(
                    "output `{name}` ({}) is missing from the store",
                    &d.hex()[..12]
                ));
            }
            ObjectState::Corrupt => {
                return CacheProbe::Damaged(format!(
                    "output `{name}` ({}) was corrupt in the store (moved to artifacts/corrupt/)",
                    &d.hex()[..12]
                ));
            }
        }
    }
    if locked.is_some_and(|l| l.verdict(key, &entry) == Verdict::Agrees)
        && let Err(why) = entry.check_metrics(store)
    {
        return CacheProbe::Damaged(refused_entry(key, &why));
    }
    CacheProbe::Hit(entry)
}

/// The text of a refused local entry: which key, and why.
fn refused_entry(key: &Digest, why: &str) -> String {
    format!(
        "run-cache entry {} refused ({why}); the lock wins",
        &key.hex()[..12]
    )
}

/// Input digests, cache key and cache probe (None when forced) of every instance of stage
/// `s`, in instance order; None for an instance whose inputs are not all known. Large matrix
/// stages are probed on several threads (the probe is mostly `stat` and small reads).
pub(super) type Probe = Option<(BTreeMap<String, Digest>, Digest, Option<CacheProbe>)>;

#[allow(clippy::too_many_arguments)]
pub(super) fn probe_stage(
    plan: &Plan,
    s: usize,
    store: &Store,
    files: &HashMap<PathBuf, Digest>,
    results: &[InstanceResult],
    forced: bool,
    threads: usize,
    read_through: Option<&ReadThrough>,
    locked: Option<&LockedResults>,
) -> Vec<Probe> {
    let mut probes = probe_stage_locally(plan, s, store, files, results, forced, threads, locked);
    // Local misses (and damaged entries) are looked up on the remote, all of the stage's at
    // once, in parallel; what comes back verified is a hit like a local one.
    if let Some(rt) = read_through {
        let misses: Vec<(usize, Digest)> = plan.stages[s]
            .instances
            .clone()
            .zip(&probes)
            .filter_map(|(i, p)| match p {
                Some((_, key, Some(CacheProbe::Miss | CacheProbe::Damaged(_)))) => Some((i, *key)),
                _ => None,
            })
            .collect();
        let first = plan.stages[s].instances.start;
        for ((i, _), found) in misses.iter().zip(rt.lookup(plan, store, &misses, locked)) {
            if let (Some(entry), Some((_, _, probe))) = (found, &mut probes[i - first]) {
                *probe = Some(CacheProbe::Hit(entry));
            }
        }
    }
    probes
}

#[allow(clippy::too_many_arguments)]
fn probe_stage_locally(
    plan: &Plan,
    s: usize,
    store: &Store,
    files: &HashMap<PathBuf, Digest>,
    results: &[InstanceResult],
    forced: bool,
    threads: usize,
    locked: Option<&LockedResults>,
) -> Vec<Probe> {
    let st = &plan.stages[s];
    let one = |i: usize| -> Probe {
        let inputs = input_digests(plan, i, files, results)?;
        let inst = &plan.instances[i];
        let key = cache_key(
            st.kind.name(),
            st.kind.version(),
            st.kind.code(),
            &inst.params,
            inst.seed,
            &inputs,
        );
        let probe = (!forced).then(|| probe_cache(plan, i, &key, store, false, locked));
        Some((inputs, key, probe))
    };
    let ids: Vec<usize> = st.instances.clone().collect();
    let threads = if ids.len() < 64 { 1 } else { threads };
    // A panicking probe thread (it cannot, short of a bug) yields unknown inputs.
    crate::base::par::ordered_map(&ids, threads, |&i| one(i))
        .into_iter()
        .map(Option::flatten)
        .collect()
}
