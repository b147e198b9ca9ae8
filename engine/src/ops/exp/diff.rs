//! `exp diff A B`: two experiments compared (either may be the baseline or a sweep member
//! that only the baseline's run computed, see [`super::named`]): the overrides, the
//! resolved params of the stages both plan, the metrics with their deltas, and the stages
//! whose recorded artifacts differ.

use super::named::{ExpError, Side, Sides};
use super::override_map;
use crate::kind::registry::Registry;
use crate::plan::{Plan, PlanOptions, PlanScope};
use crate::record::metrics::StageMetrics;
use crate::store::error::EngineError;
use crate::store::lock::{Lock, is_group};
use crate::store::workspace::Workspace;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeSet;

/// One override that differs: its value on each side (None: not set, and not written in
/// the pipeline file).
#[derive(Debug, Clone, Serialize)]
pub struct ParamChange {
    pub key: String,
    pub a: Option<Value>,
    pub b: Option<Value>,
}

/// One metric on each side and the change from A to B.
#[derive(Debug, Clone, Serialize)]
pub struct MetricChange {
    pub metric: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    pub delta: Option<f64>,
}

/// The resolved params of one stage that differ, in words.
#[derive(Debug, Clone, Serialize)]
pub struct StageParams {
    pub stage: String,
    pub changes: Vec<String>,
}

/// The stages whose recorded artifacts differ.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ArtifactDiff {
    /// Stages (in the pipeline's order) whose recorded outputs differ.
    pub stages: Vec<String>,
    /// The first of them and its differing outputs.
    pub first: Option<(String, Vec<String>)>,
    /// Stages in one lock only.
    pub only_a: Vec<String>,
    pub only_b: Vec<String>,
}

/// What `exp diff A B` found (its `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct DiffReport {
    pub a: String,
    pub b: String,
    pub overrides: Vec<ParamChange>,
    pub params: Vec<StageParams>,
    pub metrics: Vec<MetricChange>,
    pub artifacts: ArtifactDiff,
}

/// Compares `a` and `b`: each the baseline, an experiment run, or a member of a declared
/// sweep that only the baseline's run computed (see [`super::named`]); `all`: every
/// metric, not only those that differ.
pub fn diff(
    ws: &Workspace,
    reg: &Registry,
    a: &str,
    b: &str,
    all: bool,
    options: PlanOptions,
) -> Result<DiffReport, ExpError> {
    let mut sides = Sides::new(ws, reg, options);
    let sa = sides.side(a)?;
    let sb = sides.side(b)?;
    let overrides = override_changes(ws, &sa, &sb)?;
    let (pa, pb) = (
        side_plan(ws, reg, &sa, options)?,
        side_plan(ws, reg, &sb, options)?,
    );
    Ok(DiffReport {
        a: sa.name.clone(),
        b: sb.name.clone(),
        overrides,
        params: param_changes(&pa, &pb),
        metrics: metric_changes(&sa.metrics, &sb.metrics, all),
        artifacts: artifact_diff(&sa.lock, &sb.lock),
    })
}

/// Overrides, by key; a key one side does not override has the value the file writes.
fn override_changes(ws: &Workspace, sa: &Side, sb: &Side) -> Result<Vec<ParamChange>, EngineError> {
    let (ma, mb) = (override_map(&sa.overrides), override_map(&sb.overrides));
    let text = std::fs::read_to_string(&ws.pipeline_file)
        .map_err(|e| EngineError::Failed(format!("{}: {e}", ws.pipeline_file.display())))?;
    let raw: crate::file::RawPipeline = crate::file::parse_yaml(&text, &ws.pipeline_file_name())?;
    let written = |k: &str| crate::plan::sweep::written_value(&raw, k);
    let keys: BTreeSet<&String> = ma.keys().chain(mb.keys()).collect();
    Ok(keys
        .into_iter()
        .map(|k| ParamChange {
            key: k.clone(),
            a: ma.get(k).cloned().or_else(|| written(k)),
            b: mb.get(k).cloned().or_else(|| written(k)),
        })
        .filter(|c| c.a != c.b)
        .collect())
}

/// The plan of one side: its overrides, for the stages it was run for.
fn side_plan<'r>(
    ws: &Workspace,
    reg: &'r Registry,
    s: &Side,
    options: PlanOptions,
) -> Result<Plan<'r>, EngineError> {
    let scope = if s.targets.is_empty() {
        PlanScope::All
    } else {
        PlanScope::Targets(s.targets.clone())
    };
    Ok(crate::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &s.overrides,
        scope,
        options,
    )?)
}

/// Resolved params of the stages both plans hold (instance counts, params of the first
/// instance, the seed of a plain stage).
fn param_changes(pa: &Plan, pb: &Plan) -> Vec<StageParams> {
    let mut params = Vec::new();
    for st in pa.stages.iter().filter(|s| s.group.is_none()) {
        let Some(j) = pb.stage_index(&st.name) else {
            continue;
        };
        let other = &pb.stages[j];
        let mut changes = Vec::new();
        let (ia, ib) = (
            &pa.instances[st.instances.clone()],
            &pb.instances[other.instances.clone()],
        );
        if ia.len() != ib.len() {
            changes.push(format!("{} → {} instances", ia.len(), ib.len()));
        }
        if let (Some(x), Some(y)) = (ia.first(), ib.first()) {
            crate::ops::status::param_diff("", &x.params, &y.params, &mut changes);
            if x.seed != y.seed && !st.is_matrix() {
                changes.push(format!("seed {} → {}", x.seed, y.seed));
            }
        }
        if !changes.is_empty() {
            params.push(StageParams {
                stage: st.name.clone(),
                changes,
            });
        }
    }
    params
}

/// Metrics, by STAGE.METRIC: those that differ, or all.
fn metric_changes(a: &StageMetrics, b: &StageMetrics, all: bool) -> Vec<MetricChange> {
    let (fa, fb) = (
        crate::record::metrics::flatten(a),
        crate::record::metrics::flatten(b),
    );
    let keys: BTreeSet<&String> = fa.keys().chain(fb.keys()).collect();
    keys.into_iter()
        .filter(|k| all || fa.get(*k) != fb.get(*k))
        .map(|k| {
            let (x, y) = (fa.get(k).copied(), fb.get(k).copied());
            MetricChange {
                metric: k.clone(),
                a: x,
                b: y,
                delta: x.zip(y).map(|(x, y)| y - x),
            }
        })
        .collect()
}

/// Artifacts, in the first lock's order.
fn artifact_diff(a: &Lock, b: &Lock) -> ArtifactDiff {
    let mut art = ArtifactDiff::default();
    for (name, st) in &a.stages {
        match b.stage(name) {
            None => art.only_a.push(name.clone()),
            Some(other) => {
                if other.outputs != st.outputs {
                    let outs: Vec<String> = st
                        .outputs
                        .keys()
                        .chain(other.outputs.keys())
                        .collect::<BTreeSet<_>>()
                        .into_iter()
                        .filter(|o| st.outputs.get(*o) != other.outputs.get(*o))
                        .cloned()
                        .collect();
                    if art.first.is_none() && !is_group(name) {
                        art.first = Some((name.clone(), outs));
                    }
                    art.stages.push(name.clone());
                }
            }
        }
    }
    for (name, _) in &b.stages {
        if a.stage(name).is_none() {
            art.only_b.push(name.clone());
        }
    }
    art
}
