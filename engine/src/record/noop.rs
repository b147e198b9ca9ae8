//! The no-op record: a configuration cache for reruns that have nothing to do.
//!
//! A rerun that finds every instance cached spends its time re-deriving what it already
//! knew: it plans every instance, computes each cache key, reads each run-cache entry and
//! checks each output, to conclude that nothing changed. When a run of the baseline ends that
//! way, it writes down what the conclusion rested on (`artifacts/noop/<stem>.run.json`); the
//! next run of the same request checks those facts directly ([`replay_run`]) and, when every one
//! still holds, replays the run without planning: the same events, the same report, the same
//! run record (with its own start time, duration and `-j`). `pipeline status` does the same
//! with a report that found everything up to date (`<stem>.status.json`, [`replay_status`]).
//! Which report type is stored and replayed is the operations' business (`ops::noop`).
//!
//! What the conclusion rests on, and how each fact is checked:
//! - the request: the binary (its stat identity: a rebuild is a new file), the registry
//!   (kinds, versions, code digests), the pipeline file's path and bytes, the targets, and
//!   the flags that change a plan (`--allow-large`, `--allow-outside`, `--no-remote`), hashed
//!   into one identity;
//! - each input file: its stat identity (as the stat cache judges it; a file modified within
//!   the last two seconds is never trusted by stat, and then no record is written) and its
//!   real path (what the confinement check reads);
//! - each run-cache entry the run read: its stat identity (entries are replaced by rename,
//!   so a rewrite is a new inode);
//! - each object the command checked, read or stored (outputs, the lock's item lists and
//!   sweep records): present with the stat identity at which the store had verified it (any
//!   other state is left to the ordinary path, which re-hashes, quarantines and repairs);
//! - `pipeline.lock`: its bytes, as the run left them;
//! - `results/`: each published file with the stat identity at which the stat cache knew it
//!   to hold its output, and the absence of a stale metrics file that publishing would
//!   remove.
//!
//! Replaying reads neither the stat cache nor any content but the pipeline file's, the
//! lock's and the record's.
//!
//! - what planning read from the environment ([`crate::kind::planning::PlanHook::environment_facts`]): a `command`
//!   stage's program, found on the fixed `PATH` (the directories searched before its own
//!   must still lack it; the program itself is an input file), and the variables listed
//!   under `env:` (their values' digests).
//!
//! Anything else takes the ordinary path, which writes a fresh record if it ends as a no-op:
//! an experiment, `--force`, a remote, a cluster executor, and a plan whose environment a
//! kind cannot state as facts (a `command` stage with a `venv:`, whose packages are read
//! from its directories), for which no record is written at all. A fact that no longer holds
//! costs only the check; the record never decides what is computed, only that nothing is.

use crate::base::canonical::Digest;
use crate::base::events::{EventKind, EventSink, RunEvent};
use crate::exec::InstanceResult;
use crate::kind::planning::EnvFact;
use crate::kind::registry::Registry;
use crate::plan::{Plan, PlanOptions};
use crate::record::publish::{WantedResult, publishing, wanted_results};
use crate::record::run_record::{ReplayedRecord, RunRecord, splices, write_replayed};
use crate::store::Store;
use crate::store::error::EngineError;
use crate::store::statcache::{StatDir, StatKey};
use crate::store::workspace::Workspace;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Bumped whenever what a record holds, how it is laid out, or how it is checked changes.
const FORMAT: u32 = 4;

/// The command a record replays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Run,
    Status,
}

impl Command {
    fn as_str(self) -> &'static str {
        match self {
            Command::Run => "run",
            Command::Status => "status",
        }
    }
}

/// What a command was asked to do, as far as that decides its plan, except the pipeline
/// file's text (which writing and replaying each hash in from what they read).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Request {
    command: Command,
    digest: Digest,
}

/// The request of `command` on the baseline of `ws` with `targets` (`no_remote`: the run
/// was told to use no remote; `options`: what the plan is allowed to accept). None for an
/// experiment, or when the binary cannot be identified.
pub fn request(
    reg: &Registry,
    ws: &Workspace,
    command: Command,
    targets: &[String],
    no_remote: bool,
    options: PlanOptions,
) -> Option<Request> {
    if ws.experiment.is_some() {
        return None;
    }
    let exe = std::env::current_exe().ok()?;
    let exe_stat = serde_json::to_vec(&StatKey::of_path(&exe)?).ok()?;
    let flags = [
        no_remote as u8,
        options.allow_large as u8,
        options.allow_outside as u8,
    ];
    let fields = RequestFields {
        command,
        exe: exe.as_os_str().as_bytes(),
        exe_stat: &exe_stat,
        pipeline_file: ws.pipeline_file.as_os_str().as_bytes(),
        targets,
        flags,
    };
    Some(Request {
        command,
        digest: fields.digest(reg),
    })
}

/// What a request's digest is made of, besides the registry.
struct RequestFields<'a> {
    command: Command,
    /// The binary's path and its stat identity (as JSON).
    exe: &'a [u8],
    exe_stat: &'a [u8],
    pipeline_file: &'a [u8],
    targets: &'a [String],
    /// `--no-remote`, `--allow-large`, `--allow-outside`.
    flags: [u8; 3],
}

impl RequestFields<'_> {
    /// The length of the framed fields [`RequestFields::digest`] hashes (a walk of static
    /// slices: the buffer is sized once, never copied to grow).
    fn len(&self, reg: &Registry) -> usize {
        let frame = |n: usize| 8 + n;
        let kinds: usize = reg
            .kinds()
            .map(|k| {
                let code: usize = k
                    .code()
                    .iter()
                    .map(|(c, d)| frame(c.len()) + frame(d.len()))
                    .sum();
                frame(k.name().len()) + frame(4) + code
            })
            .sum();
        let targets: usize = self.targets.iter().map(|t| frame(t.len())).sum();
        frame(self.command.as_str().len())
            + frame(self.exe.len())
            + frame(self.exe_stat.len())
            + kinds
            + frame(self.pipeline_file.len())
            + frame(8)
            + targets
            + frame(self.flags.len())
    }

    /// Every field framed by its length, in one buffer hashed in one update: the same digest
    /// as an update per piece (BLAKE3 hashes a stream; the test holds it to that form),
    /// without the hasher's cost per call for a thousand short pieces (the registry's code
    /// digests).
    fn digest(&self, reg: &Registry) -> Digest {
        let mut h = blake3::Hasher::new_derive_key("pipeline no-op request v1");
        h.update(&self.framed(reg));
        Digest(*h.finalize().as_bytes())
    }

    /// The fields, each after its length (8 bytes, little-endian).
    fn framed(&self, reg: &Registry) -> Vec<u8> {
        let mut buf = Vec::with_capacity(self.len(reg));
        let mut field = |b: &[u8]| {
            buf.extend_from_slice(&(b.len() as u64).to_le_bytes());
            buf.extend_from_slice(b);
        };
        field(self.command.as_str().as_bytes());
        field(self.exe);
        field(self.exe_stat);
        for k in reg.kinds() {
            field(k.name().as_bytes());
            field(&k.version().to_le_bytes());
            for (component, digest) in k.code() {
                field(component.as_bytes());
                field(digest.as_bytes());
            }
        }
        field(self.pipeline_file);
        field(&(self.targets.len() as u64).to_le_bytes());
        for t in self.targets {
            field(t.as_bytes());
        }
        field(&self.flags);
        buf
    }
}

fn identity(req: Request, pipeline_text: &[u8]) -> Digest {
    let mut h = blake3::Hasher::new_derive_key("pipeline no-op identity v1");
    h.update(&req.digest.0);
    h.update(pipeline_text);
    Digest(*h.finalize().as_bytes())
}

/// Where the record of `command` on the baseline of `ws` lives.
pub fn record_path(ws: &Workspace, command: Command) -> PathBuf {
    ws.store_dir
        .join("noop")
        .join(format!("{}.{}.json", ws.stem(), command.as_str()))
}

/// What a no-op conclusion rested on (see the module doc).
///
/// A record is its head (one JSON line, these facts but the bulk, and what the command
/// replays) and the bulk after it: the run-cache entries, then the objects, each 72 bytes
/// (the digest's 32, [`StatKey::to_bytes`]' 40), read back by slicing instead of parsing
/// hundreds of hex digests and numbers. A run's record ends with its run record's JSON.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct Facts {
    /// The digest of the lock file's bytes.
    lock: Digest,
    files: Vec<FileFact>,
    /// Run-cache entries by key (in the bulk).
    #[serde(skip)]
    entries: Vec<(Digest, StatKey)>,
    /// Every object the command checked, read or stored, with the stat identity the store
    /// had verified it at (in the bulk).
    #[serde(skip)]
    objects: Vec<(Digest, StatKey)>,
    /// How many entries and objects the bulk holds.
    bulk: (usize, usize),
    results: Vec<ResultFact>,
    /// What planning read from the environment (see [`crate::kind::planning::PlanHook::environment_facts`]).
    environment: Vec<EnvFact>,
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct FileFact {
    path: PathBuf,
    real: PathBuf,
    stat: StatKey,
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct ResultFact {
    path: PathBuf,
    /// The stat identity at which the stat cache knew the file to hold its output; None: the
    /// file must be absent.
    stat: Option<StatKey>,
}

/// The head of a run's no-op record; after the bulk come the event log's lines of the run's
/// events after their run fields (`log_len` bytes, see `event_log::log_tails`), then the run
/// record of the no-op run (replayed with its own start time, duration and `-j`). A replay
/// reads the head, the bulk and the log lines; the run record only when someone needs its
/// instances and events (`--json`, a sink that is not the event log).
#[derive(Debug, Serialize, Deserialize)]
struct RunNoop {
    format: u32,
    identity: Digest,
    facts: Facts,
    /// The run's file to read first (one of `facts.results`).
    report_file: Option<PathBuf>,
    /// The run record's `ok`, and how many of its instances were cached: the report's
    /// summary without the record.
    ok: bool,
    cached: usize,
    /// How many events the run had, and the length of their log lines.
    events: usize,
    log_len: usize,
}

/// The head of a status's no-op record: the facts, and the report to replay (the status
/// operation's report type; this module only stores it).
#[derive(Debug, Serialize, Deserialize)]
struct StatusNoop<R> {
    format: u32,
    identity: Digest,
    facts: Facts,
    report: R,
}

/// Whether a plan may be replayed at all: not one reading a directory or glob (a file
/// changed inside a directory leaves the directory's stat identity as it was).
fn replayable(plan: &Plan) -> bool {
    crate::plan::inputs::file_inputs(plan, &(0..plan.stages.len()).collect::<Vec<_>>())
        .iter()
        .all(|f| !crate::store::tree::is_tree_path(&f.path))
}

/// What planning read from the environment, over every instance (sorted, each fact once);
/// None when a stage's kind cannot say it in facts (a `command` stage with a `venv:`), or
/// when a fact no longer holds.
fn environment(plan: &Plan) -> Option<Vec<EnvFact>> {
    let mut facts = Vec::new();
    // The instances of a matrix stage mostly say the same facts: each batch is added once
    // after it (the sort and dedup below would drop the copies anyway).
    let mut last: Option<Vec<EnvFact>> = None;
    for inst in &plan.instances {
        if let Some(hook) = plan.hooks.of(plan.stages[inst.stage].kind) {
            let these = hook.environment_facts(&inst.params, &plan.base)?;
            if last.as_ref() != Some(&these) {
                facts.extend_from_slice(&these);
                last = Some(these);
            }
        }
    }
    facts.sort();
    facts.dedup();
    facts.iter().all(EnvFact::holds).then_some(facts)
}

/// The length of one entry or object in a record's bulk.
const BULK_FACT: usize = 32 + StatKey::BYTES;

/// A record's bytes: `head` as one JSON line (serde_json writes no raw newline), the bulk of
/// `facts`, then the parts of `tail`.
fn encode<H: Serialize>(head: &H, facts: &Facts, tail: &[&[u8]]) -> serde_json::Result<Vec<u8>> {
    let mut bytes = serde_json::to_vec(head)?;
    bytes.push(b'\n');
    let tail_len: usize = tail.iter().map(|t| t.len()).sum();
    bytes.reserve(BULK_FACT * (facts.entries.len() + facts.objects.len()) + tail_len);
    for (d, st) in facts.entries.iter().chain(&facts.objects) {
        bytes.extend_from_slice(&d.0);
        bytes.extend_from_slice(&st.to_bytes());
    }
    for t in tail {
        bytes.extend_from_slice(t);
    }
    Ok(bytes)
}

/// The head line of a record [`encode`] wrote and where the bulk starts; None if it does not
/// parse or its line is not all in `bytes`.
fn decode_head<H: DeserializeOwned>(bytes: &[u8]) -> Option<(H, usize)> {
    let split = bytes.iter().position(|&b| b == b'\n')?;
    let head: H = serde_json::from_slice(&bytes[..split]).ok()?;
    Some((head, split + 1))
}

/// The length of the bulk of `facts` as its head states it.
fn bulk_len(facts: &Facts) -> Option<usize> {
    let (entries, objects) = facts.bulk;
    entries.checked_add(objects)?.checked_mul(BULK_FACT)
}

/// The head of a record [`encode`] wrote, with its facts' bulk read back into them
/// (`facts`: where the head keeps them), and what follows the bulk. None if the record does
/// not parse or is cut short.
fn decode<H: DeserializeOwned>(
    bytes: &[u8],
    facts: impl FnOnce(&mut H) -> &mut Facts,
) -> Option<(H, &[u8])> {
    let (mut head, start) = decode_head::<H>(bytes)?;
    let rest = read_bulk(facts(&mut head), &bytes[start..])?;
    Some((head, rest))
}

/// Reads the bulk at the start of `bytes` into `f` (whose head states its counts); returns
/// what follows it. None if `bytes` is cut short.
fn read_bulk<'b>(f: &mut Facts, bytes: &'b [u8]) -> Option<&'b [u8]> {
    let (entries, _) = f.bulk;
    let len = bulk_len(f)?;
    let (bulk, rest) = bytes.split_at_checked(len)?;
    let mut bulk = bulk.chunks_exact(BULK_FACT).map(|c| {
        let mut d = [0u8; 32];
        d.copy_from_slice(&c[..32]);
        let mut st = [0u8; StatKey::BYTES];
        st.copy_from_slice(&c[32..]);
        (Digest(d), StatKey::from_bytes(&st))
    });
    f.entries = bulk.by_ref().take(entries).collect();
    f.objects = bulk.collect();
    Some(rest)
}

impl Facts {
    /// The facts of a state in which every instance with a record in `seen.results` was
    /// found in the run cache (the caller knows that); None for a plan that may not be
    /// replayed, or when a fact cannot be pinned down by stat (an input file modified in the
    /// last two seconds, an entry or the lock gone).
    fn gather(seen: &Seen) -> Result<Option<Facts>, EngineError> {
        let Seen {
            ws,
            plan,
            results,
            files,
            store,
        } = *seen;
        if !replayable(plan) {
            return Ok(None);
        }
        let Some(environment) = environment(plan) else {
            return Ok(None);
        };
        let mut file_facts = Vec::with_capacity(files.len());
        for path in files.keys() {
            let Some(stat) = StatKey::of_path(path).filter(|s| !s.is_racy()) else {
                return Ok(None);
            };
            file_facts.push(FileFact {
                path: path.clone(),
                real: crate::plan::inputs::real_path(path),
                stat,
            });
        }
        file_facts.sort_by(|a, b| a.path.cmp(&b.path));
        // Every object the command checked, read or stored: the outputs it found, and the
        // lock's item lists and sweep records (which a planned no-op stores again, so that a
        // damaged one is repaired, and `status` reads).
        let mut objects = store.seen_objects();
        let mut keys = Vec::new();
        for rec in results.iter().filter_map(|r| r.record.as_ref()) {
            keys.push(rec.key);
            objects.extend(rec.outputs.values().copied());
        }
        objects.sort();
        objects.dedup();
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get().min(8))
            .min((keys.len() + objects.len()) / FACTS_PER_THREAD + 1);
        let Some(runs) = StatDir::open(&store.root().join("runs")) else {
            return Ok(None);
        };
        let Some(entries) = each(&keys, threads, |k| {
            runs.stat_fanned(k, ".json").map(|st| (*k, st))
        }) else {
            return Ok(None);
        };
        let Some(object_facts) = each(&objects, threads, |d| {
            store.verified_stat(d).map(|st| (*d, st))
        }) else {
            return Ok(None);
        };
        let mut wanted = Vec::new();
        for (st, outputs) in publishing(plan, results) {
            for WantedResult { path, digest, .. } in
                wanted_results(ws, &st.name, st.kind.outputs(), outputs)?
            {
                let stat = match digest {
                    Some(d) => match store.known_stat(&path, &d) {
                        Some(k) => Some(k),
                        None => return Ok(None),
                    },
                    None if path.exists() => return Ok(None),
                    None => None,
                };
                wanted.push(ResultFact { path, stat });
            }
        }
        let Ok(lock) = std::fs::read(&ws.lock_file) else {
            return Ok(None);
        };
        Ok(Some(Facts {
            lock: Digest::of(&lock),
            files: file_facts,
            bulk: (entries.len(), object_facts.len()),
            entries,
            objects: object_facts,
            results: wanted,
            environment,
        }))
    }

    /// Whether every fact still holds; the bulk (entries, objects) is checked on up to
    /// `threads` threads ([`Facts::threads_for`]: one unless there are thousands).
    fn hold(&self, ws: &Workspace, store: &Store, threads: usize) -> bool {
        let lock_ok = std::fs::read(&ws.lock_file).is_ok_and(|b| Digest::of(&b) == self.lock);
        let files_ok = || {
            self.files.iter().all(|f| {
                StatKey::of_path(&f.path) == Some(f.stat)
                    && crate::plan::inputs::real_path(&f.path) == f.real
            })
        };
        let results_ok = || {
            self.results.iter().all(|r| match r.stat {
                Some(k) => StatKey::of_path(&r.path) == Some(k),
                None => !r.path.exists(),
            })
        };
        let threads = self.threads_for(threads);
        let entries_ok = || {
            all_hold_under(
                &store.root().join("runs"),
                &self.entries,
                threads,
                |dir, (k, st)| dir.stat_fanned(k, ".json") == Some(*st),
            )
        };
        let objects_ok = || {
            all_hold_under(
                &store.root().join("objects"),
                &self.objects,
                threads,
                |dir, (d, st)| dir.stat_fanned(d, "") == Some(*st),
            )
        };
        lock_ok
            && files_ok()
            && results_ok()
            && self.environment.iter().all(EnvFact::holds)
            && entries_ok()
            && objects_ok()
    }
}

impl Facts {
    /// How many threads checking the entries and objects is worth: one per
    /// [`FACTS_PER_THREAD`] (a check is one `fstatat`, a few microseconds; a thread start
    /// costs tens, and on a loaded machine waits for a core), at most `threads` and 8.
    fn threads_for(&self, threads: usize) -> usize {
        let bulk = self.entries.len() + self.objects.len();
        threads.clamp(1, 8).min(bulk / FACTS_PER_THREAD + 1)
    }
}

/// Entries and objects one thread checks before a second one pays for its start.
const FACTS_PER_THREAD: usize = 4096;

/// `f` of every item on up to `threads` threads, in item order; None if any is None.
fn each<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> Option<R> + Sync,
) -> Option<Vec<R>> {
    crate::base::par::ordered_map(items, threads, f)
        .into_iter()
        .map(Option::flatten)
        .collect()
}

/// Whether `holds` is true of every fact, each checked against the directory `dir` held
/// open, on up to `threads` threads.
fn all_hold_under<T: Sync>(
    dir: &Path,
    facts: &[T],
    threads: usize,
    holds: impl Fn(&StatDir, &T) -> bool + Sync,
) -> bool {
    StatDir::open(dir)
        .is_some_and(|dir| each(facts, threads, |f| holds(&dir, f).then_some(())).is_some())
}

/// What a command found, for its no-op record: the plan, each instance's result (a record
/// for every instance found in the run cache), the input files' digests and the store.
pub(crate) struct Seen<'a> {
    pub ws: &'a Workspace,
    pub plan: &'a Plan<'a>,
    pub results: &'a [InstanceResult],
    pub files: &'a HashMap<PathBuf, Digest>,
    pub store: &'a Store,
}

/// Writes the record of a run that completed every instance of its closure from the cache
/// and changed nothing (the caller decides that); writes nothing when a fact cannot be
/// pinned down by stat.
pub(crate) fn save_run(
    seen: &Seen,
    req: Request,
    (record, events): (&RunRecord, &[RunEvent]),
    record_json: &[u8],
    report_file: Option<&Path>,
) -> Result<(), EngineError> {
    debug_assert_eq!(req.command, Command::Run);
    // A replay writes only its own fields, which reading splices into this record: one
    // that would not take them is not recorded (the next run plans).
    if !splices(record_json) {
        return Ok(());
    }
    let log = crate::record::event_log::log_tails(events);
    save(seen, req, |facts, identity| {
        let head = RunNoop {
            format: FORMAT,
            identity,
            facts,
            report_file: report_file.map(PathBuf::from),
            ok: record.ok,
            cached: record
                .instances
                .iter()
                .filter(|i| i.status == crate::exec::Status::Cached.as_str())
                .count(),
            events: record.events.len(),
            log_len: log.len(),
        };
        encode(&head, &head.facts, &[&log, record_json])
    })
}

/// Writes the record of a status that found everything up to date (the caller decides
/// that); writes nothing when a fact cannot be pinned down by stat.
pub(crate) fn save_status<R: Serialize>(
    seen: &Seen,
    req: Request,
    report: &R,
) -> Result<(), EngineError> {
    debug_assert_eq!(req.command, Command::Status);
    save(seen, req, |facts, identity| {
        let head = StatusNoop {
            format: FORMAT,
            identity,
            facts,
            report,
        };
        encode(&head, &head.facts, &[])
    })
}

fn save(
    seen: &Seen,
    req: Request,
    encode: impl FnOnce(Facts, Digest) -> serde_json::Result<Vec<u8>>,
) -> Result<(), EngineError> {
    let Some(facts) = Facts::gather(seen)? else {
        return Ok(());
    };
    let bytes = encode(facts, identity(req, seen.plan.text.as_bytes()))
        .map_err(|e| EngineError::Failed(format!("no-op record: {e}")))?;
    seen.store
        .write_atomic(&record_path(seen.ws, req.command), &bytes)?;
    Ok(())
}

/// What replaying a no-op run gives back: its summary (how many instances were cached,
/// whether it succeeded, this run's duration), its run record when asked for (events,
/// instances, metrics, with this run's start time, duration and `-j`) and the file it
/// pointed people to.
pub struct Replayed {
    /// None unless the replay was asked for the full record.
    pub record: Option<RunRecord>,
    pub ok: bool,
    pub cached: usize,
    pub duration_ms: f64,
    pub report_file: Option<PathBuf>,
}

/// Replays the recorded no-op run of the baseline of `ws` if every fact it rested on still
/// holds: emits its events, writes the run record and returns what it did (with the full
/// record when `full`). None: there is no record for this request, or something changed;
/// the caller runs the ordinary way.
///
/// The run record in the no-op record is decoded only when `full` or when a sink needs the
/// events themselves ([`EventSink::replays_from_log`]); else the event log is written from
/// the lines the record keeps, and the record's bytes after them are not even read.
pub fn replay_run(
    ws: &Workspace,
    req: Request,
    jobs: usize,
    full: bool,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Option<Result<Replayed, EngineError>> {
    let t0 = Instant::now();
    let mut phases = crate::base::timing::Phases::start();
    let started_unix_ms = crate::base::clock::unix_ms();
    let text = std::fs::read(&ws.pipeline_file).ok()?;
    let head = RunHead::read(&record_path(ws, Command::Run))?;
    if (head.saved.format, head.saved.identity) != (FORMAT, identity(req, &text)) {
        return None;
    }
    phases.mark("no-op: read facts");
    let _lock = match crate::store::wslock::lock_workspace(ws, notice) {
        Ok(l) => l,
        Err(e) => return Some(Err(e)),
    };
    let store = Store::open(&ws.store_dir);
    store.clear_tmp();
    phases.mark("no-op: lock");
    let decode = full || !sink.replays_from_log();
    let facts = &head.saved.facts;
    // A large run's record is decoded on a second thread while the facts are checked; a
    // small one's takes less than the thread would cost to start.
    let (holds, decoded) = if decode && facts.threads_for(jobs.max(2)) > 1 {
        std::thread::scope(|scope| {
            let decoding = scope.spawn(|| head.run_record(&text));
            let holds = facts.hold(ws, &store, jobs);
            (holds, decoding.join().ok().flatten())
        })
    } else {
        let holds = facts.hold(ws, &store, jobs);
        let decoded = (holds && decode).then(|| head.run_record(&text));
        (holds, decoded.flatten())
    };
    if !holds || (decode && decoded.is_none()) {
        return None;
    }
    // Printed only when every fact held (the no-op tests tell a replay by it).
    phases.mark("no-op: check facts");
    let (mut record, events) = decoded.unzip();
    sink.replay(&crate::base::events::Replay {
        count: head.saved.events,
        events: events.as_deref().unwrap_or(&[]),
        log_tails: &head.bytes[head.log.clone()],
    });
    phases.mark("no-op: emit events");
    // This run's fields and the identity of the no-op record whose run record they are
    // read into (`run_record::read_record`): the bytes of the stored record with these
    // fields spliced in, without writing 120 KB (200 instances) that every replay repeats.
    let replayed = ReplayedRecord {
        replay_of: head.stat,
        jobs: jobs.max(1),
        ok: head.saved.ok,
        started_unix_ms,
        duration_ms: t0.elapsed().as_secs_f64() * 1000.0,
    };
    if let Some(r) = &mut record {
        r.jobs = replayed.jobs;
        r.started_unix_ms = replayed.started_unix_ms;
        r.duration_ms = replayed.duration_ms;
    }
    let written = serde_json::to_vec(&replayed)
        .map_err(|e| EngineError::Failed(format!("run record: {e}")))
        .and_then(|bytes| write_replayed(&store, &ws.record_file, &bytes));
    if let Err(e) = written {
        return Some(Err(e));
    }
    phases.mark("no-op: save run record");
    Some(Ok(Replayed {
        record,
        ok: replayed.ok,
        cached: head.saved.cached,
        duration_ms: replayed.duration_ms,
        report_file: head.saved.report_file,
    }))
}

/// How much of a record a replay reads first: the head, and for most pipelines the bulk
/// and the log lines, in one read.
const FIRST_READ: usize = 64 * 1024;

/// The room the first read is given: enough for what follows it to be read on in place for
/// most pipelines (up to about 300 instances), without moving the first 64 KB into a larger
/// buffer (a copy onto fresh pages, each a page fault), and under malloc's threshold for a
/// mapping of its own (which a `munmap` would free again).
const FIRST_ROOM: usize = 120 * 1024;

/// A run's no-op record as a replay reads it: up to the end of the log lines.
struct RunHead {
    /// The stat identity of the record file (of the file opened).
    stat: StatKey,
    file: std::fs::File,
    saved: RunNoop,
    /// The record's bytes up to the end of the log lines (at least).
    bytes: Vec<u8>,
    /// Where in `bytes` the event log's lines after their run fields are (kept in place:
    /// a copy was 55 KB for 200 instances, on fresh pages).
    log: std::ops::Range<usize>,
    /// Where the run record's JSON starts in the file.
    json_at: usize,
}

impl RunHead {
    /// The head, bulk and log lines of the run's no-op record at `path`; None if there is
    /// none, or it does not parse or is cut short.
    fn read(path: &Path) -> Option<RunHead> {
        let file = std::fs::File::open(path).ok()?;
        let stat = StatKey::of_file(&file)?;
        let size = usize::try_from(stat.size()).ok()?;
        let mut bytes = Vec::with_capacity(size.min(FIRST_ROOM));
        read_on(&file, &mut bytes, size.min(FIRST_READ))?;
        if !bytes.contains(&b'\n') && bytes.len() < size {
            read_on(&file, &mut bytes, size)?;
        }
        let (mut saved, start) = decode_head::<RunNoop>(&bytes)?;
        let log_at = start.checked_add(bulk_len(&saved.facts)?)?;
        let json_at = log_at.checked_add(saved.log_len)?;
        if json_at > size {
            return None;
        }
        if json_at > bytes.len() {
            read_on(&file, &mut bytes, json_at)?;
        }
        read_bulk(&mut saved.facts, &bytes[start..log_at])?;
        Some(RunHead {
            stat,
            file,
            saved,
            bytes,
            log: log_at..json_at,
            json_at,
        })
    }

    /// The run record after the log lines, and its events as the sink takes them; None if
    /// it cannot be read or does not parse, or is not of the pipeline file `text`.
    fn run_record(&self, text: &[u8]) -> Option<(RunRecord, Vec<RunEvent>)> {
        use std::os::unix::fs::FileExt;
        let size = usize::try_from(self.stat.size()).ok()?;
        let mut json = vec![0u8; size.checked_sub(self.json_at)?];
        self.file
            .read_exact_at(&mut json, self.json_at as u64)
            .ok()?;
        decode_record(&json, text)
    }
}

/// Reads on from where `bytes` ends (its length is the offset in `file`) until it holds the
/// first `n` bytes, into its spare room rather than zeroed room (64 KB zeroed cost a
/// replayed no-op 65 k instructions of its 1.7 M), grown at most once and in one `pread` when
/// the file gives it, where `read_to_end` would take four reads growing from 8 KB; None if
/// the file is shorter.
fn read_on(file: &std::fs::File, bytes: &mut Vec<u8>, n: usize) -> Option<()> {
    use std::os::fd::AsRawFd;
    bytes.reserve_exact(n.saturating_sub(bytes.len()));
    while bytes.len() < n {
        let have = bytes.len();
        // SAFETY: `pread` writes at most `n - have` bytes into the spare room after the `have`
        // bytes read, which the vector owns (its capacity is at least `n`); only the bytes it reports
        // written are counted into the length.
        let got = unsafe {
            libc::pread(
                file.as_raw_fd(),
                bytes.as_mut_ptr().add(have).cast(),
                n - have,
                have as libc::off_t,
            )
        };
        match got {
            0 => return None,
            // SAFETY: the `g` bytes after `have` were just written by `pread` (`g <= n - have`).
            g if g > 0 => unsafe { bytes.set_len(have + g as usize) },
            _ if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted => {}
            _ => return None,
        }
    }
    Some(())
}

/// A file's stat identity (of the file opened) and its bytes.
fn read_with_stat(path: &Path) -> Option<(StatKey, Vec<u8>)> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).ok()?;
    let stat = StatKey::of_file(&f)?;
    let mut bytes = Vec::new();
    f.read_to_end(&mut bytes).ok()?;
    Some((stat, bytes))
}

/// The run record (its JSON) that the run's no-op record of `ws` replays, and that record
/// file's stat identity; None if there is none of this format.
pub(crate) fn recorded_run(ws: &Workspace) -> Option<(StatKey, Vec<u8>)> {
    let (stat, bytes) = read_with_stat(&record_path(ws, Command::Run))?;
    let (saved, rest) = decode(&bytes, |h: &mut RunNoop| &mut h.facts)?;
    let json = rest.get(saved.log_len..)?;
    (saved.format == FORMAT).then(|| (stat, json.to_vec()))
}

/// The run record of a run's no-op record, and its events as the sink takes them; None if
/// it does not parse or is not of the pipeline file `text`.
fn decode_record(json: &[u8], text: &[u8]) -> Option<(RunRecord, Vec<RunEvent>)> {
    let record: RunRecord = serde_json::from_slice(json).ok()?;
    if record.pipeline_yaml.as_bytes() != text {
        return None;
    }
    let events = record
        .events
        .iter()
        .map(|e| {
            Some(RunEvent {
                seq: e.seq,
                stage: e.stage.clone(),
                instance: e.instance.clone(),
                kind: EventKind::parse(&e.kind)?,
                duration_ms: e.duration_ms,
                message: e.message.clone(),
                metrics: e.metrics.clone(),
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some((record, events))
}

/// The recorded up-to-date status report of the baseline of `ws`, if every fact it rested on
/// still holds. None: there is none for this request, or something changed.
pub fn replay_status<R: DeserializeOwned>(ws: &Workspace, req: Request) -> Option<R> {
    let mut phases = crate::base::timing::Phases::start();
    let text = std::fs::read(&ws.pipeline_file).ok()?;
    let bytes = std::fs::read(record_path(ws, Command::Status)).ok()?;
    let (saved, rest) = decode(&bytes, |h: &mut StatusNoop<R>| &mut h.facts)?;
    if !rest.is_empty() {
        return None;
    }
    if (saved.format, saved.identity) != (FORMAT, identity(req, &text)) {
        return None;
    }
    phases.mark("no-op: read facts");
    let store = Store::open(&ws.store_dir);
    // The CPUs are asked (the cgroup's quota files read) only when the facts are many
    // enough for a second thread.
    let threads = if saved.facts.threads_for(usize::MAX) > 1 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        1
    };
    if !saved.facts.hold(ws, &store, threads) {
        return None;
    }
    phases.mark("no-op: check facts");
    Some(saved.report)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stat(n: u8) -> StatKey {
        // Bytes that are a newline and a quote among others: the bulk is sliced, not split.
        StatKey::from_bytes(&[
            n, b'\n', b'"', 0, 0, 0, 0, 0, 9, 9, 9, 9, 9, 9, 9, 9, 1, 2, 3, 4, 5, 6, 7, 8, b'\n',
            0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        ])
    }

    fn facts() -> Facts {
        let entries = vec![(Digest::of(b"e1"), stat(1)), (Digest::of(b"e2"), stat(2))];
        let objects = vec![(Digest([b'\n'; 32]), stat(3))];
        Facts {
            lock: Digest::of(b"lock"),
            files: vec![FileFact {
                path: "/usr/bin/sh".into(),
                real: "/usr/bin/dash".into(),
                stat: stat(4),
            }],
            bulk: (entries.len(), objects.len()),
            entries,
            objects,
            results: vec![ResultFact {
                path: "results/a/x.txt".into(),
                stat: None,
            }],
            environment: Vec::new(),
        }
    }

    /// The request digest as records of this format were keyed before it was hashed from
    /// one buffer: one hasher update per length and per piece.
    fn digest_piece_by_piece(f: &RequestFields, reg: &Registry) -> Digest {
        let mut h = blake3::Hasher::new_derive_key("pipeline no-op request v1");
        let mut field = |b: &[u8]| {
            h.update(&(b.len() as u64).to_le_bytes());
            h.update(b);
        };
        field(f.command.as_str().as_bytes());
        field(f.exe);
        field(f.exe_stat);
        for k in reg.kinds() {
            field(k.name().as_bytes());
            field(&k.version().to_le_bytes());
            for (component, digest) in k.code() {
                field(component.as_bytes());
                field(digest.as_bytes());
            }
        }
        field(f.pipeline_file);
        field(&(f.targets.len() as u64).to_le_bytes());
        for t in f.targets {
            field(t.as_bytes());
        }
        field(&f.flags);
        Digest(*h.finalize().as_bytes())
    }

    #[test]
    fn the_request_digest_is_the_one_records_of_this_format_were_keyed_by() {
        let mut reg = Registry::new();
        crate::kinds::register(&mut reg);
        assert!(reg.kinds().count() > 1);
        let targets = ["a".to_string(), "b[k=1]".to_string()];
        let mut seen = Vec::new();
        for (command, targets, flags) in [
            (Command::Run, &targets[..], [0, 0, 0]),
            (Command::Status, &targets[..], [0, 0, 0]),
            (Command::Run, &targets[..1], [1, 0, 1]),
            (Command::Run, &[][..], [0, 1, 0]),
        ] {
            let f = RequestFields {
                command,
                exe: b"/usr/local/bin/pipeline",
                exe_stat: br#"{"dev":1,"ino":2}"#,
                pipeline_file: b"/w/pipeline.yaml",
                targets,
                flags,
            };
            assert_eq!(f.digest(&reg), digest_piece_by_piece(&f, &reg));
            let framed = f.framed(&reg);
            assert_eq!(
                (framed.len(), framed.capacity()),
                (f.len(&reg), f.len(&reg))
            );
            seen.push(f.digest(&reg));
        }
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 4, "each request has its own digest");
    }

    #[test]
    fn a_record_reads_back_its_facts_bulk_and_what_follows() {
        let head = RunNoop {
            format: FORMAT,
            identity: Digest::of(b"id"),
            facts: facts(),
            report_file: Some("results/r.md".into()),
            ok: true,
            cached: 2,
            events: 0,
            log_len: 0,
        };
        let tail = b"{\"a\":1}\n{\"b\":2}";
        let bytes = encode(&head, &head.facts, &[tail]).unwrap();
        let (back, rest) = decode(&bytes, |h: &mut RunNoop| &mut h.facts).unwrap();
        assert_eq!(back.facts, facts());
        assert_eq!(back.identity, head.identity);
        assert_eq!(back.report_file, head.report_file);
        assert_eq!(rest, tail);
        // 72 bytes a fact, after one JSON line.
        let line = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
        assert_eq!(bytes.len(), line + 3 * 72 + tail.len());
        // Cut inside the bulk: not a record.
        let cut = &bytes[..line + 100];
        assert!(decode(cut, |h: &mut RunNoop| &mut h.facts).is_none());
        let status = StatusNoop {
            format: FORMAT,
            identity: Digest::of(b"id"),
            facts: facts(),
            report: 7u32,
        };
        let bytes = encode(&status, &status.facts, &[]).unwrap();
        let (back, rest) = decode(&bytes, |h: &mut StatusNoop<u32>| &mut h.facts).unwrap();
        assert_eq!((back.facts, back.report, rest.len()), (facts(), 7, 0));
    }
}
