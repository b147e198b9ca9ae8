//! The members of a declared sweep as the commands that read experiments see them (`exp
//! show`, `exp plot`): each member's metrics from its own experiment record (`exp run
//! SWEEP`), else from the baseline's lock, whose sweep group holds the members that a stage
//! of the pipeline reads (`experiments.SWEEP.STAGE.OUTPUT`), computed by `pipeline run`.
//! Both commands read them here, so they see the same members.

use crate::plan::sweep::Sweep;
use crate::record::metrics::StageMetrics;
use crate::store::Store;
use crate::store::workspace::Workspace;
use std::collections::BTreeMap;

/// The state of a member that only the baseline's run computed (it has no experiment
/// record of its own).
pub const IN_BASELINE: &str = "in baseline";

/// Member experiment name (`SWEEP/MEMBER`) → its stages' metrics, for every sweep member
/// whose stages the baseline's lock holds (in its sweep groups) with readable metrics.
pub fn in_baseline(
    ws: &Workspace,
    store: &Store,
    sweeps: &[Sweep],
) -> BTreeMap<String, StageMetrics> {
    let mut out: BTreeMap<String, StageMetrics> = BTreeMap::new();
    let Some(lock) = crate::store::locks::read_lock(ws, &mut |_| {}) else {
        return out;
    };
    let (expanded, _) = lock.expand(store);
    let members: Vec<String> = sweeps
        .iter()
        .flat_map(|s| s.members.iter().map(|m| s.experiment_name(m)))
        .collect();
    for (name, block) in expanded.plain_stages() {
        let Some((member, stage)) = name.rsplit_once('/') else {
            continue;
        };
        if !members.iter().any(|m| m == member) {
            continue;
        }
        // A published copy is read only if it hashes to the member's digest.
        if let Some(m) = crate::record::metrics::stage_metrics(stage, block, store, &ws.results_dir)
        {
            out.entry(member.to_string())
                .or_default()
                .insert(stage.to_string(), m);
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
