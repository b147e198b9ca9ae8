//! `pipeline status [--why]`: what a run would do, and exactly why, without executing.

use crate::base::canonical::Digest;
use crate::exec::InstanceResult;
use crate::exec::probe::{CacheProbe, hash_file_inputs, input_digests, probe_cache};
use crate::kind::published;
use crate::kind::registry::Registry;
use crate::plan::{Plan, PlanOptions, PlanScope, Source};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::key::cache_key;
use crate::store::lock::{InstanceRecord, Lock, LockStage};
use crate::store::locked::LockedResults;
use crate::store::locks::{old_records, read_lock};
use crate::store::workspace::Workspace;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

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
    /// From the last run's record: remote → instances restored from it for keys the lock
    /// did not record (see [`crate::record::run_record::RunRecord::from_remotes`]).
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub from_remotes: std::collections::BTreeMap<String, Vec<String>>,
}

/// For each directory or glob input that changed since the previous record, the files that
/// differ (`+` added, `-` removed), when the previous tree is still in the store.
fn tree_changes(
    plan: &Plan,
    inst: usize,
    old: Option<&InstanceRecord>,
    inputs: &BTreeMap<String, Digest>,
    store: &Store,
) -> Vec<String> {
    let Some(old) = old else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for input in &plan.instances[inst].inputs {
        let [Source::File { text, path }] = input.sources.as_slice() else {
            continue;
        };
        let (Some(then), Some(now)) = (old.inputs.get(&input.name), inputs.get(&input.name)) else {
            continue;
        };
        if then == now || !crate::store::tree::is_tree_path(path) {
            continue;
        }
        let files = store.changed_in_tree(then, path);
        if !files.is_empty() {
            out.push(format!("in `{text}`: {}", files.join(", ")));
        }
    }
    out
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
            let src = brief_sources(plan, &input.sources);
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

/// The sources of an input for a reason line: all of them when few, else a count and the
/// first few (a `many` input reading a sweep has one source per member: 132 for the η sweep).
fn brief_sources(plan: &Plan, sources: &[Source]) -> String {
    const SHOWN: usize = 3;
    if sources.len() <= SHOWN + 1 {
        return plan.sources_text(sources);
    }
    format!(
        "{} sources: {}, … and {} more",
        sources.len(),
        plan.sources_text(&sources[..SHOWN]),
        sources.len() - SHOWN
    )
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

/// What `pipeline status` is asked, before the pipeline file is read.
#[derive(Debug, Clone, Default)]
pub struct StatusRequest {
    /// The overrides to plan with (`--set`, or an experiment's recorded ones).
    pub overrides: Vec<String>,
    /// The part of the file to plan (an experiment run for some targets: those).
    pub scope: PlanScope,
    /// Stages to consider (default: all).
    pub targets: Vec<String>,
    /// Stages considered forced, as `run --force` would.
    pub force: Vec<String>,
    /// What the plan may accept.
    pub plan: PlanOptions,
}

/// What [`status_pipeline`] found.
pub struct StatusOutcome<'r> {
    pub report: StatusReport,
    /// The plan surveyed (None: answered from the no-op record, without planning); handed
    /// back so that the caller chooses when to free it.
    pub plan: Option<Plan<'r>>,
}

/// `pipeline status` from the pipeline file of `ws`: the baseline found up to date is
/// answered from its no-op record, without planning, when every fact it rested on still
/// holds ([`crate::ops::noop`]); otherwise the file is planned and surveyed
/// ([`status_with`]), and a report that finds everything up to date is recorded.
pub fn status_pipeline<'r>(
    ws: &Workspace,
    reg: &'r Registry,
    req: StatusRequest,
) -> Result<StatusOutcome<'r>, EngineError> {
    let noop = crate::ops::noop::status_request(reg, ws, &req);
    if let Some(noop) = noop
        && let Some(report) = crate::ops::noop::replay_status(ws, noop)
    {
        return Ok(StatusOutcome { report, plan: None });
    }
    let mut phases = crate::base::timing::Phases::start();
    let plan =
        crate::plan::load_scope(&ws.pipeline_file, reg, &req.overrides, req.scope, req.plan)?;
    phases.mark("plan");
    let report = status_with(ws, &plan, &req.targets, &req.force, noop)?;
    Ok(StatusOutcome {
        report,
        plan: Some(plan),
    })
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

/// [`status`]; with `noop` (the request as [`crate::record::noop::request`] made it), a
/// report that finds everything up to date is recorded for [`crate::ops::noop::replay_status`].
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
    let lock = read_lock(ws, &mut |_| {})
        .or_else(|| {
            ws.experiment
                .as_ref()
                .and_then(|_| read_lock(&ws.for_baseline(), &mut |_| {}))
        })
        .map(|l| l.expand(&store).0);
    // The check `run` makes of every local run-cache entry: one the lock contradicts is
    // refused there and the stage computed, so it is not "up to date" here either.
    let locked = crate::ops::run::locked_results(ws, &store, None, &mut |_| {});
    let mut survey = Survey {
        ws,
        plan,
        store: &store,
        files: &files,
        lock: lock.as_ref(),
        locked: locked.as_ref(),
        force: &force,
        results: vec![InstanceResult::not_in_run(); plan.instances.len()],
    };
    let mut report = StatusReport {
        up_to_date: true,
        stages: Vec::new(),
        from_remotes: crate::record::run_record::from_remotes(ws),
    };
    for &s in &stages {
        let st = survey.stage(s);
        if st.action != Action::UpToDate {
            report.up_to_date = false;
        }
        report.stages.push(st);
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
            results: &survey.results,
            files: &files,
            store: &store,
        };
        let _ = crate::record::noop::save_status(&seen, req, &report);
    }
    let _ = store.save_stat_cache();
    Ok(report)
}

/// What a status looks at, and what it found so far: a record for every instance found in
/// the run cache (its outputs feed the keys downstream).
struct Survey<'a> {
    ws: &'a Workspace,
    plan: &'a Plan<'a>,
    store: &'a Store,
    files: &'a HashMap<PathBuf, Digest>,
    /// The lock compared with (expanded).
    lock: Option<&'a Lock>,
    /// What the workspace's own lock records per key, which run-cache entries must agree with.
    locked: Option<&'a LockedResults>,
    force: &'a [usize],
    results: Vec<InstanceResult>,
}

/// A stage's distinct reasons, each counted once per instance it applies to.
#[derive(Default)]
struct Reasons(Vec<Reason>);

impl Reasons {
    fn add(&mut self, text: String, label: &str) {
        match self.0.iter_mut().find(|r| r.text == text) {
            Some(r) => r.count += 1,
            None => self.0.push(Reason {
                text,
                count: 1,
                first: label.to_string(),
            }),
        }
    }
}

impl Survey<'_> {
    /// What a run would do with stage `s`: each instance's action and why, and the
    /// published copies it would rewrite.
    fn stage(&mut self, s: usize) -> StageStatus {
        let plan = self.plan;
        let st = &plan.stages[s];
        let (old_entry, olds) = old_records(self.lock, &st.name, self.store);
        let mut counts: BTreeMap<String, usize> = BTreeMap::new();
        let mut reasons = Reasons::default();
        let mut worst = Action::UpToDate;
        for i in st.instances.clone() {
            let old = olds.get(&plan.instances[i].label);
            let action = self.instance(s, i, old_entry.as_ref(), old, &mut reasons);
            *counts.entry(action.as_str().to_string()).or_default() += 1;
            if rank(&action) > rank(&worst) {
                worst = action;
            }
        }
        if self.rewrites_published(s, &mut reasons) && worst == Action::UpToDate {
            worst = Action::Restore;
        }
        StageStatus {
            stage: st.name.clone(),
            group: st.group.clone(),
            kind: st.kind.name().to_string(),
            instances: st.instances.len(),
            action: worst,
            counts,
            reasons: reasons.0,
        }
    }

    /// What a run would do with instance `i` of stage `s`, the reason added to `reasons`.
    fn instance(
        &mut self,
        s: usize,
        i: usize,
        old_entry: Option<&LockStage>,
        old: Option<&InstanceRecord>,
        reasons: &mut Reasons,
    ) -> Action {
        let plan = self.plan;
        let (st, inst) = (&plan.stages[s], &plan.instances[i]);
        let Some(inputs) = input_digests(plan, i, self.files, &self.results) else {
            let waits: Vec<String> = st
                .deps
                .iter()
                .filter(|&&d| {
                    plan.stages[d]
                        .instances
                        .clone()
                        .any(|u| self.results[u].record.is_none())
                })
                .map(|&d| format!("`{}`", plan.stages[d].name))
                .collect();
            let waits = if waits.len() > 4 {
                format!(
                    "{} stages: {}, … and {} more",
                    waits.len(),
                    waits[..3].join(", "),
                    waits.len() - 3
                )
            } else {
                waits.join(", ")
            };
            reasons.add(
                format!("waits for {waits} (will be recomputed; early cutoff may spare this)"),
                &inst.label,
            );
            return Action::Pending;
        };
        let key = cache_key(
            st.kind.name(),
            st.kind.version(),
            st.kind.code(),
            &inst.params,
            inst.seed,
            &inputs,
        );
        if self.force.contains(&s) {
            reasons.add("forced (--force)".into(), &inst.label);
            return Action::Run;
        }
        match probe_cache(plan, i, &key, self.store, false, self.locked) {
            CacheProbe::Hit(entry) => {
                self.results[i].record = Some(InstanceRecord {
                    label: inst.label.clone(),
                    key,
                    seed: inst.seed,
                    params: inst.params.clone(),
                    inputs: inputs.clone(),
                    outputs: entry.outputs,
                });
                if old.is_some_and(|o| o.key == key) {
                    return Action::UpToDate;
                }
                let mut why = diff_reasons(plan, i, old_entry, old, Some(&inputs));
                why.extend(tree_changes(plan, i, old, &inputs, self.store));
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
                reasons.add(text, &inst.label);
                Action::Restore
            }
            CacheProbe::Damaged(what) => {
                reasons.add(what, &inst.label);
                Action::Run
            }
            CacheProbe::Miss => {
                let mut why = diff_reasons(plan, i, old_entry, old, Some(&inputs));
                why.extend(tree_changes(plan, i, old, &inputs, self.store));
                if why.is_empty() {
                    why.push("no cached result for this key in the store".into());
                }
                reasons.add(why.join("; "), &inst.label);
                Action::Run
            }
        }
    }

    /// Whether a run would rewrite a published copy of plain stage `s` (each named in
    /// `reasons`).
    fn rewrites_published(&self, s: usize, reasons: &mut Reasons) -> bool {
        let st = &self.plan.stages[s];
        if st.is_matrix() {
            return false;
        }
        let Some(rec) = &self.results[st.instances.start].record else {
            return false;
        };
        let mut any = false;
        for (o, d) in published(st.kind.outputs(), &rec.outputs) {
            if let Some(path) = self.ws.result_path(&st.name, o.file)
                && self.store.hash_file(&path).ok() != Some(d)
            {
                reasons.0.push(Reason {
                    text: format!(
                        "results/{}/{} is missing or differs; a run rewrites it",
                        st.name, o.file
                    ),
                    count: 1,
                    first: st.name.clone(),
                });
                any = true;
            }
        }
        any
    }
}

fn rank(a: &Action) -> u8 {
    match a {
        Action::UpToDate => 0,
        Action::Restore => 1,
        Action::Pending => 2,
        Action::Run => 3,
    }
}
