//! The local executor: `-j N` worker threads of this process, fed through a channel in the
//! order the coordinator submits (instance order), each running [`run_instance_with`] with
//! one [`DecodeCache`] per run.

use super::executor::{ExecContext, Executor, Job, Update};
use super::instance::{InstanceSpec, run_instance_with};
use crate::kind::memo::DecodeCache;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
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
        // Decoded inputs shared by this run's instances (kinds opt in, see crate::kind::memo).
        let decode_cache = Arc::new(DecodeCache::new());
        for _ in 0..threads.max(1) {
            let decode_cache = Arc::clone(&decode_cache);
            let job_rx = Arc::clone(&job_rx);
            let msg_tx = msg_tx.clone();
            let cancelled = Arc::clone(&cancelled);
            scope.spawn(move || {
                loop {
                    let job = {
                        let rx = job_rx.lock().unwrap_or_else(|p| p.into_inner());
                        rx.recv()
                    };
                    let Ok(job) = job else { break };
                    if cancelled.load(Ordering::SeqCst) {
                        continue;
                    }
                    if msg_tx.send(Update::Started(job.inst, None)).is_err() {
                        break;
                    }
                    let start = Instant::now();
                    let inst = &ctx.plan.instances[job.inst];
                    let kind = ctx.plan.stages[inst.stage].kind;
                    let spec = InstanceSpec::of_job(ctx.plan, ctx.files, &job);
                    let r = run_instance_with(kind, &spec, ctx.store, Some(&decode_cache)).map_err(
                        |f| {
                            if f.corrupt_input {
                                ctx.corrupt.fetch_add(1, Ordering::Relaxed);
                            }
                            f.message
                        },
                    );
                    let ms = start.elapsed().as_secs_f64() * 1000.0;
                    if msg_tx.send(Update::Done(job.inst, r, ms)).is_err() {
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
