//! The scheduler: executes the out-of-date instances of a plan through an executor (N worker
//! threads, or SLURM jobs: see [`crate::exec::executor`]) and reuses cached results for the rest.
//!
//! The coordinating thread walks stages in topological order as their dependencies finish,
//! computes each instance's cache key from its input digests (so an upstream output that
//! comes out byte-identical stops re-execution downstream), restores run-cache hits and
//! hands the rest to the executor. What a stage computes depends only on its key, never on
//! `-j`, the executor or timing; events are emitted as things happen.

use super::executor::{ExecContext, Executor, ExecutorChoice, Interrupt, ItemRef, Job, Update};
use super::local::LocalExecutor;
use super::probe::{CacheProbe, probe_stage};
use super::slurm::SlurmExecutor;
use super::{InstanceResult, Status};
use crate::base::canonical::Digest;
use crate::base::events::{EventKind, EventSink, RunEvent};
use crate::plan::{Plan, Source};
use crate::remote::read_through::ReadThrough;
use crate::store::Store;
use crate::store::lock::InstanceRecord;
use std::collections::{BTreeMap, BTreeSet, HashMap};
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
}

impl<'s> Emitter<'s> {
    fn new(sink: &'s mut dyn EventSink, first_seq: u64) -> Self {
        Emitter {
            sink,
            first_seq,
            events: Vec::new(),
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
        let i = &plan.instances[inst];
        let e = RunEvent {
            seq: self.first_seq + self.events.len() as u64,
            stage: plan.stages[i.stage].name.clone(),
            instance: i.label.clone(),
            kind,
            duration_ms,
            message,
            metrics,
        };
        self.sink.event(&e);
        self.events.push(e);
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
    let Schedule {
        stages,
        force,
        jobs,
        first_seq,
        executor,
        interrupt,
        read_through,
    } = *schedule;
    let mut emitter = Emitter::new(sink, first_seq);
    let emitter = &mut emitter;
    let n_inst = plan.instances.len();
    let mut results: Vec<InstanceResult> = vec![
        InstanceResult {
            status: Status::NotInRun,
            record: None,
            metrics: BTreeMap::new(),
            duration_ms: None,
            log: None,
        };
        n_inst
    ];
    let mut notes = Vec::new();
    let mut interrupted = false;
    let in_run: Vec<bool> = (0..plan.stages.len())
        .map(|s| stages.contains(&s))
        .collect();
    let mut users: Vec<Vec<usize>> = vec![Vec::new(); plan.stages.len()];
    for (s, st) in plan.stages.iter().enumerate() {
        for &d in &st.deps {
            users[d].push(s);
        }
    }
    let mut waiting: Vec<usize> = plan.stages.iter().map(|st| st.deps.len()).collect();
    let mut left: Vec<usize> = plan.stages.iter().map(|st| st.instances.len()).collect();
    let mut broken = vec![false; plan.stages.len()];
    let mut ready: BTreeSet<usize> = stages
        .iter()
        .copied()
        .filter(|&s| waiting[s] == 0)
        .collect();

    for &s in stages {
        for i in plan.stages[s].instances.clone() {
            emitter.emit(plan, i, EventKind::Planned, None, None, BTreeMap::new());
        }
    }

    let workers = jobs.max(1);
    let corrupt = std::sync::atomic::AtomicUsize::new(0);
    let ctx = ExecContext {
        plan,
        store,
        files,
        corrupt: &corrupt,
    };

    std::thread::scope(|scope| {
        let mut exec: Box<dyn Executor + '_> = match executor {
            ExecutorChoice::Local => Box::new(LocalExecutor::start(scope, workers, ctx)),
            ExecutorChoice::Slurm(o) => Box::new(SlurmExecutor::new(ctx, o.clone(), interrupt)),
        };
        let mut running = 0usize;
        let mut updates: std::collections::VecDeque<Update> = std::collections::VecDeque::new();
        let mut pending: BTreeMap<usize, Job> = BTreeMap::new();
        let mut meta: HashMap<usize, (Digest, BTreeMap<String, Digest>)> = HashMap::new();
        let complete = |s: usize, waiting: &mut Vec<usize>, ready: &mut BTreeSet<usize>| {
            for &u in &users[s] {
                if in_run[u] {
                    waiting[u] -= 1;
                    if waiting[u] == 0 {
                        ready.insert(u);
                    }
                }
            }
        };
        loop {
            while !interrupted && let Some(s) = ready.pop_first() {
                let st = &plan.stages[s];
                let dead_dep = st
                    .deps
                    .iter()
                    .find(|&&d| broken[d])
                    .map(|&d| plan.stages[d].name.clone());
                let forced = force.contains(&s);
                let mut probes = if dead_dep.is_none() {
                    probe_stage(
                        plan,
                        s,
                        store,
                        files,
                        &results,
                        forced,
                        workers,
                        read_through,
                    )
                } else {
                    Vec::new()
                }
                .into_iter();
                for i in st.instances.clone() {
                    if let Some(dep) = &dead_dep {
                        let why = format!("`{dep}` failed or was skipped");
                        emitter.emit(
                            plan,
                            i,
                            EventKind::Skipped,
                            None,
                            Some(why.clone()),
                            BTreeMap::new(),
                        );
                        results[i].status = Status::Skipped(why);
                        left[s] -= 1;
                        continue;
                    }
                    let Some((inputs, key, probe)) = probes.next().flatten() else {
                        // Cannot happen: every dependency is complete and not broken.
                        let why = "inputs unavailable".to_string();
                        emitter.emit(
                            plan,
                            i,
                            EventKind::Failed,
                            None,
                            Some(why.clone()),
                            BTreeMap::new(),
                        );
                        results[i].status = Status::Failed(why);
                        left[s] -= 1;
                        continue;
                    };
                    let inst = &plan.instances[i];
                    match probe {
                        Some(CacheProbe::Hit(entry)) => {
                            emitter.emit(
                                plan,
                                i,
                                EventKind::Cached,
                                None,
                                None,
                                entry.metrics.clone(),
                            );
                            results[i] = InstanceResult {
                                status: Status::Cached,
                                record: Some(record(inst, key, inputs, entry.outputs)),
                                metrics: entry.metrics,
                                duration_ms: None,
                                log: None,
                            };
                            left[s] -= 1;
                            continue;
                        }
                        Some(CacheProbe::Damaged(what)) => {
                            notes.push(format!("{}: {what}; recomputing", inst.label))
                        }
                        Some(CacheProbe::Miss) | None => {}
                    }
                    let objects = input_items(plan, i, &results);
                    meta.insert(i, (key, inputs));
                    pending.insert(
                        i,
                        Job {
                            inst: i,
                            key,
                            objects,
                        },
                    );
                    running += 1;
                }
                // In instance order, so that workers pick them up deterministically.
                let batch: Vec<Job> = std::mem::take(&mut pending).into_values().collect();
                if !batch.is_empty() {
                    exec.submit(batch);
                }
                if left[s] == 0 {
                    broken[s] = st
                        .instances
                        .clone()
                        .any(|i| !matches!(results[i].status, Status::Cached | Status::Executed));
                    complete(s, &mut waiting, &mut ready);
                }
            }
            if running == 0 {
                break;
            }
            let Some(update) = updates.pop_front() else {
                if interrupted {
                    break;
                }
                if interrupt.is_requested() {
                    // Cancel what is out; keep what finished meanwhile; then stop.
                    interrupted = true;
                    updates.extend(exec.cancel());
                } else {
                    updates.extend(exec.wait());
                }
                continue;
            };
            match update {
                Update::Started(i, message) => {
                    emitter.emit(plan, i, EventKind::Started, None, message, BTreeMap::new())
                }
                Update::Done(i, r, ms) => {
                    running -= 1;
                    let s = plan.instances[i].stage;
                    match r {
                        Ok(p) => {
                            emitter.emit(
                                plan,
                                i,
                                EventKind::Finished,
                                Some(ms),
                                None,
                                p.metrics.clone(),
                            );
                            let (key, inputs) = meta
                                .remove(&i)
                                .unwrap_or_else(|| (Digest([0; 32]), BTreeMap::new()));
                            results[i] = InstanceResult {
                                status: Status::Executed,
                                record: Some(record(&plan.instances[i], key, inputs, p.outputs)),
                                metrics: p.metrics,
                                duration_ms: Some(ms),
                                log: p.log,
                            };
                        }
                        Err(message) => {
                            emitter.emit(
                                plan,
                                i,
                                EventKind::Failed,
                                Some(ms),
                                Some(message.clone()),
                                BTreeMap::new(),
                            );
                            results[i].status = Status::Failed(message);
                            results[i].duration_ms = Some(ms);
                        }
                    }
                    left[s] -= 1;
                    if left[s] == 0 {
                        broken[s] = plan.stages[s].instances.clone().any(|i| {
                            !matches!(results[i].status, Status::Cached | Status::Executed)
                        });
                        complete(s, &mut waiting, &mut ready);
                    }
                }
            }
        }
        notes.extend(exec.take_notes());
    });
    if interrupted {
        // Everything of the run that did not finish, submitted or not, was not run.
        for &s in stages {
            for i in plan.stages[s].instances.clone() {
                if results[i].status == Status::NotInRun {
                    let why = "the run was interrupted".to_string();
                    emitter.emit(
                        plan,
                        i,
                        EventKind::Skipped,
                        None,
                        Some(why.clone()),
                        BTreeMap::new(),
                    );
                    results[i].status = Status::Skipped(why);
                }
            }
        }
    }
    Execution {
        results,
        notes,
        events: std::mem::take(&mut emitter.events),
        corrupt_inputs: corrupt.load(std::sync::atomic::Ordering::Relaxed),
        interrupted,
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
