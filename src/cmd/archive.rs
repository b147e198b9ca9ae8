//! `pipeline archive [-o FILE.mcap] [--no-artifacts]` writes the latest run as one MCAP run
//! archive, and `pipeline run --from-archive FILE.mcap` re-executes an archive in a fresh
//! workspace and compares the outputs with the archived hashes (the reviewer's check).
//!
//! The archive is built from the run record and the lock (`engine::record::run_record::run_bundle`), the
//! pipeline's file inputs (`engine::plan::inputs`) and the environment. Nothing that depends on
//! thread scheduling reaches it: events are stored in a canonical order (every `planned`
//! event, then each instance's events in plan order), so two workspaces that run the same
//! pipeline get the same bytes except for the environment and the durations.

use super::{default_jobs, print_json};
use crate::Global;
use crate::progress::progress_sink;
use archive::{
    ArtifactDifference, ArtifactEntry, EventKind, InputFile, Metric, RunArchive, RunEvent,
};
use engine::EngineError;
use engine::base::names::is_plain_file_name;
use engine::ops::run::RunOptions;
use engine::record::run_record::{RecordEvent, RecordInstance, RunBundle};
use engine::store::Store;
use engine::store::lock::Lock;
use engine::{Registry, Workspace};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct Args {
    /// Where to write the archive [default: <pipeline stem>.mcap in the workspace].
    #[arg(short = 'o', long = "output", value_name = "FILE.mcap")]
    pub output: Option<PathBuf>,
    /// Record only the artifacts' hashes, not their bytes (input files are always kept).
    #[arg(long)]
    pub no_artifacts: bool,
    /// Replace an existing file at -o (never the workspace's own files: pipeline file,
    /// locks, declared inputs, results/ and the store).
    #[arg(long)]
    pub force: bool,
}

/// A command failure: the message for people and the exit code.
struct CmdError {
    code: u8,
    message: String,
}

fn usage(message: impl Into<String>) -> CmdError {
    CmdError {
        code: 2,
        message: message.into(),
    }
}

fn failed(message: impl Into<String>) -> CmdError {
    CmdError {
        code: 1,
        message: message.into(),
    }
}

impl From<EngineError> for CmdError {
    fn from(e: EngineError) -> Self {
        CmdError {
            code: e.exit_code() as u8,
            message: e.to_string(),
        }
    }
}

fn report(f: CmdError) -> u8 {
    eprintln!("error: {}", f.message);
    f.code
}

/// What `pipeline archive --json` prints.
#[derive(Serialize)]
struct ArchiveSummary {
    path: String,
    bytes: u64,
    blake3: String,
    stages: usize,
    events: usize,
    artifacts: usize,
    artifacts_with_bytes: usize,
    inputs: usize,
    run_ok: bool,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> u8 {
    match archive_workspace(g, reg, &a) {
        Ok(()) => 0,
        Err(f) => report(f),
    }
}

fn archive_workspace(g: &Global, reg: &Registry, a: &Args) -> Result<(), CmdError> {
    // The baseline, or with --exp (or --set) an experiment's latest run.
    let (ws, _, _) = super::view(g).map_err(|code| CmdError {
        code,
        message: "cannot select the workspace".into(),
    })?;
    let quiet = g.quiet;
    let mut notice = |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    };
    // No run yet: say so before touching the workspace (taking the lock creates artifacts/).
    engine::record::run_record::read_record(&ws)?;
    // Held while reading, so that the record, the lock and the store come from one run.
    let _lock = engine::store::wslock::WorkspaceLock::acquire(&ws.store_dir, &mut notice)
        .map_err(|e| failed(format!("cannot lock workspace {}: {e}", ws.dir.display())))?;
    let bundle = engine::record::run_record::run_bundle(&ws)?;
    if !g.set.is_empty() && g.set != bundle.overrides {
        return Err(usage(format!(
            "the last run used {}; `pipeline archive` records that run as it was, so --set must \
             match it or be left out (to archive other values, `pipeline run` with them first)",
            describe_overrides(&bundle.overrides)
        )));
    }
    let run = build_archive(&ws, reg, g.plan_options(), &bundle, !a.no_artifacts)?;
    let bytes = archive::write_run_archive(&run)
        .map_err(|e| failed(format!("cannot write the archive: {e}")))?;

    let default_path = ws
        .lock_file
        .parent()
        .unwrap_or(&ws.dir)
        .join(format!("{}.mcap", ws.stem()));
    let path = a.output.clone().unwrap_or_else(|| default_path.clone());
    check_output(&ws, &run, &path, a.force, a.output.is_none())?;
    engine::base::atomic::write_beside(&path, &bytes).map_err(EngineError::from)?;

    let stages = run
        .events
        .iter()
        .map(|e| e.stage.as_str())
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let summary = ArchiveSummary {
        path: path.display().to_string(),
        bytes: bytes.len() as u64,
        blake3: blake3::hash(&bytes).to_hex().to_string(),
        stages,
        events: run.events.len(),
        artifacts: run.artifacts.len(),
        artifacts_with_bytes: run.artifacts.iter().filter(|e| e.bytes.is_some()).count(),
        inputs: run.inputs.len(),
        run_ok: bundle.record.ok,
    };
    if !bundle.record.ok {
        notice(
            "the archived run did not complete (a stage failed or was skipped); \
             `pipeline inspect` shows which, and `run --from-archive` will report it",
        );
    }
    if g.json {
        print_json(&summary);
    } else if !g.quiet {
        eprintln!(
            "wrote {}: {} bytes; {} stages, {} artifacts ({}), {} input file{}",
            summary.path,
            summary.bytes,
            summary.stages,
            summary.artifacts,
            if a.no_artifacts {
                "hashes only".to_string()
            } else {
                format!("{} with bytes", summary.artifacts_with_bytes)
            },
            summary.inputs,
            if summary.inputs == 1 { "" } else { "s" }
        );
    }
    Ok(())
}

/// Refuses an archive path that would destroy something: any of the workspace's own files
/// (its pipeline files and locks, the run's declared input files, anything under results/,
/// experiments/ or the store), even with `force`; and any other existing file unless `force`
/// or it is the previous archive at the default path (a file there that is not an MCAP
/// archive is refused too).
fn check_output(
    ws: &Workspace,
    run: &RunArchive,
    path: &Path,
    force: bool,
    default: bool,
) -> Result<(), CmdError> {
    let shown = path.display().to_string();
    let target = resolved(path);
    let base = ws.for_baseline();
    let ws_dir = resolved(&ws.dir);
    let mut own: Vec<PathBuf> = vec![
        resolved(&ws.pipeline_file),
        resolved(&ws.lock_file),
        resolved(&base.lock_file),
    ];
    for i in &run.inputs {
        own.push(resolved(&ws.dir.join(&i.path)));
    }
    // Every pipeline file and lock beside this one (other pipelines sharing the workspace).
    for e in std::fs::read_dir(&ws.dir).into_iter().flatten().flatten() {
        let p = e.path();
        if matches!(
            p.extension().and_then(|x| x.to_str()),
            Some("yaml" | "yml" | "lock")
        ) {
            own.push(resolved(&p));
        }
    }
    let own_dirs = [
        resolved(&ws.store_dir),
        resolved(&base.results_dir),
        resolved(&ws.results_dir),
        resolved(&base.experiments_dir()),
    ];
    // The default path is the archive's own place (an experiment's lies in its directory).
    if !default && (own.contains(&target) || own_dirs.iter().any(|d| target.starts_with(d))) {
        let what = if target.parent() == Some(ws_dir.as_path()) || own.contains(&target) {
            "one of the workspace's own files (pipeline file, lock or input of the run)"
        } else {
            "inside the workspace's store, results/ or experiments/"
        };
        return Err(usage(format!(
            "{shown}: refusing to write the archive there: it is {what}, which --force never \
             replaces; choose another path with -o"
        )));
    }
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(_) => return Ok(()),
    };
    if meta.is_dir() {
        return Err(usage(format!(
            "{shown}: is a directory; give a file name with -o"
        )));
    }
    let is_archive = || {
        let mut head = [0u8; 8];
        std::fs::File::open(path)
            .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
            .is_ok()
            && &head == b"\x89MCAP0\r\n"
    };
    let replaceable = force || (default && meta.is_file() && is_archive());
    if !replaceable {
        let what = if default {
            "exists and is not a previous run archive"
        } else {
            "exists"
        };
        return Err(usage(format!(
            "{shown}: the file {what}; refusing to overwrite it (add --force to replace it, or \
             choose another path with -o)"
        )));
    }
    Ok(())
}

/// `path` with its directory resolved (symlinks, `..`), and itself resolved when it exists:
/// two names of one file compare equal.
fn resolved(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let abs = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    };
    match (abs.parent(), abs.file_name()) {
        (Some(dir), Some(name)) => dir
            .canonicalize()
            .map(|d| d.join(name))
            .unwrap_or_else(|_| abs.clone()),
        _ => abs,
    }
}

fn describe_overrides(o: &[String]) -> String {
    if o.is_empty() {
        "no --set overrides".to_string()
    } else {
        o.iter()
            .map(|s| format!("--set {s}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// `(stage, matrix point)` of an instance label: `fig9_trial[error_rate=0.1,trial=7]` gives
/// `("fig9_trial", Some("error_rate=0.1,trial=7"))`, a plain stage `("learn", None)`.
fn split_label(stage: &str, label: &str) -> Option<String> {
    label
        .strip_prefix(stage)
        .and_then(|rest| rest.strip_prefix('['))
        .and_then(|rest| rest.strip_suffix(']'))
        .map(str::to_string)
}

fn event_kind(e: &RecordEvent) -> Result<EventKind, CmdError> {
    Ok(match e.kind.as_str() {
        "planned" => EventKind::Planned,
        "cached" => EventKind::Cached,
        "started" => EventKind::Started,
        "finished" => EventKind::Finished,
        "failed" => EventKind::Failed,
        "skipped" => EventKind::Skipped,
        other => {
            return Err(failed(format!(
                "the run record has an event of unknown kind `{other}` (instance {})",
                e.instance
            )));
        }
    })
}

/// The run's events in canonical order: every `planned` event first, then each instance's
/// other events, instances in plan order, each instance's events in the order they happened.
/// Sequence numbers are renumbered from 0. Durations are rounded to whole milliseconds.
fn canonical_events(
    events: &[RecordEvent],
    order: &BTreeMap<&str, usize>,
) -> Result<Vec<RunEvent>, CmdError> {
    let mut keyed = Vec::with_capacity(events.len());
    for e in events {
        let kind = event_kind(e)?;
        let phase = u8::from(kind != EventKind::Planned);
        let pos = order
            .get(e.instance.as_str())
            .copied()
            .unwrap_or(usize::MAX);
        keyed.push(((phase, pos, e.seq), e, kind));
    }
    keyed.sort_by_key(|(k, _, _)| *k);
    Ok(keyed
        .into_iter()
        .enumerate()
        .map(|(i, (_, e, kind))| RunEvent {
            seq: i as u64,
            stage: e.stage.clone(),
            instance: split_label(&e.stage, &e.instance),
            kind,
            duration_ms: e.duration_ms.map(|d| d.max(0.0).round() as u64),
            message: e.message.clone(),
        })
        .collect())
}

/// The environment the run is archived from. These fields (and the durations) are the only
/// ones that may differ between two workspaces that run the same pipeline.
fn environment(ws: &Workspace, bundle: &RunBundle) -> BTreeMap<String, String> {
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
        (
            "tool_version".to_string(),
            format!("pipeline {}", env!("CARGO_PKG_VERSION")),
        ),
        ("engine".to_string(), bundle.record.tool.clone()),
        (
            "git_commit".to_string(),
            commit.unwrap_or_else(|| "none".to_string()),
        ),
        ("git_dirty".to_string(), dirty),
        ("os".to_string(), std::env::consts::OS.to_string()),
        ("arch".to_string(), std::env::consts::ARCH.to_string()),
        ("threads".to_string(), default_jobs().to_string()),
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
fn stages_in_record(plan: &engine::plan::Plan, instances: &[RecordInstance]) -> Vec<usize> {
    let names: std::collections::BTreeSet<&str> =
        instances.iter().map(|i| i.stage.as_str()).collect();
    (0..plan.stages.len())
        .filter(|&s| names.contains(plan.stages[s].name.as_str()))
        .collect()
}

fn build_archive(
    ws: &Workspace,
    reg: &Registry,
    options: engine::plan::PlanOptions,
    bundle: &RunBundle,
    with_bytes: bool,
) -> Result<RunArchive, CmdError> {
    let record = &bundle.record;
    // The pipeline as it was run, resolved in this workspace: its file inputs are the files
    // the run read.
    let plan = engine::plan::plan_from_text(
        &bundle.pipeline_yaml,
        &bundle.pipeline_file,
        &ws.dir,
        reg,
        &bundle.overrides,
        options,
    )
    .map_err(|e| {
        usage(format!(
            "the pipeline file as last run no longer loads: {e}"
        ))
    })?;
    let in_run = stages_in_record(&plan, &record.instances);
    // An archive is made to be shared: embed nothing from outside the workspace without
    // the same consent the run needed.
    engine::plan::inputs::check_confined(&plan).map_err(usage)?;
    let mut inputs = Vec::new();
    for f in engine::plan::inputs::file_inputs(&plan, &in_run) {
        let bytes = std::fs::read(&f.path).map_err(|e| {
            usage(format!(
                "cannot read input file `{}` ({}): {e}",
                f.text,
                f.path.display()
            ))
        })?;
        inputs.push(InputFile::new(f.text, bytes));
    }
    // The files must still hold what the run read: compare with the digests in the lock, for
    // the stages whose every instance completed in this run (the lock keeps older blocks for
    // the others).
    if !bundle.lock_yaml.is_empty() {
        let lock = Lock::parse(&bundle.lock_yaml, &ws.lock_file.display().to_string())
            .map_err(|e| failed(e.to_string()))?;
        let completed: Vec<usize> = in_run
            .iter()
            .copied()
            .filter(|&s| {
                record
                    .instances
                    .iter()
                    .filter(|i| i.stage == plan.stages[s].name)
                    .all(|i| i.status == "executed" || i.status == "cached")
            })
            .collect();
        let store = Store::open(&ws.store_dir);
        let locked = engine::plan::inputs::locked_file_digests(&plan, &lock, &store, &completed);
        for i in &inputs {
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
    }

    let order: BTreeMap<&str, usize> = plan
        .instances
        .iter()
        .enumerate()
        .map(|(n, i)| (i.label.as_str(), n))
        .collect();
    let events = canonical_events(&record.events, &order)?;
    let mut metrics = Vec::new();
    for i in &record.instances {
        for (name, value) in &i.metrics {
            metrics.push(Metric {
                stage: i.stage.clone(),
                instance: split_label(&i.stage, &i.instance),
                name: name.clone(),
                value: *value,
            });
        }
    }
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
    Ok(RunArchive {
        pipeline_yaml: bundle.pipeline_yaml.clone(),
        overrides: bundle.overrides.iter().map(|o| split_override(o)).collect(),
        lock_yaml: bundle.lock_yaml.clone(),
        environment: environment(ws, bundle),
        events,
        metrics,
        artifacts,
        inputs,
    })
}

// ---------------------------------------------------------------------------------------
// pipeline run --from-archive

/// What `pipeline run --from-archive --json` prints.
#[derive(Serialize)]
struct RerunSummary {
    ok: bool,
    archive: String,
    /// The kept workspace (`--keep`), or null when it was removed.
    workspace: Option<String>,
    instances: usize,
    executed: usize,
    artifacts_compared: usize,
    differences: Vec<ArtifactDifference>,
    failures: Vec<engine::ops::run::Failure>,
    lock_matches: bool,
}

/// Re-executes the pipeline archived in `file` in a fresh workspace (a temporary directory,
/// or `keep`), and compares the outputs with the archived hashes. Exit 0 when every archived
/// artifact is reproduced and nothing else is produced, 1 otherwise, 2 when the archive
/// cannot be read or restored.
pub fn run_from_archive(
    g: &Global,
    reg: &Registry,
    file: &Path,
    jobs: Option<usize>,
    keep: Option<&Path>,
) -> u8 {
    match rerun(g, reg, file, jobs, keep) {
        Ok(code) => code,
        Err(f) => report(f),
    }
}

fn rerun(
    g: &Global,
    reg: &Registry,
    file: &Path,
    jobs: Option<usize>,
    keep: Option<&Path>,
) -> Result<u8, CmdError> {
    if !g.set.is_empty() {
        return Err(usage(
            "--set cannot be combined with --from-archive: the archive's own overrides are \
             re-applied (`pipeline inspect` lists them)",
        ));
    }
    if g.file.is_some() {
        return Err(usage(
            "-f cannot be combined with --from-archive: the archive holds its own pipeline file",
        ));
    }
    let shown = file.display().to_string();
    let bytes = std::fs::read(file).map_err(|e| usage(format!("cannot read {shown}: {e}")))?;
    let run = archive::read_run_archive(&bytes).map_err(|e| match e {
        archive::ArchiveError::HashMismatch { .. } => failed(format!(
            "{shown}: {e}; the archive is damaged (`pipeline inspect {shown}` lists every bad \
             attachment)"
        )),
        other => usage(format!("{shown}: {other}")),
    })?;
    if run.pipeline_yaml.is_empty() {
        return Err(usage(format!(
            "{shown}: the archive holds no pipeline file"
        )));
    }
    // The pipeline file's name comes from the lock (which records it), so that the restored
    // lock is named as the original was.
    let pipeline_name = Lock::parse(&run.lock_yaml, "archived lock")
        .ok()
        .map(|l| l.file)
        .filter(|f| is_plain_file_name(f))
        .unwrap_or_else(|| "pipeline.yaml".to_string());
    let layout = archive::restore_layout(
        &pipeline_name,
        blake3::hash(run.pipeline_yaml.as_bytes()).to_hex().as_str(),
        &run.inputs,
    )
    .map_err(|e| usage(format!("{shown}: {e}")))?;

    // The restore directory: a fresh temporary directory, or the --keep directory (new or
    // empty). Everything below is written inside it.
    let temp;
    let mut _registered = None;
    let root: PathBuf = match keep {
        Some(dir) => {
            if dir.exists() {
                let empty = std::fs::read_dir(dir)
                    .map_err(|e| usage(format!("--keep {}: {e}", dir.display())))?
                    .next()
                    .is_none();
                if !empty {
                    return Err(usage(format!(
                        "--keep {}: the directory is not empty; give a new or empty directory",
                        dir.display()
                    )));
                }
            }
            std::fs::create_dir_all(dir)
                .map_err(|e| failed(format!("--keep {}: {e}", dir.display())))?;
            dir.canonicalize()
                .map_err(|e| failed(format!("--keep {}: {e}", dir.display())))?
        }
        None => {
            temp = tempfile::Builder::new()
                .prefix("pipeline-from-archive-")
                .tempdir()
                .map_err(|e| failed(format!("cannot create a temporary directory: {e}")))?;
            // An interrupt removes it too.
            super::executor::install_interrupt_handler(
                &engine::exec::executor::Interrupt::default(),
            );
            _registered = Some(engine::base::scratch::register(temp.path()));
            temp.path().to_path_buf()
        }
    };
    let ws_dir = root.join(&layout.workspace);
    let write_new = |rel: &Path, data: &[u8]| -> Result<(), CmdError> {
        let path = root.join(rel);
        let io = |e: std::io::Error| failed(format!("restoring {}: {e}", path.display()));
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        use std::io::Write;
        // create_new: never follows or replaces anything already there.
        let mut f = std::fs::File::options()
            .write(true)
            .create_new(true)
            .open(&path)
            .map_err(io)?;
        f.write_all(data).map_err(io)
    };
    std::fs::create_dir_all(&ws_dir)
        .map_err(|e| failed(format!("restoring {}: {e}", ws_dir.display())))?;
    write_new(&layout.pipeline_file, run.pipeline_yaml.as_bytes())?;
    let mut restored: BTreeMap<String, PathBuf> = BTreeMap::new();
    for (input, (text, rel)) in run.inputs.iter().zip(&layout.files) {
        let abs = root.join(rel);
        if !abs.exists() {
            write_new(rel, &input.bytes)?;
        }
        restored.insert(text.clone(), abs);
    }

    let overrides: Vec<String> = run
        .overrides
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    // A run with overrides was an experiment: it re-runs as one (under the name its
    // overrides give), so that the kept workspace answers to the same --set flags.
    let base = Workspace::for_pipeline_file(&root.join(&layout.pipeline_file));
    let ws = if overrides.is_empty() {
        base
    } else {
        let name = engine::plan::sweep::overrides_name(&overrides);
        base.for_experiment(&name).ok_or_else(|| {
            usage(format!(
                "{shown}: its overrides do not make an experiment name (`{name}`)"
            ))
        })?
    };
    let mut plan = engine::plan::load(&ws.pipeline_file, reg, &overrides, g.plan_options())
        .map_err(|e| {
            usage(format!(
                "{shown}: the archived pipeline does not load in this version of pipeline: {e}"
            ))
        })?;
    // Every file the plan reads must come from the archive, and is read from its restored
    // copy (this also covers absolute paths, which the restored pipeline file still names).
    let all: Vec<usize> = (0..plan.stages.len()).collect();
    for f in engine::plan::inputs::file_inputs(&plan, &all) {
        if !restored.contains_key(&f.text) {
            return Err(usage(format!(
                "{shown}: the archived pipeline reads `{}`, which the archive does not hold",
                f.text
            )));
        }
    }
    engine::plan::inputs::remap_file_inputs(&mut plan, &restored);
    // Every file input now reads a restored copy below the restore directory (an absolute
    // or `../` path of the original included).
    plan.allow_paths.push(root.clone());

    // The archived run's stages are the targets (a run of a subset re-runs that subset).
    let mut targets = Vec::new();
    for e in &run.events {
        if !targets.contains(&e.stage) {
            targets.push(e.stage.clone());
        }
    }
    for t in &targets {
        if plan.stage_index(t).is_none() {
            return Err(usage(format!(
                "{shown}: the archive has events of stage `{t}`, which its pipeline file does \
                 not declare"
            )));
        }
    }
    if targets.len() == plan.stages.len() {
        targets.clear();
    }
    let opts = RunOptions {
        targets,
        force: Vec::new(),
        jobs: jobs.unwrap_or_else(default_jobs).max(1),
        // Re-executing is the point of --from-archive: nothing is read from a remote.
        ..Default::default()
    };
    let mut sink = progress_sink(g);
    let quiet = g.quiet;
    let mut notice = |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    };
    let report = engine::ops::run::run(&ws, &plan, &opts, sink.as_mut(), &mut notice)?;
    drop(sink);

    let rerun_artifacts: Vec<ArtifactEntry> = report
        .instances
        .iter()
        .flat_map(|i| {
            i.outputs.iter().map(move |(name, o)| ArtifactEntry {
                stage: i.stage.clone(),
                instance: split_label(&i.stage, &i.instance),
                output: name.clone(),
                file_name: o.file.clone(),
                blake3: o.digest.hex(),
                size: o.size,
                bytes: None,
            })
        })
        .collect();
    let differences = archive::compare_artifacts(&run.artifacts, &rerun_artifacts);
    let lock_text = std::fs::read_to_string(&ws.lock_file).unwrap_or_default();
    let lock_matches = lock_text == run.lock_yaml;
    let ok = differences.is_empty() && report.ok;
    let kept = keep.map(|_| ws.dir.display().to_string());

    if g.json {
        print_json(&RerunSummary {
            ok,
            archive: shown.clone(),
            workspace: kept.clone(),
            instances: report.executed + report.cached + report.failed + report.skipped,
            executed: report.executed,
            artifacts_compared: run.artifacts.len(),
            differences: differences.clone(),
            failures: report.failures.clone(),
            lock_matches,
        });
    } else {
        for f in &report.failures {
            eprintln!("error: re-run: stage {} failed: {}", f.instance, f.message);
        }
        const SHOWN: usize = 20;
        for (n, d) in differences.iter().enumerate().take(SHOWN) {
            let lead = if n == 0 {
                "first difference"
            } else {
                "difference"
            };
            eprintln!("{lead}: {d}");
        }
        if differences.len() > SHOWN {
            eprintln!("... and {} more differences", differences.len() - SHOWN);
        }
        if !lock_matches && !quiet {
            eprintln!(
                "note: the re-run's lock differs from the archived one{}",
                first_line_difference(&run.lock_yaml, &lock_text)
                    .map(|(n, a, b)| format!(" (line {n}: archived `{a}`, re-run `{b}`)"))
                    .unwrap_or_default()
            );
        }
        if let Some(dir) = &kept
            && !quiet
        {
            eprintln!("note: kept the restored workspace in {dir}");
            if !overrides.is_empty() {
                eprintln!(
                    "note: the archived run used {}; give the same flags to commands there",
                    describe_overrides(&overrides)
                );
            }
            if run.inputs.iter().any(|i| Path::new(&i.path).is_absolute()) {
                eprintln!(
                    "note: its pipeline file names absolute input paths; the restored copies \
                     are under {}",
                    root.join(archive::ABSOLUTE_DIR).display()
                );
            }
        }
        if ok && !quiet {
            eprintln!(
                "ok: re-executed {shown} ({} instances, {} executed): all {} archived \
                 artifacts reproduced bit for bit",
                report.executed + report.cached,
                report.executed,
                run.artifacts.len()
            );
        } else if !ok {
            eprintln!(
                "error: the re-run does not reproduce {shown}: {} difference{} in {} archived \
                 artifacts{}",
                differences.len(),
                if differences.len() == 1 { "" } else { "s" },
                run.artifacts.len(),
                if report.ok {
                    String::new()
                } else {
                    format!(", {} failed", report.failed + report.skipped)
                }
            );
        }
    }
    Ok(if ok { 0 } else { 1 })
}

/// The first line (1-based) where two texts differ, with both lines.
fn first_line_difference(a: &str, b: &str) -> Option<(usize, String, String)> {
    let mut la = a.lines();
    let mut lb = b.lines();
    for n in 1.. {
        match (la.next(), lb.next()) {
            (None, None) => return None,
            (x, y) if x == y => {}
            (x, y) => {
                return Some((
                    n,
                    x.unwrap_or("<end>").to_string(),
                    y.unwrap_or("<end>").to_string(),
                ));
            }
        }
    }
    None
}
