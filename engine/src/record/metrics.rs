//! Metrics as first-class results: every instance's metrics are an artifact (the engine's
//! `metrics` output, see [`crate::kind::METRICS_OUTPUT`]); this module gathers them per stage
//! and addresses them as `STAGE.METRIC`.
//!
//! A plain stage's metrics are its instance's. A matrix stage's are summarised over its
//! instances, in matrix order: `METRIC.mean`, `METRIC.min`, `METRIC.max` (and `METRIC.n`, the
//! number of instances that recorded it).

use crate::base::canonical::Digest;
use crate::kind::{EMPTY_METRICS, METRICS_OUTPUT};
use crate::store::Store;
use crate::store::lock::{ItemsRecord, Lock, LockStage};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// One instance's metrics.
pub type Metrics = BTreeMap<String, f64>;

/// Stage name → its metrics (summarised for a matrix stage).
pub type StageMetrics = BTreeMap<String, Metrics>;

/// Summarises the metrics of a stage's instances: a plain stage's as they are, a matrix
/// stage's as mean, min, max and n per metric (accumulated in instance order, so the mean is
/// the same bit for bit on every run).
pub fn summarise(instances: &[&Metrics], matrix: bool) -> Metrics {
    if !matrix {
        return instances.first().map(|m| (*m).clone()).unwrap_or_default();
    }
    let mut acc: BTreeMap<&str, (f64, f64, f64, usize)> = BTreeMap::new();
    for m in instances {
        for (k, &v) in m.iter() {
            let e = acc
                .entry(k.as_str())
                .or_insert((0.0, f64::INFINITY, f64::NEG_INFINITY, 0));
            e.0 += v;
            e.1 = e.1.min(v);
            e.2 = e.2.max(v);
            e.3 += 1;
        }
    }
    let mut out = Metrics::new();
    for (k, (sum, min, max, n)) in acc {
        out.insert(format!("{k}.mean"), sum / n as f64);
        out.insert(format!("{k}.min"), min);
        out.insert(format!("{k}.max"), max);
        out.insert(format!("{k}.n"), n as f64);
    }
    out
}

/// Flattens stage metrics into `STAGE.METRIC` → value.
pub fn flatten(m: &StageMetrics) -> BTreeMap<String, f64> {
    m.iter()
        .flat_map(|(s, ms)| ms.iter().map(move |(k, v)| (format!("{s}.{k}"), *v)))
        .collect()
}

/// Reads one metrics artifact: from the store, else from a published copy whose content
/// hashes to the digest (a fresh clone has `results/` but no store).
fn read_metrics(store: &Store, d: &Digest, published: Option<&Path>) -> Option<Metrics> {
    if *d == Digest::of(EMPTY_METRICS) {
        return Some(Metrics::new());
    }
    let bytes = store.get(d).ok().or_else(|| {
        let b = std::fs::read(published?).ok()?;
        (Digest::of(&b) == *d).then_some(b)
    })?;
    serde_json::from_slice(&bytes).ok()
}

/// What [`from_lock`] could not read.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Unavailable {
    /// Stages whose metrics objects are neither in the store nor published.
    pub stages: Vec<String>,
}

/// The metrics a lock records, per stage (plain stages and matrix stages; sweep groups are
/// left out). `results_dir` is where published copies may be found.
pub fn from_lock(lock: &Lock, store: &Store, results_dir: &Path) -> (StageMetrics, Unavailable) {
    let mut out = StageMetrics::new();
    let mut missing = Unavailable::default();
    for (name, st) in lock.plain_stages() {
        match stage_metrics(name, st, store, results_dir) {
            Some(m) => {
                out.insert(name.clone(), m);
            }
            None => missing.stages.push(name.clone()),
        }
    }
    (out, missing)
}

/// One lock block's metrics, if readable; None when the stage records no metrics output
/// (a lock written before metrics were artifacts) or its objects are unavailable.
pub fn stage_metrics(
    name: &str,
    st: &LockStage,
    store: &Store,
    results_dir: &Path,
) -> Option<Metrics> {
    if !st.is_matrix() {
        let d = st.outputs.get(METRICS_OUTPUT.name)?;
        let published = results_dir.join(name).join(METRICS_OUTPUT.file);
        return read_metrics(store, d, Some(&published));
    }
    let items: ItemsRecord = serde_json::from_slice(&store.get(&st.items?).ok()?).ok()?;
    let per: Vec<Metrics> = items
        .items
        .iter()
        .map(|r| read_metrics(store, r.outputs.get(METRICS_OUTPUT.name)?, None))
        .collect::<Option<_>>()?;
    let refs: Vec<&Metrics> = per.iter().collect();
    Some(summarise(&refs, true))
}

/// Per-instance metrics of a matrix stage's lock block (label → metrics), if its items are
/// in the store.
pub fn instance_metrics(st: &LockStage, store: &Store) -> Option<Vec<(String, Metrics)>> {
    let items: ItemsRecord = serde_json::from_slice(&store.get(&st.items?).ok()?).ok()?;
    items
        .items
        .iter()
        .map(|r| {
            let m = read_metrics(store, r.outputs.get(METRICS_OUTPUT.name)?, None)?;
            Some((r.label.clone(), m))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_summary_by_hand() {
        let a: Metrics = [("x".to_string(), 1.0), ("y".to_string(), 5.0)].into();
        let b: Metrics = [("x".to_string(), 3.0)].into();
        let s = summarise(&[&a, &b], true);
        assert_eq!(s["x.mean"], 2.0);
        assert_eq!(s["x.min"], 1.0);
        assert_eq!(s["x.max"], 3.0);
        assert_eq!(s["x.n"], 2.0);
        assert_eq!(s["y.mean"], 5.0);
        assert_eq!(s["y.n"], 1.0);
        assert_eq!(summarise(&[&a], false), a);
        let flat = flatten(&[("t".to_string(), a.clone())].into());
        assert_eq!(flat["t.x"], 1.0);
    }
}
