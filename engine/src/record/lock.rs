//! The lock a run leaves: a fresh block for every stage it completed, the old lock's block
//! for every stage it did not, in plan order, and the stages of sweep members grouped into
//! one block per sweep (their blocks in a group object in the store).

use crate::base::canonical::Digest;
use crate::exec::runner::Execution;
use crate::plan::{Plan, PlanStage};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::key::code_record;
use crate::store::lock::{GroupRecord, InstanceRecord, Lock, LockStage, items_bytes};
use std::borrow::Borrow;
use std::collections::BTreeMap;

/// The new lock: fresh blocks for stages completed in this run, the old blocks for stages
/// this run did not complete (not targeted, or failed), in plan order; the stages of sweep
/// members grouped into one block per sweep, after the pipeline's own.
pub fn build_lock(
    plan: &Plan,
    exec: &Execution,
    old: Option<&Lock>,
    store: &Store,
) -> Result<Lock, EngineError> {
    let old_expanded = old.map(|l| l.expand(store).0);
    let mut stages = Vec::new();
    // Group name → (member stage blocks, whether any was completed in this run).
    type Group = (String, Vec<(String, LockStage)>, bool);
    let mut groups: Vec<Group> = Vec::new();
    for st in &plan.stages {
        let records: Option<Vec<&InstanceRecord>> = st
            .instances
            .clone()
            .map(|i| exec.results[i].record.as_ref())
            .collect();
        let fresh = records.is_some();
        let entry = match records {
            Some(records) => Some(lock_stage(st, &st.name, records, store)?),
            None => old_expanded
                .as_ref()
                .and_then(|l| l.stage(&st.name).cloned()),
        };
        match &st.group {
            None => {
                if let Some(e) = entry {
                    stages.push((st.name.clone(), e));
                }
            }
            Some(g) => {
                let at = match groups.iter().position(|(n, _, _)| n == g) {
                    Some(at) => at,
                    None => {
                        groups.push((g.clone(), Vec::new(), false));
                        groups.len() - 1
                    }
                };
                groups[at].2 |= fresh;
                if let Some(e) = entry {
                    groups[at].1.push((st.name.clone(), e));
                }
            }
        }
    }
    for (g, members, fresh) in groups {
        if !fresh && let Some(b) = old.and_then(|l| l.stage(&g)) {
            stages.push((g, b.clone()));
            continue;
        }
        if members.is_empty() {
            continue;
        }
        let record = GroupRecord {
            group: g.clone(),
            stages: members,
        };
        let d = store.put(&record.to_bytes())?;
        stages.push((g, record.block(d)));
    }
    Ok(Lock {
        file: plan.file.clone(),
        seed: plan.seed,
        overrides: plan.overrides.clone(),
        stages,
    })
}

/// The lock block of a stage whose every instance has a record; `name` is the name it is
/// recorded under (a sweep member's stage in its own lock: its name in the file).
pub fn lock_stage<R: Borrow<InstanceRecord>>(
    st: &PlanStage,
    name: &str,
    records: Vec<R>,
    store: &Store,
) -> Result<LockStage, EngineError> {
    let kind = st.kind.name().to_string();
    let version = st.kind.version();
    if !st.is_matrix() {
        let r: &InstanceRecord = records[0].borrow();
        return Ok(LockStage {
            kind,
            version,
            code: code_record(st.kind.code()),
            seed: Some(r.seed),
            params: Some(r.params.clone()),
            inputs: r.inputs.clone(),
            key: Some(r.key),
            count: None,
            items: None,
            outputs: r.outputs.clone(),
        });
    }
    let records: Vec<&InstanceRecord> = records.iter().map(Borrow::borrow).collect();
    let outputs: BTreeMap<String, Digest> = st
        .kind
        .outputs()
        .iter()
        .map(|o| {
            let ds: Vec<Digest> = records
                .iter()
                .filter_map(|r| r.outputs.get(o.name).copied())
                .collect();
            (o.name.to_string(), Digest::of_list(&ds))
        })
        .collect();
    let count = records.len();
    let items_digest = store.put(&items_bytes(name, &kind, version, &records))?;
    Ok(LockStage {
        kind,
        version,
        code: code_record(st.kind.code()),
        seed: None,
        params: None,
        inputs: BTreeMap::new(),
        key: None,
        count: Some(count),
        items: Some(items_digest),
        outputs,
    })
}
