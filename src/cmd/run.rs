//! `pipeline run [STAGE...] [-j N] [--force STAGE] [-n] [--executor slurm ...] [--remote R
//! [--push]]`, and `pipeline run --from-archive FILE.mcap [--keep DIR]` (in `cmd::archive`).

use super::executor::ExecutorArgs;
use super::{default_jobs, note_sink, print_json, remotes};
use crate::Global;
use crate::error::{CliError, CmdResult, Outcome};
use crate::progress::{human_bytes, progress_sink};
use engine::Registry;
use engine::exec::executor::Interrupt;
use engine::ops::run::{RunOptions, RunRequest};
use engine::ops::status::StatusRequest;
use engine::plan::PlanScope;
use engine::remote::config::RemoteRequest;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Stages to build (default: all).
    pub targets: Vec<String>,
    /// Worker threads (default: number of CPUs).
    #[arg(short, long, value_parser = super::parse_jobs)]
    pub jobs: Option<usize>,
    /// Execute this stage even if its result is cached (repeatable).
    #[arg(long, value_name = "STAGE")]
    pub force: Vec<String>,
    /// Print what this run would execute and why (as `status --why` does, for these targets,
    /// --set, --exp and --force), then stop: nothing is executed or written.
    #[arg(short = 'n', long, conflicts_with_all = ["from_archive", "push"])]
    pub dry_run: bool,
    /// Re-execute the pipeline archived in FILE.mcap in a fresh temporary workspace and
    /// compare its outputs with the archived hashes (exit 1 on any difference).
    #[arg(long, value_name = "FILE.mcap", conflicts_with_all = ["targets", "force"])]
    pub from_archive: Option<std::path::PathBuf>,
    /// With --from-archive: restore into DIR (new or empty) and keep it.
    #[arg(long, value_name = "DIR", requires = "from_archive")]
    pub keep: Option<std::path::PathBuf>,
    /// With --from-archive: run the archive's `command` stages (printed before they run);
    /// without it an archive that has any is refused (`pipeline inspect` shows them).
    #[arg(long, requires = "from_archive")]
    pub allow_commands: bool,
    #[command(flatten)]
    pub executor: ExecutorArgs,
    /// Read through a remote cache: a result missing locally is fetched (and verified) from
    /// it before it would execute. A URL or a name declared under `remotes:` [default:
    /// PIPELINE_REMOTE, else the declared default, else none].
    #[arg(long, value_name = "URL|NAME", conflicts_with = "from_archive")]
    pub remote: Option<String>,
    /// Use no remote, even a declared default or PIPELINE_REMOTE.
    #[arg(long, conflicts_with_all = ["remote", "push"])]
    pub no_remote: bool,
    /// Also upload what this run computes to the remote (write-through).
    #[arg(long)]
    pub push: bool,
    #[command(flatten)]
    pub events: super::events::EventsArgs,
}

pub fn main(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    if let Some(file) = &a.from_archive {
        return super::archive::run_from_archive(
            g,
            reg,
            file,
            a.jobs,
            a.keep.as_deref(),
            a.allow_commands,
        );
    }
    if a.dry_run {
        return dry_run(g, reg, a);
    }
    let interrupt = Interrupt::default();
    let executor = a
        .executor
        .choice_armed(&interrupt)
        .map_err(CliError::Usage)?;
    let (ws, overrides, _) = super::view(g)?;
    let request = RunRequest {
        overrides,
        plan: g.plan_options(),
        remote: if a.no_remote {
            RemoteRequest::Off
        } else {
            RemoteRequest::from_env(a.remote)
        },
        options: RunOptions {
            targets: a.targets,
            force: a.force,
            jobs: a.jobs.unwrap_or_else(default_jobs).max(1),
            executor,
            interrupt,
            push: a.push,
            // The summary line needs only the counts (a replayed no-op then decodes no run
            // record); --json prints every instance and event.
            summary_only: !g.json,
            ..Default::default()
        },
    };
    let overrides = request.overrides.clone();
    let mut sink = progress_sink(g);
    let log = a.events.open(&ws, "run")?;
    let outcome = super::events::with_log(
        g,
        log,
        sink.as_mut(),
        |sink| {
            engine::ops::run::run_pipeline(
                &ws,
                reg,
                request,
                &remotes::open_url,
                sink,
                &mut note_sink(g),
            )
        },
        |o| (o.report.ok, o.report.interrupted),
    )?;
    // The process ends after this command: freeing a plan (and the report) of thousands of
    // instances would only add to its time.
    let outcome = std::mem::ManuallyDrop::new(outcome);
    drop(sink);
    Ok(print_report(g, &ws, &outcome.report, &overrides))
}

/// `run -n`: the status of the stages this run would consider, planned as the run would plan
/// them (the whole file, the view's overrides), with the reasons; the executor and remote
/// flags are accepted and change nothing (a result the remote has is shown as one to run).
fn dry_run(g: &Global, reg: &Registry, a: Args) -> CmdResult {
    let (ws, overrides, _) = super::view(g)?;
    let request = StatusRequest {
        overrides,
        scope: PlanScope::All,
        targets: a.targets,
        force: a.force,
        plan: g.plan_options(),
    };
    let outcome = engine::ops::status::status_pipeline(&ws, reg, request)?;
    // As in `run`: the process ends after this command, freeing the plan would only cost.
    let outcome = std::mem::ManuallyDrop::new(outcome);
    super::status::print_report(g, true, &outcome.report)?;
    if !g.json && !g.quiet {
        let rel = |p: &std::path::Path| p.strip_prefix(&ws.dir).unwrap_or(p).display().to_string();
        let wrote = match &ws.experiment {
            Some(name) => format!(
                "experiment `{name}` in {}/",
                ws.lock_file.parent().map(rel).unwrap_or_default()
            ),
            None => format!("{} and {}/", rel(&ws.lock_file), rel(&ws.results_dir)),
        };
        eprintln!(
            "dry run: nothing executed or written (the run would update {wrote}; a result a remote cache holds would be fetched instead)"
        );
    }
    Ok(Outcome::Success)
}

/// Prints what a run did (its JSON with --json, else a summary line, the experiment it
/// wrote and its failures); returns how it ended.
fn print_report(
    g: &Global,
    ws: &engine::store::workspace::Workspace,
    report: &engine::ops::run::RunReport,
    overrides: &[String],
) -> Outcome {
    if g.json {
        print_json(report);
    } else if !g.quiet {
        let mut line = format!(
            "{} instance{}: {} executed, {} cached",
            report.executed + report.cached + report.failed + report.skipped,
            if report.executed + report.cached + report.failed + report.skipped == 1 {
                ""
            } else {
                "s"
            },
            report.executed,
            report.cached
        );
        if report.failed > 0 {
            line += &format!(", {} failed", report.failed);
        }
        if report.skipped > 0 {
            line += &format!(", {} skipped", report.skipped);
        }
        if let Some(r) = &report.remote
            && r.read.hits > 0
        {
            line += &format!(
                " ({} from {}, {} objects, {})",
                r.read.hits,
                r.read.url,
                r.read.objects_fetched,
                human_bytes(r.read.bytes_fetched)
            );
        }
        line += &format!(" in {:.0} ms", report.duration_ms);
        // Paths as the user can open them: from the current directory (`-f examples/x.yaml`
        // publishes into examples/results/), else from the workspace.
        let cwd = std::env::current_dir().ok();
        let rel = |p: &std::path::Path| {
            cwd.as_deref()
                .and_then(|c| p.strip_prefix(c).ok())
                .or_else(|| p.strip_prefix(&ws.dir).ok())
                .unwrap_or(p)
                .display()
                .to_string()
        };
        if let Some(p) = report.remote.as_ref().and_then(|r| r.pushed.as_ref()) {
            line += &format!(
                "; pushed {} objects and {} run-cache entries ({})",
                p.objects.transferred,
                p.entries.transferred,
                human_bytes(p.bytes)
            );
        }
        if report.lock_changed {
            line += &format!("; {} updated", rel(&ws.lock_file));
        }
        let results = rel(&ws.results_dir);
        match report.published.len() {
            0 => {}
            1 => {
                let f = report.published[0].trim_start_matches("results/");
                line += &format!("; wrote {results}/{f}");
            }
            n => line += &format!("; wrote {n} files under {results}/"),
        }
        if let Some(p) = &report.report_file {
            if report.published.len() > 1 {
                line += &format!(" (report: {})", rel(p));
            } else {
                line += &format!("; results in {results}/ (report: {})", rel(p));
            }
        }
        eprintln!("{line}");
        if let Some(name) = &report.experiment {
            let dir = ws.lock_file.parent().map(rel).unwrap_or_default();
            eprintln!(
                "experiment `{name}` ({}): lock, metrics and results in {dir}/; {} and results/ are the baseline's and were not touched",
                if overrides.is_empty() {
                    "no overrides".to_string()
                } else {
                    overrides.join(" ")
                },
                rel(&ws.for_baseline().lock_file)
            );
        }
    }
    print_failures(&report.failures);
    if report.interrupted {
        eprintln!(
            "interrupted: {} instance(s) not run; `pipeline run` resumes from what finished",
            report.skipped
        );
        return Outcome::Interrupted;
    }
    Outcome::of(report.ok)
}

/// One line per failure, except that a run of failures of one stage with the same message
/// (the instances of one cluster job that hit its time limit) is shown once and counted.
fn print_failures(failures: &[engine::ops::run::Failure]) {
    let stage = |label: &str| label.split('[').next().unwrap_or(label).to_string();
    let mut i = 0;
    while i < failures.len() {
        let f = &failures[i];
        eprintln!("error: stage {} failed: {}", f.instance, f.message);
        let same = failures[i + 1..]
            .iter()
            .take_while(|g| g.message == f.message && stage(&g.instance) == stage(&f.instance))
            .count();
        if same > 0 {
            eprintln!(
                "error: and {same} more instance(s) of stage {} failed with the same message",
                stage(&f.instance)
            );
        }
        i += 1 + same;
    }
}
