//! One row per experiment (the baseline first): its state, its overrides and the chosen
//! metrics (`exp list`, `exp show`).

use super::{members, override_map};
use crate::file::PipelineError;
use crate::kind::registry::Registry;
use crate::plan::sweep::Sweep;
use crate::plan::{Plan, PlanOptions, PlanScope};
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
    /// complete but this store holds none of its outputs: a fresh clone or `pipeline init`),
    /// or in baseline (a sweep member without a record that the baseline's run computed).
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
/// sweeps declare). A named sweep's members that have no record but that the baseline's
/// run computed (a stage reads the sweep) are rows too, in state [`members::IN_BASELINE`].
/// A metric asked for that no row records is an error naming those recorded.
pub fn rows(
    ws: &Workspace,
    reg: &Registry,
    names: &[String],
    metric_names: &[String],
    options: PlanOptions,
) -> Result<Rows, EngineError> {
    rows_of(ws, reg, names, metric_names, options, false)
}

/// The baseline, every experiment run and every sweep member, including the members only
/// the baseline's run computed (the browser view's one table of everything).
pub fn every_row(
    ws: &Workspace,
    reg: &Registry,
    metric_names: &[String],
    options: PlanOptions,
) -> Result<Rows, EngineError> {
    rows_of(ws, reg, &[], metric_names, options, true)
}

fn rows_of(
    ws: &Workspace,
    reg: &Registry,
    names: &[String],
    metric_names: &[String],
    options: PlanOptions,
    every_member: bool,
) -> Result<Rows, EngineError> {
    let store = Store::open(&ws.store_dir);
    let on_disk = crate::record::experiment::list(ws)?;
    let want_baseline = names.is_empty() || names.iter().any(|n| n == "baseline");
    // The baseline's plan, planned once: the baseline's state, and where the members it
    // computed have their stages in its lock. Needed unless every name is an experiment run.
    let plan = (want_baseline
        || every_member
        || names
            .iter()
            .any(|n| !on_disk.iter().any(|e| e.meta.name == *n)))
    .then(|| crate::plan::load(&ws.pipeline_file, reg, &[], options));
    let (sweeps, from_baseline) = match &plan {
        Some(Ok(plan)) => {
            let located = members::planned(plan, |_| true);
            (
                plan.sweeps.clone(),
                members::in_baseline(ws, &store, &located),
            )
        }
        _ => (declared_sweeps(ws, reg, options), BTreeMap::new()),
    };
    // Members only the baseline computed are shown when a sweep (or member) is named: a
    // plain `exp list` stays a list of the experiments run.
    let wanted = |n: &str| {
        every_member
            || names
                .iter()
                .any(|w| w == n || n.starts_with(&format!("{w}/")))
    };
    // Names that only the baseline's members answer are not looked up as records.
    let answers = |n: &str, m: &str| m == n || m.starts_with(&format!("{n}/"));
    let recorded: Vec<String> = names
        .iter()
        .filter(|n| {
            !from_baseline.keys().any(|m| answers(n, m))
                || on_disk.iter().any(|e| answers(n, &e.meta.name))
        })
        .cloned()
        .collect();
    let exps = if names.is_empty() || !recorded.is_empty() {
        select(ws, &recorded)?
    } else {
        Vec::new()
    };
    let mut chosen: Vec<String> = metric_names.to_vec();
    if chosen.is_empty() {
        chosen = declared_metrics(&sweeps, names);
    }
    let mut found: Vec<(Row, StageMetrics)> = Vec::new();
    if let (true, Some(plan)) = (want_baseline, &plan) {
        found.push(baseline_row(ws, plan, &store)?);
    }
    for e in &exps {
        let row = Row {
            name: e.meta.name.clone(),
            state: experiment_state(ws, reg, options, &store, e)?,
            sweep: e.meta.sweep.clone(),
            params: override_map(&e.meta.overrides),
            metrics: BTreeMap::new(),
        };
        found.push((row, e.metrics.clone()));
    }
    for s in &sweeps {
        for m in &s.members {
            let name = s.experiment_name(m);
            let Some(metrics) = from_baseline.get(&name) else {
                continue;
            };
            if !wanted(&name) || exps.iter().any(|e| e.meta.name == name) {
                continue;
            }
            let row = Row {
                name,
                state: members::IN_BASELINE.into(),
                sweep: Some(s.name.clone()),
                params: override_map(&m.overrides),
                metrics: BTreeMap::new(),
            };
            found.push((row, metrics.clone()));
        }
    }
    check_metrics(metric_names, &found)?;
    let rows = found
        .into_iter()
        .map(|(mut row, metrics)| {
            let flat = crate::record::metrics::flatten(&metrics);
            row.metrics = chosen
                .iter()
                .map(|m| (m.clone(), flat.get(m).copied()))
                .collect();
            row
        })
        .collect();
    Ok(Rows {
        rows,
        metrics: chosen,
    })
}

/// A metric asked for that no row shown records is an error listing those they record
/// (when they record any: rows without metrics cannot tell a typo from a stage not run).
fn check_metrics(asked: &[String], found: &[(Row, StageMetrics)]) -> Result<(), EngineError> {
    let known = members::known_metrics(found.iter().map(|(_, m)| m));
    if known.is_empty() {
        return Ok(());
    }
    match asked.iter().find(|m| !known.contains(m)) {
        Some(m) => Err(EngineError::Usage(members::unknown_metric(
            m,
            "no experiment shown",
            &known,
        ))),
        None => Ok(()),
    }
}

/// The baseline's row (without its metric columns) and metrics; `plan` is the baseline's
/// (an error in the file only matters when there is a lock to check against it).
fn baseline_row(
    ws: &Workspace,
    plan: &Result<Plan, PipelineError>,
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
    let plan = plan.as_ref().map_err(|e| e.clone())?;
    let stale = !crate::ops::verify::lock_matches(plan, &lock, store)?.is_empty();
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

/// The sweeps declared in the pipeline file (none when it cannot be planned).
pub fn declared_sweeps(ws: &Workspace, reg: &Registry, options: PlanOptions) -> Vec<Sweep> {
    crate::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &[],
        PlanScope::Targets(Vec::new()),
        options,
    )
    .map(|plan| plan.sweeps)
    .unwrap_or_default()
}

/// The metrics the sweeps named (all when `names` is empty) declare, in order, once each.
fn declared_metrics(sweeps: &[Sweep], names: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for s in sweeps {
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
