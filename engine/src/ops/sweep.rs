//! `pipeline exp run SWEEP`: every member of a declared sweep in one plan, one execution and
//! one event stream, each member written as an experiment (`experiments/SWEEP/MEMBER/`) and
//! the sweep's summary as `experiments/SWEEP/sweep.json`.

use super::run::{Failure, RunOptions, Session, failures};
use crate::base::atomic::write_beside;
use crate::base::events::EventSink;
use crate::exec::Status;
use crate::exec::probe::hash_file_inputs;
use crate::exec::runner::Execution;
use crate::plan::Plan;
use crate::plan::sweep::{Member, Sweep};
use crate::record::experiment::{ExperimentMeta, RunState};
use crate::record::lock::lock_stage;
use crate::record::metrics::StageMetrics;
use crate::record::publish::{Publishing, publish_stage};
use crate::remote::read_through::ReadThrough;
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::{InstanceRecord, Lock, LockStage};
use crate::store::locks::write_lock;
use crate::store::workspace::Workspace;
use crate::store::wslock::lock_workspace;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// What `pipeline exp run SWEEP` did.
#[derive(Debug, Clone, Serialize)]
pub struct SweepReport {
    pub ok: bool,
    pub sweep: String,
    pub members: Vec<SweepMemberReport>,
    pub executed: usize,
    pub cached: usize,
    pub failed: usize,
    pub skipped: usize,
    pub failures: Vec<Failure>,
    pub notes: Vec<String>,
    pub duration_ms: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SweepMemberReport {
    pub name: String,
    pub state: RunState,
    /// The sweep's declared metrics (`STAGE.METRIC`) this member has.
    pub metrics: BTreeMap<String, f64>,
}

/// The summary of a sweep run, `experiments/SWEEP/sweep.json`.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SweepSummary {
    pub sweep: String,
    pub pipeline: String,
    pub grid: Vec<(String, Vec<serde_json::Value>)>,
    pub metrics: Vec<String>,
    pub members: Vec<SweepSummaryMember>,
}

#[derive(Debug, Clone, Serialize, serde::Deserialize)]
pub struct SweepSummaryMember {
    pub name: String,
    pub point: BTreeMap<String, serde_json::Value>,
    pub state: RunState,
    pub metrics: BTreeMap<String, f64>,
}

/// Runs every member of sweep `sweep` in one plan (see [`crate::plan::sweep_plan`]): shared
/// store, shared upstream work, one event stream. Each member is written as an experiment
/// (`experiments/SWEEP/MEMBER/`: lock, `experiment.yaml`, `metrics.json`, and with `publish`
/// its results), and the sweep's summary as `experiments/SWEEP/sweep.json`.
pub fn run_sweep(
    ws: &Workspace,
    plan: &Plan,
    sweep: &str,
    opts: &RunOptions,
    publish_members: bool,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Result<SweepReport, EngineError> {
    let t0 = Instant::now();
    let sw = plan
        .sweeps
        .iter()
        .find(|s| s.name == sweep)
        .ok_or_else(|| EngineError::Usage(format!("no sweep `{sweep}` in {}", plan.file)))?;
    let force = plan
        .resolve_targets(&opts.force)
        .map_err(EngineError::Usage)?;
    let stages: Vec<usize> = (0..plan.stages.len()).collect();
    let _lock = lock_workspace(ws, notice)?;
    let store = Store::open(&ws.store_dir);
    store.clear_tmp();
    super::run::before_execution(plan, &stages, opts, &store, notice)?;
    let files = hash_file_inputs(plan, &store, &stages).map_err(EngineError::Input)?;
    // A remote is read through; what the sweep computed is pushed with `pipeline push --exp`.
    let read_through = opts.remote.clone().map(ReadThrough::new);
    let locked = super::run::locked_results(ws, &store, opts.remote.as_ref(), notice);
    let session = Session {
        plan,
        store: &store,
        files: &files,
        stages: &stages,
        opts,
        read_through: read_through.as_ref(),
        locked: locked.as_ref(),
    };
    let exec = session.execute(&force, 0, sink, notice);
    let written = Written {
        ws,
        plan,
        sweep: sw,
        exec: &exec,
        store: &store,
        publish: publish_members,
    };
    let mut members = Vec::new();
    let mut summary = Vec::new();
    for m in &sw.members {
        let (member, entry) = written.member(m)?;
        members.push(member);
        summary.push(entry);
    }
    written.summary(summary)?;
    store.save_stat_cache()?;
    let (failures, skipped) = failures(plan, &exec, |_| true);
    Ok(SweepReport {
        ok: failures.is_empty() && skipped == 0,
        sweep: sw.name.clone(),
        members,
        executed: exec.count(|s| *s == Status::Executed),
        cached: exec.count(|s| *s == Status::Cached),
        failed: failures.len(),
        skipped,
        failures,
        notes: exec.notes.clone(),
        duration_ms: t0.elapsed().as_secs_f64() * 1000.0,
    })
}

/// What writing a sweep's members after its execution reads.
struct Written<'a> {
    ws: &'a Workspace,
    plan: &'a Plan<'a>,
    sweep: &'a Sweep,
    exec: &'a Execution,
    store: &'a Store,
    /// Publish each member's results too.
    publish: bool,
}

/// What one member's stages left: its lock blocks and metrics (under the stages' names in
/// the file), whether every stage completed and whether one failed.
struct MemberResult {
    lock_stages: Vec<(String, LockStage)>,
    metrics: StageMetrics,
    complete: bool,
    failed: bool,
}

impl Written<'_> {
    /// Writes member `m` as an experiment (lock, `experiment.yaml`, `metrics.json`, results
    /// if asked); returns its line of the report and of the summary.
    fn member(&self, m: &Member) -> Result<(SweepMemberReport, SweepSummaryMember), EngineError> {
        let (ws, plan, sw) = (self.ws, self.plan, self.sweep);
        let name = sw.experiment_name(m);
        let mws = ws.for_experiment(&name).ok_or_else(|| {
            EngineError::Usage(format!(
                "sweep member `{name}` is not a valid experiment name"
            ))
        })?;
        let mut overrides = plan.overrides.clone();
        overrides.extend(m.overrides.iter().cloned());
        // The member's stages in plan order, under their names in the file.
        let mut own: Vec<(String, usize)> = m.stages.iter().map(|(n, &i)| (n.clone(), i)).collect();
        own.sort_by_key(|(_, i)| *i);
        let r = self.member_result(&own)?;
        let lock = Lock {
            file: plan.file.clone(),
            seed: member_seed(plan.seed, &overrides),
            overrides: overrides.clone(),
            stages: r.lock_stages,
        };
        write_lock(&mws.lock_file, &lock)?;
        if self.publish {
            publish_member(&mws, plan, &own, self.exec, self.store)?;
        }
        let state = if r.failed {
            RunState::Failed
        } else if r.complete {
            RunState::Done
        } else {
            RunState::Partial
        };
        let meta = ExperimentMeta {
            name: name.clone(),
            pipeline: ws.pipeline_file_name(),
            overrides,
            targets: sw.targets(std::iter::empty()),
            sweep: Some(sw.name.clone()),
            point: Some(m.point.iter().cloned().collect()),
            state,
        };
        crate::record::experiment::write(ws, &meta, &r.metrics)?;
        // No run record per member: a sweep's members share most of their instances, and
        // the member locks and sweep.json are its record. (`pipeline run --exp SWEEP/MEMBER`
        // runs one member alone, with a run record that `pipeline archive --exp` can pack.)
        let _ = std::fs::remove_file(&mws.record_file);
        let chosen = self.chosen_metrics(&r.metrics);
        let report = SweepMemberReport {
            name: name.clone(),
            state,
            metrics: chosen.clone(),
        };
        let entry = SweepSummaryMember {
            name,
            point: m.point.iter().cloned().collect(),
            state,
            metrics: chosen,
        };
        Ok((report, entry))
    }

    /// The lock blocks and metrics of a member's stages (`own`: name in the file → plan
    /// index), as far as they completed.
    fn member_result(&self, own: &[(String, usize)]) -> Result<MemberResult, EngineError> {
        let exec = self.exec;
        let mut r = MemberResult {
            lock_stages: Vec::new(),
            metrics: StageMetrics::new(),
            complete: true,
            failed: false,
        };
        for (local, si) in own {
            let st = &self.plan.stages[*si];
            let records: Option<Vec<InstanceRecord>> = st
                .instances
                .clone()
                .map(|i| {
                    exec.results[i].record.clone().map(|mut rec| {
                        rec.label = rec.label[st.prefix.len()..].to_string();
                        rec
                    })
                })
                .collect();
            r.failed |= st.instances.clone().any(|i| {
                matches!(
                    exec.results[i].status,
                    Status::Failed(_) | Status::Skipped(_)
                )
            });
            let Some(records) = records else {
                r.complete = false;
                continue;
            };
            let block = lock_stage(st, local, records, self.store)?;
            r.lock_stages.push((local.clone(), block));
            let rs: Vec<&BTreeMap<String, f64>> = st
                .instances
                .clone()
                .map(|i| &exec.results[i].metrics)
                .collect();
            r.metrics.insert(
                local.clone(),
                crate::record::metrics::summarise(&rs, st.is_matrix()),
            );
        }
        Ok(r)
    }

    /// The sweep's declared metrics (`STAGE.METRIC`) a member has; all of them when the
    /// sweep names none.
    fn chosen_metrics(&self, metrics: &StageMetrics) -> BTreeMap<String, f64> {
        let flat = crate::record::metrics::flatten(metrics);
        if self.sweep.metrics.is_empty() {
            return flat;
        }
        self.sweep
            .metrics
            .iter()
            .filter_map(|k| flat.get(k).map(|v| (k.clone(), *v)))
            .collect()
    }

    /// `experiments/SWEEP/sweep.json`.
    fn summary(&self, members: Vec<SweepSummaryMember>) -> Result<(), EngineError> {
        let sw = self.sweep;
        let sweep_summary = SweepSummary {
            sweep: sw.name.clone(),
            pipeline: self.ws.pipeline_file_name(),
            grid: sw.grid.clone(),
            metrics: sw.metrics.clone(),
            members,
        };
        let dir = self.ws.experiment_dir(&sw.name).ok_or_else(|| {
            EngineError::Usage(format!("`{}` is not an experiment name", sw.name))
        })?;
        let mut json = serde_json::to_vec_pretty(&sweep_summary)
            .map_err(|e| EngineError::Failed(format!("sweep summary: {e}")))?;
        json.push(b'\n');
        write_beside(&dir.join(crate::record::experiment::SWEEP_FILE), &json)?;
        Ok(())
    }
}

/// A member's pipeline seed: the last `seed=` override, else the pipeline's.
pub(crate) fn member_seed(seed: u64, overrides: &[String]) -> u64 {
    overrides
        .iter()
        .rev()
        .find_map(|o| o.strip_prefix("seed="))
        .and_then(|v| crate::file::parse_override_value(v).ok()?.as_u64())
        .unwrap_or(seed)
}

/// Publishes a sweep member's plain stages into its experiment's `results/`.
fn publish_member(
    mws: &Workspace,
    plan: &Plan,
    own: &[(String, usize)],
    exec: &Execution,
    store: &Store,
) -> Result<Vec<String>, EngineError> {
    let mut written = Vec::new();
    let mut marked = Publishing::new(mws);
    for (local, si) in own {
        let st = &plan.stages[*si];
        if st.is_matrix() {
            continue;
        }
        let Some(rec) = &exec.results[st.instances.start].record else {
            continue;
        };
        written.extend(publish_stage(
            mws,
            local,
            st.kind.outputs(),
            &rec.outputs,
            store,
            &mut marked,
        )?);
    }
    marked.done()?;
    Ok(written)
}
