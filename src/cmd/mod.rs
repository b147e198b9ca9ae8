//! One module per subcommand; each exposes `Args` (clap) and `main(global, registry, args)
//! -> CmdResult` (see `crate::error` for the exit codes).

pub mod archive;
pub mod bench;
pub mod birl;
pub mod dag;
pub mod events;
pub mod executor;
pub mod exp;
pub mod export_ros2;
pub mod gc;
pub mod init;
pub mod init_gitignore;
pub mod init_python;
pub mod inspect;
pub mod kinds;
pub mod learn;
pub mod metrics;
pub mod pull;
pub mod push;
pub mod query;
pub mod remotes;
pub mod run;
pub mod schema;
pub mod shell;
pub mod show;
pub mod status;
pub mod ui;
pub mod verify;
pub mod worker;

use crate::Global;
use crate::error::CliError;
use engine::EngineError;
use engine::plan::{Plan, PlanScope};
use engine::record::experiment::ExperimentMeta;
use engine::{Registry, Workspace};

/// Human notices (`note: ...` on stderr) unless `--quiet`.
pub fn note_sink(g: &Global) -> impl FnMut(&str) + use<> {
    let quiet = g.quiet;
    move |m: &str| {
        if !quiet {
            eprintln!("note: {m}");
        }
    }
}

/// The pipeline file named by the global flags, or a usage error saying how to get one.
pub fn pipeline_file(g: &Global) -> Result<std::path::PathBuf, CliError> {
    let (file, found) = g.located_pipeline_file();
    if g.file.is_none() && !found && !file.exists() {
        return Err(CliError::usage(format!(
            "no pipeline.yaml in {} or any parent directory; `pipeline init` writes the \
             paper's pipeline and its datasets here, `-f FILE` names another pipeline file",
            file.parent().unwrap_or(std::path::Path::new(".")).display()
        )));
    }
    Ok(file)
}

/// The workspace view the global flags select and the overrides to plan with: the baseline
/// (no `--set`, no `--exp`), or an experiment (`--exp NAME`, or a name made from `--set`).
/// With `--exp NAME` and no `--set`, an existing experiment's recorded overrides.
pub fn view(g: &Global) -> Result<(Workspace, Vec<String>, Option<ExperimentMeta>), CliError> {
    let base = Workspace::for_pipeline_file(&pipeline_file(g)?);
    let name = match (&g.exp, g.set.is_empty()) {
        (None, true) => return Ok((base, Vec::new(), None)),
        (None, false) => engine::plan::sweep::overrides_name(&g.set),
        (Some(n), _) => n.clone(),
    };
    let Some(ws) = base.for_experiment(&name) else {
        return Err(CliError::usage(format!(
            "`{name}` is not an experiment name: use letters, digits and ._=,+~- (at \
             most 100 characters, `SWEEP/MEMBER` for a sweep member), not `baseline`"
        )));
    };
    let meta = engine::record::experiment::read_if_any(&base, &name).map(|e| e.meta);
    let overrides = if !g.set.is_empty() {
        g.set.clone()
    } else {
        meta.as_ref()
            .map(|m| m.overrides.clone())
            .unwrap_or_default()
    };
    Ok((ws, overrides, meta))
}

/// For the commands that read an experiment (status, verify, show, ...): `--exp NAME` of an
/// experiment that was never run is a mistake (a typo, most often), not an empty view.
fn existing(g: &Global, ws: &Workspace, meta: Option<&ExperimentMeta>) -> Result<(), CliError> {
    let (Some(name), true, None) = (&g.exp, g.set.is_empty(), meta) else {
        return Ok(());
    };
    if ws.lock_file.exists() {
        return Ok(());
    }
    let base = ws.for_baseline();
    let names: Vec<String> = engine::record::experiment::list(&base)
        .map(|l| l.into_iter().map(|e| e.meta.name).collect())
        .unwrap_or_default();
    let hint = engine::base::names::nearest(name, names.iter().map(String::as_str))
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default();
    Err(CliError::usage(format!(
        "no experiment `{name}`{hint}; `pipeline exp list` lists them, and `pipeline run --exp \
         {name} --set KEY=VALUE` runs a new one"
    )))
}

/// Loads the pipeline file named by the global flags, with the overrides of the selected
/// view (see [`view`]): the whole pipeline.
pub fn load<'r>(g: &Global, reg: &'r Registry) -> Result<(Workspace, Plan<'r>), CliError> {
    let mut phases = engine::base::timing::Phases::start();
    let (ws, overrides, meta) = view(g)?;
    existing(g, &ws, meta.as_ref())?;
    phases.mark("workspace");
    let plan = engine::plan::load(&ws.pipeline_file, reg, &overrides, g.plan_options())
        .map_err(EngineError::Pipeline)?;
    phases.mark("plan");
    Ok((ws, plan))
}

/// The workspace view the global flags select (see [`view`]), its overrides and the part of
/// the pipeline file its lock holds: an experiment that was run for some stages only (a
/// sweep member, or `pipeline run STAGE --exp NAME`) is planned for those stages.
pub fn recorded_view(g: &Global) -> Result<(Workspace, Vec<String>, PlanScope), CliError> {
    let (ws, overrides, meta) = view(g)?;
    existing(g, &ws, meta.as_ref())?;
    let scope = match meta {
        Some(m) if !m.targets.is_empty() => PlanScope::Targets(m.targets),
        _ => PlanScope::All,
    };
    Ok((ws, overrides, scope))
}

/// Like [`load`], but planned for the stages the view's lock holds (see [`recorded_view`]).
pub fn load_recorded<'r>(g: &Global, reg: &'r Registry) -> Result<(Workspace, Plan<'r>), CliError> {
    let mut phases = engine::base::timing::Phases::start();
    let (ws, overrides, scope) = recorded_view(g)?;
    phases.mark("workspace");
    let plan =
        engine::plan::load_scope(&ws.pipeline_file, reg, &overrides, scope, g.plan_options())
            .map_err(EngineError::Pipeline)?;
    phases.mark("plan");
    Ok((ws, plan))
}

/// Prints a serializable value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(v: &T) {
    match serde_json::to_string_pretty(v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("error: cannot encode JSON: {e}"),
    }
}

/// Writes text to stdout (locked, flushed).
pub fn write_stdout(text: &str) -> Result<(), CliError> {
    write_stdout_bytes(text.as_bytes())
}

/// Writes bytes to stdout (locked, flushed).
pub fn write_stdout_bytes(bytes: &[u8]) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(bytes)
        .and_then(|()| out.flush())
        .map_err(CliError::Stdout)
}

/// Default worker count: the machine's parallelism.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The most worker threads `-j` accepts: beyond this, threads only add memory and switching.
pub const MAX_JOBS: usize = 1024;

/// Parses `-j N`: 1 to [`MAX_JOBS`], with a message naming the machine's parallelism.
pub fn parse_jobs(text: &str) -> Result<usize, String> {
    let n: usize = text
        .trim()
        .parse()
        .map_err(|_| format!("`{text}` is not a number of parallel jobs (1 to {MAX_JOBS})"))?;
    if n == 0 {
        return Err(format!(
            "0 parallel jobs would run nothing: give 1 to {MAX_JOBS} (default: this machine's {} cores)",
            default_jobs()
        ));
    }
    if n > MAX_JOBS {
        return Err(format!(
            "{n} parallel jobs is over the limit of {MAX_JOBS} (this machine has {} cores; more threads than cores only add memory)",
            default_jobs()
        ));
    }
    Ok(n)
}
