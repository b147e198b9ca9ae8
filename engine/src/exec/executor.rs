//! Executors: where the ready, uncached instances of a run execute.
//!
//! The coordinator ([`super::runner::execute`]) plans, computes cache keys, probes the run
//! cache and decides what must run; an [`Executor`] only runs it and reports back.
//! [`LocalExecutor`](super::local::LocalExecutor) runs instances on threads of this process;
//! [`SlurmExecutor`](super::slurm::SlurmExecutor) submits them to a SLURM cluster as batch
//! jobs that run `pipeline worker` against the shared store. Both end in
//! [`run_instance`](super::instance::run_instance), so an
//! instance produces the same bytes wherever it runs, and the run-cache entry it writes is
//! the one record of its result.

use crate::base::canonical::Digest;
use crate::file::resources::Resources;
use crate::plan::Plan;
use crate::store::Store;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// One ready, uncached instance the coordinator hands to an executor.
#[derive(Debug, Clone)]
pub struct Job {
    /// Index into `plan.instances`.
    pub inst: usize,
    pub key: Digest,
    /// Input name → its items, in order.
    pub objects: BTreeMap<String, Vec<ItemRef>>,
}

/// One item of an input: a store object or a file (absolute path, and the text written).
#[derive(Debug, Clone)]
pub enum ItemRef {
    Object(Digest),
    File(PathBuf, String),
}

/// What an instance produced, as recorded in its run-cache entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Produced {
    pub outputs: BTreeMap<String, Digest>,
    pub metrics: BTreeMap<String, f64>,
    /// The execution's log (a command's stdout and stderr), when it ran in this process.
    pub log: Option<String>,
}

/// Progress an executor reports.
#[derive(Debug)]
pub enum Update {
    /// The instance started; the message says where, if that is worth knowing ("SLURM job
    /// 123").
    Started(usize, Option<String>),
    /// The instance, its result (or a message for people), and its wall-clock milliseconds.
    Done(usize, Result<Produced, String>, f64),
}

/// Runs jobs somewhere and reports their progress.
pub trait Executor {
    /// Starts executing `jobs`: the ready instances of one stage, in instance order.
    fn submit(&mut self, jobs: Vec<Job>);
    /// Waits a short while (at most a fraction of a second) for progress and returns what
    /// happened, possibly nothing, so that the caller can notice an interrupt.
    fn wait(&mut self) -> Vec<Update>;
    /// Stops whatever was submitted and has not finished. Returns the instances that
    /// finished in the meantime (their results are kept); the others never report.
    fn cancel(&mut self) -> Vec<Update>;
    /// Whether the next [`Executor::wait`] returns at once without running anything (it only
    /// reports the next instance started): the caller may then hold what it has to say until
    /// after it. By default, no.
    fn next_wait_is_instant(&self) -> bool {
        false
    }
    /// Things people should know (jobs cancelled, jobs left by an earlier run), drained.
    fn take_notes(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// What an executor may read: the plan, the store, the file inputs' digests (as hashed at
/// the start of the run), and a counter of instances that found a corrupt input object.
#[derive(Clone, Copy)]
pub struct ExecContext<'a> {
    pub plan: &'a Plan<'a>,
    pub store: &'a Store,
    pub files: &'a HashMap<PathBuf, Digest>,
    pub corrupt: &'a AtomicUsize,
}

/// Which executor a run uses (`pipeline run --executor`).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum ExecutorChoice {
    /// Threads of this process (`-j` of them).
    #[default]
    Local,
    /// Batch jobs on a SLURM cluster that shares the workspace's filesystem.
    Slurm(Box<SlurmOptions>),
}

/// `--executor slurm` settings.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SlurmOptions {
    /// Defaults for every stage (`--partition`, `--account`, `--time`, `--mem`, `--chunk`);
    /// a stage's `resources:` block overrides them field by field.
    pub defaults: Resources,
    /// At most this many of our jobs queued or running at once; None: the partition's CPU
    /// count (at most 100).
    pub max_jobs: Option<usize>,
    /// The `pipeline` binary the jobs run (default: this one); it must be visible on every
    /// node.
    pub worker_exe: Option<PathBuf>,
}

/// A request to stop a run in an orderly way (Ctrl-C), shared between a signal handler and
/// the run.
///
/// The run reads it between waits; an executor that holds remote work (SLURM jobs) marks
/// the run as *deferring* while it does, so that the handler knows a signal should cancel
/// those jobs rather than end the process at once (which is safe for local work: every write
/// is atomic).
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Arc<InterruptState>);

#[derive(Debug, Default)]
struct InterruptState {
    requested: AtomicBool,
    deferring: AtomicUsize,
    /// What [`Interrupt::arm`] runs, once.
    on_arm: OnArm,
}

/// The hook [`Interrupt::on_arm`] sets.
#[derive(Default)]
struct OnArm(std::sync::Mutex<Option<ArmHook>>);

/// What to do, once, when a run arms its interrupt.
type ArmHook = Box<dyn FnOnce(&Interrupt) + Send>;

impl std::fmt::Debug for OnArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("OnArm")
    }
}

impl Interrupt {
    /// Sets what to do when a run is about to plan and execute ([`Interrupt::arm`]): the
    /// CLI installs its Ctrl-C handler then, so that a run replayed from its no-op record,
    /// which writes only atomically and never plans, starts no handler thread.
    pub fn on_arm(&self, f: impl FnOnce(&Interrupt) + Send + 'static) {
        *self.0.on_arm.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(Box::new(f));
    }
    /// Runs the hook [`Interrupt::on_arm`] set, if it has not run yet.
    pub fn arm(&self) {
        let f = self
            .0
            .on_arm
            .0
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        if let Some(f) = f {
            f(self);
        }
    }

    pub fn request(&self) {
        self.0.requested.store(true, Ordering::SeqCst);
    }
    pub fn is_requested(&self) -> bool {
        self.0.requested.load(Ordering::SeqCst)
    }
    /// Whether some part of the run wants a signal to become an orderly stop.
    pub fn is_deferring(&self) -> bool {
        self.0.deferring.load(Ordering::SeqCst) > 0
    }
    /// Marks the run as deferring until the guard is dropped.
    pub fn defer(&self) -> DeferGuard {
        self.0.deferring.fetch_add(1, Ordering::SeqCst);
        DeferGuard(self.clone())
    }
}

/// Ends a [`Interrupt::defer`] when dropped.
#[derive(Debug)]
pub struct DeferGuard(Interrupt);

impl Drop for DeferGuard {
    fn drop(&mut self) {
        (self.0).0.deferring.fetch_sub(1, Ordering::SeqCst);
    }
}
