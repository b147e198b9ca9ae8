//! `pipeline status [--why]`: what a run would do, and exactly why, without executing.

use crate::base::canonical::Digest;
use crate::exec::InstanceResult;
use crate::exec::probe::{CacheProbe, hash_file_inputs, input_digests, probe_cache};
use crate::kind::published;
use crate::plan::{Plan, Source};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::{InstanceRecord, LockStage};
use crate::store::locks::old_records;
use crate::store::workspace::Workspace;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;

/// What a run would do with one instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Cached and recorded in the lock: nothing to do.
    UpToDate,
    /// A cached result exists for the current key, but the lock records another: a run
    /// restores it without executing.
    Restore,
    /// Will execute.
    Run,
    /// Depends on something that will execute; it runs unless that output comes out unchanged.
    Pending,
}

impl Action {
    pub fn as_str(&self) -> &'static str {
        match self {
            Action::UpToDate => "up to date",
            Action::Restore => "restore",
            Action::Run => "run",
            Action::Pending => "pending",
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StageStatus {
    pub stage: String,
    /// The sweep a member stage belongs to (`experiments.NAME`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
    pub kind: String,
    pub instances: usize,
    /// The most significant action among the instances (run > pending > restore > up to date).
    pub action: Action,
    /// Instances per action.
    pub counts: BTreeMap<String, usize>,
    /// Distinct reasons, each with how many instances it applies to and the first of them.
    pub reasons: Vec<Reason>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reason {
    pub text: String,
    pub count: usize,
    pub first: String,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StatusReport {
    pub up_to_date: bool,
    pub stages: Vec<StageStatus>,
}

/// Why the current instance differs from its previous record.
pub fn diff_reasons(
    plan: &Plan,
    inst: usize,
    old_entry: Option<&LockStage>,
    old: Option<&InstanceRecord>,
    inputs: Option<&BTreeMap<String, Digest>>,
) -> Vec<String> {
    let i = &plan.instances[inst];
    let kind = plan.stages[i.stage].kind;
    let mut out = Vec::new();
    let Some(entry) = old_entry else {
        return vec!["no entry in the lock (never run)".into()];
    };
    if entry.kind != kind.name() {
        out.push(format!("kind changed `{}` → `{}`", entry.kind, kind.name()));
    } else if entry.version != kind.version() {
        out.push(format!(
            "kind `{}` version bumped {} → {}",
            kind.name(),
            entry.version,
            kind.version()
        ));
    }
    // The code the kind runs, component by component.
    let now = crate::store::key::code_record(kind.code()).unwrap_or_default();
    let then = entry.code.clone().unwrap_or_default();
    if now != then {
        let mut changed: Vec<String> = now
            .iter()
            .filter(|(c, d)| then.get(*c) != Some(d))
            .map(|(c, _)| format!("`{c}`"))
            .collect();
        changed.extend(
            then.keys()
                .filter(|c| !now.contains_key(*c))
                .map(|c| format!("`{c}` (no longer run)")),
        );
        if then.is_empty() {
            out.push("code not recorded in the lock (written before code identity)".into());
        } else {
            out.push(format!("code of {} changed", changed.join(", ")));
        }
    }
    let Some(old) = old else {
        out.push(if entry.is_matrix() {
            "instance not in the previous run (new matrix point, or items detail missing)".into()
        } else {
            "no previous record".into()
        });
        return out;
    };
    param_diff("", &old.params, &i.params, &mut out);
    if old.seed != i.seed {
        out.push(format!("seed changed {} → {}", old.seed, i.seed));
    }
    if let Some(inputs) = inputs {
        for input in &i.inputs {
            let src = plan.sources_text(&input.sources);
            match (old.inputs.get(&input.name), inputs.get(&input.name)) {
                (Some(x), Some(y)) if x != y => match input.sources.as_slice() {
                    [Source::File { .. }] => out.push(format!("input `{src}` changed")),
                    _ => out.push(format!("input `{}` ({src}) changed", input.name)),
                },
                (None, Some(_)) => out.push(format!("input `{}` ({src}) connected", input.name)),
                _ => {}
            }
        }
        for name in old.inputs.keys() {
            if !inputs.contains_key(name) {
                out.push(format!("input `{name}` disconnected"));
            }
        }
    }
    out
}

/// Differences between two param trees, named by dotted path (`mcmc.steps`).
pub fn param_diff(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                match (x.get(k), y.get(k)) {
                    (Some(u), Some(v)) => param_diff(&p, u, v, out),
                    (None, Some(v)) => out.push(format!("param `{p}` added ({})", short(v))),
                    (Some(u), None) => out.push(format!("param `{p}` removed (was {})", short(u))),
                    (None, None) => {}
                }
            }
        }
        (u, v) if u != v => out.push(format!(
            "param `{path}` changed {} → {}",
            short(u),
            short(v)
        )),
        _ => {}
    }
}

fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 40 {
        format!("{}…", s.chars().take(39).collect::<String>())
    } else {
        s
    }
}

/// Computes the status of the targets' closure (all stages when `targets` is empty).
pub fn status(
    ws: &Workspace,
    plan: &Plan,
    targets: &[String],
    force: &[String],
) -> Result<StatusReport, EngineError> {
    status_with(ws, plan, targets, force, None)
}

/// [`status`]; with `noop` (the request as [`crate::record::noop::request`] made it), a report
/// that finds everything up to date is recorded for [`crate::ops::noop::replay_status`].
pub fn status_with(
    ws: &Workspace,
    plan: &Plan,
    targets: &[String],
    force: &[String],
    noop: Option<crate::record::noop::Request>,
) -> Result<StatusReport, EngineError> {
    let targets = plan.resolve_targets(targets).map_err(EngineError::Usage)?;
    let force = plan.resolve_targets(force).map_err(EngineError::Usage)?;
    let stages = plan.closure(&targets);
    let store = Store::open(&ws.store_dir);
    let files = hash_file_inputs(plan, &store, &stages).map_err(EngineError::Input)?;
    // An experiment that has not run yet is compared with the baseline: what it would
    // compute differently from the pipeline as written.
    let lock = crate::store::locks::read_lock(ws, &mut |_| {})
        .or_else(|| {
            ws.experiment
                .as_ref()
                .and_then(|_| crate::store::locks::read_lock(&ws.for_baseline(), &mut |_| {}))
        })
        .map(|l| l.expand(&store).0);
    let mut results = vec![InstanceResult::not_in_run(); plan.instances.len()];
    let mut report = StatusReport {
        up_to_date: true,
        stages: Vec::new(),
    };
    for &s in &stages {
        let st = &plan.stages[s];
        let (old_entry, olds) = old_records(lock.as_ref(), &st.name, &store);
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut reasons: Vec<Reason> = Vec::new();
        let mut add_reason =
            |text: String, label: &str| match reasons.iter_mut().find(|r| r.text == text) {
                Some(r) => r.count += 1,
                None => reasons.push(Reason {
                    text,
                    count: 1,
                    first: label.to_string(),
                }),
            };
        let mut worst = Action::UpToDate;
        for i in st.instances.clone() {
            let inst = &plan.instances[i];
            let old = olds.get(&inst.label);
            let action = match input_digests(plan, i, &files, &results) {
                None => {
                    let waits: Vec<String> = st
                        .deps
                        .iter()
                        .filter(|&&d| {
                            plan.stages[d]
                                .instances
                                .clone()
                                .any(|u| results[u].record.is_none())
                        })
                        .map(|&d| format!("`{}`", plan.stages[d].name))
                        .collect();
                    add_reason(
                        format!(
                            "waits for {} (will be recomputed; early cutoff may spare this)",
                            waits.join(", ")
                        ),
                        &inst.label,
                    );
                    Action::Pending
                }
                Some(inputs) => {
                    let key = crate::store::key::cache_key(
                        st.kind.name(),
                        st.kind.version(),
                        st.kind.code(),
                        &inst.params,
                        inst.seed,
                        &inputs,
                    );
                    let in_lock = old.is_some_and(|o| o.key == key);
                    if force.contains(&s) {
                        add_reason("forced (--force)".into(), &inst.label);
                        Action::Run
                    } else {
                        match probe_cache(plan, i, &key, &store, false) {
                            CacheProbe::Hit(entry) => {
                                results[i].record = Some(InstanceRecord {
                                    label: inst.label.clone(),
                                    key,
                                    seed: inst.seed,
                                    params: inst.params.clone(),
                                    inputs: inputs.clone(),
                                    outputs: entry.outputs,
                                });
                                if in_lock {
                                    Action::UpToDate
                                } else {
                                    let why = diff_reasons(
                                        plan,
                                        i,
                                        old_entry.as_ref(),
                                        old,
                                        Some(&inputs),
                                    );
                                    let text = if old_entry.is_none() {
                                        "result already in the run cache; the lock does not record it yet".to_string()
                                    } else if why.is_empty() {
                                        "result in the run cache differs from the lock's; a run restores it".to_string()
                                    } else {
                                        format!(
                                            "restored from the run cache, no execution ({})",
                                            why.join("; ")
                                        )
                                    };
                                    add_reason(text, &inst.label);
                                    Action::Restore
                                }
                            }
                            CacheProbe::Damaged(what) => {
                                add_reason(what, &inst.label);
                                Action::Run
                            }
                            CacheProbe::Miss => {
                                let mut why =
                                    diff_reasons(plan, i, old_entry.as_ref(), old, Some(&inputs));
                                if why.is_empty() {
                                    why.push("no cached result for this key in the store".into());
                                }
                                add_reason(why.join("; "), &inst.label);
                                Action::Run
                            }
                        }
                    }
                }
            };
            *counts.entry(action.as_str().to_string()).or_default() += 1;
            if rank(&action) > rank(&worst) {
                worst = action;
            }
        }
        // Published copies that a run would rewrite.
        if !st.is_matrix()
            && let Some(rec) = &results[st.instances.start].record
        {
            for (o, d) in published(st.kind.outputs(), &rec.outputs) {
                if let Some(path) = ws.result_path(&st.name, o.file)
                    && store.hash_file(&path).ok() != Some(d)
                {
                    reasons.push(Reason {
                        text: format!(
                            "results/{}/{} is missing or differs; a run rewrites it",
                            st.name, o.file
                        ),
                        count: 1,
                        first: st.name.clone(),
                    });
                    if worst == Action::UpToDate {
                        worst = Action::Restore;
                    }
                }
            }
        }
        if worst != Action::UpToDate {
            report.up_to_date = false;
        }
        report.stages.push(StageStatus {
            stage: st.name.clone(),
            group: st.group.clone(),
            kind: st.kind.name().to_string(),
            instances: st.instances.len(),
            action: worst,
            counts,
            reasons,
        });
    }
    if let Some(req) = noop
        && report.up_to_date
        && force.is_empty()
        && ws.experiment.is_none()
    {
        // Only the next status's speed depends on it.
        let seen = crate::record::noop::Seen {
            ws,
            plan,
            results: &results,
            files: &files,
            store: &store,
        };
        let _ = crate::record::noop::save_status(&seen, req, &report);
    }
    let _ = store.save_stat_cache();
    Ok(report)
}

fn rank(a: &Action) -> u8 {
    match a {
        Action::UpToDate => 0,
        Action::Restore => 1,
        Action::Pending => 2,
        Action::Run => 3,
    }
}
