//! `pipeline run`: lock the workspace, execute what is out of date, then write the lock,
//! publish `results/` and save the run record.

use crate::canonical::Digest;
use crate::error::EngineError;
use crate::events::EventSink;
use crate::lockfile::{ItemsRecord, Lock, LockStage};
use crate::plan::Plan;
use crate::record::{RecordEvent, RecordInstance, RecordOutput, RunRecord, record_path};
use crate::remote::{ReadThrough, ReadThroughReport, Remote};
use crate::runner::{Execution, Schedule, Status, execute, hash_file_inputs};
use crate::store::Store;
use crate::transfer::{TransferReport, push_computed};
use crate::workspace::Workspace;
use crate::wslock::WorkspaceLock;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::time::Instant;

#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Stages to build (with what they need); empty = all.
    pub targets: Vec<String>,
    /// Stages to execute even if cached.
    pub force: Vec<String>,
    /// Worker threads (at least 1).
    pub jobs: usize,
    /// A remote cache to read through: a local miss is looked up there before it executes.
    pub remote: Option<Remote>,
    /// With `remote`: upload what this run computed (write-through).
    pub push: bool,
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
    pub executed: usize,
    pub cached: usize,
    pub failed: usize,
    pub skipped: usize,
    pub failures: Vec<Failure>,
    pub notes: Vec<String>,
    pub lock_changed: bool,
    /// Paths of results/ files written (relative to the workspace).
    pub published: Vec<String>,
    pub instances: Vec<RecordInstance>,
    /// Every event of the run, in order (the same stream the progress display saw).
    pub events: Vec<RecordEvent>,
    pub duration_ms: f64,
    /// What the remote did (`run --remote`), if there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteRunReport>,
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

/// Runs the pipeline in its workspace. `notice` receives human notices (waiting for the
/// workspace lock, corrupt objects found).
pub fn run(
    ws: &Workspace,
    plan: &Plan,
    opts: &RunOptions,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Result<RunReport, EngineError> {
    let t0 = Instant::now();
    let started_unix_ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0);
    let targets = plan
        .resolve_targets(&opts.targets)
        .map_err(EngineError::Usage)?;
    let force = plan
        .resolve_targets(&opts.force)
        .map_err(EngineError::Usage)?;
    let stages = plan.closure(&targets);

    let _lock = WorkspaceLock::acquire(&ws.store_dir, notice).map_err(|e| {
        EngineError::Failed(format!(
            "cannot lock workspace {}: {e}",
            ws.store_dir.display()
        ))
    })?;
    let store = Store::open(&ws.store_dir);
    store.clear_tmp();
    let files = hash_file_inputs(plan, &store, &stages).map_err(EngineError::Input)?;
    let old_lock = read_lock(ws, notice);

    let read_through = opts.remote.clone().map(ReadThrough::new);
    let schedule = Schedule {
        stages: &stages,
        force: &force,
        jobs: opts.jobs.max(1),
        first_seq: 0,
        read_through: read_through.as_ref(),
    };
    let mut exec = execute(plan, &store, &files, &schedule, sink);
    if exec.corrupt_inputs > 0 {
        // A corrupt input object was found on read and quarantined: one more pass finds it
        // missing, recomputes its producer and then the stages that failed on it.
        notice(&format!(
            "{} stage(s) found a corrupt input object; recomputing it",
            exec.corrupt_inputs
        ));
        let mut first = exec.notes.clone();
        let mut events = std::mem::take(&mut exec.events);
        let next_seq = events.len() as u64;
        let again = Schedule {
            force: &[],
            first_seq: next_seq,
            ..schedule
        };
        exec = execute(plan, &store, &files, &again, sink);
        first.append(&mut exec.notes);
        exec.notes = first;
        events.append(&mut exec.events);
        exec.events = events;
    }
    if let Some(rt) = &read_through {
        exec.notes.append(&mut rt.take_notes());
    }
    for n in &exec.notes {
        notice(n);
    }

    let lock = build_lock(plan, &exec, old_lock.as_ref(), &store)?;
    let remote_report = match (&opts.remote, &read_through) {
        (Some(remote), Some(rt)) => {
            let pushed = opts
                .push
                .then(|| write_through(plan, &exec, &lock, &store, remote));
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
        _ => None,
    };
    let text = lock.render();
    let lock_changed =
        std::fs::read_to_string(&ws.lock_file).ok().as_deref() != Some(text.as_str());
    if lock_changed {
        write_beside(&ws.lock_file, text.as_bytes())?;
    }
    let published = publish(ws, plan, &exec, &store)?;
    let instances = record_instances(plan, &exec, &store);
    let failures: Vec<Failure> = plan
        .instances
        .iter()
        .zip(&exec.results)
        .filter_map(|(i, r)| match &r.status {
            Status::Failed(m) => Some(Failure {
                instance: i.label.clone(),
                message: m.clone(),
            }),
            _ => None,
        })
        .collect();
    let skipped = exec.count(|s| matches!(s, Status::Skipped(_)));
    let ok = failures.is_empty() && skipped == 0;
    let duration_ms = t0.elapsed().as_secs_f64() * 1000.0;
    let record = RunRecord {
        tool: format!("pipeline-engine {}", env!("CARGO_PKG_VERSION")),
        pipeline_file: plan.file.clone(),
        pipeline_yaml: plan.text.clone(),
        overrides: plan.overrides.clone(),
        targets: opts.targets.clone(),
        forced: opts.force.clone(),
        jobs: opts.jobs.max(1),
        ok,
        started_unix_ms,
        duration_ms,
        events: exec.events.iter().map(RecordEvent::from).collect(),
        instances,
    };
    let bytes =
        serde_json::to_vec(&record).map_err(|e| EngineError::Failed(format!("run record: {e}")))?;
    store.write_atomic(&record_path(ws), &bytes)?;
    store.save_stat_cache()?;
    let report = RunReport {
        ok,
        executed: exec.count(|s| *s == Status::Executed),
        cached: exec.count(|s| *s == Status::Cached),
        failed: failures.len(),
        skipped,
        failures,
        notes: exec.notes.clone(),
        lock_changed,
        published,
        instances: record.instances,
        events: record.events,
        duration_ms,
        remote: remote_report,
    };
    Ok(report)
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

/// The workspace's lock, if present and readable (an unreadable one is reported and replaced).
pub fn read_lock(ws: &Workspace, notice: &mut dyn FnMut(&str)) -> Option<Lock> {
    let text = std::fs::read_to_string(&ws.lock_file).ok()?;
    let name = ws
        .lock_file
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    match Lock::parse(&text, &name) {
        Ok(l) => Some(l),
        Err(e) => {
            notice(&format!("ignoring unreadable lock: {e}"));
            None
        }
    }
}

/// The new lock: fresh blocks for stages completed in this run, the old blocks for stages
/// this run did not complete (not targeted, or failed), in plan order.
pub fn build_lock(
    plan: &Plan,
    exec: &Execution,
    old: Option<&Lock>,
    store: &Store,
) -> Result<Lock, EngineError> {
    let mut stages = Vec::new();
    for st in &plan.stages {
        let records: Option<Vec<_>> = st
            .instances
            .clone()
            .map(|i| exec.results[i].record.clone())
            .collect();
        let entry = match records {
            Some(records) => Some(lock_stage(st, records, store)?),
            None => old.and_then(|l| l.stage(&st.name).cloned()),
        };
        if let Some(e) = entry {
            stages.push((st.name.clone(), e));
        }
    }
    Ok(Lock {
        file: plan.file.clone(),
        seed: plan.seed,
        overrides: plan.overrides.clone(),
        stages,
    })
}

fn lock_stage(
    st: &crate::plan::PlanStage,
    mut records: Vec<crate::lockfile::InstanceRecord>,
    store: &Store,
) -> Result<LockStage, EngineError> {
    let kind = st.kind.name().to_string();
    let version = st.kind.version();
    if !st.is_matrix() {
        let r = records.remove(0);
        return Ok(LockStage {
            kind,
            version,
            seed: Some(r.seed),
            params: Some(r.params),
            inputs: r.inputs,
            key: Some(r.key),
            count: None,
            items: None,
            outputs: r.outputs,
        });
    }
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
    let items = ItemsRecord {
        stage: st.name.clone(),
        kind: kind.clone(),
        version,
        items: records,
    };
    let count = items.items.len();
    let items_digest = store.put(&items.to_bytes())?;
    Ok(LockStage {
        kind,
        version,
        seed: None,
        params: None,
        inputs: BTreeMap::new(),
        key: None,
        count: Some(count),
        items: Some(items_digest),
        outputs,
    })
}

/// Copies the published outputs of the plain stages this run completed to
/// `results/<stage>/<file>`, rewriting only files whose content differs.
fn publish(
    ws: &Workspace,
    plan: &Plan,
    exec: &Execution,
    store: &Store,
) -> Result<Vec<String>, EngineError> {
    let mut written = Vec::new();
    for st in plan.stages.iter().filter(|s| !s.is_matrix()) {
        let Some(rec) = &exec.results[st.instances.start].record else {
            continue;
        };
        for o in st.kind.outputs().iter().filter(|o| o.publish) {
            let Some(d) = rec.outputs.get(o.name) else {
                continue;
            };
            let Some(path) = ws.result_path(&st.name, o.file) else {
                return Err(EngineError::Failed(format!(
                    "refusing to publish `{}`/`{}`: not a plain name",
                    st.name, o.file
                )));
            };
            if store.hash_file(&path).ok().as_ref() == Some(d) {
                continue;
            }
            let bytes = store.get(d)?;
            write_beside(&path, &bytes)?;
            written.push(format!("results/{}/{}", st.name, o.file));
        }
    }
    Ok(written)
}

/// Writes `bytes` to `path` through a temp file in the same directory and a rename.
pub fn write_beside(path: &Path, bytes: &[u8]) -> Result<(), EngineError> {
    let io = |e: std::io::Error| EngineError::Failed(format!("writing {}: {e}", path.display()));
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".pipeline-tmp-")
        .tempfile_in(dir)
        .map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

fn record_instances(plan: &Plan, exec: &Execution, store: &Store) -> Vec<RecordInstance> {
    let mut out = Vec::new();
    for (inst, r) in plan.instances.iter().zip(&exec.results) {
        if r.status == Status::NotInRun {
            continue;
        }
        let kind = plan.stages[inst.stage].kind;
        let outputs = r
            .record
            .iter()
            .flat_map(|rec| rec.outputs.iter())
            .map(|(name, d)| {
                let file = kind
                    .outputs()
                    .iter()
                    .find(|o| o.name == name)
                    .map(|o| o.file)
                    .unwrap_or("")
                    .to_string();
                let size = std::fs::metadata(store.object_path(d))
                    .map(|m| m.len())
                    .unwrap_or(0);
                (
                    name.clone(),
                    RecordOutput {
                        file,
                        digest: *d,
                        size,
                    },
                )
            })
            .collect();
        out.push(RecordInstance {
            stage: plan.stages[inst.stage].name.clone(),
            instance: inst.label.clone(),
            kind: kind.name().to_string(),
            status: r.status.as_str().to_string(),
            message: match &r.status {
                Status::Failed(m) | Status::Skipped(m) => Some(m.clone()),
                _ => None,
            },
            seed: Some(inst.seed),
            key: r.record.as_ref().map(|rec| rec.key),
            outputs,
            metrics: r.metrics.clone(),
            duration_ms: r.duration_ms,
        });
    }
    out
}
