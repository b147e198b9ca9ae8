//! A workspace's latest run as one MCAP run archive (`pipeline archive`).
//!
//! The archive is built from the run record and the lock
//! (`engine::record::run_record::run_bundle`), the pipeline's file inputs
//! (`engine::plan::inputs`) and the environment. Nothing that depends on thread scheduling
//! reaches it (see [`crate::events`]), so two workspaces that run the same pipeline get the
//! same bytes except for the environment and the durations.
//!
//! The archive is written straight into a temp file beside its path, then renamed: the
//! artifacts' and input files' bytes are read one at a time as the writer reaches them
//! ([`WorkspaceBytes`]), so memory stays about the largest attachment, not the archive.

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
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufWriter, Seek, SeekFrom};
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
    let (run, input_paths) = build_archive(ws, reg, opts, &bundle)?;
    let path = opts.output.clone().unwrap_or_else(|| default_path(ws));
    check_output(ws, &run, &path, opts.force, opts.output.is_none())?;
    let mut source = WorkspaceBytes {
        bundle: &bundle,
        with_bytes: opts.with_bytes,
        input_paths,
        failure: None,
    };
    let (size, blake3) = write_file(&path, &run, &mut source)?;
    if !bundle.record.ok {
        notice(
            "the archived run did not complete (a stage failed or was skipped); \
             `pipeline inspect` shows which, and `run --from-archive` will report it",
        );
    }
    Ok(ArchiveSummary {
        path: path.display().to_string(),
        bytes: size,
        blake3,
        stages: run
            .events
            .iter()
            .map(|e| e.stage.as_str())
            .collect::<BTreeSet<_>>()
            .len(),
        events: run.events.len(),
        artifacts: run.artifacts.len(),
        artifacts_with_bytes: if opts.with_bytes {
            run.artifacts.len()
        } else {
            0
        },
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

/// The archive without the bytes of its artifacts and input files, and the input files'
/// paths (in the archive's order), which [`WorkspaceBytes`] reads them from.
fn build_archive(
    ws: &Workspace,
    reg: &Registry,
    opts: &ArchiveOptions,
    bundle: &RunBundle,
) -> Result<(RunArchive, Vec<PathBuf>), RunArchiveError> {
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
    let (inputs, input_paths) = input_files(ws, &plan, bundle)?;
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
    let run = RunArchive {
        started_unix_ms: bundle.record.started_unix_ms,
        pipeline_yaml: bundle.pipeline_yaml.clone(),
        overrides: bundle.overrides.iter().map(|o| split_override(o)).collect(),
        lock_yaml: bundle.lock_yaml.clone(),
        environment: environment(ws, bundle, opts),
        events,
        metrics,
        artifacts: artifacts(bundle),
        inputs,
    };
    Ok((run, input_paths))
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

/// The file inputs of the run's stages, hashed now (their bytes are not kept) and checked
/// against what the run read, with the paths they were read from.
fn input_files(
    ws: &Workspace,
    plan: &Plan,
    bundle: &RunBundle,
) -> Result<(Vec<InputFile>, Vec<PathBuf>), RunArchiveError> {
    let in_run = stages_in_record(plan, &bundle.record.instances);
    // An archive is made to be shared: embed nothing from outside the workspace without
    // the same consent the run needed.
    engine::plan::inputs::check_confined(plan).map_err(usage)?;
    let mut inputs = Vec::new();
    let mut paths = Vec::new();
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
        let mut input = InputFile::new(f.text, bytes);
        input.bytes = Vec::new();
        inputs.push(input);
        paths.push(f.path);
    }
    check_inputs_unchanged(ws, plan, bundle, &in_run, &inputs)?;
    Ok((inputs, paths))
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

/// The run's artifacts, without their bytes ([`WorkspaceBytes`] reads them from the store).
fn artifacts(bundle: &RunBundle) -> Vec<ArtifactEntry> {
    bundle
        .artifacts
        .iter()
        .map(|b| ArtifactEntry {
            stage: b.stage.clone(),
            instance: split_label(&b.stage, &b.instance),
            output: b.output.clone(),
            file_name: b.file.clone(),
            blake3: b.digest.hex(),
            size: b.size,
            bytes: None,
        })
        .collect()
}

/// Writes the archive into a temp file beside `path`, then renames it there; returns the
/// file's size and blake3 (hex).
fn write_file(
    path: &std::path::Path,
    run: &RunArchive,
    source: &mut WorkspaceBytes<'_>,
) -> Result<(u64, String), RunArchiveError> {
    let engine_error = |e| RunArchiveError::from(engine::EngineError::from(e));
    let mut file = engine::base::atomic::Beside::create(path).map_err(engine_error)?;
    let written = archive::write_run_archive_to(run, source, BufWriter::new(file.file()));
    if let Some(e) = source.failure.take() {
        return Err(e);
    }
    let out = written.map_err(|e| failed(format!("cannot write the archive: {e}")))?;
    let flushed = out.into_inner().map(|_| ()).map_err(|e| e.into_error());
    flushed.map_err(|e| engine_error(file.error(e)))?;
    let hashed = (|| {
        let f = file.file();
        f.seek(SeekFrom::Start(0))?;
        let mut h = blake3::Hasher::new();
        let size = std::io::copy(f, &mut h)?;
        Ok((size, h.finalize().to_hex().to_string()))
    })();
    let (size, blake3) = hashed.map_err(|e| engine_error(file.error(e)))?;
    file.persist().map_err(engine_error)?;
    Ok((size, blake3))
}

/// The bytes of an archive's attachments as the writer reaches them: artifacts from the
/// store (all of them, or none with `--no-artifacts`), input files from the workspace, read
/// again (the writer checks them against the hashes taken when the archive was built).
struct WorkspaceBytes<'b> {
    bundle: &'b RunBundle,
    with_bytes: bool,
    /// Per input file of the archive (same order): where it is read from.
    input_paths: Vec<PathBuf>,
    /// Why a read failed, said as the command says it (the writer gets a bare error).
    failure: Option<RunArchiveError>,
}

impl WorkspaceBytes<'_> {
    /// Keeps `e` to report and gives the writer an error that stops it.
    fn fail(&mut self, e: RunArchiveError) -> archive::ArchiveError {
        let stopped = archive::ArchiveError::InvalidInput {
            what: "attachment".into(),
            reason: e.to_string(),
        };
        self.failure = Some(e);
        stopped
    }
}

impl archive::AttachmentBytes for WorkspaceBytes<'_> {
    fn has_artifact_bytes(&self, _: usize, _: &ArtifactEntry) -> bool {
        self.with_bytes
    }

    fn artifact_bytes<'e>(
        &mut self,
        index: usize,
        _: &'e ArtifactEntry,
    ) -> Result<Cow<'e, [u8]>, archive::ArchiveError> {
        let b = &self.bundle.artifacts[index];
        match self.bundle.read_artifact(&b.digest) {
            Ok(bytes) => Ok(Cow::Owned(bytes)),
            Err(e) => Err(self.fail(failed(format!(
                "artifact {}.{} ({}) cannot be read from the store: {e}; run `pipeline run` \
                 to restore it, or archive with --no-artifacts",
                b.instance, b.output, b.file
            )))),
        }
    }

    fn input_bytes<'e>(
        &mut self,
        index: usize,
        i: &'e InputFile,
    ) -> Result<Cow<'e, [u8]>, archive::ArchiveError> {
        let path = &self.input_paths[index];
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) => {
                let e = usage(format!(
                    "cannot read input file `{}` ({}): {e}",
                    i.path,
                    path.display()
                ));
                return Err(self.fail(e));
            }
        };
        if blake3::hash(&bytes).to_hex().as_str() != i.blake3 {
            return Err(self.fail(failed(format!(
                "input file `{}` changed while it was archived; archive again",
                i.path
            ))));
        }
        Ok(Cow::Owned(bytes))
    }
}
