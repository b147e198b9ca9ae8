//! The local executor: `-j N` worker threads of this process, fed through a channel in the
//! order the coordinator submits (instance order), each running [`run_instance_with`] with
//! one [`DecodeCache`] per run.
//!
//! `-j N` is also N CPU slots: an instance of a stage with `resources: {cpus: C}` holds C of
//! them while it runs, so a 2-CPU stage takes two. Slots are granted strictly in the order
//! instances leave the queue ([`Slots`]), so a wide instance is never starved by narrow ones
//! behind it. A stage that asks for more CPUs than `-j` gives is refused before the run
//! starts ([`check_cpus`]).
//!
//! At `-j 1` there are no worker threads: [`InlineExecutor`] runs each instance on the
//! coordinator's own thread, in the same order, so a stage costs no handoff to a worker and
//! back (two thread wake-ups, each of which waits for a core on a loaded machine).

use super::executor::{ExecContext, Executor, Job, Update};
use super::instance::{InstanceSpec, Shared, run_instance_with};
use super::objects::VerifiedObjects;
use crate::base::scratch::ScratchPool;
use crate::kind::memo::DecodeCache;
use crate::plan::Plan;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// How long [`Executor::wait`] blocks before returning empty-handed.
const WAIT: Duration = Duration::from_millis(200);

pub struct LocalExecutor {
    /// None once cancelled: the threads see the channel close and stop after their job.
    jobs: Option<mpsc::Sender<Job>>,
    updates: mpsc::Receiver<Update>,
    /// Set by `cancel`: threads skip the jobs still queued.
    cancelled: Arc<AtomicBool>,
}

impl LocalExecutor {
    /// Starts `threads` (at least 1) worker threads inside `scope`.
    pub fn start<'scope, 'env: 'scope>(
        scope: &'scope std::thread::Scope<'scope, 'env>,
        threads: usize,
        ctx: ExecContext<'env>,
    ) -> LocalExecutor {
        let (job_tx, job_rx) = mpsc::channel::<Job>();
        let job_rx = Arc::new(Mutex::new(job_rx));
        let (msg_tx, msg_rx) = mpsc::channel::<Update>();
        let cancelled = Arc::new(AtomicBool::new(false));
        let threads = threads.max(1);
        let slots = Arc::new(Slots::new(threads));
        // Decoded inputs shared by this run's instances (kinds opt in, see crate::kind::memo).
        let decode_cache = Arc::new(DecodeCache::new());
        // Input objects read and verified once per run (see super::objects).
        let objects = Arc::new(VerifiedObjects::new());
        for _ in 0..threads {
            let slots = Arc::clone(&slots);
            let decode_cache = Arc::clone(&decode_cache);
            let objects = Arc::clone(&objects);
            let job_rx = Arc::clone(&job_rx);
            let msg_tx = msg_tx.clone();
            let cancelled = Arc::clone(&cancelled);
            scope.spawn(move || {
                // This worker's scratch directory, emptied between its instances.
                let scratch = ScratchPool::new();
                let shared = Shared {
                    decode_cache: Some(&*decode_cache),
                    scratch: Some(&scratch),
                    objects: Some(&*objects),
                    keep_outputs: false,
                };
                loop {
                    // The ticket is drawn with the job, so slots go in queue order.
                    let (job, ticket) = {
                        let rx = job_rx.lock().unwrap_or_else(|p| p.into_inner());
                        match rx.recv() {
                            Ok(job) => (job, slots.ticket()),
                            Err(_) => break,
                        }
                    };
                    let inst = &ctx.plan.instances[job.inst];
                    let cpus = if cancelled.load(Ordering::SeqCst) {
                        0
                    } else {
                        ctx.plan.stages[inst.stage]
                            .resources
                            .cpus_or_one()
                            .min(threads)
                    };
                    slots.acquire(ticket, cpus);
                    let _held = SlotGuard(&slots, cpus);
                    if cancelled.load(Ordering::SeqCst) {
                        continue;
                    }
                    if msg_tx.send(Update::Started(job.inst, None)).is_err() {
                        break;
                    }
                    if msg_tx.send(run_job(&ctx, &job, shared)).is_err() {
                        break;
                    }
                }
            });
        }
        LocalExecutor {
            jobs: Some(job_tx),
            updates: msg_rx,
            cancelled,
        }
    }
}

/// Runs one job here and now: its `Done` update (the result, or a message for people, and
/// its wall-clock milliseconds); an instance that found a corrupt input is counted.
fn run_job(ctx: &ExecContext<'_>, job: &Job, shared: Shared<'_>) -> Update {
    let start = Instant::now();
    let kind = ctx.plan.stages[ctx.plan.instances[job.inst].stage].kind;
    let spec = InstanceSpec::of_job(ctx.plan, ctx.files, job);
    let stage = ctx.plan.instances[job.inst].stage;
    let shared = Shared {
        keep_outputs: ctx.plan.stages.iter().any(|st| st.deps.contains(&stage)),
        ..shared
    };
    let r = run_instance_with(kind, &spec, ctx.store, shared).map_err(|f| {
        if f.corrupt_input {
            ctx.corrupt.fetch_add(1, Ordering::Relaxed);
        }
        f.message
    });
    Update::Done(job.inst, r, start.elapsed().as_secs_f64() * 1000.0)
}

/// The executor of a `-j 1` local run: instances run on the coordinator's thread, one per
/// [`Executor::wait`], in the order submitted. Each is reported started by one `wait` and
/// run by the next, so the coordinator emits its `started` event (and looks for an
/// interrupt) before it runs, as it would with a worker thread.
pub struct InlineExecutor<'a> {
    ctx: ExecContext<'a>,
    queue: std::collections::VecDeque<Job>,
    /// Reported started, to run at the next `wait`.
    started: Option<Job>,
    decode_cache: DecodeCache,
    /// The scratch directory of the instances run here, emptied between them.
    scratch: ScratchPool,
    objects: VerifiedObjects,
}

impl<'a> InlineExecutor<'a> {
    pub fn new(ctx: ExecContext<'a>) -> InlineExecutor<'a> {
        InlineExecutor {
            ctx,
            queue: std::collections::VecDeque::new(),
            started: None,
            decode_cache: DecodeCache::new(),
            scratch: ScratchPool::new(),
            objects: VerifiedObjects::new(),
        }
    }
}

impl Executor for InlineExecutor<'_> {
    fn submit(&mut self, jobs: Vec<Job>) {
        self.queue.extend(jobs);
    }

    fn wait(&mut self) -> Vec<Update> {
        if let Some(job) = self.started.take() {
            let shared = Shared {
                decode_cache: Some(&self.decode_cache),
                scratch: Some(&self.scratch),
                objects: Some(&self.objects),
                keep_outputs: false,
            };
            return vec![run_job(&self.ctx, &job, shared)];
        }
        let Some(job) = self.queue.pop_front() else {
            return Vec::new();
        };
        let inst = job.inst;
        self.started = Some(job);
        vec![Update::Started(inst, None)]
    }

    fn next_wait_is_instant(&self) -> bool {
        // With nothing started, a wait only takes the next job off the queue.
        self.started.is_none()
    }

    fn cancel(&mut self) -> Vec<Update> {
        // Nothing runs between waits: what is queued or only reported started never runs.
        self.queue.clear();
        self.started = None;
        Vec::new()
    }
}

/// The `-j` CPU slots, granted in ticket order (a ticket is drawn as a job leaves the queue).
struct Slots {
    state: Mutex<SlotState>,
    changed: Condvar,
}

struct SlotState {
    free: usize,
    next_ticket: u64,
    /// The ticket whose turn it is.
    serving: u64,
}

impl Slots {
    fn new(total: usize) -> Slots {
        Slots {
            state: Mutex::new(SlotState {
                free: total,
                next_ticket: 0,
                serving: 0,
            }),
            changed: Condvar::new(),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, SlotState> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn ticket(&self) -> u64 {
        let mut s = self.lock();
        s.next_ticket += 1;
        s.next_ticket - 1
    }

    /// Waits for `ticket`'s turn and `n` free slots (at most the total), and takes them.
    fn acquire(&self, ticket: u64, n: usize) {
        let mut s = self.lock();
        while s.serving != ticket || s.free < n {
            s = self.changed.wait(s).unwrap_or_else(|p| p.into_inner());
        }
        s.free -= n;
        s.serving += 1;
        self.changed.notify_all();
    }

    fn release(&self, n: usize) {
        self.lock().free += n;
        self.changed.notify_all();
    }
}

/// Gives a thread's slots back when its instance ends, however it ends.
struct SlotGuard<'s>(&'s Slots, usize);

impl Drop for SlotGuard<'_> {
    fn drop(&mut self) {
        self.0.release(self.1);
    }
}

/// A stage of `stages` whose `resources: {cpus}` exceeds the `jobs` slots of a local run:
/// its name, its CPUs, as a message (such a stage could never start).
pub fn check_cpus(plan: &Plan, stages: &[usize], jobs: usize) -> Result<(), String> {
    for &s in stages {
        let st = &plan.stages[s];
        let cpus = st.resources.cpus_or_one();
        if cpus > jobs.max(1) {
            return Err(format!(
                "stage `{}` asks for {cpus} CPUs (`resources: {{cpus: {cpus}}}`), more than -j {} gives a local run; run with -j {cpus} or more, or lower `cpus:`",
                st.name,
                jobs.max(1)
            ));
        }
    }
    Ok(())
}

impl Executor for LocalExecutor {
    fn submit(&mut self, jobs: Vec<Job>) {
        if let Some(tx) = &self.jobs {
            for job in jobs {
                let _ = tx.send(job);
            }
        }
    }

    fn wait(&mut self) -> Vec<Update> {
        let mut out = Vec::new();
        if let Ok(u) = self.updates.recv_timeout(WAIT) {
            out.push(u);
            out.extend(self.updates.try_iter());
        }
        out
    }

    fn cancel(&mut self) -> Vec<Update> {
        // Queued jobs are skipped; running ones finish (their writes are atomic and their
        // results are kept).
        self.cancelled.store(true, Ordering::SeqCst);
        self.jobs = None;
        let mut out: Vec<Update> = self.updates.try_iter().collect();
        // The threads end once the queue is drained; collect what they finish meanwhile.
        while let Ok(u) = self.updates.recv() {
            out.push(u);
        }
        out
    }
}

impl Drop for LocalExecutor {
    fn drop(&mut self) {
        // Closing the queue lets the scoped threads end, so the scope can join them.
        self.jobs = None;
    }
}
