//! `pipeline run --from-archive FILE.mcap [--keep DIR]`: the archive restored into a fresh
//! workspace (a temporary directory, or `keep`), its pipeline re-executed with the archived
//! overrides, and every output compared with the archived hashes.

use crate::error::{RunArchiveError, failed, usage};
use crate::events::split_label;
use archive::{ArtifactDifference, ArtifactEntry, RestoreLayout, RunArchive, RunArchiveFile};
use engine::base::events::EventSink;
use engine::base::names::is_plain_file_name;
use engine::ops::run::{Failure, RunOptions, RunReport};
use engine::plan::{Plan, PlanOptions};
use engine::store::lock::Lock;
use engine::{Registry, Workspace};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How to re-execute.
#[derive(Debug, Clone, Default)]
pub struct RerunOptions {
    /// Worker threads (at least 1).
    pub jobs: usize,
    /// Restore into this directory (new or empty) and keep it; else a temporary directory,
    /// removed at the end (and on Ctrl-C, through `engine::base::scratch`).
    pub keep: Option<PathBuf>,
    /// What the restored pipeline's plan may accept.
    pub plan: PlanOptions,
    /// Run the archive's `command` stages (each printed before the run); without it an
    /// archive that has any is refused: an archive is data until its reader says otherwise.
    pub allow_commands: bool,
}

/// What a re-execution found. Its JSON is what `pipeline run --from-archive --json` prints.
#[derive(Debug, Clone, Serialize)]
pub struct RerunReport {
    /// Every archived artifact reproduced, nothing else produced, no stage failed.
    pub ok: bool,
    /// The archive, as named.
    pub archive: String,
    /// The kept workspace (`keep`), or null when it was removed.
    pub workspace: Option<String>,
    pub instances: usize,
    pub executed: usize,
    pub artifacts_compared: usize,
    pub differences: Vec<ArtifactDifference>,
    pub failures: Vec<Failure>,
    pub lock_matches: bool,
    /// Instances found in the cache of the fresh workspace.
    #[serde(skip)]
    pub cached: usize,
    /// Instances that failed or were skipped.
    #[serde(skip)]
    pub not_completed: usize,
    /// Whether the re-run itself completed (no stage failed or was skipped).
    #[serde(skip)]
    pub run_ok: bool,
    /// The first line where the re-run's lock differs from the archived one: (1-based
    /// line, archived, re-run).
    #[serde(skip)]
    pub lock_difference: Option<(usize, String, String)>,
    /// The archived run's overrides, as `KEY=VALUE`.
    #[serde(skip)]
    pub overrides: Vec<String>,
    /// Where the restored copies of absolute input paths are, when the pipeline names any.
    #[serde(skip)]
    pub absolute_inputs: Option<PathBuf>,
}

/// Re-executes the pipeline archived in `file` in a fresh workspace and compares the
/// outputs with the archived hashes. An error means the archive could not be read,
/// restored or planned; differences and failed stages are findings of the report.
pub fn rerun(
    reg: &Registry,
    file: &Path,
    opts: &RerunOptions,
    sink: &mut dyn EventSink,
    notice: &mut dyn FnMut(&str),
) -> Result<RerunReport, RunArchiveError> {
    let shown = file.display().to_string();
    let opened = read(file, &shown)?;
    let run = opened.archive();
    let layout = layout(run, &shown)?;
    let root = RestoreRoot::new(opts.keep.as_deref())?;
    let restored = restore_files(&root.path, &layout, &opened)?;
    let overrides: Vec<String> = run
        .overrides
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    let ws = workspace(&root.path, &layout, &overrides, &shown)?;
    let plan = plan(
        &ws, reg, &overrides, opts.plan, &restored, &root.path, &shown,
    )?;
    check_commands(&plan, opts.allow_commands, &shown, notice)?;
    let run_opts = RunOptions {
        targets: targets(run, &plan, &shown)?,
        force: Vec::new(),
        jobs: opts.jobs.max(1),
        // Re-executing is the point of --from-archive: nothing is read from a remote.
        ..Default::default()
    };
    let report = engine::ops::run::run(&ws, &plan, &run_opts, sink, notice)?;
    Ok(compare(
        run,
        &report,
        &ws,
        &root.path,
        shown,
        opts.keep.is_some(),
        overrides,
    ))
}

/// Refuses a plan with `command` stages unless `allow`; with it, says what each will run
/// (command line, program, environment names) before anything does.
fn check_commands(
    plan: &Plan,
    allow: bool,
    shown: &str,
    notice: &mut dyn FnMut(&str),
) -> Result<(), RunArchiveError> {
    let commands: Vec<_> = plan
        .stages
        .iter()
        .filter(|st| st.kind.name() == archive::COMMAND_KIND)
        .collect();
    if commands.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = commands.iter().map(|st| st.name.as_str()).collect();
    if !allow {
        return Err(usage(format!(
            "{shown}: the archive has command stage(s) {}, which would run programs with your \
             rights; check what they run (`pipeline inspect {shown}`), then pass \
             --allow-commands to run them",
            names.join(", ")
        )));
    }
    for st in commands {
        for inst in &plan.instances[st.instances.clone()] {
            let p = &inst.params;
            let shell = if p["shell"].as_bool() == Some(true) {
                "sh -c "
            } else {
                ""
            };
            let env: Vec<&str> = p["env"]
                .as_object()
                .map(|m| m.keys().map(String::as_str).collect())
                .unwrap_or_default();
            notice(&format!(
                "{} runs: {shell}{:?}{}",
                inst.label,
                p["run"].as_str().unwrap_or_default(),
                if env.is_empty() {
                    String::new()
                } else {
                    format!(" (env: {})", env.join(", "))
                }
            ));
        }
    }
    Ok(())
}

/// The archive, opened and checked; its input files stay in the file until restored.
fn read(file: &Path, shown: &str) -> Result<RunArchiveFile, RunArchiveError> {
    let run = RunArchiveFile::open(file).map_err(|e| match e {
        archive::ArchiveError::Io { .. } => usage(e.to_string()),
        other => usage(format!("{shown}: {other}")),
    })?;
    run.check_hashes().map_err(|e| {
        failed(format!(
            "{shown}: {e}; the archive is damaged (`pipeline inspect {shown}` lists every bad \
             attachment)"
        ))
    })?;
    if run.archive().pipeline_yaml.is_empty() {
        return Err(usage(format!(
            "{shown}: the archive holds no pipeline file"
        )));
    }
    Ok(run)
}

/// Where the archive's files go below the restore directory. The pipeline file's name comes
/// from the lock (which records it), so that the restored lock is named as the original was.
fn layout(run: &RunArchive, shown: &str) -> Result<RestoreLayout, RunArchiveError> {
    let pipeline_name = Lock::parse(&run.lock_yaml, "archived lock")
        .ok()
        .map(|l| l.file)
        .filter(|f| is_plain_file_name(f))
        .unwrap_or_else(|| "pipeline.yaml".to_string());
    archive::restore_layout(
        &pipeline_name,
        blake3::hash(run.pipeline_yaml.as_bytes()).to_hex().as_str(),
        &run.inputs,
    )
    .map_err(|e| usage(format!("{shown}: {e}")))
}

/// The restore directory: a fresh temporary directory, or the kept one (new or empty).
/// Everything the re-run writes is inside it.
struct RestoreRoot {
    path: PathBuf,
    /// The temporary directory, removed when this is dropped.
    _temp: Option<tempfile::TempDir>,
    /// Its registration with the interrupt cleanup.
    _registered: Option<engine::base::scratch::Registered>,
}

impl RestoreRoot {
    fn new(keep: Option<&Path>) -> Result<RestoreRoot, RunArchiveError> {
        if let Some(dir) = keep {
            return Ok(RestoreRoot {
                path: kept_dir(dir)?,
                _temp: None,
                _registered: None,
            });
        }
        let temp = tempfile::Builder::new()
            .prefix("pipeline-from-archive-")
            .tempdir()
            .map_err(|e| failed(format!("cannot create a temporary directory: {e}")))?;
        // An interrupt removes it too.
        let registered = engine::base::scratch::register(temp.path());
        Ok(RestoreRoot {
            path: temp.path().to_path_buf(),
            _temp: Some(temp),
            _registered: Some(registered),
        })
    }
}

/// The `keep` directory, created if new; refused when it holds anything.
fn kept_dir(dir: &Path) -> Result<PathBuf, RunArchiveError> {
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
    std::fs::create_dir_all(dir).map_err(|e| failed(format!("--keep {}: {e}", dir.display())))?;
    dir.canonicalize()
        .map_err(|e| failed(format!("--keep {}: {e}", dir.display())))
}

/// Writes a new file below `root` (its directories created); never follows or replaces
/// anything already there.
fn write_new(root: &Path, rel: &Path, data: &[u8]) -> Result<(), RunArchiveError> {
    use std::io::Write;
    let path = root.join(rel);
    let io = |e: std::io::Error| failed(format!("restoring {}: {e}", path.display()));
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io)?;
    }
    let mut f = std::fs::File::options()
        .write(true)
        .create_new(true)
        .open(&path)
        .map_err(io)?;
    f.write_all(data).map_err(io)
}

/// Restores the pipeline file and the input files (read from the archive one at a time);
/// returns each input's text (as the pipeline names it) → its restored copy.
fn restore_files(
    root: &Path,
    layout: &RestoreLayout,
    opened: &RunArchiveFile,
) -> Result<BTreeMap<String, PathBuf>, RunArchiveError> {
    let run = opened.archive();
    let ws_dir = root.join(&layout.workspace);
    std::fs::create_dir_all(&ws_dir)
        .map_err(|e| failed(format!("restoring {}: {e}", ws_dir.display())))?;
    write_new(root, &layout.pipeline_file, run.pipeline_yaml.as_bytes())?;
    let mut restored = BTreeMap::new();
    for (i, (text, rel)) in layout.files.iter().enumerate() {
        let abs = root.join(rel);
        if !abs.exists() {
            let bytes = opened
                .input_bytes(i)
                .map_err(|e| failed(format!("restoring {}: {e}", abs.display())))?;
            write_new(root, rel, &bytes)?;
        }
        restored.insert(text.clone(), abs);
    }
    Ok(restored)
}

/// The restored workspace. A run with overrides was an experiment: it re-runs as one
/// (under the name its overrides give), so that a kept workspace answers to the same
/// `--set` flags.
fn workspace(
    root: &Path,
    layout: &RestoreLayout,
    overrides: &[String],
    shown: &str,
) -> Result<Workspace, RunArchiveError> {
    let base = Workspace::for_pipeline_file(&root.join(&layout.pipeline_file));
    if overrides.is_empty() {
        return Ok(base);
    }
    let name = engine::plan::sweep::overrides_name(overrides);
    base.for_experiment(&name).ok_or_else(|| {
        usage(format!(
            "{shown}: its overrides do not make an experiment name (`{name}`)"
        ))
    })
}

/// The restored pipeline's plan, every file input reading its restored copy.
fn plan<'r>(
    ws: &Workspace,
    reg: &'r Registry,
    overrides: &[String],
    options: PlanOptions,
    restored: &BTreeMap<String, PathBuf>,
    root: &Path,
    shown: &str,
) -> Result<Plan<'r>, RunArchiveError> {
    let mut plan = engine::plan::load(&ws.pipeline_file, reg, overrides, options).map_err(|e| {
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
    engine::plan::inputs::remap_file_inputs(&mut plan, restored);
    // Every file input now reads a restored copy below the restore directory (an absolute
    // or `../` path of the original included).
    plan.allow_paths.push(root.to_path_buf());
    Ok(plan)
}

/// The archived run's stages, as targets (a run of a subset re-runs that subset; empty:
/// all).
fn targets(run: &RunArchive, plan: &Plan, shown: &str) -> Result<Vec<String>, RunArchiveError> {
    let mut targets: Vec<String> = Vec::new();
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
    Ok(targets)
}

/// The re-run's outputs and lock compared with the archive's.
fn compare(
    run: &RunArchive,
    report: &RunReport,
    ws: &Workspace,
    root: &Path,
    shown: String,
    kept: bool,
    overrides: Vec<String>,
) -> RerunReport {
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
    RerunReport {
        ok: differences.is_empty() && report.ok,
        archive: shown,
        workspace: kept.then(|| ws.dir.display().to_string()),
        instances: report.executed + report.cached + report.failed + report.skipped,
        executed: report.executed,
        artifacts_compared: run.artifacts.len(),
        differences,
        failures: report.failures.clone(),
        lock_matches,
        cached: report.cached,
        not_completed: report.failed + report.skipped,
        run_ok: report.ok,
        lock_difference: first_line_difference(&run.lock_yaml, &lock_text),
        overrides,
        absolute_inputs: run
            .inputs
            .iter()
            .any(|i| Path::new(&i.path).is_absolute())
            .then(|| root.join(archive::ABSOLUTE_DIR)),
    }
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

#[cfg(test)]
mod tests {
    use super::first_line_difference;

    #[test]
    fn the_first_differing_line_is_named_with_both_sides() {
        assert_eq!(first_line_difference("a\nb\n", "a\nb\n"), None);
        assert_eq!(
            first_line_difference("a\nb\nc", "a\nx\nc"),
            Some((2, "b".into(), "x".into()))
        );
        assert_eq!(
            first_line_difference("a", "a\nmore"),
            Some((2, "<end>".into(), "more".into()))
        );
    }
}
