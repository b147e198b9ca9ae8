//! A workspace's latest run as one MCAP run archive (`pipeline archive`).
//!
//! The archive is built from the run record and the lock
//! (`engine::record::run_record::run_bundle`), the pipeline's file inputs
//! (`engine::plan::inputs`) and the environment. Nothing that depends on thread scheduling
//! reaches it (see [`crate::events`]), so two workspaces that run the same pipeline get the
//! same bytes except for the environment and the durations.

use crate::error::{RunArchiveError, failed, usage};
use crate::events::{canonical_events, split_label};
use crate::output::{check_output, default_path};
use archive::{ArtifactEntry, InputFile, Metric, RunArchive};
use engine::plan::{Plan, PlanOptions};
use engine::record::run_record::{RecordInstance, RunBundle};
use engine::store::Store;
use engine::store::lock::Lock;
use engine::{Registry, Workspace};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;

/// What to archive and how.
#[derive(Debug, Clone, Default)]
pub struct ArchiveOptions {
    /// Where to write [default: [`default_path`]].
    pub output: Option<PathBuf>,
    /// Keep the artifacts' bytes (else only their hashes; input files are always kept).
    pub with_bytes: bool,
    /// Replace an existing file at `output` (never one of the workspace's own).
    pub force: bool,
    /// The overrides the command was given: empty, or those of the archived run.
    pub set: Vec<String>,
    /// What the plan of the archived pipeline may accept.
    pub plan: PlanOptions,
    /// The tool that writes the archive, as the environment records it (`pipeline 0.1.0`).
    pub tool_version: String,
    /// The machine's parallelism, as the environment records it.
    pub threads: usize,
}

/// What `pipeline archive` wrote (its `--json`).
#[derive(Debug, Clone, Serialize)]
pub struct ArchiveSummary {
    pub path: String,
    pub bytes: u64,
    pub blake3: String,
    pub stages: usize,
    pub events: usize,
    pub artifacts: usize,
    pub artifacts_with_bytes: usize,
    pub inputs: usize,
    pub run_ok: bool,
}

/// Writes the latest run of `ws` (the baseline, or an experiment's view) as a run archive.
/// `notice` receives human notices (waiting for the workspace lock, a run that did not
/// complete).
pub fn archive_workspace(
    ws: &Workspace,
    reg: &Registry,
    opts: &ArchiveOptions,
    notice: &mut dyn FnMut(&str),
) -> Result<ArchiveSummary, RunArchiveError> {
    // No run yet: say so before touching the workspace (taking the lock creates artifacts/).
    engine::record::run_record::read_record(ws)?;
    // Held while reading, so that the record, the lock and the store come from one run.
    let _lock = engine::store::wslock::WorkspaceLock::acquire(&ws.store_dir, notice)
        .map_err(|e| failed(format!("cannot lock workspace {}: {e}", ws.dir.display())))?;
    let bundle = engine::record::run_record::run_bundle(ws)?;
    if !opts.set.is_empty() && opts.set != bundle.overrides {
        return Err(usage(format!(
            "the last run used {}; `pipeline archive` records that run as it was, so --set must \
             match it or be left out (to archive other values, `pipeline run` with them first)",
            describe_overrides(&bundle.overrides)
        )));
    }
    let run = build_archive(ws, reg, opts, &bundle)?;
    let bytes = archive::write_run_archive(&run)
        .map_err(|e| failed(format!("cannot write the archive: {e}")))?;
    let path = opts.output.clone().unwrap_or_else(|| default_path(ws));
    check_output(ws, &run, &path, opts.force, opts.output.is_none())?;
    engine::base::atomic::write_beside(&path, &bytes).map_err(engine::EngineError::from)?;
    if !bundle.record.ok {
        notice(
            "the archived run did not complete (a stage failed or was skipped); \
             `pipeline inspect` shows which, and `run --from-archive` will report it",
        );
    }
    Ok(ArchiveSummary {
        path: path.display().to_string(),
        bytes: bytes.len() as u64,
        blake3: blake3::hash(&bytes).to_hex().to_string(),
        stages: run
            .events
            .iter()
            .map(|e| e.stage.as_str())
            .collect::<BTreeSet<_>>()
            .len(),
        events: run.events.len(),
        artifacts: run.artifacts.len(),
        artifacts_with_bytes: run.artifacts.iter().filter(|e| e.bytes.is_some()).count(),
        inputs: run.inputs.len(),
        run_ok: bundle.record.ok,
    })
}

/// `--set K=V ...` as the flags were given, or "no --set overrides".
pub fn describe_overrides(o: &[String]) -> String {
    if o.is_empty() {
        "no --set overrides".to_string()
    } else {
        o.iter()
            .map(|s| format!("--set {s}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// The environment the run is archived from. These fields (and the durations) are the only
/// ones that may differ between two workspaces that run the same pipeline.
fn environment(
    ws: &Workspace,
    bundle: &RunBundle,
    opts: &ArchiveOptions,
) -> BTreeMap<String, String> {
    let git = |args: &[&str]| -> Option<String> {
        let out = std::process::Command::new("git")
            .arg("-C")
            .arg(&ws.dir)
            .args(args)
            .stderr(std::process::Stdio::null())
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty());
    let dirty = match &commit {
        None => "none".to_string(),
        Some(_) => match git(&["status", "--porcelain", "--untracked-files=no"]) {
            Some(s) if s.is_empty() => "no".to_string(),
            Some(_) => "yes".to_string(),
            None => "unknown".to_string(),
        },
    };
    BTreeMap::from([
        ("tool_version".to_string(), opts.tool_version.clone()),
        ("engine".to_string(), bundle.record.tool.clone()),
        (
            "git_commit".to_string(),
            commit.unwrap_or_else(|| "none".to_string()),
        ),
        ("git_dirty".to_string(), dirty),
        ("os".to_string(), std::env::consts::OS.to_string()),
        ("arch".to_string(), std::env::consts::ARCH.to_string()),
        ("threads".to_string(), opts.threads.to_string()),
        ("jobs".to_string(), bundle.record.jobs.to_string()),
    ])
}

fn split_override(o: &str) -> (String, String) {
    match o.split_once('=') {
        Some((k, v)) => (k.to_string(), v.to_string()),
        None => (o.to_string(), String::new()),
    }
}

/// Stages of the plan (indices) that the record's instances belong to, in plan order.
fn stages_in_record(plan: &Plan, instances: &[RecordInstance]) -> Vec<usize> {
    let names: BTreeSet<&str> = instances.iter().map(|i| i.stage.as_str()).collect();
    (0..plan.stages.len())
        .filter(|&s| names.contains(plan.stages[s].name.as_str()))
        .collect()
}

fn build_archive(
    ws: &Workspace,
    reg: &Registry,
    opts: &ArchiveOptions,
    bundle: &RunBundle,
) -> Result<RunArchive, RunArchiveError> {
    // The pipeline as it was run, resolved in this workspace: its file inputs are the files
    // the run read.
    let plan = engine::plan::plan_from_text(
        &bundle.pipeline_yaml,
        &bundle.pipeline_file,
        &ws.dir,
        reg,
        &bundle.overrides,
        opts.plan,
    )
    .map_err(|e| {
        usage(format!(
            "the pipeline file as last run no longer loads: {e}"
        ))
    })?;
    let inputs = input_files(ws, &plan, bundle)?;
    let order: BTreeMap<&str, usize> = plan
        .instances
        .iter()
        .enumerate()
        .map(|(n, i)| (i.label.as_str(), n))
        .collect();
    let events = canonical_events(
        &bundle.record.events,
        &order,
        &computed_durations(ws, bundle),
    )?;
    let mut metrics = Vec::new();
    for i in &bundle.record.instances {
        for (name, value) in &i.metrics {
            metrics.push(Metric {
                stage: i.stage.clone(),
                instance: split_label(&i.stage, &i.instance),
                name: name.clone(),
                value: *value,
            });
        }
    }
    Ok(RunArchive {
        started_unix_ms: bundle.record.started_unix_ms,
        pipeline_yaml: bundle.pipeline_yaml.clone(),
        overrides: bundle.overrides.iter().map(|o| split_override(o)).collect(),
        lock_yaml: bundle.lock_yaml.clone(),
        environment: environment(ws, bundle, opts),
        events,
        metrics,
        artifacts: artifacts(bundle, opts.with_bytes)?,
        inputs,
    })
}

/// How long each instance the run found in the run cache took when it was computed, as its
/// run-cache entry records it (label → ms): a fully cached run's archive still says what
/// each stage costs (entries written before the cache kept durations have none).
fn computed_durations(ws: &Workspace, bundle: &RunBundle) -> BTreeMap<String, f64> {
    let store = Store::open(&ws.store_dir);
    bundle
        .record
        .instances
        .iter()
        .filter(|i| i.status == "cached")
        .filter_map(|i| {
            let ms = store.run_entry(i.key.as_ref()?)?.computed_ms?;
            Some((i.instance.clone(), ms))
        })
        .collect()
}

/// The file inputs of the run's stages, read now, and checked against what the run read.
fn input_files(
    ws: &Workspace,
    plan: &Plan,
    bundle: &RunBundle,
) -> Result<Vec<InputFile>, RunArchiveError> {
    let in_run = stages_in_record(plan, &bundle.record.instances);
    // An archive is made to be shared: embed nothing from outside the workspace without
    // the same consent the run needed.
    engine::plan::inputs::check_confined(plan).map_err(usage)?;
    let mut inputs = Vec::new();
    for f in engine::plan::inputs::file_inputs(plan, &in_run) {
        if engine::store::tree::is_tree_path(&f.path) {
            return Err(usage(format!(
                "input `{}` is a directory or glob; run archives carry input files only (push the results to a remote instead)",
                f.text
            )));
        }
        let bytes = std::fs::read(&f.path).map_err(|e| {
            usage(format!(
                "cannot read input file `{}` ({}): {e}",
                f.text,
                f.path.display()
            ))
        })?;
        inputs.push(InputFile::new(f.text, bytes));
    }
    check_inputs_unchanged(ws, plan, bundle, &in_run, &inputs)?;
    Ok(inputs)
}

/// The files must still hold what the run read: compared with the digests in the lock, for
/// the stages whose every instance completed in this run (the lock keeps older blocks for
/// the others).
fn check_inputs_unchanged(
    ws: &Workspace,
    plan: &Plan,
    bundle: &RunBundle,
    in_run: &[usize],
    inputs: &[InputFile],
) -> Result<(), RunArchiveError> {
    if bundle.lock_yaml.is_empty() {
        return Ok(());
    }
    let lock = Lock::parse(&bundle.lock_yaml, &ws.lock_file.display().to_string())
        .map_err(|e| failed(e.to_string()))?;
    let completed: Vec<usize> = in_run
        .iter()
        .copied()
        .filter(|&s| {
            bundle
                .record
                .instances
                .iter()
                .filter(|i| i.stage == plan.stages[s].name)
                .all(|i| i.status == "executed" || i.status == "cached")
        })
        .collect();
    let store = Store::open(&ws.store_dir);
    let locked = engine::plan::inputs::locked_file_digests(plan, &lock, &store, &completed);
    for i in inputs {
        if let Some(d) = locked.get(&i.path)
            && d.hex() != i.blake3
        {
            return Err(failed(format!(
                "input file `{}` changed since the last run: the run read blake3 {}, the \
                 file now hashes to {}; run `pipeline run` again, then archive",
                i.path,
                d.hex(),
                i.blake3
            )));
        }
    }
    Ok(())
}

/// The run's artifacts, with their bytes from the store when `with_bytes`.
fn artifacts(bundle: &RunBundle, with_bytes: bool) -> Result<Vec<ArtifactEntry>, RunArchiveError> {
    let mut artifacts = Vec::new();
    for b in &bundle.artifacts {
        let bytes = if with_bytes {
            Some(bundle.read_artifact(&b.digest).map_err(|e| {
                failed(format!(
                    "artifact {}.{} ({}) cannot be read from the store: {e}; run `pipeline run` \
                     to restore it, or archive with --no-artifacts",
                    b.instance, b.output, b.file
                ))
            })?)
        } else {
            None
        };
        artifacts.push(ArtifactEntry {
            stage: b.stage.clone(),
            instance: split_label(&b.stage, &b.instance),
            output: b.output.clone(),
            file_name: b.file.clone(),
            blake3: b.digest.hex(),
            size: bytes.as_ref().map_or(b.size, |v| v.len() as u64),
            bytes,
        });
    }
    Ok(artifacts)
}
