//! `pipeline verify`: check the store and `results/` against the lock without executing;
//! `pipeline verify --rerun`: recompute everything into a fresh temporary store and compare
//! bit for bit with the lock, naming the first stage, output (and matrix item) that differ.

use crate::base::canonical::Digest;
use crate::base::events::EventSink;
use crate::exec::Status;
use crate::exec::executor::ExecutorChoice;
use crate::exec::probe::hash_file_inputs;
use crate::exec::runner::{Execution, Schedule, execute};
use crate::kind::published;
use crate::ops::run::RunOptions;
use crate::ops::status::diff_reasons;
use crate::plan::{Plan, PlanStage, Source};
use crate::store::error::EngineError;
use crate::store::key::cache_key;
use crate::store::lock::{InstanceRecord, ItemsRecord, Lock, LockStage, is_group};
use crate::store::locks::old_records;
use crate::store::workspace::Workspace;
use crate::store::{ObjectState, Store};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;

#[derive(Debug, Clone, Serialize)]
pub struct Problem {
    pub stage: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub instance: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output: Option<String>,
    pub message: String,
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut at = self.instance.clone().unwrap_or_else(|| self.stage.clone());
        if let Some(o) = &self.output {
            at = format!("{at}.{o}");
        }
        write!(f, "{at}: {}", self.message)
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct VerifyReport {
    pub ok: bool,
    pub rerun: bool,
    pub stages: usize,
    pub instances: usize,
    pub objects_checked: usize,
    /// In stage order: the first one is the first difference.
    pub problems: Vec<Problem>,
}

/// A stage's lock block and its previous instance records by label.
type OldStage = (Option<LockStage>, BTreeMap<String, InstanceRecord>);

fn problem(stage: &str, instance: Option<&str>, output: Option<&str>, message: String) -> Problem {
    Problem {
        stage: stage.into(),
        instance: instance.map(Into::into),
        output: output.map(Into::into),
        message,
    }
}

fn load_lock(ws: &Workspace) -> Result<Lock, EngineError> {
    let name = ws
        .lock_file
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let text = std::fs::read_to_string(&ws.lock_file).map_err(|e| {
        EngineError::Failed(format!(
            "cannot read {} ({e}); run `pipeline run` first",
            ws.lock_file.display()
        ))
    })?;
    Ok(Lock::parse(&text, &name)?)
}

/// Checks that the lock still describes the pipeline file: each instance's key, recomputed
/// from the current params, seeds, file inputs and the lock's upstream outputs, equals the
/// recorded one. Returns the previous records per stage for further checks.
fn check_lock_matches(
    plan: &Plan,
    lock: &Lock,
    store: &Store,
    problems: &mut Vec<Problem>,
    items_required: bool,
    unexpanded: &[String],
) -> Result<Vec<OldStage>, EngineError> {
    let all: Vec<usize> = (0..plan.stages.len()).collect();
    let files = hash_file_inputs(plan, store, &all).map_err(EngineError::Input)?;
    let hint = if lock.overrides != plan.overrides {
        format!(
            " (the lock was written with overrides {:?}, this check uses {:?})",
            lock.overrides, plan.overrides
        )
    } else {
        String::new()
    };
    let check = KeyCheck {
        plan,
        lock,
        store,
        files: &files,
        hint,
        items_required,
        unexpanded,
    };
    let olds = plan
        .stages
        .iter()
        .map(|st| check.stage(st, problems))
        .collect();
    check.blocks_not_planned(problems);
    Ok(olds)
}

/// One check of a lock's keys against a plan (see [`check_lock_matches`]).
struct KeyCheck<'a> {
    plan: &'a Plan<'a>,
    lock: &'a Lock,
    store: &'a Store,
    files: &'a HashMap<PathBuf, Digest>,
    /// Said after every mismatch: the overrides differ.
    hint: String,
    /// A matrix stage without its items object is a problem (not for `lock_matches`).
    items_required: bool,
    /// Sweep groups whose detail is not in this store.
    unexpanded: &'a [String],
}

impl KeyCheck<'_> {
    /// The previous records of one stage, with the problems of its lock block.
    fn stage(&self, st: &PlanStage, problems: &mut Vec<Problem>) -> OldStage {
        let hint = &self.hint;
        if st
            .group
            .as_ref()
            .is_some_and(|g| self.unexpanded.contains(g))
        {
            // A sweep group without its detail in this store: checked as a whole after a
            // rerun (see `verify_rerun`).
            return (None, BTreeMap::new());
        }
        let (entry, records) = old_records(Some(self.lock), &st.name, self.store);
        let Some(e) = &entry else {
            problems.push(problem(
                &st.name,
                None,
                None,
                "not in the lock; run `pipeline run`".into(),
            ));
            return (entry, records);
        };
        if e.kind != st.kind.name() || e.version != st.kind.version() {
            problems.push(problem(
                &st.name,
                None,
                None,
                format!(
                    "lock has kind `{}` v{}, pipeline has `{}` v{}{hint}",
                    e.kind,
                    e.version,
                    st.kind.name(),
                    st.kind.version()
                ),
            ));
            return (entry, records);
        }
        if let Some(c) = e.count
            && c != st.instances.len()
        {
            problems.push(problem(
                &st.name,
                None,
                None,
                format!(
                    "lock has {c} instances, pipeline has {}{hint}",
                    st.instances.len()
                ),
            ));
        }
        if e.is_matrix() && records.is_empty() && self.items_required {
            problems.push(problem(
                &st.name,
                None,
                None,
                "per-item detail (items object) is missing from the store or corrupt".into(),
            ));
        }
        problems.extend(self.keys(st, e, &records));
        (entry, records)
    }

    /// The first instance of `st` whose recomputed key differs from its record (with how
    /// many differ), if one does.
    fn keys(
        &self,
        st: &PlanStage,
        e: &LockStage,
        records: &BTreeMap<String, InstanceRecord>,
    ) -> Option<Problem> {
        let (plan, hint) = (self.plan, &self.hint);
        let mut mismatched = 0usize;
        let mut first: Option<Problem> = None;
        for i in st.instances.clone() {
            let inst = &plan.instances[i];
            let Some(old) = records.get(&inst.label) else {
                if e.is_matrix() && !records.is_empty() {
                    mismatched += 1;
                    first.get_or_insert_with(|| {
                        problem(
                            &st.name,
                            Some(&inst.label),
                            None,
                            format!("instance not in the lock{hint}"),
                        )
                    });
                }
                continue;
            };
            // Reads a sweep member whose group's detail is not in this store: its key can
            // only be checked by a rerun (which compares its outputs).
            if self.reads_unexpanded(i) {
                continue;
            }
            let inputs = self.lock_inputs(i);
            let key = cache_key(
                st.kind.name(),
                st.kind.version(),
                st.kind.code(),
                &inst.params,
                inst.seed,
                &inputs,
            );
            if key != old.key {
                mismatched += 1;
                if first.is_none() {
                    let why = diff_reasons(plan, i, Some(e), Some(old), Some(&inputs));
                    let why = if why.is_empty() {
                        "cache key differs".to_string()
                    } else {
                        why.join("; ")
                    };
                    first = Some(problem(
                        &st.name,
                        Some(&inst.label)
                            .filter(|_| st.is_matrix())
                            .map(|s| s.as_str()),
                        None,
                        format!("lock no longer matches the pipeline file: {why}{hint}"),
                    ));
                }
            }
        }
        let mut p = first?;
        if mismatched > 1 {
            p.message = format!(
                "{} ({mismatched} of {} instances differ)",
                p.message,
                st.instances.len()
            );
        }
        Some(p)
    }

    fn reads_unexpanded(&self, i: usize) -> bool {
        let plan = self.plan;
        plan.instances[i]
            .inputs
            .iter()
            .flat_map(|i| &i.sources)
            .any(|src| {
                matches!(src, Source::Stage { stage, .. }
                    if plan.stages[*stage].group.as_ref().is_some_and(|g| self.unexpanded.contains(g)))
            })
    }

    /// Instance `i`'s input digests as the lock has them: file inputs as they are now,
    /// upstream outputs as the lock records them.
    fn lock_inputs(&self, i: usize) -> BTreeMap<String, Digest> {
        let plan = self.plan;
        let mut inputs = BTreeMap::new();
        for input in &plan.instances[i].inputs {
            let ds: Option<Vec<Digest>> = input
                .sources
                .iter()
                .map(|src| match src {
                    Source::File { path, .. } => self.files.get(path).copied(),
                    Source::Stage { stage, output } => self
                        .lock
                        .stage(&plan.stages[*stage].name)
                        .and_then(|u| u.outputs.get(output).copied()),
                })
                .collect();
            let d = ds.map(|ds| {
                if ds.len() == 1 {
                    ds[0]
                } else {
                    Digest::of_list(&ds)
                }
            });
            if let Some(d) = d {
                inputs.insert(input.name.clone(), d);
            }
        }
        inputs
    }

    /// Lock blocks the plan has no stage (or sweep group) for.
    fn blocks_not_planned(&self, problems: &mut Vec<Problem>) {
        let plan = self.plan;
        for (name, _) in &self.lock.stages {
            if is_group(name) {
                if !plan.stages.iter().any(|s| s.group.as_deref() == Some(name)) {
                    problems.push(problem(
                        name,
                        None,
                        None,
                        "a sweep group in the lock that no stage of the pipeline file reads".into(),
                    ));
                }
                continue;
            }
            if plan.stage_index(name).is_none() {
                problems.push(problem(
                    name,
                    None,
                    None,
                    "in the lock but not in the pipeline file".into(),
                ));
            }
        }
    }
}

/// Whether `lock` still describes `plan` (recomputed keys equal the recorded ones), without
/// reading any artifact: the problems found, empty if it does. `pipeline exp show` calls an
/// experiment whose lock no longer matches the pipeline file *stale*.
pub fn lock_matches(plan: &Plan, lock: &Lock, store: &Store) -> Result<Vec<Problem>, EngineError> {
    let (lock, unexpanded) = lock.expand(store);
    let mut problems = Vec::new();
    check_lock_matches(plan, &lock, store, &mut problems, false, &unexpanded)?;
    Ok(problems)
}

/// Verifies without executing: lock vs pipeline file, every object (re-hashed), results/.
pub fn verify(ws: &Workspace, plan: &Plan) -> Result<VerifyReport, EngineError> {
    let store = Store::open(&ws.store_dir);
    let (lock, unexpanded) = load_lock(ws)?.expand(&store);
    let mut problems = Vec::new();
    for g in &unexpanded {
        problems.push(problem(
            g,
            None,
            None,
            "the sweep group's object is missing from the store or corrupt; `pipeline run` rewrites it (or `verify --rerun` checks it)".into(),
        ));
    }
    let olds = check_lock_matches(plan, &lock, &store, &mut problems, true, &unexpanded)?;
    let mut objects = 0;
    for (st, (entry, records)) in plan.stages.iter().zip(&olds) {
        let Some(entry) = entry else { continue };
        if entry.is_matrix()
            && !records.is_empty()
            && matrix_outputs(plan, st, records) != entry.outputs
        {
            problems.push(problem(
                &st.name,
                None,
                None,
                "the lock's output digests do not match its items object".into(),
            ));
        }
        objects += check_objects(plan, st, records, &store, &mut problems);
        // An experiment that did not publish its results (a sweep member run without
        // --publish) has no results/ to check.
        let unpublished = ws.experiment.is_some() && !ws.results_dir.exists();
        if !st.is_matrix()
            && st.group.is_none()
            && !unpublished
            && let Some(r) = records.get(&st.name)
        {
            check_results(ws, st, r, &store, &mut problems);
        }
    }
    interrupted(ws, &mut problems);
    let _ = store.save_stat_cache();
    Ok(VerifyReport {
        ok: problems.is_empty(),
        rerun: false,
        stages: plan.stages.len(),
        instances: plan.instances.len(),
        objects_checked: objects,
        problems,
    })
}

/// What an interrupted command left ([`crate::ops::pending`]): a promote's marker, temp
/// files under `results/`. The next `pipeline run` settles both.
fn interrupted(ws: &Workspace, problems: &mut Vec<Problem>) {
    if let Some(name) = crate::ops::pending::interrupted_promote(ws) {
        problems.push(problem(
            "exp promote",
            None,
            None,
            format!(
                "`exp promote {name}` was interrupted; the next `pipeline run` (or `exp promote`, `exp rm`) finishes it or rolls it back"
            ),
        ));
    }
    // The next run looks for them only where a command that writes under results left its
    // mark (see `ops::pending`); one found without (a file named inside results/ by hand,
    // `archive -o results/...`) is for whoever put it there.
    let settled = crate::ops::pending::may_have_strays(ws);
    for p in crate::ops::pending::stray_results(ws) {
        let shown = p.strip_prefix(&ws.dir).unwrap_or(&p).display().to_string();
        let then = if settled {
            "the next `pipeline run` removes it"
        } else {
            "remove it"
        };
        problems.push(problem(
            "results",
            None,
            None,
            format!("stray temp file {shown}, left by an interrupted write; {then}"),
        ));
    }
}

/// A matrix stage's output digests as its items (the records) give them.
fn matrix_outputs(
    plan: &Plan,
    st: &PlanStage,
    records: &BTreeMap<String, InstanceRecord>,
) -> BTreeMap<String, Digest> {
    st.kind
        .outputs()
        .iter()
        .map(|o| {
            let ds: Vec<Digest> = st
                .instances
                .clone()
                .filter_map(|i| records.get(&plan.instances[i].label))
                .filter_map(|r| r.outputs.get(o.name).copied())
                .collect();
            (o.name.to_string(), Digest::of_list(&ds))
        })
        .collect()
}

/// Re-hashes every object the records of `st` name; the first three missing or corrupt
/// ones are problems. Returns how many were checked.
fn check_objects(
    plan: &Plan,
    st: &PlanStage,
    records: &BTreeMap<String, InstanceRecord>,
    store: &Store,
    problems: &mut Vec<Problem>,
) -> usize {
    let mut objects = 0;
    let mut reported = 0;
    for i in st.instances.clone() {
        let label = &plan.instances[i].label;
        let Some(r) = records.get(label) else {
            continue;
        };
        for (name, d) in &r.outputs {
            objects += 1;
            let state = store.check(d, true);
            if state != ObjectState::Ok && reported < 3 {
                reported += 1;
                let what = if state == ObjectState::Missing {
                    "missing from the store"
                } else {
                    "corrupt in the store (moved to artifacts/corrupt/)"
                };
                problems.push(problem(
                    &st.name,
                    Some(label).filter(|_| st.is_matrix()).map(|s| s.as_str()),
                    Some(name),
                    format!(
                        "object {} is {what}; `pipeline run` recomputes it",
                        &d.hex()[..12]
                    ),
                ));
            }
        }
    }
    objects
}

/// A plain stage's published copies against its record.
fn check_results(
    ws: &Workspace,
    st: &PlanStage,
    r: &InstanceRecord,
    store: &Store,
    problems: &mut Vec<Problem>,
) {
    for (o, d) in published(st.kind.outputs(), &r.outputs) {
        let Some(path) = ws.result_path(&st.name, o.file) else {
            continue;
        };
        match store.hash_file(&path) {
            Ok(h) if h == d => {}
            Ok(_) => problems.push(problem(
                &st.name,
                None,
                Some(o.name),
                format!("results/{}/{} differs from the lock", st.name, o.file),
            )),
            Err(_) => problems.push(problem(
                &st.name,
                None,
                Some(o.name),
                format!("results/{}/{} is missing", st.name, o.file),
            )),
        }
    }
}

/// Recomputes every stage into a fresh temporary store and compares with the lock.
pub fn verify_rerun(
    ws: &Workspace,
    plan: &Plan,
    jobs: usize,
    sink: &mut dyn EventSink,
) -> Result<VerifyReport, EngineError> {
    let opts = RunOptions {
        jobs,
        ..Default::default()
    };
    verify_rerun_with(ws, plan, &opts, sink)
}

/// [`verify_rerun`] on the executor of `opts` (its `jobs`, `executor` and `interrupt`; the
/// targets and forced stages are ignored: everything is recomputed). On a cluster the
/// scratch store lies inside the workspace's store directory, which every node sees.
pub fn verify_rerun_with(
    ws: &Workspace,
    plan: &Plan,
    opts: &RunOptions,
    sink: &mut dyn EventSink,
) -> Result<VerifyReport, EngineError> {
    let ws_store = Store::open(&ws.store_dir);
    let (lock, unexpanded) = load_lock(ws)?.expand(&ws_store);
    let mut problems = Vec::new();
    // Without the workspace's store (a fresh clone in CI) matrix items and sweep groups
    // cannot be checked one by one before the rerun; their detail is compared through the
    // items and group digests after it.
    let olds = check_lock_matches(plan, &lock, &ws_store, &mut problems, false, &unexpanded)?;
    let report = |problems: Vec<Problem>, objects_checked| VerifyReport {
        ok: problems.is_empty(),
        rerun: true,
        stages: plan.stages.len(),
        instances: plan.instances.len(),
        objects_checked,
        problems,
    };
    if !problems.is_empty() {
        // Comparing outputs of different computations would only add noise.
        return Ok(report(problems, 0));
    }
    let tmp = scratch_store(ws, opts)?;
    // Removed by the interrupt handler too (dropped before `tmp`, declared after it).
    let _registered = crate::base::scratch::register(tmp.path());
    let fresh = Store::open(tmp.path());
    let all: Vec<usize> = (0..plan.stages.len()).collect();
    let files = hash_file_inputs(plan, &fresh, &all).map_err(EngineError::Input)?;
    let schedule = Schedule {
        stages: &all,
        force: &[],
        jobs: opts.jobs.max(1),
        first_seq: 0,
        executor: &opts.executor,
        interrupt: &opts.interrupt,
        // Recomputing is the point: nothing is read from a remote, the store is empty.
        read_through: None,
        locked: None,
    };
    let exec = execute(plan, &fresh, &files, &schedule, sink);
    if exec.interrupted {
        return Err(EngineError::Interrupted(exec.notes.join("; ")));
    }
    let mut objects = 0;
    for (st, (entry, records)) in plan.stages.iter().zip(&olds) {
        if let Some(entry) = entry {
            objects += compare_stage(plan, st, entry, records, &exec, &mut problems);
        }
    }
    // Sweep groups as a whole: the rerun's group blocks against the lock's (this also
    // covers groups whose detail was not in the workspace's store).
    if plan.stages.iter().any(|s| s.group.is_some()) {
        let fresh_lock = crate::record::lock::build_lock(plan, &exec, None, &fresh)?;
        compare_groups(&lock, &fresh_lock, &unexpanded, &mut problems);
    }
    Ok(report(problems, objects))
}

/// The temporary store a rerun computes into: in the system's temp directory, or for a
/// cluster inside the workspace's store directory (which every node sees).
fn scratch_store(ws: &Workspace, opts: &RunOptions) -> Result<tempfile::TempDir, EngineError> {
    let mut tmp = tempfile::Builder::new();
    tmp.prefix("pipeline-verify-");
    match opts.executor {
        ExecutorChoice::Local => tmp.tempdir(),
        ExecutorChoice::Slurm(_) => {
            std::fs::create_dir_all(&ws.store_dir).and_then(|()| tmp.tempdir_in(&ws.store_dir))
        }
    }
    .map_err(|e| EngineError::Failed(format!("cannot create a temporary store: {e}")))
}

/// One stage's rerun against its lock block: every instance reran, every output (and, for
/// a matrix stage, the items object) the same. Returns how many outputs were compared.
fn compare_stage(
    plan: &Plan,
    st: &PlanStage,
    entry: &LockStage,
    records: &BTreeMap<String, InstanceRecord>,
    exec: &Execution,
    problems: &mut Vec<Problem>,
) -> usize {
    if let Some(i) = st
        .instances
        .clone()
        .find(|&i| !matches!(exec.results[i].status, Status::Executed | Status::Cached))
    {
        let msg = match &exec.results[i].status {
            Status::Failed(m) => format!("failed on rerun: {m}"),
            Status::Skipped(m) => format!("not rerun: {m}"),
            _ => "not rerun".into(),
        };
        problems.push(problem(
            &st.name,
            Some(&plan.instances[i].label)
                .filter(|_| st.is_matrix())
                .map(|s| s.as_str()),
            None,
            msg,
        ));
        return 0;
    }
    let new: Vec<&InstanceRecord> = st
        .instances
        .clone()
        .filter_map(|i| exec.results[i].record.as_ref())
        .collect();
    let problems_before = problems.len();
    let mut objects = 0;
    for o in st.kind.outputs() {
        objects += new.len();
        if let Some(p) = compare_output(st, o.name, entry, records, &new) {
            problems.push(p);
        }
    }
    if st.is_matrix() && problems.len() == problems_before {
        // Same outputs; the items object also covers every instance's key, seed and params.
        let items = ItemsRecord {
            stage: st.name.clone(),
            kind: st.kind.name().to_string(),
            version: st.kind.version(),
            items: new.iter().map(|r| (*r).clone()).collect(),
        };
        if entry.items != Some(Digest::of(&items.to_bytes())) {
            problems.push(problem(
                &st.name,
                None,
                None,
                "outputs match but the per-instance detail (keys, params, seeds) differs from the lock; run `pipeline run` to rewrite it".into(),
            ));
        }
    }
    objects
}

/// Output `output` of a rerun stage (its records `new`) against the lock: the problem, if
/// it differs, naming the first differing item of a matrix stage when the old records are
/// known.
fn compare_output(
    st: &PlanStage,
    output: &str,
    entry: &LockStage,
    records: &BTreeMap<String, InstanceRecord>,
    new: &[&InstanceRecord],
) -> Option<Problem> {
    let ds: Vec<Digest> = new
        .iter()
        .filter_map(|r| r.outputs.get(output).copied())
        .collect();
    let got = if st.is_matrix() {
        Digest::of_list(&ds)
    } else {
        ds.first().copied().unwrap_or(Digest([0; 32]))
    };
    let Some(want) = entry.outputs.get(output) else {
        return Some(problem(
            &st.name,
            None,
            Some(output),
            "output not in the lock".into(),
        ));
    };
    if got == *want {
        return None;
    }
    if !st.is_matrix() {
        return Some(problem(
            &st.name,
            None,
            Some(output),
            format!(
                "differs on rerun: lock {}, rerun {}",
                &want.hex()[..12],
                &got.hex()[..12]
            ),
        ));
    }
    let differs = |r: &&&InstanceRecord| {
        records
            .get(&r.label)
            .and_then(|old| old.outputs.get(output))
            != r.outputs.get(output)
    };
    let first = new.iter().find(differs);
    let differing = new.iter().filter(differs).count();
    Some(match first {
        Some(r) if !records.is_empty() => problem(
            &st.name,
            Some(&r.label),
            Some(output),
            format!(
                "differs on rerun ({differing} of {} items differ; first shown)",
                new.len()
            ),
        ),
        _ => problem(
            &st.name,
            None,
            Some(output),
            "differs on rerun (per-item detail is not in this store, so the item cannot be named)"
                .into(),
        ),
    })
}

/// The rerun's sweep group blocks against the lock's.
fn compare_groups(lock: &Lock, fresh: &Lock, unexpanded: &[String], problems: &mut Vec<Problem>) {
    for (name, want) in lock.stages.iter().filter(|(n, _)| is_group(n)) {
        let Some(got) = fresh.stage(name) else {
            continue;
        };
        if got.outputs != want.outputs {
            problems.push(problem(
                name,
                None,
                None,
                if unexpanded.contains(name) {
                    "the sweep's outputs differ on rerun (its per-stage detail is not in this store, so the stage cannot be named)".into()
                } else {
                    "the sweep's outputs differ on rerun".into()
                },
            ));
        } else if got.items != want.items {
            problems.push(problem(
                name,
                None,
                None,
                "outputs match but the sweep's per-stage detail (keys, params, seeds) differs from the lock; run `pipeline run` to rewrite it".into(),
            ));
        }
    }
}
