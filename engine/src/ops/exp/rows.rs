//! One row per experiment (the baseline first): its state, its overrides and the chosen
//! metrics (`exp list`, `exp show`).

use super::override_map;
use crate::kind::registry::Registry;
use crate::plan::{PlanOptions, PlanScope};
use crate::record::experiment::Experiment;
use crate::record::metrics::StageMetrics;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::workspace::Workspace;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;

/// One row of `exp list` / `exp show`.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub name: String,
    /// done, partial, failed, stale (the lock no longer matches the pipeline file),
    /// missing (the baseline without a lock), or not run here (the baseline's lock is
    /// complete but this store holds none of its outputs: a fresh clone or `pipeline init`).
    pub state: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<String>,
    /// The overrides, as key → value (what differs from the baseline).
    pub params: BTreeMap<String, Value>,
    /// The chosen metrics (absent ones as null).
    pub metrics: BTreeMap<String, Option<f64>>,
}

/// The rows and the metric columns they hold.
#[derive(Debug, Clone)]
pub struct Rows {
    pub rows: Vec<Row>,
    /// The metric columns, as STAGE.METRIC: those asked for, else those the sweeps shown
    /// declare.
    pub metrics: Vec<String>,
}

/// The rows of the experiments named (sweeps expand to their members; `baseline` is the
/// baseline), all when `names` is empty, with the metrics `metric_names` (default: those the
/// sweeps declare).
pub fn rows(
    ws: &Workspace,
    reg: &Registry,
    names: &[String],
    metric_names: &[String],
    options: PlanOptions,
) -> Result<Rows, EngineError> {
    let store = Store::open(&ws.store_dir);
    let exps = select(ws, names)?;
    let mut chosen: Vec<String> = metric_names.to_vec();
    if chosen.is_empty() {
        chosen = declared_metrics(ws, reg, options, names);
    }
    let pick = |flat: &BTreeMap<String, f64>| -> BTreeMap<String, Option<f64>> {
        chosen
            .iter()
            .map(|m| (m.clone(), flat.get(m).copied()))
            .collect()
    };
    let mut out = Vec::new();
    let want_baseline = names.is_empty() || names.iter().any(|n| n == "baseline");
    if want_baseline {
        let (mut row, metrics) = baseline_row(ws, reg, options, &store)?;
        row.metrics = pick(&crate::record::metrics::flatten(&metrics));
        out.push(row);
    }
    for e in &exps {
        out.push(Row {
            name: e.meta.name.clone(),
            state: experiment_state(ws, reg, options, &store, e)?,
            sweep: e.meta.sweep.clone(),
            params: override_map(&e.meta.overrides),
            metrics: pick(&crate::record::metrics::flatten(&e.metrics)),
        });
    }
    Ok(Rows {
        rows: out,
        metrics: chosen,
    })
}

/// The baseline's row (without its metric columns) and metrics.
fn baseline_row(
    ws: &Workspace,
    reg: &Registry,
    options: PlanOptions,
    store: &Store,
) -> Result<(Row, StageMetrics), EngineError> {
    let row = |state: &str| Row {
        name: "baseline".into(),
        state: state.into(),
        sweep: None,
        params: BTreeMap::new(),
        metrics: BTreeMap::new(),
    };
    let Some(lock) = crate::store::locks::read_lock(ws, &mut |_| {}) else {
        return Ok((row("missing"), StageMetrics::new()));
    };
    let plan = crate::plan::load(&ws.pipeline_file, reg, &[], options)?;
    let stale = !crate::ops::verify::lock_matches(&plan, &lock, store)?.is_empty();
    let complete = plan
        .stages
        .iter()
        .filter(|s| s.group.is_none())
        .all(|s| lock.stage(&s.name).is_some());
    let (metrics, _) = crate::record::metrics::from_lock(&lock, store, &ws.results_dir);
    let computed_here = lock
        .plain_stages()
        .flat_map(|(_, b)| b.outputs.values())
        .any(|d| store.contains(d));
    // Before `stale`: without its objects the lock cannot be checked in full either.
    let state = if complete && !computed_here {
        "not run here"
    } else if stale {
        "stale"
    } else if complete {
        "done"
    } else {
        "partial"
    };
    Ok((row(state), metrics))
}

/// An experiment's state: as its last run left it, or `stale` if its lock no longer matches
/// the pipeline file with its overrides.
fn experiment_state(
    ws: &Workspace,
    reg: &Registry,
    options: PlanOptions,
    store: &Store,
    e: &Experiment,
) -> Result<String, EngineError> {
    let Some(ews) = ws.for_experiment(&e.meta.name) else {
        return Ok("invalid".into());
    };
    let Some(lock) = crate::store::locks::read_lock(&ews, &mut |_| {}) else {
        return Ok("partial".into());
    };
    let scope = if e.meta.targets.is_empty() {
        PlanScope::All
    } else {
        PlanScope::Targets(e.meta.targets.clone())
    };
    let plan =
        match crate::plan::load_scope(&ws.pipeline_file, reg, &e.meta.overrides, scope, options) {
            Ok(p) => p,
            // Overrides the pipeline file no longer accepts: certainly stale.
            Err(_) => return Ok("stale".into()),
        };
    if !crate::ops::verify::lock_matches(&plan, &lock, store)?.is_empty() {
        return Ok("stale".into());
    }
    Ok(e.meta.state.as_str().into())
}

/// The experiments named (sweeps expand to their members; `baseline` is skipped); all when
/// `names` is empty. A name that is neither an experiment nor a sweep is an error.
pub fn select(ws: &Workspace, names: &[String]) -> Result<Vec<Experiment>, EngineError> {
    let all = crate::record::experiment::list(ws)?;
    if names.is_empty() {
        return Ok(all);
    }
    let mut out = Vec::new();
    for n in names {
        if n == "baseline" {
            continue;
        }
        let hits: Vec<&Experiment> = all
            .iter()
            .filter(|e| e.meta.name == *n || e.meta.name.starts_with(&format!("{n}/")))
            .collect();
        if hits.is_empty() {
            crate::record::experiment::read(ws, n)?;
        }
        for h in hits {
            if !out.iter().any(|e: &Experiment| e.meta.name == h.meta.name) {
                out.push(h.clone());
            }
        }
    }
    Ok(out)
}

/// The metrics the sweeps named (all when `names` is empty) declare, in order, once each.
fn declared_metrics(
    ws: &Workspace,
    reg: &Registry,
    options: PlanOptions,
    names: &[String],
) -> Vec<String> {
    let Ok(plan) = crate::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &[],
        PlanScope::Targets(Vec::new()),
        options,
    ) else {
        return Vec::new();
    };
    let mut out: Vec<String> = Vec::new();
    for s in &plan.sweeps {
        if names.is_empty()
            || names
                .iter()
                .any(|n| n == &s.name || n.starts_with(&format!("{}/", s.name)))
        {
            for m in &s.metrics {
                if !out.contains(m) {
                    out.push(m.clone());
                }
            }
        }
    }
    out
}
