//! `pipeline run`: lock the workspace, execute what is out of date, then write the lock,
//! publish `results/` and save the run record.

use crate::base::canonical::Digest;
use crate::base::clock::unix_ms;
use crate::base::events::EventSink;
use crate::base::timing::Phases;
use crate::exec::Status;
use crate::exec::executor::{ExecutorChoice, Interrupt};
use crate::exec::probe::hash_file_inputs;
use crate::exec::runner::{Execution, Schedule, execute};
use crate::kind::registry::Registry;
use crate::ops::transfer::{TransferReport, push_computed};
use crate::plan::{Plan, PlanOptions};
use crate::record::experiment::{ExperimentMeta, RunState};
use crate::record::lock::build_lock;
use crate::record::metrics::StageMetrics;
use crate::record::publish::{corrupt_to_publish, publish};
use crate::record::run_record::{RecordEvent, RecordInstance, RunRecord};
use crate::record::run_record::{record_instances, save_record};
use crate::remote::Remote;
use crate::remote::config::{OpenRemote, RemoteRequest};
use crate::remote::read_through::{ReadThrough, ReadThroughReport};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::lock::Lock;
use crate::store::locked::LockedResults;
use crate::store::locks::{read_lock, write_lock};
use crate::store::workspace::Workspace;
use crate::store::wslock::lock_workspace;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stages to build (with what they need); empty = all.
    pub targets: Vec<String>,
    /// Stages to execute even if cached.
    pub force: Vec<String>,
    /// Worker threads (at least 1) of the local executor.
    pub jobs: usize,
    /// Where instances execute: here (`jobs` threads) or on a SLURM cluster.
    pub executor: ExecutorChoice,
    /// Set by a signal handler to stop the run in an orderly way (see [`Interrupt`]).
    pub interrupt: Interrupt,
    /// A remote cache to read through: a local miss is looked up there before it executes.
    pub remote: Option<Remote>,
    /// With `remote`: upload what this run computed (write-through).
    pub push: bool,
    /// The request as [`crate::record::noop::request`] made it: a run that turns out a no-op
    /// writes its no-op record for it. None: no record is written. [`run_pipeline`] sets
    /// it when the run may be one ([`crate::ops::noop::run_request`]).
    pub noop: Option<crate::record::noop::Request>,
    /// The report need not list instances, events and metrics (the CLI's summary line): a
    /// run replayed from its no-op record then leaves them empty and decodes no run record
    /// (a planned run fills them anyway).
    pub summary_only: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    pub instance: String,
    pub message: String,
}

/// What `run` did, for people and `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub ok: bool,
    /// The experiment this run wrote (None: the baseline).
    pub experiment: Option<String>,
    pub executed: usize,
    pub cached: usize,
    pub failed: usize,
    pub skipped: usize,
    pub failures: Vec<Failure>,
    pub notes: Vec<String>,
    pub lock_changed: bool,
    /// Stopped by Ctrl-C (SIGINT/SIGTERM): what had not finished was not run.
    pub interrupted: bool,
    /// Paths of results/ files written (relative to the workspace, or to the experiment's
    /// directory).
    pub published: Vec<String>,
    /// The metrics of the pipeline's stages that completed, by stage.
    pub metrics: StageMetrics,
    pub instances: Vec<RecordInstance>,
    /// Every event of the run, in order (the same stream the progress display saw).
    pub events: Vec<RecordEvent>,
    pub duration_ms: f64,
    /// What the remote did (`run --remote`), if there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteRunReport>,
    /// The file to read first (see [`summary_file`]), for the summary line people see.
    #[serde(skip)]
    pub report_file: Option<std::path::PathBuf>,
}

/// Read-through and write-through of one run.
#[derive(Debug, Clone, Serialize)]
pub struct RemoteRunReport {
    #[serde(flatten)]
    pub read: ReadThroughReport,
    /// The write-through upload (`--push`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pushed: Option<TransferReport>,
}

/// What `pipeline run` is asked, before the pipeline file is read.
#[derive(Debug, Clone, Default)]
pub struct RunRequest {
    /// The overrides to plan with (`--set`, or an experiment's recorded ones).
    pub overrides: Vec<String>,
    /// What the plan may accept.
    pub plan: PlanOptions,
    /// Which remote to read through.
    pub remote: RemoteRequest,
    /// How to run; its `remote` and `noop` are filled in by [`run_pipeline`].
    pub options: RunOptions,
}

/// What [`run_pipeline`] did.
pub struct RunOutcome<'r> {
    pub report: RunReport,
    /// The plan the run executed (None: the run was replayed from its no-op record, without
    /// planning). Handed back so that the caller chooses when to free it: a process about to
    /// end need not free the plan of thousands of instances.
    pub plan: Option<Plan<'r>>,
    /// What the run built and no longer needs (None: replayed), handed back for the same
    /// reason as the plan.
    pub spent: Option<Spent>,
}

/// What a planned run built and no longer needs once its report is made: every instance's
/// result and lock record, the new lock, what the old lock recorded per key, the file
/// inputs' digests and the store's caches. Dropping it frees them; a process about to end
/// need not (for 200 instances, about 4 % of a late param's instructions).
pub struct Spent {
    _exec: Execution,
    _lock: Lock,
    _locked: Option<LockedResults>,
    _files: HashMap<PathBuf, Digest>,
    _store: Store,
    _record: RunRecord,
}

/// `pipeline run` from the pipeline file of `ws`: a rerun of the baseline with nothing to
/// do is replayed from its no-op record, without planning, when every fact it rested on
/// still holds ([`crate::ops::noop`], the one place that decides it); otherwise the file is
/// planned with the request's overrides, the remote is chosen and opened (`open`), and the
/// plan is [`run`].
pub fn run_pipeline<'r>(
    ws: &Workspace,
    reg: &'r Registry,
    req: RunRequest,
    open: OpenRemote,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Result<RunOutcome<'r>, EngineError> {
    crate::ops::pending::settle(ws, reg, req.plan, notice)?;
    let noop = crate::ops::noop::run_request(reg, ws, &req);
    if let Some(noop) = noop
        && let Some(replayed) = crate::ops::noop::replay(
            ws,
            noop,
            req.options.jobs,
            req.options.summary_only,
            sink,
            notice,
        )
    {
        return Ok(RunOutcome {
            report: replayed?,
            plan: None,
            spent: None,
        });
    }
    // Not replayed: from here on a signal must stop the run in an orderly way.
    req.options.interrupt.arm();
    let mut phases = Phases::start();
    let plan = crate::plan::load(&ws.pipeline_file, reg, &req.overrides, req.plan)?;
    phases.mark("plan");
    let mut opts = req.options;
    opts.remote = req.remote.open(&ws.dir, &plan.remotes, open)?;
    if opts.push && opts.remote.is_none() {
        return Err(EngineError::Usage(
            "--push needs a remote: --remote URL|NAME, PIPELINE_REMOTE, or a default under \
             `remotes:`"
                .into(),
        ));
    }
    opts.noop = noop;
    let (report, spent) = run_keeping(ws, &plan, &opts, sink, notice)?;
    Ok(RunOutcome {
        report,
        plan: Some(plan),
        spent: Some(spent),
    })
}

/// Refuses to run a plan whose pipeline file changed between planning and taking the
/// workspace lock (an `exp promote` that held the lock rewrote it): the run would write a
/// lock and `results/` for the file as it was.
fn unchanged_while_waiting(ws: &Workspace, plan: &Plan) -> Result<(), EngineError> {
    match std::fs::read_to_string(&ws.pipeline_file) {
        Ok(now) if now != plan.text && ws.pipeline_file_name() == plan.file => {
            Err(EngineError::Failed(format!(
                "{} changed while this run waited for the workspace lock (another command                  rewrote it, e.g. `pipeline exp promote`); nothing was run: run again to run                  the file as it is now",
                plan.file
            )))
        }
        _ => Ok(()),
    }
}

/// Runs the pipeline in its workspace (the baseline's, or an experiment's view of it: then
/// the lock, results and run record are the experiment's, and `experiment.yaml` and
/// `metrics.json` are written too). `notice` receives human notices (waiting for the
/// workspace lock, corrupt objects found).
pub fn run(
    ws: &Workspace,
    plan: &Plan,
    opts: &RunOptions,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Result<RunReport, EngineError> {
    run_keeping(ws, plan, opts, sink, notice).map(|(report, _)| report)
}

/// [`run`], handing back what it built besides the report (see [`Spent`]).
fn run_keeping(
    ws: &Workspace,
    plan: &Plan,
    opts: &RunOptions,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Result<(RunReport, Spent), EngineError> {
    let t0 = Instant::now();
    let mut phases = Phases::start();
    let started_unix_ms = unix_ms();
    let targets = plan
        .resolve_targets(&opts.targets)
        .map_err(EngineError::Usage)?;
    let force = plan
        .resolve_targets(&opts.force)
        .map_err(EngineError::Usage)?;
    let stages = plan.closure(&targets);
    let warnings = crate::ops::secrets::secret_env_warnings(plan, &stages);
    for w in &warnings {
        notice(w);
    }
    if let Some(name) = &ws.experiment {
        crate::record::experiment::check_reuse(ws, name, &plan.overrides)?;
    }

    ws.check_results_owner().map_err(EngineError::Usage)?;
    let _lock = lock_workspace(ws, notice)?;
    unchanged_while_waiting(ws, plan)?;
    let store = Store::open(&ws.store_dir);
    store.clear_tmp();
    before_execution(plan, &stages, opts, &store, notice)?;
    phases.mark("open");
    let files = hash_file_inputs(plan, &store, &stages).map_err(EngineError::Input)?;
    phases.mark("hash file inputs");
    let read_through = opts.remote.clone().map(ReadThrough::new);
    let locked = locked_results(ws, &store, opts.remote.as_ref(), notice);
    let session = Session {
        plan,
        store: &store,
        files: &files,
        stages: &stages,
        opts,
        read_through: read_through.as_ref(),
        locked: locked.as_ref(),
    };
    let (exec, corrupt) = session.execute_to_publish(ws, &force, sink, notice, &mut phases);
    phases.mark("check published");
    let lock = new_lock(ws, plan, &exec, &store, notice, &mut phases)?;
    let remote_report = session.remote_report(&exec, &lock, notice);
    let lock_changed = write_lock(&ws.lock_file, &lock)?;
    phases.mark("write lock");
    let published = publish(ws, plan, &exec, &store)?;
    phases.mark("publish");
    let (failures, skipped) = failures(plan, &exec, |_| true);
    let ok = failures.is_empty() && skipped == 0;
    let metrics = plan_metrics(plan, &exec, |st| st.group.is_none());
    if let Some(name) = &ws.experiment {
        write_experiment(ws, name, plan, opts, ok, &lock, &targets, &metrics)?;
    }
    let timing = (started_unix_ms, t0.elapsed().as_secs_f64() * 1000.0);
    let mut record = run_record(plan, opts, &exec, &store, ok, timing, metrics.clone());
    if let Some(r) = remote_report
        .as_ref()
        .filter(|r| !r.read.unlocked.is_empty())
    {
        record
            .from_remotes
            .insert(r.read.url.clone(), r.read.unlocked.clone());
    }
    phases.mark("build record");
    let record_json = save_record(&store, &ws.record_file, &record)?;
    phases.mark("save record");
    let report_file = summary_file(ws, plan, &exec, ok);
    // A run that warned (an `env:` name that looks like a secret) is not replayed from a
    // no-op record, which would say nothing: the next run plans and warns again.
    let noop = ok
        && corrupt.is_empty()
        && !lock_changed
        && published.is_empty()
        && warnings.is_empty()
        && is_noop(ws, &force, opts, &exec);
    if let (Some(req), true) = (opts.noop, noop) {
        let saved = (&record, record_json.as_slice(), report_file.as_deref());
        session.save_noop(ws, &exec, req, saved, notice);
    }
    phases.mark("save no-op record");
    store.save_stat_cache()?;
    phases.mark("save stat cache");
    let instances = std::mem::take(&mut record.instances);
    let events = std::mem::take(&mut record.events);
    let report = RunReport {
        ok,
        experiment: ws.experiment.clone(),
        executed: exec.count(|s| *s == Status::Executed),
        cached: exec.count(|s| *s == Status::Cached),
        failed: failures.len(),
        skipped,
        failures,
        notes: exec.notes.clone(),
        lock_changed,
        interrupted: exec.interrupted,
        published,
        metrics,
        instances,
        events,
        duration_ms: timing.1,
        remote: remote_report,
        report_file,
    };
    // The workspace lock is released here, as before; the rest is the caller's to free.
    drop(_lock);
    let spent = Spent {
        _exec: exec,
        _lock: lock,
        _locked: locked,
        _files: files,
        _store: store,
        _record: record,
    };
    Ok((report, spent))
}

/// What every run and sweep does once it holds the workspace lock, before hashing inputs: a
/// local run refuses a stage that asks for more CPUs than `-j` gives (exit 2, nothing
/// written), and SLURM jobs that a killed coordinator left behind are cancelled, whatever
/// the executor (see [`crate::exec::slurm::cancel_orphans`]).
pub(super) fn before_execution(
    plan: &Plan,
    stages: &[usize],
    opts: &RunOptions,
    store: &Store,
    notice: &mut dyn FnMut(&str),
) -> Result<(), EngineError> {
    if opts.executor == ExecutorChoice::Local {
        crate::exec::local::check_cpus(plan, stages, opts.jobs).map_err(EngineError::Usage)?;
    }
    for note in crate::exec::slurm::cancel_orphans(&store.root().join("slurm")) {
        notice(&note);
    }
    Ok(())
}

/// What one run (or sweep run) executes against: the plan and the stages of it the run
/// needs, the store, the file inputs' digests, the options and the remote read through.
pub(super) struct Session<'a> {
    pub plan: &'a Plan<'a>,
    pub store: &'a Store,
    pub files: &'a HashMap<PathBuf, Digest>,
    pub stages: &'a [usize],
    pub opts: &'a RunOptions,
    pub read_through: Option<&'a ReadThrough>,
    /// What the workspace's lock records per key (see [`locked_results`]).
    pub locked: Option<&'a LockedResults>,
}

impl Session<'_> {
    /// Executes the stages; if a corrupt input object was found on read (and quarantined),
    /// one more pass finds it missing, recomputes its producer and then the stages that
    /// failed on it. Events are numbered from `first_seq`; the notes are also `notice`d.
    pub(super) fn execute(
        &self,
        force: &[usize],
        first_seq: u64,
        sink: &mut dyn EventSink,
        notice: &mut dyn FnMut(&str),
    ) -> Execution {
        let schedule = Schedule {
            stages: self.stages,
            force,
            jobs: self.opts.jobs.max(1),
            first_seq,
            executor: &self.opts.executor,
            interrupt: &self.opts.interrupt,
            read_through: self.read_through,
            locked: self.locked,
        };
        let mut exec = execute(self.plan, self.store, self.files, &schedule, sink);
        if exec.corrupt_inputs > 0 && !exec.interrupted {
            notice(&format!(
                "{} stage(s) found a corrupt input object; recomputing it",
                exec.corrupt_inputs
            ));
            let next_seq = first_seq + exec.events.len() as u64;
            let again = Schedule {
                force: &[],
                first_seq: next_seq,
                ..schedule
            };
            let second = execute(self.plan, self.store, self.files, &again, sink);
            exec = concat(exec, second);
        }
        if let Some(rt) = self.read_through {
            exec.notes.append(&mut rt.take_notes());
        }
        for n in &exec.notes {
            notice(n);
        }
        exec
    }

    /// [`Session::execute`], then a check of the cached outputs a publish would read: a
    /// cached output whose results/ copy is gone is read only to publish it, after the run,
    /// so a corrupt one (quarantined by the check) is recomputed in this run rather than
    /// failing the publish. Returns the execution and the corrupt outputs found.
    fn execute_to_publish(
        &self,
        ws: &Workspace,
        force: &[usize],
        sink: &mut dyn EventSink,
        notice: &mut dyn FnMut(&str),
        phases: &mut Phases,
    ) -> (Execution, Vec<String>) {
        let exec = self.execute(force, 0, sink, notice);
        phases.mark("execute");
        let corrupt = if exec.interrupted {
            Vec::new()
        } else {
            corrupt_to_publish(ws, self.plan, &exec, self.store)
        };
        if corrupt.is_empty() {
            return (exec, corrupt);
        }
        notice(&format!(
            "{} was corrupt in the store (moved to {}); recomputing",
            corrupt.join(", "),
            ws.store_dir.join("corrupt").display()
        ));
        let first_seq = exec.events.len() as u64;
        let again = self.execute(&[], first_seq, sink, notice);
        (concat(exec, again), corrupt)
    }

    /// What the remote did: the read-through and, with `--push`, the write-through of what
    /// this run computed (whose shortfalls are `notice`d).
    fn remote_report(
        &self,
        exec: &Execution,
        lock: &Lock,
        notice: &mut dyn FnMut(&str),
    ) -> Option<RemoteRunReport> {
        let (Some(remote), Some(rt)) = (&self.opts.remote, self.read_through) else {
            return None;
        };
        let pushed = self
            .opts
            .push
            .then(|| write_through(self.plan, exec, lock, self.store, remote));
        if let Some(p) = &pushed {
            for line in write_through_notices(p) {
                notice(&line);
            }
        }
        Some(RemoteRunReport {
            read: rt.report(),
            pushed,
        })
    }

    /// Writes the no-op record of a run that changed nothing (only the next rerun's speed
    /// depends on it, so a failure is a notice).
    fn save_noop(
        &self,
        ws: &Workspace,
        exec: &Execution,
        req: crate::record::noop::Request,
        (record, record_json, report_file): (&RunRecord, &[u8], Option<&std::path::Path>),
        notice: &mut dyn FnMut(&str),
    ) {
        let seen = crate::record::noop::Seen {
            ws,
            plan: self.plan,
            results: &exec.results,
            files: self.files,
            store: self.store,
        };
        if let Err(e) = crate::record::noop::save_run(
            &seen,
            req,
            (record, &exec.events),
            record_json,
            report_file,
        ) {
            notice(&format!("could not write the no-op record: {e}"));
        }
    }
}

/// What the workspace's lock records per cache key, the lock that cache entries must agree
/// with (the lock wins, a cache proposes). Items and group objects missing locally (a fresh
/// clone) are fetched from the remote, re-hashed like any object; keys whose objects stay
/// unreadable are unknown (noticed once). None without a readable lock.
pub(super) fn locked_results(
    ws: &Workspace,
    store: &Store,
    remote: Option<&crate::remote::Remote>,
    notice: &mut dyn FnMut(&str),
) -> Option<LockedResults> {
    let lock = crate::store::locks::read_lock(ws, &mut |_| {})?;
    let file = ws
        .lock_file
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let locked = LockedResults::new(&file, &lock, &mut |d| {
        if let (Err(_), Some(r)) = (store.get(d), remote) {
            let _ = crate::remote::fetch_object(r.cache(), store, d);
        }
        store.get(d).map_err(|e| e.to_string())
    });
    if !locked.unresolved.is_empty() {
        notice(&format!(
            "{} of {file}'s items objects cannot be read ({}); cache entries for the keys they \
             name are accepted unchecked",
            locked.unresolved.len(),
            locked.unresolved[0]
        ));
    }
    Some(locked)
}

/// Two executions of one run, one after the other: the second's results, both's events and
/// notes in order.
fn concat(mut first: Execution, mut second: Execution) -> Execution {
    let mut events = std::mem::take(&mut first.events);
    events.append(&mut second.events);
    second.events = events;
    let mut notes = std::mem::take(&mut first.notes);
    notes.append(&mut second.notes);
    second.notes = notes;
    second
}

/// The lock this run leaves. The old lock only supplies the blocks of stages this run did
/// not complete; when it completed them all (every no-op rerun), it is not even parsed.
fn new_lock(
    ws: &Workspace,
    plan: &Plan,
    exec: &Execution,
    store: &Store,
    notice: &mut dyn FnMut(&str),
    phases: &mut Phases,
) -> Result<Lock, EngineError> {
    let incomplete = exec.results.iter().any(|r| r.record.is_none());
    let old_lock = if incomplete {
        read_lock(ws, notice)
    } else {
        None
    };
    phases.mark("read lock");
    let lock = build_lock(plan, exec, old_lock.as_ref(), store)?;
    phases.mark("build lock");
    Ok(lock)
}

/// An experiment's `experiment.yaml` and `metrics.json` after its run.
#[allow(clippy::too_many_arguments)]
fn write_experiment(
    ws: &Workspace,
    name: &str,
    plan: &Plan,
    opts: &RunOptions,
    ok: bool,
    lock: &Lock,
    targets: &[usize],
    metrics: &StageMetrics,
) -> Result<(), EngineError> {
    let meta = ExperimentMeta {
        name: name.to_string(),
        pipeline: ws.pipeline_file_name(),
        overrides: plan.overrides.clone(),
        targets: opts.targets.clone(),
        sweep: None,
        point: None,
        state: run_state(ok, plan, lock, targets),
    };
    crate::record::experiment::write(ws, &meta, metrics)
}

/// The run record; `timing` is the start (ms since the epoch) and the duration (ms).
fn run_record(
    plan: &Plan,
    opts: &RunOptions,
    exec: &Execution,
    store: &Store,
    ok: bool,
    timing: (u64, f64),
    stage_metrics: StageMetrics,
) -> RunRecord {
    RunRecord {
        tool: format!("pipeline-engine {}", env!("CARGO_PKG_VERSION")),
        pipeline_file: plan.file.clone(),
        pipeline_yaml: plan.text.clone(),
        overrides: plan.overrides.clone(),
        targets: opts.targets.clone(),
        forced: opts.force.clone(),
        jobs: opts.jobs.max(1),
        ok,
        started_unix_ms: timing.0,
        duration_ms: timing.1,
        events: exec.events.iter().map(RecordEvent::from).collect(),
        instances: record_instances(plan, exec, store),
        from_remotes: BTreeMap::new(),
        stage_metrics,
    }
}

/// Whether a clean run that wrote nothing may stand for the next identical request: the
/// baseline, nothing forced, executed locally without a remote, not interrupted, nothing
/// to say and nothing executed.
fn is_noop(ws: &Workspace, force: &[usize], opts: &RunOptions, exec: &Execution) -> bool {
    ws.experiment.is_none()
        && force.is_empty()
        && matches!(opts.executor, ExecutorChoice::Local)
        && opts.remote.is_none()
        && !exec.interrupted
        && exec.notes.is_empty()
        && exec.count(|s| *s == Status::Executed) == 0
}

/// The file to read first after a run: the published Markdown output of the pipeline's last
/// declared sink that has one (a plain stage of its own that no other stage reads, such as a
/// report that reads everything), when the run was clean, completed that stage and the file
/// is in results/.
fn summary_file(
    ws: &Workspace,
    plan: &Plan,
    exec: &Execution,
    ok: bool,
) -> Option<std::path::PathBuf> {
    if !ok {
        return None;
    }
    let read: std::collections::BTreeSet<usize> = plan
        .stages
        .iter()
        .flat_map(|s| s.deps.iter().copied())
        .collect();
    let (st, file) = plan
        .stages
        .iter()
        .enumerate()
        .rev()
        .filter(|(i, s)| !s.is_matrix() && s.group.is_none() && !read.contains(i))
        .find_map(|(_, s)| {
            let o = s
                .kind
                .outputs()
                .iter()
                .find(|o| o.publish && o.file.ends_with(".md"))?;
            Some((s, o.file))
        })?;
    let completed = st
        .instances
        .clone()
        .any(|i| matches!(exec.results[i].status, Status::Executed | Status::Cached));
    completed
        .then(|| ws.result_path(&st.name, file))
        .flatten()
        .filter(|p| p.is_file())
}

/// The failed instances among those `keep` selects (by plan index), and how many were
/// skipped.
pub(super) fn failures(
    plan: &Plan,
    exec: &Execution,
    keep: impl Fn(usize) -> bool,
) -> (Vec<Failure>, usize) {
    let mut out = Vec::new();
    let mut skipped = 0;
    for (i, (inst, r)) in plan.instances.iter().zip(&exec.results).enumerate() {
        if !keep(i) {
            continue;
        }
        match &r.status {
            Status::Failed(m) => out.push(Failure {
                instance: inst.label.clone(),
                message: m.clone(),
            }),
            Status::Skipped(_) => skipped += 1,
            _ => {}
        }
    }
    (out, skipped)
}

/// The metrics of the stages `keep` selects that completed in this run, by stage name.
fn plan_metrics(
    plan: &Plan,
    exec: &Execution,
    keep: impl Fn(&crate::plan::PlanStage) -> bool,
) -> StageMetrics {
    let mut out = StageMetrics::new();
    for st in plan.stages.iter().filter(|s| keep(s)) {
        let rs: Vec<&BTreeMap<String, f64>> = st
            .instances
            .clone()
            .filter(|&i| matches!(exec.results[i].status, Status::Executed | Status::Cached))
            .map(|i| &exec.results[i].metrics)
            .collect();
        if rs.len() == st.instances.len() {
            out.insert(
                st.local_name().to_string(),
                crate::record::metrics::summarise(&rs, st.is_matrix()),
            );
        }
    }
    out
}

/// `done` if the run was clean and the lock holds every stage of `targets`' closure,
/// `failed` if anything failed or was skipped, `partial` otherwise.
fn run_state(ok: bool, plan: &Plan, lock: &Lock, targets: &[usize]) -> RunState {
    if !ok {
        return RunState::Failed;
    }
    let all = plan
        .closure(targets)
        .into_iter()
        .filter(|&s| plan.stages[s].group.is_none())
        .all(|s| lock.stage(&plan.stages[s].name).is_some());
    if all {
        RunState::Done
    } else {
        RunState::Partial
    }
}

/// Uploads the outputs and run-cache entries of the instances this run executed, and the
/// new lock's items objects, to the remote.
fn write_through(
    plan: &Plan,
    exec: &Execution,
    lock: &Lock,
    store: &Store,
    remote: &Remote,
) -> TransferReport {
    let computed: Vec<_> = plan
        .instances
        .iter()
        .zip(&exec.results)
        .filter(|(_, r)| r.status == Status::Executed)
        .filter_map(|(i, r)| {
            r.record
                .as_ref()
                .map(|rec| (rec.key, i.label.clone(), rec.outputs.clone()))
        })
        .collect();
    let items: Vec<Digest> = lock.stages.iter().filter_map(|(_, s)| s.items).collect();
    push_computed(store, remote.cache(), &computed, &items)
}

/// What people should hear about a write-through that did not finish.
fn write_through_notices(p: &TransferReport) -> Vec<String> {
    if p.complete {
        return Vec::new();
    }
    let mut out: Vec<String> = p.problems.clone();
    let done = format!(
        "--push uploaded {} of {} objects and {} of {} run-cache entries to {}",
        p.objects.transferred, p.objects.total, p.entries.transferred, p.entries.total, p.remote
    );
    out.push(match &p.unavailable {
        Some(why) if p.forbidden => format!("{done}: the remote refused ({why})"),
        Some(why) => {
            format!("{done}: it stopped answering ({why}); `pipeline push` uploads the rest")
        }
        None => format!("{done}; `pipeline push` uploads the rest"),
    });
    out
}
