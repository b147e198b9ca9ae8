//! The members of a declared sweep as the commands that read experiments see them (`exp
//! show`, `exp plot`, `exp diff`): each member's metrics from its own experiment record
//! (`exp run SWEEP`), else from the baseline's lock, which holds the members that a stage of
//! the pipeline reads (`experiments.SWEEP.STAGE.OUTPUT`), computed by `pipeline run`. A
//! member's stages are where the baseline's plan put them: its own blocks in the sweep's
//! group (`SWEEP/MEMBER/STAGE`), and the blocks of the baseline (or of another member) that
//! compute the same thing, which it shares. All three commands read them here, so they see
//! the same members with the same metrics.

use crate::plan::Plan;
use crate::plan::sweep::{Member, Sweep};
use crate::record::metrics::StageMetrics;
use crate::store::Store;
use crate::store::lock::LockStage;
use crate::store::workspace::Workspace;
use std::collections::{BTreeMap, HashMap};

/// The state of a member that only the baseline's run computed (it has no experiment
/// record of its own).
pub const IN_BASELINE: &str = "in baseline";

/// A sweep member's stages as the baseline's plan runs them: each stage's name in the
/// pipeline file and the name of the lock block that computes it.
#[derive(Debug, Clone)]
pub struct MemberBlocks {
    /// Its experiment name, `SWEEP/MEMBER`.
    pub name: String,
    /// (name in the file, name in the lock), in plan order; empty when the plan does not
    /// run the member (no stage of the pipeline reads its sweep).
    pub blocks: Vec<(String, String)>,
}

/// Where `member`'s stages are in the lock of the run of `plan` (which planned `sweep`).
pub fn blocks_of(plan: &Plan, sweep: &Sweep, member: &Member) -> MemberBlocks {
    let mut own: Vec<(&String, usize)> = member.stages.iter().map(|(n, &i)| (n, i)).collect();
    own.sort_by_key(|&(_, i)| i);
    MemberBlocks {
        name: sweep.experiment_name(member),
        blocks: own
            .into_iter()
            .map(|(local, i)| (local.clone(), plan.stages[i].name.clone()))
            .collect(),
    }
}

/// Every member of every sweep of `plan` that `wanted` accepts, with its blocks.
pub fn planned(plan: &Plan, wanted: impl Fn(&Sweep) -> bool) -> Vec<MemberBlocks> {
    plan.sweeps
        .iter()
        .filter(|s| wanted(s))
        .flat_map(|s| s.members.iter().map(move |m| blocks_of(plan, s, m)))
        .collect()
}

/// A member's blocks found in a lock (`block` looks one up by name): (name in the file,
/// name in the lock, the block); None when one is missing (the member is not computed).
pub fn find_blocks<'l>(
    member: &MemberBlocks,
    block: impl Fn(&str) -> Option<&'l LockStage>,
) -> Option<Vec<(&str, &str, &'l LockStage)>> {
    member
        .blocks
        .iter()
        .map(|(local, in_lock)| Some((local.as_str(), in_lock.as_str(), block(in_lock)?)))
        .collect()
}

/// The metrics of a member's blocks, under their names in the file (a block whose metrics
/// are not readable is left out).
pub fn metrics_of(
    ws: &Workspace,
    store: &Store,
    found: &[(&str, &str, &LockStage)],
) -> StageMetrics {
    let mut metrics = StageMetrics::new();
    for &(local, in_lock, block) in found {
        // A published copy is read only if it hashes to the block's digest.
        if let Some(m) =
            crate::record::metrics::stage_metrics(in_lock, block, store, &ws.results_dir)
        {
            metrics.insert(local.to_string(), m);
        }
    }
    metrics
}

/// Member experiment name (`SWEEP/MEMBER`) → its stages' metrics, for every one of
/// `members` whose blocks the baseline's lock holds, all of them, with readable metrics.
pub fn in_baseline(
    ws: &Workspace,
    store: &Store,
    members: &[MemberBlocks],
) -> BTreeMap<String, StageMetrics> {
    let mut out: BTreeMap<String, StageMetrics> = BTreeMap::new();
    if members.iter().all(|m| m.blocks.is_empty()) {
        return out;
    }
    let Some(lock) = crate::store::locks::read_lock(ws, &mut |_| {}) else {
        return out;
    };
    let (expanded, _) = lock.expand(store);
    // Looked up by name once per block: the paper's lock has thousands.
    let mut by_name: HashMap<&str, &LockStage> = HashMap::new();
    for (n, b) in &expanded.stages {
        // The first of a name, as `Lock::stage` finds it.
        by_name.entry(n.as_str()).or_insert(b);
    }
    for m in members.iter().filter(|m| !m.blocks.is_empty()) {
        let Some(found) = find_blocks(m, |n| by_name.get(n).copied()) else {
            continue;
        };
        let metrics = metrics_of(ws, store, &found);
        if !metrics.is_empty() {
            out.insert(m.name.clone(), metrics);
        }
    }
    out
}

/// Every `STAGE.METRIC` that some of `metrics` records, sorted, once each (for the message
/// when a metric asked for is none of them).
pub fn known_metrics<'a>(metrics: impl IntoIterator<Item = &'a StageMetrics>) -> Vec<String> {
    let mut all: Vec<String> = metrics
        .into_iter()
        .flat_map(|m| crate::record::metrics::flatten(m).into_keys())
        .collect();
    all.sort();
    all.dedup();
    all
}

/// The message for a metric that no experiment shown records: the metrics they do record
/// (the first 40, with how many there are) and the closest name.
pub fn unknown_metric(metric: &str, what: &str, known: &[String]) -> String {
    let hint = crate::base::names::did_you_mean(metric, known.iter().map(String::as_str));
    let shown: Vec<&str> = known.iter().take(40).map(String::as_str).collect();
    let more = if known.len() > shown.len() {
        format!(", ... ({} in all)", known.len())
    } else {
        String::new()
    };
    format!(
        "--metric {metric}: {what} records it{hint}; the metrics recorded: {}{more}",
        shown.join(", ")
    )
}
