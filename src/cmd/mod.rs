//! One module per subcommand; each exposes `Args` (clap) and `main(global, registry, args)
//! -> exit code`.

pub mod archive;
pub mod bench;
pub mod birl;
pub mod dag;
pub mod executor;
pub mod exp;
pub mod gc;
pub mod init;
pub mod inspect;
pub mod kinds;
pub mod learn;
pub mod metrics;
pub mod pull;
pub mod push;
pub mod query;
pub mod remotes;
pub mod run;
pub mod show;
pub mod status;
pub mod verify;
pub mod worker;

use crate::Global;
use engine::EngineError;
use engine::plan::{Plan, PlanScope};
use engine::record::experiment::ExperimentMeta;
use engine::{Registry, Workspace};

/// Prints an error for people and returns its exit code.
pub fn fail(e: &EngineError) -> u8 {
    eprintln!("error: {e}");
    e.exit_code() as u8
}

/// The pipeline file named by the global flags, or exit code 2 with a message saying how to
/// get one.
pub fn pipeline_file(g: &Global) -> Result<std::path::PathBuf, u8> {
    let file = g.pipeline_file();
    if g.file.is_none() && !file.exists() {
        eprintln!(
            "error: no pipeline.yaml in {} or any parent directory; `pipeline init` writes the \
             paper's pipeline and its datasets here, `-f FILE` names another pipeline file",
            file.parent().unwrap_or(std::path::Path::new(".")).display()
        );
        return Err(2);
    }
    Ok(file)
}

/// The workspace view the global flags select and the overrides to plan with: the baseline
/// (no `--set`, no `--exp`), or an experiment (`--exp NAME`, or a name made from `--set`).
/// With `--exp NAME` and no `--set`, an existing experiment's recorded overrides.
pub fn view(g: &Global) -> Result<(Workspace, Vec<String>, Option<ExperimentMeta>), u8> {
    let base = Workspace::for_pipeline_file(&pipeline_file(g)?);
    let name = match (&g.exp, g.set.is_empty()) {
        (None, true) => return Ok((base, Vec::new(), None)),
        (None, false) => engine::plan::sweep::overrides_name(&g.set),
        (Some(n), _) => n.clone(),
    };
    let Some(ws) = base.for_experiment(&name) else {
        eprintln!(
            "error: `{name}` is not an experiment name: use letters, digits and ._=,+~- (at \
             most 100 characters, `SWEEP/MEMBER` for a sweep member), not `baseline`"
        );
        return Err(2);
    };
    let meta = engine::record::experiment::read(&base, &name)
        .ok()
        .map(|e| e.meta);
    let overrides = if !g.set.is_empty() {
        g.set.clone()
    } else {
        meta.as_ref()
            .map(|m| m.overrides.clone())
            .unwrap_or_default()
    };
    Ok((ws, overrides, meta))
}

/// Loads the pipeline file named by the global flags, with the overrides of the selected
/// view (see [`view`]): the whole pipeline.
pub fn load<'r>(g: &Global, reg: &'r Registry) -> Result<(Workspace, Plan<'r>), u8> {
    let mut phases = engine::base::timing::Phases::start();
    let (ws, overrides, _) = view(g)?;
    phases.mark("workspace");
    match engine::plan::load(&ws.pipeline_file, reg, &overrides, g.plan_options()) {
        Ok(plan) => {
            phases.mark("plan");
            Ok((ws, plan))
        }
        Err(e) => Err(fail(&EngineError::Pipeline(e))),
    }
}

/// The baseline's workspace and the no-op record request of `command` (see
/// `engine::record::noop`), when the global flags select the baseline and its pipeline file exists;
/// silent otherwise (planning then says what is wrong).
pub fn noop_request(
    g: &Global,
    reg: &Registry,
    command: engine::record::noop::Command,
    targets: &[String],
    no_remote: bool,
) -> Option<(Workspace, engine::record::noop::Request)> {
    if !g.set.is_empty() || g.exp.is_some() {
        return None;
    }
    let file = g.pipeline_file();
    if !file.is_file() {
        return None;
    }
    let ws = Workspace::for_pipeline_file(&file);
    let req =
        engine::record::noop::request(reg, &ws, command, targets, no_remote, g.plan_options())?;
    Some((ws, req))
}

/// Like [`load`], but an experiment that was run for some stages only (a sweep member, or
/// `pipeline run STAGE --exp NAME`) is planned for those stages, as its lock holds them.
pub fn load_recorded<'r>(g: &Global, reg: &'r Registry) -> Result<(Workspace, Plan<'r>), u8> {
    let mut phases = engine::base::timing::Phases::start();
    let (ws, overrides, meta) = view(g)?;
    phases.mark("workspace");
    let scope = match meta {
        Some(m) if !m.targets.is_empty() => PlanScope::Targets(m.targets),
        _ => PlanScope::All,
    };
    match engine::plan::load_scope(&ws.pipeline_file, reg, &overrides, scope, g.plan_options()) {
        Ok(plan) => {
            phases.mark("plan");
            Ok((ws, plan))
        }
        Err(e) => Err(fail(&EngineError::Pipeline(e))),
    }
}

/// Prints a serializable value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(v: &T) {
    match serde_json::to_string_pretty(v) {
        Ok(s) => println!("{s}"),
        Err(e) => eprintln!("error: cannot encode JSON: {e}"),
    }
}

/// Writes text to stdout (locked, flushed).
pub fn write_stdout(text: &str) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())?;
    out.flush()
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
