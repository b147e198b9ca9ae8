//! The scheduler: executes the out-of-date instances of a plan through an executor (N worker
//! threads, the coordinating thread itself at `-j 1`, or SLURM jobs: see
//! [`crate::exec::executor`]) and reuses cached results for the rest.
//!
//! The coordinating thread walks stages in topological order as their dependencies finish,
//! computes each instance's cache key from its input digests (so an upstream output that
//! comes out byte-identical stops re-execution downstream), restores run-cache hits and
//! hands the rest to the executor. What a stage computes depends only on its key, never on
//! `-j`, the executor or timing; events are emitted as things happen.

use super::executor::{ExecContext, Executor, ExecutorChoice, Interrupt, ItemRef, Job, Update};
use super::local::{InlineExecutor, LocalExecutor};
use super::probe::{CacheProbe, probe_stage};
use super::slurm::SlurmExecutor;
use super::{InstanceResult, Status};
use crate::base::canonical::Digest;
use crate::base::events::{EventKind, EventSink, RunEvent};
use crate::plan::{Plan, Source};
use crate::remote::read_through::ReadThrough;
use crate::store::Store;
use crate::store::lock::InstanceRecord;
use crate::store::locked::LockedResults;
use crate::store::runs::RunEntry;
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::path::PathBuf;

/// The outcome of [`execute`].
pub struct Execution {
    /// Indexed like `plan.instances`.
    pub results: Vec<InstanceResult>,
    /// Things people should know (corrupt objects found and recomputed, ...).
    pub notes: Vec<String>,
    pub events: Vec<RunEvent>,
    /// Instances that failed because an input object turned out corrupt when read (it was
    /// quarantined, so running again recomputes it).
    pub corrupt_inputs: usize,
    /// The run was interrupted (Ctrl-C); what did not finish is `Skipped`.
    pub interrupted: bool,
}

impl Execution {
    pub fn count(&self, f: impl Fn(&Status) -> bool) -> usize {
        self.results.iter().filter(|r| f(&r.status)).count()
    }
}

/// Numbers events and forwards them to the sink, keeping a copy for the run record.
struct Emitter<'s> {
    sink: &'s mut dyn EventSink,
    first_seq: u64,
    events: Vec<RunEvent>,
    /// While the walk drives the executor: the first event not yet given to the sink. Events
    /// are given to it together ([`Emitter::flush`]) before anything can take time (a wait
    /// that may run or block, a stage's probe, the end of the walk), in the same order, so
    /// the event log writes an instance's `finished` line and the next one's `started` line
    /// in one write, not two.
    held: Option<usize>,
}

impl<'s> Emitter<'s> {
    fn new(sink: &'s mut dyn EventSink, first_seq: u64) -> Self {
        Emitter {
            sink,
            first_seq,
            events: Vec::new(),
            held: None,
        }
    }
    fn emit(
        &mut self,
        plan: &Plan,
        inst: usize,
        kind: EventKind,
        duration_ms: Option<f64>,
        message: Option<String>,
        metrics: BTreeMap<String, f64>,
    ) {
        let e = RunEvent {
            duration_ms,
            message,
            metrics,
            ..self.next(plan, inst, kind)
        };
        if self.held.is_none() {
            self.sink.event(&e);
        }
        self.events.push(e);
    }

    /// From now on events are kept for [`Emitter::flush`] instead of given to the sink one
    /// by one.
    fn hold(&mut self) {
        self.flush();
        self.held = Some(self.events.len());
    }

    /// Gives the sink every event held since the last flush, together, and keeps holding.
    fn flush(&mut self) {
        if let Some(first) = self.held
            && first < self.events.len()
        {
            self.sink.events(&self.events[first..]);
            self.held = Some(self.events.len());
        }
    }

    /// Flushes and stops holding.
    fn release(&mut self) {
        self.flush();
        self.held = None;
    }

    /// The next event of `inst`, numbered, without details.
    fn next(&self, plan: &Plan, inst: usize, kind: EventKind) -> RunEvent {
        let i = &plan.instances[inst];
        RunEvent {
            seq: self.first_seq + self.events.len() as u64,
            stage: plan.stages[i.stage].name.clone(),
            instance: i.label.clone(),
            kind,
            duration_ms: None,
            message: None,
            metrics: BTreeMap::new(),
        }
    }

    /// An event without details for each of `insts`, given to the sink together (the event
    /// log writes them in one write, not one per instance).
    fn emit_all(&mut self, plan: &Plan, insts: impl Iterator<Item = usize>, kind: EventKind) {
        let first = self.events.len();
        for i in insts {
            let e = self.next(plan, i, kind);
            self.events.push(e);
        }
        if self.held.is_none() {
            self.sink.events(&self.events[first..]);
        }
    }
}

/// What to execute and how.
#[derive(Debug, Clone, Copy)]
pub struct Schedule<'a> {
    /// A dependency-closed set of stage indices.
    pub stages: &'a [usize],
    /// Stages whose instances execute even when cached.
    pub force: &'a [usize],
    /// Worker threads (at least 1 is used).
    pub jobs: usize,
    /// Sequence number of the first event.
    pub first_seq: u64,
    /// Where instances execute (`jobs` threads here, or a cluster).
    pub executor: &'a ExecutorChoice,
    /// Checked between waits: when requested, outstanding work is cancelled and the
    /// instances not finished are reported as not run.
    pub interrupt: &'a Interrupt,
    /// Look local cache misses up on a remote before executing them (`run --remote`).
    pub read_through: Option<&'a ReadThrough>,
    /// What the lock records per key: a cache entry (local or remote) that contradicts it
    /// is refused and the instance computed.
    pub locked: Option<&'a LockedResults>,
}

/// Runs the instances of `stages` (a dependency-closed set) with `jobs` workers; instances of
/// `force` stages execute even when cached. Events are numbered from `first_seq`.
pub fn execute(
    plan: &Plan,
    store: &Store,
    files: &HashMap<PathBuf, Digest>,
    schedule: &Schedule<'_>,
    sink: &mut dyn EventSink,
) -> Execution {
    let mut walk = Walk::new(plan, store, files, *schedule, sink);
    walk.emit_planned();
    let corrupt = std::sync::atomic::AtomicUsize::new(0);
    let ctx = ExecContext {
        plan,
        store,
        files,
        corrupt: &corrupt,
    };
    let workers = walk.workers();
    std::thread::scope(|scope| {
        let mut exec: Box<dyn Executor + '_> = match schedule.executor {
            ExecutorChoice::Local if workers == 1 => Box::new(InlineExecutor::new(ctx)),
            ExecutorChoice::Local => Box::new(LocalExecutor::start(scope, workers, ctx)),
            ExecutorChoice::Slurm(o) => {
                Box::new(SlurmExecutor::new(ctx, (**o).clone(), schedule.interrupt))
            }
        };
        walk.drive(exec.as_mut());
        walk.notes.extend(exec.take_notes());
    });
    if walk.interrupted {
        walk.skip_unfinished();
    }
    Execution {
        results: walk.results,
        notes: walk.notes,
        events: walk.emitter.events,
        corrupt_inputs: corrupt.load(std::sync::atomic::Ordering::Relaxed),
        interrupted: walk.interrupted,
    }
}

/// The coordinator's walk over the plan: stages start as their dependencies complete, each
/// instance is restored from the cache or handed to the executor, and what the executor
/// reports completes instances and stages in turn.
struct Walk<'p, 's> {
    plan: &'p Plan<'p>,
    store: &'p Store,
    files: &'p HashMap<PathBuf, Digest>,
    schedule: Schedule<'p>,
    emitter: Emitter<'s>,
    results: Vec<InstanceResult>,
    notes: Vec<String>,
    interrupted: bool,
    /// Whether each stage is part of this run.
    in_run: Vec<bool>,
    /// The stages that read each stage.
    users: Vec<Vec<usize>>,
    /// Per stage: dependencies not yet complete, instances not yet done, and whether an
    /// instance of it failed or was skipped.
    waiting: Vec<usize>,
    left: Vec<usize>,
    broken: Vec<bool>,
    /// Stages whose dependencies are all complete, lowest index first.
    ready: BTreeSet<usize>,
    /// Instances handed to the executor and not reported done yet.
    running: usize,
    updates: VecDeque<Update>,
    /// The key and input digests of every instance handed to the executor.
    submitted: HashMap<usize, (Digest, BTreeMap<String, Digest>)>,
}

impl<'p, 's> Walk<'p, 's> {
    fn new(
        plan: &'p Plan<'p>,
        store: &'p Store,
        files: &'p HashMap<PathBuf, Digest>,
        schedule: Schedule<'p>,
        sink: &'s mut dyn EventSink,
    ) -> Self {
        let n_stages = plan.stages.len();
        let mut users: Vec<Vec<usize>> = vec![Vec::new(); n_stages];
        for (s, st) in plan.stages.iter().enumerate() {
            for &d in &st.deps {
                users[d].push(s);
            }
        }
        let waiting: Vec<usize> = plan.stages.iter().map(|st| st.deps.len()).collect();
        let ready = schedule
            .stages
            .iter()
            .copied()
            .filter(|&s| waiting[s] == 0)
            .collect();
        Walk {
            plan,
            store,
            files,
            emitter: Emitter::new(sink, schedule.first_seq),
            results: vec![InstanceResult::not_in_run(); plan.instances.len()],
            notes: Vec::new(),
            interrupted: false,
            in_run: (0..n_stages)
                .map(|s| schedule.stages.contains(&s))
                .collect(),
            users,
            waiting,
            left: plan.stages.iter().map(|st| st.instances.len()).collect(),
            broken: vec![false; n_stages],
            ready,
            running: 0,
            updates: VecDeque::new(),
            submitted: HashMap::new(),
            schedule,
        }
    }

    fn workers(&self) -> usize {
        self.schedule.jobs.max(1)
    }

    fn emit(
        &mut self,
        inst: usize,
        kind: EventKind,
        duration_ms: Option<f64>,
        message: Option<String>,
        metrics: BTreeMap<String, f64>,
    ) {
        self.emitter
            .emit(self.plan, inst, kind, duration_ms, message, metrics);
    }

    /// Every instance of the run is planned before anything starts.
    fn emit_planned(&mut self) {
        let plan = self.plan;
        let insts = self
            .schedule
            .stages
            .iter()
            .flat_map(|&s| plan.stages[s].instances.clone());
        self.emitter.emit_all(plan, insts, EventKind::Planned);
    }

    /// Starts ready stages and takes in what the executor reports until nothing runs (or,
    /// interrupted, until what was out is cancelled).
    fn drive(&mut self, exec: &mut dyn Executor) {
        self.emitter.hold();
        loop {
            while !self.interrupted
                && let Some(s) = self.ready.pop_first()
            {
                // A stage's probe can take a while (hashing its inputs): what happened
                // before it is given to the sink first.
                self.emitter.flush();
                self.start_stage(s, exec);
            }
            if self.running == 0 {
                break;
            }
            let Some(update) = self.updates.pop_front() else {
                if self.interrupted {
                    break;
                }
                if self.schedule.interrupt.is_requested() {
                    // Cancel what is out; keep what finished meanwhile; then stop.
                    self.emitter.flush();
                    self.interrupted = true;
                    self.updates.extend(exec.cancel());
                } else {
                    // Before a wait that may run an instance or block, the sink has every
                    // event so far; one that only reports the next instance started
                    // returns at once, and that event goes out with the ones before.
                    if !exec.next_wait_is_instant() {
                        self.emitter.flush();
                    }
                    self.updates.extend(exec.wait());
                }
                continue;
            };
            self.on_update(update);
        }
        self.emitter.release();
    }

    /// A stage whose dependencies are complete: each instance is skipped (a dependency
    /// failed), restored from the cache, or submitted, in instance order.
    fn start_stage(&mut self, s: usize, exec: &mut dyn Executor) {
        let plan = self.plan;
        let st = &plan.stages[s];
        let dead_dep = st
            .deps
            .iter()
            .find(|&&d| self.broken[d])
            .map(|&d| plan.stages[d].name.clone());
        let forced = self.schedule.force.contains(&s);
        let mut probes = match dead_dep {
            None => probe_stage(
                plan,
                s,
                self.store,
                self.files,
                &self.results,
                forced,
                self.workers(),
                self.schedule.read_through,
                self.schedule.locked,
            ),
            Some(_) => Vec::new(),
        }
        .into_iter();
        let mut batch = Vec::new();
        for i in st.instances.clone() {
            if let Some(dep) = &dead_dep {
                self.not_run(
                    i,
                    EventKind::Skipped,
                    format!("`{dep}` failed or was skipped"),
                );
                self.left[s] -= 1;
                continue;
            }
            let Some((inputs, key, probe)) = probes.next().flatten() else {
                // Cannot happen: every dependency is complete and not broken.
                self.not_run(i, EventKind::Failed, "inputs unavailable".to_string());
                self.left[s] -= 1;
                continue;
            };
            match probe {
                Some(CacheProbe::Hit(entry)) => {
                    self.restore(i, key, inputs, entry);
                    self.left[s] -= 1;
                    continue;
                }
                Some(CacheProbe::Damaged(what)) => self
                    .notes
                    .push(format!("{}: {what}; recomputing", plan.instances[i].label)),
                Some(CacheProbe::Miss) | None => {}
            }
            batch.push(Job {
                inst: i,
                key,
                objects: input_items(plan, i, &self.results),
            });
            self.submitted.insert(i, (key, inputs));
            self.running += 1;
        }
        // In instance order, so that workers pick them up deterministically.
        if !batch.is_empty() {
            exec.submit(batch);
        }
        if self.left[s] == 0 {
            self.complete(s);
        }
    }

    /// An instance that does not run: skipped (`Skipped`) or failed before it could start.
    fn not_run(&mut self, i: usize, kind: EventKind, why: String) {
        self.emit(i, kind, None, Some(why.clone()), BTreeMap::new());
        self.results[i].status = match kind {
            EventKind::Skipped => Status::Skipped(why),
            _ => Status::Failed(why),
        };
    }

    /// An instance whose result the run cache holds.
    fn restore(
        &mut self,
        i: usize,
        key: Digest,
        inputs: BTreeMap<String, Digest>,
        entry: RunEntry,
    ) {
        self.emit(i, EventKind::Cached, None, None, entry.metrics.clone());
        self.results[i] = InstanceResult {
            status: Status::Cached,
            record: Some(record(&self.plan.instances[i], key, inputs, entry.outputs)),
            metrics: entry.metrics,
            duration_ms: None,
            log: None,
        };
    }

    /// What the executor reports: an instance started, or finished (its outputs stored and
    /// its run-cache entry written) or failed.
    fn on_update(&mut self, update: Update) {
        let (i, r, ms) = match update {
            Update::Started(i, message) => {
                self.emit(i, EventKind::Started, None, message, BTreeMap::new());
                return;
            }
            Update::Done(i, r, ms) => (i, r, ms),
        };
        self.running -= 1;
        match r {
            Ok(p) => {
                self.emit(i, EventKind::Finished, Some(ms), None, p.metrics.clone());
                let (key, inputs) = self
                    .submitted
                    .remove(&i)
                    .unwrap_or_else(|| (Digest([0; 32]), BTreeMap::new()));
                self.results[i] = InstanceResult {
                    status: Status::Executed,
                    record: Some(record(&self.plan.instances[i], key, inputs, p.outputs)),
                    metrics: p.metrics,
                    duration_ms: Some(ms),
                    log: p.log,
                };
            }
            Err(message) => {
                self.emit(
                    i,
                    EventKind::Failed,
                    Some(ms),
                    Some(message.clone()),
                    BTreeMap::new(),
                );
                self.results[i].status = Status::Failed(message);
                self.results[i].duration_ms = Some(ms);
            }
        }
        let s = self.plan.instances[i].stage;
        self.left[s] -= 1;
        if self.left[s] == 0 {
            self.complete(s);
        }
    }

    /// Every instance of stage `s` is done: it is broken if one of them did not complete,
    /// and the stages of the run that read it have one dependency less to wait for.
    fn complete(&mut self, s: usize) {
        self.broken[s] = self.plan.stages[s]
            .instances
            .clone()
            .any(|i| !matches!(self.results[i].status, Status::Cached | Status::Executed));
        for &u in &self.users[s] {
            if self.in_run[u] {
                self.waiting[u] -= 1;
                if self.waiting[u] == 0 {
                    self.ready.insert(u);
                }
            }
        }
    }

    /// After an interrupt: everything of the run that did not finish, submitted or not,
    /// was not run.
    fn skip_unfinished(&mut self) {
        for &s in self.schedule.stages {
            for i in self.plan.stages[s].instances.clone() {
                if self.results[i].status == Status::NotInRun {
                    self.not_run(i, EventKind::Skipped, "the run was interrupted".to_string());
                }
            }
        }
    }
}

/// For each input of `inst`: where each item comes from, in order (sources in the order
/// written, a matrix stage's instances in matrix order).
fn input_items(
    plan: &Plan,
    inst: usize,
    results: &[InstanceResult],
) -> BTreeMap<String, Vec<ItemRef>> {
    let mut out = BTreeMap::new();
    for input in &plan.instances[inst].inputs {
        let mut items = Vec::new();
        for src in &input.sources {
            match src {
                Source::File { path, text } => {
                    items.push(ItemRef::File(path.clone(), text.clone()))
                }
                Source::Stage { stage, output } => {
                    items.extend(plan.stages[*stage].instances.clone().filter_map(|u| {
                        results[u]
                            .record
                            .as_ref()
                            .and_then(|r| r.outputs.get(output).copied())
                            .map(ItemRef::Object)
                    }))
                }
            }
        }
        out.insert(input.name.clone(), items);
    }
    out
}

fn record(
    inst: &crate::plan::Instance,
    key: Digest,
    inputs: BTreeMap<String, Digest>,
    outputs: BTreeMap<String, Digest>,
) -> InstanceRecord {
    InstanceRecord {
        label: inst.label.clone(),
        key,
        seed: inst.seed,
        params: inst.params.clone(),
        inputs,
        outputs,
    }
}
