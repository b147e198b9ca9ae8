//! `pipeline exp ...`: experiments and sweeps.
//!
//! - `exp run SWEEP [-j N] [--publish]`: every member of a sweep declared under
//!   `experiments:`, in one plan (shared store and upstream work, one progress display);
//! - `exp list`, `exp show [NAME|SWEEP ...] [--metric M]`: one row per experiment, the
//!   baseline first: state, overrides, chosen metrics;
//! - `exp diff A B` (either may be `baseline` or a sweep member the baseline's run
//!   computed): overrides, resolved params, metrics with deltas, and the artifacts that
//!   differ;
//! - `exp plot`: a matrix stage's metric against one of its axes, one curve per experiment,
//!   or a sweep's metric as a heat map over two grid keys (SVG, PNG and a table);
//! - `exp rm NAME`, `exp promote NAME`.
//!
//! The rows, the comparison and the plot data are engine operations (`engine::ops::exp`,
//! `engine::ops::sweep`, `engine::ops::promote`); these modules parse, call them and
//! render: [`table`] the rows and the diff, [`plot`] the drawings.

mod plot;
mod table;

use super::{default_jobs, note_sink, pipeline_file, print_json};
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use crate::global::{Applies, Nothing, Plans, Sweeps, With};
use crate::progress::progress_sink;
use engine::ops::run::RunOptions;
use engine::plan::PlanScope;
use engine::record::experiment::RunState;
use engine::remote::config::RemoteRequest;
use engine::{Registry, Workspace};
use std::path::{Path, PathBuf};

// Arguments built only for the subcommand parsed (`defer`, as the top-level commands).
#[derive(clap::Subcommand)]
#[command(defer = true)]
pub enum Command {
    /// Run every member of a sweep declared under `experiments:` in the pipeline file.
    Run(With<RunArgs, Sweeps>),
    /// List the experiments (the baseline first).
    List(Plans),
    /// One row per experiment: state, overrides, chosen metrics.
    Show(With<ShowArgs, Plans>),
    /// Compare two experiments (either may be `baseline` or a sweep member): params, metrics,
    /// artifacts.
    Diff(With<DiffArgs, Plans>),
    /// Plot across experiments: a matrix stage's metric against an axis (--by), or a sweep's
    /// metric as a heat map over two grid keys.
    Plot(With<PlotArgs, Plans>),
    /// Remove an experiment (a sweep: every member).
    Rm(RmArgs),
    /// Make an experiment the baseline: its overrides written into the pipeline file, its
    /// lock and results replacing the baseline's.
    Promote(With<PromoteArgs, Plans>),
}

impl Command {
    /// The subcommand's name and the scoped global options it offers (see `crate::global`).
    pub fn scope(&self) -> (&'static str, &dyn Applies) {
        match self {
            Command::Run(a) => ("exp run", &a.scope),
            Command::List(p) => ("exp list", p),
            Command::Show(a) => ("exp show", &a.scope),
            Command::Diff(a) => ("exp diff", &a.scope),
            Command::Plot(a) => ("exp plot", &a.scope),
            Command::Rm(_) => ("exp rm", &Nothing {}),
            Command::Promote(a) => ("exp promote", &a.scope),
        }
    }
}

#[derive(clap::Args)]
pub struct RunArgs {
    /// The sweep (a name under `experiments:`).
    pub sweep: String,
    /// Worker threads (default: number of CPUs).
    #[arg(short, long, value_parser = super::parse_jobs)]
    pub jobs: Option<usize>,
    /// Execute this stage even if cached (repeatable).
    #[arg(long, value_name = "STAGE")]
    pub force: Vec<String>,
    /// Also publish each member's results under experiments/SWEEP/MEMBER/results/.
    #[arg(long)]
    pub publish: bool,
    #[command(flatten)]
    pub executor: super::executor::ExecutorArgs,
    /// Read through a remote cache (a URL or a name under `remotes:`) [default:
    /// PIPELINE_REMOTE, else the declared default]; `pipeline push --exp SWEEP` uploads.
    #[arg(long, value_name = "URL|NAME")]
    pub remote: Option<String>,
    /// Use no remote, even a declared default or PIPELINE_REMOTE.
    #[arg(long, conflicts_with = "remote")]
    pub no_remote: bool,
    #[command(flatten)]
    pub events: super::events::EventsArgs,
}

#[derive(clap::Args)]
pub struct ShowArgs {
    /// Experiments or sweeps to show (default: all, the sweep members only the baseline's run
    /// computed included).
    pub names: Vec<String>,
    /// Metric columns, as STAGE.METRIC (default: the metrics the sweeps declare).
    #[arg(long = "metric", value_name = "STAGE.METRIC")]
    pub metrics: Vec<String>,
}

#[derive(clap::Args)]
pub struct DiffArgs {
    /// An experiment, `baseline`, or a sweep member (`SWEEP/MEMBER`, as `exp show` names it).
    pub a: String,
    /// The one to compare it with (the deltas are from A to B).
    pub b: String,
    /// List every metric, not only those that differ.
    #[arg(long)]
    pub all: bool,
}

#[derive(clap::Args)]
pub struct PlotArgs {
    /// Experiments (and sweeps, for their members) to plot; with --by the baseline is always
    /// included. A single sweep without --by draws its heat map.
    pub names: Vec<String>,
    /// The metric, as STAGE.METRIC (e.g. fig9_trial.wrong_fraction).
    #[arg(long, value_name = "STAGE.METRIC")]
    pub metric: String,
    /// Overlay: the matrix axis of STAGE on the x axis (e.g. error_rate).
    #[arg(long, value_name = "AXIS")]
    pub by: Option<String>,
    /// Heat map: the grid key across (default: the sweep's first).
    #[arg(long, value_name = "KEY")]
    pub x: Option<String>,
    /// Heat map: the grid key down (default: the sweep's second, if any).
    #[arg(long, value_name = "KEY")]
    pub y: Option<String>,
    /// Heat map: how the members of a cell combine: mean, min, max or at-least:T.
    #[arg(long, default_value = "mean")]
    pub aggregate: String,
    /// Overlay: multiply the metric by this (e.g. 100 for percent).
    #[arg(long, default_value_t = 1.0)]
    pub scale: f64,
    /// Output directory [default: experiments/plots/ for an overlay, experiments/SWEEP/ for
    /// a heat map].
    #[arg(short = 'o', long = "output", value_name = "DIR")]
    pub output: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct RmArgs {
    pub names: Vec<String>,
}

#[derive(clap::Args)]
pub struct PromoteArgs {
    pub name: String,
}

pub fn main(g: &Global, reg: &Registry, c: Command) -> CmdResult {
    match c {
        Command::Run(a) => run(g, reg, a.args),
        Command::List(_) => table::list(g, reg),
        Command::Show(a) => table::show(g, reg, a.args),
        Command::Diff(a) => table::diff(g, reg, a.args),
        Command::Plot(a) => plot::plot(g, reg, a.args),
        Command::Rm(a) => rm(g, reg, a),
        Command::Promote(a) => promote(g, reg, a.args),
    }
}

/// The baseline's workspace (every `exp` subcommand works from it).
fn base_workspace(g: &Global) -> Result<Workspace, CliError> {
    Ok(Workspace::for_pipeline_file(&pipeline_file(g)?))
}

/// `exp` subcommands name their experiments as arguments: a usage error for `--set`/`--exp`.
fn no_overrides(g: &Global, what: &str) -> Result<(), CliError> {
    if !g.set.is_empty() || g.exp.is_some() {
        return Err(CliError::usage(format!(
            "`pipeline exp {what}` takes no --set or --exp: a sweep's shared overrides go under its `set:` in the pipeline file, experiments are named as arguments"
        )));
    }
    Ok(())
}

fn run(g: &Global, reg: &Registry, a: RunArgs) -> CmdResult {
    no_overrides(g, "run")?;
    let ws = base_workspace(g)?;
    let plan = engine::plan::load_scope(
        &ws.pipeline_file,
        reg,
        &[],
        PlanScope::Sweep(a.sweep.clone()),
        g.plan_options(),
    )
    .map_err(engine::EngineError::Pipeline)?;
    let interrupt = engine::exec::executor::Interrupt::default();
    let executor = a.executor.choice(&interrupt).map_err(CliError::Usage)?;
    let request = if a.no_remote {
        RemoteRequest::Off
    } else {
        RemoteRequest::from_env(a.remote.clone())
    };
    let remote = request.open(&ws.dir, &plan.remotes, &super::remotes::open_url)?;
    let opts = RunOptions {
        targets: Vec::new(),
        force: a.force,
        jobs: a.jobs.unwrap_or_else(default_jobs).max(1),
        executor,
        interrupt,
        remote,
        push: false,
        noop: None,
        summary_only: false,
    };
    let mut sink = progress_sink(g);
    let log = a.events.open(&ws, &format!("exp run {}", a.sweep))?;
    let report = super::events::with_log(
        g,
        log,
        sink.as_mut(),
        |sink| {
            engine::ops::sweep::run_sweep(
                &ws,
                &plan,
                &a.sweep,
                &opts,
                a.publish,
                sink,
                &mut note_sink(g),
            )
        },
        |r| (r.ok, false),
    )?;
    drop(sink);
    if g.json {
        print_json(&report);
    } else if !g.quiet {
        print_sweep(&ws, &report);
    }
    for f in &report.failures {
        eprintln!("error: stage {} failed: {}", f.instance, f.message);
    }
    Ok(Outcome::of(report.ok))
}

/// A sweep run's summary for people.
fn print_sweep(ws: &Workspace, report: &engine::ops::sweep::SweepReport) {
    let done = report
        .members
        .iter()
        .filter(|m| m.state == RunState::Done)
        .count();
    let counted = |n: usize, what: &str| {
        if n > 0 {
            format!(", {n} {what}")
        } else {
            String::new()
        }
    };
    eprintln!(
        "sweep `{}`: {} members ({done} done), {} instances: {} executed, {} cached{}{} in {:.0} ms; written under {}/",
        report.sweep,
        report.members.len(),
        report.executed + report.cached + report.failed + report.skipped,
        report.executed,
        report.cached,
        counted(report.failed, "failed"),
        counted(report.skipped, "skipped"),
        report.duration_ms,
        rel(ws, &ws.experiments_dir().join(&report.sweep)),
    );
    eprintln!(
        "`pipeline exp show {}` tabulates them; `pipeline exp plot {} --metric STAGE.METRIC` draws a heat map",
        report.sweep, report.sweep
    );
}

/// A path for people: relative to the workspace when inside it.
fn rel(ws: &Workspace, p: &Path) -> String {
    p.strip_prefix(&ws.dir).unwrap_or(p).display().to_string()
}

fn rm(g: &Global, reg: &Registry, a: RmArgs) -> CmdResult {
    no_overrides(g, "rm")?;
    if a.names.is_empty() {
        return Err(CliError::usage(
            "name the experiments to remove (`pipeline exp list` lists them)",
        ));
    }
    let ws = base_workspace(g)?;
    if a.names.iter().any(|n| n == "baseline") {
        return Err(CliError::usage(
            "the baseline is the pipeline file as written; it cannot be removed (`pipeline exp promote NAME` replaces it)",
        ));
    }
    let removed =
        engine::ops::exp::remove(&ws, reg, &a.names, g.plan_options(), &mut note_sink(g))?;
    if g.json {
        print_json(&serde_json::json!({"removed": removed}));
    } else if !g.quiet {
        eprintln!(
            "removed {} experiment(s): {}; their store objects stay until `pipeline gc`",
            removed.len(),
            removed.join(", ")
        );
    }
    Ok(Outcome::Success)
}

fn promote(g: &Global, reg: &Registry, a: PromoteArgs) -> CmdResult {
    no_overrides(g, "promote")?;
    let ws = base_workspace(g)?;
    let report = engine::ops::promote::promote_named(
        &ws,
        reg,
        &a.name,
        g.plan_options(),
        &mut note_sink(g),
    )?;
    if g.json {
        print_json(&report);
    } else if !g.quiet {
        eprintln!(
            "promoted `{}`: {} now holds {}; {} and {} file(s) under results/ rewritten. `pipeline verify` checks it; the experiment stays until `pipeline exp rm {}`",
            a.name,
            ws.pipeline_file_name(),
            if report.edits.is_empty() {
                "the same text (no overrides)".to_string()
            } else {
                report.edits.join(", ")
            },
            rel(&ws, &ws.lock_file),
            report.published.len(),
            a.name
        );
    }
    Ok(Outcome::Success)
}
