//! The SLURM executor: ready instances become batch jobs on a SLURM cluster whose nodes share
//! the workspace's filesystem.
//!
//! A stage's ready instances are split into chunks (`chunk` instances per job; by default a
//! stage's instances spread evenly over `max_jobs` jobs), each written as a job file under
//! `artifacts/slurm/<job dir>/` and submitted with `sbatch`; at most `max_jobs` of our jobs are
//! queued or running at once. A job runs `pipeline worker`, which executes its instances in
//! order against the shared store ([`super::worker`]).
//!
//! The coordinator learns an instance's result from its run-cache entry (written last, after
//! the outputs, by an atomic rename; a new entry is recognised by its changed file identity, so
//! a forced re-execution is not mistaken for the old result) or its failure from the failure
//! record beside the job file. `squeue` (and `sacct`, once squeue has forgotten a job) tell
//! when a job ended and how; for every instance a job did not finish, that state (FAILED,
//! TIMEOUT, OUT_OF_MEMORY, CANCELLED, NODE_FAIL, ...) and the tail of the job's stderr become
//! the instance's error. `cancel` runs `scancel` on all our jobs and waits until SLURM reports
//! them ended.
//!
//! `artifacts/slurm/jobs` lists our unfinished job ids while a run lasts, so that the next
//! run after a coordinator that died mid-run cancels the jobs it left behind; whatever those
//! jobs finished is in the run cache and is reused.

use super::executor::{
    DeferGuard, ExecContext, Executor, Interrupt, Job, Produced, SlurmOptions, Update,
};
use super::instance::InstanceSpec;
use super::slurm_cli::{self, JobInfo, JobState};
use super::worker::{FailureRecord, JOB_FILE_FORMAT, JobFile, failure_path};
use crate::base::canonical::{Digest, canonical_json};
use crate::file::resources::Resources;
use std::collections::VecDeque;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// How often job states are asked of the controller: first after `STATE_POLL_MIN`, then
/// twice as long after each poll that saw no job start or end, up to `STATE_POLL_MAX`
/// (HPC controllers are shared; a run of many long jobs asks about once a minute).
/// `PIPELINE_SLURM_POLL=MIN[,MAX]` (seconds) changes both, e.g. for tests.
const STATE_POLL_MIN: Duration = Duration::from_secs(2);
const STATE_POLL_MAX: Duration = Duration::from_secs(60);
/// The variable that sets the polling interval's bounds.
pub const POLL_ENV: &str = "PIPELINE_SLURM_POLL";
/// How often the store is looked at for results.
const RESULT_POLL: Duration = Duration::from_millis(50);
/// The longest [`Executor::wait`] blocks.
const WAIT: Duration = Duration::from_millis(250);
/// After a job ended, how long its results may take to show on a shared filesystem (NFS
/// caches directory entries): longer when the job says it completed, shorter otherwise.
const GRACE_COMPLETED: Duration = Duration::from_secs(30);
const GRACE_ENDED: Duration = Duration::from_secs(5);
/// How long `cancel` waits for SLURM to report cancelled jobs ended (KillWait is 30 s by
/// default).
const CANCEL_WAIT: Duration = Duration::from_secs(90);
/// The most jobs a run keeps in the queue when `max_jobs` is not given.
const DEFAULT_MAX_JOBS_CAP: usize = 100;
/// Consecutive failed `squeue` calls after which the jobs are given up.
const STATE_FAILURES_LIMIT: usize = 30;

/// A file's identity as far as `stat` tells; a rename always changes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Stamp {
    ino: u64,
    size: u64,
    mtime_ns: i128,
}

impl Stamp {
    fn of(path: &Path) -> Option<Stamp> {
        let m = std::fs::metadata(path).ok()?;
        Some(Stamp {
            ino: m.ino(),
            size: m.size(),
            mtime_ns: m.mtime() as i128 * 1_000_000_000 + m.mtime_nsec() as i128,
        })
    }
}

struct ChunkItem {
    inst: usize,
    key: Digest,
    /// The run-cache entry's identity before submission (a cached entry whose outputs were
    /// damaged, or a forced stage's).
    before: Option<Stamp>,
    spec: InstanceSpec,
}

struct Chunk {
    stage: String,
    /// How many other stages' chunks were joined to this one (see `coalesce`), and how many
    /// of the items are this stage's own (the first ones).
    joined: usize,
    own: usize,
    /// Position of the first item within its stage, for the job name.
    first: usize,
    resources: Resources,
    /// How many times these items were resubmitted after OUT_OF_MEMORY or TIMEOUT.
    attempt: u32,
    items: Vec<ChunkItem>,
}

struct ActiveJob {
    id: String,
    dir: PathBuf,
    chunk: Chunk,
    /// The first item without a result (a job runs its items in order).
    next: usize,
    /// When `Started` was emitted for `next`.
    next_started: Option<Instant>,
    submitted: Instant,
    running: bool,
    /// Where it runs, once squeue said.
    nodes: String,
    /// The final state and when it was first seen.
    ended: Option<(JobInfo, Instant)>,
    any_failed: bool,
}

impl ActiveJob {
    /// "SLURM job 123 on vm", for the Started event.
    fn where_(&self) -> String {
        if self.nodes.is_empty() {
            format!("SLURM job {}", self.id)
        } else {
            format!("SLURM job {} on {}", self.id, self.nodes)
        }
    }
}

/// What is decided once, at the first submission.
struct Setup {
    exe: PathBuf,
    partitions: Vec<slurm_cli::Partition>,
    max_jobs: usize,
}

pub struct SlurmExecutor<'a> {
    ctx: ExecContext<'a>,
    opts: SlurmOptions,
    interrupt: Interrupt,
    _defer: DeferGuard,
    /// `<store>/slurm`.
    dir: PathBuf,
    setup: Option<Result<Setup, String>>,
    queue: VecDeque<Chunk>,
    jobs: Vec<ActiveJob>,
    /// Updates produced outside `wait` (refused submissions).
    pending_updates: Vec<Update>,
    last_state_poll: Option<Instant>,
    /// The polling interval now, and its bounds (see [`STATE_POLL_MIN`]).
    poll_every: Duration,
    poll_bounds: (Duration, Duration),
    state_failures: usize,
    notes: Vec<String>,
    /// Directories of jobs whose every instance succeeded, removed when the executor is.
    finished_dirs: Vec<PathBuf>,
}

impl<'a> SlurmExecutor<'a> {
    /// Nothing touches the cluster until something is submitted (a run whose every instance
    /// is cached needs no cluster).
    pub fn new(ctx: ExecContext<'a>, opts: SlurmOptions, interrupt: &Interrupt) -> Self {
        let mut notes = Vec::new();
        let poll_bounds = match std::env::var(POLL_ENV) {
            Err(_) => (STATE_POLL_MIN, STATE_POLL_MAX),
            Ok(text) => parse_poll_bounds(&text).unwrap_or_else(|| {
                notes.push(format!(
                    "{POLL_ENV}=`{text}` is not MIN[,MAX] in seconds (0.1 to 600); polling SLURM every 2 to 60 s"
                ));
                (STATE_POLL_MIN, STATE_POLL_MAX)
            }),
        };
        SlurmExecutor {
            poll_every: poll_bounds.0,
            poll_bounds,
            dir: ctx.store.root().join("slurm"),
            ctx,
            opts,
            _defer: interrupt.defer(),
            interrupt: interrupt.clone(),
            setup: None,
            queue: VecDeque::new(),
            jobs: Vec::new(),
            pending_updates: Vec::new(),
            last_state_poll: None,
            state_failures: 0,
            notes,
            finished_dirs: Vec::new(),
        }
    }

    fn ledger(&self) -> PathBuf {
        self.dir.join("jobs")
    }

    /// Records our unfinished job ids (for the run after a coordinator crash).
    fn write_ledger(&self) {
        let mut text = String::new();
        for j in &self.jobs {
            text += &j.id;
            text.push('\n');
        }
        let _ = self.ctx.store.write_atomic(&self.ledger(), text.as_bytes());
    }

    fn setup(&mut self) -> Result<&Setup, String> {
        if self.setup.is_none() {
            let s = self.do_setup();
            self.setup = Some(s);
        }
        match self.setup.as_ref() {
            Some(Ok(s)) => Ok(s),
            Some(Err(e)) => Err(e.clone()),
            None => Err("internal: setup missing".into()),
        }
    }

    fn do_setup(&mut self) -> Result<Setup, String> {
        let exe = match &self.opts.worker_exe {
            Some(p) => p.clone(),
            None => std::env::current_exe().map_err(|e| {
                format!("cannot tell which pipeline binary the jobs should run: {e}")
            })?,
        };
        let partitions = slurm_cli::partitions().map_err(|e| e.to_string())?;
        if partitions.is_empty() {
            return Err("the SLURM cluster lists no partitions (`sinfo` printed none)".into());
        }
        if let Some(p) = &self.opts.defaults.partition {
            check_partition(p, &partitions)?;
        }
        let max_jobs = self.opts.max_jobs.unwrap_or_else(|| {
            let chosen = self.opts.defaults.partition.as_deref();
            partitions
                .iter()
                .find(|p| match chosen {
                    Some(c) => c.split(',').any(|c| c == p.name),
                    None => p.default,
                })
                .or(partitions.first())
                .map(|p| p.cpus)
                .unwrap_or(1)
                .clamp(1, DEFAULT_MAX_JOBS_CAP)
        });
        std::fs::create_dir_all(&self.dir)
            .map_err(|e| format!("cannot create {}: {e}", self.dir.display()))?;
        let notes = cancel_orphans(&self.dir);
        self.notes.extend(notes);
        Ok(Setup {
            exe,
            partitions,
            max_jobs: max_jobs.max(1),
        })
    }

    fn fail_chunk(&mut self, chunk: Chunk, message: &str) {
        for item in chunk.items {
            self.pending_updates
                .push(Update::Done(item.inst, Err(message.to_string()), 0.0));
        }
    }

    /// Submits queued chunks while fewer than `max_jobs` of ours are in SLURM.
    fn fill(&mut self) {
        while !self.queue.is_empty() {
            let (max_jobs, exe, partitions) = match self.setup() {
                Ok(s) => (s.max_jobs, s.exe.clone(), s.partitions.clone()),
                Err(e) => {
                    let message = format!("cannot submit to SLURM: {e}");
                    while let Some(c) = self.queue.pop_front() {
                        self.fail_chunk(c, &message);
                    }
                    return;
                }
            };
            if self.jobs.len() >= max_jobs {
                return;
            }
            self.coalesce(max_jobs - self.jobs.len());
            let Some(chunk) = self.queue.pop_front() else {
                return;
            };
            if let Some(p) = &chunk.resources.partition
                && let Err(e) = check_partition(p, &partitions)
            {
                self.fail_chunk(chunk, &format!("cannot submit to SLURM: {e}"));
                continue;
            }
            match self.submit_chunk(&chunk, &exe) {
                Ok((id, dir)) => {
                    self.jobs.push(ActiveJob {
                        id,
                        dir,
                        chunk,
                        next: 0,
                        next_started: None,
                        submitted: Instant::now(),
                        running: false,
                        nodes: String::new(),
                        ended: None,
                        any_failed: false,
                    });
                    self.write_ledger();
                    self.poll_every = self.poll_bounds.0;
                }
                Err(e) => self.fail_chunk(chunk, &format!("cannot submit to SLURM: {e}")),
            }
        }
    }

    /// Joins the chunks at the head of the queue that wait for a slot: consecutive chunks
    /// with the same resources become one job while it holds at most an even share of those
    /// waiting instances per free slot (and at most `chunk` instances, if set). Small stages (a
    /// sweep's many members, each a stage of one instance) then share jobs instead of paying
    /// SLURM's scheduling time each, and every free slot still gets work.
    fn coalesce(&mut self, free: usize) {
        let Some(head) = self.queue.front() else {
            return;
        };
        let res = head.resources.clone();
        let waiting: usize = self
            .queue
            .iter()
            .take_while(|c| c.resources == res)
            .map(|c| c.items.len())
            .sum();
        // An explicit `chunk` stays the most instances a job holds.
        let share = waiting
            .div_ceil(free.max(1))
            .min(res.chunk.unwrap_or(usize::MAX));
        let Some(mut merged) = self.queue.pop_front() else {
            return;
        };
        while let Some(next) = self.queue.front() {
            if next.resources != res || merged.items.len() + next.items.len() > share {
                break;
            }
            if let Some(next) = self.queue.pop_front() {
                merged.items.extend(next.items);
                merged.joined += 1 + next.joined;
            }
        }
        self.queue.push_front(merged);
    }

    /// Writes the job file and batch script of `chunk` and runs `sbatch`.
    fn submit_chunk(&self, chunk: &Chunk, exe: &Path) -> Result<(String, PathBuf), String> {
        let last = chunk.first + chunk.own.max(1) - 1;
        // A sweep member's stage name holds `/` (`SWEEP/MEMBER/STAGE`): one path component.
        let stem: String = chunk
            .stage
            .chars()
            .map(|c| if c == '/' { '~' } else { c })
            .collect();
        let dir = tempfile::Builder::new()
            .prefix(&format!("{stem}.{}-{}.", chunk.first, last))
            .tempdir_in(&self.dir)
            .map_err(|e| {
                format!(
                    "cannot create a job directory in {}: {e}",
                    self.dir.display()
                )
            })?
            .keep();
        let job = JobFile {
            format: JOB_FILE_FORMAT,
            stage: chunk.stage.clone(),
            instances: chunk.items.iter().map(|i| i.spec.clone()).collect(),
        };
        let job_file = dir.join("jobs.json");
        let bytes = canonical_json(&job).map_err(|e| format!("encoding the job file: {e}"))?;
        let store = self.ctx.store;
        store
            .write_atomic(&job_file, &bytes)
            .map_err(|e| e.to_string())?;
        let script = format!(
            "#!/bin/sh\n# Written by `pipeline run --executor slurm`: {} instance(s) of stage `{}` \
             (items {}-{}).\nexec {} worker --store {} {}\n",
            chunk.items.len(),
            chunk.stage,
            chunk.first,
            last,
            shell_quote(&exe.display().to_string()),
            shell_quote(&store.root().display().to_string()),
            shell_quote(&job_file.display().to_string()),
        );
        let script_path = dir.join("job.sh");
        store
            .write_atomic(&script_path, script.as_bytes())
            .map_err(|e| e.to_string())?;
        let mut args = vec![format!(
            "--job-name=pipeline:{}:{}-{}{}",
            chunk.stage,
            chunk.first,
            last,
            if chunk.joined > 0 {
                format!("+{}", chunk.joined)
            } else {
                String::new()
            }
        )];
        args.extend(sbatch_options(&dir, &chunk.resources));
        let id = slurm_cli::sbatch(&args, &script_path).map_err(|e| {
            // Nothing was queued: the job directory would only be litter.
            let _ = std::fs::remove_dir_all(&dir);
            format!(
                "{e} (the job asked for {}; `sinfo -o \"%P %c %m %G\"` lists what each \
                 partition's nodes offer: CPUs, memory, GPUs)",
                resource_options(&chunk.resources).join(" ")
            )
        })?;
        Ok((id, dir))
    }

    /// The result of `item`, if the store or the job directory has one.
    fn result_of(&self, dir: &Path, item: &ChunkItem) -> Option<Result<Produced, String>> {
        let store = self.ctx.store;
        let stamp = Stamp::of(&store.run_path(&item.key));
        if stamp.is_some() && stamp != item.before {
            let kind = self.ctx.plan.stages[self.ctx.plan.instances[item.inst].stage].kind;
            return Some(match store.run_entry(&item.key) {
                Some(e) if e.kind == kind.name() && e.version == kind.version() => Ok(Produced {
                    outputs: e.outputs,
                    metrics: e.metrics,
                    log: None,
                }),
                _ => Err(format!(
                    "the job wrote a run-cache entry that cannot be read ({})",
                    store.run_path(&item.key).display()
                )),
            });
        }
        let bytes = std::fs::read(failure_path(dir, &item.key)).ok()?;
        Some(Err(match serde_json::from_slice::<FailureRecord>(&bytes) {
            Ok(rec) => {
                if rec.corrupt_input {
                    self.ctx.corrupt.fetch_add(1, Ordering::Relaxed);
                }
                rec.message
            }
            Err(e) => format!("the job's failure record cannot be read: {e}"),
        }))
    }

    /// Reports every result that has landed, in each job's order.
    fn scan(&mut self, out: &mut Vec<Update>) {
        for j in 0..self.jobs.len() {
            loop {
                let job = &self.jobs[j];
                let Some(item) = job.chunk.items.get(job.next) else {
                    break;
                };
                let Some(result) = self.result_of(&job.dir, item) else {
                    break;
                };
                let inst = item.inst;
                let job = &mut self.jobs[j];
                let since = match job.next_started {
                    Some(t) => t,
                    None => {
                        out.push(Update::Started(inst, Some(job.where_())));
                        job.submitted
                    }
                };
                job.any_failed |= result.is_err();
                out.push(Update::Done(
                    inst,
                    result,
                    since.elapsed().as_secs_f64() * 1000.0,
                ));
                job.next += 1;
                job.next_started = None;
                if job.ended.is_none()
                    && let Some(n) = job.chunk.items.get(job.next)
                {
                    out.push(Update::Started(n.inst, Some(job.where_())));
                    job.next_started = Some(Instant::now());
                }
            }
        }
    }

    /// How many of our jobs are known to run and to have ended, and how many there are (a
    /// poll that changes none of these backs off).
    fn job_states(&self) -> (usize, usize, usize) {
        let running = self.jobs.iter().filter(|j| j.running).count();
        let ended = self.jobs.iter().filter(|j| j.ended.is_some()).count();
        (running, ended, self.jobs.len())
    }

    /// Asks SLURM how our jobs are doing; notes starts and ends.
    fn poll_states(&mut self, out: &mut Vec<Update>) {
        let ids: Vec<String> = self
            .jobs
            .iter()
            .filter(|j| j.ended.is_none())
            .map(|j| j.id.clone())
            .collect();
        if ids.is_empty() {
            return;
        }
        let mut known = match slurm_cli::squeue(&ids) {
            Ok(k) => {
                self.state_failures = 0;
                k
            }
            Err(e) => {
                self.state_failures += 1;
                if self.state_failures < STATE_FAILURES_LIMIT {
                    return;
                }
                // The controller stays unreachable: give the jobs up (and say why).
                let info = JobInfo {
                    state: JobState::Ended("UNKNOWN".into()),
                    nodes: String::new(),
                    exit_code: Some(format!("lost track of the job: {e}")),
                };
                for j in self.jobs.iter_mut().filter(|j| j.ended.is_none()) {
                    j.ended = Some((info.clone(), Instant::now()));
                }
                return;
            }
        };
        // Jobs squeue no longer shows, and finished ones (for their exit code), from sacct.
        let ask: Vec<String> = ids
            .iter()
            .filter(|id| known.get(*id).is_none_or(|i| i.state.is_finished()))
            .cloned()
            .collect();
        if !ask.is_empty()
            && let Ok(acct) = slurm_cli::sacct(&ask)
        {
            for (id, info) in acct {
                if info.state.is_finished() || !known.contains_key(&id) {
                    known.insert(id, info);
                }
            }
        }
        for job in self.jobs.iter_mut().filter(|j| j.ended.is_none()) {
            match known.remove(&job.id) {
                Some(info) if info.state.is_finished() => job.ended = Some((info, Instant::now())),
                Some(info) if info.state == JobState::Running && !job.running => {
                    job.running = true;
                    job.nodes = info.nodes;
                    if job.next_started.is_none()
                        && let Some(item) = job.chunk.items.get(job.next)
                    {
                        out.push(Update::Started(item.inst, Some(job.where_())));
                        job.next_started = Some(Instant::now());
                    }
                }
                Some(_) => {}
                // Neither squeue nor sacct knows it (accounting off and MinJobAge passed).
                None if job.submitted.elapsed() > Duration::from_secs(10) => {
                    job.ended = Some((
                        JobInfo {
                            state: JobState::Ended("UNKNOWN".into()),
                            nodes: String::new(),
                            exit_code: Some("neither squeue nor sacct knows the job".into()),
                        },
                        Instant::now(),
                    ))
                }
                None => {}
            }
        }
    }

    /// Fails what ended jobs did not finish (after the grace period) and retires them.
    fn retire(&mut self, out: &mut Vec<Update>) {
        let mut changed = false;
        let mut i = 0;
        while i < self.jobs.len() {
            let job = &self.jobs[i];
            let all_done = job.next >= job.chunk.items.len();
            let retire = match &job.ended {
                _ if all_done => true,
                None => false,
                Some((info, seen)) => {
                    let grace = if info.state == JobState::Completed {
                        GRACE_COMPLETED
                    } else {
                        GRACE_ENDED
                    };
                    seen.elapsed() >= grace
                }
            };
            if !retire {
                i += 1;
                continue;
            }
            let mut job = self.jobs.remove(i);
            changed = true;
            if !all_done && let Some(again) = retry_chunk(&mut job) {
                self.notes.push(format!(
                    "SLURM job {} was killed at its {} limit; resubmitted its {} unfinished instance(s) of `{}` with {} (retry {} of {})",
                    job.id,
                    if again.resources.time == job.chunk.resources.time {
                        "memory"
                    } else {
                        "time"
                    },
                    again.items.len(),
                    again.stage,
                    describe_limits(&again.resources),
                    again.attempt,
                    again.resources.retries.map(|r| r.count).unwrap_or(0),
                ));
                // The next poll should come soon: a new job is queued.
                self.poll_every = self.poll_bounds.0;
                self.queue.push_front(again);
                continue;
            }
            if !all_done {
                let message = job_error(&job);
                for item in &job.chunk.items[job.next..] {
                    out.push(Update::Done(item.inst, Err(message.clone()), 0.0));
                }
            } else if !job.any_failed {
                // Nothing to look at later. A failed job's directory stays until the next run
                // (its error names the stderr file).
                self.finished_dirs.push(job.dir);
            }
        }
        if changed {
            self.write_ledger();
        }
    }
}

impl Executor for SlurmExecutor<'_> {
    fn submit(&mut self, jobs: Vec<Job>) {
        let Some(first) = jobs.first() else { return };
        let plan = self.ctx.plan;
        let st_index = plan.instances[first.inst].stage;
        let st = &plan.stages[st_index];
        let resources = st.resources.or(&self.opts.defaults);
        let chunk = match resources.chunk {
            Some(c) => c,
            None => {
                let max_jobs = self.setup().map(|s| s.max_jobs).unwrap_or(1);
                jobs.len().div_ceil(max_jobs)
            }
        }
        .max(1);
        let store = self.ctx.store;
        let mut items: Vec<(usize, ChunkItem)> = jobs
            .into_iter()
            .map(|job| {
                let spec = InstanceSpec::of_job(plan, self.ctx.files, &job);
                (
                    job.inst - st.instances.start,
                    ChunkItem {
                        inst: job.inst,
                        key: job.key,
                        before: Stamp::of(&store.run_path(&job.key)),
                        spec,
                    },
                )
            })
            .collect();
        while !items.is_empty() {
            let rest = items.split_off(chunk.min(items.len()));
            let first = items[0].0;
            self.queue.push_back(Chunk {
                stage: st.name.clone(),
                joined: 0,
                own: items.len(),
                first,
                resources: resources.clone(),
                attempt: 0,
                items: std::mem::replace(&mut items, rest)
                    .into_iter()
                    .map(|(_, i)| i)
                    .collect(),
            });
        }
        // Submitted from `wait`, once the coordinator has handed over everything that is
        // ready, so that small stages can share jobs (see `coalesce`).
    }

    fn wait(&mut self) -> Vec<Update> {
        let deadline = Instant::now() + WAIT;
        loop {
            let mut out = std::mem::take(&mut self.pending_updates);
            self.scan(&mut out);
            if self
                .last_state_poll
                .is_none_or(|t| t.elapsed() >= self.poll_every)
            {
                self.last_state_poll = Some(Instant::now());
                let before = self.job_states();
                self.poll_states(&mut out);
                self.poll_every = if self.job_states() == before {
                    (self.poll_every * 2).min(self.poll_bounds.1)
                } else {
                    self.poll_bounds.0
                };
                // Results that landed just before the job ended.
                self.scan(&mut out);
            }
            self.retire(&mut out);
            self.fill();
            out.append(&mut self.pending_updates);
            if !out.is_empty() || Instant::now() >= deadline || self.interrupt.is_requested() {
                return out;
            }
            std::thread::sleep(RESULT_POLL);
        }
    }

    fn cancel(&mut self) -> Vec<Update> {
        self.queue.clear();
        let mut out = std::mem::take(&mut self.pending_updates);
        let ids: Vec<String> = self.jobs.iter().map(|j| j.id.clone()).collect();
        if !ids.is_empty() {
            match slurm_cli::scancel(&ids) {
                Ok(()) => {
                    let gone = wait_until_ended(&ids, CANCEL_WAIT);
                    self.notes.push(format!(
                        "interrupted: cancelled {} SLURM job(s) ({}){}",
                        ids.len(),
                        ids.join(", "),
                        if gone {
                            ""
                        } else {
                            "; SLURM still lists some of them as ending"
                        }
                    ));
                }
                Err(e) => self.notes.push(format!(
                    "interrupted, but could not cancel SLURM job(s) {}: {e}",
                    ids.join(", ")
                )),
            }
        }
        // Whatever finished before the jobs died is kept.
        for job in &mut self.jobs {
            job.ended.get_or_insert_with(|| {
                (
                    JobInfo {
                        state: JobState::Ended("CANCELLED".into()),
                        nodes: String::new(),
                        exit_code: None,
                    },
                    Instant::now(),
                )
            });
        }
        self.scan(&mut out);
        // The instances left are not reported: the run marks them not run.
        self.jobs.clear();
        let _ = std::fs::remove_file(self.ledger());
        out
    }

    fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }
}

impl Drop for SlurmExecutor<'_> {
    fn drop(&mut self) {
        // Normally every job has been retired; never leave one running behind us.
        let ids: Vec<String> = self
            .jobs
            .iter()
            .filter(|j| j.ended.is_none())
            .map(|j| j.id.clone())
            .collect();
        if !ids.is_empty() {
            let _ = slurm_cli::scancel(&ids);
        }
        if self.setup.is_some() {
            let _ = std::fs::remove_file(self.ledger());
        }
        for dir in &self.finished_dirs {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

/// Cancels the jobs an earlier coordinator left in the queue (it was killed before it could)
/// and cleans up after it: the ledger under `slurm_dir` (`<store>/slurm`) and earlier runs'
/// job directories. Every run calls this, whatever its executor; with no ledger it asks
/// nothing of SLURM. When the controller cannot be asked, the ledger stays for the next run.
/// Returns notes for people.
pub fn cancel_orphans(slurm_dir: &Path) -> Vec<String> {
    let mut notes = Vec::new();
    let ledger = slurm_dir.join("jobs");
    let ids: Vec<String> = std::fs::read_to_string(&ledger)
        .unwrap_or_default()
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && l.bytes().all(|b| b.is_ascii_digit()))
        .map(String::from)
        .collect();
    if !ids.is_empty() {
        match slurm_cli::squeue_workdirs(&ids) {
            Ok(known) => {
                // Ours: still queued or running, in a job directory of this store (an id may
                // have been reused by someone else's job if the controller lost its state).
                let alive: Vec<String> = known
                    .into_iter()
                    .filter(|(_, (state, dir))| {
                        !state.is_finished() && Path::new(dir).starts_with(slurm_dir)
                    })
                    .map(|(id, _)| id)
                    .collect();
                if !alive.is_empty() {
                    match slurm_cli::scancel(&alive) {
                        Ok(()) => notes.push(format!(
                            "cancelled {} SLURM job(s) left running by an earlier run that stopped abruptly ({}); what they finished is reused",
                            alive.len(),
                            alive.join(", ")
                        )),
                        Err(e) => {
                            notes.push(format!(
                                "could not cancel SLURM job(s) {} left by an earlier run: {e}",
                                alive.join(", ")
                            ));
                            return notes;
                        }
                    }
                    wait_until_ended(&alive, Duration::from_secs(30));
                }
            }
            Err(e) => {
                notes.push(format!(
                    "an earlier run that stopped abruptly left SLURM job(s) {} ({}), and SLURM cannot be asked about them: {e}; the next run tries again",
                    ids.join(", "),
                    ledger.display()
                ));
                return notes;
            }
        }
    }
    let _ = std::fs::remove_file(&ledger);
    for e in std::fs::read_dir(slurm_dir).into_iter().flatten().flatten() {
        if e.path().is_dir() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
    notes
}

/// The sbatch options of a job whose files are in `dir`, from its resources.
fn sbatch_options(dir: &Path, r: &Resources) -> Vec<String> {
    let mut args = vec![
        format!("--output={}", dir.join("slurm-%j.out").display()),
        format!("--error={}", dir.join("slurm-%j.err").display()),
        format!("--chdir={}", dir.display()),
        "--nodes=1".into(),
        "--ntasks=1".into(),
    ];
    args.extend(resource_options(r));
    args
}

/// The sbatch options that ask for resources (what a refused submission names).
fn resource_options(r: &Resources) -> Vec<String> {
    let mut args = vec![format!("--cpus-per-task={}", r.cpus_or_one())];
    let named = [
        ("partition", &r.partition),
        ("account", &r.account),
        ("time", &r.time),
        ("mem", &r.mem),
        ("qos", &r.qos),
        ("constraint", &r.constraint),
    ];
    for (flag, value) in named {
        if let Some(v) = value {
            args.push(format!("--{flag}={v}"));
        }
    }
    if let Some(g) = r.gpus.filter(|&g| g > 0) {
        args.push(format!("--gres=gpu:{g}"));
    }
    // Checked against sbatch's options when the plan was built (file::resources).
    args.extend(r.extra.iter().cloned());
    args
}

/// `MIN[,MAX]` seconds, each from 0.1 to 600 (MAX defaults to MIN's 30-fold, at most 600).
fn parse_poll_bounds(text: &str) -> Option<(Duration, Duration)> {
    let secs = |s: &str| {
        s.trim()
            .parse::<f64>()
            .ok()
            .filter(|x| (0.1..=600.0).contains(x))
            .map(Duration::from_secs_f64)
    };
    let (min, max) = match text.split_once(',') {
        Some((a, b)) => (secs(a)?, secs(b)?),
        None => {
            let min = secs(text)?;
            (min, (min * 30).min(Duration::from_secs(600)))
        }
    };
    (min <= max).then_some((min, max))
}

/// The chunk of `job`'s unfinished items to submit again, with more memory (OUT_OF_MEMORY)
/// or time (TIMEOUT), if its `retries:` allow one more and the limit to raise was set.
fn retry_chunk(job: &mut ActiveJob) -> Option<Chunk> {
    let (info, _) = job.ended.as_ref()?;
    let retries = job.chunk.resources.retries?;
    if job.chunk.attempt >= retries.count {
        return None;
    }
    let mut resources = job.chunk.resources.clone();
    // SLURM's own OOM state comes from cgroups; a node that enforces `--mem` by polling
    // (`JobAcctGatherParams=OverMemoryKill`) ends the job FAILED or CANCELLED and says why in
    // its stderr.
    let state = match info.state.name() {
        "FAILED" | "CANCELLED" if killed_for_memory(job) => "OUT_OF_MEMORY",
        other => other,
    };
    match state {
        "OUT_OF_MEMORY" => {
            let mem = resources.mem.as_deref()?;
            resources.mem = Some(crate::file::resources::scale_mem(mem, retries.mem_factor));
        }
        "TIMEOUT" => {
            let time = resources.time.as_deref()?;
            resources.time = Some(crate::file::resources::scale_time(
                time,
                retries.time_factor,
            ));
        }
        _ => return None,
    }
    let items = job.chunk.items.split_off(job.next);
    Some(Chunk {
        stage: job.chunk.stage.clone(),
        joined: job.chunk.joined,
        own: job.chunk.own.saturating_sub(job.next).max(1),
        first: job.chunk.first + job.next,
        resources,
        attempt: job.chunk.attempt + 1,
        items,
    })
}

/// Whether `job`'s stderr says slurmstepd killed it for exceeding its memory limit.
fn killed_for_memory(job: &ActiveJob) -> bool {
    tail_of(&job.dir.join(format!("slurm-{}.err", job.id)))
        .to_ascii_lowercase()
        .contains("exceeded job memory limit")
}

/// "--mem=200M --time=10", for notes.
fn describe_limits(r: &Resources) -> String {
    let parts: Vec<String> = [("mem", &r.mem), ("time", &r.time)]
        .iter()
        .filter_map(|(k, v)| v.as_ref().map(|v| format!("--{k}={v}")))
        .collect();
    parts.join(" ")
}

/// Polls until none of `ids` is queued or running any more (or `limit` passes); true if so.
fn wait_until_ended(ids: &[String], limit: Duration) -> bool {
    let t0 = Instant::now();
    loop {
        match slurm_cli::squeue(ids) {
            Ok(known) if known.values().all(|i| i.state.is_finished()) => return true,
            _ if t0.elapsed() >= limit => return false,
            _ => std::thread::sleep(Duration::from_millis(250)),
        }
    }
}

fn check_partition(p: &str, partitions: &[slurm_cli::Partition]) -> Result<(), String> {
    for name in p.split(',') {
        if !partitions.iter().any(|q| q.name == name) {
            let valid: Vec<&str> = partitions.iter().map(|q| q.name.as_str()).collect();
            return Err(format!(
                "the cluster has no partition `{name}` (its partitions: {})",
                valid.join(", ")
            ));
        }
    }
    Ok(())
}

/// Single-quotes `s` for sh.
fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// The error of an instance that `job` ended without finishing: how SLURM says the job
/// ended, what to change, and the tail of its stderr.
fn job_error(job: &ActiveJob) -> String {
    let (info, _) = job.ended.clone().unwrap_or((
        JobInfo {
            state: JobState::Ended("UNKNOWN".into()),
            nodes: String::new(),
            exit_code: None,
        },
        Instant::now(),
    ));
    let r = &job.chunk.resources;
    let state = info.state.name().to_string();
    let exit = info
        .exit_code
        .as_deref()
        .map(|c| format!(", exit code {c}"))
        .unwrap_or_default();
    let limit = |v: &Option<String>, flag: &str| {
        v.as_deref()
            .map(|x| format!("--{flag}={x}"))
            .unwrap_or_else(|| "the partition's default".into())
    };
    let (what, hint) = match state.as_str() {
        "TIMEOUT" => (
            format!("was killed at its time limit ({})", limit(&r.time, "time")),
            "; raise `time:` under the stage's `resources:` or pass --time",
        ),
        "OUT_OF_MEMORY" => (
            format!(
                "was killed for using more memory than it asked for ({})",
                limit(&r.mem, "mem")
            ),
            "; raise `mem:` under the stage's `resources:` or pass --mem",
        ),
        "CANCELLED" => ("was cancelled (scancel, or an administrator)".into(), ""),
        "NODE_FAIL" => ("lost its node".into(), "; run again"),
        "PREEMPTED" => ("was preempted by other work".into(), "; run again"),
        "COMPLETED" => (
            "completed without this instance's result appearing in the store".into(),
            "; is the workspace on a filesystem that every node shares?",
        ),
        "FAILED" => (format!("failed{exit}"), ""),
        "UNKNOWN" => (format!("could not be followed{exit}"), ""),
        other => (format!("ended {other}{exit}"), ""),
    };
    let on = if info.nodes.is_empty() || info.nodes == "None assigned" {
        String::new()
    } else {
        format!(" on {}", info.nodes)
    };
    let err_path = job.dir.join(format!("slurm-{}.err", job.id));
    let tail = tail_of(&err_path);
    format!(
        "SLURM job {} ({state}{on}) {what} before this instance finished{hint}. stderr ({}): {}",
        job.id,
        err_path.display(),
        if tail.is_empty() {
            "empty".to_string()
        } else {
            tail
        }
    )
}

/// The last lines of a log, at most 10 lines and 1,500 characters.
fn tail_of(path: &Path) -> String {
    let text = std::fs::read(path)
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut tail = lines[lines.len().saturating_sub(10)..].join(" | ");
    if tail.len() > 1500 {
        let cut = tail.len() - 1500;
        let cut = (cut..tail.len())
            .find(|&i| tail.is_char_boundary(i))
            .unwrap_or(0);
        tail = format!("...{}", &tail[cut..]);
    }
    tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_survives_any_path() {
        assert_eq!(shell_quote("/a b/c"), "'/a b/c'");
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
    }

    #[test]
    fn the_tail_of_a_log_is_short_and_ends_with_the_last_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("err");
        let text: String = (0..50).map(|i| format!("line {i}\n\n")).collect();
        std::fs::write(&p, text).unwrap();
        let t = tail_of(&p);
        assert!(t.starts_with("line 40 |") && t.ends_with("line 49"), "{t}");
        std::fs::write(&p, "é".repeat(2000)).unwrap();
        let t = tail_of(&p);
        assert!(t.starts_with("...") && t.len() <= 1504, "{}", t.len());
        assert_eq!(tail_of(&dir.path().join("none")), "");
    }

    #[test]
    fn resources_become_sbatch_options() {
        let mut r = Resources::default();
        let plain = sbatch_options(Path::new("/s/j"), &r);
        assert!(
            plain.contains(&"--cpus-per-task=1".to_string()),
            "{plain:?}"
        );
        assert!(!plain.iter().any(|a| a.starts_with("--gres")), "{plain:?}");
        for (k, v) in [
            ("cpus", serde_json::json!(4)),
            ("gpus", serde_json::json!(2)),
            ("qos", serde_json::json!("high")),
            ("constraint", serde_json::json!("avx2&ib")),
            ("mem", serde_json::json!("1G")),
            ("extra", serde_json::json!(["--exclusive"])),
        ] {
            r.set(k, &v).unwrap();
        }
        let args = sbatch_options(Path::new("/s/j"), &r);
        for want in [
            "--cpus-per-task=4",
            "--gres=gpu:2",
            "--qos=high",
            "--constraint=avx2&ib",
            "--mem=1G",
            "--exclusive",
            "--chdir=/s/j",
        ] {
            assert!(args.contains(&want.to_string()), "{want}: {args:?}");
        }
    }

    #[test]
    fn polling_bounds() {
        assert_eq!(
            parse_poll_bounds("0.2,1"),
            Some((Duration::from_millis(200), Duration::from_secs(1)))
        );
        assert_eq!(
            parse_poll_bounds("2"),
            Some((Duration::from_secs(2), Duration::from_secs(60)))
        );
        for bad in ["", "0", "5,1", "x", "1,700"] {
            assert_eq!(parse_poll_bounds(bad), None, "{bad}");
        }
    }

    #[test]
    fn unknown_partitions_name_the_valid_ones() {
        let ps = slurm_cli::parse_partitions("debug*|0/2/0/2|up\nlong|0/4/0/4|up\n");
        assert!(check_partition("debug,long", &ps).is_ok());
        let e = check_partition("gpu", &ps).unwrap_err();
        assert!(
            e.contains("no partition `gpu` (its partitions: debug, long)"),
            "{e}"
        );
    }
}
